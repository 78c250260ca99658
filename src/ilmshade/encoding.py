"""How intensities in [0, 1] become bytes: the one mapping every 8-bit output uses.

Byte output follows ``gdaldem hillshade``: ``1 + 254·I`` rounded, with 0
reserved for nodata (SPEC §3).
"""

from __future__ import annotations

import numpy as np

#: The byte value that marks nodata in 8-bit outputs.
BYTE_NODATA = 0


def intensity_to_byte(intensity) -> np.ndarray:
    """Map intensities in [0, 1] to bytes 1..255, NaN to 0 (nodata).

    Parameters
    ----------
    intensity : array_like of float
        Values in [0, 1]; values outside are clipped, NaN is nodata.

    Returns
    -------
    ndarray of uint8, same shape

    Examples
    --------
    >>> intensity_to_byte([0.0, 0.5, 1.0, float("nan")]).tolist()
    [1, 128, 255, 0]
    """
    values = np.asarray(intensity)
    if values.dtype not in (np.float32, np.float64):
        values = values.astype(np.float64)
    from .kernels import choice

    # The kernel registry picks the form: the compiled kernel for large arrays, its twin (the same
    # rounding, bit for bit) where loading numba would cost more than the work.
    return choice.run("bytes", values.size, values)


def byte_to_intensity(byte) -> np.ndarray:
    """Inverse of :func:`intensity_to_byte` (to within rounding); 0 becomes NaN.

    Examples
    --------
    >>> byte_to_intensity(np.array([1, 255, 0], dtype=np.uint8)).tolist()
    [0.0, 1.0, nan]
    """
    values = np.asarray(byte, dtype=np.float64)
    out = (values - 1.0) / 254.0
    out[values == BYTE_NODATA] = np.nan
    return out.astype(np.float32)
