"""How intensities in [0, 1] become bytes: the one mapping every 8-bit output uses.

Byte output follows ``gdaldem hillshade``: ``1 + 254·I`` rounded, with 0
reserved for nodata (SPEC §3).
"""

from __future__ import annotations

import numpy as np

#: The byte value that marks nodata in 8-bit outputs.
BYTE_NODATA = 0

#: Arrays of at least this many values are converted by the parallel numba
#: kernel where it is loaded or the array is large (:mod:`ilmshade.kernels.choice`),
#: others by numpy (the same rounding).
LARGE = 1 << 16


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
    from .kernels.choice import BYTE_VALUES, compiled_pays

    if values.size >= LARGE and compiled_pays(values.size, BYTE_VALUES, "bytes_numba"):
        from .kernels.bytes_numba import intensity_bytes
        from .kernels.jit import threads_for

        flat = np.ascontiguousarray(values).reshape(-1)
        out = np.empty(flat.shape, dtype=np.uint8)
        with threads_for(flat.size * 4):
            intensity_bytes(flat, out)
        return out.reshape(values.shape)
    from .kernels.twins import intensity_bytes as twin

    return twin(values)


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
