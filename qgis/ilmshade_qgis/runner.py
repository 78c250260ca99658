"""Running the ``ilmshade`` command from QGIS: finding it, its environment, its progress, stopping it.

Plain Python (no ``qgis`` import), so it can be tested without QGIS. The
plugin never imports ilmshade itself: QGIS embeds the system's Python (with
its own numpy and GDAL), and ilmshade runs in its own installation, as a
separate process given an argument list (no shell).
"""

from __future__ import annotations

import json
import os
import queue
import re
import shutil
import signal
import subprocess
import threading
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

#: The Processing setting holding the command's path (Settings → Options → Processing → Providers → ilmshade).
SETTING = "ILMSHADE_EXECUTABLE"
#: Where the setting is shown, for messages.
SETTING_PLACE = "Settings → Options → Processing → Providers → ilmshade → ilmshade executable"
#: The environment variable read when the setting is empty.
ENVIRONMENT_VARIABLE = "ILMSHADE_EXECUTABLE"

#: QGIS's values of these break the command's own Python, GDAL and PROJ (with QGIS's
#: ``PROJ_DATA`` rasterio's PROJ cannot read its database): the command runs without them.
DROPPED_VARIABLES = ("PYTHONHOME", "PYTHONPATH", "GDAL_DATA", "GDAL_DRIVER_PATH", "PROJ_LIB", "PROJ_DATA")

#: Seconds a stopped command is given to remove its temporary output before it is killed.
STOP_GRACE_S = 30.0


#: Seconds the output is still read after the command has exited.
READERS_AFTER_EXIT_S = 5.0


class CommandError(Exception):
    """The command could not be run, or failed: the message is one line for the user."""


def missing_message(detail: str) -> str:
    """The one message for a command that cannot be found or run, naming the setting."""
    return (f"ilmshade executable {detail}. Install ilmshade in its own Python environment and point "
            f"the setting at its 'ilmshade' command: {SETTING_PLACE} (or set the environment variable "
            f"{ENVIRONMENT_VARIABLE}, or put ilmshade on PATH)")


def find_executable(setting: str | None, environ: Mapping[str, str]) -> str:
    """The command to run: the Processing setting, else ``ILMSHADE_EXECUTABLE``, else ``ilmshade`` on PATH.

    A path given (setting or variable) must be an executable file; raises
    :class:`CommandError` with :func:`missing_message` otherwise, or when
    nothing is given and PATH has no ``ilmshade``.
    """
    for given, where in ((setting, "setting"), (environ.get(ENVIRONMENT_VARIABLE), ENVIRONMENT_VARIABLE)):
        given = (given or "").strip()
        if not given:
            continue
        path = os.path.expanduser(given)
        if os.path.isdir(path):
            raise CommandError(missing_message(f"{path!r} (from the {where}) is a folder, not the command"))
        if not os.path.isfile(path):
            found = shutil.which(path, path=environ.get("PATH", os.defpath)) if os.sep not in path else None
            if found:
                return found
            raise CommandError(missing_message(f"{path!r} (from the {where}) does not exist"))
        if not os.access(path, os.X_OK):
            raise CommandError(missing_message(f"{path!r} (from the {where}) is not executable"))
        return path
    found = shutil.which("ilmshade", path=environ.get("PATH", os.defpath))
    if found is None:
        raise CommandError(missing_message("not found: the setting is empty, "
                                           f"{ENVIRONMENT_VARIABLE} is not set and PATH has no ilmshade"))
    return found


def command_environment(environ: Mapping[str, str]) -> dict:
    """``environ`` without :data:`DROPPED_VARIABLES`: the command uses its own Python, GDAL and PROJ."""
    return {name: value for name, value in environ.items() if name not in DROPPED_VARIABLES}


@dataclass
class Progress:
    """One progress report of the command: ``phase``, ``done`` of ``total``."""

    phase: str
    done: int
    total: int

    @property
    def percent(self) -> float:
        return 100.0 * self.done / self.total if self.total > 0 else 0.0


_PROGRESS_LINE = re.compile(r"^Progress: (?P<phase>.+?) (?P<percent>\d+)% \((?P<done>[\d,]+) of (?P<total>[\d,]+)\)$")


def parse_progress(line: str) -> Progress | None:
    """The progress a stderr line reports, or None for any other line.

    Both forms are read: ``--progress json``'s ``{"phase": ..., "done": ...,
    "total": ...}`` and the ``Progress: ILM 40% (160 of 400)`` lines written
    where stderr is not a terminal.
    """
    text = line.strip()
    if text.startswith("{"):
        try:
            value = json.loads(text)
        except ValueError:
            return None
        if (isinstance(value, dict) and isinstance(value.get("phase"), str)
                and isinstance(value.get("done"), int) and isinstance(value.get("total"), int)):
            return Progress(value["phase"], value["done"], value["total"])
        return None
    match = _PROGRESS_LINE.match(text)
    if match is None:
        return None
    return Progress(match["phase"], int(match["done"].replace(",", "")), int(match["total"].replace(",", "")))


