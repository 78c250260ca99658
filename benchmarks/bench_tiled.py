"""Terrain beyond memory: wall time, cells per second and peak memory of tiled ``ilmshade shade``.

Measures, each as a separate ``ilmshade`` process (peak resident memory is the sum over the
process and its children — dask workers included — sampled every 50 ms):

1. a SIZE × SIZE float32 GeoTIFF (default 20,000², 1.6 GB of heights) through
   ``ilmshade shade --chunks CHUNKS`` (the streamed path), and through the in-memory path when
   that fits comfortably in this machine's memory;
2. the overhead of tiling against the in-memory path on a raster that fits (FIT × FIT);
3. the tiled path on a dask.distributed ``LocalCluster`` of 1 and of 2 worker processes on the
   FIT raster: end to end (``--scheduler local:N``, cluster start-up included) and on a cluster
   started beforehand (``--scheduler ADDRESS``, the tiles alone).

The streamed and in-memory outputs are compared cell for cell. Inputs are synthetic terrain
written window by window (so making them needs no memory either) and deleted at the end unless
``--keep``.

Usage::

    .venv/bin/python benchmarks/bench_tiled.py                 # the full measurement (minutes)
    .venv/bin/python benchmarks/bench_tiled.py --size 4096 --fit 2048 --chunks 512   # a quick look
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ILMSHADE = str(Path(sys.executable).with_name("ilmshade"))


def machine() -> dict:
    from ilmshade.bench import cpu_model

    cpu = cpu_model()
    import dask
    import distributed
    import numba
    import rasterio

    import ilmshade

    try:
        import psutil

        memory = f"{psutil.virtual_memory().total / 2**30:.1f} GiB"
    except ImportError:
        memory = "unknown"
    return {
        "date": datetime.date.today().isoformat(),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "memory": memory,
        "python": platform.python_version(),
        "versions": (f"ilmshade {ilmshade.__version__}, numpy {np.__version__}, numba {numba.__version__}, "
                     f"dask {dask.__version__}, distributed {distributed.__version__}, "
                     f"rasterio {rasterio.__version__} (GDAL {rasterio.__gdal_version__})"),
    }


def write_terrain(path: Path, size: int, *, block: int = 2048, seed: int = 1) -> float:
    """A synthetic float32 DEM of size² cells (ridges, valleys, pits, noise), written by windows."""
    import rasterio
    from affine import Affine
    from rasterio.crs import CRS
    from rasterio.windows import Window

    started = time.perf_counter()
    profile = dict(driver="GTiff", width=size, height=size, count=1, dtype="float32",
                   crs=CRS.from_epsg(32633), transform=Affine(1.0, 0, 400000.0, 0, -1.0, 6600000.0),
                   nodata=-9999.0, tiled=True, blockxsize=256, blockysize=256, compress="deflate",
                   predictor=3, bigtiff="if_safer")
    with rasterio.open(path, "w", **profile) as dst:
        for r0 in range(0, size, block):
            rows = min(block, size - r0)
            y = (r0 + np.arange(rows, dtype=np.float32))[:, None]
            for c0 in range(0, size, block):
                cols = min(block, size - c0)
                x = (c0 + np.arange(cols, dtype=np.float32))[None, :]
                rng = np.random.default_rng([seed, r0, c0])
                z = (300.0 * np.sin(x / 900.0) * np.cos(y / 1100.0)
                     + 80.0 * np.abs(np.sin((x + 0.7 * y) / 170.0))
                     + 25.0 * np.sin(x / 37.0) * np.sin(y / 41.0)
                     + rng.random((rows, cols), dtype=np.float32) * 3.0).astype(np.float32)
                dst.write(z, 1, window=Window(c0, r0, cols, rows))
    return time.perf_counter() - started


def measure(args: list[str], env=None) -> dict:
    """Run ``ilmshade ARGS``; wall time and peak resident memory of its process tree."""
    import psutil

    started = time.perf_counter()
    proc = subprocess.Popen([ILMSHADE, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env)
    peak = 0
    parent = psutil.Process(proc.pid)
    stop = threading.Event()

    def sample():
        nonlocal peak
        while not stop.is_set():
            try:
                procs = [parent] + parent.children(recursive=True)
                total = 0
                for p in procs:
                    try:
                        total += p.memory_info().rss
                    except psutil.Error:
                        pass
                peak = max(peak, total)
            except psutil.Error:
                pass
            stop.wait(0.05)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    out, err = proc.communicate()
    wall = time.perf_counter() - started
    stop.set()
    sampler.join()
    if proc.returncode != 0:
        raise SystemExit(f"ilmshade {' '.join(args)} failed ({proc.returncode}):\n{err.decode()}")
    return {"wall": wall, "peak": peak, "stdout": out.decode().strip()}


@contextlib.contextmanager
def started_cluster(workers: int):
    """A LocalCluster of worker processes, as ``--scheduler local:N`` makes, already running."""
    import logging

    from distributed import LocalCluster

    threads = str(max(1, (os.cpu_count() or 1) // workers))
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR,
                      env={"NUMBA_NUM_THREADS": threads, "OMP_NUM_THREADS": threads}) as cluster:
        yield cluster.scheduler_address


def same_cells(a: Path, b: Path) -> bool:
    import rasterio
    from rasterio.windows import Window

    with rasterio.open(a) as x, rasterio.open(b) as y:
        if (x.width, x.height, x.count) != (y.width, y.height, y.count):
            return False
        step = 2048
        for r0 in range(0, x.height, step):
            win = Window(0, r0, x.width, min(step, x.height - r0))
            if x.read(window=win).tobytes() != y.read(window=win).tobytes():
                return False
    return True


def row(label, size, result, note=""):
    cells = size * size
    return (f"| {label} | {size:,}² | {result['wall']:.1f} s | {cells / result['wall'] / 1e6:.2f} M | "
            f"{result['peak'] / 2**30:.2f} GiB | {note} |")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=20000, help="side of the large raster (default 20000)")
    parser.add_argument("--fit", type=int, default=8192,
                        help="side of the raster for the overhead and worker comparisons (default 8192)")
    parser.add_argument("--chunks", type=int, default=2048, help="tile side (default 2048)")
    parser.add_argument("--workdir", type=Path, default=None, help="where the rasters go (default a temp dir)")
    parser.add_argument("--keep", action="store_true", help="keep the rasters")
    parser.add_argument("--skip-large", action="store_true",
                        help="measure only the FIT raster (parts 2 and 3)")
    parser.add_argument("--skip-large-in-memory", action="store_true",
                        help="do not run the in-memory path on the large raster")
    parser.add_argument("--repeat", type=int, default=2, help="runs of each FIT measurement (best kept)")
    opts = parser.parse_args()

    from ilmshade.io.limits import format_bytes, processing_mode

    work = opts.workdir or Path(tempfile.mkdtemp(prefix="ilmshade-bench-", dir="."))
    work.mkdir(parents=True, exist_ok=True)
    need_disk = opts.size ** 2 * 4 * 2
    free = shutil.disk_usage(work).free
    if free < need_disk:
        raise SystemExit(f"{work}: {format_bytes(free)} free, the rasters need about {format_bytes(need_disk)}")
    info = machine()
    print(f"# bench_tiled — {info['date']}")
    print(f"machine: {info['cpu']}, {info['cores']} cores, {info['memory']} RAM; Python {info['python']}")
    print(f"versions: {info['versions']}")
    try:
        load = os.getloadavg()
        print(f"load average before: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    except OSError:
        pass
    print()

    rows = []
    try:
        big = work / f"dem_{opts.size}.tif"
        fit = work / f"dem_{opts.fit}.tif"
        if not opts.skip_large:
            t = write_terrain(big, opts.size)
            print(f"wrote {big.name} ({big.stat().st_size / 2**30:.2f} GiB on disk) in {t:.0f} s", flush=True)
        write_terrain(fit, opts.fit)

        def best(args, env=None):
            """The fastest of --repeat runs (this machine may be shared: the best is the least disturbed)."""
            runs = [measure(args, env) for _ in range(max(1, opts.repeat))]
            return min(runs, key=lambda r: r["wall"])

        # Warm the numba cache so no run pays for compiling.
        measure(["shade", str(fit), str(work / "warm.tif"), "--overwrite", "-q", "--chunks", "256"])

        # 1. The large raster, streamed, and in memory where it fits comfortably.
        if not opts.skip_large:
            streamed = work / "big_streamed.tif"
            res = best(["shade", str(big), str(streamed), "-q", "--overwrite", "--chunks", str(opts.chunks)])
            rows.append(row(f"streamed, --chunks {opts.chunks}", opts.size, res, "2 threads"))
            print(rows[-1], flush=True)
            mode, need, available = processing_mode(opts.size, opts.size)
            if not opts.skip_large_in_memory and (available is None or need < 0.8 * available):
                memory = work / "big_memory.tif"
                res_m = measure(["shade", str(big), str(memory), "-q"],
                                env={**os.environ, "ILMSHADE_MEMORY_LIMIT": str(max(need * 2 + 1, available or 0))})
                identical = same_cells(streamed, memory)
                rows.append(row("in memory", opts.size, res_m, f"identical to streamed: {identical}"))
                print(rows[-1], flush=True)
                memory.unlink()
            else:
                rows.append(f"| in memory | {opts.size:,}² | — | — | — | needs about {format_bytes(need)}, "
                            f"not run |")
            streamed.unlink()

        # 2. Tiling overhead on a raster that fits.
        #    The two runs alternate, so a neighbour's load on a shared machine hits both alike;
        #    the table shows the fastest run of each and the median of the ratios.
        out_m, out_s = work / "fit_memory.tif", work / "fit_streamed.tif"
        runs_m, runs_s = [], []
        for _ in range(max(3, opts.repeat)):
            runs_m.append(measure(["shade", str(fit), str(out_m), "-q", "--overwrite"]))
            runs_s.append(measure(["shade", str(fit), str(out_s), "-q", "--overwrite", "--chunks",
                                   str(opts.chunks)]))
        res_m = min(runs_m, key=lambda r: r["wall"])
        res_s = min(runs_s, key=lambda r: r["wall"])
        ratios = sorted(s_["wall"] / m_["wall"] for s_, m_ in zip(runs_s, runs_m))
        identical = same_cells(out_s, out_m)
        rows.append(row("in memory", opts.fit, res_m, f"fastest of {len(runs_m)}"))
        rows.append(row(f"streamed, --chunks {opts.chunks}", opts.fit, res_s,
                        f"fastest of {len(runs_s)}; tiling overhead {100 * (res_s['wall'] / res_m['wall'] - 1):+.0f}% "
                        f"(fastest vs fastest), {100 * (ratios[len(ratios) // 2] - 1):+.0f}% (median of "
                        f"paired runs); identical: {identical}"))
        print(rows[-2] + "\n" + rows[-1], flush=True)

        # 3. 1 vs 2 workers of a LocalCluster (worker processes). End to end with --scheduler
        #    local:N (cluster start-up included), and on a cluster started beforehand
        #    (--scheduler ADDRESS: the tiles alone).
        walls = {}
        for n in (1, 2):
            res = best(["shade", str(fit), str(out_s), "-q", "--overwrite", "--chunks", str(opts.chunks),
                        "--scheduler", f"local:{n}"])
            walls[f"local:{n}"] = res["wall"]
            note = "" if n == 1 else (f"speed-up {walls['local:1'] / res['wall']:.2f}× vs 1 worker; "
                                      f"identical: {same_cells(out_s, out_m)}")
            rows.append(row(f"--scheduler local:{n} (start-up included)", opts.fit, res, note))
            print(rows[-1], flush=True)
        for n in (1, 2):
            with started_cluster(n) as address:
                res = best(["shade", str(fit), str(out_s), "-q", "--overwrite", "--chunks",
                            str(opts.chunks), "--scheduler", address])
            walls[f"running:{n}"] = res["wall"]
            note = "peak RSS: the ilmshade process only" if n == 1 else (
                f"speed-up {walls['running:1'] / res['wall']:.2f}× vs 1 worker; "
                f"identical: {same_cells(out_s, out_m)}")
            rows.append(row(f"running LocalCluster, {n} worker{'s' * (n > 1)}", opts.fit, res, note))
            print(rows[-1], flush=True)
    finally:
        if not opts.keep:
            shutil.rmtree(work, ignore_errors=True)

    print()
    print("| run | raster | wall | cells/s | peak RSS (process tree) | notes |")
    print("|---|---|---|---|---|---|")
    for line in rows:
        print(line)


if __name__ == "__main__":
    main()
