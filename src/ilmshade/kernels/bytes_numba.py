"""Intensity → byte conversion as one numba parallel pass (see :mod:`ilmshade.encoding`)."""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from . import jit
from .jit import threads_for

#: Cells per parallel chunk.
CHUNK = 1 << 16


@jit.serial
def encode(v):
    """One intensity → byte: ``round(1 + 254·clip(v, 0, 1))``, 0 for NaN."""
    v = 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)
    return np.uint8(0) if math.isnan(v) else np.uint8(np.rint(1.0 + 254.0 * v))


@jit.parallel
def intensity_bytes(values, out):
    """``out[k] = round(1 + 254·clip(values[k], 0, 1))``, 0 where ``values[k]`` is NaN (1-D)."""
    n = values.shape[0]
    for k in prange((n + CHUNK - 1) // CHUNK):
        start = k * CHUNK
        stop = min(n, start + CHUNK)
        src = values[start:stop]
        dst = out[start:stop]
        for j in range(stop - start):
            dst[j] = encode(src[j])


def to_bytes(values: np.ndarray) -> np.ndarray:
    """:func:`intensity_bytes` of float32 or float64 ``values`` of any shape, as a new uint8 array.

    The registry's compiled form of the bytes (:mod:`.choice`): what the twin,
    :func:`ilmshade.kernels.twins.intensity_bytes`, takes and gives.
    """
    flat = np.ascontiguousarray(values).reshape(-1)
    out = np.empty(flat.shape, dtype=np.uint8)
    with threads_for(flat.size * 4):
        intensity_bytes(flat, out)
    return out.reshape(np.shape(values))
