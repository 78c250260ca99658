"""Outputs through any GDAL raster driver that can create (``-of/--format DRIVER``), and world files.

GeoTIFF and PNG have writers of their own (:mod:`.geotiff`, :mod:`.png`);
every other driver is written by GDAL's CreateCopy from an in-memory GeoTIFF
(which serves drivers with Create and CreateCopy-only ones such as JPEG
alike), onto the input's own grid, into the temporary file of
:func:`~ilmshade.io.atomic.atomic_output`, and read back in full
(:func:`.geotiff.verify`). :func:`check_driver` tries the driver first on a
16 × 16 raster of the output's type and bands, so an unknown driver, one that
cannot create, one that cannot hold the data type or the bands, or a creation
option the driver does not accept is refused before any work.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import tempfile
import threading
import warnings
from pathlib import Path

import numpy as np
import rasterio
from rasterio.enums import ColorInterp
from rasterio.errors import NotGeoreferencedWarning

from ..errors import OutputError
from .geotiff import _GDAL_ERRORS, _one_line, _refusing_bad_options, verify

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
    mem = _memory_copy([np.zeros((1, 1), dtype=np.uint8)], dtype="uint8", nodata=None, transform=None,
                       crs=crs, colorinterp=None)
    try:
        with tempfile.TemporaryDirectory(prefix="ilmshade-aux-") as folder:
            probe = Path(folder) / "crs.png"
            _copy(mem, probe, "PNG", None, "aux.xml")
            return Path(str(probe) + ".aux.xml").read_text(encoding="utf-8")
    finally:
        _delete(mem)


def write_crs_aux(image, crs) -> None:
    """Record ``crs`` in ``image``'s ``.aux.xml`` (the image itself is not touched)."""
    Path(str(image) + ".aux.xml").write_text(crs_aux_xml(crs), encoding="utf-8")


def _memory_copy(bands, *, dtype, nodata, transform, crs, colorinterp, mask=None):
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


def _delete(name) -> None:
    from rasterio.shutil import delete

    with contextlib.suppress(Exception):
        delete(name)


def _copy(mem, path, driver, options, name) -> None:
    from rasterio.shutil import copy as gdal_copy

    with warnings.catch_warnings(), rasterio.Env(GDAL_PAM_ENABLED="YES"):
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        with _refusing_bad_options(name, driver):
            gdal_copy(mem, str(path), driver=driver, strict=True,
                      **{str(k).upper(): str(v) for k, v in (options or {}).items()})


def _refusal(name, driver, dtype, err) -> OutputError:
    detail = _one_line(err)
    lowered = detail.lower()
    if "data type" in lowered:
        hint = "; use --output-type byte" if np.dtype(dtype).kind == "f" else ""
        return OutputError(f"{name}: GDAL's {driver} driver cannot hold {dtype} values ({detail}){hint}")
    if "no create" in lowered:
        return OutputError(f"{name}: GDAL's {driver} driver cannot create files (it only reads them)")
    if "vector-only" in lowered:
        return OutputError(f"{name}: GDAL's {driver} driver writes vectors, not rasters")
    return OutputError(f"{name}: GDAL's {driver} driver cannot write it ({detail})")


def _check_read_back(path, name, driver, dtype, count) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        try:
            with rasterio.open(path) as src:
                got = (src.count, tuple(src.dtypes))
        except _GDAL_ERRORS as err:
            raise OutputError(f"{name}: GDAL's {driver} driver writes files GDAL cannot read back "
                              f"({_one_line(err)})") from None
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
    from affine import Affine
    from rasterio.crs import CRS

    value = np.dtype(dtype).type(0.5 if np.dtype(dtype).kind == "f" else 7)
    bands = [np.full((16, 16), value, dtype=dtype) for _ in range(count)]
    mem = _memory_copy(bands, dtype=dtype, nodata=None, transform=Affine(1.0, 0.0, 0.0, 0.0, -1.0, 16.0),
                       crs=CRS.from_epsg(32633), colorinterp=None)
    try:
        with tempfile.TemporaryDirectory(prefix="ilmshade-probe-") as folder:
            probe = Path(folder) / f"probe{suffix}"
            try:
                _copy(mem, probe, driver, options, name)
            except _GDAL_ERRORS as err:
                raise _refusal(name, driver, dtype, err) from None
            _check_read_back(probe, name, driver, dtype, count)
    finally:
        _delete(mem)


def write(path, bands, *, dtype, nodata, transform=None, crs=None, colorinterp=None, driver,
          options=None, final_name=None, mask=None) -> None:
    """Write 2-D arrays as the bands of a file of GDAL's ``driver`` at ``path``, then read it back.

    ``colorinterp``: a name per band (``"gray"``, ``"red"``, ``"green"``,
    ``"blue"``, ``"alpha"``). ``path`` (the temporary file of
    :func:`~ilmshade.io.atomic.atomic_output`) is replaced; the driver's side
    files (ENVI's ``.hdr``, GDAL's ``.aux.xml``) are written beside it and
    travel with it. ``mask`` (Byte, 0 where nodata): the dataset mask GDAL
    copies into drivers that keep one (JPEG's internal mask).
    """
    name = final_name or str(path)
    mem = _memory_copy(bands, dtype=dtype, nodata=nodata, transform=transform, crs=crs,
                       colorinterp=colorinterp, mask=mask)
    try:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)  # some drivers (GPKG, netCDF) will not create over an existing file
        try:
            _copy(mem, path, driver, options, name)
        except _GDAL_ERRORS as err:
            raise _refusal(name, driver, dtype, err) from None
    finally:
        _delete(mem)
    _check_read_back(path, name, driver, dtype, len(bands))
    verify(path, final_name=name)
