"""Reproducible speed and memory measurements: the paper's Tables 1 and 2, peers, scaling.

``ilmshade bench`` runs these and prints Markdown tables (and writes them with
``--output``). Every number is a median of several runs after a warm-up;
speed-ups are ratios against a baseline run in the same process, because the
machines these run on are shared and noisy. Nothing here is a test.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: The paper's Table 1 (ms, C#, Pentium 4 2.4 GHz): (n, D) → {L: ms}.
PAPER_TABLE1 = {
    (10_000, 4): {5: 47, 10: 63}, (40_000, 4): {5: 146, 10: 256},
    (90_000, 4): {5: 302, 10: 537}, (160_000, 4): {5: 559, 10: 985},
    (10_000, 8): {5: 84, 10: 127}, (40_000, 8): {5: 262, 10: 466},
    (90_000, 8): {5: 600, 10: 1112}, (160_000, 8): {5: 1115, 10: 2000},
}
#: The paper's Table 2 (ms): n → (Lambert, Lambert with ILM).
PAPER_TABLE2 = {10_000: (62, 63), 40_000: (246, 250), 90_000: (551, 560), 160_000: (994, 1000)}


@dataclass
class Table:
    """A titled table of rows, printed as Markdown."""

    title: str
    header: list[str]
    rows: list[list[object]] = field(default_factory=list)  # cells are printed with str()
    note: str = ""

    def markdown(self) -> str:
        lines = [f"### {self.title}", "", "| " + " | ".join(self.header) + " |",
                 "|" + "|".join("---" for _ in self.header) + "|"]
        lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in self.rows]
        if self.note:
            lines += ["", self.note]
        return "\n".join(lines) + "\n"


def median_time(fn, repeats: int = 5, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` in seconds, after ``warmup`` untimed calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def cpu_model() -> str:
    """The CPU's model name and widest vector unit, e.g. ``"AMD EPYC (AVX-512)"``."""
    cpu, flags = platform.processor() or platform.machine(), ""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            text = f.read()
    except OSError:
        return cpu
    for line in text.splitlines():
        if line.startswith("model name"):
            cpu = line.split(":", 1)[1].strip()
            break
    flags = "AVX-512" if "avx512f" in text else ("AVX2" if "avx2" in text else "")
    return f"{cpu} ({flags})" if flags else cpu


def machine() -> dict:
    """CPU model, cores, library versions and date: stated beside every table."""
    import numba
    import rasterio

    return {
        "date": _dt.date.today().isoformat(),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "rasterio": rasterio.__version__,
        "gdal": rasterio.__gdal_version__,
    }


def _terrain(side: int, seed: int = 11):
    from .datasets import mountains_and_valleys

    return mountains_and_valleys(side, seed=seed).z


