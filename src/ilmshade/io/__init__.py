"""Reading heightmaps and writing rasters, chosen by file extension.

- ``.npy``: NumPy arrays (:mod:`ilmshade.io.npy`).
- ``.png`` (and ``.jpg``, ``.bmp``, ``.gif``, ``.webp``): images via Pillow
  (:mod:`ilmshade.io.png`).
- anything else: any raster GDAL reads — GeoTIFF, ESRI ASCII grid ``.asc``,
  ``.img``, ``.vrt``, ... — via rasterio (:mod:`ilmshade.io.gdal_read`), always
  through :func:`~ilmshade.io.source.open_raster`, whole (:func:`read_heightmap`,
  :mod:`ilmshade.io.read`) or window by window (:mod:`ilmshade.tiled`).

Outputs are GeoTIFF (``.tif``/``.tiff``, :mod:`ilmshade.io.geotiff`), PNG or ``.npy``
by extension, or any GDAL raster driver that can create (``driver=``,
:mod:`ilmshade.io.formats`), always written atomically (:mod:`ilmshade.io.atomic`)
by :func:`write_raster` (:mod:`ilmshade.io.write`). Every reader checks the size in the
file's header against the available memory before allocating anything
(:mod:`ilmshade.io.limits`).

This module only hands on the public names. The format modules (and rasterio,
Pillow) are imported on first use, so ``import ilmshade.io`` stays cheap.
"""


from __future__ import annotations

from .atomic import atomic_output
from .content import RasterContent, warn_luminance
from .limits import check_fits_in_memory
from .read import PILLOW_SUFFIXES, read_heightmap
from .source import RasterSource, open_raster
from .write import (
    KINDS,
    OUTPUT_FORMATS,
    OUTPUT_TYPES,
    check_output_format,
    check_output_path,
    holds_float32,
    output_crs,
    output_format,
    write_raster,
)

__all__ = ["read_heightmap", "open_raster", "RasterSource", "write_raster", "check_output_path",
           "check_fits_in_memory", "output_format", "check_output_format", "holds_float32",
           "atomic_output", "OUTPUT_FORMATS", "KINDS", "OUTPUT_TYPES", "output_crs", "PILLOW_SUFFIXES",
           "RasterContent", "warn_luminance"]
