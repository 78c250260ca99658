"""Atomic output: a file appears complete under its final name, or not at all.

Writers write to a temporary file in the destination folder (so the final
rename stays on one file system) whose name ends with the real suffix, so GDAL
and Pillow recognise the format, and names the process that owns it:
``shaded.tif`` is written as ``.shaded.ilmshade-4242-3f9a1c-k2j4x9qa.tmp.tif``
(PID 4242 on the host whose name hashes to ``3f9a1c``). On success the
temporary file is checked (``verify``), flushed and renamed onto the final
name, and any GDAL side file of an older file of that name (``.aux.xml``,
``.msk``, ``.ovr``) is replaced or removed with it; on any exception,
``KeyboardInterrupt`` included, it is removed and the destination is left as
it was. A process killed outright (SIGKILL, power loss) cannot clean up: the
next :func:`atomic_output` into that folder removes temporary files whose
owning process, on this host, is gone (:func:`remove_stale_temporaries`).

An output that is a set of files (a GDAL driver's header and data file, a
``.gltf`` and its ``.bin``, an image and its world file) is written with
``together=True`` into a private temporary folder in the destination folder,
``.shaded.ilmshade-4242-3f9a1c-k2j4x9qa.tmp.d/``, under its final name: a
header that names its data file (ERS, PDS4, ILWIS) names the final one, and
the set is found by listing a folder this process owns, even where the
destination folder itself cannot be listed. On success every file of the set
is renamed into place and the folder removed.

Several outputs that belong together (``compare``, ``demo``) are written in an
:func:`output_group`: each is finished in its temporary file, and all are
renamed at the end, only if every one succeeded.
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import hashlib
import os
import re
import shutil
import signal
import socket
import stat
import tempfile
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

from ..errors import OutputError, argument, check_not_stopped

#: Side files GDAL may write next to a dataset; they travel with it.
SIDECAR_SUFFIXES = (".aux.xml", ".msk", ".ovr")

#: Errors of a full disk or quota, reported as "cannot write OUT (...)".
_DISK_FULL = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)


def _host_tag() -> str:
    """Six hex digits naming this host, so a PID is only ever judged on the host that owns it."""
    return hashlib.blake2s(socket.gethostname().encode("utf-8", "replace"), digest_size=3).hexdigest()


#: ``.STEM.ilmshade-PID-HOST-XXXXXXXX.tmp[.tiles][.SUFFIX][.SIDECAR]``: every temporary name
#: :func:`atomic_output` (and the streamed COG's intermediate ``.tiles`` file) uses.
TEMP_PATTERN = re.compile(r"\.(?:.*)\.ilmshade-(?P<pid>[1-9][0-9]{0,9})-(?P<host>[0-9a-f]{6})-"
                          r"[a-z0-9_]{8}\.tmp(?:\.tiles)?(?:\.[^./]+)?"
                          r"(?:\.aux\.xml|\.msk|\.ovr)?")


def temp_prefix(path) -> str:
    """The start of this process's temporary names for ``path`` (see :data:`TEMP_PATTERN`).

    GDAL takes names as UTF-8: a stem that is not (bytes of another encoding,
    which Python keeps as surrogates) has them as ``_`` in the temporary name,
    and the rename gives the output its own name.
    """
    stem = Path(path).stem.encode("utf-8", "surrogateescape").decode("utf-8", "replace").replace("\ufffd", "_")
    return f".{stem}.ilmshade-{os.getpid()}-{_host_tag()}-"


def _process_gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except (PermissionError, OverflowError, OSError):
        return False  # alive (another user's) or not ours to judge
    return False


#: The suffix of a temporary folder of :func:`atomic_output` (``together=True``).
TEMP_FOLDER_SUFFIX = ".tmp.d"


def _is_temp_folder(name: str) -> bool:
    return name.endswith(TEMP_FOLDER_SUFFIX) and TEMP_PATTERN.fullmatch(name) is not None


def remove_stale_temporaries(folder) -> list[Path]:
    """Remove temporary files in ``folder`` left by ilmshade processes that are gone; returns them.

    Only regular files whose whole name matches :data:`TEMP_PATTERN`, and
    temporary folders (``….tmp.d``, with what is in them), whose host tag is
    this host's and whose PID is not a running process are removed: never a
    file of a live process, of another host (a shared folder), or any other
    file.
    """
    removed: list[Path] = []
    here, me = _host_tag(), os.getpid()
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        if not entry.name.startswith(".") or ".ilmshade-" not in entry.name:
            continue
        match = TEMP_PATTERN.fullmatch(entry.name)
        if match is None or match["host"] != here:
            continue
        pid = int(match["pid"])
        with contextlib.suppress(OSError):
            if pid == me or not _process_gone(pid):
                continue
            if entry.is_file(follow_symlinks=False):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
            elif entry.is_dir(follow_symlinks=False) and _is_temp_folder(entry.name):
                shutil.rmtree(entry.path)
                removed.append(Path(entry.path))
    return removed


#: Every output this process has published, in order (for an honest message on interruption).
PUBLISHED: list[Path] = []


#: The open :func:`output_group`'s pending renames (None outside a group).
_GROUP: contextvars.ContextVar = contextvars.ContextVar("ilmshade_output_group", default=None)


@contextlib.contextmanager
def output_group() -> Iterator[None]:
    """Write several outputs all or none: their renames wait until the block ends without error.

    Inside the block each :func:`atomic_output` finishes its temporary file but
    does not rename it; at the end all are renamed, in order. On any
    exception every temporary file is removed and no output is touched.
    """
    if _GROUP.get() is not None:  # nested: the outer group decides
        yield
        return
    pending: list = []
    token = _GROUP.set(pending)
    try:
        yield
    except BaseException:
        _GROUP.reset(token)
        for tmp, *_ in pending:
            _discard(tmp)
        raise
    _GROUP.reset(token)
    try:
        with signals_held():
            check_not_stopped()
            for i, (tmp, path, overwrite, reads) in enumerate(pending):
                _publish_with_sidecars(tmp, path, overwrite, reads)
                pending[i] = None
    except BaseException:
        for item in pending:
            if item is not None:
                _discard(item[0])
        raise


@contextlib.contextmanager
def created_folder(folder) -> Iterator[Path]:
    """Create ``folder`` if missing (its parent must exist); remove it again, if still empty, on error."""
    folder = Path(folder)
    created = False
    try:
        folder.mkdir()
        created = True
    except FileExistsError:
        pass
    except OSError as err:
        raise OutputError(f"cannot create output folder {folder} ({err.strerror})") from None
    try:
        yield folder
    except BaseException:
        if created:
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM meanwhile (main thread): for steps an interruption must not split.

    Creating a temporary file and recording its name, renaming an output and
    its side files: a signal arriving meanwhile is handled when the block ends.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    # Deferred in Python, not with a signal mask: a mask holds only the main thread's signals,
    # and the kernel hands a process's signal to any thread that does not block it (numba's
    # and GDAL's workers), whose C handler then has Python raise in the main thread all the same.
    pending: list[int] = []

    def record(signum, frame):
        pending.append(signum)

    # Only signals whose handler Python knows (getsignal is None for one set outside Python).
    held = [signum for signum in (signal.SIGINT, signal.SIGTERM) if signal.getsignal(signum) is not None]
    previous = {signum: signal.signal(signum, record) for signum in held}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        for received in dict.fromkeys(pending):  # now, under the handlers of before
            signal.raise_signal(received)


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
    return OutputError(f"{path} exists; pass {argument('overwrite=True', '--overwrite')} to replace it")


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


def _sidecars(name) -> list[Path]:
    return [Path(str(name) + s) for s in SIDECAR_SUFFIXES]


#: ``.STEM.ilmshade-PID-HOST-XXXXXXXX``: the part every file written for one output shares.
_TEMP_BASE = re.compile(r"(?P<base>\..*\.ilmshade-[1-9][0-9]*-[0-9a-f]{6}-[a-z0-9_]{8})(?P<rest>\..*)?")


def _companions(tmp: Path) -> list[tuple[Path, str]]:
    """Files written beside ``tmp`` under its temporary name with another suffix, and that suffix.

    A driver's own side files that replace the suffix or add one (ENVI's
    ``.hdr``, ASCII grid's ``.prj``, a world file ``.pgw``), besides the GDAL
    side files of :data:`SIDECAR_SUFFIXES`: e.g. ``(.../.out.ilmshade-…-k2j4x9qa.tmp.hdr, ".hdr")``.
    The name is unique to this output (its random part), so nothing else matches.
    """
    match = _TEMP_BASE.fullmatch(tmp.name)
    if match is None:
        return []
    base = match["base"]
    own = {tmp.name, *(side.name for side in _sidecars(tmp))}
    try:
        names = os.listdir(tmp.parent)
    except OSError:
        return []
    found = []
    for name in names:
        if name in own or not name.startswith(base + "."):
            continue
        rest = name[len(base):]
        rest = rest[len(".tmp"):] if rest.startswith(".tmp.") else rest
        if rest.startswith(".tiles"):  # the streamed COG's intermediate: never published
            continue
        found.append((tmp.parent / name, rest))
    return found


def _discard(tmp: Path) -> None:
    """Remove a temporary output and the side files GDAL (or the writer) wrote beside it."""
    if _is_temp_folder(tmp.parent.name):  # a set of files in its own folder: all of it
        shutil.rmtree(tmp.parent, ignore_errors=True)
        return
    _remove(tmp)
    for side in _sidecars(tmp):
        _remove(side)
    for companion, _ in _companions(tmp):
        _remove(companion)


def _set_of(tmp: Path, path: Path) -> list[tuple[Path, Path]]:
    """(written, final) for every file of the output besides ``tmp`` itself, before any rename."""
    if _is_temp_folder(tmp.parent.name):
        return [(tmp.parent / name, path.parent / name) for name in sorted(os.listdir(tmp.parent))
                if name != tmp.name]
    written = [(side_tmp, side) for side_tmp, side in zip(_sidecars(tmp), _sidecars(path)) if side_tmp.exists()]
    return written + [(companion, path.with_name(path.stem + suffix)) for companion, suffix in _companions(tmp)]


def _world_file_names(path: Path) -> set[str]:
    """The names of the ESRI world files GDAL reads for ``path`` (``.pgw``, ``.pngw``, ``.wld``; any case)."""
    ext = path.suffix[1:]
    if not ext:
        return set()
    names = set()
    for suffix in (f"{ext[0]}{ext[-1]}w", f"{ext}w", "wld"):
        names |= {f"{path.stem}.{suffix.lower()}", f"{path.stem}.{suffix.upper()}"}
    return names


def _publish_with_sidecars(tmp: Path, path: Path, overwrite: bool,
                           reads: Callable[[Path], list[Path]] | None = None) -> None:
    """Rename ``tmp`` and the files written with it onto ``path``; remove the older file's side files.

    A side file beside ``path`` belongs to whatever file had that name before
    (GDAL would apply its nodata, scale, statistics, mask or georeference to
    the new data), so after the rename each is replaced by the new file's own
    or removed: GDAL's side files (:data:`SIDECAR_SUFFIXES`) always, and with
    ``reads`` (``reads(path)``: the files GDAL reads for ``path``) every other
    file GDAL would read with the new one (an old world file, ``.tab`` or
    ``.prj``, in any case).
    """
    files = _set_of(tmp, path)  # before the rename, which takes tmp's own name away
    if not overwrite:  # an older OUT's own side files are replaced; any other file only with --overwrite
        own = {side.name for side in _sidecars(path)} | _world_file_names(path)
        for _, final in files:
            if os.path.lexists(final) and final.name not in own:
                raise _exists_error(final)
    _publish(tmp, path, overwrite)
    PUBLISHED.append(path)
    for written, final in files:
        os.replace(written, final)
    published = {path, *(final for _, final in files)}
    for side in _sidecars(path):
        if side not in published:
            _remove(side)
    if _is_temp_folder(tmp.parent.name):
        with contextlib.suppress(OSError):
            tmp.parent.rmdir()
    if reads is not None:
        for stale in reads(path):
            stale = Path(stale)
            if (stale not in published and stale.parent == path.parent
                    and stale.name.lower().startswith(path.stem.lower() + ".")):
                _remove(stale)
    elif path.suffix.lower() in _IMAGE_SUFFIXES:  # an image GDAL is not asked about (a rendered frame)
        for name in _world_file_names(path):
            if path.with_name(name) not in published:
                _remove(path.with_name(name))


#: Images whose older world files are removed when the new one comes without (no ``reads``).
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def _disk_error(path: Path, err: OSError) -> OutputError:
    return OutputError(f"cannot write {path} ({err.strerror or err}); "
                       "nothing was written and any existing file is untouched")


@contextlib.contextmanager
def atomic_output(path, *, overwrite: bool = False, fsync: bool = True,
                  verify: Callable[[Path], None] | None = None, together: bool = False,
                  reads: Callable[[Path], list[Path]] | None = None) -> Iterator[Path]:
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
    verify : callable(path), optional
        Called on the finished temporary file before it is renamed; raises
        :class:`~ilmshade.errors.OutputError` if the file is not complete
        (for example a write error the writer only logged).
    together : bool
        The output is a set of files: the temporary path is ``path``'s own
        name in a private temporary folder beside ``path``
        (``.STEM.ilmshade-PID-HOST-XXXXXXXX.tmp.d/NAME``); every file written
        in that folder is published beside ``path`` under its own name.
    reads : callable(path), optional
        The files GDAL reads for the published ``path`` (see
        :func:`ilmshade.io.formats.files_read_with`): any of them that this
        output did not write is an older file's side file and is removed.

    Yields
    ------
    pathlib.Path
        An empty temporary file in the destination folder, named
        ``.STEM.ilmshade-PID-HOST-XXXXXXXX.tmp.SUFFIX`` (with ``together``,
        ``path``'s name in a temporary folder). Write the output
        there (replacing it is fine). GDAL side files written beside it
        (``.aux.xml``, ``.msk``, ``.ovr``) and any file named like it with
        another suffix (ENVI's ``.hdr``, a world file ``.pgw``) are moved
        along with it; the GDAL side files and world files of an older file
        at ``path`` are removed.

    Raises
    ------
    OutputError
        If ``path`` exists and ``overwrite`` is false, the folder is missing,
        the disk is full (``ENOSPC``, ``EFBIG``, ``EDQUOT``) or ``verify``
        rejects the file.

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
    remove_stale_temporaries(folder)
    group = _GROUP.get()
    tmp = None
    try:
        with signals_held():  # no SIGINT/SIGTERM between creating the file and knowing its name
            try:
                if together:
                    tmp = Path(tempfile.mkdtemp(prefix=temp_prefix(path), suffix=TEMP_FOLDER_SUFFIX,
                                                dir=folder)) / path.name
                    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
                else:
                    fd, name = tempfile.mkstemp(prefix=temp_prefix(path), suffix=f".tmp{path.suffix}",
                                                dir=folder)
                    tmp = Path(name)
            except OSError as err:
                raise OutputError(f"cannot write in output folder {folder} ({err.strerror})") from None
            os.close(fd)
        try:
            yield tmp
        except OSError as err:
            if err.errno in _DISK_FULL:
                raise _disk_error(path, err) from None
            raise
        try:
            if verify is not None:
                verify(tmp)
            for written in [tmp, *(w for w, _ in _set_of(tmp, path))]:
                os.chmod(written, mode)
                if fsync:
                    with open(written, "rb") as fh:
                        os.fsync(fh.fileno())
        except OSError as err:
            raise _disk_error(path, err) from None
        if group is not None:
            group.append((tmp, path, overwrite, reads))  # renamed when the group ends
            return
        with signals_held():
            check_not_stopped()
            _publish_with_sidecars(tmp, path, overwrite, reads)
    except BaseException:
        if tmp is not None:
            _discard(tmp)
        raise
