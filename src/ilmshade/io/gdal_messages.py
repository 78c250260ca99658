"""GDAL's settings for every read and write, and what it says while it writes: errors, printing, ignored options.

GDAL goes on after many write errors (a tile it could not compress, a full
disk libtiff reports only by printing), so the writers of
:mod:`.geotiff` and :mod:`.formats` collect what is said meanwhile
(:func:`collecting_messages`) and fail the write on any error
(:func:`written_errors`); a creation option GDAL only warns about is refused
(:func:`refusing_bad_options`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import sys
import tempfile
import threading

from rasterio._err import CPLE_BaseError  # what rasterio raises for some GDAL errors (not a RasterioError)
from rasterio.errors import RasterioError

from ..errors import OutputError, argument

#: GDAL configuration for every read and write: decompress and compress tiles on all cores.
GDAL_ENV = {"GDAL_NUM_THREADS": "ALL_CPUS"}

#: Everything rasterio raises for a GDAL failure.
GDAL_ERRORS = (RasterioError, CPLE_BaseError)


def one_line(err: Exception) -> str:
    """An error's text on one line, at most 200 characters."""
    text = " ".join(str(err).split())
    return text if len(text) <= 200 else text[:197] + "..."


#: What GDAL's libraries printed to file descriptor 2, and the errors GDAL reported, during
#: writes not yet verified.
_PRINTED: list[str] = []


class _ReportedErrors(logging.Handler):
    """Collects the errors GDAL reports (through rasterio's handler, in this thread) meanwhile.

    rasterio logs every error GDAL signals in a thread where it handles them;
    a write that GDAL goes on with after an error (a tile it could not
    compress) raises nothing, so the log is where the error is seen.
    """

    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.thread = threading.get_ident()

    def emit(self, record) -> None:
        text = record.getMessage()
        if threading.get_ident() == self.thread and text.startswith("GDAL signalled an error"):
            match = re.search(r"msg=(['\"])(.*)\1\s*$", text)
            _PRINTED.append(f"ERROR: {match[2] if match else text}")


@contextlib.contextmanager
def collecting_messages():
    """Collect what GDAL reports meanwhile: errors, and what its libraries print to file descriptor 2.

    libtiff reports a failed write ("_tiffWriteProc: File too large.") with
    its own handler, which prints to the process's stderr, not through GDAL or
    Python; GDAL's worker threads (``NUM_THREADS``) print their errors there
    too (``ERROR 1: …``), and errors in this thread reach rasterio's log. The
    text is kept for :func:`~ilmshade.io.geotiff.verify`, which fails the write on any error (and
    shows the rest if the file turns out complete). Main thread only;
    elsewhere nothing is collected.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    from .atomic import signals_held

    saved = sink = None
    logger = logging.getLogger("rasterio._env")
    errors = _ReportedErrors()
    level = logger.level
    try:
        with signals_held():  # Ctrl-C / SIGTERM never leave file descriptor 2 redirected
            with contextlib.suppress(OSError, ValueError, AttributeError):
                sys.stderr.flush()
                sink = tempfile.TemporaryFile()
                saved = os.dup(2)
                os.dup2(sink.fileno(), 2)
            logger.addHandler(errors)
            if logger.getEffectiveLevel() > logging.INFO:  # rasterio logs GDAL's errors at INFO
                logger.setLevel(logging.INFO)
        yield
    finally:
        with signals_held():
            logger.removeHandler(errors)
            logger.setLevel(level)
            if saved is not None:
                os.dup2(saved, 2)
                os.close(saved)
            if sink is not None:
                with contextlib.suppress(OSError, ValueError):
                    sink.seek(0)
                    text = sink.read().decode("utf-8", "replace").strip()
                    if text:
                        _PRINTED.append(text)
                sink.close()


def drain_messages() -> list[str]:
    """The lines collected since the last call (and forget them)."""
    lines = [line.strip().rstrip(".") for text in _PRINTED for line in text.splitlines() if line.strip()]
    _PRINTED.clear()
    return list(dict.fromkeys(lines))


def is_error(line: str) -> bool:
    return line.startswith("ERROR")


def first_error(lines: list[str]) -> str:
    """The first error of ``lines`` without GDAL's ``ERROR n:`` prefix, else the first line, else ''."""
    errors = [line for line in lines if is_error(line)]
    first = (errors or lines or [""])[0]
    return re.sub(r"^ERROR(?: \d+)?:\s*", "", first)


def printed_detail() -> str:
    """The first error GDAL reported (else the first line printed) since the last call; forgets them all."""
    return first_error(drain_messages())


def written_errors(name: str, lines: list[str] | None = None) -> None:
    """Raise :class:`OutputError` if GDAL reported an error during the writes since the last check.

    GDAL goes on after many errors (a tile it could not compress is left
    empty, a band it cannot encode is left out), and the file it closes reads
    back without one: any error during a write fails it. What was printed
    without an error is shown, once.
    """
    lines = drain_messages() if lines is None else lines
    if any(is_error(line) for line in lines):
        raise OutputError(f"cannot write {name}: GDAL reported an error while writing it ({first_error(lines)}); "
                          "nothing was written and any existing file is untouched")
    if lines:
        print("\n".join(lines), file=sys.stderr)


class _CreationComplaints(logging.Handler):
    """Collects what GDAL says, while a dataset is created, about options it does not accept.

    GDAL only warns about a creation option it does not know (``FOO=1``) or a
    value it does not take (``COMPRESS=NOPE``) and then writes the file without
    it; rasterio passes those warnings to the ``rasterio._env`` logger.
    """

    _CODES = ("CPLE_NotSupported", "CPLE_IllegalArg")

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record) -> None:
        text = record.getMessage()
        if any(code in text for code in self._CODES):
            for code in self._CODES:
                text = text.replace(f"{code} in ", "")
            self.messages.append(" ".join(text.split()).rstrip("."))


@contextlib.contextmanager
def refusing_bad_options(name: str, driver: str = "GeoTIFF"):
    """Raise :class:`OutputError` if GDAL warns, meanwhile, about a creation option it ignores."""
    logger = logging.getLogger("rasterio._env")
    handler = _CreationComplaints()
    logger.addHandler(handler)
    try:
        yield
    finally:
        logger.removeHandler(handler)
    if handler.messages:
        raise OutputError(f"{name}: GDAL's {driver} driver does not accept the creation options "
                          f"({'; '.join(dict.fromkeys(handler.messages))}); "
                          f"check {argument('creation_options', '--co')}")
