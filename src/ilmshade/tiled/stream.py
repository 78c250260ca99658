"""Streaming a raster file window by window into a GeoTIFF: tiles, their halo, the writer.

:func:`stream_raster` reads windows of a GDAL raster (:class:`~ilmshade.io.RasterSource`)
with their halo and writes each finished window into a tiled, compressed
GeoTIFF (optionally a Cloud-Optimized GeoTIFF), on the runners of
:mod:`ilmshade.tiled.runners`. Memory stays bounded by a few tiles whatever
the raster's size. This is what ``ilmshade ilm|shade --chunks N`` runs.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import lighting
from ..contrast import (
    HISTOGRAM_BINS,
    darkening_histogram,
    range_from_histogram,
    sample_rows,
    sample_step,
    sampled_histogram,
)
from ..encoding import BYTE_NODATA, intensity_to_byte
from ..errors import OutputError, RasterReadError
from ..io import check_output_path, geotiff, output_crs
from ..io.atomic import TEMP_FOLDER_SUFFIX, atomic_output, signals_held, temp_prefix
from ..io.formats import files_read_with
from ..io.source import RasterSource
from ..kernels import choice
from ..progress import phase
from ..terrain import check_magnitudes, heights_checked
from .product import WindowProduct, compute_together, horizons_only, kernel_guard
from .runners import run_all, runner_for, tiles_at_once, window_array

__all__ = ["Tile", "plan_tiles", "stream_raster", "stream_together", "raster_statistics", "StreamSummary",
           "fitting_chunks", "check_tiles_fit", "DEFAULT_CHUNKS"]

#: Tile side of streamed rasters when ``--chunks`` is not given.
DEFAULT_CHUNKS = 2048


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
    tiles: list[Tile] = []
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
    output_type: str = "byte"  # or "float32", "histogram", "levels" (the ILMs kept, their histograms back)
    passes: tuple = ()  # for "levels": the ILM products of the contrast's first pass (contrast_passes)
    kept: str | None = None  # the folder of every tile's ILMs, kept by a "levels" pass
    parts: tuple[int, int] = (0, 0)  # for "levels": the tiles of the second pass, whose ILMs each file keeps
    together: tuple = ()  # several products of the same rays, computed in one walk (stream_together)
    step: int = 1  # the "auto" histogram counts the raster's rows that are multiples of this (sample_step)
    largest: int = 0  # cells of the job's largest read window (a tile thread's array for them: window_array)


@dataclass
class _TileResult:
    tile: Tile
    data: Any  # (bands, rows, cols) in the output's type; a list of them for products together
    valid: int  # cells with data in the window
    low: Any  # min / max of the values (heights for statistics), NaN if none; lists for products together
    high: Any


@dataclass
class _Totals:
    """The cells with data and the least and greatest value of the tiles added so far."""

    valid: int = 0
    least: float = math.inf
    most: float = -math.inf

    def add(self, valid: int, low: float, high: float) -> None:
        """One tile's: its cells with data and its values' range (NaN, NaN where it has none)."""
        self.valid += valid
        if not math.isnan(low):
            self.least, self.most = min(self.least, low), max(self.most, high)

    @property
    def low(self) -> float:
        return self.least if self.least != math.inf else math.nan

    @property
    def high(self) -> float:
        return self.most if self.most != -math.inf else math.nan


def _range(values: np.ndarray) -> tuple[float, float]:
    """The least and greatest value with data (NaN, NaN where none): one pass each, no copy."""
    flat = np.asarray(values).reshape(-1)
    if flat.size == 0:
        return math.nan, math.nan
    if flat.dtype.kind != "f":  # bytes: no NaN
        return float(flat.min()), float(flat.max())
    return float(np.fmin.reduce(flat)), float(np.fmax.reduce(flat))  # fmin and fmax skip NaN


class LevelsNotKept(OSError):
    """Writing a tile's kept ILMs failed (a full disk, a file size limit): OUT cannot be written."""


def _levels_file(folder: str, window, index: int) -> str:
    return os.path.join(folder, f"r{window[0]}c{window[2]}.{index}.f32")


