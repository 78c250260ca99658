"""Start-up and the first run, as whole processes: the numbers of issue 14.

- ``ilmshade shade`` of 400×400 with an empty JIT cache (the first run after installing: the
  numpy twins, nothing compiled), and of 1000×1000 (large enough for the compiled kernels, which
  compile);
- warm ``ilmshade hillshade`` against ``gdaldem hillshade -compute_edges`` at 1000² and 8000²,
  interleaved runs, medians and the ratio (``ilmshade.bench.peers_gdaldem``).

Run: ``.venv/bin/python benchmarks/startup.py [--runs N]`` (prints Markdown tables). Python may
write bytecode as on an ordinary install: with PYTHONDONTWRITEBYTECODE set, every run compiles
ilmshade's modules again (about 0.06 s more here).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
from pathlib import Path

from ilmshade.bench import Table, _ilmshade, _run, _terrain, _write_geotiff, machine, peers_gdaldem


def first_runs(runs: int) -> Table:
    table = Table("First run: `ilmshade shade`, empty JIT cache (s, wall, whole process)",
                  ["raster", "kernels", "runs", "median (s)", "min–max (s)", "target"])
    with tempfile.TemporaryDirectory() as tmp:
        for side, kernels, count, target in ((400, "numpy twins", runs, "≤ 4"), (1000, "compiled", 2, "—")):
            src = Path(tmp) / f"dem{side}.tif"
            _write_geotiff(src, _terrain(side))
            times = []
            for k in range(count):
                env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / f"cache-{side}-{k}"))
                args = _ilmshade() + ["shade", "-q", "--overwrite", str(src), str(Path(tmp) / "o.tif")]
                times.append(_run(args, env))
            table.rows.append([f"{side}×{side}", kernels, str(count), f"{statistics.median(times):.2f}",
                               f"{min(times):.2f}–{max(times):.2f}", target])
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    info = machine()
    print(f"Machine: {info['cpu']}, {info['cores']} cores; {info['date']}\n")
    print(first_runs(args.runs).markdown())
    print(peers_gdaldem(1000, repeats=2 * args.runs + 1).markdown())
    print(peers_gdaldem(8000, repeats=3).markdown())


if __name__ == "__main__":
    main()
