"""What a clean failure is, checked the same way by every fault-injection test.

A command that fails must: exit non-zero, print exactly one line on stderr
starting with ``Error:`` (warnings and notes are allowed before it only where a
test says so), write no file and leave no temporary file, and leave an existing
output byte-identical. :func:`snapshot` records a folder before the run and
:func:`assert_clean_failure` checks all of that after it.

:func:`run_cli` runs ``ilmshade`` as a real process (the installed script), so
signals, resource limits and environment variables act as they do for a user.
"""

from __future__ import annotations

import hashlib
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

#: Temporary files ilmshade writes beside an output (see ilmshade.io.atomic).
TEMP_MARKERS = (".tmp",)


def snapshot(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (relative name → sha256 of its bytes)."""
    folder = Path(folder)
    out = {}
    for path in sorted(folder.rglob("*")):
        if path.is_file() or path.is_symlink():
            try:
                digest = hashlib.sha256(path.read_bytes()).hexdigest()
            except OSError:
                digest = "<unreadable>"
            out[str(path.relative_to(folder))] = digest
    return out


#: Lines a run may write to stderr besides its error: progress in a log or as JSON (--progress
#: json), and the first run's note.
INFORMATIONAL = ("Progress: ", '{"phase": ', "Note: compiling the kernels")


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.strip() and not line.startswith(INFORMATIONAL)]


def assert_one_error_line(returncode: int, stderr: str, *, allow_warnings: bool = False) -> str:
    """Non-zero exit and exactly one ``Error:`` line on stderr (no traceback); returns it."""
    assert returncode != 0, f"exit status 0 for a failing run; stderr:\n{stderr}"
    lines = error_lines(stderr)
    if allow_warnings:
        lines = [line for line in lines if not line.startswith(("Warning:", "Note:"))]
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{stderr}"
    assert lines[0].startswith("Error: "), f"stderr line does not start with 'Error: ': {lines[0]!r}"
    assert "Traceback" not in stderr
    return lines[0]


def assert_clean_failure(returncode: int, stderr: str, folder: Path, before: dict[str, str], *,
                         allow_warnings: bool = False) -> str:
    """A failed run: one error line, and ``folder`` exactly as :func:`snapshot` saw it before."""
    line = assert_one_error_line(returncode, stderr, allow_warnings=allow_warnings)
    after = snapshot(folder)
    added = sorted(set(after) - set(before))
    removed = sorted(set(before) - set(after))
    changed = sorted(name for name in set(before) & set(after) if before[name] != after[name])
    assert not added, f"files left behind: {added}"
    assert not removed, f"files lost: {removed}"
    assert not changed, f"files changed: {changed}"
    return line


def temp_files(folder: Path) -> list[str]:
    """Names under ``folder`` that look like ilmshade's temporary files."""
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*")
                  if p.name.startswith(".") and any(m in p.name for m in TEMP_MARKERS))


def _limits(fsize: int | None):
    def apply():
        if fsize is not None:
            # Writes past the limit fail with EFBIG instead of killing the process (SIGXFSZ).
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    return apply


def cli_command(*args) -> list[str]:
    """The installed ``ilmshade`` script beside this Python, else ``python -m ilmshade``."""
    script = Path(sys.executable).parent / "ilmshade"
    head = [str(script)] if script.exists() else [sys.executable, "-m", "ilmshade"]
    return [*head, *map(str, args)]


#: The environment of every run here: these tests compare stderr line for line, and a run slowed by
#: a fault (or a busy machine) would otherwise add ``Progress:`` lines after 5 s, and a run that is the
#: first to compile a kernel the compiling note (both held back by this variable; docs/cli.md).
RUN_ENV = {"ILMSHADE_PROGRESS_AFTER_S": "3600"}


#: Run the command line with ``os.listdir``/``os.scandir`` of one folder refused, as a folder of mode
#: 333 (writable, not listable) refuses them to every user but root, who is not refused by the mode.
_UNLISTABLE = """
import os, sys
blocked = os.path.realpath(os.environ["FAULTKIT_UNLISTABLE"])
listdir, scandir = os.listdir, os.scandir
def check(path):
    if not isinstance(path, int) and os.path.realpath(os.fspath(path)) == blocked:
        raise PermissionError(13, "Permission denied", os.fspath(path))
def refusing_listdir(path="."):
    check(path)
    return listdir(path)
def refusing_scandir(path="."):
    check(path)
    return scandir(path)
os.listdir, os.scandir = refusing_listdir, refusing_scandir
from ilmshade.cli import main
sys.argv[0] = "ilmshade"
main(prog_name="ilmshade")
"""


def run_cli(*args, cwd=None, env=None, fsize: int | None = None, timeout: float = 240,
            stdin=subprocess.DEVNULL, unlistable: Path | None = None) -> subprocess.CompletedProcess:
    """Run ``ilmshade ARGS`` as a process; ``fsize`` caps the size of any file it writes (bytes).

    ``unlistable``: a folder made writable but not listable (mode 333) for the run; where the
    tests run as root, whom the mode does not stop, the run's own listing of it is refused.
    """
    full_env = {**os.environ, **RUN_ENV}
    if env:
        full_env.update(env)
    command = cli_command(*args)
    if unlistable is not None:
        full_env["FAULTKIT_UNLISTABLE"] = str(unlistable)
        command = [sys.executable, "-c", _UNLISTABLE, *map(str, args)]
        os.chmod(unlistable, 0o333)
    try:
        return subprocess.run(command, cwd=cwd, env=full_env, capture_output=True, text=True,
                              timeout=timeout, preexec_fn=_limits(fsize), stdin=stdin)
    finally:
        if unlistable is not None:
            os.chmod(unlistable, 0o755)


def start_cli(*args, cwd=None, env=None) -> subprocess.Popen:
    """Start ``ilmshade ARGS`` as a process (to signal it), its own process group leader."""
    full_env = {**os.environ, **RUN_ENV}
    if env:
        full_env.update(env)
    return subprocess.Popen(cli_command(*args), cwd=cwd, env=full_env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL,
                            start_new_session=True)


def wait_until(condition, timeout: float = 30.0, interval: float = 0.001) -> bool:
    """Poll ``condition()`` until it is true (returns True) or ``timeout`` seconds pass (False)."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(interval)
    return bool(condition())


def catches_signal(pid: int, signum: int) -> bool:
    """Whether process ``pid`` has a handler installed for ``signum`` (Linux /proc SigCgt)."""
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("SigCgt:"):
                    return bool(int(line.split()[1], 16) >> (signum - 1) & 1)
    except (OSError, ValueError):
        pass
    return False


def group_alive(pgid: int) -> bool:
    """Whether any process of process group ``pgid`` (a :func:`start_cli` process and its children) runs."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def rough_dem(path: Path, size: int, seed: int) -> Path:
    """A ``size`` × ``size`` rough projected DEM (float32 GeoTIFF, 10 m cells) at ``path``.

    Rough on purpose: its shaded outputs compress badly, so their size grows with the raster
    (what a file-size limit needs) and shading it takes measurable time (what a signal needs).
    """
    import numpy as np
    import rasterio
    from rasterio.transform import from_origin

    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size]
    z = (40 * np.sin(x / 17.0) * np.cos(y / 23.0) + rng.normal(0, 4, (size, size))).astype(np.float32)
    with rasterio.open(path, "w", driver="GTiff", width=size, height=size, count=1, dtype="float32",
                       transform=from_origin(500000, 4000000, 10, 10), crs="EPSG:32633") as dst:
        dst.write(z, 1)
    return path
