"""Reading and writing PNG (and reading other Pillow images) as heightmaps.

Gray levels are heights in "gray units" (0..255 or 0..65535) until a height
range maps them; RGB and palette images become luminance, with a warning.
A 16-bit height PNG written by ilmshade records its height range in a text
chunk (:data:`HEIGHT_RANGE_KEY`) so reading it back restores the heights.
"""

from __future__ import annotations

import struct
import warnings
import zlib

import numpy as np
from PIL import Image, PngImagePlugin

from ..errors import RasterReadError, RasterTooLargeError
from .content import RasterContent, warn_luminance

#: PNG text chunk holding "MIN MAX" of a 16-bit height PNG written by ilmshade.
HEIGHT_RANGE_KEY = "ilmshade:height_range"

_GRAY16 = ("I;16", "I;16L", "I;16B", "I;16N")
_OPEN_ERRORS = (OSError, SyntaxError, ValueError, EOFError, struct.error, zlib.error,
                IndexError, TypeError)


def _one_line(err: Exception) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    return text if len(text) <= 200 else text[:197] + "..."


def _open(path, name):
    """Open the image header only. PNGs are opened without Pillow's
    decompression-bomb limit (about 179 megapixels, smaller than many real
    DEMs): :func:`~ilmshade.io.limits.check_fits_in_memory` decides instead."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            if str(path).lower().endswith(".png"):
                return PngImagePlugin.PngImageFile(path)
            return Image.open(path)
    except Image.DecompressionBombError:
        limit = 2 * (Image.MAX_IMAGE_PIXELS or 0)
        raise RasterTooLargeError(
            f"{name}: header claims more than {limit} pixels, Pillow's decompression-bomb limit "
            "(a corrupt file or a decompression bomb); refusing to read it (if it is genuine, "
            "convert it to PNG or GeoTIFF)"
        ) from None
    except _OPEN_ERRORS as err:
        raise RasterReadError(f"{name} is not a readable image ({_one_line(err)})") from None


def _sixteen_bit_color(im) -> bool:
    """Pillow reduces 16-bit gray+alpha and colour PNGs to 8 bits; GDAL does not."""
    tile = getattr(im, "tile", None) or []
    rawmode = tile[0].args if tile else ""
    return isinstance(rawmode, str) and ";16" in rawmode and im.mode not in _GRAY16 + ("I",)


def _stored_range(im, name):
    text = im.info.get(HEIGHT_RANGE_KEY)
    if text is None:
        return None
    try:
        lo, hi = (float(v) for v in str(text).split())
    except ValueError:
        return None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
        return None
    return lo, hi


def read(path, *, band=None, check_header=None, convert_units=True) -> RasterContent:
    """Read an image as gray levels (float32), alpha 0 as NaN.

    ``check_header(rows, cols, transform, crs)`` is called with the size from
    the header, before the pixels are decoded.
    """
    name = str(path)
    im = _open(path, name)
    with im:
        if _sixteen_bit_color(im):
            from . import gdal_read  # GDAL keeps all 16 bits

            im.close()
            content = gdal_read.read(path, band=band, check_header=check_header)
            content.meta["reader"] = "GDAL (16-bit colour or gray+alpha PNG)"
            return content
        cols, rows = im.size
        if check_header is not None:
            check_header(rows, cols, None, None)
        try:
            im.load()
        except Image.DecompressionBombError as err:  # pragma: no cover - frames of other formats
            raise RasterTooLargeError(f"{name}: {_one_line(err)} (a decompression bomb)") from None
        except _OPEN_ERRORS as err:
            raise RasterReadError(
                f"{name}: cannot decode the image ({_one_line(err)}); the file is truncated or corrupt"
            ) from None
        mode = im.mode
        meta = {"driver": im.format or "image", "mode": mode}
        if mode == "1":
            im = im.convert("L")
        elif mode in ("P", "PA"):
            im = im.convert("RGBA" if (mode == "PA" or "transparency" in im.info) else "RGB")
        elif mode == "La":
            im = im.convert("LA")
        elif mode in ("CMYK", "YCbCr", "LAB", "HSV"):
            im = im.convert("RGB")
        elif mode == "RGBa":
            im = im.convert("RGBA")
        channels = im.getbands()
        transparent = im.info.get("transparency") if mode in ("L", "I") + _GRAY16 else None
        arr = np.asarray(im)
        if arr.ndim == 2:
            arr = arr[:, :, None]
        count = arr.shape[2]
        default_range = _stored_range(im, name)

    if mode in _GRAY16 or mode == "I":
        gray_max, dtype = 65535, "uint16"
    elif mode == "F":
        gray_max, dtype = None, "float32"
    else:
        gray_max, dtype = 255, "uint8"
    meta.update(dtype=dtype, bands=count)
    alpha = arr[:, :, channels.index("A")] if "A" in channels else None

    if band is not None:
        if isinstance(band, bool) or not isinstance(band, (int, np.integer)) or not 1 <= band <= count:
            raise RasterReadError(
                f"{name} has {count} band{'s' if count != 1 else ''} ({''.join(channels)}); "
                f"--band {band} is out of range (choose 1..{count})"
            )
        z = arr[:, :, int(band) - 1].astype(np.float32)
        meta["band"] = int(band)
    elif channels[:3] == ("R", "G", "B"):
        warn_luminance(name)
        rgb = arr[:, :, :3]
        z = (0.299 * rgb[:, :, 0] + 0.587 * rgb[:, :, 1] + 0.114 * rgb[:, :, 2]).astype(np.float32)
        meta["band"] = "1-3 (luminance of RGB)"
    else:
        z = arr[:, :, 0].astype(np.float32)
        meta["band"] = 1
    if alpha is not None and (band is None or channels[int(band) - 1] != "A"):
        z[alpha == 0] = np.nan
        meta["mask"] = "alpha 0"
    elif isinstance(transparent, int):  # a gray PNG's tRNS: its own nodata value
        z[arr[:, :, 0] == transparent] = np.nan
        meta["mask"] = f"transparent gray {transparent}"
    if default_range is not None:
        meta["stored_height_range"] = default_range
    return RasterContent(z=z, nodata=None, transform=None, crs=None, meta=meta,
                         gray_max=gray_max, default_range=default_range)


def write(path, array, *, height_range=None) -> None:
    """Write uint8 (rows, cols) gray, uint8 (rows, cols, 3) RGB or uint16 gray as PNG."""
    info = None
    if height_range is not None:
        info = PngImagePlugin.PngInfo()
        info.add_text(HEIGHT_RANGE_KEY, f"{height_range[0]!r} {height_range[1]!r}")
    im = Image.fromarray(np.ascontiguousarray(array))  # uint16 → I;16, uint8 → L or RGB
    im.save(path, format="PNG", pnginfo=info)
