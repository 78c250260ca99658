"""Reading any raster GDAL knows (GeoTIFF, ESRI ASCII grid, ...) and writing GeoTIFF, via rasterio."""

from __future__ import annotations

import contextlib
import logging
import os
import re
import sys
import tempfile
import threading
import warnings

import numpy as np
import rasterio
from rasterio._err import CPLE_BaseError  # what rasterio raises for some GDAL errors (not a RasterioError)
from rasterio.enums import ColorInterp, MaskFlags
from rasterio.errors import NotGeoreferencedWarning, RasterioError
from rasterio.windows import Window

from ..errors import OutputError, RasterReadError, argument
from ..progress import phase
from ..terrain import flip_in_place, flip_transform, flip_window, nodata_values, orientation, orientation_note
from .ascii_grid import check_ascii_grid
from .content import RasterContent, warn_luminance

#: Creation options every GeoTIFF gets unless ``--co`` overrides them.
DEFAULT_CREATION_OPTIONS = {"TILED": "YES", "COMPRESS": "DEFLATE", "BIGTIFF": "IF_SAFER",
                            "NUM_THREADS": "ALL_CPUS"}

#: With the default DEFLATE: fast level 1 plus a predictor (2 for integers, 3 for floats)
#: compresses shaded relief smaller than level 6 without one, about 10 times faster.
DEFLATE_DEFAULTS = {"ZLEVEL": "1"}

#: GDAL configuration for every read and write: decompress and compress tiles on all cores.
GDAL_ENV = {"GDAL_NUM_THREADS": "ALL_CPUS"}

#: Dataset properties that are not creation options (``--co COUNT=3`` is refused).
_PROFILE_KEYS = {"DRIVER", "WIDTH", "HEIGHT", "COUNT", "DTYPE", "CRS", "TRANSFORM", "NODATA"}

_RGB = (ColorInterp.red, ColorInterp.green, ColorInterp.blue)


def _one_line(err: Exception) -> str:
    text = " ".join(str(err).split())
    return text if len(text) <= 200 else text[:197] + "..."


def _out_dtype(dtype: str) -> np.dtype:
    """The float type heights of a band of ``dtype`` are read as (see terrain.float_heights)."""
    dt = np.dtype(dtype)
    if dt.kind not in "fiub":
        raise TypeError(dt)
    if dt == np.float32 or (dt.kind in "iub" and dt.itemsize <= 2):
        return np.dtype(np.float32)
    return np.dtype(np.float64)


def _gray_max(dtype: str) -> int | None:
    return {"uint8": 255, "uint16": 65535}.get(np.dtype(dtype).name)


def _choose_band(path, src, band):
    """(band index or None for luminance, alpha band index or None)."""
    count = src.count
    interp = tuple(src.colorinterp)
    alpha = [i + 1 for i, ci in enumerate(interp) if ci == ColorInterp.alpha]
    if band is not None:
        if isinstance(band, bool) or not isinstance(band, (int, np.integer)) or not 1 <= band <= count:
            raise RasterReadError(
                f"{path} has {count} band{'s' if count != 1 else ''}; --band {band} is out of range "
                f"(choose 1..{count})"
            )
        return int(band), None
    if count == 1:
        return 1, None
    if interp[:3] == _RGB and all(ci == ColorInterp.alpha for ci in interp[3:]):
        return None, (alpha[0] if alpha else None)
    others = [i + 1 for i in range(count) if i + 1 not in alpha]
    if len(others) == 1 and len(alpha) == 1:
        return others[0], alpha[0]
    raise RasterReadError(f"{path} has {count} bands; choose the height band with --band N (1..{count})")


def _apply_mask(z, mask):
    if mask is not None:
        z[mask == 0] = np.nan


def _rescale(z: np.ndarray, scale: float, offset: float, block: int = 1 << 16) -> None:
    """``z = z · scale + offset`` in place, each cell computed in float64 and rounded once."""
    flat = z.reshape(-1)  # z is a fresh C-contiguous array from rasterio: a view
    for start in range(0, flat.size, block):
        part = flat[start:start + block]
        part[...] = part.astype(np.float64) * scale + offset


