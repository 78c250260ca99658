"""Terrain beyond memory: the ILM, Lambert and shading tile by tile.

The ILM of a cell depends only on the cells within L steps of it, and Horn's
normal only on its 3×3 window, so a tile computed with a halo of L cells
(1 for Lambert) around it equals, cell for cell and bit for bit, the same
cells of the whole-raster result. Every window therefore runs the in-memory
function (:class:`~ilmshade.tiled.product.WindowProduct`) and keeps the inner
part; no formula is written twice. This package imports the in-memory core
and :mod:`ilmshade.io`; nothing below it imports it.

- :mod:`~ilmshade.tiled.product` — what a window computes.
- :mod:`~ilmshade.tiled.lazy` — dask arrays and xarray DataArrays, lazily
  (:func:`dask.array.map_overlap`), the input's type and coordinates kept;
  what :mod:`ilmshade.api` hands them to.
- :mod:`~ilmshade.tiled.stream` — a GDAL raster read window by window and
  written into one GeoTIFF as tiles finish (``--chunks N``).
- :mod:`~ilmshade.tiled.runners` — where tiles run: local threads, a local
  dask cluster, a dask scheduler.

Grid edges. Tiles overlap with ``boundary="none"``: a window never reaches
past the grid, so where a tile touches the grid's edge the kernels see the
real edge and apply their own rule (SPEC §2: a level outside the grid
contributes nothing; SPEC §3: a missing window cell takes the nearest
in-grid cell). Padding instead would need NaN for the ILM but edge values for
Horn; with no padding one halo serves both, and the edge is by construction
the in-memory edge. Per-row cell sizes (geographic rasters) are sliced for
each window's rows, so a tile far north has its own dx.

dask, xarray and dask.distributed are imported only when used.
"""

from __future__ import annotations

import importlib

#: Public name → the module of this package that holds it, imported on first use: the
#: lazy arrays need neither rasterio nor the runners.
_EXPORTS = {
    "WindowProduct": "product",
    "open_runner": "runners", "parse_scheduler": "runners", "LOCAL_THREADS": "runners",
    "DEFAULT_CHUNKS": "stream", "StreamSummary": "stream", "Tile": "stream", "check_tiles_fit": "stream",
    "fitting_chunks": "stream", "plan_tiles": "stream", "raster_statistics": "stream",
    "stream_raster": "stream", "stream_together": "stream",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'ilmshade.tiled' has no attribute {name!r}") from None
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)


def __dir__():
    return __all__
