"""Outputs through any GDAL raster driver that can create (``-of/--format DRIVER``), and world files.

GeoTIFF and PNG have writers of their own (:mod:`.geotiff`, :mod:`.png`);
every other driver is written by GDAL's CreateCopy from an in-memory GeoTIFF
(which serves drivers with Create and CreateCopy-only ones such as JPEG
alike), onto the input's own grid, into a private temporary folder of
:func:`~ilmshade.io.atomic.atomic_output` under the final name (so a header
that names its data file names the final one), and checked before it is
published (:func:`check_written`): every cell is read back and compared with
what was written (a driver that leaves a full disk's missing blocks as zeros
is caught), its georeference compared with the intended one (a driver that
cannot hold a mirrored grid is refused), and any error GDAL reported while
writing fails the write. :func:`check_driver` tries the driver first on a
16 × 16 raster of the output's type and bands, so an unknown driver, one that
cannot create, one that writes a folder, one that cannot hold the data type or
the bands, or a creation option the driver does not accept is refused before
any work.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import re
import tempfile
import threading
import warnings
from pathlib import Path

import numpy as np
import rasterio
from affine import Affine
from rasterio.enums import ColorInterp
from rasterio.errors import NotGeoreferencedWarning
from rasterio.windows import Window

from ..errors import OutputError
from ..terrain import flip_grid, flip_transform
from .gdal_messages import (
    GDAL_ENV,
    GDAL_ERRORS,
    collecting_messages,
    drain_messages,
    first_error,
    one_line,
    refusing_bad_options,
    written_errors,
)
from .geotiff import verify

#: What GDAL raises for a failure, and rasterio's "Unknown GDAL Error" (a failure GDAL gave no
#: message for, as some drivers do on a full disk).
_WRITE_ERRORS = (*GDAL_ERRORS, SystemError)

#: Drivers whose values do not read back as written (lossy compression): their cells are read
#: back, not compared.
LOSSY_DRIVERS = frozenset({"JPEG", "WEBP", "JP2OpenJPEG", "JPEGXL", "JP2KAK", "JP2ECW", "JP2MrSID"})

#: Cells compared at a time by :func:`check_written`.
_CHECK_CELLS = 1 << 22

#: Drivers that do not make an output file of their own.
_NOT_FILES = {"MEM": "keeps rasters in memory only", "VRT": "describes other files (write a GTiff)"}

#: Drivers whose files get an ESRI world file beside them (``.pgw``, ``.jgw``).
WORLD_FILE_DRIVERS = ("PNG", "JPEG")

_COUNTER = itertools.count()

_COLOR = {"gray": ColorInterp.gray, "red": ColorInterp.red, "green": ColorInterp.green,
          "blue": ColorInterp.blue, "alpha": ColorInterp.alpha}


def resolve_driver(name) -> str:
    """GDAL's name of the raster driver ``name`` (any case): ``"gtiff"`` → ``"GTiff"``.

    Raises
    ------
    OutputError
        No driver of that name, or one that makes no file (MEM, VRT).

    Examples
    --------
    >>> resolve_driver("gtiff"), resolve_driver("jpeg")
    ('GTiff', 'JPEG')
    """
    wanted = str(name).strip()
    with rasterio.Env() as env:
        drivers = env.drivers()
    found = {key.lower(): key for key in drivers}.get(wanted.lower())
    if found is None:
        raise OutputError(f"-of {wanted}: GDAL {rasterio.__gdal_version__} has no driver of that name "
                          "(e.g. GTiff, PNG, JPEG, HFA, ENVI; `gdalinfo --formats` lists them)")
    if found in _NOT_FILES:
        raise OutputError(f"-of {found}: GDAL's {found} driver {_NOT_FILES[found]}; name a driver "
                          "that writes a file")
    return found


def world_file_suffix(path) -> str:
    """The ESRI world file's suffix for ``path``: the extension's first and last letters and ``w``.

    Examples
    --------
    >>> world_file_suffix("shaded.png"), world_file_suffix("shaded.jpeg"), world_file_suffix("x")
    ('.pgw', '.jgw', '.wld')
    """
    ext = Path(path).suffix[1:]
    return f".{ext[0]}{ext[-1]}w".lower() if ext else ".wld"


def world_file_text(transform) -> str:
    """The six lines of an ESRI world file for an affine ``transform`` (GDAL's, of the upper-left corner).

    Pixel size x, the two rotation terms, pixel size y (negative for a
    north-up raster), then the centre of the upper-left pixel, each as
    ``repr`` writes it (exact).

    Examples
    --------
    >>> from affine import Affine
    >>> print(world_file_text(Affine(2.0, 0.0, 1000.0, 0.0, -2.0, 5000.0)))
    2.0
    0.0
    0.0
    -2.0
    1001.0
    4999.0
    <BLANKLINE>
    """
    a, b, c, d, e, f = (float(v) for v in tuple(transform)[:6])
    values = (a, d, b, e, c + a / 2 + b / 2, f + d / 2 + e / 2)
    return "".join(f"{v!r}\n" for v in values)


def write_world_file(image, transform) -> Path:
    """Write the world file of ``image`` (its suffix from :func:`world_file_suffix`) beside it."""
    image = Path(image)
    path = image.with_suffix(world_file_suffix(image))
    path.write_text(world_file_text(transform), encoding="ascii")
    return path


def crs_aux_xml(crs) -> str:
    """The ``.aux.xml`` (GDAL's PAM side file) that records ``crs``, as GDAL itself writes it.

    Made by GDAL's PNG driver on a 1 × 1 image in a temporary folder of the
    system, so the SRS and its axis mapping are GDAL's own.
    """
    mem = memory_copy([np.zeros((1, 1), dtype=np.uint8)], dtype="uint8", nodata=None, transform=None,
                       crs=crs, colorinterp=None)
    try:
        with tempfile.TemporaryDirectory(prefix="ilmshade-aux-") as folder:
            probe = Path(folder) / "crs.png"
            copy_from_memory(mem, probe, "PNG", None, "aux.xml")
            return Path(str(probe) + ".aux.xml").read_text(encoding="utf-8")
    finally:
        delete_memory_copy(mem)


def write_crs_aux(image, crs) -> None:
    """Record ``crs`` in ``image``'s ``.aux.xml`` (the image itself is not touched)."""
    Path(str(image) + ".aux.xml").write_text(crs_aux_xml(crs), encoding="utf-8")


def memory_copy(bands, *, dtype, nodata, transform, crs, colorinterp, mask=None):
    """An in-memory GeoTIFF of ``bands`` (2-D arrays), for CreateCopy: its /vsimem path.

    ``mask``: a Byte array, 0 where nodata: the dataset's mask, which drivers such as JPEG copy.
    """
    rows, cols = bands[0].shape
    mem = f"/vsimem/ilmshade-out-{os.getpid()}-{threading.get_ident()}-{next(_COUNTER)}.tif"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        with rasterio.open(mem, "w", driver="GTiff", width=cols, height=rows, count=len(bands),
                           dtype=dtype, nodata=nodata, crs=crs, transform=transform) as dst:
            for i, data in enumerate(bands, start=1):
                dst.write(data, i)
            if colorinterp:
                dst.colorinterp = [_COLOR[name] for name in colorinterp]
            if mask is not None:
                dst.write_mask(mask)
    return mem


def delete_memory_copy(name) -> None:
    """Remove the in-memory GeoTIFF :func:`memory_copy` made (quietly: it may be gone already)."""
    from rasterio.shutil import delete

    with contextlib.suppress(Exception):
        delete(name)


def copy_from_memory(mem, path, driver, options, name) -> None:
    """GDAL's CreateCopy of the in-memory GeoTIFF ``mem`` to ``path`` with ``driver`` and creation ``options``.

    A creation option the driver ignores is refused (:func:`~.gdal_messages.refusing_bad_options`,
    naming ``name``); GDAL's own failures are raised as they come.
    """
    from rasterio.shutil import copy as gdal_copy

    with warnings.catch_warnings(), rasterio.Env(GDAL_PAM_ENABLED="YES"):
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        with refusing_bad_options(name, driver):
            gdal_copy(mem, str(path), driver=driver, strict=True,
                      **{str(k).upper(): str(v) for k, v in (options or {}).items()})


def _refusal(name, driver, dtype, err, detail: str = "") -> OutputError:
    detail = detail or ("" if isinstance(err, SystemError) else one_line(err))
    lowered = detail.lower()
    if "data type" in lowered:
        hint = "; use --output-type byte" if np.dtype(dtype).kind == "f" else ""
        return OutputError(f"{name}: GDAL's {driver} driver cannot hold {dtype} values ({detail}){hint}")
    if "no create" in lowered:
        return OutputError(f"{name}: GDAL's {driver} driver cannot create files (it only reads them)")
    if "vector-only" in lowered:
        return OutputError(f"{name}: GDAL's {driver} driver writes vectors, not rasters")
    if not detail:
        return OutputError(f"cannot write {name}: GDAL's {driver} driver failed without saying why; is the "
                           "disk full? Nothing was written")
    return OutputError(f"{name}: GDAL's {driver} driver cannot write it ({detail})")


#: Errors GDAL reports while copying what a format has no place for (a band's colour
#: interpretation, metadata): the cells are written all the same, so these do not fail a write.
_METADATA_ONLY = re.compile(r"Set(?:ColorInterpretation|Metadata|MetadataItem|Description|Offset|Scale|"
                            r"UnitType|CategoryNames)\(\) not supported")


def _reported(lines: list[str]) -> list[str]:
    """What GDAL reported, less the errors about metadata the format cannot hold."""
    return [line for line in lines if not (line.startswith("ERROR") and _METADATA_ONLY.search(line))]


def _copy_or_refuse(mem, path, driver, options, name, dtype, *, probe: bool = False) -> list[str]:
    """:func:`copy_from_memory`, a failure refused in one line; returns what GDAL reported meanwhile."""
    try:
        with collecting_messages():
            copy_from_memory(mem, path, driver, options, name)
    except _WRITE_ERRORS as err:
        detail = first_error(_reported(drain_messages())).replace(str(path), name)
        if probe and not detail and isinstance(err, SystemError):
            detail = "it fails without saying why"
        refusal = _refusal(name, driver, dtype, err, detail)
        raise OutputError(str(refusal).replace(str(path), name)) from None
    return _reported(drain_messages())


def _check_read_back(path, name, driver, dtype, count) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        try:
            with rasterio.open(path) as src:
                got = (src.count, tuple(src.dtypes))
        except GDAL_ERRORS as err:
            raise OutputError(f"{name}: GDAL's {driver} driver writes files GDAL cannot read back "
                              f"({one_line(err)})") from None
    if got[0] != count or any(np.dtype(t) != np.dtype(dtype) for t in got[1]):
        raise OutputError(f"{name}: GDAL's {driver} driver cannot hold {count} band{'s' * (count != 1)} "
                          f"of {dtype} (it writes {got[0]} of {', '.join(dict.fromkeys(got[1]))})")


def check_driver(driver: str, *, dtype: str, count: int, options=None, suffix: str = "",
                 name: str = "OUT") -> None:
    """Refuse, before any work, an output GDAL's ``driver`` cannot write as asked.

    Writes a 16 × 16 raster of ``count`` bands of ``dtype``, georeferenced,
    with the creation ``options``, in a temporary folder of the system (never
    the output's), and reads it back: bands and type must survive.

    Raises
    ------
    OutputError
        The driver cannot create files, cannot hold the type or the bands, or
        does not accept a creation option.

    Examples
    --------
    >>> check_driver("HFA", dtype="float32", count=1)
    >>> check_driver("JPEG", dtype="float32", count=1)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ilmshade.errors.OutputError: OUT: GDAL's JPEG driver cannot hold float32 values (...); use --output-type byte
    """
    from rasterio.crs import CRS

    value = np.dtype(dtype).type(0.5 if np.dtype(dtype).kind == "f" else 7)
    bands = [np.full((16, 16), value, dtype=dtype) for _ in range(count)]
    mem = memory_copy(bands, dtype=dtype, nodata=None, transform=Affine(1.0, 0.0, 0.0, 0.0, -1.0, 16.0),
                       crs=CRS.from_epsg(32633), colorinterp=None)
    try:
        with tempfile.TemporaryDirectory(prefix="ilmshade-probe-") as folder:
            probe = Path(folder) / f"probe{suffix}"
            lines = _copy_or_refuse(mem, probe, driver, options, name, dtype, probe=True)
            if any(line.startswith("ERROR") for line in lines):
                raise _refusal(name, driver, dtype, None, first_error(lines).replace(str(probe), name))
            if probe.is_dir():
                raise OutputError(f"{name}: GDAL's {driver} driver writes a folder, not a file; "
                                  "ilmshade writes files (e.g. -of GTiff)")
            _check_read_back(probe, name, driver, dtype, count)
    finally:
        delete_memory_copy(mem)


def _lossy(driver: str, options) -> bool:
    """Whether ``driver`` with these creation options compresses with loss."""
    opts = {str(k).upper(): str(v).upper() for k, v in (options or {}).items()}
    if driver == "WEBP" and opts.get("LOSSLESS") in ("YES", "TRUE", "ON", "1"):
        return False
    return (driver in LOSSY_DRIVERS or opts.get("COMPRESS") in ("JPEG", "WEBP", "JXL")
            or opts.get("TILE_FORMAT") in ("JPEG", "WEBP", "PNG_JPEG", "AUTO")  # GeoPackage, MBTiles
            or "MAX_Z_ERROR" in opts or "QUALITY" in opts)


def _affine_text(transform) -> str:
    return "(" + ", ".join(f"{v:.10g}" for v in tuple(transform)[:6]) + ")"


#: How far, in cells, the written grid's corners may lie from the intended ones.
GEOREFERENCE_TOLERANCE_CELLS = 1e-3


def _same_transform(got, want, shape) -> bool:
    """Whether the grid ``got`` puts every corner of a ``shape`` raster where ``want`` does (to 1/1000 cell)."""
    rows, cols = shape
    cell = max(abs(want.a) + abs(want.b), abs(want.d) + abs(want.e))
    corners = ((0, 0), (cols, 0), (0, rows), (cols, rows))
    return all(math.hypot(*(np.subtract(got * corner, want * corner))) <= GEOREFERENCE_TOLERANCE_CELLS * cell
               for corner in corners)


def _orientation_written(src, name, driver, transform, crs) -> tuple[bool, bool]:
    """How the file's grid relates to the intended one: (rows, cols) reversed; refuses another grid.

    A driver may store a south-up grid north-up (netCDF): the same cells on
    the ground, handed out flipped. Any other difference (a mirrored grid
    stored shifted, an origin dropped) is a georeference the driver cannot
    hold.
    """
    if crs is not None and src.crs is None:
        raise OutputError(f"{name}: GDAL's {driver} driver cannot hold this raster's CRS; write a GeoTIFF (.tif)")
    if transform is None:  # none: GDAL's stand-in, the identity (a driver may store it north-up)
        transform = Affine.identity()
    for flipped in ((False, False), (True, False), (False, True), (True, True)):
        if _same_transform(src.transform, flip_transform(transform, src.shape, flipped), src.shape):
            return flipped
    raise OutputError(f"{name}: GDAL's {driver} driver cannot hold this raster's georeference (it "
                      f"wrote {_affine_text(src.transform)} for {_affine_text(transform)}: a "
                      "mirrored, south-up or rotated grid?); write a GeoTIFF (.tif), which holds any")


#: Relative precision floats must read back with: formats that store numbers as text (an ASCII
#: grid) keep fewer digits than float32 has; a full disk's missing data is off by far more.
FLOAT_READ_BACK_RTOL = 1e-6


def _same(got: np.ndarray, want: np.ndarray) -> bool:
    if got.dtype.kind != "f":
        return bool(np.array_equal(got, want))
    if np.array_equal(got, want, equal_nan=True):  # binary formats: exactly (the cheap test first)
        return True
    finite = want[np.isfinite(want)]
    atol = FLOAT_READ_BACK_RTOL * float(np.abs(finite).max()) if finite.size else 0.0
    return bool(np.allclose(got, want, rtol=FLOAT_READ_BACK_RTOL, atol=atol, equal_nan=True))


def check_written(path, bands, *, transform, crs, driver, options=None, name=None) -> None:
    """Check the file GDAL's ``driver`` wrote at ``path`` before it is published.

    Bands and type as asked, the georeference the intended one (or the same
    cells flipped, as netCDF stores a south-up grid), and every cell read
    back: compared with ``bands`` where the driver is lossless (a full
    disk's missing blocks, which some drivers read back as zeros without a
    word, are found), read in full where it compresses with loss
    (:func:`~ilmshade.io.geotiff.verify`).

    Raises
    ------
    OutputError
        The file is not what was written.
    """
    name = name or str(path)
    dtype = bands[0].dtype
    _check_read_back(path, name, driver, dtype, len(bands))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        with rasterio.open(path) as src:
            flipped = _orientation_written(src, name, driver, transform, crs)
    if _lossy(driver, options):
        verify(path, final_name=name)
        return
    bands = [flip_grid(band, flipped) for band in bands]
    rows, cols = bands[0].shape
    strip = max(1, _CHECK_CELLS // max(1, cols))
    try:
        with warnings.catch_warnings(), rasterio.Env(**GDAL_ENV):
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with rasterio.open(path) as src:
                for row in range(0, rows, strip):
                    window = Window(0, row, cols, min(strip, rows - row))
                    for index, want in enumerate(bands, start=1):
                        if not _same(src.read(index, window=window), want[row:row + strip]):
                            raise OutputError(
                                f"cannot write {name}: the file GDAL's {driver} driver wrote does not read "
                                f"back as written (band {index}, rows {row}..{min(row + strip, rows) - 1}); "
                                "is the disk full? Nothing was written")
    except GDAL_ERRORS as err:
        raise OutputError(f"cannot write {name}: the file GDAL wrote is incomplete ({one_line(err)}); is "
                          "the disk full? Nothing was written") from None


def files_read_with(path) -> list[Path]:
    """The files GDAL reads when it opens ``path`` (its side files among them); [] if it cannot open it.

    Given to :func:`~ilmshade.io.atomic.atomic_output` (``reads``), so that an
    older file's world file, ``.tab`` or ``.prj`` that GDAL would apply to a
    new output is removed when the output is published. A name that is not
    UTF-8 is asked about through an alias (:func:`ilmshade.io.names.utf8_alias`),
    and the files found are named back as they lie beside ``path``.
    """
    from .names import ALIAS_STEM, is_utf8, utf8_alias

    name = os.fspath(path)
    if not is_utf8(name):
        alias, remove = utf8_alias(name)
        try:
            found = files_read_with(alias) if alias != name else []
        finally:
            remove()
        folder, base = os.path.split(os.path.abspath(name))
        stem = os.path.splitext(base)[0]
        return [Path(folder, stem + f.name[len(ALIAS_STEM):]) for f in found if f.name.startswith(ALIAS_STEM)]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with rasterio.open(path) as src:
                return [Path(name) for name in src.files]
    except GDAL_ERRORS:
        return []


def write(path, bands, *, dtype, nodata, transform=None, crs=None, colorinterp=None, driver,
          options=None, final_name=None, mask=None) -> None:
    """Write 2-D arrays as the bands of a file of GDAL's ``driver`` at ``path``, then check it.

    ``colorinterp``: a name per band (``"gray"``, ``"red"``, ``"green"``,
    ``"blue"``, ``"alpha"``). ``path`` (the temporary file of
    :func:`~ilmshade.io.atomic.atomic_output`, in its own folder) is
    replaced; the driver's side files (ENVI's ``.hdr``, GDAL's ``.aux.xml``)
    are written beside it and travel with it. ``mask`` (Byte, 0 where
    nodata): the dataset mask GDAL copies into drivers that keep one (JPEG's
    internal mask). The file is checked with :func:`check_written`, and any
    error GDAL reported meanwhile fails it.
    """
    name = final_name or str(path)
    mem = memory_copy(bands, dtype=dtype, nodata=nodata, transform=transform, crs=crs,
                       colorinterp=colorinterp, mask=mask)
    try:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)  # some drivers (GPKG, netCDF) will not create over an existing file
        lines = _copy_or_refuse(mem, path, driver, options, name, dtype)
    finally:
        delete_memory_copy(mem)
    check_written(path, [np.asarray(b, dtype=dtype) for b in bands], transform=transform, crs=crs,
                  driver=driver, options=options, name=name)
    written_errors(name, lines)
