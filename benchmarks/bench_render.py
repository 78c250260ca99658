"""Table 2 of the paper, for the 3-D renderer: frame time with the ILM off and on.

For every mesh size n (grid points) it builds the procedural terrain, its ILM
(D = 8, L = 5), the mesh, uploads it, and then times frames of the same view
with the ILM off and on — interleaved, so both see the same machine load —
each frame waited for with ``ctx.finish()``; the median of ``--frames``
frames after ``--warmup``. Beside them: the paper's Table 2 (lighting time on
a Pentium 4, SPEC §7), the CPU per-vertex lighting time (the paper's own
measurement), and the one-off costs: ILM, mesh build, upload.

It draws through the same headless path as the command line and the tests
(:class:`ilmshade.render3d.offscreen.OffscreenRenderer`, EGL); the measuring
code is :func:`ilmshade.render3d.benchmark.table_2`.

Run::

    .venv/bin/python benchmarks/bench_render.py                       # n = 10k .. 16.8M
    .venv/bin/python benchmarks/bench_render.py --sides 100 200 --frames 30
    .venv/bin/python benchmarks/bench_render.py --lod-sides 8193       # tiled LOD beyond 4k × 4k

Prints a Markdown table (and ``--json FILE`` writes the numbers).
"""

from __future__ import annotations

import argparse
import json
import sys


def main(argv=None) -> int:
    from ilmshade.render3d.benchmark import table_2

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sides", type=int, nargs="*", default=[100, 200, 300, 400, 1000, 2048, 4096],
                        help="grid sides of the full-mesh rows (n = side²)")
    parser.add_argument("--lod-sides", type=int, nargs="*", default=[],
                        help="grid sides drawn in tiles with level of detail (e.g. 8193)")
    parser.add_argument("--frames", type=int, default=30, help="timed frames per setting (≥ 30)")
    parser.add_argument("--warmup", type=int, default=5)
    parser.add_argument("--size", type=int, nargs=2, default=(800, 600), metavar=("W", "H"))
    parser.add_argument("--samples", type=int, default=0, help="MSAA samples")
    parser.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    args = parser.parse_args(argv)

    report, info, rows = table_2(args.sides, args.lod_sides, frames=args.frames, warmup=args.warmup,
                                 size=tuple(args.size), samples=args.samples,
                                 echo=lambda line: print(line, file=sys.stderr, flush=True))
    print(report)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"machine": info, "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