def _keep_levels(task: _TileTask, heights: np.ndarray, valid: int) -> _TileResult:
    """The first pass of ``"auto"`` on one tile: every pass's ILM of its cells kept in files (raw
    float32, exact; one per tile of the second pass) unless there is no folder for them, their
    darkening histograms handed back (one row per pass). Without a folder, only the rows the
    histograms count are computed (:func:`ilmshade.contrast.sample_rows`)."""
    assert task.product is not None
    inner = task.tile.inner
    r0, r1, c0, c1 = task.tile.window
    counts = np.zeros((len(task.passes), HISTOGRAM_BINS), dtype=np.int64)
    rows = None if task.kept is not None or task.step == 1 else sample_rows(r0, r1 - r0, task.step)
    if rows is not None and rows.size == 0:  # none of the tile's rows is counted
        return _TileResult(task.tile, counts, valid, math.nan, math.nan)
    levels = task.product.pass_levels(heights, task.dy, task.dx, keep=inner, rows=rows)  # each on its own halo
    for index in range(len(task.passes)):
        with kernel_guard():
            level = next(levels)
        counts[index] = darkening_histogram(level)
        if task.kept is None:  # computed again in the second pass
            continue
        folder = task.kept
        for part in plan_tiles((r1 - r0, c1 - c0), task.parts, 0):
            q0, q1, p0, p1 = part.window
            try:
                with open(_levels_file(folder, (r0 + q0, 0, c0 + p0), index), "wb") as fh:
                    np.ascontiguousarray(level[q0:q1, p0:p1]).tofile(fh)
            except OSError as err:
                raise LevelsNotKept(str(err)) from None
        del level
    return _TileResult(task.tile, counts, valid, math.nan, math.nan)


class _KeptLevels:
    """A tile's kept ILMs, one at a time, on its read window (the halo, never read but by itself, NaN)."""

    def __init__(self, task: _TileTask, shape):
        self.task, self.shape = task, tuple(shape)

    def __getitem__(self, index: int) -> np.ndarray:
        task = self.task
        assert task.kept is not None
        r0, r1, c0, c1 = task.tile.window
        stored = np.fromfile(_levels_file(task.kept, task.tile.window, index), dtype=np.float32)
        return _in_window(self.shape, task.tile.inner, stored.reshape(r1 - r0, c1 - c0))


def _in_window(shape, inside, level: np.ndarray) -> np.ndarray:
    """A tile's ILM on a window of ``shape`` around it, NaN outside (never read but by itself)."""
    out = np.full(shape, np.nan, dtype=np.float32)
    out[inside] = level
    return out


def _remove_levels(folder: str, tile: Tile, passes: int) -> None:
    for index in range(passes):
        with contextlib.suppress(FileNotFoundError):
            os.unlink(_levels_file(folder, tile.window, index))


#: Rows of a tile's picture made at once on overviews (:func:`_strips_on_own_halos`): every scale,
#: the light and the output's bytes of this many rows, so that no scale of the whole tile is held.
#: The numbers are the same whatever it is (each row's are its own).
PICTURE_STRIP_ROWS = 256


def _strips_on_own_halos(task: _TileTask, heights: np.ndarray):
    """A tile's product (its cells only), :data:`PICTURE_STRIP_ROWS` rows at a time: ``(first, stop,
    values)``, rows from the tile's first; each scale of its look computed on those rows and that
    scale's own halo (the near scale a few cells around, the far ones on their overviews, walked once
    for the tile: :class:`ilmshade.scales.ScaleWindow`), then the light on one cell around.

    The scales of a strip are weighted into its level map as they come (only the one in hand is held,
    and the near scale until the last far one is done), which is then set on the light's window (NaN
    on its ring of one cell, never read but by itself).
    """
    from ..scales import ScaleWindow
    from ..terrain import as_grid

    assert task.product is not None
    product = task.product
    inner = task.tile.inner
    rows, cols = heights.shape
    c0, c1 = max(0, inner[1].start - 1), min(cols, inner[1].stop + 1)
    grid, dy, dx = as_grid(heights, (task.dy, task.dx), product.light.z_factor)
    window = ScaleWindow(grid, dy, dx, product.ilm, product.overview, product.backend, keep=inner, only=product.scale)
    top, strip = inner[0].start, PICTURE_STRIP_ROWS
    for first in range(0, window.rows, strip):
        stop = min(window.rows, first + strip)
        r_lo, r_hi = top + first, top + stop
        r0, r1 = max(0, r_lo - 1), min(rows, r_hi + 1)
        inside = (slice(r_lo - r0, r_hi - r0), slice(inner[1].start - c0, inner[1].stop - c0))
        with choice.part_of(window.rows / (stop - first)):  # the kernels the whole tile would take
            levels = _InOrder(window.levels(first, stop), len(product.contrast_passes))
            if product.scale_weights is not None:
                level = lighting.scaled_level(grid[r_lo:r_hi, inner[1]], dy[r_lo:r_hi], dx[r_lo:r_hi], product.ilm,
                                              product.scale_weights, product.contrast, product.backend,
                                              levels=levels, overview=product.overview)[0]
            else:  # one scale of a look alone
                level = levels[0]
            del levels
            ringed = _in_window((r1 - r0, c1 - c0), inside, level)
            del level  # the ringed copy is all the light needs
            part = product.from_level(heights[r0:r1, c0:c1], task.dy[r0:r1], task.dx[r0:r1], ringed)[inside]
        yield first, stop, part


