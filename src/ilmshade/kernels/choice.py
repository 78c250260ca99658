"""The kernel registry: each kernel family's forms and work limit, and the one function that chooses.

Every family of kernels — the rays (the ILM and the horizon products),
Lambert (Horn's gradient and one light), the bytes (intensities to gdaldem's
bytes), a look's scales on overviews (the far scale, the block means, the
darkening's histogram) — comes in up to three forms that compute the same thing
(:data:`FAMILIES`):

- the **reference**: plain numpy, written to be read (the tests' oracle);
- the **twin**: numpy too, the compiled kernel's arithmetic operation for
  operation, so the same numbers bit for bit (:mod:`ilmshade.kernels.twins`),
  with nothing to load or compile;
- the **compiled** kernel (numba): 20–100× faster than the twin once loaded,
  but loading it costs about half a second in every new process (importing
  numba, reading its disk cache) and the first run on a machine compiles it
  for seconds.

:func:`choose` says which form computes a call, from the policy in force:

- ``"auto"`` (the default): the compiled kernel where its module is loaded
  already, or where the call's work is above the family's limit (about the
  work its twin does in the time loading takes); otherwise the twin, while
  the twin's work in this process stays within the limit, a call that repeats
  an earlier one's work (a loop) counting as the next :data:`REPEATS` such
  calls too. So a first small call loads nothing (nor do one job's few
  different calls, as the ``map`` look's four scales of ILM), and a process
  that keeps calling moves to the compiled kernel once its twin time would
  have paid for loading it — in a loop of 400×400 ILMs (D = 8, L = 10), from
  the second call on. Work is counted, not timed: the same calls choose the
  same way on any machine;
- ``"compiled"``: always the compiled kernels (benchmarks of the kernels, the
  tests of the compiled kernels);
- ``"twins"``: the twins wherever one exists;
- ``"reference"``: the plain references — what ``backend="numpy"`` of the
  public functions asks for one call (``backend="numba"`` keeps the policy in
  force).

The twin and the compiled kernel give the same numbers, so the choice is one
of speed only. :func:`using` sets the policy for the calling thread,
:func:`set_policy` for the process. ``using(..., scale=k)`` makes ``"auto"``
decide as if the work were ``k`` times larger, counting nothing: the command
line's warm-up computes on a few cells and decides as the real raster will.
``part_of(k)`` makes a call one of ``k`` like parts of a larger one, decided
as that call would be, each part counting its own work: a streamed tile's
strips of rows choose what the whole tile would.
"""

from __future__ import annotations

import contextlib
import importlib
import sys
import threading
from dataclasses import dataclass

__all__ = ["POLICIES", "BACKENDS", "FAMILIES", "Family", "RAY_STEPS", "LAMBERT_CELLS", "BYTE_VALUES",
           "OVERVIEW_CELLS", "BLOCK_CELLS", "HISTOGRAM_CELLS",
           "REPEATS", "choose", "form", "run", "using", "part_of", "set_policy", "policy", "check_backend",
           "last_choice", "forget"]

#: The policies.
POLICIES = ("auto", "compiled", "twins", "reference")

#: The public functions' ``backend=``: the policy in force (the compiled kernels or their twins), or
#: the plain references for that call.
BACKENDS = ("numba", "numpy")

#: Ray-kernel steps (cells × directions × samples) up to which ``"auto"`` takes the
#: twin: it runs 4–10 ns a step, so 2^26 steps take 0.3–0.6 s, what importing
#: numba and loading the ray kernels from the disk cache take (0.5–0.7 s, measured on
#: the 2-core VM of docs/benchmarks.md). 400×400 cells at D = 8, L = 10 is 12.8 M steps.
RAY_STEPS = 1 << 26

#: Cells up to which ``"auto"`` shades Lambert by the twin (about 0.09 s per million
#: cells, and 100 bytes of temporaries a cell: 2^21 cells take about 0.2 s and 200 MB).
LAMBERT_CELLS = 1 << 21

#: Intensities up to which ``"auto"`` encodes bytes by the twin (about 15 ns a value).
BYTE_VALUES = 1 << 24

