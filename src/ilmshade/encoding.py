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
    values = np.asarray(intensity, dtype=np.float64)
    out = np.rint(1.0 + 254.0 * np.clip(values, 0.0, 1.0))
    out[np.isnan(values)] = BYTE_NODATA
    return out.astype(np.uint8)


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
