"""A synthetic float32 tiled GeoTIFF of SIZE × SIZE cells, written band by band (little memory).

Ridges, valleys and small-scale roughness on 10 m cells (EPSG:32633), uncompressed and tiled
256 × 256 like a large DEM: the input of benchmarks/bench_memory.py.

Usage::

    .venv/bin/python benchmarks/synthetic_dem.py 8000 /tmp/dem8000.tif
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def write_dem(size: int, path: Path, *, seed: int = 1) -> Path:
    """Write the DEM (rows of 256 at a time) and return its path."""
    import rasterio
    from affine import Affine
    from rasterio.windows import Window

    rng = np.random.default_rng(seed)
    cols = np.arange(size, dtype=np.float64)
    profile = dict(driver="GTiff", width=size, height=size, count=1, dtype="float32", crs="EPSG:32633",
                   transform=Affine(10.0, 0, 4e5, 0, -10.0, 5e6), nodata=-9999.0, tiled=True,
                   blockxsize=256, blockysize=256, BIGTIFF="IF_SAFER")
    with rasterio.open(path, "w", **profile) as dst:
        for r0 in range(0, size, 256):
            rows = np.arange(r0, min(size, r0 + 256), dtype=np.float64)[:, None]
            z = (400 * np.sin(cols / 700.0) * np.cos(rows / 530.0)
                 + 120 * np.sin(cols / 97.0 + rows / 151.0)
                 + 30 * np.cos(cols / 23.0 - rows / 31.0)
                 + rng.normal(0.0, 1.5, (rows.shape[0], size)))
            dst.write(z.astype(np.float32), 1, window=Window(0, r0, size, rows.shape[0]))
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("size", type=int)
    parser.add_argument("path", type=Path)
    args = parser.parse_args()
    write_dem(args.size, args.path)


if __name__ == "__main__":
    main()