def _horizons_in_strips(task: _TileTask, heights: np.ndarray, products) -> list[np.ndarray]:
    """A tile's cells of horizon products (:func:`horizons_only`; walked together where they can be),
    ``(1, rows, cols)`` float32 each, :data:`PICTURE_STRIP_ROWS` rows at a time: each strip walked from its
    rows alone, on the rows within the rays' reach of it, so that no product of the whole window is held
    beside the tile's."""
    inner = task.tile.inner
    reach = max(product.halo for product in products)  # rows beyond it are never read
    count, strip = inner[0].stop - inner[0].start, PICTURE_STRIP_ROWS
    out = [np.empty((1, count, inner[1].stop - inner[1].start), dtype=np.float32) for _ in products]
    for first in range(0, count, strip):
        r_lo, r_hi = inner[0].start + first, inner[0].start + min(count, first + strip)
        r0, r1 = max(0, r_lo - reach), min(heights.shape[0], r_hi + reach)
        with choice.part_of(count / (r_hi - r_lo)):
            parts = compute_together(products, heights[r0:r1], task.dy[r0:r1], task.dx[r0:r1],
                                     rows=np.arange(r_lo - r0, r_hi - r0))
        for whole, part in zip(out, parts):
            whole[0, first:first + r_hi - r_lo] = part[:, inner[1]]
    return out


class _InOrder:
    """A tile's ILMs as they are computed, taken one at a time and in order; the generator is
    closed when the last is taken, so what it held for the far scales (the near scale) goes too."""

    def __init__(self, levels, count: int):
        self.levels, self.count, self.taken = levels, count, 0

    def __getitem__(self, index: int) -> np.ndarray:
        if index != self.taken:
            raise IndexError(f"the ILMs of a tile are taken in order: asked for {index}, next is {self.taken}")
        self.taken += 1
        level = next(self.levels)
        if self.taken == self.count:
            self.levels.close()
        return level


