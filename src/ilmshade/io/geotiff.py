"""Writing GeoTIFF via rasterio: creation options, whole or window by window, overviews, COG, verified.

Every GeoTIFF gets :data:`DEFAULT_CREATION_OPTIONS` unless ``--co`` says
otherwise; what GDAL reports while writing fails the write
(:mod:`.gdal_messages`), and the finished file is read back block by block
(:func:`verify`). Reading any GDAL raster is :mod:`.gdal_read`.
"""

from __future__ import annotations

import contextlib
import os
import threading
import warnings

import numpy as np
import rasterio
from rasterio.enums import ColorInterp
from rasterio.errors import NotGeoreferencedWarning
from rasterio.windows import Window

from ..errors import OutputError, argument
from ..progress import phase
from .gdal_messages import (
    GDAL_ENV,
    GDAL_ERRORS,
    collecting_messages,
    drain_messages,
    first_error,
    is_error,
    one_line,
    printed_detail,
    refusing_bad_options,
    written_errors,
)

#: Creation options every GeoTIFF gets unless ``--co`` overrides them.
DEFAULT_CREATION_OPTIONS = {"TILED": "YES", "COMPRESS": "DEFLATE", "BIGTIFF": "IF_SAFER",
                            "NUM_THREADS": "ALL_CPUS"}

#: With the default DEFLATE: fast level 1 plus a predictor (2 for integers, 3 for floats)
#: compresses shaded relief smaller than level 6 without one, about 10 times faster.
DEFLATE_DEFAULTS = {"ZLEVEL": "1"}

#: Dataset properties that are not creation options (``--co COUNT=3`` is refused).
_PROFILE_KEYS = {"DRIVER", "WIDTH", "HEIGHT", "COUNT", "DTYPE", "CRS", "TRANSFORM", "NODATA"}

_RGB = (ColorInterp.red, ColorInterp.green, ColorInterp.blue)


def creation_options(user=None) -> dict:
    """The default GeoTIFF creation options updated with the user's (names upper-cased).

    Examples
    --------
    >>> creation_options({"compress": "LZW"})["COMPRESS"]
    'LZW'
    """
    opts = dict(DEFAULT_CREATION_OPTIONS)
    for key, value in (user or {}).items():
        key = str(key).strip().upper()
        if not key or key in _PROFILE_KEYS:
            raise OutputError(
                f"{argument('creation_options', '--co')} {key}: not a GeoTIFF creation option (give NAME=VALUE, "
                f"for example {argument('COMPRESS=LZW', '--co COMPRESS=LZW')})"
            )
        opts[key] = str(value)
    return opts


def deflate_defaults(opts: dict, dtype) -> dict:
    """Add :data:`DEFLATE_DEFAULTS` and the predictor for ``dtype`` when compressing with DEFLATE.

    Examples
    --------
    >>> deflate_defaults({"COMPRESS": "DEFLATE"}, "uint8")["PREDICTOR"]
    '2'
    >>> deflate_defaults({"COMPRESS": "LZW"}, "float32")
    {'COMPRESS': 'LZW'}
    """
    if str(opts.get("COMPRESS", "")).upper() == "DEFLATE":
        for key, value in DEFLATE_DEFAULTS.items():
            opts.setdefault(key, value)
        opts.setdefault("PREDICTOR", "3" if np.dtype(dtype).kind == "f" else "2")
    return opts


#: Cells read at a time by :func:`verify` (16 MiB of Byte, 64 MiB of float32): a few tiles' worth.
_VERIFY_CELLS = 1 << 24


