"""Terrain beyond memory: the ILM, Lambert and shading tile by tile.

The ILM of a cell depends only on the cells within L steps of it, and Horn's
normal only on its 3×3 window, so a tile computed with a halo of L cells
(1 for Lambert) around it equals, cell for cell and bit for bit, the same
cells of the whole-raster result. Everything here therefore runs the
in-memory functions (:func:`ilmshade.ilm.intensity_level_map`,
:func:`ilmshade.lighting.lambert`, :func:`~ilmshade.lighting.shade`) on
windows with their halo and keeps the inner part; no formula is written twice.

Two ways in:

- **Lazy arrays.** A dask array or an xarray ``DataArray`` (for example
  opened with ``rioxarray.open_rasterio(path, chunks=...)``) given to
  ``intensity_level_map``, ``lambert`` or ``shade`` comes here and gets a
  lazy result built with :func:`dask.array.map_overlap` (halo L, or 1 for
  Lambert), with the input's coordinates, CRS and attributes.
- **Streaming.** :func:`stream_raster` reads windows of a GDAL raster with
  their halo and writes each finished window into a tiled, compressed
  GeoTIFF (optionally a Cloud-Optimized GeoTIFF), on local threads or on a
  dask.distributed cluster (:func:`open_runner`). Memory stays bounded by a
  few tiles whatever the raster's size. This is what ``ilmshade ilm|shade
  --chunks N`` runs.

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

import contextlib
import dataclasses
import functools
import math
import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import IlmshadeError, OutputError, RasterReadError
from .io.source import RasterSource
from .params import IlmParams, resolve_params
from .terrain import flip_grid, flip_transform, orientation

__all__ = [
    "is_lazy",
    "intensity_level_map",
    "lambert",
    "shade",
    "WindowProduct",
    "Tile",
    "plan_tiles",
    "stream_raster",
    "raster_statistics",
    "open_runner",
    "parse_scheduler",
    "StreamSummary",
    "DEFAULT_CHUNKS",
]

#: Tile side of streamed rasters when ``--chunks`` is not given.
DEFAULT_CHUNKS = 2048

#: Tiles computed at once on local threads, each thread's kernels using its
#: share of the cores. Two tiles at once overlap one tile's reading (GDAL) and
#: its output's compression with the other's kernels, and keep memory at a few
#: tiles.
LOCAL_THREADS = 2

#: Seconds to wait for a dask scheduler to answer.
SCHEDULER_TIMEOUT_S = 5

#: Tasks kept queued per worker thread, so workers never wait and results never pile up.
QUEUE_PER_SLOT = 2



# --------------------------------------------------------------------------------------------
# What a window computes
# --------------------------------------------------------------------------------------------

def is_lazy(z) -> bool:
    """Whether ``z`` is a dask array or an xarray DataArray (handled here, not in memory).

    Imports neither library: an object of theirs exists only if they are loaded.

    Examples
    --------
    >>> is_lazy(np.zeros((2, 2)))
    False
    """
    dask_array = sys.modules.get("dask.array")
    if dask_array is not None and isinstance(z, dask_array.Array):
        return True
    xarray = sys.modules.get("xarray")
    return xarray is not None and isinstance(z, xarray.DataArray)


_KERNEL_LOCK = threading.Lock()


@contextlib.contextmanager
def _kernel_guard():
    """Serialise kernel calls where numba's threading layer is not thread-safe.

    numba's ``workqueue`` layer (used where neither OpenMP nor TBB is
    available) aborts when two threads run parallel kernels at once; the
    ``omp`` and ``tbb`` layers are thread-safe. The layer is known only after
    the first parallel call, which is therefore serialised too.
    """
    try:
        import numba

        layer = numba.threading_layer()
    except (ImportError, ValueError):  # not chosen yet
        layer = None
    if layer in ("omp", "tbb"):
        yield
        return
    with _KERNEL_LOCK:
        yield


@dataclass(frozen=True)
class WindowProduct:
    """What is computed on every window: the ILM, Lambert, or Lambert × ILM (gray or in colour).

    Calling it on a window of heights runs the in-memory function of
    :mod:`ilmshade.ilm` / :mod:`ilmshade.lighting` on it, with the window's
    per-row cell sizes. Picklable, so it travels to dask workers.

    Parameters
    ----------
    kind : {"ilm", "lambert", "shade"}
        What to compute.
    ilm : IlmParams
        The ILM's parameters (:class:`ilmshade.params.IlmParams`).
    backend : {"numba", "numpy"}
        The ILM backend (see :func:`ilmshade.ilm.intensity_level_map`).
    azimuth, altitude, strength
        Light parameters (see :func:`ilmshade.lighting.shade`).
    z_factor : float
        Vertical exaggeration applied to the heights first.
    ramp : ColorRamp, optional
        For ``kind="shade"``: colour by height (``shade_color``); percentage
        stops must already be resolved to heights (:meth:`with_height_range`),
        since one window does not know the whole raster's range.

    Examples
    --------
    >>> WindowProduct("ilm", IlmParams(levels=7)).halo, WindowProduct("lambert").halo
    (7, 1)
    """

    kind: str
    ilm: IlmParams = IlmParams()
    azimuth: float = 315.0
    altitude: float = 45.0
    strength: float = 1.0
    z_factor: float = 1.0
    backend: str = "numba"
    ramp: Any = None

    KINDS = ("ilm", "lambert", "shade")

    @property
    def halo(self) -> int:
        """Cells a window needs beyond the cells it computes: the rays' reach for the ILM, 1 for Horn."""
        return self.halo_for(None)

    def halo_for(self, shape) -> int:
        """:attr:`halo` on a grid of ``shape`` (None: any grid): never more than the grid's longer side.

        Samples beyond it fall outside the grid from every cell and are left
        out of the plan (``shape`` of :func:`ilmshade.ilm.ray_plan`), so a
        halo that reaches across the whole grid holds everything the tiles
        need, and ``-L 5000`` on a small raster reads no more than the raster.

        Examples
        --------
        >>> WindowProduct("ilm", IlmParams(levels=5000)).halo_for((50, 60))
        59
        """
        if self.kind == "lambert" or (self.kind == "shade" and self.strength == 0.0):
            return 1
        return max(1, self.ilm.plan(shape=shape).reach)

    @property
    def bands(self) -> int:
        """1, or 3 for RGB (shade with a colour ramp)."""
        return 3 if self.ramp is not None else 1

    @property
    def needs_height_range(self) -> bool:
        """Whether the ramp has percentage stops, which need the whole raster's height range."""
        return self.ramp is not None and self.ramp.uses_percent

    def with_height_range(self, low: float, high: float) -> WindowProduct:
        """The same product with the ramp's percentage stops turned into heights of ``low..high``.

        The colours are then exactly those ``shade_color`` gives the whole raster.
        """
        if not self.needs_height_range:
            return self
        from .color import ColorRamp

        values, colors = self.ramp.resolve((low, high))
        stops = [(float(v), tuple(int(c) for c in rgba)) for v, rgba in zip(values, colors)]
        return dataclasses.replace(self, ramp=ColorRamp(stops, nodata=self.ramp.nodata,
                                                        name=self.ramp.name))

    def validate(self) -> WindowProduct:
        """Check every parameter now (on a 1×1 window), before any tile is read; returns self."""
        if self.kind not in self.KINDS:
            raise ValueError(f"kind must be one of {', '.join(self.KINDS)}; got {self.kind!r}")
        self(np.zeros((1, 1), dtype=np.float32), np.ones(1), np.ones(1))
        return self

    def __call__(self, heights, dy, dx) -> np.ndarray:
        """The product of one window: float32 (rows, cols), or (rows, cols, 3) with a ramp."""
        cellsize = (dy, dx)
        if self.kind == "ilm":
            from .ilm import intensity_level_map as ilm

            return ilm(heights, cellsize=cellsize, z_factor=self.z_factor, backend=self.backend,
                       params=self.ilm)
        from . import lighting

        if self.kind == "lambert":
            return lighting.lambert(heights, self.azimuth, self.altitude, cellsize=cellsize,
                                    z_factor=self.z_factor)
        common = dict(cellsize=cellsize, z_factor=self.z_factor, params=self.ilm,
                      strength=self.strength, backend=self.backend)
        if self.ramp is None:
            return lighting.shade(heights, self.azimuth, self.altitude, **common)
        return lighting.shade_color(heights, self.ramp, self.azimuth, self.altitude, **common)