def _run_tile(task: _TileTask) -> _TileResult:
    """Read one tile's window with its halo, compute, keep the inner part, encode.

    The tile's own cells are checked once (:func:`ilmshade.terrain.check_magnitudes`; its halo is
    other tiles' own), not again by every function its product runs on the window.
    """
    r0, r1, c0, c1 = task.tile.read_window
    into = window_array((r1 - r0, c1 - c0), task.reader.dtype, task.largest)
    heights = task.reader.read(task.tile.read_window, out=into)
    inner = task.tile.inner
    valid = int(np.count_nonzero(~np.isnan(heights[inner])))
    if task.product is None:
        low, high = _range(heights[inner])
        return _TileResult(task.tile, None, valid, low, high)
    check_magnitudes(heights[inner], task.product.light.z_factor)
    if task.output_type == "levels":
        with heights_checked():
            return _keep_levels(task, heights, valid)
    if task.together:  # the sky-view factor and openness from one walk of the rays
        with kernel_guard(), heights_checked():
            if horizons_only(task.together):
                parts = _horizons_in_strips(task, heights, task.together)
            else:
                parts = [np.ascontiguousarray(np.asarray(v)[inner][None], dtype=np.float32)
                         for v in compute_together(task.together, heights, task.dy, task.dx)]
        ranges = [_range(v) for v in parts]
        return _TileResult(task.tile, parts, valid, [r[0] for r in ranges], [r[1] for r in ranges])
    with kernel_guard(), heights_checked():
        if task.kept is not None:  # the ILMs of the first pass, not computed again
            values = task.product.from_levels(heights, task.dy, task.dx, _KeptLevels(task, heights.shape))[inner]
        elif task.product.on_overviews:
            return _strips_result(task, heights, valid)
        elif horizons_only([task.product]):
            values = _horizons_in_strips(task, heights, [task.product])[0][0]
        else:
            values = task.product(heights, task.dy, task.dx)[inner]
    del heights
    low, high = _range(values)
    if task.output_type == "histogram":  # the darkening's histogram of an ILM tile ("auto" contrast)
        return _TileResult(task.tile, sampled_histogram(values, task.tile.window[0], task.step), valid, low, high)
    return _TileResult(task.tile, _encoded(values, task.output_type), valid, low, high)


def _encoded(values: np.ndarray, output_type: str) -> np.ndarray:
    """A tile's (or a strip's) values as written: ``(bands, rows, cols)`` of bytes or float32."""
    bands = np.moveaxis(values, -1, 0) if values.ndim == 3 else values[None]
    if output_type == "byte" and bands.dtype == np.uint8:  # a product of bytes (lambert_bytes)
        return np.ascontiguousarray(bands)
    if output_type == "byte":
        return intensity_to_byte(bands)
    return np.ascontiguousarray(bands, dtype=np.float32)


def _strips_result(task: _TileTask, heights: np.ndarray, valid: int) -> _TileResult:
    """A tile on overviews made strip by strip (:func:`_strips_on_own_halos`), each strip encoded (or
    its histogram counted) as it comes: what it holds beside its heights is its output and a strip's
    arrays, not a tile of every scale."""
    inner = task.tile.inner
    data = None
    low = high = math.nan
    for first, stop, part in _strips_on_own_halos(task, heights):
        if task.output_type == "histogram":  # the darkening's histogram of an ILM tile ("auto" contrast)
            counts = sampled_histogram(part, task.tile.window[0] + first, task.step)
            data = counts if data is None else data + counts
        else:
            encoded = _encoded(part, task.output_type)
            if data is None:
                data = np.empty((encoded.shape[0], inner[0].stop - inner[0].start) + encoded.shape[2:],
                                encoded.dtype)
            data[:, first:stop] = encoded
        part_low, part_high = _range(part)
        low, high = float(np.fmin(low, part_low)), float(np.fmax(high, part_high))  # fmin and fmax skip NaN
    assert data is not None  # a tile has a row
    return _TileResult(task.tile, data, valid, low, high)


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
    from ..io.limits import BYTES_PER_CELL, usable_memory

    here = tiles_at_once(scheduler, threads)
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
    from ..io.limits import check_tile_fits

    here = tiles_at_once(scheduler, threads)
    if not tiles or here is None:
        return
    at_once, where = here
    cells = max((t.read_window[1] - t.read_window[0]) * (t.read_window[3] - t.read_window[2])
                for t in tiles)
    side = max(max(t.window[1] - t.window[0], t.window[3] - t.window[2]) for t in tiles)
    check_tile_fits(cells, at_once, tile=side, halo=halo, where=where, what=what)


def _tasks(source: RasterSource, tiles, product, output_type="byte", *, passes=(), kept=None, parts=(0, 0),
           together=(), step=1):
    reader = source.reader()
    largest = max(((w[1] - w[0]) * (w[3] - w[2]) for w in (tile.read_window for tile in tiles)), default=0)
    out = []
    for tile in tiles:
        r0, r1 = tile.read_window[:2]
        out.append(_TileTask(reader, product, tile, source.dy[r0:r1].copy(), source.dx[r0:r1].copy(),
                             output_type, tuple(passes), kept, tuple(parts), tuple(together), int(step), largest))
    return out


