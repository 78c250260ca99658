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
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..contrast import HISTOGRAM_BINS, darkening_histogram, range_from_histogram
from ..encoding import BYTE_NODATA, intensity_to_byte
from ..errors import OutputError, RasterReadError
from ..io import check_output_path, geotiff, output_crs
from ..io.atomic import atomic_output
from ..io.formats import files_read_with
from ..io.source import RasterSource
from ..progress import phase
from .product import WindowProduct, kernel_guard
from .runners import run_all, runner_for, tiles_at_once

__all__ = ["Tile", "plan_tiles", "stream_raster", "raster_statistics", "StreamSummary", "fitting_chunks",
           "check_tiles_fit", "DEFAULT_CHUNKS"]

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
    with kernel_guard():
        values = task.product(heights, task.dy, task.dx)
    del heights
    values = values[inner]
    low, high = _range(values)
    if task.output_type == "histogram":  # the darkening's histogram of an ILM tile ("auto" contrast)
        return _TileResult(task.tile, darkening_histogram(values), valid, low, high)
    bands = np.moveaxis(values, -1, 0) if values.ndim == 3 else values[None]
    if task.output_type == "byte" and bands.dtype == np.uint8:  # a product of bytes (lambert_bytes)
        data = np.ascontiguousarray(bands)
    elif task.output_type == "byte":
        data = intensity_to_byte(bands)
    else:
        data = np.ascontiguousarray(bands, dtype=np.float32)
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


def _tasks(source: RasterSource, tiles, product, output_type="byte"):
    reader = source.reader()
    out = []
    for tile in tiles:
        r0, r1 = tile.read_window[:2]
        out.append(_TileTask(reader, product, tile, source.dy[r0:r1].copy(), source.dx[r0:r1].copy(),
                             output_type))
    return out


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

    with runner_for(runner, scheduler, threads) as run:
        run_all(run, _run_tile, _tasks(source, tiles, None), take, progress)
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
    product: WindowProduct | None = None  # what was computed: levels in cells, the contrast's numbers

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
    product = product.for_raster(source.dy, source.dx)  # a ground reach: the halo of its farthest rows
    product.validate()
    halo = product.halo_for(source.shape)
    tiles = plan_tiles(source.shape, tile_shape, halo)
    check_tiles_fit(tiles, tile_shape, halo, scheduler, threads, what=str(source.path))
    rows, cols = source.shape
    dtype = "uint8" if output_type == "byte" else "float32"
    nodata = BYTE_NODATA if output_type == "byte" else math.nan
    totals = {"valid": 0, "low": math.inf, "high": -math.inf}

    with runner_for(None, scheduler, threads) as runner:
        if product.needs_height_range:
            _, low, high = raster_statistics(source, chunks=max(tile_shape), runner=runner,
                                             progress=phase("statistics"))
            if not math.isnan(low):
                product = product.with_height_range(low, high)
        if product.needs_contrast_range:
            # A first pass over every tile's ILM (one per scale of a look with scale weights): their
            # histograms add up to the whole raster's, so the stretch is the one the whole raster in
            # memory gets.
            ranges = []
            passes = product.contrast_passes
            tick = phase("histogram")  # one phase over every pass
            for index, first in enumerate(passes):
                counts = np.zeros(HISTOGRAM_BINS, dtype=np.int64)

                def count(result: _TileResult, counts=counts):
                    assert result.data is not None  # histogram tiles carry their counts
                    counts[:] += result.data

                def report(done: int, total: int, index=index):
                    if tick is not None:
                        tick(index * total + done, len(passes) * total)

                run_all(runner, _run_tile, _tasks(source, tiles, first, "histogram"), count, report)
                ranges.append(range_from_histogram(counts))
            product = product.with_contrast_range(ranges if product.scale_weights is not None else ranges[0])
        with atomic_output(out, overwrite=overwrite, reads=files_read_with) as tmp:
            target = tmp.with_name(tmp.name[:-len(tmp.suffix)] + ".tiles" + tmp.suffix) if cog else tmp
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
                        totals["valid"] += result.valid
                        if not math.isnan(result.low):
                            totals["low"] = min(totals["low"], result.low)
                            totals["high"] = max(totals["high"], result.high)

                    run_all(runner, _run_tile, _tasks(source, tiles, product, output_type), write,
                            progress if progress is not None else phase("tiles"))
                if not totals["valid"]:
                    raise RasterReadError(f"{source.path} holds no data: every cell is nodata")
                if cog:  # copy_to_cog reads the tiles back and verifies the COG it writes
                    geotiff.copy_to_cog(target, tmp, options=creation_options, final_name=str(out))
                else:
                    if overviews:
                        geotiff.add_overviews(tmp, final_name=str(out))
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
                         time.perf_counter() - started, product)
