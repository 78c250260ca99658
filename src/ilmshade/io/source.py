"""Opening a heightmap file: every check of the path and the terrain options, one raster source.

:func:`open_raster` is the one way a GDAL raster is opened: it checks the
path, ``--height-range``, ``-s`` and ``--cellsize`` (in that order, one message
each), reads the header (:class:`~ilmshade.io.gdal_read.WindowedRaster`: band,
nodata rule, north-up orientation, scale/offset, units), refuses absurd sizes
and derives the per-row cell sizes. The :class:`RasterSource` it returns reads
any window, or the whole raster, with the same rules:
:func:`ilmshade.io.read_heightmap` reads it whole, :mod:`ilmshade.tiled`
tile by tile. PNG and ``.npy`` files are read whole by their own readers.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import IlmshadeError, RasterReadError, RasterTooLargeError
from ..terrain import cellsize_from_transform, resolve_cellsize
from .limits import MAX_CELLS, MAX_SIDE

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["open_raster", "RasterSource", "WHOLE_FILE_SUFFIXES", "infinite_to_nodata", "warn_infinite",
           "is_virtual", "check_input_path", "check_read_options", "cellsize_of"]

#: Inputs read whole, never in windows: NumPy arrays and images Pillow reads.
WHOLE_FILE_SUFFIXES = (".npy", ".png", ".jpg", ".jpeg", ".bmp", ".gif", ".webp")


def is_virtual(name: str) -> bool:
    """Whether ``name`` is one of GDAL's virtual file systems (``/vsizip/…``) or a URL, not a path."""
    return name.startswith("/vsi") or "://" in name


def check_input_path(name: str) -> None:
    """Refuse, in one line, an input path that is missing, a broken link, a folder or unreadable."""
    if is_virtual(name):
        return
    if not os.path.lexists(name):
        raise RasterReadError(f"{name} does not exist; check the path")
    if not os.path.exists(name):
        raise RasterReadError(f"{name} is a broken link; check where it points")
    if os.path.isdir(name):
        raise RasterReadError(f"{name} is a folder, not a raster file; give the path of a file in it")
    if not os.path.isfile(name):
        raise RasterReadError(f"{name} is not a regular file; give the path of a raster file")
    if not os.access(name, os.R_OK):
        raise RasterReadError(f"{name} cannot be read: permission denied")


def _number(value) -> bool:
    return (isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
            and math.isfinite(value))


def _check_height_range(name: str, height_range):
    if height_range is None:
        return None
    try:
        lo, hi = height_range
    except (TypeError, ValueError):
        lo = hi = None
    if not (_number(lo) and _number(hi) and lo < hi):
        raise IlmshadeError(
            f"{name}: height range must be two numbers MIN MAX with MIN < MAX "
            f"(--height-range MIN MAX); got {height_range!r}"
        )
    return float(lo), float(hi)


def _check_scale(name: str, scale):
    if scale is None:
        return None
    if not (_number(scale) and scale > 0):
        raise IlmshadeError(f"{name}: scale (-s) must be a positive number; got {scale!r}")
    return float(scale)


def _given_cellsize(name: str, cellsize, rows: int):
    try:
        return resolve_cellsize(cellsize, rows)
    except (TypeError, ValueError) as err:
        raise IlmshadeError(
            f"{name}: unusable --cellsize {cellsize!r} ({err}); give one or two positive numbers DY DX"
        ) from None


def _per_row(cellsize) -> bool:
    """Whether ``cellsize`` is a pair of per-row arrays (checked once the rows are known)."""
    return (isinstance(cellsize, (tuple, list)) and len(cellsize) == 2
            and any(np.ndim(v) >= 1 for v in cellsize))


def check_read_options(name: str, height_range, scale, cellsize):
    """``--height-range``, ``-s`` and ``--cellsize`` checked, in that order, before the file is read.

    Returns ``(height_range, scale)`` as floats (or None); a per-row
    ``cellsize`` is checked once the rows are known (:func:`cellsize_of`).

    Raises
    ------
    IlmshadeError
        Naming ``name`` and the option.
    """
    height_range = _check_height_range(name, height_range)
    scale = _check_scale(name, scale)
    if cellsize is not None and not _per_row(cellsize):
        _given_cellsize(name, cellsize, 1)  # fail before reading the file
    return height_range, scale


def _sizes(values: np.ndarray) -> str:
    lo, hi = float(values.min()), float(values.max())
    return f"{lo:g}" if lo == hi else f"{lo:g}..{hi:g}"