#: Cells up to which ``"auto"`` computes a look's far scale from its overview by the twin (about
#: 0.2 µs a cell and 100 bytes of temporaries: 2^20 cells take about 0.2 s).
OVERVIEW_CELLS = 1 << 20

#: Cells up to which ``"auto"`` averages an overview's blocks by the twin (about 5 ns a cell).
BLOCK_CELLS = 1 << 22

#: Cells up to which ``"auto"`` counts a darkening histogram by the twin (about 10 ns a cell).
HISTOGRAM_CELLS = 1 << 22

#: Cells up to which ``"auto"`` adds a look's scales up and combines them with the light by the
#: twins (about 2 ns a cell for each of their ten or so array operations).
DARKENING_CELLS = 1 << 23

#: A call that repeats an earlier twin call's work (the same grid and rays: a loop) is taken to be
#: followed by this many more: the twin serves it only while its work so far and that of the next
#: :data:`REPEATS` such calls stay within the limit (a notebook loop or a baking script moves to
#: the compiled kernel on its second large call, not after a dozen slow ones).
REPEATS = 4


@dataclass(frozen=True)
class Family:
    """One family of kernels: its three forms (``"module:function"`` in this package) and work limit.

    ``reference``, ``twin`` and ``compiled`` compute the same product; the
    twin and the compiled form bit for bit. ``least``: work below which
    ``"auto"`` takes the twin even where the compiled kernel is loaded
    (waking its threads costs more there).
    """

    name: str
    reference: str
    twin: str
    compiled: str
    limit: int
    unit: str
    least: int = 0

    @property
    def module(self) -> str:
        """The compiled form's module (loading it is what ``"auto"`` weighs)."""
        return self.compiled.split(":")[0]


#: The families, by name. The rays' forms take a plan's offsets and weights (the driver,
#: :mod:`.driver`, lays the compiled kernel's inputs out); Lambert's and the bytes' compiled
#: forms are drivers taking what their twins take.
FAMILIES = {family.name: family for family in (
    Family("rays", "reference:rays_reference", "twins:rays", "ilm_numba:ray_rows", RAY_STEPS,
           "ray steps (cells × directions × samples)"),
    Family("lambert", "horn:lambert_reference", "twins:lambert", "horn_numba:lambert", LAMBERT_CELLS,
           "cells"),
    Family("bytes", "twins:intensity_bytes", "twins:intensity_bytes", "bytes_numba:to_bytes", BYTE_VALUES,
           "values", least=1 << 16),
    Family("overview", "twins:far_scale", "twins:far_scale", "overview_numba:far_scale", OVERVIEW_CELLS,
           "cells", least=1 << 14),
    Family("blocks", "twins:block_mean", "twins:block_mean", "overview_numba:block_mean", BLOCK_CELLS,
           "cells", least=1 << 14),
    Family("histogram", "twins:darkening_histogram", "twins:darkening_histogram",
           "overview_numba:darkening_histogram", HISTOGRAM_CELLS, "cells", least=1 << 16),
    Family("darkening", "twins:add_stretched", "twins:add_stretched", "combine_numba:add_stretched",
           DARKENING_CELLS, "cells", least=1 << 16),
    Family("lit", "twins:combine_lit", "twins:combine_lit", "combine_numba:combine_lit", DARKENING_CELLS,
           "cells", least=1 << 16),
)}

_process = {"policy": "auto"}
_thread = threading.local()
_lock = threading.Lock()
#: Per family: (twin work done at scale 1, the works of those calls) in this process.
_ledger: dict[str, tuple[int, frozenset[int]]] = {}
_last: dict[str, str] = {}


def _check(choice: str) -> str:
    if choice not in POLICIES:
        raise ValueError(f"kernel policy must be one of {', '.join(POLICIES)}; got {choice!r}")
    return choice


def check_backend(backend: str) -> str:
    """``backend`` if it is one of :data:`BACKENDS`, else a ValueError naming them."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}; got {backend!r}")
    return backend


def set_policy(choice: str) -> None:
    """The process's policy (threads without one of their own from :func:`using`)."""
    _process["policy"] = _check(choice)


