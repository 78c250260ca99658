"""Exceptions that ilmshade raises for bad input.

Every error a user can cause is a :class:`ValueError` (or :class:`TypeError`)
whose message names what is wrong and how to fix it; the command line prints
that message as one line and exits non-zero.
"""

from __future__ import annotations

import contextlib
import contextvars
import threading
from collections.abc import Iterator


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


#: True while a command runs: messages then name its options (``--overwrite``), else Python's
#: keyword arguments (``overwrite=True``).
_COMMAND_LINE: contextvars.ContextVar[bool] = contextvars.ContextVar("ilmshade_command_line", default=False)


def argument(python: str, option: str) -> str:
    """How a message names a parameter: ``option`` inside :func:`command_line`, else ``python``.

    Examples
    --------
    >>> argument("overwrite=True", "--overwrite")
    'overwrite=True'
    >>> with command_line():
    ...     argument("overwrite=True", "--overwrite")
    '--overwrite'
    """
    return option if _COMMAND_LINE.get() else python


@contextlib.contextmanager
def command_line() -> Iterator[None]:
    """Inside the block, messages name the command line's options (:func:`argument`)."""
    token = _COMMAND_LINE.set(True)
    try:
        yield
    finally:
        _COMMAND_LINE.reset(token)

