"""Lazy arrays: the in-memory functions over dask arrays and xarray DataArrays, block by block.

:func:`apply` runs a :class:`~ilmshade.tiled.product.WindowProduct` over a
dask array with :func:`dask.array.map_overlap` (halo L for the ILM, 1 for
Lambert; ``boundary="none"``, so edge blocks see the real grid edge), or over
a numpy-backed DataArray in one piece, and hands back the type it was given:
a dask array, or a DataArray with the input's coordinates, CRS and
attributes. DataArrays are read north-up from their georeference (a south-up
or mirrored one is flipped, lazily, and the result flipped back).

dask and xarray are imported only when used.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..arrays import is_dask, is_dataarray
from ..contrast import HISTOGRAM_BINS, check_contrast, range_from_histogram, sample_step, sampled_histogram
from ..encoding import BYTE_NODATA
from ..lighting import colored, combine
from ..params import IlmParams  # noqa: F401  (the examples' namespace)
from ..terrain import (
    cellsize_from_transform,
    flip_grid,
    flip_transform,
    float_heights,
    nodata_values,
    orientation,
    resolve_cellsize,
)
from ..validation import check_strength
from .product import WindowProduct, kernel_guard

__all__ = ["apply", "shade_with_ilm"]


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


def _aligned_chunks(chunks: tuple[int, ...], alignment: int) -> tuple[int, ...]:
    """Chunks whose starts are multiples of ``alignment`` (a look's overview blocks), none smaller than
    before but the last: every block then has the whole raster's blocks.

    Examples
    --------
    >>> _aligned_chunks((6, 9), 4), _aligned_chunks((6, 9), 1), _aligned_chunks((3,), 16)
    ((8, 7), (6, 9), (3,))
    """
    if alignment <= 1 or len(chunks) == 1:
        return tuple(chunks)
    total = sum(chunks)
    side = -(-max(chunks[:-1]) // alignment) * alignment
    out = [side] * (total // side)
    if total % side:
        out.append(total % side)
    return tuple(out)


_UNRESOLVED = object()


def _lazy_window(block, *, product, dy, dx, starts, depth, numblocks, block_id=None, resolved=_UNRESOLVED):
    """One block of a map_overlap with its halo: its rows' cell sizes from its position, the
    product, then the halo cut off (here, not by dask, so the product may add a band axis).

    ``resolved``: the product with what it needs of the whole raster (the
    ramp's height range, ``"auto"``'s stretch), found by dask before this
    block is computed (:meth:`_LazyGrid.lazy_resolution`)."""
    if resolved is not _UNRESOLVED:
        product = resolved
    i, j = block_id[0], block_id[1]
    top = depth[0] if i > 0 else 0
    left = depth[1] if j > 0 else 0
    bottom = depth[0] if i < numblocks[0] - 1 else 0
    right = depth[1] if j < numblocks[1] - 1 else 0
    rows = slice(starts[i] - top, starts[i] - top + block.shape[0])
    with kernel_guard():
        values = product(block, dy[rows], dx[rows])
    return values[top:values.shape[0] - bottom, left:values.shape[1] - right]


def _map_windows(data, product: WindowProduct, dy, dx, resolved=_UNRESOLVED):
    """The product of a 2-D dask array, lazily: map_overlap with the product's halo.

    Blocks keep their chunks; a product with a colour ramp adds a last axis of
    three bands (one chunk). ``resolved``, a ``dask.delayed`` product,
    replaces ``product`` in every block when dask computes it.
    """
    import dask.array as da

    halo = product.halo_for(data.shape)
    chunks = tuple(_aligned_chunks(_min_chunks(c, halo), product.alignment) for c in data.chunks)
    if chunks != data.chunks:
        data = data.rechunk(chunks)
    depth = tuple(halo if len(chunks[axis]) > 1 else 0 for axis in (0, 1))
    starts = tuple(int(s) for s in np.cumsum((0,) + chunks[0][:-1]))
    func = functools.partial(_lazy_window, product=product, dy=dy, dx=dx, starts=starts, depth=depth,
                             numblocks=tuple(len(c) for c in chunks))
    out_chunks = chunks + (((3,),) if product.bands == 3 else ())
    extra: dict[str, Any] = {"new_axis": [2]} if product.bands == 3 else {}
    if resolved is not _UNRESOLVED:
        extra["resolved"] = resolved
    out = da.map_overlap(func, data, depth={0: depth[0], 1: depth[1]}, boundary="none", trim=False,
                         dtype=product.dtype, chunks=out_chunks,
                         meta=np.empty((0,) * len(out_chunks), dtype=product.dtype), **extra)
    if out.chunks != out_chunks:  # pragma: no cover - would mean dask re-chunked behind our back
        raise RuntimeError(f"dask re-chunked the overlap ({out_chunks} → {out.chunks}); the cell sizes "
                           "of each block would be misplaced")
    return out


def _float_dtype(dtype) -> np.dtype:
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
        if not is_dataarray(z):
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
        if cellsize is None:
            _check_even_spacing(arr)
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
            north_up = flip_transform(transform, arr.shape, flipped)
            assert north_up is not None  # flip_transform gives None only for no transform
            dy, dx, _ = cellsize_from_transform(north_up, crs, rows)
        else:
            dy, dx = resolve_cellsize(_coordinate_spacing(arr), rows)
        data = flip_grid(arr.data, flipped)
        ftype = _float_dtype(arr.dtype)
        if data.dtype != ftype:
            data = data.astype(ftype)
        nodata = _nodata_of(arr)
        if nodata is not None and not math.isnan(nodata):
            for value in nodata_values(nodata, str(arr.dtype)):
                hit = data == ftype.type(value)
                data = _dask_array().where(hit, np.nan, data) if is_dask(data) else \
                    np.where(hit, np.nan, data).astype(ftype)
        return cls(data, dy, dx, template=arr, band_dim=band_dim, crs=crs, flipped=flipped)

    @property
    def lazy(self) -> bool:
        return is_dask(self.data)

    def compute(self, product: WindowProduct):
        """The product over the whole grid: lazy for dask data, computed for numpy.

        On the input's own grid: computed north-up, flipped back where the input is not.
        """
        if self.lazy:
            result = _map_windows(self.data, product, self.dy, self.dx)
        else:
            result = product(np.asarray(self.data), self.dy, self.dx)
        return flip_grid(result, self.flipped)

    def height_range(self) -> tuple[float, float] | None:
        """The lowest and highest height with data (the whole grid; a pass over a dask array), or None."""
        if self.lazy:
            import dask

            # One value per block (fmin/fmax skip NaN without a warning), then over the blocks.
            per_block = tuple((1,) * len(c) for c in self.data.chunks)
            low, high = dask.compute(*(self.data.map_blocks(_block_reduce, ufunc, dtype=self.data.dtype,
                                                            chunks=per_block) for ufunc in (np.fmin, np.fmax)))
            low, high = np.fmin.reduce(low, axis=None), np.fmax.reduce(high, axis=None)
        else:
            low, high = np.fmin.reduce(self.data, axis=None), np.fmax.reduce(self.data, axis=None)
        return None if np.isnan(high) else (float(low), float(high))

    def histogram(self, ilm) -> np.ndarray:
        """The ``"auto"`` darkening histogram of an ILM of this grid: of the rows
        :func:`ilmshade.contrast.sample_step` apart, as the grid in memory counts them."""
        if not is_dask(ilm):
            level = np.asarray(ilm)
            return sampled_histogram(level, 0, sample_step(level.shape))
        import dask

        return dask.compute(self.lazy_histogram(ilm))[0]

    def lazy_histogram(self, ilm):
        """:meth:`histogram` of a dask ILM as a dask reduction: one (bins,) chunk, not computed."""
        numblocks = ilm.numblocks
        per_block = ilm.map_blocks(_block_histogram, sample_step(ilm.shape), dtype=np.int64, new_axis=[2],
                                   chunks=((1,) * numblocks[0], (1,) * numblocks[1], (HISTOGRAM_BINS,)),
                                   meta=np.empty((0, 0, 0), dtype=np.int64))
        return per_block.sum(axis=(0, 1), dtype=np.int64)

    def lazy_resolution(self, product: WindowProduct):
        """``product`` with the ramp's height range and ``"auto"``'s stretch, as one ``dask.delayed`` value.

        The height range is a reduction of every block's min and max; each of
        :attr:`WindowProduct.contrast_passes` an ILM stage (map_overlap) whose
        blocks' histograms dask adds up. Nothing is computed here: the
        picture's blocks depend on it, so dask computes this first stage
        before them, once, and frees each ILM block as soon as its histogram
        is counted.
        """
        import dask

        lows = highs = totals = None
        if product.needs_height_range:
            per_block = tuple((1,) * len(c) for c in self.data.chunks)
            lows, highs = (self.data.map_blocks(_block_reduce, ufunc, dtype=self.data.dtype, chunks=per_block)
                           for ufunc in (np.fmin, np.fmax))
        if product.needs_contrast_range:
            totals = [self.lazy_histogram(_map_windows(self.data, first.validate(), self.dy, self.dx))
                      for first in product.contrast_passes]
        return dask.delayed(_resolved, pure=True)(product, lows, highs, totals)

    def wrap(self, result, product: WindowProduct):
        """The result as the input was given: a dask array, or a DataArray with its coordinates.

        A DataArray keeps the input's dimensions, coordinates (the CRS
        included) and attributes (less those that describe the heights'
        values: nodata, scale, units, range, GDAL's ``STATISTICS_*``); three
        colour bands are a last dimension ``rgb``.
        """
        if self.template is None:
            return result
        import xarray as xr

        name, long_name, units = product.describe()
        dropped = ("_FillValue", "missing_value", "nodata", "nodatavals", "scale_factor",
                   "add_offset", "units", "long_name", "valid_range", "valid_min", "valid_max")
        # GDAL's band statistics (STATISTICS_MINIMUM, _MEAN, ...; "statistics" of rioxarray) are the heights'.
        attrs = {k: v for k, v in self.template.attrs.items()
                 if k not in dropped and not k.upper().startswith("STATISTICS")}
        attrs.update(long_name=long_name, units=units)
        dims, coords = self.template.dims, dict(self.template.coords)
        if product.bands == 3:
            dims, coords = dims + ("rgb",), {**coords, "rgb": ["red", "green", "blue"]}
        out = xr.DataArray(result, coords=coords, dims=dims, name=name, attrs=attrs)
        if self.band_dim is not None and product.bands == 1:
            out = out.expand_dims(self.band_dim)
        if _has_rio(out):
            if self.crs is not None:
                out = out.rio.write_crs(self.crs)
            nodata = BYTE_NODATA if product.dtype == np.uint8 else np.nan
            out = out.rio.write_nodata(nodata, encoded=False)
        return out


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


def _check_even_spacing(arr) -> None:
    """Refuse 1-D numeric coordinates whose steps differ: one cell size cannot describe them.

    The cell size comes from the transform or the first two coordinates; on an
    uneven grid (a DataArray from ``sel`` of scattered rows, a stretched axis)
    every cell was shaded with that one size without a word. Steps that differ
    by more than 0.1 % of the step (or the coordinates' own rounding) are refused.
    """
    for dim in arr.dims:
        coord = arr.coords.get(dim)
        if coord is None or coord.ndim != 1 or coord.size < 3 or coord.dtype.kind not in "fiu":
            continue
        values = np.asarray(coord.values, dtype=np.float64)
        steps = np.diff(values)
        step = steps[0]
        rounding = 4 * np.finfo(coord.dtype).eps * np.abs(values).max() if coord.dtype.kind == "f" else 0.0
        worst = int(np.argmax(np.abs(steps - step)))
        if not np.isfinite(steps).all() or abs(steps[worst] - step) > max(1e-3 * abs(step), rounding):
            raise ValueError(
                f"the DataArray's {dim!r} coordinates are not evenly spaced (step {step:g} at the start, "
                f"{steps[worst]:g} between {values[worst]:g} and {values[worst + 1]:g}): ilmshade needs "
                "a regular grid; resample it (e.g. DataArray.interp onto even coordinates) or give "
                "cellsize=")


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


def apply(z, cellsize, product: WindowProduct):
    """``product`` over a dask array or DataArray: lazy where the input is, the same type back.

    Parameters
    ----------
    z : dask.array.Array or xarray.DataArray
        Heights, 2-D (a DataArray may also be one band: ``(band, y, x)``);
        NaN is nodata, and so is a DataArray's nodata value
        (``rio.nodata`` / ``_FillValue``).
    cellsize : optional
        Overrides the cell size; default, for a DataArray, from its
        transform and CRS (per row for geographic CRSs) or its coordinates'
        spacing; else 1.
    product : WindowProduct
        What to compute; validated here, before any block is.

    Returns
    -------
    dask.array.Array or xarray.DataArray
        Blocks smaller than the halo (the rays' reach: L cells for the
        paper's ILM) are merged with their neighbours first. A colour ramp
        with percentage stops takes the whole array's height range first
        (one pass over a dask array, as the in-memory function does).

    Examples
    --------
    >>> import dask.array as da
    >>> from ilmshade.ilm import intensity_level_map as in_memory
    >>> z = np.random.default_rng(0).random((40, 30))
    >>> lazy = apply(da.from_array(z, chunks=(7, 5)), None, WindowProduct("ilm", IlmParams(levels=3)))
    >>> np.array_equal(lazy.compute(), in_memory(z, levels=3), equal_nan=True)
    True
    """
    product.validate()
    grid = _LazyGrid.of(z, cellsize)
    product = product.for_raster(grid.dy, grid.dx)  # a ground reach: the halo of its farthest rows
    if grid.lazy and (product.needs_height_range or product.needs_contrast_range):
        # Two lazy stages: what the product needs of the whole raster (dask reductions: the
        # height range, every scale's ILM counted into histograms), then the picture, whose blocks
        # take the product resolved from those.
        result = _map_windows(grid.data, product, grid.dy, grid.dx, grid.lazy_resolution(product))
        return grid.wrap(flip_grid(result, grid.flipped), product)
    if product.needs_height_range:
        height_range = grid.height_range()
        if height_range is not None:
            product = product.with_height_range(*height_range)
    if product.needs_contrast_range:  # numpy held by a DataArray: the whole ILM first (every scale's)
        ranges = [range_from_histogram(grid.histogram(grid.compute(first.validate())))
                  for first in product.contrast_passes]
        product = product.with_contrast_range(ranges if product.scale_weights is not None else ranges[0])
    return grid.wrap(grid.compute(product), product)


def shade_with_ilm(z, ilm, cellsize, product: WindowProduct):
    """``product`` (a shade) with a precomputed ILM (numpy, dask or DataArray of the same shape).

    Lambert is computed with a halo of 1 and combined with the ILM's blocks
    (a contrast ``"auto"`` from the given ILM's histogram); with a ``ramp``
    (``shade_color``), each cell's colour by height times that.
    """
    ramp = product.ramp
    product.validate()
    strength = check_strength(product.strength)
    grid = _LazyGrid.of(z, cellsize)
    light = grid.compute(dataclasses.replace(product, kind="lambert", ramp=None, contrast="none").validate())
    level = ilm.data if is_dataarray(ilm) else ilm
    if np.ndim(level) == 3 and np.shape(level)[0] == 1:  # one band, as rioxarray gives it
        level = level[0]
    shape = tuple(grid.data.shape)
    if tuple(np.shape(level)) != shape:
        raise ValueError(f"ilm must have the heightmap's shape {shape}; got {tuple(np.shape(level))}")
    contrast = check_contrast(product.contrast)
    if contrast == "auto" and is_dask(level):  # a dask reduction, resolved when the blocks are computed
        import dask

        level = _dask_array().asarray(level)
        contrast = dask.delayed(_range_or_none, pure=True)(grid.lazy_histogram(level))
    elif contrast == "auto":
        contrast = range_from_histogram(grid.histogram(level)) or "none"
    lazily = is_dask(light) or is_dask(level)
    if lazily:
        da = _dask_array()
        light = da.asarray(light)
        level = da.asarray(level).rechunk(light.chunks)
        result = da.map_blocks(combine, light, level, strength=strength, contrast=contrast, dtype=np.float32,
                               meta=np.empty((0, 0), dtype=np.float32))
    else:
        result = combine(light, np.asarray(level), strength, contrast)
    if ramp is not None:
        # The colour of every cell's true height (before z_factor), on the input's own grid.
        heights = flip_grid(grid.data, grid.flipped)
        height_range = grid.height_range()
        if lazily:
            heights = _dask_array().asarray(heights).rechunk(result.chunks)
            result = _dask_array().map_blocks(colored, heights, result, ramp=ramp, height_range=height_range,
                                              dtype=np.float32, new_axis=[2],
                                              chunks=result.chunks + ((3,),),
                                              meta=np.empty((0, 0, 0), dtype=np.float32))
        else:
            result = colored(np.asarray(heights), result, ramp, height_range)
    return grid.wrap(result, product)


def _block_histogram(block, step, block_info=None):
    """One block's darkening histogram of the rows ``"auto"`` counts (the raster's rows that are
    multiples of ``step``), as a (1, 1, bins) block."""
    first = 0 if block_info is None else block_info[0]["array-location"][0][0]
    return sampled_histogram(block, first, step)[None, None, :]


def _range_or_none(counts):
    return range_from_histogram(counts) or "none"


def _resolved(product: WindowProduct, lows, highs, totals) -> WindowProduct:
    """``product`` with the whole grid's height range (from every block's min and max) and the
    ``"auto"`` stretch of the summed histograms (:meth:`_LazyGrid.lazy_resolution`)."""
    if lows is not None:
        low, high = np.fmin.reduce(lows, axis=None), np.fmax.reduce(highs, axis=None)
        if not np.isnan(high):
            product = product.with_height_range(float(low), float(high))
    if totals is not None:
        ranges = [range_from_histogram(counts) for counts in totals]
        product = product.with_contrast_range(ranges if product.scale_weights is not None else ranges[0])
    return product


def _block_reduce(block, ufunc):
    return ufunc.reduce(block, axis=None, keepdims=True)


def _dask_array():
    import dask.array as da

    return da