# --------------------------------------------------------------------------------------------
# Lazy arrays: dask and xarray
# --------------------------------------------------------------------------------------------

def _min_chunks(chunks: tuple[int, ...], size: int) -> tuple[int, ...]:
    """Merge chunks so every one is at least ``size`` (an overlap takes halos from neighbours only).

    Examples
    --------
    >>> _min_chunks((3, 3, 3, 3, 3), 5), _min_chunks((4, 4, 1), 2), _min_chunks((3, 3), 12)
    ((6, 9), (4, 5), (6,))
    """
    out: list[int] = []
    pending = 0
    for c in chunks:
        pending += c
        if pending >= size:
            out.append(pending)
            pending = 0
    if pending:
        if out:
            out[-1] += pending
        else:
            out.append(pending)
    return tuple(out)


def _lazy_window(block, *, product, dy, dx, starts, top_halo, block_id=None):
    """One block of a map_overlap: its rows' cell sizes from its position, then the product."""
    i = block_id[0]
    top = starts[i] - (top_halo if i > 0 else 0)
    rows = slice(top, top + block.shape[0])
    with _kernel_guard():
        return product(block, dy[rows], dx[rows])


def _map_windows(data, product: WindowProduct, dy, dx):
    """The product of a 2-D dask array, lazily: map_overlap with the product's halo."""
    import dask.array as da

    halo = product.halo_for(data.shape)
    chunks = tuple(_min_chunks(c, halo) for c in data.chunks)
    if chunks != data.chunks:
        data = data.rechunk(chunks)
    depth = {axis: (halo if len(chunks[axis]) > 1 else 0) for axis in (0, 1)}
    starts = tuple(int(s) for s in np.cumsum((0,) + chunks[0][:-1]))
    func = functools.partial(_lazy_window, product=product, dy=dy, dx=dx, starts=starts,
                             top_halo=depth[0])
    out = da.map_overlap(func, data, depth=depth, boundary="none", trim=True, dtype=np.float32,
                         meta=np.empty((0, 0), dtype=np.float32))
    if out.chunks != chunks:  # pragma: no cover - would mean dask re-chunked behind our back
        raise RuntimeError(f"dask re-chunked the overlap ({chunks} → {out.chunks}); the cell sizes "
                           "of each block would be misplaced")
    return out


def _float_dtype(dtype) -> np.dtype:
    from .terrain import float_heights

    return float_heights(np.empty(0, dtype=dtype)).dtype


