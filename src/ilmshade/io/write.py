"""Writing rasters atomically: GeoTIFF, PNG or ``.npy`` by extension, or any GDAL driver that can create.

:func:`check_output_path` and :func:`check_output_format` refuse, before any
work, an output that cannot be written; :func:`write_raster` encodes
intensity, RGB or heights, puts them back onto the input's own grid and
writes them through :func:`~.atomic.atomic_output` with the format's writer
(:mod:`.geotiff`, :mod:`.formats`, :mod:`.png`, :mod:`.npy`, imported on
first use).
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..encoding import BYTE_NODATA, byte_to_intensity, intensity_to_byte
from ..errors import OutputError, argument
from ..terrain import Heightmap, flip_grid
from .atomic import atomic_output

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["write_raster", "check_output_path", "output_format", "check_output_format", "holds_float32",
           "gdal_driver", "output_crs", "OUTPUT_FORMATS", "KINDS", "OUTPUT_TYPES"]

#: Output extensions and their formats.
OUTPUT_FORMATS = {".tif": "GeoTIFF", ".tiff": "GeoTIFF", ".png": "PNG", ".npy": "NumPy"}

#: What :func:`write_raster` can write.
KINDS = ("intensity", "rgb", "height")

#: GeoTIFF sample types for intensity and RGB output.
OUTPUT_TYPES = ("byte", "float32")

_OUTPUT_LIST = (".tif or .tiff (GeoTIFF), .png, .npy or the extension of a GDAL driver that writes files "
                "(.jpg, .img, ...), or name a GDAL driver with -of")


def check_output_path(path: str | os.PathLike[str], overwrite: bool = False,
                      formats: Mapping[str, str] | None = None, *, driver: str | None = None) -> Path:
    """Check, before any work, that ``path`` can be written.

    Parameters
    ----------
    path : str or os.PathLike
        Output file: ``.tif``/``.tiff`` (GeoTIFF), ``.png``, ``.npy``, or the
        extension of a GDAL driver that writes files (:func:`output_format`).
    overwrite : bool
        Allow replacing an existing file.
    formats : dict, optional
        Accepted lower-case extensions → format name, for outputs other than
        rasters (e.g. ``{".gif": "GIF"}``); default :data:`OUTPUT_FORMATS`.
    driver : str, optional
        A GDAL driver (``-of``): any extension is accepted, the driver must
        exist and make files (:func:`output_format`).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OutputError
        Unsupported extension, missing or unwritable folder, a folder given
        as the file, or an existing file without ``overwrite``.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     check_output_path(os.path.join(d, "shaded.tif")).name
    'shaded.tif'
    >>> check_output_path("shaded.obj")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ilmshade.errors.OutputError: shaded.obj: cannot write '.obj' files; the output must end in .tif or .tiff ...
    """
    out = Path(os.fspath(path))
    suffix = out.suffix.lower()
    accepted = _OUTPUT_LIST
    if formats is not None:
        accepted = " or ".join(f"{s} ({name})" for s, name in formats.items())
    if driver is None and (not suffix or (formats is not None and suffix not in formats)):
        what = f"cannot write '{suffix}' files" if suffix else "has no file extension"
        raise OutputError(f"{out}: {what}; the output must end in {accepted}")
    if formats is None or driver is not None:
        output_format(out, driver)  # ilmshade's writers, or a GDAL driver named or guessed from the extension
    if out.is_dir():
        raise OutputError(f"{out} is a folder; give the name of the file to write")
    folder = out.parent
    if not folder.exists():
        raise OutputError(f"output folder {folder} does not exist; create it first")
    if not folder.is_dir():
        raise OutputError(f"output folder {folder} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"output folder {folder} is not writable")
    if not overwrite and os.path.lexists(out):
        raise OutputError(f"{out} exists; pass {argument('overwrite=True', '--overwrite')} to replace it")
    return out


def output_format(path, driver: str | None = None) -> str:
    """What :func:`write_raster` writes at ``path``: ``"GeoTIFF"``, ``"PNG"``, ``"NumPy"`` or a GDAL driver's name.

    Without ``driver``, from the extension: ilmshade's own writers
    (:data:`OUTPUT_FORMATS`), else the GDAL driver that extension belongs to,
    as gdaldem guesses it (``.jpg`` → JPEG, ``.img`` → HFA); ``-of GTiff`` and
    ``-of PNG`` are ilmshade's own GeoTIFF and PNG writers.

    Examples
    --------
    >>> output_format("a.tif"), output_format("a.img", "hfa"), output_format("a.x", "png")
    ('GeoTIFF', 'HFA', 'PNG')
    >>> output_format("a.jpg"), output_format("a.img")
    ('JPEG', 'HFA')
    """
    from .formats import resolve_driver

    if driver is None:
        suffix = Path(os.fspath(path)).suffix.lower()
        if suffix in OUTPUT_FORMATS:
            return OUTPUT_FORMATS[suffix]
        from rasterio.drivers import driver_from_extension

        try:
            driver = driver_from_extension(os.fspath(path)) if suffix else None
            if driver is not None:
                resolve_driver(driver)  # a driver that makes a file of its own
        except (ValueError, KeyError, OutputError):
            driver = None
        if driver is None:
            raise OutputError(f"{path}: cannot write '{suffix}' files; the output must end in {_OUTPUT_LIST}")

    name = resolve_driver(driver)
    return {"GTiff": "GeoTIFF"}.get(name, name)


def gdal_driver(fmt: str, creation_options) -> str | None:
    """The GDAL driver writing ``fmt`` through CreateCopy, or None for ilmshade's own writers.

    PNG is written with Pillow, except with creation options, which GDAL's PNG driver checks.
    """
    if fmt in ("GeoTIFF", "NumPy") or (fmt == "PNG" and not creation_options):
        return None
    return fmt


def check_output_format(path, driver: str | None = None, *, dtype: str = "uint8", bands: int = 1,
                        creation_options: Mapping[str, object] | None = None) -> str:
    """Refuse, before any work, an output its format cannot hold; returns :func:`output_format`'s name.

    A GDAL driver (``-of``, or PNG with ``--co``) is tried on a small raster of
    ``bands`` bands of ``dtype`` with the creation options
    (:func:`ilmshade.io.formats.check_driver`); GeoTIFF creation options are
    tried as :func:`ilmshade.io.geotiff.check_creation_options` does.
    """
    fmt = output_format(path, driver)
    if fmt == "PNG" and dtype == "float32":
        raise OutputError(f"{path}: PNG output is 8-bit; use " + argument("output_type='byte'", "--output-type byte")
                          + ", or write a .tif or .npy "
                          "for float32 values")
    if fmt == "GeoTIFF":
        if creation_options:
            from .geotiff import check_creation_options

            check_creation_options(dict(creation_options), dtype=dtype)
        return fmt
    if creation_options and fmt == "NumPy":
        raise OutputError(f"{path}: {argument('creation_options', 'creation options (--co)')} apply to GDAL "
                          "outputs only, not .npy")
    gdal = gdal_driver(fmt, creation_options)
    if gdal is not None:
        from .formats import check_driver

        check_driver(gdal, dtype=dtype, count=bands, options=creation_options,
                     suffix=Path(os.fspath(path)).suffix, name=str(path))
    return fmt


def holds_float32(path, driver: str | None = None) -> bool:
    """Whether the output at ``path`` (with ``driver``) can hold float32 values: not PNG, JPEG, ...

    Examples
    --------
    >>> holds_float32("a.tif"), holds_float32("a.png"), holds_float32("a.jpg", "JPEG")
    (True, False, False)
    """
    fmt = output_format(path, driver)
    if fmt in ("GeoTIFF", "NumPy"):
        return True
    if fmt == "PNG":
        return False
    try:
        check_output_format(path, driver, dtype="float32")
    except OutputError:
        return False
    return True


def _float_array(array, kind: str) -> np.ndarray:
    arr = np.asarray(array)
    if arr.dtype.kind not in "fiub":
        raise TypeError(f"write_raster kind={kind!r} needs numbers; got an array of dtype {arr.dtype}")
    if kind == "rgb":
        if arr.ndim != 3 or arr.shape[2] != 3:
            raise ValueError(f"write_raster kind='rgb' needs an array of shape (rows, cols, 3); got shape {arr.shape}")
    elif arr.ndim != 2:
        raise ValueError(f"write_raster kind={kind!r} needs a 2-D array (rows, cols); got shape {arr.shape}")
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"write_raster needs at least one cell; got shape {arr.shape}")
    return arr


def _height_nodata(like) -> float | None:
    """The like's nodata value as float32 can hold it, or None (write NaN)."""
    if like is None or like.nodata is None or np.isnan(like.nodata):
        return None
    with np.errstate(over="ignore"):
        value = np.float32(like.nodata)
    return float(value) if np.isfinite(value) else None


