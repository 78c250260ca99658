"""Reading any raster GDAL knows (GeoTIFF, ESRI ASCII grid, ...) and writing GeoTIFF, via rasterio."""

from __future__ import annotations

import warnings

import numpy as np
import rasterio
from rasterio.enums import ColorInterp, MaskFlags
from rasterio.errors import NotGeoreferencedWarning, RasterioError

from ..errors import OutputError, RasterReadError
from . import RasterContent, warn_luminance

#: Creation options every GeoTIFF gets unless ``--co`` overrides them.
DEFAULT_CREATION_OPTIONS = {"TILED": "YES", "COMPRESS": "DEFLATE", "BIGTIFF": "IF_SAFER"}

#: Dataset properties that are not creation options (``--co COUNT=3`` is refused).
_PROFILE_KEYS = {"DRIVER", "WIDTH", "HEIGHT", "COUNT", "DTYPE", "CRS", "TRANSFORM", "NODATA"}

_FLT_MAX = float(np.finfo(np.float32).max)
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


def _nodata_values(nodata: float, src_dtype: str) -> list[float]:
    """The values that mean nodata in the data.

    A float32 band's nodata written in text as, say, ``-3.40282e+38`` also
    matches the lowest float32, which is what the writer meant.
    """
    values = [float(nodata)]
    if np.dtype(src_dtype) == np.float32 and np.isfinite(nodata):
        if abs(nodata) != _FLT_MAX and abs(abs(nodata) - _FLT_MAX) < 1e-5 * _FLT_MAX:
            values.append(float(np.copysign(_FLT_MAX, nodata)))
    return values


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


def read(path, *, band=None, check_header=None) -> RasterContent:
    """Read one band (or the luminance of RGB bands) of a GDAL raster.

    ``check_header(rows, cols, transform, crs)`` is called after the header
    is read and before any pixel is, so it can refuse the raster.
    """
    name = str(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        try:
            src = rasterio.open(path)
        except RasterioError as err:
            raise RasterReadError(f"{name} is not a raster GDAL can read ({_one_line(err)})") from None
        with src:
            rows, cols = src.height, src.width
            crs = src.crs
            transform = src.transform
            if transform.is_identity:
                # GDAL's stand-in when there is no geotransform (a real one is never
                # south-up with unit pixels at 0, 0).
                transform = None
            b, alpha = _choose_band(name, src, band)
            bands = [b] if b is not None else [1, 2, 3]
            dtype = src.dtypes[bands[0] - 1]
            try:
                out_dtype = _out_dtype(dtype)
            except TypeError:
                raise RasterReadError(
                    f"{name}: band {bands[0]} holds {dtype} values; heights must be real numbers "
                    "(convert it with gdal_translate -ot Float32)"
                ) from None
            if check_header is not None:
                check_header(rows, cols, transform, crs)
            meta = {
                "driver": src.driver,
                "dtype": dtype,
                "bands": src.count,
                "band": b if b is not None else "1-3 (luminance of RGB)",
            }
            nodata = None
            try:
                if b is not None:
                    z = src.read(b, out_dtype=out_dtype)
                    flags = src.mask_flag_enums[b - 1]
                    if alpha is not None:
                        _apply_mask(z, src.read(alpha))
                        meta["mask"] = f"alpha band {alpha}"
                    elif MaskFlags.nodata in flags:
                        nodata = float(src.nodatavals[b - 1])
                        if not np.isnan(nodata):
                            for value in _nodata_values(nodata, dtype):
                                z[z == value] = np.nan
                    elif MaskFlags.all_valid not in flags:
                        _apply_mask(z, src.read_masks(b))
                        meta["mask"] = "mask band"
                else:
                    warn_luminance(name)
                    z = np.zeros((rows, cols), dtype=np.float64)
                    for weight, i in zip((0.299, 0.587, 0.114), bands):
                        z += weight * src.read(i, out_dtype=np.float64)
                    z = z.astype(out_dtype)
                    if alpha is not None:
                        _apply_mask(z, src.read(alpha))
                        meta["mask"] = f"alpha band {alpha}"
                    elif any(MaskFlags.all_valid not in src.mask_flag_enums[i - 1] for i in bands):
                        _apply_mask(z, src.dataset_mask())
                        nodata = None if src.nodata is None else float(src.nodata)
                        meta["mask"] = "nodata in every band" if nodata is not None else "mask band"
            except RasterioError as err:
                raise RasterReadError(
                    f"{name}: cannot read the pixels ({_one_line(err)}); the file may be truncated or corrupt"
                ) from None
    return RasterContent(z=z, nodata=nodata, transform=transform, crs=crs, meta=meta,
                         gray_max=_gray_max(dtype))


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
                f"--co {key}: not a GeoTIFF creation option (give NAME=VALUE, for example --co COMPRESS=LZW)"
            )
        opts[key] = str(value)
    return opts


def _write_bands(dst, bands) -> None:
    """Write each 2-D array of ``bands`` to band 1, 2, ..."""
    for i, data in enumerate(bands, start=1):
        dst.write(data, i)


def write(path, bands, *, dtype, nodata, transform=None, crs=None, rgb=False, options=None,
          final_name=None) -> None:
    """Write 2-D arrays as the bands of a GeoTIFF at ``path`` (driver GTiff, always)."""
    rows, cols = bands[0].shape
    opts = creation_options(options)
    if rgb and dtype == "uint8":
        opts.setdefault("PHOTOMETRIC", "RGB")
    name = final_name or str(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with rasterio.open(path, "w", driver="GTiff", width=cols, height=rows, count=len(bands),
                               dtype=dtype, nodata=nodata, crs=crs, transform=transform, **opts) as dst:
                if rgb:
                    dst.colorinterp = _RGB
                _write_bands(dst, bands)
    except RasterioError as err:
        raise OutputError(f"{name}: GDAL cannot write it ({_one_line(err)})") from None