def verify(path, *, final_name=None) -> None:
    """Read back every block of every band (and overview) of the GeoTIFF at ``path``.

    GDAL (libtiff) reports many write errors — a full disk, a file too large —
    only to its error handler and goes on: the dataset closes "successfully"
    and the file is truncated. Reading the finished file through GDAL finds
    any block, directory or overview that did not make it to disk; an error
    GDAL reported during the write fails it even where the file reads back
    (:func:`written_errors`).

    Raises
    ------
    OutputError
        The file cannot be opened or a block cannot be read.
    """
    name = final_name or str(path)
    lines = drain_messages()
    tick = phase("verifying")  # rows read back, of every level
    try:
        with warnings.catch_warnings(), rasterio.Env(**GDAL_ENV):
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with rasterio.open(path) as src:
                factors = src.overviews(1) if src.count else []
                total, done = src.height + sum(-(-src.height // f) for f in factors), 0
            levels = len(factors)
            for level in range(levels + 1):  # 0: the full resolution, then each overview
                overview = {"overview_level": level - 1} if level else {}
                # Blocks decoded on every core (GDAL's NUM_THREADS): 0.54 -> 0.35 s at 12000² of DEFLATE bytes.
                with rasterio.open(path, NUM_THREADS="ALL_CPUS", **overview) as src:
                    block_rows = src.block_shapes[0][0] if src.block_shapes else 1
                    strip = max(block_rows, (_VERIFY_CELLS // max(1, src.width * src.count))
                                // block_rows * block_rows)
                    for row in range(0, src.height, strip):
                        src.read(window=Window(0, row, src.width, min(strip, src.height - row)))
                        done += min(strip, src.height - row)
                        if tick is not None:
                            tick(min(done, total), total)
            if tick is not None:
                tick(total, total)
    except GDAL_ERRORS as err:
        cause = err.__cause__ or err.__context__ or err
        detail = first_error(lines) or one_line(cause)
        raise OutputError(f"cannot write {name}: the file GDAL wrote is incomplete ({detail}); is "
                          "the disk full? Nothing was written") from None
    written_errors(name, lines)  # complete, but an error meanwhile fails it; else show what was said


def check_creation_options(user=None, *, cog: bool = False, dtype: str = "uint8") -> None:
    """Refuse, before any work, ``--co`` options that GDAL would ignore with only a warning.

    Creates a 16 × 16 GeoTIFF (or COG) in GDAL's memory file system with the
    options, the way the real output will be; nothing touches the disk.

    Raises
    ------
    OutputError
        A creation option or value the driver does not accept.

    Examples
    --------
    >>> check_creation_options({"COMPRESS": "LZW"})
    >>> check_creation_options({"COMPRESS": "NOPE"})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ilmshade.errors.OutputError: creation_options: GDAL's GeoTIFF driver does not accept the creation options ...
    """
    if not user:
        return
    stream_block_shape(user, STREAM_BLOCK)  # tile sizes first, with ilmshade's own message
    probe = f"/vsimem/ilmshade-options-{os.getpid()}-{threading.get_ident()}.tif"
    data = [np.zeros((16, 16), dtype=dtype)]
    try:
        if cog:
            tiles = probe[:-4] + ".tiles.tif"
            with warnings.catch_warnings(), rasterio.Env(**GDAL_ENV):
                warnings.simplefilter("ignore", NotGeoreferencedWarning)
                with rasterio.open(tiles, "w", driver="GTiff", width=16, height=16, count=1,
                                   dtype=dtype) as dst:
                    _write_bands(dst, data)
            from rasterio.shutil import copy as gdal_copy

            with refusing_bad_options(argument("creation_options", "--co"), "Cloud-Optimized GeoTIFF"), \
                    rasterio.Env(**GDAL_ENV):
                gdal_copy(tiles, probe, driver="COG", **cog_options(user))
        else:
            with warnings.catch_warnings(), rasterio.Env(**GDAL_ENV):
                warnings.simplefilter("ignore", NotGeoreferencedWarning)
                with collecting_messages(), refusing_bad_options(argument("creation_options", "--co")), rasterio.open(
                        probe, "w", driver="GTiff", width=16, height=16, count=1, dtype=dtype,
                        **_gtiff_options(user, dtype, False)) as dst:
                    _write_bands(dst, data)
            lines = drain_messages()  # a compression that cannot encode these bands only reports an error
            if any(is_error(line) for line in lines):
                raise OutputError(f"--co: GDAL cannot write a GeoTIFF of {dtype} with these options "
                                  f"({first_error(lines)})")
    except GDAL_ERRORS as err:
        detail = printed_detail() or one_line(err)
        raise OutputError(f"{argument('creation_options', '--co')}: GDAL cannot create a GeoTIFF with these "
                          f"options ({detail})") from None
    finally:
        from rasterio.shutil import delete

        for leftover in (probe, probe[:-4] + ".tiles.tif"):
            with contextlib.suppress(Exception):
                delete(leftover)


def _write_bands(dst, bands) -> None:
    """Write each 2-D array of ``bands`` to band 1, 2, ..."""
    for i, data in enumerate(bands, start=1):
        dst.write(data, i)


def _gtiff_options(options, dtype, rgb: bool) -> dict:
    """Creation options of every GeoTIFF written: the defaults, ``options``, DEFLATE's level and predictor."""
    opts = creation_options(options)
    deflate_defaults(opts, dtype)
    if rgb and dtype == "uint8":
        opts.setdefault("PHOTOMETRIC", "RGB")
    return opts


def write(path, bands, *, dtype, nodata, transform=None, crs=None, rgb=False, options=None,
          final_name=None, alpha=False, overviews=False, tags=None) -> None:
    """Write 2-D arrays as the bands of a GeoTIFF at ``path`` (driver GTiff, always).

    ``alpha``: the last band is an alpha band (colour interpretation alpha).
    ``overviews``: add averaged overviews (:func:`add_overviews`).
    ``tags``: GDAL metadata items of the dataset (default domain).
    """
    rows, cols = bands[0].shape
    opts = _gtiff_options(options, dtype, rgb)
    name = final_name or str(path)
    tick = phase("writing")  # its start and its end (not while libtiff's printing is caught)
    if tick is not None:
        tick(0, 1)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with collecting_messages(), rasterio.Env(**GDAL_ENV), refusing_bad_options(name), rasterio.open(
                    path, "w", driver="GTiff", width=cols, height=rows, count=len(bands),
                    dtype=dtype, nodata=nodata, crs=crs, transform=transform, **opts) as dst:
                if rgb or alpha:
                    dst.colorinterp = ((_RGB if rgb else (ColorInterp.gray,))
                                       + ((ColorInterp.alpha,) if alpha else ()))
                if tags:
                    dst.update_tags(**{str(k): str(v) for k, v in tags.items()})
                _write_bands(dst, bands)
    except GDAL_ERRORS as err:
        raise OutputError(f"{name}: GDAL cannot write it ({printed_detail() or one_line(err)})") from None
    if tick is not None:
        tick(1, 1)
    if overviews:
        add_overviews(path, final_name=name)
    verify(path, final_name=name)


#: Overviews stop at the first level whose longer side is at most this many cells.
OVERVIEW_SMALLEST = 256


def overview_factors(rows: int, cols: int) -> list[int]:
    """Overview levels 2, 4, 8, ... until the longer side is at most 256 cells (at least one level).

    Examples
    --------
    >>> overview_factors(1000, 600), overview_factors(100, 100), overview_factors(1, 1)
    ([2, 4], [2], [])
    """
    side = max(rows, cols)
    factors = [2] if side >= 2 else []
    while factors and -(-side // factors[-1]) > OVERVIEW_SMALLEST:
        factors.append(factors[-1] * 2)
    return factors


def add_overviews(path, *, final_name=None) -> None:
    """Add averaged internal overviews (:func:`overview_factors`) to the GeoTIFF at ``path``."""
    from rasterio.enums import Resampling

    name = final_name or str(path)
    tick = phase("overviews")  # GDAL builds them in one call: its start and its end
    if tick is not None:
        tick(0, 1)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with collecting_messages(), rasterio.Env(**GDAL_ENV), rasterio.open(path, "r+") as dst:
                factors = overview_factors(dst.height, dst.width)
                if factors:
                    dst.build_overviews(factors, Resampling.average)
                    dst.update_tags(ns="rio_overview", resampling="average")
        if tick is not None:
            tick(1, 1)
    except GDAL_ERRORS as err:
        raise OutputError(f"{name}: GDAL cannot add overviews ({printed_detail() or one_line(err)})") from None


#: Side of the internal tiles of streamed GeoTIFFs unless ``--co BLOCKXSIZE/BLOCKYSIZE`` say otherwise.
STREAM_BLOCK = 256


def stream_block_shape(options, chunks: int) -> tuple[int, int]:
    """The internal tile (rows, cols) of a streamed GeoTIFF written in ``chunks``-sided windows.

    The user's ``BLOCKYSIZE``/``BLOCKXSIZE`` if given; else 256, or for
    windows smaller than that the window side rounded up to a multiple of
    16 (TIFF tiles are multiples of 16). Windows are then made multiples of
    the tile, so every tile is written once, whole.

    Examples
    --------
    >>> stream_block_shape({}, 2048), stream_block_shape({}, 100), stream_block_shape({"BLOCKXSIZE": "512"}, 2048)
    ((256, 256), (112, 112), (256, 512))
    """
    opts = {str(k).upper(): v for k, v in (options or {}).items()}
    default = STREAM_BLOCK if chunks >= STREAM_BLOCK else max(16, -(-int(chunks) // 16) * 16)
    shape = []
    for key in ("BLOCKYSIZE", "BLOCKXSIZE"):
        value = opts.get(key)
        if value is None:
            shape.append(default)
            continue
        try:
            size = int(value)
        except ValueError:
            raise OutputError(f"{argument('creation_options', '--co')} {key}={value}: must be a whole number of "
                              "cells (a multiple of 16)") from None
        if size < 16 or size % 16:
            raise OutputError(f"{argument('creation_options', '--co')} {key}={value}: GeoTIFF tiles must be a "
                              "multiple of 16 cells")
        shape.append(size)
    return shape[0], shape[1]


def open_for_windows(path, *, rows, cols, count, dtype, nodata, transform=None, crs=None, rgb=False,
                     options=None, block=(STREAM_BLOCK, STREAM_BLOCK), final_name=None):
    """Create a tiled GeoTIFF at ``path`` to be written window by window; returns the open dataset.

    Creation options as :func:`write` (defaults TILED=YES, COMPRESS=DEFLATE,
    BIGTIFF=IF_SAFER, updated with ``options``), with internal tiles of
    ``block`` (rows, cols). Write windows that are whole tiles (or reach the
    raster's edge) and each tile is compressed and written once. GDAL does not
    report every failed write: :func:`verify` the file once it is closed.
    """
    opts = _gtiff_options(options, dtype, rgb)
    opts.setdefault("BLOCKYSIZE", str(block[0]))
    opts.setdefault("BLOCKXSIZE", str(block[1]))
    name = final_name or str(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with refusing_bad_options(name):
                dst = rasterio.open(path, "w", driver="GTiff", width=cols, height=rows, count=count,
                                    dtype=dtype, nodata=nodata, crs=crs, transform=transform, **opts)
    except GDAL_ERRORS as err:
        raise OutputError(f"{name}: GDAL cannot write it ({printed_detail() or one_line(err)})") from None
    if rgb:
        dst.colorinterp = _RGB
    return _WindowedWriter(dst, name)


class _WindowedWriter:
    """The dataset :func:`open_for_windows` returns; closing it collects libtiff's messages too."""

    def __init__(self, dst, name: str):
        self._dst = dst
        self._name = name

    def __getattr__(self, attr):
        return getattr(self._dst, attr)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        try:
            with collecting_messages():
                self._dst.close()
        except GDAL_ERRORS as err:
            detail = printed_detail() or one_line(err)
            raise OutputError(f"{self._name}: GDAL cannot write it ({detail})") from None


def write_window(dst, data, window, *, final_name=None) -> None:
    """Write ``data`` (bands, rows, cols) at ``window`` = (row0, row1, col0, col1) of ``dst``."""
    r0, r1, c0, c1 = window
    try:
        with collecting_messages():
            dst.write(data, window=Window(c0, r0, c1 - c0, r1 - r0))
    except GDAL_ERRORS as err:
        detail = printed_detail() or one_line(err)
        raise OutputError(f"{final_name or dst.name}: GDAL cannot write it ({detail})") from None


#: Creation options of the COG driver that differ from GTiff's: tiles are square (BLOCKSIZE).
_NOT_COG_OPTIONS = ("TILED", "BLOCKXSIZE", "BLOCKYSIZE", "PHOTOMETRIC", "PREDICTOR_OVERVIEW")


def cog_options(user=None) -> dict:
    """Creation options of a Cloud-Optimized GeoTIFF: the defaults and ``--co`` as the COG driver takes them.

    Examples
    --------
    >>> opts = cog_options({"BLOCKXSIZE": "256", "COMPRESS": "LZW"})
    >>> opts["BLOCKSIZE"], opts["COMPRESS"], opts["RESAMPLING"], "TILED" in opts
    ('256', 'LZW', 'AVERAGE', False)
    """
    opts = creation_options(user)
    block = opts.get("BLOCKXSIZE") or opts.get("BLOCKYSIZE")
    for key in _NOT_COG_OPTIONS:
        opts.pop(key, None)
    if block is not None:
        opts.setdefault("BLOCKSIZE", block)
    opts.setdefault("BLOCKSIZE", "512")
    opts.setdefault("RESAMPLING", "AVERAGE")  # overviews of shading: averages, not every n-th cell
    opts.setdefault("OVERVIEWS", "AUTO")
    return opts


def copy_to_cog(source, path, *, options=None, final_name=None) -> None:
    """Copy the GeoTIFF ``source`` to a Cloud-Optimized GeoTIFF (with overviews) at ``path``."""
    from rasterio.shutil import copy as gdal_copy

    name = final_name or str(path)
    tick = phase("cog")  # one GDAL call: its start and its end
    if tick is not None:
        tick(0, 1)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with collecting_messages(), refusing_bad_options(name, "Cloud-Optimized GeoTIFF"):
                gdal_copy(str(source), str(path), driver="COG", **cog_options(options))
        if tick is not None:
            tick(1, 1)
    except GDAL_ERRORS as err:
        detail = printed_detail() or one_line(err)
        raise OutputError(f"cannot write {name}: GDAL cannot write the Cloud-Optimized GeoTIFF "
                          f"({detail}); is the disk full? Nothing was written") from None
    verify(path, final_name=name)