def _height_to_uint16(name: str, z: np.ndarray):
    """16-bit gray levels, min → 0 and max → 65535, and that (min, max)."""
    valid = ~np.isnan(z)
    if not valid.any():
        raise OutputError(f"{name}: every cell is nodata; there is nothing to write as a PNG")
    lo, hi = float(np.nanmin(z)), float(np.nanmax(z))
    step = (hi - lo) / 65535.0
    gray = np.zeros(z.shape, dtype=np.uint16)
    if hi > lo:
        gray[valid] = np.clip(np.rint((z[valid].astype(np.float64) - lo) / step), 0, 65535)
    missing = int(z.size - np.count_nonzero(valid))
    if missing:
        warnings.warn(
            f"{name}: PNG has no nodata; {missing} nodata cell(s) written as gray 0 (the lowest height); "
            "write a .tif to keep them apart",
            UserWarning,
            stacklevel=3,
        )
    return gray, (lo, hi)


def _alpha(data: np.ndarray) -> np.ndarray:
    """The alpha band of Byte gray (rows, cols) or RGB (rows, cols, 3): 255 with data, 0 where nodata (0)."""
    valid = data != BYTE_NODATA
    if valid.ndim == 3:
        valid = valid.all(axis=2)
    return np.where(valid, np.uint8(255), np.uint8(0))


