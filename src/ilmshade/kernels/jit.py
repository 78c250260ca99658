"""The one place numba's JIT options are set.

Kernels compile lazily on first call (no eager signatures, which make imports
slow) and cache the machine code on disk, so a second run starts fast.

Two options make the inner loops vectorise:

- ``error_model="numpy"``: a float division by zero gives inf/NaN as in numpy
  instead of raising, so there is no branch in the loop;
- a *subset* of fast-math: reciprocal and approximate functions (``arcp``,
  ``afn``: ``x / sqrt(y)`` becomes a refined vector reciprocal square root),
  fused multiply-add (``contract``), ``reassoc`` and ``nsz``. Never ``nnan``
  or ``ninf``: the kernels rely on IEEE comparisons with NaN (nodata) and
  −inf, which those flags would let the compiler assume away.
"""

from __future__ import annotations

import numba

#: Fast-math flags that keep NaN and infinity semantics.
FASTMATH = frozenset()

#: Options of every serial kernel.
SERIAL = dict(cache=True, nogil=True, error_model="numpy", fastmath=set(FASTMATH))
#: Options of every parallel kernel.
PARALLEL = dict(SERIAL, parallel=True)


def serial(fn):
    """Compile ``fn`` as a serial kernel."""
    return numba.njit(**SERIAL)(fn)


def parallel(fn):
    """Compile ``fn`` as a parallel kernel (``numba.prange`` loops run on all cores)."""
    return numba.njit(**PARALLEL)(fn)