def table1(sides=(100, 200, 300, 400), repeats: int = 5) -> Table:
    """The paper's Table 1: ILM build time for n = side² points, D ∈ {4, 8}, L ∈ {5, 10}."""
    from .ilm import intensity_level_map

    table = Table("Table 1 — ILM build time (ms)",
                  ["n points", "D", "L", "paper (C#, P4 2.4 GHz)", "ilmshade numba", "numpy reference",
                   "speed-up vs reference"])
    for d in (4, 8):
        for side in sides:
            z = _terrain(side)
            for L in (5, 10):
                # Sub-millisecond runs: many of them, or one busy moment moves the median.
                fast = median_time(lambda z=z, d=d, L=L: intensity_level_map(z, d, L),
                                   max(repeats, min(200, 4_000_000 // z.size)))
                ref = median_time(lambda z=z, d=d, L=L: intensity_level_map(z, d, L, backend="numpy"),
                                  max(3, repeats // 2))
                paper = PAPER_TABLE1.get((side * side, d), {}).get(L)
                table.rows.append([f"{side * side:,}", d, L, "—" if paper is None else paper,
                                   f"{fast * 1e3:.2f}", f"{ref * 1e3:.1f}", f"{ref / fast:.0f}×"])
    return table


def table2(sides=(100, 200, 300, 400), repeats: int = 15) -> Table:
    """The paper's Table 2 in 2-D: Lambert alone vs Lambert × a stored ILM, per frame."""
    from .ilm import intensity_level_map
    from .lighting import lambert, shade

    table = Table("Table 2 — lighting one frame, ILM precomputed (ms)",
                  ["n points", "paper Lambert", "paper with ILM", "ilmshade Lambert",
                   "ilmshade Lambert × ILM", "ratio with/without"])
    for side in sides:
        z = _terrain(side)
        ilm = intensity_level_map(z)
        plain = median_time(lambda z=z: lambert(z), repeats)
        with_ilm = median_time(lambda z=z, ilm=ilm: shade(z, ilm=ilm), repeats)
        paper = PAPER_TABLE2.get(side * side, ("—", "—"))
        table.rows.append([f"{side * side:,}", paper[0], paper[1], f"{plain * 1e3:.3f}",
                           f"{with_ilm * 1e3:.3f}", f"{with_ilm / plain:.2f}"])
    return table


def peers_rvt(sides=(1000, 2000, 4000), repeats: int = 3) -> Table:
    """ilmshade's ILM and sky-view factor against RVT's sky-view factor, 8 directions, radius 10 cells."""
    from .horizon import sky_view_factor
    from .ilm import intensity_level_map

    table = Table("Peers — ILM (D = 8, L = 10) and sky-view factor vs RVT sky-view factor "
                  "(8 directions, radius 10)",
                  ["n cells", "ilmshade ILM (ms)", "ilmshade SVF, RVT's rays (ms)",
                   "RVT sky_view_factor (ms)", "speed-up ILM", "speed-up SVF"])
    try:
        import rvt.vis
    except ImportError:
        table.note = ("RVT not installed: `pip install --no-deps rvt-py scipy` to include it.")
        return table
    for side in sides:
        z = _terrain(side)
        ours = median_time(lambda z=z: intensity_level_map(z, 8, 10), repeats)
        svf = median_time(lambda z=z: sky_view_factor(z, 8, 10, sampling="rvt"), repeats)
        theirs = median_time(lambda z=z: rvt.vis.sky_view_factor(
            z, 1.0, compute_svf=True, svf_n_dir=8, svf_r_max=10, svf_noise=0), max(1, repeats - 2),
            warmup=0)
        table.rows.append([f"{side * side:,}", f"{ours * 1e3:.0f}", f"{svf * 1e3:.0f}",
                           f"{theirs * 1e3:.0f}", f"{theirs / ours:.0f}×", f"{theirs / svf:.0f}×"])
    table.note = (f"rvt-py {_version('rvt-py')}. The SVF column is the same computation as RVT's "
                  "(its rays: radii in 1/3-cell steps rounded to whole cells; equal within 1e-3, "
                  "tests/test_horizon.py); RVT also pads the edge by reflection. The ILM does "
                  "comparable work per direction, not identical.")
    return table


def _version(dist: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "?"


def _write_geotiff(path: Path, z: np.ndarray) -> None:
    import rasterio
    from affine import Affine

    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1,
                       dtype="float32", crs="EPSG:32617", transform=Affine(10, 0, 5e5, 0, -10, 4e6),
                       tiled=True, compress="deflate", predictor=3) as dst:
        dst.write(z.astype(np.float32), 1)


def _run(args, env=None) -> float:
    start = time.perf_counter()
    subprocess.run(args, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def _ilmshade() -> list[str]:
    exe = shutil.which("ilmshade") or str(Path(sys.executable).with_name("ilmshade"))
    return [exe] if Path(exe).exists() else [sys.executable, "-m", "ilmshade.cli"]


def peers_gdaldem(side: int = 8000, repeats: int = 5) -> Table:
    """End to end from the command line: read, shade, write a Byte GeoTIFF, against gdaldem."""
    table = Table(f"Peers — command line on a {side}×{side} float32 GeoTIFF (s, read + shade + write)",
                  ["command", "median (s)", "ratio to gdaldem hillshade"])
    gdaldem = shutil.which("gdaldem")
    if gdaldem is None:
        table.note = "gdaldem not installed (apt-get install gdal-bin) — skipped."
        return table
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "dem.tif"
        _write_geotiff(src, _terrain(side, seed=2))
        out = Path(tmp) / "out.tif"
        commands = {
            "gdaldem hillshade -compute_edges": [gdaldem, "hillshade", "-q", "-compute_edges", str(src), str(out)],
            "ilmshade hillshade": _ilmshade() + ["hillshade", "-q", "--overwrite", str(src), str(out)],
            "ilmshade shade (its defaults)": _ilmshade() + ["shade", "-q", "--overwrite", str(src), str(out)],
        }
        times: dict[str, list[float]] = {name: [] for name in commands}
        for args in commands.values():  # warm-up: page cache, JIT cache
            _run(args)
            out.unlink(missing_ok=True)
        for _ in range(repeats):  # interleaved, so drift in machine load hits all alike
            for name, args in commands.items():
                times[name].append(_run(args))
                out.unlink(missing_ok=True)
    base = statistics.median(times["gdaldem hillshade -compute_edges"])
    for name, ts in times.items():
        med = statistics.median(ts)
        table.rows.append([f"`{name}`", f"{med:.2f}", f"{med / base:.2f}"])
    table.note = "gdaldem writes an uncompressed striped GeoTIFF; ilmshade a tiled DEFLATE one."
    return table


def scaling(sides=(100, 200, 400, 1000, 2000, 4000), levels=(5, 10, 20, 40), L_side: int = 1000,
            repeats: int = 5, rounds: int = 3):
    """ns per cell·direction·level against n (D = 8, L = 10) and against L (n = L_side²).

    Each row has the whole call (``intensity_level_map``: checks, plan, skip
    test and kernel) and the kernel alone (its inputs laid out once, outside
    the timing): the difference is the call's fixed set-up. The sweep runs
    ``rounds`` times and each number is the median over the rounds, so a busy
    spell on a shared machine moves one round, not the table.
    """
    from .ilm import intensity_level_map, ray_plan
    from .kernels.driver import kernel_call, kernel_work
    from .kernels.jit import threads_for

    def timed(z, L):
        many = max(repeats, min(200, 4_000_000 // z.size))  # small rasters: sub-ms runs, many of them
        whole = median_time(lambda: intensity_level_map(z, 8, L), many)
        plan = ray_plan(8, L)
        ones = np.ones(z.shape[0])
        with threads_for(kernel_work(z, plan)):
            run, _ = kernel_call(z, plan, ones, ones, 0, skip="auto")
            kernel = median_time(run, many)
        return whole, kernel

    terrains = {side: _terrain(side) for side in sides}
    terrains.setdefault(L_side, _terrain(L_side))
    cases = [("n", side, 10) for side in sides] + [("L", L_side, L) for L in levels]
    times: dict[tuple[str, int, int], list[tuple[float, float]]] = {case: [] for case in cases}
    for _ in range(rounds):
        for case in cases:
            times[case].append(timed(terrains[case[1]], case[2]))
    by_n: list[tuple[int, float, float]] = []
    by_L: list[tuple[int, float, float]] = []
    rows: list[list[object]] = []
    for against, side, L in cases:
        whole = statistics.median(t[0] for t in times[(against, side, L)])
        kernel = statistics.median(t[1] for t in times[(against, side, L)])
        steps = side * side * 8 * L
        row = (side * side if against == "n" else L, whole * 1e9 / steps, kernel * 1e9 / steps)
        (by_n if against == "n" else by_L).append(row)
        label = "n (L = 10)" if against == "n" else f"L (n = {L_side * L_side:,})"
        rows.append([label, f"{side * side:,}" if against == "n" else L, f"{row[1]:.3f}", f"{row[2]:.3f}",
                     f"{(whole - kernel) * 1e6:.0f}"])
    table = Table("Scaling — ns per cell·direction·level (D = 8)",
                  ["against", "value", "whole call", "kernel alone", "set-up (µs)"])
    table.rows += rows

    def spread(column):
        values = [row[column] for row in by_n + by_L]
        mid = statistics.median(values)
        return f"{min(values) / mid - 1:+.0%} .. {max(values) / mid - 1:+.0%}"

    table.note = (f"Spread around the median: whole call {spread(1)}, kernel alone {spread(2)}. "
                  "The set-up is the whole call's time less the kernel's; each number is the median "
                  f"of {rounds} round{'s' * (rounds != 1)} of the whole sweep.")
    return table, by_n, by_L


#: Arithmetic operations per ray step of each kernel's inner loop (every subtraction, product,
#: quotient, square root, absolute value, comparison, mask and select; loads and stores not
#: counted), for :func:`kernel_rates`' floor. The paired kernel does one step of two opposite
#: directions in 19, so 9.5 a step; the sky-view factor's inner loop is a difference, a quotient
#: and a maximum (its per-direction finish, 8 more per cell and direction, is left out).
KERNEL_OPS = {"height (paired)": 9.5, "height": 13, "angle": 17, "sky-view factor": 4}


def clock_ghz() -> float:
    """The CPU's clock from /proc/cpuinfo (``cpu MHz``; a VM reports its nominal one), GHz."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("cpu MHz"):
                    return float(line.split(":", 1)[1]) / 1000
    except OSError:
        pass
    return float("nan")


def kernel_rates(side: int = 1000, cases=((4, 10), (8, 10), (8, 40)), repeats: int = 5,
                 small: int = 400) -> Table:
    """G ray steps/s of each ray kernel per rule, D and L, on one thread and on every core, against a floor.

    The floor is what the arithmetic alone allows: vector lanes (16 float32 with
    AVX-512, 8 with AVX2) × cores × clock / :data:`KERNEL_OPS` of the rule, one
    vector instruction per cycle per core. The kernel alone runs (its inputs laid
    out once); one thread and all threads are interleaved, medians of
    ``repeats``. The last rows time a small grid (``small``², D = 8, L = 10)
    on the threads :func:`~ilmshade.kernels.jit.threads_for` gives it and on
    all of them, in the same process.
    """
    import numba

    from .ilm import ray_plan
    from .kernels import Mode
    from .kernels.driver import kernel_call
    from .kernels.jit import threads_for

    cores = numba.get_num_threads()
    lanes = 16 if "AVX-512" in cpu_model() else 8
    clock = clock_ghz()
    rules = {"height (paired)": (Mode.HEIGHT, True), "height": (Mode.HEIGHT, False),
             "angle": (Mode.ANGLE, False), "sky-view factor": (Mode.SKY_VIEW, False)}
    table = Table(f"Ray kernels — G steps/s ({side}×{side} float32; floor: {lanes} lanes × {cores} cores × "
                  f"{clock:.2f} GHz / ops per step)",
                  ["rule", "D", "L", "ops/step", "1 thread", f"{cores} threads", "floor", "of floor"])

    def rate(run, steps, threads):
        saved = numba.get_num_threads()
        numba.set_num_threads(threads)
        try:
            run()
            return steps / median_time(run, repeats, warmup=0) / 1e9
        finally:
            numba.set_num_threads(saved)

    z = _terrain(side)
    ones = np.ones(side)
    for name, (mode, paired) in rules.items():
        for d, L in cases:
            plan = ray_plan(d, L)
            run, _ = kernel_call(z, plan, ones, ones, mode, paired=paired)
            steps = z.size * d * L
            one, every = rate(run, steps, 1), rate(run, steps, cores)
            floor = lanes * cores * clock / KERNEL_OPS[name]
            table.rows.append([name, d, L, KERNEL_OPS[name], f"{one:.2f}", f"{every:.2f}", f"{floor:.1f}",
                               f"{max(one, every) / floor:.0%}"])
    z = _terrain(small)
    ones = np.ones(small)
    steps = z.size * 8 * 10
    for name in ("height (paired)", "angle"):
        mode, paired = rules[name]
        run, _ = kernel_call(z, ray_plan(8, 10), ones, ones, mode, paired=paired)
        with threads_for(steps):
            chosen = numba.get_num_threads()
        table.rows.append([f"{name}, {small}×{small}", 8, 10, KERNEL_OPS[name],
                           f"{rate(run, steps, chosen):.2f} ({chosen} chosen)", f"{rate(run, steps, cores):.2f}",
                           "—", "—"])
    table.note = ("The floor counts one vector instruction per cycle per core; a core that issues several "
                  "a cycle runs above it. A shared machine's second core is often busy: then the one-thread "
                  "column is the steadier.")
    return table


def scaling_plot(by_n, by_L, path, info: dict) -> Path:
    """The scaling table as a PNG: flat lines mean work grows linearly with n·D·L."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4), layout="constrained")
    left, right = fig.subplots(1, 2)
    for column, style, label in ((1, "o-", "whole call"), (2, "s--", "kernel alone")):
        left.semilogx([row[0] for row in by_n], [row[column] for row in by_n], style, label=label)
        right.plot([row[0] for row in by_L], [row[column] for row in by_L], style, label=label)
    left.set_xlabel("cells n (D = 8, L = 10)")
    right.set_xlabel("levels L (D = 8)")
    for ax in (left, right):
        ax.set_ylabel("ns per cell·direction·level")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(f"ILM cost per unit of work — {info['cpu']}, {info['cores']} cores, "
                 f"numba {info['numba']}, {info['date']}", fontsize=9)
    fig.savefig(path, dpi=100)
    return Path(path)


def skipping(repeats: int = 5, side: int = 1000) -> Table:
    """What skipping cells that nothing can occlude saves (SPEC §6, "reduce the test points")."""
    from .datasets import jacksboro_dem
    from .ilm import intensity_level_map
    from .kernels.driver import SKIP_MIN_FRACTION, SKIP_MIN_FRACTION_PAIRED, SKIP_SAMPLES, unoccluded_bound

    mountains = _terrain(side)
    terrains = {
        "USGS Jacksboro DEM (344×403)": jacksboro_dem().z,
        f"procedural mountains ({side}×{side})": mountains,
    }
    for sea in (0.5, 0.7, 0.9, 0.97):  # islands: a flat sea over that share of the terrain
        terrains[f"island, {sea:.0%} sea ({side}×{side})"] = np.maximum(
            mountains, np.float32(np.quantile(mountains, sea)))
    table = Table("Reduce the test points — skipping cells nothing can occlude (D = 8, L = 10)",
                  ["terrain", "rule", "cells skippable", "skip off (ms)", "skip on (ms)", "auto (ms)",
                   "saved by auto"])
    cases = [(name, z, "height") for name, z in terrains.items()]
    # The angle rule never takes the paired kernel: skipping competes with the ray kernel there.
    cases += [(name, z, "angle") for name, z in terrains.items() if "island" in name]
    for name, z, rule in cases:
        bound = unoccluded_bound(z, 10, True)
        share = float(np.mean(~(z < bound)))
        off = median_time(lambda z=z, rule=rule: intensity_level_map(z, 8, 10, rule=rule, skip=False), repeats)
        on = median_time(lambda z=z, rule=rule: intensity_level_map(z, 8, 10, rule=rule, skip=True), repeats)
        auto = median_time(lambda z=z, rule=rule: intensity_level_map(z, 8, 10, rule=rule, skip="auto"),
                           repeats)
        table.rows.append([name, rule, f"{share:.1%}", f"{off * 1e3:.1f}", f"{on * 1e3:.1f}",
                           f"{auto * 1e3:.1f}", f"{1 - auto / off:+.0%}"])
    table.note = ("A cell not lower than the highest cell of the square of radius L around it has "
                  f"ILM = 1; `auto` computes that bound only when a sample of up to {SKIP_SAMPLES} "
                  f"cells says at least {SKIP_MIN_FRACTION_PAIRED:.0%} of the cells qualify: skipping "
                  "needs the one-direction kernel, and these rays on these grids otherwise take the "
                  f"paired one, twice as fast ({SKIP_MIN_FRACTION:.0%} where that does not apply: "
                  "angle sectors, the angle rule, geographic rasters).")
    return table


_MEMORY_PROBE = r"""
import sys, numpy as np
from ilmshade import intensity_level_map
side = int(sys.argv[1])
def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) * 1024
z = np.random.default_rng(0).random((side, side), dtype=np.float32) * 1000
intensity_level_map(z[:64, :64], 8, 10)  # compile/load the kernels first
open("/proc/self/clear_refs", "w").write("5")  # reset the peak to the current RSS
base = status("VmRSS")
intensity_level_map(z, 8, 10, skip=True)
print(status("VmHWM") - base)
"""


def memory(side: int = 4000) -> Table:
    """Peak resident memory of computing the ILM, above the input, in units of the input's size."""
    table = Table(f"Memory — peak resident memory above the input while computing the ILM "
                  f"({side}×{side} float32, D = 8, L = 10, skipping on)",
                  ["input (MiB)", "peak above input (MiB)", "× input size", "target"])
    out = subprocess.run([sys.executable, "-c", _MEMORY_PROBE, str(side)], check=True,
                         capture_output=True, text=True)
    extra = int(out.stdout.split()[-1])
    size = side * side * 4
    table.rows.append([f"{size / 2**20:.0f}", f"{extra / 2**20:.0f}", f"{extra / size:.2f}", "< 4"])
    return table


def startup(repeats: int = 5) -> Table:
    """Start-up: `ilmshade --help`, and `ilmshade shade` on a 400×400 file cold and warm."""
    table = Table("Start-up (s, wall, whole process)", ["command", "median (s)", "target"])
    cli = _ilmshade()
    table.rows.append(["`ilmshade --help`", f"{statistics.median(_run(cli + ['--help']) for _ in range(repeats)):.2f}",
                       "< 0.5"])
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "dem.tif"
        _write_geotiff(src, _terrain(400))
        out = str(Path(tmp) / "out.tif")
        args = cli + ["shade", "-q", "--overwrite", str(src), out]
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "jit-cache"))
        cold = _run(args, env)  # empty JIT cache: compiles
        warm = statistics.median(_run(args, env) for _ in range(repeats))
    table.rows.append(["`ilmshade shade` 400×400, empty JIT cache (cold)", f"{cold:.2f}", "≤ 4"])
    table.rows.append(["`ilmshade shade` 400×400, second and later runs (warm)", f"{warm:.2f}", "< 1.5"])
    return table


def run_all(quick: bool = False, *, plot=None, echo=print) -> str:
    """Run the benchmarks, echo each table as it finishes, return the whole Markdown report."""
    info = machine()
    parts = [f"Machine: {info['cpu']}, {info['cores']} cores; Python {info['python']}, numpy "
             f"{info['numpy']}, numba {info['numba']}, rasterio {info['rasterio']} (GDAL "
             f"{info['gdal']}); {info['date']}. Medians of ≥ 5 runs after a warm-up.\n"]
    echo(parts[0])
    if quick:
        steps = [lambda: table1((50, 100), repeats=3), lambda: table2((50, 100), repeats=3),
                 lambda: peers_rvt((100,), repeats=1),
                 lambda: scaling((50, 100), (5, 10), L_side=100, repeats=3, rounds=1),
                 lambda: kernel_rates(200, ((8, 10),), repeats=3, small=100),
                 lambda: skipping(repeats=3, side=200)]
    else:
        steps = [table1, table2, peers_rvt, peers_gdaldem, scaling, kernel_rates, skipping, memory, startup]
    from .kernels.choice import using

    curves: list | None = None
    for step in steps:
        # The kernels' tables time the compiled kernels at every size (small ones would otherwise
        # run their numpy twins); the start-up table times the commands as users run them.
        with using("auto" if step is startup else "compiled"):
            table = step()
        if isinstance(table, tuple):  # scaling: the table and its two curves
            table, *curves = table
        text = table.markdown()
        echo(text)
        parts.append(text)
    if plot is not None:
        assert curves is not None  # scaling is one of the steps
        by_n, by_L = curves
        scaling_plot(by_n, by_L, plot, info)
    return "\n".join(parts)