def cellsize_of(name, rows, transform, crs, cellsize, scale):
    """A file's per-row cell sizes (dy, dx) and the sentence saying where they came from.

    ``--cellsize`` where given, else the transform (times ``-s``), else 1 × 1 (times ``-s``).
    """
    if cellsize is not None:
        dy, dx = _given_cellsize(name, cellsize, rows)
        return dy, dx, f"given with --cellsize: {_sizes(dy)} × {_sizes(dx)}"
    if transform is None:
        if scale is not None:
            dy, dx = resolve_cellsize(scale, rows)
            return dy, dx, f"no georeference: 1 × 1 pixel × scale {scale:g} (-s)"
        dy, dx = resolve_cellsize(1.0, rows)
        return dy, dx, "no georeference: 1 × 1 (use --cellsize DY DX)"
    try:
        dy, dx, how = cellsize_from_transform(transform, crs, rows, scale=scale)
    except IlmshadeError as err:
        raise RasterReadError(f"{name}: {err}; or give the cell size with --cellsize DY DX") from None
    except ValueError as err:  # resolve_cellsize on a degenerate transform
        raise RasterReadError(
            f"{name}: bad cell size from the transform ({err}); fix the georeference or give --cellsize DY DX"
        ) from None
    if scale is not None:
        how = f"{how} (-s): {_sizes(dy)} × {_sizes(dx)}"
    return dy, dx, how