@dataclass
class Outcome:
    """What a finished run left: exit status, stdout and the stderr lines that were not progress."""

    returncode: int
    stdout: str
    messages: list[str] = field(default_factory=list)
    cancelled: bool = False

    def error_line(self) -> str | None:
        """The command's ``Error: ...`` line (without ``Error:``), if it wrote one."""
        for line in self.messages:
            if line.startswith("Error:"):
                return line[len("Error:"):].strip()
        return None


def failure_message(executable: str, outcome: Outcome) -> str:
    """The one line a failed run is reported with: the command's own error, else why it did not run."""
    error = outcome.error_line()
    if error is not None:
        return error
    last = next((line for line in reversed(outcome.messages) if line.strip()), "no message")
    return missing_message(f"{executable!r} did not run (exit status {outcome.returncode}: {last.strip()})")


def run_command(arguments: list[str], *, environ: Mapping[str, str],
                on_progress: Callable[[Progress], None] = lambda progress: None,
                on_message: Callable[[str], None] = lambda line: None,
                is_cancelled: Callable[[], bool] = lambda: False,
                poll_s: float = 0.1, grace_s: float = STOP_GRACE_S) -> Outcome:
    """Run ``arguments`` (the executable first) and wait, reporting its stderr as it comes.

    Progress lines go to ``on_progress``; other stderr lines to
    ``on_message`` (and into the outcome); both are called in this thread. While it runs ``is_cancelled`` is
    asked every ``poll_s`` seconds: once true the command gets SIGTERM, on
    which it removes its temporary output and exits; it is killed if it has
    not within ``grace_s``. Raises :class:`CommandError` if it cannot start.
    """
    try:
        process = subprocess.Popen(arguments, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, env=dict(environ), text=True,
                                   encoding="utf-8", errors="replace")
    except OSError as err:
        raise CommandError(missing_message(f"{arguments[0]!r} cannot be run ({err.strerror or err})")) from None
    messages: list[str] = []
    stdout: list[str] = []
    lines: queue.Queue = queue.Queue()

    def read_stderr() -> None:
        for line in process.stderr:  # type: ignore[union-attr]
            lines.put(line.rstrip("\r\n"))

    def read_stdout() -> None:
        stdout.extend(process.stdout)  # type: ignore[arg-type]

    def report() -> None:
        # In the caller's thread (QGIS's feedback is the algorithm's, not the readers').
        while True:
            try:
                line = lines.get_nowait()
            except queue.Empty:
                return
            progress = parse_progress(line)
            if progress is not None:
                on_progress(progress)
            elif line:
                messages.append(line)
                on_message(line)

    readers = [threading.Thread(target=read_stderr, daemon=True), threading.Thread(target=read_stdout, daemon=True)]
    for reader in readers:
        reader.start()
    cancelled = False
    while True:
        try:
            process.wait(timeout=poll_s)
            break
        except subprocess.TimeoutExpired:
            pass
        report()
        if not cancelled and is_cancelled():
            cancelled = True
            stop(process, grace_s)
            break
    for reader in readers:  # a process the command started may hold the pipes open: not waited for
        reader.join(timeout=READERS_AFTER_EXIT_S)
    report()
    for pipe in (process.stdout, process.stderr):
        if pipe is not None:
            pipe.close()
    return Outcome(process.returncode, "".join(stdout), messages, cancelled)


def stop(process: subprocess.Popen, grace_s: float = STOP_GRACE_S) -> None:
    """SIGTERM (the command's clean stop: temporary output removed), then a kill after ``grace_s``."""
    if process.poll() is not None:
        return
    try:
        process.send_signal(getattr(signal, "SIGTERM", signal.SIGINT))
    except OSError:
        return
    try:
        process.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def progress_arguments() -> list[str]:
    """The options asking the command for its progress as lines this module reads (:func:`parse_progress`).

    ``--progress json``: one ``{"phase", "done", "total"}`` object a line on
    stderr for every long phase, in memory and streamed.
    """
    return ["--progress", "json"]


def creation_option_arguments(text: str) -> list[str]:
    """``--co NAME=VALUE`` for each option in ``text``, separated by spaces or new lines.

    Values hold no spaces in GDAL's creation options, so ``COMPRESS=LZW
    PREDICTOR=2`` (or one per line) is two options.
    """
    arguments: list[str] = []
    for item in text.split():
        arguments += ["--co", item]
    return arguments


def joined(arguments: Iterable[str]) -> str:
    """The command as a user would type it, for the log."""
    import shlex

    return " ".join(shlex.quote(str(argument)) for argument in arguments)
