"""Sky-view factor + positive openness against RVT's, 16 directions, radius 10 cells.

For every side it times, in the same run and on the same terrain
(:func:`ilmshade.datasets.mountains_and_valleys`, float32):

- ilmshade's both-at-once (:func:`ilmshade.horizon.sky_view_and_openness`, one
  walk of the rays, RVT's rays: ``sampling="rvt"``), and the two one after
  the other (``sky_view_factor`` then ``positive_openness``);
- RVT's ``rvt.vis.sky_view_factor(compute_svf=True, compute_opns=True,
  svf_n_dir=16, svf_r_max=10, svf_noise=0)``.

The median of ``--repeats`` runs each (ilmshade after one untimed warm-up
call, so compiling is not timed; RVT with none: it compiles nothing). The
two compute the same numbers within 1e-3 (tests/test_cli_horizon.py).

Run::

    .venv/bin/python benchmarks/bench_horizon.py                  # 1000² and 4000²
    .venv/bin/python benchmarks/bench_horizon.py --sides 1000 --repeats 5

Prints a Markdown table (``--json FILE`` writes the numbers too).
"""

from __future__ import annotations

import argparse
import json
import os
import sys


def measure(side: int, repeats: int) -> dict:
    import numpy as np
    import rvt.vis

    from ilmshade.bench import median_time
    from ilmshade.datasets import mountains_and_valleys
    from ilmshade.horizon import positive_openness, sky_view_and_openness, sky_view_factor

    z = np.ascontiguousarray(mountains_and_valleys(side, seed=11).z, dtype=np.float32)
    both = median_time(lambda: sky_view_and_openness(z, 16, 10, sampling="rvt"), repeats)
    apart = median_time(lambda: (sky_view_factor(z, 16, 10, sampling="rvt"),
                                 positive_openness(z, 16, 10, sampling="rvt")), repeats)
    theirs = median_time(lambda: rvt.vis.sky_view_factor(z, 1.0, compute_svf=True, compute_opns=True,
                                                         svf_n_dir=16, svf_r_max=10, svf_noise=0),
                         repeats, warmup=0)
    return {"side": side, "ilmshade_both_s": both, "ilmshade_apart_s": apart, "rvt_s": theirs,
            "ratio": theirs / both}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sides", type=int, nargs="*", default=[1000, 4000])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", default=None, metavar="FILE")
    args = parser.parse_args(argv)
    try:
        import rvt.vis  # noqa: F401
    except ImportError:
        print("RVT is not installed: `pip install --no-deps rvt-py scipy` to compare with it", file=sys.stderr)
        return 1
    import numba

    rows = [measure(side, args.repeats) for side in args.sides]
    print(f"SVF + openness, 16 directions, radius 10 cells; median of {args.repeats}; "
          f"{numba.get_num_threads()} numba threads, {os.cpu_count()} CPUs\n")
    print("| cells | ilmshade both, one pass (s) | ilmshade svf then openness (s) | RVT (s) | RVT / ilmshade |")
    print("|---|---|---|---|---|")
    for row in rows:
        print(f"| {row['side']}² | {row['ilmshade_both_s']:.3f} | {row['ilmshade_apart_s']:.3f} | "
              f"{row['rvt_s']:.2f} | {row['ratio']:.1f}× |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
