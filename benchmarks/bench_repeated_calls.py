"""Repeated library calls in a fresh process: the numbers of issue 24's "library calls reach compiled speed".

Each run starts a fresh interpreter with the default kernel choice (``"auto"``), calls
``intensity_level_map`` on n = side² cells (D = 8, L = 10, the default angle rule) ``--calls``
times, and times each call and which form of the ray kernels ran (``kernels.choice.last_choice``);
then it times the numpy reference (``backend="numpy"``) in the same process. The table has, per
call, the median over the runs and the speed-up against the reference's median. Goal: ≥ 30× the
reference from the third call on at 160k cells.

Run: ``.venv/bin/python benchmarks/bench_repeated_calls.py [--runs N] [--calls K] [--side S]``
(prints a Markdown table). The numba cache is the usual one: run any ILM once beforehand so that
the compiled kernels load rather than compile (the first run on a machine compiles them, which
the table would show as a slow second call).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

from ilmshade.bench import Table, machine

_PROBE = r"""
import json, sys, time
side, calls = int(sys.argv[1]), int(sys.argv[2])
start = time.perf_counter()
from ilmshade import intensity_level_map
from ilmshade.datasets import mountains_and_valleys
from ilmshade.kernels import choice
z = mountains_and_valleys(side, seed=11).z
imported = time.perf_counter() - start
times, kinds = [], []
for _ in range(calls):
    t = time.perf_counter()
    intensity_level_map(z, 8, 10)
    times.append(time.perf_counter() - t)
    kinds.append(getattr(choice, "last_choice", lambda family: "?")("rays"))
reference = []
for _ in range(3):
    t = time.perf_counter()
    intensity_level_map(z, 8, 10, backend="numpy")
    reference.append(time.perf_counter() - t)
print(json.dumps({"times": times, "kinds": kinds, "reference": reference, "imported": imported}))
"""


def repeated_calls(side: int = 400, calls: int = 8, runs: int = 5) -> Table:
    """Per call of a fresh process's loop: median time, the form that ran, × the numpy reference."""
    results = []
    for _ in range(runs):
        out = subprocess.run([sys.executable, "-c", _PROBE, str(side), str(calls)], check=True,
                             capture_output=True, text=True)
        results.append(json.loads(out.stdout.strip().splitlines()[-1]))
    reference = statistics.median(t for r in results for t in r["reference"])
    table = Table(f"Repeated `intensity_level_map` calls in a fresh process ({side}×{side} = {side * side:,} "
                  "cells, D = 8, L = 10, default kernel choice)",
                  ["call", "form (all runs)", "median (ms)", "min–max (ms)", "× numpy reference"])
    for k in range(calls):
        times = [r["times"][k] for r in results]
        kinds = sorted({r["kinds"][k] for r in results})
        median = statistics.median(times)
        table.rows.append([k + 1, ", ".join(kinds), f"{median * 1e3:.1f}",
                           f"{min(times) * 1e3:.1f}–{max(times) * 1e3:.1f}", f"{reference / median:.1f}×"])
    table.note = (f"numpy reference (`backend=\"numpy\"`, the same process): {reference * 1e3:.0f} ms, median of "
                  f"{3 * runs}; {runs} fresh processes; importing ilmshade and making the terrain: "
                  f"{statistics.median(r['imported'] for r in results):.2f} s (not in the table).")
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--calls", type=int, default=8)
    parser.add_argument("--side", type=int, default=400)
    args = parser.parse_args()
    info = machine()
    print(f"Machine: {info['cpu']}, {info['cores']} cores; numpy {info['numpy']}, numba {info['numba']}; "
          f"{info['date']}.\n")
    print(repeated_calls(args.side, args.calls, args.runs).markdown())


if __name__ == "__main__":
    main()