#: Vertical units ilmshade converts, in metres (lower-case spellings GDAL files carry).
_UNITS = {}
for _names, _metres in (
        (("m", "metre", "metres", "meter", "meters", "metro", "metros"), 1.0),
        (("ft", "foot", "feet", "international foot", "international feet", "foot (international)",
          "ft (international)", "intl foot"), 0.3048),
        (("us survey foot", "us survey feet", "us-ft", "us ft", "ftus", "ft_us", "foot_us", "us_survey_foot",
          "us foot", "us feet", "survey foot", "survey feet", "u.s. survey foot", "us survey ft"),
         1200.0 / 3937.0),
        (("km", "kilometre", "kilometres", "kilometer", "kilometers"), 1000.0),
        (("cm", "centimetre", "centimetres", "centimeter", "centimeters"), 0.01),
        (("mm", "millimetre", "millimetres", "millimeter", "millimeters"), 0.001)):
    for _name in _names:
        _UNITS[_name] = _metres


def _unit_metres(unit: str) -> float | None:
    """Metres per ``unit`` (as a band or CRS names it), or None for a unit ilmshade does not know."""
    return _UNITS.get(" ".join(unit.replace("_", " ").split()).lower(), _UNITS.get(unit.strip().lower()))


def _horizontal_units(crs, transform):
    """(name, metres per unit) of the cell size ilmshade derives, or None when not known."""
    if transform is None or crs is None:
        return None  # cell size in pixels or in the transform's unnamed units
    if crs.is_geographic:
        return ("metre", 1.0)  # degrees converted to metres per row
    try:
        name, factor = crs.linear_units_factor
    except Exception:  # CRSError and exotic CRSs: unknown
        return None
    return (str(name), float(factor)) if factor and np.isfinite(factor) and factor > 0 else None


def vertical_units(name: str, unit: str, crs, transform, convert: bool):
    """The factor heights in ``unit`` are multiplied by, a warning to show, and the note for ``info``.

    Heights in a unit other than the horizontal cell size's are converted into
    it when both are known (``convert``: no ``--cellsize`` or ``-s``, which
    state the units themselves); a unit that is not known is warned about.

    Examples
    --------
    >>> from rasterio.crs import CRS
    >>> from affine import Affine
    >>> factor, warning, note = vertical_units("dem.tif", "ft", CRS.from_epsg(32633), Affine.identity(), True)
    >>> factor, note
    (0.3048, 'ft converted to metre (heights × 0.3048)')
    """
    unit = (unit or "").strip()
    if not unit:
        return 1.0, None, None
    if not convert:
        return 1.0, None, f"{unit} (not converted: the cell size was given with --cellsize or -s)"
    metres = _unit_metres(unit)
    if metres is None:
        return 1.0, (f"{name}: the band's vertical unit {unit!r} is not one ilmshade knows, so the heights "
                     "cannot be converted to the horizontal unit; they are used as they are (state the "
                     "units with -s or --cellsize)"), f"{unit} (unknown: not converted)"
    horizontal = _horizontal_units(crs, transform)
    if horizontal is None:
        return 1.0, None, f"{unit} (horizontal unit unknown: not converted)"
    h_name, h_metres = horizontal
    factor = metres / h_metres
    if abs(factor - 1.0) < 1e-12:
        return 1.0, None, f"{unit}, as the cell size"
    text = f"{factor:.10g}"
    return factor, (f"{name}: heights are in {unit} but the cell size is in {h_name}; converting the "
                    f"heights to {h_name} (× {text})"), f"{unit} converted to {h_name} (heights × {text})"


