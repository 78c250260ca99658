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


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.strip()]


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


def run_cli(*args, cwd=None, env=None, fsize: int | None = None, timeout: float = 240,
            stdin=subprocess.DEVNULL) -> subprocess.CompletedProcess:
    """Run ``ilmshade ARGS`` as a process; ``fsize`` caps the size of any file it writes (bytes)."""
    full_env = dict(os.environ)
    if env:
        full_env.update(env)
    return subprocess.run(cli_command(*args), cwd=cwd, env=full_env, capture_output=True, text=True,
                          timeout=timeout, preexec_fn=_limits(fsize), stdin=stdin)


def start_cli(*args, cwd=None, env=None) -> subprocess.Popen:
    """Start ``ilmshade ARGS`` as a process (to signal it), its own process group leader."""
    full_env = dict(os.environ)
    if env:
        full_env.update(env)
    return subprocess.Popen(cli_command(*args), cwd=cwd, env=full_env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL,
                            start_new_session=True)
