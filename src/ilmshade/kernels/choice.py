"""Which kernels run: the compiled ones, or their numpy twins where the work is small.

The compiled kernels (numba) are 20–100× faster than their numpy twins
(:mod:`ilmshade.kernels.twins`) once loaded, but loading them costs about
half a second in every new process (importing numba, reading its disk cache),
and the first run on a machine compiles them for many seconds. The twins give
the same numbers bit for bit, so the choice is one of speed only:

- ``"auto"`` (the default): the twins while a job's work is below the
  kernel's limit (:data:`RAY_STEPS`, :data:`LAMBERT_CELLS`,
  :data:`BYTE_VALUES`: about the work the twins do in the time loading takes)
  and the compiled kernel's module is not loaded yet; the compiled kernels
  otherwise (once loaded, they are the faster for any size);
- ``"compiled"``: always the compiled kernels (benchmarks of the kernels,
  the tests of the compiled kernels, the command line's background warm-up);
- ``"twins"``: the twins wherever one exists.

:func:`using` sets the choice for the calling thread, :func:`set_policy` for
the process. ``using(..., scale=k)`` makes ``"auto"`` decide as if the work
were ``k`` times larger: the command line's warm-up computes on a few cells
and decides as the real raster will.
"""

from __future__ import annotations

import contextlib
import sys
import threading

__all__ = ["POLICIES", "RAY_STEPS", "LAMBERT_CELLS", "BYTE_VALUES", "using", "set_policy", "policy",
           "compiled_pays"]

#: The choices.
POLICIES = ("auto", "compiled", "twins")

#: Ray-kernel steps (cells × directions × samples) up to which ``"auto"`` takes the
#: twin: it runs about 10 ns a step, so 2^26 steps take about 0.6 s, what importing
#: numba and loading the ray kernels from the disk cache take (0.6–0.7 s, measured on
#: the 2-core VM of docs/benchmarks.md). 400×400 cells at D = 8, L = 10 is 12.8 M steps.
RAY_STEPS = 1 << 26

#: Cells up to which ``"auto"`` shades Lambert by the twin (about 0.09 s per million
#: cells, and 100 bytes of temporaries a cell: 2^21 cells take about 0.2 s and 200 MB).
LAMBERT_CELLS = 1 << 21

#: Intensities up to which ``"auto"`` encodes bytes by the twin (about 15 ns a value).
BYTE_VALUES = 1 << 24

_process = {"policy": "auto"}
_thread = threading.local()


def _check(choice: str) -> str:
    if choice not in POLICIES:
        raise ValueError(f"kernel policy must be one of {', '.join(POLICIES)}; got {choice!r}")
    return choice


def set_policy(choice: str) -> None:
    """The process's choice (threads without one of their own from :func:`using`)."""
    _process["policy"] = _check(choice)


def policy() -> str:
    """The choice in force for the calling thread."""
    return getattr(_thread, "policy", None) or _process["policy"]


@contextlib.contextmanager
def using(choice: str | None = None, *, scale: float = 1.0):
    """Run the block with ``choice`` (None: keep the one in force), ``"auto"`` seeing ``scale``× the work.

    Examples
    --------
    >>> with using("twins"):
    ...     compiled_pays(10 ** 12, RAY_STEPS, "ilm_numba")
    False
    """
    saved = getattr(_thread, "policy", None), getattr(_thread, "scale", 1.0)
    _thread.policy = _check(choice) if choice is not None else saved[0]
    _thread.scale = scale
    try:
        yield
    finally:
        _thread.policy, _thread.scale = saved


def compiled_pays(work: int, limit: int, module: str) -> bool:
    """Whether a kernel with a twin runs compiled: ``work`` against its ``limit``, ``module`` its compiled module.

    Examples
    --------
    >>> with using("auto"):
    ...     compiled_pays(1000, RAY_STEPS, "a_module_never_loaded")
    False
    >>> with using("compiled"):
    ...     compiled_pays(1000, RAY_STEPS, "a_module_never_loaded")
    True
    """
    choice = policy()
    if choice != "auto":
        return choice == "compiled"
    if f"{__package__}.{module}" in sys.modules:
        return True
    return work * getattr(_thread, "scale", 1.0) > limit