def policy() -> str:
    """The policy in force for the calling thread."""
    return getattr(_thread, "policy", None) or _process["policy"]


@contextlib.contextmanager
def using(choice: str | None = None, *, scale: float = 1.0):
    """Run the block with ``choice`` (None: keep the one in force), ``"auto"`` seeing ``scale``× the work.

    Examples
    --------
    >>> with using("twins"):
    ...     choose("rays", 10 ** 12)
    'twin'
    """
    saved = getattr(_thread, "policy", None), getattr(_thread, "scale", 1.0)
    _thread.policy = _check(choice) if choice is not None else saved[0]
    _thread.scale = scale
    try:
        yield
    finally:
        _thread.policy, _thread.scale = saved


@contextlib.contextmanager
def part_of(parts: float):
    """Run the block as one of ``parts`` like parts of a larger call: ``"auto"`` decides as that call
    would (a twin's work ahead counted ``parts`` times over), each part counting its own work.

    A streamed tile made a strip of rows at a time chooses its kernels as the whole tile would: in a
    worker process that has loaded no kernel yet, a strip's small calls would otherwise each take the
    twin until the twins' work added up.
    """
    saved = getattr(_thread, "parts", 1.0)
    _thread.parts = saved * max(1.0, float(parts))
    try:
        yield
    finally:
        _thread.parts = saved


def loaded(module: str) -> bool:
    """Whether the compiled ``module`` of this package is imported in this process."""
    return f"{__package__}.{module}" in sys.modules


def choose(family: str, work: int, *, backend: str = "numba", twin: bool = True) -> str:
    """Which form of ``family`` computes a call of ``work`` units: ``"reference"``, ``"twin"`` or ``"compiled"``.

    ``backend``: the public functions' keyword (``"numpy"``: the reference for
    this call; ``"numba"``: the policy in force). ``twin``: whether the twin
    computes this call's variant (the horizon products and gdaldem's other
    light modes have none: the compiled kernel runs). Under ``"auto"`` a call
    the twin serves is counted against the family's limit.

    Examples
    --------
    >>> with using("auto"):
    ...     choose("rays", 10 ** 12)
    'compiled'
    >>> choose("rays", 10, backend="numpy")
    'reference'
    """
    spec = FAMILIES[family]
    choice = "reference" if check_backend(backend) == "numpy" else policy()
    if choice == "reference":
        kind = "reference"
    elif not twin or choice == "compiled":
        kind = "compiled"
    elif choice == "twins":
        kind = "twin"
    else:
        kind = _auto(spec, work)
    _last[family] = kind
    return kind


def _auto(spec: Family, work: int) -> str:
    """``"auto"``'s rule (module docstring)."""
    if work < spec.least:
        return "twin"
    if loaded(spec.module):
        return "compiled"
    scale = getattr(_thread, "scale", 1.0)
    whole = int(work * getattr(_thread, "parts", 1.0))  # the call this is a part of (part_of)
    if whole * scale > spec.limit:
        return "compiled"
    if scale != 1.0:  # a forecast (the command line's warm-up): no work done yet
        return "twin"
    with _lock:
        done, works = _ledger.get(spec.name, (0, frozenset()))
        ahead = whole * (1 + REPEATS) if whole in works else whole
        if done + ahead > spec.limit:
            return "compiled"
        _ledger[spec.name] = (done + work, works | {whole})
    return "twin"


def form(family: str, kind: str):
    """The function of ``family``'s form ``kind`` (importing its module: the compiled one imports numba)."""
    spec = FAMILIES[family]
    module, name = getattr(spec, kind).split(":")
    return getattr(importlib.import_module(f"{__package__}.{module}"), name)


def run(family: str, work: int, *args, **kwargs):
    """``family``'s chosen form called with ``args``: for the families whose forms take the same arguments."""
    return form(family, choose(family, work))(*args, **kwargs)


def last_choice(family: str) -> str | None:
    """The form :func:`choose` last gave for ``family`` in this process (benchmarks, tests)."""
    return _last.get(family)


def forget() -> None:
    """Forget the twins' work counted in this process (tests of ``"auto"``'s rule)."""
    with _lock:
        _ledger.clear()
        _last.clear()
