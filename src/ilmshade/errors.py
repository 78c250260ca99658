"""Exceptions that ilmshade raises for bad input.

Every error a user can cause is a :class:`ValueError` (or :class:`TypeError`)
whose message names what is wrong and how to fix it; the command line prints
that message as one line and exits non-zero.
"""

from __future__ import annotations

import threading


class IlmshadeError(ValueError):
    """Base class of the errors ilmshade raises for bad input or bad files."""


class RasterReadError(IlmshadeError):
    """A file is missing, unreadable, not a raster, or not a usable heightmap."""


class RasterTooLargeError(IlmshadeError):
    """A raster would not fit in memory (or its header claims absurd dimensions)."""


class OutputError(IlmshadeError):
    """An output path cannot be written (missing folder, existing file, bad format)."""


#: Set when the process has been asked to stop (the command line's SIGTERM handler sets it).
#: An output not yet renamed into place is then dropped (:mod:`ilmshade.io.atomic`), also
#: where the signal's exception never arrived: Python ignores an exception raised in a
#: finaliser or weakref callback, which is where an asynchronous signal may happen to land.
STOP_REQUESTED = threading.Event()


class StopRequested(KeyboardInterrupt):
    """The process was asked to stop before an output was published (see :data:`STOP_REQUESTED`)."""


def check_not_stopped() -> None:
    """Raise :class:`StopRequested` if :data:`STOP_REQUESTED` is set."""
    if STOP_REQUESTED.is_set():
        raise StopRequested
