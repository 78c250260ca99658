"""A look's darkening, compiled: its scales added up and combined with the light, one pass each.

:func:`add_stretched` adds one scale's weighted, stretched darkening to the
sum; :func:`combine_lit` combines the level map with the light, the ambient
light and the lit darkening (:func:`ilmshade.lighting.scaled_level`,
``lighting._combine_lit``). Each does in one pass over the cells, in float32,
the operations their numpy twins (:func:`ilmshade.kernels.twins.add_stretched`,
:func:`~ilmshade.kernels.twins.combine_lit`) do one array at a time, in the
same order: the same numbers, bit for bit, without a temporary array per
operation.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from . import jit
from .jit import threads_for

#: Cells per parallel chunk.
CHUNK = 1 << 16


@jit.serial
def _darkening(level, stretched, low, scale):
    """A cell's darkening ``1 − level``, stretched to ``clip((d − low)·scale, 0, 1)`` if ``stretched``
    (float32; NaN stays NaN, as ``np.clip``'s)."""
    zero = np.float32(0.0)
    one = np.float32(1.0)
    d = one - level
    if stretched:
        d = (d - low) * scale
        d = zero if d < zero else (one if d > one else d)
    return d


@jit.parallel
def add_stretched_cells(darkening, level, stretched, low, scale, weight):
    """``darkening[k] += weight · d_k``: ``d = 1 − level``, then ``clip((d − low)·scale, 0, 1)``
    if ``stretched`` (1-D float32 arrays, float32 numbers)."""
    n = darkening.shape[0]
    for k in prange((n + CHUNK - 1) // CHUNK):
        start = k * CHUNK
        stop = min(n, start + CHUNK)
        acc = darkening[start:stop]
        src = level[start:stop]
        for j in range(stop - start):
            acc[j] = acc[j] + _darkening(src[j], stretched, low, scale) * weight


@jit.parallel
def combine_lit_cells(light, level, strength, stretched, low, scale, lit, keep, ambient):
    """``light[k] = (a + (1 − a)·I) × max(0, 1 − s·d·I^γ)`` for ``γ`` (``lit``) 0, 1 or 2; ``keep``
    is ``1 − a`` (1-D float32 arrays, float32 numbers)."""
    n = light.shape[0]
    zero = np.float32(0.0)
    one = np.float32(1.0)
    for k in prange((n + CHUNK - 1) // CHUNK):
        start = k * CHUNK
        stop = min(n, start + CHUNK)
        out = light[start:stop]
        src = level[start:stop]
        for j in range(stop - start):
            d = _darkening(src[j], stretched, low, scale) * strength
            value = out[j]
            if lit == 2:
                d = d * (value * value)
            elif lit == 1:
                d = d * value
            factor = one - d
            factor = zero if factor < zero else factor  # NaN stays NaN, as np.maximum's
            out[j] = (value * keep + ambient) * factor


def _stretch_numbers(stretched):
    """``(stretched, low, scale)`` as the kernels take them: float32, ``scale = 1/(high − low)``."""
    if stretched is None:
        return False, np.float32(0.0), np.float32(1.0)
    low, high = stretched
    return True, np.float32(low), np.float32(1.0 / (high - low))


def _flat(array: np.ndarray) -> np.ndarray:
    """A C-contiguous float32 array as one row of cells (a view: written in place)."""
    if array.dtype != np.float32 or not array.flags.c_contiguous:
        raise ValueError("the darkening kernels take C-contiguous float32 arrays")
    return array.reshape(-1)


def add_stretched(darkening: np.ndarray, level: np.ndarray, stretched, weight: float) -> np.ndarray:
    """:func:`add_stretched_cells` on arrays of any shape: the registry's compiled form (:mod:`.choice`)."""
    on, low, scale = _stretch_numbers(stretched)
    level = np.ascontiguousarray(level, dtype=np.float32)
    with threads_for(darkening.size * 4):
        add_stretched_cells(_flat(darkening), _flat(level), on, low, scale, np.float32(weight))
    return darkening


#: The lit darkening's exponents the compiled form raises the light to by multiplying (the twin's
#: ``np.power`` gives the same numbers for these); any other is computed by the twin.
COMPILED_LIT = (0.0, 1.0, 2.0)


def combine_lit(light: np.ndarray, level: np.ndarray, strength: float, stretched, ambient: float,
                lit_darkening: float) -> np.ndarray:
    """:func:`combine_lit_cells` on arrays of any shape: the registry's compiled form (:mod:`.choice`)."""
    if float(lit_darkening) not in COMPILED_LIT:
        from .twins import combine_lit as twin

        return twin(light, level, strength, stretched, ambient, lit_darkening)
    on, low, scale = _stretch_numbers(stretched)
    level = np.ascontiguousarray(level, dtype=np.float32)
    with threads_for(light.size * 8):
        combine_lit_cells(_flat(light), _flat(level), np.float32(strength), on, low, scale, int(lit_darkening),
                          np.float32(1.0 - ambient), np.float32(ambient))
    return light
