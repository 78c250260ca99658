"""Reading a heightmap whole: a GDAL raster through :func:`~.source.open_raster`, PNG with Pillow, ``.npy``.

:func:`read_heightmap` checks the path and the terrain options, the size in
the file's header against the available memory (:mod:`.limits`) before any
pixel is read, and refuses a raster that holds no data. The readers (and
rasterio, Pillow) are imported on first use.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import IlmshadeError, RasterReadError
from ..terrain import Heightmap
from .limits import check_fits_in_memory
from .source import (
    cellsize_of,
    check_input_path,
    check_read_options,
    infinite_to_nodata,
    is_virtual,
    open_raster,
    warn_infinite,
)

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["read_heightmap", "PILLOW_SUFFIXES"]

#: Extensions read with Pillow; ``.npy`` is read with NumPy, everything else with GDAL.
PILLOW_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".gif", ".webp")


def _reader(name: str):
    """The reader of a file read whole: NumPy's or Pillow's (GDAL rasters: :func:`open_raster`)."""
    if Path(name).suffix.lower() == ".npy":
        from . import npy

        return npy
    from . import png

    return png


def _all_nan(z: np.ndarray) -> bool:
    """Whether every cell of ``z`` is NaN, stopping at the first block with a number.

    ``np.isnan(z).all()`` makes a mask of the whole raster first (64 MB of
    fresh memory for 64 million cells, 20 ms and more), where real data
    answers at its first block.

    Examples
    --------
    >>> _all_nan(np.full((3, 3), np.nan)), _all_nan(np.array([[np.nan, 1.0]]))
    (True, False)
    """
    flat = z.reshape(-1)
    block = 1 << 16
    return all(np.isnan(flat[start:start + block]).all() for start in range(0, flat.size, block))


def read_heightmap(path: str | os.PathLike[str], *, band: int | None = None,
                   height_range: tuple[float, float] | None = None,
                   cellsize: float | tuple[ArrayLike, ArrayLike] | None = None,
                   scale: float | None = None) -> Heightmap:
    """Read a heightmap from a raster, an image or a ``.npy`` array.

    Parameters
    ----------
    path : str or os.PathLike
        ``.npy`` (2-D numeric array), ``.png`` (8- or 16-bit gray; RGB and
        palette images become luminance with a warning), or any raster
        GDAL reads (GeoTIFF, ESRI ASCII grid ``.asc``, ...).
    band : int, optional
        1-based band to read from a multi-band file. Needed unless the file
        has one band, one band plus alpha, or is an RGB(A) image (luminance).
    height_range : (float, float), optional
        ``(MIN, MAX)``: 8-/16-bit gray levels map linearly, 0 → MIN and
        255 or 65535 → MAX. Default: the gray levels themselves ("gray
        units"), or the range a 16-bit PNG written by :func:`write_raster`
        records. Refused for files that hold real heights.
    cellsize : float or (dy, dx), optional
        Cell size in ground units; overrides everything else (per-row
        arrays are in the order of the north-up rows). Heights are then not
        converted between units.
    scale : float, optional
        gdaldem's ``-s``: cell size = the transform's pixel size × scale, no
        geographic conversion (1 × scale without georeference), and no
        conversion of the heights' unit.

    Returns
    -------
    Heightmap
        Heights (float32, or float64 for 32-bit and wider sources) with
        nodata and ±inf as NaN (±inf with a warning), always north-up (a
        south-up or mirrored file is flipped: ``flipped``, and outputs
        written ``like`` it go back onto its grid); a band's scale and offset
        applied; heights in another unit than the cell size converted into
        it, with a warning. ``nodata`` is the source's (raw) nodata value;
        ``cellsize_source`` says how the cell size was found; ``meta`` holds
        ``driver``, ``dtype`` (of the source), ``bands``, ``band`` and, where
        they apply, ``mode``, ``mask``, ``height_range``,
        ``height_range_source``, ``orientation``, ``height_scale``,
        ``vertical_units`` and ``infinite``.

    Raises
    ------
    RasterReadError
        Missing, unreadable or non-raster file, a band to choose, no data
        (every cell nodata or ±inf), a bad georeference, an ESRI ASCII grid
        whose rows do not hold ncols numbers.
    RasterTooLargeError
        The raster would not fit in memory (checked before reading pixels).
    IlmshadeError
        A bad ``height_range``, ``cellsize`` or ``scale``.

    Examples
    --------
    >>> import os, tempfile
    >>> from ilmshade.io import write_raster
    >>> with tempfile.TemporaryDirectory() as d:
    ...     path = write_raster(os.path.join(d, "z.npy"), np.ones((2, 3)), kind="height")
    ...     hm = read_heightmap(path, cellsize=(10, 20))
    >>> hm.shape, float(hm.dx[0]), hm.cellsize_source
    ((2, 3), 20.0, 'given with --cellsize: 10 × 20')
    """
    name = os.fspath(path)
    if isinstance(name, bytes):
        name = os.fsdecode(name)
    if _reads_with_gdal(name):
        return _read_whole_raster(name, band=band, height_range=height_range, cellsize=cellsize,
                                  scale=scale)
    check_input_path(name)
    height_range, scale = check_read_options(name, height_range, scale, cellsize)

    found = {}

    def check_header(rows, cols, transform, crs):
        if rows < 1 or cols < 1:
            raise RasterReadError(f"{name} has no cells ({rows} × {cols})")
        check_fits_in_memory(rows, cols, what=name)
        found["cellsize"] = cellsize_of(name, rows, transform, crs, cellsize, scale)

    # Heights in a vertical unit other than the horizontal one are converted, unless the
    # user states the units (--cellsize, -s).
    content = _reader(name).read(name, band=band, check_header=check_header,
                                 convert_units=cellsize is None and scale is None)
    z, meta = content.z, dict(content.meta)
    infinite = infinite_to_nodata(z)

    mapping = height_range or content.default_range
    if mapping is not None:
        if content.gray_max is None:
            raise IlmshadeError(
                f"{name} holds {meta.get('dtype', 'real')} heights, not 8- or 16-bit gray levels; "
                "--height-range applies to gray images only (use --zfactor to scale heights)"
            )
        lo, hi = mapping
        gmax = content.gray_max
        if (lo, hi) != (0.0, float(gmax)):
            z *= z.dtype.type((hi - lo) / gmax)
            z += z.dtype.type(lo)
        meta["height_range"] = (lo, hi)
        meta["height_range_source"] = (
            "given with --height-range" if height_range is not None else "stored in the file"
        )
    elif content.gray_max is not None and "mode" in meta:  # an image read by Pillow
        meta["height_range"] = (0.0, float(content.gray_max))
        meta["height_range_source"] = "gray units (use --height-range MIN MAX)"

    _check_some_data(name, z, content.nodata, meta, infinite)

    dy, dx, how = found["cellsize"]
    return Heightmap(z, dy, dx, transform=content.transform, crs=content.crs, nodata=content.nodata,
                     cellsize_source=how, source=name, meta=meta, flipped=content.flipped)


def _check_some_data(name: str, z: np.ndarray, nodata, meta: dict, infinite: int) -> None:
    """Refuse heights that are all nodata; warn about (and note in ``meta``) ±inf cells read as nodata."""
    if _all_nan(z):
        if nodata is not None:
            what = f"value {nodata:g}"
        elif meta.get("mask"):
            what = meta["mask"]
        else:
            what = "NaN"
        if infinite:
            what = f"{what} or ±inf: {infinite} infinite cell{'s' * (infinite != 1)}"
        raise RasterReadError(f"{name} holds no data: every cell is nodata ({what})")
    if infinite:
        warn_infinite(name, infinite)
        meta["infinite"] = f"{infinite} ±inf cell{'s' * (infinite != 1)} read as nodata"


def _reads_with_gdal(name: str) -> bool:
    """Whether ``name`` is read by GDAL (through :func:`open_raster`), not by NumPy or Pillow."""
    suffix = Path(name).suffix.lower()
    return not (suffix == ".npy" or (suffix in PILLOW_SUFFIXES and not is_virtual(name)))


def _read_whole_raster(name: str, *, band, height_range, cellsize, scale) -> Heightmap:
    """A GDAL raster read whole: :func:`open_raster`, the memory check, then every cell."""
    source = open_raster(name, band=band, height_range=height_range, cellsize=cellsize, scale=scale,
                         warn=False)
    rows, cols = source.shape
    check_fits_in_memory(rows, cols, what=name)  # before any pixel is read
    source.warn()
    z, infinite = source.read_whole()
    meta = dict(source.meta)
    _check_some_data(name, z, source.nodata, meta, infinite)
    return Heightmap(z, source.dy, source.dx, transform=source.transform, crs=source.crs,
                     nodata=source.nodata, cellsize_source=source.cellsize_source, source=name,
                     meta=meta, flipped=source.flipped)
