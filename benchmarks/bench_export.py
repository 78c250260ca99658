"""``ilmshade export``: sizes and times at 1000² and 4000², and the page's load time in headless Chromium.

For every case it writes, on the procedural terrain
(:func:`ilmshade.datasets.mountains_and_valleys`, 30 m cells, float32 ``.npy``),
``ilmshade export IN OUT -q`` with the command's defaults (D = 8, ``-L auto``, the angle
rule, contrast auto, vertex colours, at most 16 MB, 16-bit attributes) or the options named,
timed as a whole process — start-up, reading, the ILM, the mesh, the baked colours, the
decimation and the write — after one untimed run (the kernels compiled and cached).
Each page is then opened from the disk in headless Chromium (software WebGL, 800×600,
``tests/chromium.py``): the load time is the page's ``performance.now()`` when the viewer
says it is ready (the GLB decoded, the first frame drawn), and the wall-clock time of the
whole opening beside it.

Run::

    .venv/bin/python benchmarks/bench_export.py                    # 1000² and 4000²
    .venv/bin/python benchmarks/bench_export.py --sides 1000 --repeats 3

Prints a Markdown table (``--json FILE`` writes the numbers too).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: (name, OUT's extension, options): the defaults, and the full-resolution float asset they replace.
CASES = [
    ("defaults", ".glb", []),
    ("defaults", ".html", []),
    ("`--full-resolution --float` (the old default)", ".glb", ["--full-resolution", "--float"]),
    ("`--full-resolution --float` (the old default)", ".html", ["--full-resolution", "--float"]),
    ("maps (16-bit PNG, textures, JSON)", ".png", []),
]

#: Cases left out at a side: more points than a full-resolution export takes (4096², 2²¹ for a page).
TOO_LARGE = {4000: {"`--full-resolution --float` (the old default)"}}


def export_case(dem: Path, out: Path, options: list[str], repeats: int) -> dict:
    command = [str(Path(sys.executable).with_name("ilmshade")), "export", str(dem), str(out), "--cellsize", "30",
               "30", "--overwrite", *options]
    first = subprocess.run(command, check=True, capture_output=True, text=True)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(command + ["-q"], check=True)
        times.append(time.perf_counter() - start)
    files = [out] if out.suffix != ".png" else sorted(out.parent.glob(out.stem + ".*"))
    files = [f for f in files if f.suffix != ".npy"]
    return {"bytes": sum(f.stat().st_size for f in files), "seconds": statistics.median(times), "runs": times,
            "said": first.stdout.strip()}


def page_load(path: Path, repeats: int) -> tuple[float, float]:
    """(the page's own load time, the whole opening's wall-clock time), seconds, medians."""
    sys.path.insert(0, str(ROOT / "tests"))
    from chromium import Browser, find_chromium

    browser_path = find_chromium()
    if browser_path is None:
        raise SystemExit("Chromium is not installed (apt-get install chromium)")
    own, wall = [], []
    with Browser(browser_path, (800, 600)) as browser:
        for _ in range(repeats):
            start = time.perf_counter()
            browser.open(path.as_uri(), timeout=600)
            wall.append(time.perf_counter() - start)
            own.append(browser.evaluate("window.ilmshadeReadyMs") / 1000.0)
    return statistics.median(own), statistics.median(wall)


def measure(side: int, repeats: int, folder: Path) -> list[dict]:
    import numpy as np

    from ilmshade.datasets import mountains_and_valleys

    dem = folder / f"dem{side}.npy"
    np.save(dem, np.ascontiguousarray(mountains_and_valleys(side, seed=11).z, dtype=np.float32))
    rows = []
    for number, (name, suffix, options) in enumerate(CASES):
        if name in TOO_LARGE.get(side, ()):
            continue
        out = folder / f"case{side}_{number}{suffix}"
        row = {"side": side, "case": name, "format": suffix, **export_case(dem, out, options, repeats)}
        if suffix == ".html":
            row["page_s"], row["page_wall_s"] = page_load(out, repeats)
        rows.append(row)
        print(f"{side}² {suffix} {name}: {row['said']}", file=sys.stderr)
    return rows


def table(rows: list[dict]) -> str:
    lines = ["| terrain | OUT | options | size | `ilmshade export` (s) | page ready in Chromium (s) |",
             "|---|---|---|---:|---:|---:|"]
    for r in rows:
        page = f"{r['page_s']:.1f} (opening {r['page_wall_s']:.1f})" if "page_s" in r else ""
        lines.append(f"| {r['side']}² | `{r['format']}` | {r['case']} | {r['bytes'] / 1e6:.1f} MB | "
                     f"{r['seconds']:.1f} | {page} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sides", type=int, nargs="+", default=[1000, 4000])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    args = parser.parse_args(argv)
    from ilmshade.bench import cpu_model

    with tempfile.TemporaryDirectory(prefix="ilmshade-bench-export-") as folder:
        rows = [row for side in args.sides for row in measure(side, args.repeats, Path(folder))]
    print(f"Median of {args.repeats} run(s); {cpu_model()}, {os.cpu_count()} cores; "
          f"Python {sys.version.split()[0]}; {time.strftime('%Y-%m-%d', time.gmtime())}.\n")
    print(table(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