@dataclass
class _LazyGrid:
    """A lazy input unwrapped: 2-D data (dask or numpy), per-row cell sizes, how to re-wrap."""

    data: Any
    dy: np.ndarray
    dx: np.ndarray
    template: Any = None  # the 2-D DataArray the result is shaped like
    band_dim: str | None = None
    crs: Any = None
    flipped: tuple[bool, bool] = (False, False)  # the input's rows / columns reversed from north-up

    @classmethod
    def of(cls, z, cellsize) -> _LazyGrid:
        from .terrain import resolve_cellsize

        if not sys.modules.get("xarray") or not isinstance(z, sys.modules["xarray"].DataArray):
            if z.ndim != 2:
                raise ValueError(f"heights must be a 2-D array; got {z.ndim} dimension(s)")
            if z.dtype.kind not in "fiub":
                raise TypeError(f"heights must be numbers; got an array of dtype {z.dtype}")
            if z.shape[0] < 1 or z.shape[1] < 1:
                raise ValueError(f"heights must have at least one cell; got shape {z.shape}")
            dy, dx = resolve_cellsize(1.0 if cellsize is None else cellsize, z.shape[0])
            return cls(z, dy, dx)
        arr, band_dim = z, None
        if arr.ndim == 3 and arr.shape[0] == 1:
            band_dim = arr.dims[0]
            arr = arr.isel({band_dim: 0})
        if arr.ndim != 2:
            raise ValueError(f"a DataArray of heights must be 2-D (y, x), or one band (band, y, x); "
                             f"got dimensions {z.dims} of shape {z.shape}")
        if arr.dtype.kind not in "fiub":
            raise TypeError(f"heights must be numbers; got a DataArray of dtype {arr.dtype}")
        rows = arr.shape[0]
        transform, crs = _georeference(arr)
        # Heights are computed north-up (row 0 north, columns west to east): a DataArray whose
        # georeference says it is stored south-up or mirrored is flipped, lazily, and the result
        # flipped back. Without one (no spatial coordinates) row 0 is taken as north.
        flipped = orientation(transform)
        if cellsize is not None:
            dy, dx = resolve_cellsize(cellsize, rows)
            if flipped[0]:
                dy, dx = dy[::-1].copy(), dx[::-1].copy()
        elif transform is not None:
            from .terrain import cellsize_from_transform

            dy, dx, _ = cellsize_from_transform(flip_transform(transform, arr.shape, flipped), crs, rows)
        else:
            dy, dx = resolve_cellsize(_coordinate_spacing(arr), rows)
        data = flip_grid(arr.data, flipped)
        ftype = _float_dtype(arr.dtype)
        if data.dtype != ftype:
            data = data.astype(ftype)
        nodata = _nodata_of(arr)
        if nodata is not None and not math.isnan(nodata):
            from .io.geotiff import _nodata_values

            for value in _nodata_values(nodata, str(arr.dtype)):
                hit = data == ftype.type(value)
                data = sys.modules["dask.array"].where(hit, np.nan, data) if _is_dask(data) else \
                    np.where(hit, np.nan, data).astype(ftype)
        return cls(data, dy, dx, template=arr, band_dim=band_dim, crs=crs, flipped=flipped)

    @property
    def lazy(self) -> bool:
        return _is_dask(self.data)

    def compute(self, product: WindowProduct):
        """The product over the whole grid: lazy for dask data, computed for numpy.

        On the input's own grid: computed north-up, flipped back where the input is not.
        """
        if self.lazy:
            result = _map_windows(self.data, product, self.dy, self.dx)
        else:
            result = product(np.asarray(self.data), self.dy, self.dx)
        return flip_grid(result, self.flipped)

    def wrap(self, result, name: str, long_name: str):
        """The result as the input was given: a dask array, or a DataArray with its coordinates."""
        if self.template is None:
            return result
        import xarray as xr

        dropped = ("_FillValue", "missing_value", "nodata", "nodatavals", "scale_factor",
                   "add_offset", "units", "long_name", "valid_range", "valid_min", "valid_max")
        attrs = {k: v for k, v in self.template.attrs.items() if k not in dropped}
        attrs.update(long_name=long_name, units="1")
        out = xr.DataArray(result, coords=self.template.coords, dims=self.template.dims, name=name,
                           attrs=attrs)
        if self.band_dim is not None:
            out = out.expand_dims(self.band_dim)
        if _has_rio(out):
            if self.crs is not None:
                out = out.rio.write_crs(self.crs)
            out = out.rio.write_nodata(np.nan, encoded=False)
        return out


def _is_dask(data) -> bool:
    module = sys.modules.get("dask.array")
    return module is not None and isinstance(data, module.Array)


def _has_rio(arr) -> bool:
    try:
        import rioxarray  # noqa: F401  (registers the .rio accessor)
    except ImportError:
        return False
    return hasattr(arr, "rio")


def _georeference(arr):
    """(transform, crs) of a DataArray through rioxarray, or (None, None)."""
    if not _has_rio(arr):
        return None, None
    try:
        crs = arr.rio.crs
        transform = arr.rio.transform(recalc=False)
    except Exception:  # no spatial dimensions or coordinates rioxarray understands
        return None, None
    if transform is None or transform.is_identity:
        return None, crs
    if _steps_disagree(arr, transform):
        # The stored transform predates a reversal of the coordinates (``isel(y=slice(None,
        # None, -1))`` keeps it): take the one the coordinates give.
        with contextlib.suppress(Exception):
            transform = arr.rio.transform(recalc=True)
    return transform, crs


def _steps_disagree(arr, transform) -> bool:
    """Whether the x/y coordinates run the other way than ``transform`` says."""
    for dim, step in ((getattr(arr.rio, "y_dim", None), transform.e),
                      (getattr(arr.rio, "x_dim", None), transform.a)):
        coord = arr.coords.get(dim) if dim is not None else None
        if coord is None or coord.ndim != 1 or coord.size < 2 or coord.dtype.kind not in "fiu":
            continue
        if (float(coord.values[1]) - float(coord.values[0])) * step < 0:
            return True
    return False