def _world_file(image: Path, driver: str, transform, crs, *, aux: bool) -> None:
    """The world file of a PNG or JPEG ``image`` (and with ``aux`` its CRS in ``.aux.xml``), if georeferenced."""
    if transform is None or driver not in ("PNG", "JPEG"):
        return
    from .formats import write_crs_aux, write_world_file

    write_world_file(image, transform)
    if aux and crs is not None:
        write_crs_aux(image, crs)


def _proj_database_error() -> str | None:
    """Why PROJ cannot read its database (proj.db), or None where it can (asked once per process)."""
    global _PROJ_ERROR
    if _PROJ_ERROR is None:
        import rasterio
        from rasterio.crs import CRS
        from rasterio.errors import CRSError

        try:
            with rasterio.Env():  # GDAL's messages to logging, not printed
                CRS.from_epsg(4326)
            _PROJ_ERROR = ""
        except CRSError as err:
            detail = " ".join(str(err).split())
            _PROJ_ERROR = detail.split("PROJ: ", 1)[-1].split(": ", 1)[-1] if "PROJ: " in detail else detail
    return _PROJ_ERROR or None


_PROJ_ERROR: str | None = None


def output_crs(crs, name: str):
    """``crs``, the input's CRS, to be written to ``name``; a warning where PROJ could not resolve it.

    Where PROJ cannot read its database (``PROJ_DATA`` or ``PROJ_LIB``
    pointing at another PROJ installation's, as QGIS sets them), GDAL reads a
    GeoTIFF's EPSG code as a bare local CRS: a name and a unit, no projection.
    Written as it is, the output would lose its georeference without a word;
    this says so on stderr (a ``UserWarning``: one ``Warning:`` line).
    """
    if crs is None:
        return crs
    import rasterio

    with rasterio.Env():  # GDAL's messages to logging, not printed
        if crs.to_epsg() is not None:
            return crs
        error = _proj_database_error()
        if error is None:
            return crs
        what = crs.to_wkt().split("[", 1)[-1].split(",", 1)[0]
    given = [f"{var}={os.environ[var]}" for var in ("PROJ_DATA", "PROJ_LIB") if var in os.environ]
    fix = f"unset {' and '.join(given)}" if given else "check the PROJ installation"
    warnings.warn(f"{name}: CRS {what} written without its definition or EPSG code: PROJ cannot read its "
                  f"database ({error}); {fix}", UserWarning, stacklevel=2)
    return crs


