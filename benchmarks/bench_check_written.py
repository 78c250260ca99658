"""What the check before publishing costs a GDAL driver's output, against the write itself.

For each driver (HFA, ENVI, netCDF by default) a float32 raster of ``--side``² cells (the lidar
DEM of ../shared/data tiled, nodata holes included, or the procedural terrain) is written by
GDAL's CreateCopy as ``ilmshade.io.formats.write`` does, then checked by
:func:`ilmshade.io.formats.check_written` (every cell read back and compared, the georeference
compared). Reports the fastest and slowest of ``--repeats`` runs of each.

Run::

    .venv/bin/python benchmarks/bench_check_written.py
    .venv/bin/python benchmarks/bench_check_written.py --side 3000 --repeats 5 --drivers HFA,ENVI
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from ilmshade.io import formats

SUFFIX = {"HFA": ".img", "ENVI": ".envi", "netCDF": ".nc", "EHdr": ".bil"}
LIDAR = Path(__file__).resolve().parents[2] / "shared" / "data" / "lidar_1m_nodata.tif"


def _terrain(side: int):
    from affine import Affine
    from rasterio.crs import CRS

    if LIDAR.exists():
        from ilmshade.io import read_heightmap

        hm = read_heightmap(LIDAR)
        reps = -(-side // min(hm.shape))
        z = np.tile(hm.z, (reps, reps))[:side, :side].astype(np.float32)
        return z, hm.file_transform, hm.crs
    from ilmshade.datasets import mountains_and_valleys

    z = mountains_and_valleys(side, seed=1).astype(np.float32)
    return z, Affine(30.0, 0.0, 500000.0, 0.0, -30.0, 4000000.0), CRS.from_epsg(32633)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--side", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--drivers", default="HFA,ENVI,netCDF")
    args = parser.parse_args()
    z, transform, crs = _terrain(args.side)
    print(f"| driver | {args.side}² float32: write (s) | check (s) |\n|---|---|---|")
    with tempfile.TemporaryDirectory(prefix="ilmshade-bench-") as folder:
        for driver in args.drivers.split(","):
            path = str(Path(folder) / f"out{SUFFIX.get(driver, '')}")
            writes, checks = [], []
            for _ in range(args.repeats):
                started = time.perf_counter()
                mem = formats.memory_copy([z], dtype="float32", nodata=float("nan"), transform=transform,
                                          crs=crs, colorinterp=None)
                formats._copy_or_refuse(mem, path, driver, None, path, "float32")
                formats.delete_memory_copy(mem)
                written = time.perf_counter()
                formats.check_written(path, [z], transform=transform, crs=crs, driver=driver, name=path)
                checks.append(time.perf_counter() - written)
                writes.append(written - started)
            print(f"| {driver} | {min(writes):.2f}–{max(writes):.2f} | {min(checks):.2f}–{max(checks):.2f} |")


if __name__ == "__main__":
    main()
