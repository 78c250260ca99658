"""Progress of long work, by phase: who reports it and who shows it meet here.

The work (reading, the contrast's histogram pass, the ILM, writing, verifying,
overviews, the tiles of a streamed raster) asks :func:`phase` for the
``callback(done, total)`` of a named phase and calls it as it goes, the last
time with ``done == total``. Whoever runs the work and wants to show its
progress (the command line: a bar, ``Progress:`` lines or JSON) installs a
:class:`Reporter` with :func:`reporting_to`; where none is installed,
:func:`phase` gives None and the work reports nothing.

The reporter is held in a :class:`contextvars.ContextVar`: it applies to the
calling thread (and to tasks started from it), so threads running other work
at the same time are not reported as this run's.

Examples
--------
>>> class Printed:
...     def phase(self, name):
...         return lambda done, total: print(name, done, total)
>>> phase("writing") is None
True
>>> with reporting_to(Printed()):
...     tick = phase("writing")
...     tick(1, 1)
writing 1 1
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Callable, Iterator
from typing import Protocol

__all__ = ["Callback", "Reporter", "phase", "reporter", "reporting_to"]

#: ``callback(done, total)``: ``done`` of ``total`` steps of a phase are finished.
Callback = Callable[[int, int], None]


class Reporter(Protocol):
    """Shows the progress of the phases of one run."""

    def phase(self, name: str) -> Callback | None:
        """The callback of phase ``name``, starting now (None: not shown)."""


_reporter: contextvars.ContextVar[Reporter | None] = contextvars.ContextVar("ilmshade_progress", default=None)


@contextlib.contextmanager
def reporting_to(reporter: Reporter | None) -> Iterator[None]:
    """Report the phases of the work done in the block to ``reporter`` (None: to nobody)."""
    token = _reporter.set(reporter)
    try:
        yield
    finally:
        _reporter.reset(token)


def phase(name: str) -> Callback | None:
    """The callback of phase ``name`` of the reporter in force, or None where there is none."""
    reporter = _reporter.get()
    return None if reporter is None else reporter.phase(name)


def reporter() -> Reporter | None:
    """The reporter in force (:func:`reporting_to`), or None."""
    return _reporter.get()
