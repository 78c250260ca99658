"""The one place numba's JIT options are set.

Kernels compile lazily on first call (no eager signatures, which make imports
slow) and cache the machine code on disk, so a second run starts fast.
"""

from __future__ import annotations

import numba

#: Options of every serial kernel.
SERIAL = dict(cache=True, nogil=True)
#: Options of every parallel kernel.
PARALLEL = dict(cache=True, nogil=True, parallel=True)


def serial(fn):
    """Compile ``fn`` as a serial kernel."""
    return numba.njit(**SERIAL)(fn)


def parallel(fn):
    """Compile ``fn`` as a parallel kernel (``numba.prange`` loops run on all cores)."""
    return numba.njit(**PARALLEL)(fn)
