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

import sys

import numba
import numba.np.arraymath  # noqa: F401  (numba's BLAS check, now: see below)
from numba.core import event as _event

# The ``ilmshade`` script hides scipy from numba's BLAS check (``ilmshade.cli.hide_scipy_from_numba``):
# numba has checked now, so scipy imports as usual from here on.
if sys.modules.get("scipy", 0) is None:
    del sys.modules["scipy"]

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
#: 3 ms of ILM work on one core). A parallel region ends when its slowest thread
#: does, and on a shared machine the second thread waits for a busy core to come
#: free: on the 2-core VM of docs/benchmarks.md, with the other core busy, 400×400
#: cells at D = 8, L = 10 (12.8 M steps) took 1.1 ms on one thread and 10.7 ms on
#: two (the paired kernel; the angle rule's 2.4 against 9.5 ms), while at
#: 1000×1000 (80 M steps) two threads still won (24 against 30 ms). On an idle
#: machine two threads halve the time; below this size that is at most 1.5 ms.
PARALLEL_MIN_WORK = 1 << 24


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
