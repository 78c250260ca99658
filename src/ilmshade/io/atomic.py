"""Atomic output: a file appears complete under its final name, or not at all.

Writers write to a temporary file in the destination folder (so the final
rename stays on one file system) whose name ends with the real suffix, so GDAL
and Pillow recognise the format: ``shaded.tif`` is written as
``.shaded.k2j4x9qa.tmp.tif``. On success the temporary file is renamed onto the
final name; on any exception, ``KeyboardInterrupt`` included, it is removed and
the destination is left as it was.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from pathlib import Path
from typing import Iterator

from ..errors import OutputError

#: Side files GDAL may write next to a dataset; they travel with it.
SIDECAR_SUFFIXES = (".aux.xml", ".msk", ".ovr")


def _umask() -> int:
    """The process umask, read without changing it where possible."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # pragma: no cover - non-Linux fallback
    os.umask(mask)  # pragma: no cover
    return mask  # pragma: no cover


def _remove(path: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)


def _exists_error(path: Path) -> OutputError:
    return OutputError(f"{path} exists; pass --overwrite to replace it")


def _publish(tmp: Path, path: Path, overwrite: bool) -> None:
    """Move ``tmp`` onto ``path``; without ``overwrite``, never replace a file."""
    if overwrite:
        os.replace(tmp, path)
        return
    try:
        # A hard link fails if the destination exists: no window in which
        # another process's new file could be replaced.
        os.link(tmp, path)
    except FileExistsError:
        raise _exists_error(path) from None
    except OSError as err:
        if err.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV,
                             errno.EMLINK, errno.ENOSYS):
            raise
        if os.path.lexists(path):  # file systems without hard links
            raise _exists_error(path) from None
        os.replace(tmp, path)
        return
    _remove(tmp)


@contextlib.contextmanager
def atomic_output(path, *, overwrite: bool = False, fsync: bool = True) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    Parameters
    ----------
    path : str or os.PathLike
        The final output file. Its folder must exist.
    overwrite : bool
        Replace ``path`` if it exists. Without it an existing file is never
        touched: :class:`~ilmshade.errors.OutputError` is raised before any
        work, and again (leaving the file alone) if one appeared meanwhile.
    fsync : bool
        Flush the written file to disk before the rename.

    Yields
    ------
    pathlib.Path
        An empty temporary file in the destination folder, named
        ``.STEM.XXXXXXXX.tmp.SUFFIX``. Write the output there (replacing it
        is fine). GDAL side files written beside it (``.aux.xml``, ``.msk``,
        ``.ovr``) are moved along with it.

    Raises
    ------
    OutputError
        If ``path`` exists and ``overwrite`` is false, or the folder is missing.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     with atomic_output(pathlib.Path(d) / "out.txt") as tmp:
    ...         _ = tmp.write_text("done")
    ...     sorted(p.name for p in pathlib.Path(d).iterdir())
    ['out.txt']
    """
    path = Path(path)
    if not overwrite and os.path.lexists(path):
        raise _exists_error(path)
    folder = path.parent
    if not folder.is_dir():
        raise OutputError(f"output folder {folder} does not exist; create it first")
    mode = None
    if overwrite:
        with contextlib.suppress(OSError):
            mode = stat.S_IMODE(os.stat(path).st_mode)
    if mode is None:
        mode = 0o666 & ~_umask()
    try:
        fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=folder)
    except OSError as err:
        raise OutputError(f"cannot write in output folder {folder} ({err.strerror})") from None
    os.close(fd)
    tmp = Path(name)
    sidecars = [(Path(name + s), Path(str(path) + s)) for s in SIDECAR_SUFFIXES]
    try:
        yield tmp
        os.chmod(tmp, mode)
        if fsync:
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
        _publish(tmp, path, overwrite)
        for side_tmp, side_final in sidecars:
            if side_tmp.exists():
                os.replace(side_tmp, side_final)
    except BaseException:
        _remove(tmp)
        for side_tmp, _ in sidecars:
            _remove(side_tmp)
        raise