class WindowedRaster:
    """One band of a GDAL raster (or the luminance of its RGB bands), read window by window.

    Opening reads the header only: size, georeference, which band holds the
    heights and how its nodata is marked. :meth:`read` then reads any window
    with the same rules as :func:`read` (nodata value, alpha band, mask band,
    RGB luminance), so a raster read in windows is, cell for cell, the raster
    read whole. The object holds no open file (each read opens the file), so
    it can be sent to other threads, processes or dask workers that see the
    same path.

    What is read is what the file means: windows and heights are north-up
    whatever the file's order (``transform`` is the north-up transform,
    ``file_transform`` the file's, ``flipped`` = (rows, cols) reversed in
    the file); heights are ``raw · scale + offset`` of the band's metadata
    (``height_scale``), times ``unit_factor`` when the band's unit differs
    from the horizontal one (:func:`vertical_units`); an ESRI ASCII grid's
    text is checked first (:func:`ilmshade.io.ascii_grid.check_ascii_grid`).

    Parameters
    ----------
    path : str or os.PathLike
        Any raster GDAL reads.
    band : int, optional
        1-based band; see :func:`ilmshade.io.read_heightmap`.
    convert_units : bool
        Convert heights into the horizontal unit (False when the user gives
        the cell size: ``--cellsize``, ``-s``). :meth:`warn` says so.

    Raises
    ------
    RasterReadError
        Not a raster GDAL can read, a band to choose, a band that is not
        numbers, an ESRI ASCII grid whose rows do not hold ncols numbers.
    """

    def __init__(self, path, *, band=None, convert_units=True):
        self.path = str(path)
        name = self.path
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            try:
                src = rasterio.open(path)
            except RasterioError as err:
                raise RasterReadError(f"{name} is not a raster GDAL can read ({_one_line(err)})") from None
            with src:
                self.rows, self.cols = src.height, src.width
                self.crs = src.crs
                transform = src.transform
                if transform.is_identity:
                    # GDAL's stand-in when there is no geotransform (a real one is never
                    # south-up with unit pixels at 0, 0).
                    transform = None
                # Heights are handed out north-up whatever the file's order (terrain.flip_*).
                self.file_transform = transform
                self.flipped = orientation(transform)
                self.transform = flip_transform(transform, (self.rows, self.cols), self.flipped)
                if src.driver == "AAIGrid" and not name.startswith("/vsi") and "://" not in name:
                    check_ascii_grid(name, rows=self.rows, cols=self.cols)
                b, alpha = _choose_band(name, src, band)
                self.band, self.alpha = b, alpha
                self.bands = [b] if b is not None else [1, 2, 3]
                dtype = src.dtypes[self.bands[0] - 1]
                self.dtype = dtype
                try:
                    self.out_dtype = _out_dtype(dtype)
                except TypeError:
                    raise RasterReadError(
                        f"{name}: band {self.bands[0]} holds {dtype} values; heights must be real numbers "
                        "(convert it with gdal_translate -ot Float32)"
                    ) from None
                self.meta = {
                    "driver": src.driver,
                    "dtype": dtype,
                    "bands": src.count,
                    "band": b if b is not None else "1-3 (luminance of RGB)",
                }
                note = orientation_note(self.flipped)
                if note is not None:
                    self.meta["orientation"] = note
                # Heights = raw · scale + offset (the band's metadata), then × the unit factor.
                scale, offset = (src.scales[b - 1], src.offsets[b - 1]) if b is not None else (1.0, 0.0)
                scale = 1.0 if scale is None else float(scale)
                offset = 0.0 if offset is None else float(offset)
                self.height_scale = None if (scale, offset) == (1.0, 0.0) else (scale, offset)
                if self.height_scale is not None:
                    self.meta["height_scale"] = (f"raw × {scale:.10g} + {offset:.10g} "
                                                 "(the band's scale and offset)")
                unit = (src.units[b - 1] or "") if b is not None else ""
                self.unit_factor, self.units_warning, units_note = vertical_units(
                    name, unit, self.crs, self.transform, convert_units)
                if units_note:
                    self.meta["vertical_units"] = units_note
                # How nodata is marked: "alpha", "nodata" (a value), "mask" (a mask band) or None.
                self.nodata = None
                self.masking = None
                if alpha is not None:
                    self.masking = "alpha"
                    self.meta["mask"] = f"alpha band {alpha}"
                elif b is not None:
                    flags = src.mask_flag_enums[b - 1]
                    if MaskFlags.nodata in flags:
                        self.masking = "nodata"
                        self.nodata = float(src.nodatavals[b - 1])
                    elif MaskFlags.all_valid not in flags:
                        self.masking = "mask"
                        self.meta["mask"] = "mask band"
                elif any(MaskFlags.all_valid not in src.mask_flag_enums[i - 1] for i in self.bands):
                    self.masking = "mask"
                    self.nodata = None if src.nodata is None else float(src.nodata)
                    self.meta["mask"] = "nodata in every band" if self.nodata is not None else "mask band"

    @property
    def luminance(self) -> bool:
        """Whether the heights are the luminance of RGB bands."""
        return self.band is None

    @property
    def gray_max(self) -> int | None:
        """255 or 65535 for 8- and 16-bit bands (gray levels a height range can map), else None.

        None too for bands whose scale, offset or unit make their values heights.
        """
        if self.height_scale is not None or self.unit_factor != 1.0:
            return None
        return _gray_max(self.dtype)

    def warn(self, name=None) -> None:
        """Warn about what the reading changes: RGB to luminance, heights converted between units."""
        if self.luminance:
            warn_luminance(name or self.path)
        if self.units_warning:
            warnings.warn(self.units_warning, UserWarning, stacklevel=3)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        return self.rows, self.cols

    def read(self, window=None) -> np.ndarray:
        """The heights of a window as floats, nodata as NaN.

        Parameters
        ----------
        window : (row_start, row_stop, col_start, col_stop), optional
            The cells to read; default the whole raster.

        The window is of the north-up grid: in a south-up or mirrored file it
        is the mirrored window, read and flipped (:attr:`flipped`). Heights
        are ``raw · scale + offset`` of the band (nodata matched on the raw
        values), times :attr:`unit_factor`.

        Returns
        -------
        ndarray, float32 or float64 (see :func:`ilmshade.terrain.float_heights`), C-contiguous
        """
        name = self.path
        if window is None:
            win = None
            shape = (self.rows, self.cols)
        else:
            r0, r1, c0, c1 = flip_window(window, self.shape, self.flipped)
            win = Window(c0, r0, c1 - c0, r1 - r0)
            shape = (r1 - r0, c1 - c0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            try:
                with rasterio.Env(**GDAL_ENV), rasterio.open(self.path) as src:
                    if not self.luminance:
                        z = src.read(self.band, out_dtype=self.out_dtype, window=win)
                        if self.masking == "alpha":
                            _apply_mask(z, src.read(self.alpha, window=win))
                        elif self.masking == "nodata":
                            if not np.isnan(self.nodata):
                                for value in nodata_values(self.nodata, self.dtype):
                                    z[z == value] = np.nan
                        elif self.masking == "mask":
                            _apply_mask(z, src.read_masks(self.band, window=win))
                    else:
                        z = np.zeros(shape, dtype=np.float64)
                        for weight, i in zip((0.299, 0.587, 0.114), self.bands):
                            z += weight * src.read(i, out_dtype=np.float64, window=win)
                        z = z.astype(self.out_dtype)
                        if self.masking == "alpha":
                            _apply_mask(z, src.read(self.alpha, window=win))
                        elif self.masking == "mask":
                            _apply_mask(z, src.dataset_mask(window=win))
            except RasterioError as err:
                raise RasterReadError(
                    f"{name}: cannot read the pixels ({_one_line(err)}); the file may be truncated or corrupt"
                ) from None
        scale, offset = self.height_scale or (1.0, 0.0)
        if (scale, offset, self.unit_factor) != (1.0, 0.0, 1.0):
            _rescale(z, scale * self.unit_factor, offset * self.unit_factor)
        return flip_in_place(z, self.flipped)


def read(path, *, band=None, check_header=None, convert_units=True) -> RasterContent:
    """Read one band (or the luminance of RGB bands) of a GDAL raster, north-up.

    ``check_header(rows, cols, transform, crs)`` is called after the header
    is read and before any pixel is, so it can refuse the raster; it gets the
    north-up transform. ``convert_units``: convert heights into the
    horizontal unit (see :func:`vertical_units`).
    """
    raster = WindowedRaster(path, band=band, convert_units=convert_units)
    if check_header is not None:
        check_header(raster.rows, raster.cols, raster.transform, raster.crs)
    raster.warn()
    z = raster.read()
    return RasterContent(z=z, nodata=raster.nodata, transform=raster.transform, crs=raster.crs,
                         meta=dict(raster.meta), gray_max=raster.gray_max, flipped=raster.flipped)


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


#: Everything rasterio raises for a GDAL failure.
_GDAL_ERRORS = (RasterioError, CPLE_BaseError)

#: Cells read at a time by :func:`verify` (16 MiB of Byte, 64 MiB of float32): a few tiles' worth.
_VERIFY_CELLS = 1 << 24

#: What GDAL's libraries printed to file descriptor 2, and the errors GDAL reported, during
#: writes not yet verified.
_PRINTED: list[str] = []


class _ReportedErrors(logging.Handler):
    """Collects the errors GDAL reports (through rasterio's handler, in this thread) meanwhile.

    rasterio logs every error GDAL signals in a thread where it handles them;
    a write that GDAL goes on with after an error (a tile it could not
    compress) raises nothing, so the log is where the error is seen.
    """

    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.thread = threading.get_ident()

    def emit(self, record) -> None:
        text = record.getMessage()
        if threading.get_ident() == self.thread and text.startswith("GDAL signalled an error"):
            match = re.search(r"msg=(['\"])(.*)\1\s*$", text)
            _PRINTED.append(f"ERROR: {match[2] if match else text}")


@contextlib.contextmanager
def _libtiff_printing():
    """Collect what GDAL reports meanwhile: errors, and what its libraries print to file descriptor 2.

    libtiff reports a failed write ("_tiffWriteProc: File too large.") with
    its own handler, which prints to the process's stderr, not through GDAL or
    Python; GDAL's worker threads (``NUM_THREADS``) print their errors there
    too (``ERROR 1: …``), and errors in this thread reach rasterio's log. The
    text is kept for :func:`verify`, which fails the write on any error (and
    shows the rest if the file turns out complete). Main thread only;
    elsewhere nothing is collected.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    from .atomic import signals_held

    saved = sink = None
    logger = logging.getLogger("rasterio._env")
    errors = _ReportedErrors()
    level = logger.level
    try:
        with signals_held():  # Ctrl-C / SIGTERM never leave file descriptor 2 redirected
            with contextlib.suppress(OSError, ValueError, AttributeError):
                sys.stderr.flush()
                sink = tempfile.TemporaryFile()
                saved = os.dup(2)
                os.dup2(sink.fileno(), 2)
            logger.addHandler(errors)
            if logger.getEffectiveLevel() > logging.INFO:  # rasterio logs GDAL's errors at INFO
                logger.setLevel(logging.INFO)
        yield
    finally:
        with signals_held():
            logger.removeHandler(errors)
            logger.setLevel(level)
            if saved is not None:
                os.dup2(saved, 2)
                os.close(saved)
            if sink is not None:
                with contextlib.suppress(OSError, ValueError):
                    sink.seek(0)
                    text = sink.read().decode("utf-8", "replace").strip()
                    if text:
                        _PRINTED.append(text)
                sink.close()


def _drain() -> list[str]:
    """The lines collected since the last call (and forget them)."""
    lines = [line.strip().rstrip(".") for text in _PRINTED for line in text.splitlines() if line.strip()]
    _PRINTED.clear()
    return list(dict.fromkeys(lines))


def _is_error(line: str) -> bool:
    return line.startswith("ERROR")


def _detail(lines: list[str]) -> str:
    """The first error of ``lines`` without GDAL's ``ERROR n:`` prefix, else the first line, else ''."""
    errors = [line for line in lines if _is_error(line)]
    first = (errors or lines or [""])[0]
    return re.sub(r"^ERROR(?: \d+)?:\s*", "", first)


def _printed_detail() -> str:
    """The first error GDAL reported (else the first line printed) since the last call; forgets them all."""
    return _detail(_drain())


def written_errors(name: str, lines: list[str] | None = None) -> None:
    """Raise :class:`OutputError` if GDAL reported an error during the writes since the last check.

    GDAL goes on after many errors (a tile it could not compress is left
    empty, a band it cannot encode is left out), and the file it closes reads
    back without one: any error during a write fails it. What was printed
    without an error is shown, once.
    """
    lines = _drain() if lines is None else lines
    if any(_is_error(line) for line in lines):
        raise OutputError(f"cannot write {name}: GDAL reported an error while writing it ({_detail(lines)}); "
                          "nothing was written and any existing file is untouched")
    if lines:
        print("\n".join(lines), file=sys.stderr)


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
    lines = _drain()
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
                with rasterio.open(path, **overview) as src:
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
    except _GDAL_ERRORS as err:
        cause = err.__cause__ or err.__context__ or err
        detail = _detail(lines) or _one_line(cause)
        raise OutputError(f"cannot write {name}: the file GDAL wrote is incomplete ({detail}); is "
                          "the disk full? Nothing was written") from None
    written_errors(name, lines)  # complete, but an error meanwhile fails it; else show what was said


class _CreationComplaints(logging.Handler):
    """Collects what GDAL says, while a dataset is created, about options it does not accept.

    GDAL only warns about a creation option it does not know (``FOO=1``) or a
    value it does not take (``COMPRESS=NOPE``) and then writes the file without
    it; rasterio passes those warnings to the ``rasterio._env`` logger.
    """

    _CODES = ("CPLE_NotSupported", "CPLE_IllegalArg")

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record) -> None:
        text = record.getMessage()
        if any(code in text for code in self._CODES):
            for code in self._CODES:
                text = text.replace(f"{code} in ", "")
            self.messages.append(" ".join(text.split()).rstrip("."))


