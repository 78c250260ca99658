"""Sparse sampling of long rays: its cost and its accuracy against sampling every level.

For every L (and for the multi-scale ILM of several scales) on a SIZE × SIZE procedural terrain
with D directions, measures the ILM twice — ``sampling="every"`` (exact: every level 1..L) and
``sampling="sparse"`` (every level up to 16, then levels growing by ×1.2, each standing for its
neighbours' weights) — and reports:

- the samples per ray K of each (``ray_plan(...).samples``);
- the median wall time of each, and the time per cell·direction·sample;
- how far the sparse ILM is from the exact one: the largest and the mean absolute difference,
  the mean (signed) difference, and the correlation of the two maps; beside them the exact
  map's mean darkening 1 − ILM, for scale.

Times are medians of ``--repeats`` runs after a warm-up, skipping of unoccludable cells off (so
every run does the same work). Nothing here is a test.

Usage::

    .venv/bin/python benchmarks/multiscale.py                       # 2000², D = 16 (minutes)
    .venv/bin/python benchmarks/multiscale.py --size 500 --levels 20 80 --repeats 3   # a quick look
    .venv/bin/python benchmarks/multiscale.py --output table.md     # also write the Markdown

Prints a Markdown table, with the machine, library versions and date above it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ilmshade.bench import Table, machine, median_time
from ilmshade.datasets import mountains_and_valleys
from ilmshade.ilm import intensity_level_map, ray_plan


def compare(z: np.ndarray, directions: int, levels, repeats: int) -> list[str]:
    """One table row: exact against sparse sampling for one L or one set of scales."""
    cells = z.size
    row = [", ".join(map(str, levels)) if isinstance(levels, tuple) else str(levels)]
    samples, times, maps = {}, {}, {}
    for sampling in ("every", "sparse"):
        samples[sampling] = ray_plan(directions, levels, sampling=sampling).samples

        def run(sampling=sampling):
            maps[sampling] = intensity_level_map(z, directions, levels, sampling=sampling,
                                                 skip=False)

        times[sampling] = median_time(run, repeats)
    exact = maps["every"].astype(np.float64)
    sparse = maps["sparse"].astype(np.float64)
    difference = sparse - exact
    correlation = float(np.corrcoef(exact.ravel(), sparse.ravel())[0, 1])
    ns = {s: times[s] * 1e9 / (cells * directions * samples[s]) for s in times}
    row += [f"{samples['every']} / {samples['sparse']}",
            f"{times['every'] * 1e3:.0f}", f"{times['sparse'] * 1e3:.0f}",
            f"{times['every'] / times['sparse']:.1f}×",
            f"{ns['every']:.3f} / {ns['sparse']:.3f}",
            f"{np.abs(difference).max():.4f}", f"{np.abs(difference).mean():.4f}",
            f"{difference.mean():+.4f}", f"{(1.0 - exact).mean():.4f}", f"{correlation:.5f}"]
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=2000, help="terrain side, cells (default 2000)")
    parser.add_argument("--directions", "-D", type=int, default=16, help="D (default 16)")
    parser.add_argument("--levels", "-L", type=int, nargs="+", default=[20, 40, 80, 160, 320],
                        help="the single L to measure (default 20 40 80 160 320)")
    parser.add_argument("--scales", default="5,20,80",
                        help="scales of the multi-scale row, comma-separated ('' for none)")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per median (default 5)")
    parser.add_argument("--output", type=Path, help="also write the Markdown to this file")
    args = parser.parse_args(argv)

    info = machine()
    header = (f"Machine: {info['cpu']}, {info['cores']} cores; Python {info['python']}, numpy "
              f"{info['numpy']}, numba {info['numba']}; {info['date']}. Medians of "
              f"{args.repeats} runs after a warm-up.\n")
    print(header, flush=True)
    z = mountains_and_valleys(args.size, seed=11).z
    table = Table(f"Sparse against exact sampling — {args.size}×{args.size} procedural terrain, "
                  f"D = {args.directions}",
                  ["L", "samples per ray (exact / sparse)", "exact (ms)", "sparse (ms)",
                   "speed-up", "ns per cell·direction·sample (exact / sparse)",
                   "max abs. difference", "mean abs. difference", "mean difference",
                   "mean 1 − ILM (exact)", "correlation"])
    runs: list = list(args.levels)
    if args.scales.strip():
        runs.append(tuple(int(part) for part in args.scales.split(",")))
    for levels in runs:
        table.rows.append(compare(z, args.directions, levels, args.repeats))
        print(f"  done L = {table.rows[-1][0]}", file=sys.stderr, flush=True)
    table.note = ("Differences are of the ILM (0..1), sparse minus exact, over every cell; "
                  "\"mean 1 − ILM\" is the exact map's mean darkening, for scale. Skipping of "
                  "unoccludable cells off.")
    text = header + "\n" + table.markdown()
    print(table.markdown())
    if args.output is not None:
        args.output.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