def _second_pass_tiles(tile_shape, block) -> tuple[int, int]:
    """The tiles of a second pass that reads kept ILMs: a quarter of the first's (halves of each
    side that stay whole GeoTIFF blocks), as its windows need a halo of one cell only and so less
    memory at a time.

    Examples
    --------
    >>> _second_pass_tiles((2048, 2048), (256, 256)), _second_pass_tiles((768, 512), (256, 256))
    ((1024, 1024), (768, 256))
    """
    rows, cols = (int(side) // 2 if (int(side) // int(b)) % 2 == 0 else int(side)
                  for side, b in zip(tile_shape, block))
    return rows, cols


#: Bytes on disk a streamed ``"auto"`` keeps per cell and per ILM of its first pass (float32, exact).
KEPT_BYTES_PER_CELL = 4


@contextlib.contextmanager
def _level_store(out: Path, shape, passes: int, product: WindowProduct, scheduler, threads):
    """A temporary folder beside ``out`` for the first pass's ILMs, removed at the end; None where
    they cannot be kept (tiles on a remote cluster, which cannot reach it; too little disk space):
    the second pass then computes them again."""
    rows, cols = (int(n) for n in shape)
    need = rows * cols * KEPT_BYTES_PER_CELL * passes
    written = rows * cols * product.bands * product.dtype.itemsize  # the output, at worst uncompressed
    try:
        free = shutil.disk_usage(out.parent).free
    except OSError:
        free = 0
    if tiles_at_once(scheduler, threads) is None or need + written + 2**26 > free:
        yield None
        return
    try:
        # Named as atomic_output's temporary folders are, so that a run killed with SIGKILL leaves
        # one the next run in this folder removes (io.atomic.remove_stale_temporaries).
        folder = tempfile.mkdtemp(prefix=temp_prefix(out), suffix=TEMP_FOLDER_SUFFIX, dir=out.parent)
    except OSError:  # OUT's folder not writable: the output's own checks say so, with one line
        yield None
        return
    try:
        yield folder
    finally:
        # A run stopped early (Ctrl-C, SIGTERM) leaves its threads to finish the tile in hand; one may
        # write into the folder while it is removed, so it is removed until it is gone (a thread that
        # finishes later finds no folder: its write fails, and nobody waits for that tile).
        for _ in range(50):
            shutil.rmtree(folder, ignore_errors=True)
            if not os.path.exists(folder):
                break
            time.sleep(0.05)


def raster_statistics(source: RasterSource, *, chunks: int = DEFAULT_CHUNKS, runner=None,
                      scheduler=None, threads=None, progress=None):
    """Cells with data and the min/max height of a raster, read tile by tile.

    Returns
    -------
    valid : int
    low, high : float (NaN when every cell is nodata)
    """
    tiles = plan_tiles(source.shape, (chunks, chunks), 0)
    totals = _Totals()
    with runner_for(runner, scheduler, threads) as run:
        run_all(run, _run_tile, _tasks(source, tiles, None), lambda r: totals.add(r.valid, r.low, r.high),
                progress)
    return totals.valid, totals.low, totals.high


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
    product: WindowProduct | None = None  # what was computed: levels in cells, the contrast's numbers

    @property
    def how(self) -> str:
        """A phrase for the result line, e.g. ``streamed in 100 tiles of 2048 × 2048 …``."""
        return (f"streamed in {self.tiles} tile{'s' * (self.tiles != 1)} of "
                f"{self.tile_shape[0]} × {self.tile_shape[1]} {self.where}")