def infinite_to_nodata(z: np.ndarray) -> int:
    """Make the ±inf cells of ``z`` NaN (nodata) in place, a block of rows at a time; how many there were.

    Examples
    --------
    >>> z = np.array([[1.0, np.inf], [-np.inf, 2.0]])
    >>> infinite_to_nodata(z), z.tolist()
    (2, [[1.0, nan], [nan, 2.0]])
    """
    if z.dtype.kind != "f":
        return 0
    rows = max(1, (1 << 16) // max(1, z.shape[-1]))
    count = 0
    for start in range(0, z.shape[0], rows):
        part = z[start:start + rows]
        bad = np.isinf(part)
        if bad.any():
            part[bad] = np.nan
            count += int(np.count_nonzero(bad))
    return count


def warn_infinite(name: str, count: int) -> None:
    """Warn that ``count`` ±inf cells are read as nodata."""
    warnings.warn(f"{name}: {count} cell{'s' * (count != 1)} hold ±inf; read as nodata",
                  UserWarning, stacklevel=3)


@dataclass
class RasterSource:
    """A heightmap file opened for reading in windows, with everything ``read_heightmap`` derives.

    Made by :func:`open_raster`. ``dy``/``dx`` are the per-row cell sizes of
    the whole raster; :meth:`read` gives a window's heights exactly as
    :func:`ilmshade.io.read_heightmap` gives those cells of the whole.
    """

    raster: Any  # ilmshade.io.gdal_read.WindowedRaster (reading an absolute path)
    dy: np.ndarray
    dx: np.ndarray
    cellsize_source: str
    height_range: tuple[float, float] | None = None  # gray 0 → MIN, gray max → MAX
    meta: dict = field(default_factory=dict)
    name: str = ""  # the path as the user gave it, for messages

    @property
    def path(self) -> str:
        return self.name or self.raster.path

    @property
    def shape(self) -> tuple[int, int]:
        return self.raster.shape

    @property
    def transform(self):
        return self.raster.transform

    @property
    def crs(self):
        return self.raster.crs

    @property
    def nodata(self):
        return self.raster.nodata

    @property
    def flipped(self) -> tuple[bool, bool]:
        """How the file's grid is stored relative to the north-up windows read: (rows, cols) reversed."""
        return self.raster.flipped

    @property
    def file_transform(self):
        """The transform of the file's own grid, which outputs are written on."""
        return self.raster.file_transform

    def to_file(self, data: np.ndarray, window):
        """``(data, window)`` of a north-up window's result moved onto the file's grid.

        ``data`` is (bands, rows, cols) or (rows, cols); the window is
        (row0, row1, col0, col1). Unchanged for north-up files.
        """
        if not any(self.flipped):
            return data, window
        from ..terrain import flip_grid, flip_window

        axes = (1, 2) if np.ndim(data) == 3 else (0, 1)
        return (np.ascontiguousarray(flip_grid(data, self.flipped, axes)),
                flip_window(window, self.shape, self.flipped))

    def warn(self) -> None:
        """Warn about what reading changes (RGB to luminance, heights converted between units)."""
        self.raster.warn(self.path)

    def reader(self) -> _WindowReader:
        """What a tile needs to read its window: small and picklable (no cell sizes)."""
        return _WindowReader(self.raster, self.height_range)

    def read(self, window) -> np.ndarray:
        """Heights of ``window`` = (row0, row1, col0, col1), nodata and ±inf as NaN."""
        return self.reader().read(window)

    def read_whole(self) -> tuple[np.ndarray, int]:
        """Every cell's height, as :meth:`read` gives a window, and how many were ±inf (now NaN)."""
        return self.reader().read(None, count_infinite=True)


@dataclass(frozen=True)
class _WindowReader:
    raster: Any
    height_range: tuple[float, float] | None

    @property
    def dtype(self) -> np.dtype:
        """The heights' type as read (float32 or float64)."""
        return np.dtype(self.raster.out_dtype)

    def read(self, window, count_infinite: bool = False, out=None):
        """Heights of ``window`` (None: all), nodata and ±inf as NaN; into ``out`` if given (an array of the
        window's shape and :attr:`dtype`); with ``count_infinite``, ``(heights, how many were ±inf)``."""
        z = self.raster.read(window, out=out)
        infinite = infinite_to_nodata(z)  # ±inf is nodata
        if self.height_range is not None:
            lo, hi = self.height_range
            gmax = self.raster.gray_max
            if (lo, hi) != (0.0, float(gmax)):  # exactly read_heightmap's mapping
                z *= z.dtype.type((hi - lo) / gmax)
                z += z.dtype.type(lo)
        return (z, infinite) if count_infinite else z


def open_raster(path: str | os.PathLike[str], *, band: int | None = None,
                height_range: tuple[float, float] | None = None,
                cellsize: float | tuple[ArrayLike, ArrayLike] | None = None,
                scale: float | None = None, warn: bool = True) -> RasterSource:
    """Open a GDAL raster: its header, band, nodata rule and per-row cell sizes; no pixel is read.

    The one way a GDAL raster is opened, by :func:`ilmshade.io.read_heightmap`
    (which then checks the memory and reads it whole) and by streaming.
    Parameters are those of :func:`ilmshade.io.read_heightmap`, checked in
    the same order with the same messages; no memory limit applies here.
    ``warn``: warn here that RGB bands become luminance and heights are
    converted between units (else call :meth:`RasterSource.warn`).
    Windows are of the north-up grid, whatever the file's order (see
    :meth:`RasterSource.to_file` for writing results back onto it).

    Raises
    ------
    RasterReadError
        Missing or unreadable file, a band to choose, a PNG or ``.npy``
        (read whole, not in windows), a bad georeference.
    RasterTooLargeError
        A header claiming absurd dimensions.
    IlmshadeError
        A bad ``height_range``, ``cellsize`` or ``scale``.
    """
    from . import gdal_read

    name = os.fspath(path)
    if isinstance(name, bytes):
        name = os.fsdecode(name)
    check_input_path(name)
    suffix = Path(name).suffix.lower()
    if suffix in WHOLE_FILE_SUFFIXES and not is_virtual(name):
        raise RasterReadError(
            f"{name}: {suffix} files are read whole, not in tiles; convert it to a GeoTIFF "
            "(gdal_translate) to stream it"
        )
    height_range, scale = check_read_options(name, height_range, scale, cellsize)
    raster = gdal_read.WindowedRaster(name, band=band, convert_units=cellsize is None and scale is None)
    rows, cols = raster.shape
    if rows < 1 or cols < 1:
        raise RasterReadError(f"{name} has no cells ({rows} × {cols})")
    if rows > MAX_SIDE or cols > MAX_SIDE or rows * cols > MAX_CELLS:
        raise RasterTooLargeError(
            f"{name}: header claims {rows} × {cols} cells (a corrupt file or a decompression bomb); "
            "refusing to read it"
        )
    dy, dx, how = cellsize_of(name, rows, raster.transform, raster.crs, cellsize, scale)
    meta = dict(raster.meta)
    if height_range is not None:
        if raster.gray_max is None:
            raise IlmshadeError(
                f"{name} holds {meta.get('dtype', 'real')} heights, not 8- or 16-bit gray levels; "
                "--height-range applies to gray images only (use --zfactor to scale heights)"
            )
        meta["height_range"] = height_range
        meta["height_range_source"] = "given with --height-range"
    if warn:
        raster.warn(name)
    if not name.startswith("/vsi") and "://" not in name:
        # Workers elsewhere (--scheduler) read the same path from their own working folder.
        raster.path = os.path.abspath(name)
    return RasterSource(raster, dy, dx, how, height_range, meta, name)
