"""``ilmshade export``: time and size of the GLB for 1000² and 4000² terrains.

For every case it writes, on the procedural terrain
(:func:`ilmshade.datasets.mountains_and_valleys`, 30 m cells, float32 ``.npy``):

- the command, ``ilmshade export IN OUT.glb -q`` with its defaults (D = 8, ``-L auto``,
  the angle rule, contrast auto, vertex colours), timed as a whole process — start-up,
  reading, the ILM, the mesh, the baked colours and the write;
- the same work from Python, ``ilmshade.export_gltf`` (after one untimed warm-up call,
  so compiling is not timed);

and reports the median of ``--repeats`` runs of each, the GLB's size, its vertices and
triangles. The 4000² case is decimated with ``--max-vertices 1000000``.

Run::

    .venv/bin/python benchmarks/bench_export.py                    # 1000² and 4000²
    .venv/bin/python benchmarks/bench_export.py --sides 1000 --repeats 5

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

#: Sides decimated, and their vertex budget.
DECIMATED = {4000: 1_000_000}


def measure(side: int, repeats: int, folder: Path) -> dict:
    import numpy as np

    import ilmshade
    from ilmshade.bench import median_time
    from ilmshade.datasets import mountains_and_valleys
    from ilmshade.export.gltf import read_glb

    hm = mountains_and_valleys(side, seed=11)
    dem = folder / f"dem{side}.npy"
    np.save(dem, np.ascontiguousarray(hm.z, dtype=np.float32))
    out = folder / f"terrain{side}.glb"
    budget = DECIMATED.get(side)
    extra = ["--max-vertices", str(budget)] if budget else []
    command = [str(Path(sys.executable).with_name("ilmshade")), "export", str(dem), str(out), "--cellsize", "30",
               "30", "--overwrite", "-q", *extra]
    times = []
    subprocess.run(command, check=True)  # warm: the kernels compiled and cached
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(command, check=True)
        times.append(time.perf_counter() - start)
    size = out.stat().st_size
    doc, _ = read_glb(out.read_bytes())
    position = doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    vertices = doc["accessors"][position]["count"]
    triangles = doc["accessors"][doc["meshes"][0]["primitives"][0]["indices"]]["count"] // 3

    params = ilmshade.IlmParams(levels="auto", rule="angle")  # the command's defaults

    def python():
        ilmshade.export_gltf(hm, folder / "python.glb", params=params, contrast="auto", strength=0.85,
                             max_vertices=budget, overwrite=True)

    api = median_time(python, repeats=repeats, warmup=1)
    return {"side": side, "points": side * side, "max_vertices": budget, "vertices": vertices,
            "triangles": triangles, "bytes": size, "command_s": statistics.median(times), "python_s": api,
            "command_runs": times}


def table(rows: list[dict]) -> str:
    lines = ["| terrain | options | vertices | triangles | GLB size | `ilmshade export` (s) | `export_gltf` (s) |",
             "|---|---|---:|---:|---:|---:|---:|"]
    for r in rows:
        options = f"`--max-vertices {r['max_vertices']:,}`" if r["max_vertices"] else "defaults"
        lines.append(f"| {r['side']}² ({r['points']:,} points) | {options} | {r['vertices']:,} | "
                     f"{r['triangles']:,} | {r['bytes'] / 1e6:.1f} MB | {r['command_s']:.2f} | {r['python_s']:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sides", type=int, nargs="+", default=[1000, 4000])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    args = parser.parse_args(argv)
    from ilmshade.bench import cpu_model

    with tempfile.TemporaryDirectory(prefix="ilmshade-bench-export-") as folder:
        rows = [measure(side, args.repeats, Path(folder)) for side in args.sides]
    print(f"Median of {args.repeats} runs; {cpu_model()}, {os.cpu_count()} cores; "
          f"Python {sys.version.split()[0]}.\n")
    print(table(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