def _coordinate_spacing(arr):
    """(dy, dx) from evenly spaced 1-D coordinates of the two dimensions, else 1."""
    sizes = []
    for dim in arr.dims:
        coord = arr.coords.get(dim)
        if coord is None or coord.ndim != 1 or coord.size < 2 or coord.dtype.kind not in "fiu":
            return 1.0
        sizes.append(abs(float(coord.values[1]) - float(coord.values[0])))
    return tuple(sizes)


def _nodata_of(arr) -> float | None:
    """The DataArray's nodata value still in its data (NaN or None when masked or absent)."""
    if _has_rio(arr):
        try:
            value = arr.rio.nodata
        except Exception:  # pragma: no cover - exotic attributes
            value = None
        if value is not None:
            return float(value)
    for key in ("_FillValue", "nodata"):
        value = arr.attrs.get(key)
        if isinstance(value, (int, float, np.integer, np.floating)):
            return float(value)
    return None


def intensity_level_map(z, directions: int = 8, levels=5, weights="uniform", cellsize=None,
                        z_factor: float = 1.0, *, rule: str = "height", step: float = 1.0,
                        sampling: str = "auto", backend: str = "numba", params: IlmParams | None = None):
    """The ILM of a dask array or DataArray, lazily (see :func:`ilmshade.ilm.intensity_level_map`).

    Parameters
    ----------
    z : dask.array.Array or xarray.DataArray
        Heights, 2-D (a DataArray may also be one band: ``(band, y, x)``);
        NaN is nodata, and so is a DataArray's nodata value
        (``rio.nodata`` / ``_FillValue``).
    directions, levels, weights, z_factor, rule, step, sampling, backend, params
        As for :func:`ilmshade.ilm.intensity_level_map`.
    cellsize : optional
        Overrides the cell size; default, for a DataArray, from its
        transform and CRS (per row for geographic CRSs) or its coordinates'
        spacing; else 1.

    Returns
    -------
    dask.array.Array or xarray.DataArray of float32
        Lazy where the input is; a DataArray keeps the input's dimensions,
        coordinates (CRS included) and attributes. Blocks that are smaller
        than the halo (the rays' reach: L cells for the paper's ILM) are
        merged with their neighbours first.

    Examples
    --------
    >>> import dask.array as da
    >>> from ilmshade.ilm import intensity_level_map as in_memory
    >>> z = np.random.default_rng(0).random((40, 30))
    >>> lazy = intensity_level_map(da.from_array(z, chunks=(7, 5)), levels=3)
    >>> np.array_equal(lazy.compute(), in_memory(z, levels=3), equal_nan=True)
    True
    """
    params = resolve_params(params, directions=directions, levels=levels, weights=weights, rule=rule,
                            step=step, sampling=sampling)
    product = WindowProduct("ilm", params, z_factor=z_factor, backend=backend).validate()
    grid = _LazyGrid.of(z, cellsize)
    return grid.wrap(grid.compute(product), "ilm", "Intensity Level Map")


def lambert(z, azimuth: float = 315.0, altitude: float = 45.0, cellsize=None, z_factor: float = 1.0):
    """Lambertian intensity of a dask array or DataArray, lazily (halo 1; see :func:`ilmshade.lighting.lambert`).

    Parameters and result as for :func:`intensity_level_map` here.

    Examples
    --------
    >>> import dask.array as da
    >>> from ilmshade.lighting import lambert as in_memory
    >>> z = np.random.default_rng(1).random((20, 20))
    >>> np.array_equal(lambert(da.from_array(z, chunks=3)).compute(), in_memory(z))
    True
    """
    product = WindowProduct("lambert", azimuth=azimuth, altitude=altitude,
                            z_factor=z_factor).validate()
    grid = _LazyGrid.of(z, cellsize)
    return grid.wrap(grid.compute(product), "lambert", "Lambertian intensity")


def shade(z, azimuth: float = 315.0, altitude: float = 45.0, cellsize=None, z_factor: float = 1.0, *,
          directions: int = 8, levels=5, weights="uniform", rule: str = "height",
          step: float = 1.0, sampling: str = "auto", strength: float = 1.0, ilm=None,
          backend: str = "numba", params: IlmParams | None = None):
    """Lambert × ILM of a dask array or DataArray, lazily (see :func:`ilmshade.lighting.shade`).

    Without ``ilm``, one overlap (halo L) computes both per block. With a
    precomputed ``ilm`` (numpy, dask or DataArray of the same shape), Lambert
    is computed with a halo of 1 and combined with it block by block.

    Examples
    --------
    >>> import dask.array as da
    >>> from ilmshade.lighting import shade as in_memory
    >>> z = np.random.default_rng(2).random((30, 30))
    >>> np.array_equal(shade(da.from_array(z, chunks=8), levels=4).compute(), in_memory(z, levels=4))
    True
    """
    grid = _LazyGrid.of(z, cellsize)
    if ilm is None:
        params = resolve_params(params, directions=directions, levels=levels, weights=weights,
                                rule=rule, step=step, sampling=sampling)
        product = WindowProduct("shade", params, azimuth=azimuth, altitude=altitude, strength=strength,
                                z_factor=z_factor, backend=backend).validate()
        return grid.wrap(grid.compute(product), "shade", "shaded intensity (Lambert × ILM)")
    from .lighting import combine
    from .validation import check_strength

    strength = check_strength(strength)
    light = grid.compute(WindowProduct("lambert", azimuth=azimuth, altitude=altitude,
                                       z_factor=z_factor).validate())
    level = ilm.data if is_lazy(ilm) and not _is_dask(ilm) else ilm
    if np.ndim(level) == 3 and np.shape(level)[0] == 1:  # one band, as rioxarray gives it
        level = level[0]
    shape = tuple(grid.data.shape)
    if tuple(np.shape(level)) != shape:
        raise ValueError(f"ilm must have the heightmap's shape {shape}; got {tuple(np.shape(level))}")
    if _is_dask(light) or _is_dask(level):
        import dask.array as da

        light = da.asarray(light)
        level = da.asarray(level).rechunk(light.chunks)
        result = da.map_blocks(combine, light, level, strength=strength, dtype=np.float32,
                               meta=np.empty((0, 0), dtype=np.float32))
    else:
        result = combine(light, np.asarray(level), strength)
    return grid.wrap(result, "shade", "shaded intensity (Lambert × ILM)")