@contextlib.contextmanager
def _refusing_bad_options(name: str, driver: str = "GeoTIFF"):
    """Raise :class:`OutputError` if GDAL warns, meanwhile, about a creation option it ignores."""
    logger = logging.getLogger("rasterio._env")
    handler = _CreationComplaints()
    logger.addHandler(handler)
    try:
        yield
    finally:
        logger.removeHandler(handler)
    if handler.messages:
        raise OutputError(f"{name}: GDAL's {driver} driver does not accept the creation options "
                          f"({'; '.join(dict.fromkeys(handler.messages))}); "
                          f"check {argument('creation_options', '--co')}")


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

            with _refusing_bad_options(argument("creation_options", "--co"), "Cloud-Optimized GeoTIFF"), \
                    rasterio.Env(**GDAL_ENV):
                gdal_copy(tiles, probe, driver="COG", **cog_options(user))
        else:
            with warnings.catch_warnings(), rasterio.Env(**GDAL_ENV):
                warnings.simplefilter("ignore", NotGeoreferencedWarning)
                with _libtiff_printing(), _refusing_bad_options(argument("creation_options", "--co")), rasterio.open(
                        probe, "w", driver="GTiff", width=16, height=16, count=1, dtype=dtype,
                        **_gtiff_options(user, dtype, False)) as dst:
                    _write_bands(dst, data)
            lines = _drain()  # a compression that cannot encode these bands only reports an error
            if any(_is_error(line) for line in lines):
                raise OutputError(f"--co: GDAL cannot write a GeoTIFF of {dtype} with these options "
                                  f"({_detail(lines)})")
    except _GDAL_ERRORS as err:
        detail = _printed_detail() or _one_line(err)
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
            with _libtiff_printing(), rasterio.Env(**GDAL_ENV), _refusing_bad_options(name), rasterio.open(
                    path, "w", driver="GTiff", width=cols, height=rows, count=len(bands),
                    dtype=dtype, nodata=nodata, crs=crs, transform=transform, **opts) as dst:
                if rgb or alpha:
                    dst.colorinterp = ((_RGB if rgb else (ColorInterp.gray,))
                                       + ((ColorInterp.alpha,) if alpha else ()))
                if tags:
                    dst.update_tags(**{str(k): str(v) for k, v in tags.items()})
                _write_bands(dst, bands)
    except _GDAL_ERRORS as err:
        raise OutputError(f"{name}: GDAL cannot write it ({_printed_detail() or _one_line(err)})") from None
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
            with _libtiff_printing(), rasterio.Env(**GDAL_ENV), rasterio.open(path, "r+") as dst:
                factors = overview_factors(dst.height, dst.width)
                if factors:
                    dst.build_overviews(factors, Resampling.average)
                    dst.update_tags(ns="rio_overview", resampling="average")
        if tick is not None:
            tick(1, 1)
    except _GDAL_ERRORS as err:
        raise OutputError(f"{name}: GDAL cannot add overviews ({_printed_detail() or _one_line(err)})") from None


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
            with _refusing_bad_options(name):
                dst = rasterio.open(path, "w", driver="GTiff", width=cols, height=rows, count=count,
                                    dtype=dtype, nodata=nodata, crs=crs, transform=transform, **opts)
    except _GDAL_ERRORS as err:
        raise OutputError(f"{name}: GDAL cannot write it ({_printed_detail() or _one_line(err)})") from None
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
            with _libtiff_printing():
                self._dst.close()
        except _GDAL_ERRORS as err:
            detail = _printed_detail() or _one_line(err)
            raise OutputError(f"{self._name}: GDAL cannot write it ({detail})") from None


def write_window(dst, data, window, *, final_name=None) -> None:
    """Write ``data`` (bands, rows, cols) at ``window`` = (row0, row1, col0, col1) of ``dst``."""
    r0, r1, c0, c1 = window
    try:
        with _libtiff_printing():
            dst.write(data, window=Window(c0, r0, c1 - c0, r1 - r0))
    except _GDAL_ERRORS as err:
        detail = _printed_detail() or _one_line(err)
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
            with _libtiff_printing(), _refusing_bad_options(name, "Cloud-Optimized GeoTIFF"):
                gdal_copy(str(source), str(path), driver="COG", **cog_options(options))
        if tick is not None:
            tick(1, 1)
    except _GDAL_ERRORS as err:
        detail = _printed_detail() or _one_line(err)
        raise OutputError(f"cannot write {name}: GDAL cannot write the Cloud-Optimized GeoTIFF "
                          f"({detail}); is the disk full? Nothing was written") from None
    verify(path, final_name=name)