def write_raster(path: str | os.PathLike[str], array: ArrayLike | Heightmap, *, like: Heightmap | None = None,
                 kind: str = "intensity", output_type: str = "byte", overwrite: bool = False,
                 creation_options: Mapping[str, object] | None = None, driver: str | None = None,
                 alpha: bool = False, overviews: bool = False, world_file: bool = True,
                 tags: Mapping[str, str] | None = None) -> Path:
    """Write an intensity, RGB or height raster atomically, by extension or GDAL driver.

    Parameters
    ----------
    path : str or os.PathLike
        ``.tif``/``.tiff`` (GeoTIFF), ``.png`` or ``.npy``; any name with ``driver``.
    array : ndarray or Heightmap
        ``kind="intensity"``: 2-D floats in [0, 1], NaN = nodata.
        ``kind="rgb"``: (rows, cols, 3) floats in [0, 1], NaN = nodata.
        For both, a uint8 array is taken as already encoded (1..255, 0 =
        nodata; see :func:`ilmshade.encoding.intensity_to_byte`).
        ``kind="height"``: 2-D heights (a Heightmap is taken as its heights
        and, without ``like``, its own georeference).
    like : Heightmap, optional
        Source of the GeoTIFF's transform and CRS, and of the nodata value
        of height output. ``array`` is on its (north-up) grid; a ``like``
        read from a south-up or mirrored file is written back onto that
        file's grid and transform (``like.flipped``), in every format.
    kind : {"intensity", "rgb", "height"}
        What ``array`` holds.
    output_type : {"byte", "float32"}
        GeoTIFF sample type of intensity and RGB output. ``"byte"``: 1 + 254·I
        rounded, nodata 0 (as ``gdaldem``). ``"float32"``: the values, NaN
        nodata. PNG output is always 8-bit; ``.npy`` always float32; height
        GeoTIFFs are always float32.
    overwrite : bool
        Replace an existing file.
    creation_options : dict, optional
        Creation options (``--co NAME=VALUE``) of the GDAL driver. For
        GeoTIFF they override the defaults TILED=YES, COMPRESS=DEFLATE
        (ZLEVEL=1 with PREDICTOR=2 for Byte, 3 for float32),
        BIGTIFF=IF_SAFER, NUM_THREADS=ALL_CPUS; a PNG with creation options
        is written by GDAL's PNG driver.
    driver : str, optional
        A GDAL raster driver that can create (``-of``: ``"JPEG"``, ``"HFA"``,
        ``"ENVI"``, ...); default from the extension. ``"GTiff"`` and
        ``"PNG"`` are the GeoTIFF and PNG writers.
    alpha : bool
        Add an alpha band (255 with data, 0 nodata) to intensity or RGB Byte output.
    overviews : bool
        Add averaged overviews to GeoTIFF output.

    world_file : bool
        PNG and JPEG outputs of a georeferenced ``like`` get an ESRI world
        file (``.pgw``, ``.jgw``) and, with a CRS, an ``.aux.xml`` holding it,
        written and published with the image, as the commands write them
        (default; False: the image alone. GDAL's JPEG driver writes its
        ``.aux.xml`` anyway).

    tags : dict, optional
        GDAL metadata items (default domain) of a GeoTIFF output, e.g. the
        shading's parameters (:func:`ilmshade.looks.provenance`); other formats
        are written without them.

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    OutputError
        See :func:`check_output_path`; creation options for a non-GeoTIFF
        output; float32 PNG; GDAL failing to write.
    ValueError, TypeError
        A bad ``kind``, ``output_type``, ``like`` or array shape.

    Examples
    --------
    >>> import os, tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     out = write_raster(os.path.join(d, "ilm.npy"), np.full((2, 2), 0.5))
    ...     np.load(out).dtype
    dtype('float32')
    """
    out = check_output_path(path, overwrite, driver=driver)
    fmt = output_format(out, driver)
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {', '.join(KINDS)}; got {kind!r}")
    if output_type not in OUTPUT_TYPES:
        raise ValueError(f"output_type must be one of {', '.join(OUTPUT_TYPES)}; got {output_type!r}")
    if isinstance(array, Heightmap):
        if like is None:
            like = array
        array = array.z
    if like is not None and not isinstance(like, Heightmap):
        raise TypeError(f"like must be a Heightmap (whose georeference is copied); got {type(like).__name__}")
    arr = _float_array(array, kind)
    encoded = arr.dtype == np.uint8 and kind != "height"  # bytes 1..255 with 0 = nodata
    if like is not None and like.shape != arr.shape[:2]:
        raise ValueError(f"array of shape {arr.shape[:2]} does not match like's shape {like.shape}")
    if creation_options and fmt == "NumPy":
        raise OutputError(f"{out}: {argument('creation_options', 'creation options (--co)')} apply to GDAL "
                          "outputs only, not .npy")
    if fmt == "PNG" and output_type == "float32" and kind != "height":
        raise OutputError(f"{out}: PNG output is 8-bit; use " + argument("output_type='byte'", "--output-type byte")
                          + ", or write a .tif or .npy "
                          "for float32 values")
    if alpha and (kind == "height" or output_type != "byte" or fmt == "NumPy"):
        raise OutputError(f"{out}: {argument('alpha=True', '--alpha')} applies to Byte intensity or RGB output in a "
                          "raster format")
    if overviews and fmt != "GeoTIFF":
        raise OutputError(f"{out}: {argument('overviews=True', '--overviews')} applies to GeoTIFF output only")
    name = str(out)
    if like is not None and any(like.flipped):
        # Heights are north-up inside the library; the output goes back onto the input's own
        # grid (south-up and/or mirrored), so it overlays the input pixel for pixel.
        arr = np.ascontiguousarray(flip_grid(arr, like.flipped))

    transform = like.file_transform if like is not None else None
    crs = output_crs(like.crs, name) if like is not None else None
    gdal = gdal_driver(fmt, creation_options)
    if fmt == "GeoTIFF" or gdal is not None:
        from . import geotiff

        options = geotiff.creation_options(creation_options) if fmt == "GeoTIFF" else creation_options
        rgb = kind == "rgb"
        if kind == "height":
            nodata = _height_nodata(like)
            z = arr.astype(np.float32)
            if nodata is not None:
                z[np.isnan(z)] = np.float32(nodata)
            bands, dtype = [z], "float32"
            nodata = math.nan if nodata is None else nodata
        elif output_type == "byte":
            data = arr if encoded else intensity_to_byte(arr)
            bands = [data] if not rgb else [data[:, :, i] for i in range(3)]
            dtype, nodata = "uint8", BYTE_NODATA
            if alpha:
                bands.append(_alpha(data))
        else:
            data = byte_to_intensity(arr) if encoded else arr.astype(np.float32, copy=False)
            bands = [data] if not rgb else [data[:, :, i] for i in range(3)]
            dtype, nodata = "float32", math.nan
        # One way of marking nodata per output (docs/cli.md, Nodata): an alpha band where there is
        # one, a mask for JPEG (whose lossy values cannot hold a nodata value), else NoData.
        mask = None
        if gdal == "JPEG" and dtype == "uint8" and not alpha:
            valid = _alpha(np.dstack(bands[:3]) if rgb else bands[0])
            mask, nodata = (valid if not valid.all() else None), None
        from .formats import files_read_with

        # A GDAL driver's set of files (header, data, world file) is written in a folder of its own.
        with atomic_output(out, overwrite=overwrite, together=gdal is not None, reads=files_read_with) as tmp:
            if gdal is None:
                geotiff.write(tmp, bands, dtype=dtype, nodata=None if alpha else nodata, transform=transform,
                              crs=crs, rgb=rgb, options=options, final_name=name, alpha=alpha,
                              overviews=overviews, tags=tags)
            else:
                from . import formats

                colors = ["red", "green", "blue"] if rgb else ["gray"]
                formats.write(tmp, bands, dtype=dtype, nodata=None if alpha else nodata,
                              transform=transform, crs=crs, colorinterp=colors + ["alpha"] * alpha,
                              driver=gdal, options=options, final_name=name, mask=mask)
                if world_file:
                    _world_file(tmp, gdal, transform, crs, aux=False)
    elif fmt == "PNG":
        from . import png

        height_range = None
        if kind == "height":
            data, height_range = _height_to_uint16(name, arr)
        else:
            data = arr if encoded else intensity_to_byte(arr)
            if alpha:
                data = np.dstack([data, _alpha(data)])
        from .formats import files_read_with

        with atomic_output(out, overwrite=overwrite, together=world_file, reads=files_read_with) as tmp:
            png.write(tmp, data, height_range=height_range)
            if world_file:
                _world_file(tmp, "PNG", transform, crs, aux=True)
    else:
        from . import npy

        data = arr if kind == "height" else (
            byte_to_intensity(arr) if encoded else arr.astype(np.float32))
        with atomic_output(out, overwrite=overwrite) as tmp:
            npy.write(tmp, data)
    return out
