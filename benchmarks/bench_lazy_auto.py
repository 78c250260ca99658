"""``shade(dask_array, look="map")`` (contrast "auto"): time to build, time to compute, peak memory.

A synthetic SIZE × SIZE DEM (benchmarks/synthetic_dem.py) is read into numpy, wrapped with
``dask.array.from_array`` in CHUNKS-cell blocks, and shaded with the map look (four scales, each
with its own "auto" stretch). Building must compute nothing (lazy); computing runs the two dask
stages. Peak resident memory is sampled every 50 ms (psutil) over the whole process.

Usage::

    .venv/bin/python benchmarks/bench_lazy_auto.py --size 6000
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from synthetic_dem import write_dem  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=6000)
    parser.add_argument("--chunks", type=int, default=2048)
    args = parser.parse_args()

    import dask.array as da
    import psutil
    import rasterio

    import ilmshade

    process, peak, done = psutil.Process(), [0], threading.Event()

    def sample():
        while not done.is_set():
            peak[0] = max(peak[0], process.memory_info().rss)
            time.sleep(0.05)

    threading.Thread(target=sample, daemon=True).start()
    with tempfile.TemporaryDirectory() as folder:
        path = write_dem(args.size, Path(folder) / "dem.tif")
        with rasterio.open(path) as src:
            z = src.read(1)
    heights = da.from_array(z, chunks=args.chunks)
    started = time.perf_counter()
    lazy = ilmshade.shade(heights, look="map")
    built = time.perf_counter()
    result = lazy.compute()
    computed = time.perf_counter()
    done.set()
    print(f"{args.size}², chunks {args.chunks}: built in {built - started:.2f} s, computed in "
          f"{computed - built:.1f} s, peak {peak[0] / 2**20:.0f} MiB (heights {z.nbytes / 2**20:.0f} MiB, "
          f"result {result.nbytes / 2**20:.0f} MiB)")


if __name__ == "__main__":
    main()