# --------------------------------------------------------------------------------------------
# Streaming a raster file window by window
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Tile:
    """One window of a tiled run.

    ``window`` = (row0, row1, col0, col1) are the cells it writes;
    ``read_window`` the cells it reads: the window and its halo, clipped to
    the grid (the grid edge is never padded).
    """

    index: int
    window: tuple[int, int, int, int]
    read_window: tuple[int, int, int, int]

    @property
    def inner(self) -> tuple[slice, slice]:
        """Where ``window`` lies inside the block read for ``read_window``."""
        r0, r1, c0, c1 = self.window
        q0, _, p0, _ = self.read_window
        return slice(r0 - q0, r1 - q0), slice(c0 - p0, c1 - p0)


def plan_tiles(shape, tile_shape, halo: int) -> list[Tile]:
    """Cut a grid into tiles of ``tile_shape`` (the last row and column smaller), row by row.

    Examples
    --------
    >>> tiles = plan_tiles((5, 7), (4, 4), halo=2)
    >>> [t.window for t in tiles]
    [(0, 4, 0, 4), (0, 4, 4, 7), (4, 5, 0, 4), (4, 5, 4, 7)]
    >>> tiles[3].read_window
    (2, 5, 2, 7)
    """
    rows, cols = (int(v) for v in shape)
    th, tw = (int(v) for v in tile_shape)
    if th < 1 or tw < 1:
        raise ValueError(f"tiles must be at least 1 × 1 cells; got {th} × {tw}")
    tiles = []
    for r0 in range(0, rows, th):
        r1 = min(rows, r0 + th)
        for c0 in range(0, cols, tw):
            c1 = min(cols, c0 + tw)
            read = (max(0, r0 - halo), min(rows, r1 + halo), max(0, c0 - halo), min(cols, c1 + halo))
            tiles.append(Tile(len(tiles), (r0, r1, c0, c1), read))
    return tiles


@dataclass(frozen=True)
class _TileTask:
    """Everything a worker needs for one tile (the rows' cell sizes only, not the whole raster's)."""

    reader: Any  # RasterSource.reader(): small and picklable
    product: WindowProduct | None  # None: statistics of the heights only
    tile: Tile
    dy: np.ndarray
    dx: np.ndarray
    output_type: str = "byte"


@dataclass
class _TileResult:
    tile: Tile
    data: np.ndarray | None  # (bands, rows, cols) in the output's type
    valid: int  # cells with data in the window
    low: float  # min / max of the values (heights for statistics), NaN if none
    high: float


def _range(values: np.ndarray) -> tuple[float, float]:
    finite = values[~np.isnan(values)]
    if finite.size == 0:
        return math.nan, math.nan
    return float(finite.min()), float(finite.max())


def _run_tile(task: _TileTask) -> _TileResult:
    """Read one tile's window with its halo, compute, keep the inner part, encode."""
    heights = task.reader.read(task.tile.read_window)
    inner = task.tile.inner
    valid = int(np.count_nonzero(~np.isnan(heights[inner])))
    if task.product is None:
        low, high = _range(heights[inner])
        return _TileResult(task.tile, None, valid, low, high)
    with _kernel_guard():
        values = task.product(heights, task.dy, task.dx)
    del heights
    values = values[inner]
    low, high = _range(values)
    bands = np.moveaxis(values, -1, 0) if values.ndim == 3 else values[None]
    if task.output_type == "byte":
        from .encoding import intensity_to_byte

        data = intensity_to_byte(bands)
    else:
        data = np.ascontiguousarray(bands, dtype=np.float32)
    return _TileResult(task.tile, data, valid, low, high)


# ------------------------------------------------------------------------------ runners

def parse_scheduler(text: str):
    """``"local"``, ``"local:N"`` or a scheduler address → ``("local", N)`` or ``("address", text)``.

    Examples
    --------
    >>> parse_scheduler("local:3"), parse_scheduler("tcp://10.0.0.5:8786")
    (('local', 3), ('address', 'tcp://10.0.0.5:8786'))
    """
    text = str(text).strip()
    if text.lower() == "local":
        return "local", os.cpu_count() or 1
    if text.lower().startswith("local:"):
        count = text.split(":", 1)[1]
        if not count.isdigit() or int(count) < 1:
            raise IlmshadeError(f"--scheduler {text}: local:N needs a number of workers N ≥ 1")
        return "local", int(count)
    if not text:
        raise IlmshadeError("--scheduler needs a scheduler address (tcp://HOST:8786) or local:N")
    return "address", text