def _tile_shape(chunks: int, block, alignment: int = 1) -> tuple[int, int]:
    """``chunks`` rounded up to whole GeoTIFF blocks, and to a multiple of ``alignment`` (a look's
    overview blocks: a tile's blocks are then the whole raster's)."""
    rows, cols = (-(-int(chunks) // step) * step for step in (math.lcm(int(b), int(alignment)) for b in block))
    return rows, cols


def _geotiff_path(output, overwrite: bool) -> Path:
    """OUT checked (:func:`ilmshade.io.check_output_path`), and a GeoTIFF: all that streaming writes."""
    out = check_output_path(output, overwrite)
    if out.suffix.lower() not in (".tif", ".tiff"):
        raise OutputError(f"{out}: streaming (tile by tile) writes GeoTIFF only; the output must end "
                          "in .tif or .tiff")
    return out


def _check_chunks(chunks) -> None:
    if isinstance(chunks, bool) or not isinstance(chunks, (int, np.integer)) or chunks < 1:
        raise ValueError(f"chunks must be a positive whole number of cells; got {chunks!r}")


def _tile_plan(source: RasterSource, chunks: int, block, products, scheduler, threads):
    """``(tile_shape, halo, tiles)`` for ``products`` (validated) on ``source``, refused before any tile
    is read where the tiles computed at once would not fit in memory (:func:`check_tiles_fit`)."""
    tile_shape = _tile_shape(int(chunks), block, max(p.alignment for p in products))
    halo = max(p.halo_for(source.shape) for p in products)
    tiles = plan_tiles(source.shape, tile_shape, halo)
    check_tiles_fit(tiles, tile_shape, halo, scheduler, threads, what=str(source.path))
    return tile_shape, halo, tiles


@contextlib.contextmanager
def _stream_memory():
    """A streamed job's memory: freed temporaries reused or handed back (:func:`ilmshade.io.limits.
    return_freed_memory`), and GDAL's block cache bounded to the job's plan for the whole run (the
    tiles, then the read-back check) unless ``GDAL_CACHEMAX`` says otherwise; rasterio sets it for the
    process (GDALSetCacheMax) and restores it at the end."""
    import rasterio

    from ..io.limits import return_freed_memory, stream_block_cache

    return_freed_memory()
    cache = {} if os.environ.get("GDAL_CACHEMAX") else {"GDAL_CACHEMAX": stream_block_cache()}
    with rasterio.Env(**cache):
        yield


def _tiles_name(tmp: Path) -> Path:
    """The tiled first copy of a COG, beside its temporary name."""
    return tmp.with_name(tmp.name[:-len(tmp.suffix)] + ".tiles" + tmp.suffix)


def stream_raster(source: RasterSource, output, product: WindowProduct, *,
                  chunks: int = DEFAULT_CHUNKS, output_type: str = "byte", creation_options=None,
                  cog: bool = False, overwrite: bool = False, scheduler: str | None = None,
                  threads: int | None = None, progress=None, overviews: bool = False,
                  tags: Callable[[WindowProduct], dict] | None = None) -> StreamSummary:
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
        The tiles' pass. Without it, every pass is reported to the reporter
        in force (:mod:`ilmshade.progress`): ``"statistics"`` (the height
        range, for a ramp), ``"histogram"`` (the contrast's first pass),
        ``"tiles"``, then the writer's ``"overviews"``, ``"cog"`` and
        ``"verifying"``.
    overviews : bool
        Add averaged overviews (``--overviews``; a COG has them anyway).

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
    started = time.perf_counter()
    out = _geotiff_path(output, overwrite)
    if output_type not in ("byte", "float32"):
        raise ValueError(f"output_type must be byte or float32; got {output_type!r}")
    _check_chunks(chunks)
    user_options = geotiff.creation_options(creation_options)  # refuses bad --co before any work
    block = geotiff.stream_block_shape(creation_options, int(chunks))
    product = product.for_raster(source.dy, source.dx)  # a ground reach: the halo of its farthest rows
    product.validate()
    tile_shape, halo, tiles = _tile_plan(source, chunks, block, [product], scheduler, threads)
    rows, cols = source.shape
    dtype = "uint8" if output_type == "byte" else "float32"
    nodata = BYTE_NODATA if output_type == "byte" else math.nan
    totals = _Totals()

    # The kept ILMs' folder (in the stack) is removed after the runner is closed.
    with _stream_memory(), contextlib.ExitStack() as stack, runner_for(None, scheduler, threads) as runner:
        kept = None
        if product.needs_height_range:
            _, low, high = raster_statistics(source, chunks=max(tile_shape), runner=runner,
                                             progress=phase("statistics"))
            if not math.isnan(low):
                product = product.with_height_range(low, high)
        if product.needs_contrast_range:
            # A first pass over every tile's ILM (one per scale of a look with scale weights): their
            # histograms add up to the whole raster's, so the stretch is the one the whole raster in
            # memory gets.
            # Each tile's ILMs are kept (exactly, float32) in a temporary folder beside OUT and read
            # back by the second pass, which then walks no ray again (1 for Lambert's gradient).
            ranges = []
            passes = product.contrast_passes
            tick = phase("histogram")  # one phase over every pass
            # A large raster's histograms count every step-th row only (contrast.sample_step): the first
            # pass computes those rows' ILMs alone, and the second computes every ILM again. So does a look
            # on overviews, each scale on its own halo: cheaper than writing and reading them back.
            step = sample_step(source.shape)
            recompute = product.on_overviews or step > 1
            if not recompute:
                with signals_held():  # the folder made and its removal registered, or neither (SIGTERM in between)
                    kept = stack.enter_context(_level_store(out, source.shape, len(passes), product, scheduler,
                                                            threads))
            parts = _second_pass_tiles(tile_shape, block)
            if kept is not None or recompute:
                totals_counts = np.zeros((len(passes), HISTOGRAM_BINS), dtype=np.int64)

                def count_all(result: _TileResult):
                    assert result.data is not None  # "levels" tiles carry one histogram per pass
                    totals_counts[:] += result.data

                scales = len(passes)

                def report_all(done: int, total: int):
                    if tick is not None:  # counted in ILMs, as when each scale was a pass of its own
                        tick(done * scales, total * scales)

                try:
                    run_all(runner, _run_tile, _tasks(source, tiles, product, "levels", passes=passes, kept=kept,
                                                      parts=parts, step=step), count_all, report_all)
                except LevelsNotKept as err:
                    raise OutputError(f"cannot write {out}: the ILMs the first pass keeps beside it could not be "
                                      f"written ({err}); is the disk full? Nothing was written") from None
                ranges = [range_from_histogram(counts) for counts in totals_counts]
                passes = []  # every pass done
            for index, first in enumerate(passes):
                counts = np.zeros(HISTOGRAM_BINS, dtype=np.int64)

                def count(result: _TileResult, counts=counts):
                    assert result.data is not None  # histogram tiles carry their counts
                    counts[:] += result.data

                def report(done: int, total: int, index=index):
                    if tick is not None:
                        tick(index * total + done, len(passes) * total)

                run_all(runner, _run_tile, _tasks(source, tiles, first, "histogram", step=step), count, report)
                ranges.append(range_from_histogram(counts))
            product = product.with_contrast_range(ranges if product.scale_weights is not None else ranges[0])
        with atomic_output(out, overwrite=overwrite, reads=files_read_with) as tmp:
            target = _tiles_name(tmp) if cog else tmp
            try:
                with geotiff.open_for_windows(target, rows=rows, cols=cols, count=product.bands,
                                              dtype=dtype, nodata=nodata, transform=source.file_transform,
                                              crs=output_crs(source.crs, str(out)), rgb=product.bands == 3,
                                              options=user_options if not cog else None, block=block,
                                              final_name=str(out)) as dst:
                    if tags is not None:  # the parameters, with the contrast as resolved for the whole raster
                        dst.update_tags(**tags(product))

                    def write(result: _TileResult):
                        assert result.data is not None  # tiles of a product carry data
                        geotiff.write_window(dst, *source.to_file(result.data, result.tile.window), final_name=str(out))
                        if kept is not None:  # its ILMs are no longer needed
                            _remove_levels(kept, result.tile, len(product.contrast_passes))
                        totals.add(result.valid, result.low, result.high)

                    if kept is not None:  # the kept ILMs are read, not computed: Lambert's halo is enough
                        tasks = _tasks(source, plan_tiles(source.shape, parts, 1), product, output_type, kept=kept)
                    else:
                        tasks = _tasks(source, tiles, product, output_type)
                    run_all(runner, _run_tile, tasks, write, progress if progress is not None else phase("tiles"))
                if not totals.valid:
                    raise RasterReadError(f"{source.path} holds no data: every cell is nodata")
                _finish(target, tmp, out, cog=cog, overviews=overviews, creation_options=creation_options)
            finally:
                if cog:
                    _remove_tiles_file(target)
        where = runner.description
    return StreamSummary(out, (rows, cols), tile_shape, len(tiles), where, totals.low, totals.high,
                         time.perf_counter() - started, product)


def _finish(target: Path, tmp: Path, out: Path, *, cog: bool, overviews: bool, creation_options) -> None:
    """A written output's last steps: copied to a COG (which reads the tiles back and verifies the
    COG it writes), or its overviews added and the file verified."""
    if cog:
        geotiff.copy_to_cog(target, tmp, options=creation_options, final_name=str(out))
        return
    if overviews:
        geotiff.add_overviews(tmp, final_name=str(out))
    geotiff.verify(tmp, final_name=str(out))


def _remove_tiles_file(target: Path) -> None:
    """A COG's tiled first copy and its side file, once the COG is written (or the run failed)."""
    for leftover in (target, Path(str(target) + ".aux.xml")):
        with contextlib.suppress(FileNotFoundError):
            os.unlink(leftover)


def stream_together(source: RasterSource, outputs, *, chunks: int = DEFAULT_CHUNKS, creation_options=None,
                    cog: bool = False, overwrite: bool = False, scheduler: str | None = None,
                    threads: int | None = None, progress=None, overviews: bool = False,
                    tags=None) -> list[StreamSummary]:
    """Several products of the same rays streamed in one pass, each into its float32 GeoTIFF.

    ``outputs``: ``[(path, product), ...]``, products that need nothing of the
    whole raster first (the sky-view factor and positive openness: no
    contrast, no ramp). Each tile is read once and its rays walked once
    (:func:`~ilmshade.tiled.product.compute_together`), and every output
    is written as its tiles finish, each exactly what :func:`stream_raster`
    writes of its product alone. Options as :func:`stream_raster`;
    ``tags(product)`` the metadata of each. Returns one summary an output.
    """
    started = time.perf_counter()
    paths = [_geotiff_path(path, overwrite) for path, _ in outputs]
    products = [product.for_raster(source.dy, source.dx).validate() for _, product in outputs]
    if any(p.needs_contrast_range or p.needs_height_range for p in products):
        raise ValueError("stream_together takes products that need nothing of the whole raster first")
    _check_chunks(chunks)
    user_options = geotiff.creation_options(creation_options)
    block = geotiff.stream_block_shape(creation_options, int(chunks))
    tile_shape, halo, tiles = _tile_plan(source, chunks, block, products, scheduler, threads)
    rows, cols = source.shape
    totals = [_Totals() for _ in products]

    with _stream_memory(), contextlib.ExitStack() as published, runner_for(None, scheduler, threads) as runner:
        temporaries = [published.enter_context(atomic_output(out, overwrite=overwrite, reads=files_read_with))
                       for out in paths]
        targets = [_tiles_name(tmp) if cog else tmp for tmp in temporaries]
        try:
            with contextlib.ExitStack() as open_files:
                datasets = [open_files.enter_context(geotiff.open_for_windows(
                    target, rows=rows, cols=cols, count=product.bands, dtype="float32", nodata=math.nan,
                    transform=source.file_transform, crs=output_crs(source.crs, str(out)),
                    options=user_options if not cog else None, block=block, final_name=str(out)))
                    for target, product, out in zip(targets, products, paths)]
                if tags is not None:
                    for dst, product in zip(datasets, products):
                        dst.update_tags(**tags(product))

                def write(result: _TileResult):
                    for dst, data, out, total, low, high in zip(datasets, result.data, paths, totals, result.low,
                                                                result.high):
                        geotiff.write_window(dst, *source.to_file(data, result.tile.window), final_name=str(out))
                        total.add(result.valid, low, high)

                run_all(runner, _run_tile, _tasks(source, tiles, products[0], "float32", together=products), write,
                        progress if progress is not None else phase("tiles"))
            if not totals[0].valid:
                raise RasterReadError(f"{source.path} holds no data: every cell is nodata")
            for target, tmp, out in zip(targets, temporaries, paths):
                _finish(target, tmp, out, cog=cog, overviews=overviews, creation_options=creation_options)
        finally:
            if cog:
                for target in targets:
                    _remove_tiles_file(target)
        where = runner.description
    seconds = time.perf_counter() - started
    return [StreamSummary(out, (rows, cols), tile_shape, len(tiles), where, total.low, total.high, seconds, product)
            for out, total, product in zip(paths, totals, products)]
