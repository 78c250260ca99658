"""Reading and writing NumPy ``.npy`` arrays (never pickles)."""

from __future__ import annotations

import numpy as np

from ..errors import RasterReadError
from .content import RasterContent


def _one_line(err: Exception) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    return text if len(text) <= 200 else text[:197] + "..."


def read(path, *, band=None, check_header=None, convert_units=True) -> RasterContent:
    """Read a 2-D numeric ``.npy`` array; its shape is checked before the data is loaded.

    The file is memory-mapped first, so ``check_header(rows, cols, None,
    None)`` sees the shape before anything is read into memory.
    """
    name = str(path)
    with open(path, "rb") as fh:
        magic = fh.read(6)
    if magic[:4] == b"PK\x03\x04":
        raise RasterReadError(f"{name} is an .npz archive, not an .npy array; save one array with numpy.save")
    if magic != b"\x93NUMPY":
        raise RasterReadError(f"{name} is not a .npy file (no NumPy header); save the heights with numpy.save")
    try:
        mapped = np.load(path, mmap_mode="r", allow_pickle=False)
    except ValueError as err:
        raise RasterReadError(
            f"{name} is not a numeric .npy array ({_one_line(err)}); save the heights with numpy.save"
        ) from None
    except (OSError, EOFError) as err:
        raise RasterReadError(f"{name} is not a readable .npy file ({_one_line(err)})") from None
    if mapped.ndim != 2:
        raise RasterReadError(
            f"{name} holds a {mapped.ndim}-D array of shape {mapped.shape}; a heightmap must be 2-D (rows, cols)"
        )
    if mapped.dtype.kind not in "fiub":
        raise RasterReadError(f"{name} holds {mapped.dtype} values; heights must be real numbers")
    if band not in (None, 1):
        raise RasterReadError(f"{name} has 1 band; --band {band} is out of range (choose 1..1)")
    rows, cols = mapped.shape
    if check_header is not None:
        check_header(rows, cols, None, None)
    dt = mapped.dtype
    out = np.float32 if (dt == np.float32 or (dt.kind in "iub" and dt.itemsize <= 2)) else np.float64
    try:
        z = np.array(mapped, dtype=out, order="C")
    except (OSError, ValueError) as err:  # pragma: no cover - I/O errors while paging in
        raise RasterReadError(f"{name}: cannot read the array ({_one_line(err)})") from None
    finally:
        del mapped
    gray_max = {"uint8": 255, "uint16": 65535}.get(dt.name)
    meta = {"driver": "NumPy .npy", "dtype": dt.name, "bands": 1, "band": 1}
    return RasterContent(z=z, nodata=None, transform=None, crs=None, meta=meta, gray_max=gray_max)


def write(path, array) -> None:
    """Write ``array`` to ``path`` as ``.npy`` (the name is used as is)."""
    with open(path, "wb") as fh:
        # Through .write, not ndarray.tofile: a failed tofile (full disk) loses errno.
        np.save(_WriteOnly(fh), np.asanyarray(array), allow_pickle=False)


class _WriteOnly:
    """A file seen only through ``write``, so numpy writes it in chunks with ``write``."""

    def __init__(self, fh):
        self.write = fh.write