def _share_cores(tiles_at_once: int) -> None:
    """In a tile thread: let its parallel kernels use this thread's share of the cores.

    numba's thread count is per calling thread, so two tile threads on two
    cores run one kernel thread each instead of competing with two each.
    """
    try:
        import numba

        numba.set_num_threads(max(1, min(numba.config.NUMBA_NUM_THREADS,
                                         (os.cpu_count() or 1) // tiles_at_once)))
    except (ImportError, ValueError):  # pragma: no cover - numba without threading support
        pass


class _ThreadRunner:
    """Tiles on a few local threads (the kernels are parallel themselves)."""

    def __init__(self, threads: int):
        from concurrent.futures import ThreadPoolExecutor

        self.slots = max(1, int(threads))
        self._pool = ThreadPoolExecutor(self.slots, thread_name_prefix="ilmshade-tile",
                                        initializer=_share_cores, initargs=(self.slots,))
        self.description = f"on {self.slots} thread{'s' * (self.slots != 1)}"

    def submit(self, fn, arg):
        return self._pool.submit(fn, arg)

    def wait(self, futures):
        from concurrent.futures import FIRST_COMPLETED, wait

        done, pending = wait(futures, return_when=FIRST_COMPLETED)
        return done, pending

    def close(self, failed: bool = False):
        self._pool.shutdown(wait=not failed, cancel_futures=True)


class _DaskRunner:
    """Tiles on a dask.distributed cluster; results come back here and are written in one pass."""

    def __init__(self, client, cluster=None, description="on a dask cluster"):
        self._client = client
        self._cluster = cluster
        workers = client.nthreads()
        self.workers = len(workers)
        self.slots = max(1, sum(workers.values()))
        self.description = description

    def submit(self, fn, arg):
        return self._client.submit(fn, arg, pure=False)

    def wait(self, futures):
        from distributed import wait

        with self._client.as_current():  # wait() asks for the current client
            result = wait(list(futures), return_when="FIRST_COMPLETED")
        return set(result.done), set(result.not_done)

    def close(self, failed: bool = False):
        with contextlib.suppress(Exception):
            self._client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()


def _connect(address: str):
    """A distributed Client for a running scheduler, or one clear error."""
    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        # Before a Client exists: one made for an address without a port (``foo``) failed,
        # then hung for 10 s at exit closing itself and printed a TimeoutError traceback.
        scheme, location = parse_address(address)
        if scheme in ("tcp", "tls", "ws", "wss", "ucx"):
            parse_host_port(location)
    except (ValueError, TypeError) as err:
        raise IlmshadeError(f"--scheduler {address}: not a scheduler address ({err}); give "
                            "tcp://HOST:PORT (e.g. tcp://10.0.0.5:8786) or local:N") from None
    try:
        client = Client(address, timeout=SCHEDULER_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as err:
        reason = " ".join(str(err).split()) or type(err).__name__
        raise IlmshadeError(
            f"cannot reach the dask scheduler at {address} ({reason}); check that `dask scheduler` "
            "runs there and the address (tcp://HOST:8786), or use --scheduler local:N"
        ) from None
    try:
        workers = client.nthreads()
    except Exception:  # pragma: no cover - the scheduler went away just now
        workers = {}
    if not workers:
        client.close()
        raise IlmshadeError(f"the dask scheduler at {address} has no workers; start some with "
                            f"`dask worker {address}`")
    return client


#: Where the local cluster listens: this machine only. Its scheduler and workers need a port
#: each to talk (on 127.0.0.1, chosen by the system); their HTTP servers cannot be turned off
#: in dask.distributed, and ``dashboard_address=None`` means the default, 0.0.0.0:8787 for
#: the scheduler, so they get a system-chosen port on 127.0.0.1 with no routes served.
LOCAL_HOST = "127.0.0.1"


def _local_cluster(workers: int):
    """A LocalCluster of ``workers`` processes on :data:`LOCAL_HOST`, which ignore Ctrl-C.

    The worker processes start with SIGINT ignored (they inherit it): Ctrl-C
    at the terminal reaches the whole process group, and each worker printed
    its own traceback. The main process takes the KeyboardInterrupt and
    closes the cluster, which stops them.
    """
    import logging
    import signal

    import dask
    from distributed import LocalCluster

    cores = os.cpu_count() or 1
    kernel_threads = str(max(1, cores // workers))
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if in_main else None
    try:
        with dask.config.set({"distributed.scheduler.http.routes": [],
                              "distributed.worker.http.routes": []}):
            return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                host=LOCAL_HOST, dashboard_address=f"{LOCAL_HOST}:0",
                                worker_dashboard_address=f"{LOCAL_HOST}:0",
                                silence_logs=logging.ERROR,
                                env={"NUMBA_NUM_THREADS": kernel_threads,
                                     "OMP_NUM_THREADS": kernel_threads})
    finally:
        if in_main:
            signal.signal(signal.SIGINT, previous)


def open_runner(scheduler: str | None = None, *, threads: int | None = None):
    """Where the tiles run: local threads (default), ``local:N`` worker processes, or a scheduler.

    Parameters
    ----------
    scheduler : str, optional
        ``None``: :data:`LOCAL_THREADS` threads here. ``"local:N"``: a
        dask.distributed ``LocalCluster`` of N worker processes (one thread
        each, the cores shared out among their kernels). Anything else: the
        address of a running dask scheduler (``tcp://host:8786``), given
        :data:`SCHEDULER_TIMEOUT_S` seconds to answer.
    threads : int, optional
        Local threads when ``scheduler`` is None.

    Returns
    -------
    A runner with ``slots`` (tasks at once), ``submit``, ``wait`` and ``close``.

    Raises
    ------
    IlmshadeError
        dask.distributed not installed, a bad ``local:N``, a scheduler that
        cannot be reached or has no workers.
    """
    if scheduler is None:
        return _ThreadRunner(threads or LOCAL_THREADS)
    kind, value = parse_scheduler(scheduler)
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise IlmshadeError("--scheduler needs dask.distributed: pip install 'ilmshade[dask]'") from None
    if kind == "address":
        client = _connect(value)
        workers = len(client.nthreads())
        return _DaskRunner(client, description=f"on {workers} dask worker{'s' * (workers != 1)} at {value}")
    from distributed import Client

    cluster = _local_cluster(value)
    try:
        client = Client(cluster, set_as_default=False)
    except BaseException:
        cluster.close()
        raise
    return _DaskRunner(client, cluster, description=f"on a local dask cluster of {value} "
                                                   f"worker{'s' * (value != 1)}")


def _tiles_at_once(scheduler: str | None, threads: int | None):
    """``(tiles computed at once on this machine, how they run)``, or None on a remote cluster."""
    if scheduler is None:
        at_once = max(1, int(threads or LOCAL_THREADS))
        return at_once, f"on {at_once} thread{'s' * (at_once != 1)}"
    kind, value = parse_scheduler(scheduler)
    if kind != "local":
        return None
    return value, f"on {value} local worker{'s' * (value != 1)}"


def fitting_chunks(shape, halo: int, scheduler: str | None = None, threads: int | None = None,
                   preferred: int = DEFAULT_CHUNKS) -> int:
    """The tile side for a raster streamed unasked: ``preferred``, halved until its tiles fit.

    What :func:`check_tiles_fit` asks of the largest window (a tile and its
    halo, clipped to the grid), as many at once as run here; 16 if none
    fits (and the check then refuses, naming the halo).

    Examples
    --------
    >>> fitting_chunks((100, 100), 5)
    2048
    """
    from .io.limits import BYTES_PER_CELL, usable_memory

    here = _tiles_at_once(scheduler, threads)
    usable = usable_memory()[0]
    if here is None or usable is None:
        return preferred
    rows, cols = (int(n) for n in shape)
    side = int(preferred)
    while side > 16:
        window = min(rows, side + 2 * halo) * min(cols, side + 2 * halo)
        if window * BYTES_PER_CELL * here[0] <= usable:
            break
        side //= 2
    return max(16, side)


def check_tiles_fit(tiles, tile_shape, halo: int, scheduler: str | None, threads: int | None, *,
                    what: str) -> None:
    """Refuse, before any tile is read, tiles that would not fit in memory as many at once as run here.

    The largest window (a tile and its halo) times the tiles computed at once
    on this machine: the local threads, or the ``local:N`` workers. A remote
    cluster's memory is its own, and not checked here.
    """
    from .io.limits import check_tile_fits

    here = _tiles_at_once(scheduler, threads)
    if not tiles or here is None:
        return
    at_once, where = here
    cells = max((t.read_window[1] - t.read_window[0]) * (t.read_window[3] - t.read_window[2])
                for t in tiles)
    side = max(max(t.window[1] - t.window[0], t.window[3] - t.window[2]) for t in tiles)
    check_tile_fits(cells, at_once, tile=side, halo=halo, where=where, what=what)


def _run_all(runner, tasks, on_result: Callable[[_TileResult], None], progress=None) -> None:
    """Run ``tasks`` on ``runner``, a bounded number at a time; hand each result on as it finishes."""
    total = len(tasks)
    queue = iter(tasks)
    pending: set = set()
    done_count = 0

    def top_up():
        while len(pending) < runner.slots * QUEUE_PER_SLOT:
            task = next(queue, None)
            if task is None:
                return
            pending.add(runner.submit(_run_tile, task))

    top_up()
    while pending:
        done, pending = runner.wait(pending)
        for future in done:
            on_result(future.result())
            done_count += 1
            if progress is not None:
                progress(done_count, total)
        top_up()


def _tasks(source: RasterSource, tiles, product, output_type="byte"):
    reader = source.reader()
    out = []
    for tile in tiles:
        r0, r1 = tile.read_window[:2]
        out.append(_TileTask(reader, product, tile, source.dy[r0:r1].copy(), source.dx[r0:r1].copy(),
                             output_type))
    return out


@contextlib.contextmanager
def _runner_for(runner, scheduler, threads):
    own = runner is None
    if own:
        runner = open_runner(scheduler, threads=threads)
    failed = True
    try:
        yield runner
        failed = False
    finally:
        if own:
            runner.close(failed=failed)


def raster_statistics(source: RasterSource, *, chunks: int = DEFAULT_CHUNKS, runner=None,
                      scheduler=None, threads=None, progress=None):
    """Cells with data and the min/max height of a raster, read tile by tile.

    Returns
    -------
    valid : int
    low, high : float (NaN when every cell is nodata)
    """
    tiles = plan_tiles(source.shape, (chunks, chunks), 0)
    totals = {"valid": 0, "low": math.inf, "high": -math.inf}

    def take(result):
        totals["valid"] += result.valid
        if result.valid:
            totals["low"] = min(totals["low"], result.low)
            totals["high"] = max(totals["high"], result.high)

    with _runner_for(runner, scheduler, threads) as run:
        _run_all(run, _tasks(source, tiles, None), take, progress)
    if not totals["valid"]:
        return 0, math.nan, math.nan
    return totals["valid"], totals["low"], totals["high"]


@dataclass
class StreamSummary:
    """What :func:`stream_raster` did."""

    path: Path
    shape: tuple[int, int]
    tile_shape: tuple[int, int]
    tiles: int
    where: str
    low: float
    high: float
    seconds: float

    @property
    def how(self) -> str:
        """A phrase for the result line, e.g. ``streamed in 100 tiles of 2048 × 2048 …``."""
        return (f"streamed in {self.tiles} tile{'s' * (self.tiles != 1)} of "
                f"{self.tile_shape[0]} × {self.tile_shape[1]} {self.where}")


def _tile_shape(chunks: int, block) -> tuple[int, int]:
    return tuple(-(-int(chunks) // b) * b for b in block)


def stream_raster(source: RasterSource, output, product: WindowProduct, *,
                  chunks: int = DEFAULT_CHUNKS, output_type: str = "byte", creation_options=None,
                  cog: bool = False, overwrite: bool = False, scheduler: str | None = None,
                  threads: int | None = None, progress=None) -> StreamSummary:
    """Compute ``product`` over a raster tile by tile and write it into a GeoTIFF as tiles finish.

    Each tile reads its window with a halo of ``product.halo`` cells, so the
    file equals, cell for cell, what the in-memory path writes. The output
    is a tiled, compressed GeoTIFF created once (in a temporary file renamed
    onto ``output`` at the end: an interrupted or failed run leaves nothing),
    with the input's CRS and transform; with ``cog`` it is then copied to a
    Cloud-Optimized GeoTIFF with overviews.

    Parameters
    ----------
    source : RasterSource
        From :func:`ilmshade.io.open_raster`.
    output : path
        A ``.tif``/``.tiff`` file.
    product : WindowProduct
        What to compute.
    chunks : int
        Tile side in cells, rounded up to a multiple of the GeoTIFF's
        internal tile (256, or a multiple of 16 for small chunks; see
        :func:`ilmshade.io.geotiff.stream_block_shape`).
    output_type : {"byte", "float32"}
        As for :func:`ilmshade.io.write_raster`.
    creation_options : dict, optional
        GeoTIFF creation options (``--co``).
    cog : bool
        Write a Cloud-Optimized GeoTIFF (overviews averaged).
    overwrite : bool
        Replace an existing output.
    scheduler, threads
        Where the tiles run (see :func:`open_runner`).
    progress : callable(done_tiles, total_tiles), optional

    Returns
    -------
    StreamSummary

    Raises
    ------
    OutputError
        Not a GeoTIFF output, an existing output without ``overwrite``, GDAL failing to write.
    RasterReadError
        Every cell of the input is nodata (found at the end; nothing is written).
    """
    from .encoding import BYTE_NODATA
    from .io import check_output_path, geotiff
    from .io.atomic import atomic_output

    started = time.perf_counter()
    out = check_output_path(output, overwrite)
    if out.suffix.lower() not in (".tif", ".tiff"):
        raise OutputError(f"{out}: streaming (tile by tile) writes GeoTIFF only; the output must end "
                          "in .tif or .tiff")
    if output_type not in ("byte", "float32"):
        raise ValueError(f"output_type must be byte or float32; got {output_type!r}")
    if isinstance(chunks, bool) or not isinstance(chunks, (int, np.integer)) or chunks < 1:
        raise ValueError(f"chunks must be a positive whole number of cells; got {chunks!r}")
    user_options = geotiff.creation_options(creation_options)  # refuses bad --co before any work
    block = geotiff.stream_block_shape(creation_options, int(chunks))
    tile_shape = _tile_shape(int(chunks), block)
    halo = product.halo_for(source.shape)
    tiles = plan_tiles(source.shape, tile_shape, halo)
    check_tiles_fit(tiles, tile_shape, halo, scheduler, threads, what=str(source.path))
    rows, cols = source.shape
    dtype = "uint8" if output_type == "byte" else "float32"
    nodata = BYTE_NODATA if output_type == "byte" else math.nan
    totals = {"valid": 0, "low": math.inf, "high": -math.inf}

    with _runner_for(None, scheduler, threads) as runner:
        if product.needs_height_range:
            _, low, high = raster_statistics(source, chunks=max(tile_shape), runner=runner)
            if not math.isnan(low):
                product = product.with_height_range(low, high)
        with atomic_output(out, overwrite=overwrite) as tmp:
            target = tmp.with_name(tmp.name[:-len(tmp.suffix)] + ".tiles" + tmp.suffix) if cog else tmp
            try:
                with geotiff.open_for_windows(target, rows=rows, cols=cols, count=product.bands,
                                              dtype=dtype, nodata=nodata, transform=source.file_transform,
                                              crs=source.crs, rgb=product.bands == 3,
                                              options=user_options if not cog else None, block=block,
                                              final_name=str(out)) as dst:
                    def write(result: _TileResult):
                        geotiff.write_window(dst, *source.to_file(result.data, result.tile.window), final_name=str(out))
                        totals["valid"] += result.valid
                        if not math.isnan(result.low):
                            totals["low"] = min(totals["low"], result.low)
                            totals["high"] = max(totals["high"], result.high)

                    _run_all(runner, _tasks(source, tiles, product, output_type), write, progress)
                if not totals["valid"]:
                    raise RasterReadError(f"{source.path} holds no data: every cell is nodata")
                if cog:  # copy_to_cog reads the tiles back and verifies the COG it writes
                    geotiff.copy_to_cog(target, tmp, options=creation_options, final_name=str(out))
                else:
                    geotiff.verify(tmp, final_name=str(out))
            finally:
                if cog:
                    for leftover in (target, Path(str(target) + ".aux.xml")):
                        with contextlib.suppress(FileNotFoundError):
                            os.unlink(leftover)
        where = runner.description
    low = totals["low"] if totals["low"] != math.inf else math.nan
    high = totals["high"] if totals["high"] != -math.inf else math.nan
    return StreamSummary(out, (rows, cols), tile_shape, len(tiles), where, low, high,
                         time.perf_counter() - started)
