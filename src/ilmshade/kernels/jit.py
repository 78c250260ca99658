"""The one place numba's JIT options are set.

Kernels compile lazily on first call (no eager signatures, which make imports
slow) and cache the machine code on disk, so a second run starts fast.

``error_model="numpy"`` makes the inner loops vectorise: a float division by
zero gives inf/NaN as in numpy instead of raising, so there is no branch in
the loop.

No fast-math flags, on purpose. Approximate
reciprocal square roots (``afn``, ``arcp``) would make the ILM about 1.5×
faster, but their vector and scalar forms round differently, so a cell's
value would depend on where it falls in a vectorised row — and tiled results
would no longer equal the whole-raster result bit for bit. ``nnan``/``ninf``
are out regardless: the kernels rely on IEEE comparisons with NaN (nodata)
and −inf. Note that numba's on-disk cache is keyed on the kernel's source
file, not on these options: clear ``__pycache__/*.nbi`` after changing them.
"""

from __future__ import annotations

import numba
from numba.core import event as _event

#: Options of every serial kernel (no fast-math: see the module docstring).
SERIAL = dict(cache=True, nogil=True, error_model="numpy")
#: Options of every parallel kernel.
PARALLEL = dict(SERIAL, parallel=True)


_compiles = {"started": 0}


def compiles_started() -> int:
    """How many times numba has started compiling a function in this process.

    numba compiles only what its disk cache (``NUMBA_CACHE_DIR``, by default
    ``__pycache__`` beside the kernels) does not hold for this machine and
    these sources: loading cached machine code counts nothing. A count that
    grows is the seconds a first run on a machine (or after an upgrade) takes.
    """
    return _compiles["started"]


class _Compiles(_event.Listener):
    """Counts numba's ``numba:compile`` events (fired after a cache miss only, in the compiling thread)."""

    def on_start(self, ev):
        _compiles["started"] += 1

    def on_end(self, ev):
        pass


_event.register("numba:compile", _Compiles())


def serial(fn):
    """Compile ``fn`` as a serial kernel."""
    return numba.njit(**SERIAL)(fn)


def parallel(fn):
    """Compile ``fn`` as a parallel kernel (``numba.prange`` loops run on all cores)."""
    return numba.njit(**PARALLEL)(fn)


#: Parallel kernels run on one thread below this many inner-loop steps (about
#: 50 µs of ILM work): waking the other threads (a few µs with OpenMP) costs more
#: than it saves there, and on a busy machine a parallel region waits for a core
#: to come free. Above it, two threads beat one even at 100×100 cells (D = 8,
#: L = 10: 0.15 against 0.28 ms for the kernel).
PARALLEL_MIN_WORK = 1 << 18


class threads_for:
    """Context manager: run parallel kernels on one thread when ``work`` is small.

    Examples
    --------
    >>> import numba
    >>> with threads_for(10):
    ...     numba.get_num_threads()
    1
    """

    def __init__(self, work: int):
        self.work = work
        self.saved = None

    def __enter__(self):
        if self.work < PARALLEL_MIN_WORK:
            self.saved = numba.get_num_threads()
            numba.set_num_threads(1)
        return self

    def __exit__(self, *exc):
        if self.saved is not None:
            numba.set_num_threads(self.saved)
        return False
