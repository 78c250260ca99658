"""How much memory a raster needs, and refusing those that would not fit.

Every reader calls :func:`check_fits_in_memory` with the dimensions from the
file's header, before any pixel is allocated, so a huge (or corrupt, or
malicious) file fails with one clear line instead of exhausting the machine.
"""

from __future__ import annotations

import os
import re

from ..errors import IlmshadeError, RasterTooLargeError

#: Bytes of memory per cell that shading a raster needs: the heights (4 or 8),
#: the ILM (4), the Lambertian term (4), the result (4), the byte output (1)
#: and slack for temporaries (masks, type conversion) — about 24 in all.
BYTES_PER_CELL = 24

#: No raster may claim more cells than this, whatever the memory: a header
#: beyond it is a corrupt file or a decompression bomb.
MAX_CELLS = 2**40

#: Nor a side longer than this.
MAX_SIDE = 2**31

#: The environment variable that overrides the available memory (bytes,
#: with an optional suffix K, M, G, T, P: ``8G``, ``512M``).
MEMORY_LIMIT_ENV = "ILMSHADE_MEMORY_LIMIT"

_SUFFIXES = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40, "P": 2**50}
_SIZE_RE = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([KMGTP]?)(?:I?B)?\s*$", re.I)


def parse_size(text: str) -> int:
    """Parse a number of bytes with an optional binary suffix.

    Parameters
    ----------
    text : str
        A number, optionally followed by K, M, G, T or P (powers of 1024;
        ``KB``/``KiB`` and lower case are accepted too).

    Returns
    -------
    int
        The number of bytes.

    Raises
    ------
    IlmshadeError
        If ``text`` is not a positive size.

    Examples
    --------
    >>> parse_size("8G"), parse_size("512M"), parse_size("1.5k"), parse_size("1000")
    (8589934592, 536870912, 1536, 1000)
    """
    match = _SIZE_RE.match(str(text))
    if match is not None:
        value = float(match.group(1)) * _SUFFIXES[match.group(2).upper()]
        if value >= 1:
            return int(value)
    raise IlmshadeError(
        f"{MEMORY_LIMIT_ENV} must be a positive number of bytes, optionally with a suffix "
        f"K, M, G or T (for example 8G or 512M); got {text!r}"
    )


def format_bytes(n: float) -> str:
    """A number of bytes in binary units with one decimal.

    Examples
    --------
    >>> format_bytes(2.16e12), format_bytes(20.1 * 2**30), format_bytes(512)
    ('2.0 TiB', '20.1 GiB', '512 B')
    """
    if n < 1024:
        return f"{int(n)} B"
    for unit in ("KiB", "MiB", "GiB", "TiB", "PiB"):
        n /= 1024.0
        if n < 1024 or unit == "PiB":
            return f"{n:.1f} {unit}"
    raise AssertionError("unreachable")  # pragma: no cover


def _meminfo_available() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _sysconf_available() -> int | None:
    try:
        pages = os.sysconf("SC_AVPHYS_PAGES")
        size = os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None
    if pages <= 0 or size <= 0:
        return None
    return pages * size


def _cgroup_available() -> int | None:
    """Room left under a cgroup v2 memory limit (containers), if there is one."""
    try:
        with open("/sys/fs/cgroup/memory.max", encoding="ascii") as fh:
            limit = fh.read().strip()
        if limit == "max":
            return None
        with open("/sys/fs/cgroup/memory.current", encoding="ascii") as fh:
            current = int(fh.read().strip())
        return max(int(limit) - current, 0)
    except (OSError, ValueError):
        return None


def available_memory() -> tuple[int | None, str]:
    """Memory available for a raster, and where that number came from.

    Returns
    -------
    nbytes : int or None
        ``ILMSHADE_MEMORY_LIMIT`` if set; otherwise the smaller of the
        system's available memory (``MemAvailable`` from ``/proc/meminfo``,
        else ``os.sysconf``) and the room under a cgroup limit; ``None``
        where none of these can be read.
    source : str
        ``"env"`` or ``"system"``.
    """
    env = os.environ.get(MEMORY_LIMIT_ENV)
    if env is not None and env.strip():
        return parse_size(env), "env"
    system = _meminfo_available()
    if system is None:
        system = _sysconf_available()
    cgroup = _cgroup_available()
    if cgroup is not None:
        system = cgroup if system is None else min(system, cgroup)
    return system, "system"


def check_fits_in_memory(rows: int, cols: int, *, what: str,
                         bytes_per_cell: int = BYTES_PER_CELL) -> int:
    """Refuse a raster that would not fit in memory, before allocating it.

    Parameters
    ----------
    rows, cols : int
        Dimensions, as the file's header gives them.
    what : str
        What is being read (usually the path), to start the message with.
    bytes_per_cell : int
        Memory needed per cell; default :data:`BYTES_PER_CELL`.

    Returns
    -------
    int
        The estimated number of bytes needed.

    Raises
    ------
    RasterTooLargeError
        If the header claims absurd dimensions (more than :data:`MAX_CELLS`
        cells or a side over :data:`MAX_SIDE`), or the estimate exceeds the
        available memory (see :func:`available_memory`).

    Examples
    --------
    >>> check_fits_in_memory(100, 200, what="dem.tif", bytes_per_cell=24)
    480000
    """
    rows, cols = int(rows), int(cols)
    if rows > MAX_SIDE or cols > MAX_SIDE or rows * cols > MAX_CELLS:
        raise RasterTooLargeError(
            f"{what}: header claims {rows} × {cols} cells (a corrupt file or a decompression bomb); "
            "refusing to read it"
        )
    need = rows * cols * int(bytes_per_cell)
    available, source = available_memory()
    if available is not None and need > available:
        if source == "env":
            have = f"{MEMORY_LIMIT_ENV} allows only {format_bytes(available)}"
            hint = f"or raise {MEMORY_LIMIT_ENV}"
        else:
            have = f"only {format_bytes(available)} is available"
            hint = f"or set {MEMORY_LIMIT_ENV}"
        raise RasterTooLargeError(
            f"{what}: {rows} × {cols} cells need about {format_bytes(need)} to shade in memory, "
            f"but {have}; stream it tile by tile instead (ilmshade shade --chunks 2048, or a "
            f"chunked dask/xarray array in Python), crop or downsample it (gdal_translate -srcwin / "
            f"-outsize), {hint}"
        )
    return need


#: A raster is processed in memory when it needs at most this fraction of the
#: available memory; larger rasters are streamed tile by tile (``--chunks``).
COMFORTABLE_FRACTION = 0.5


def fits_comfortably(rows: int, cols: int, *, bytes_per_cell: int = BYTES_PER_CELL):
    """Whether a raster is small enough to shade in memory, or should be streamed.

    Parameters
    ----------
    rows, cols : int
        Dimensions, as the file's header gives them.
    bytes_per_cell : int
        Memory needed per cell; default :data:`BYTES_PER_CELL`.

    Returns
    -------
    fits : bool
        True when the estimate is at most :data:`COMFORTABLE_FRACTION` of the
        available memory (see :func:`available_memory`), or that is unknown.
    need : int
        The estimated bytes to shade in memory.
    available : int or None
        The available bytes, where known.

    Examples
    --------
    >>> fits, need, available = fits_comfortably(100, 200)
    >>> need
    480000
    """
    need = int(rows) * int(cols) * int(bytes_per_cell)
    available, _ = available_memory()
    fits = available is None or need <= COMFORTABLE_FRACTION * available
    return fits, need, available


#: Rasters larger than memory stream automatically up to this many cells
#: (65,536² — a 1 m lidar DEM of a large county); beyond it a run of hours and
#: tens of GB of output is only started when asked for with ``--chunks N``.
MAX_AUTO_STREAM_CELLS = 2**32


def too_large_to_stream_unasked(rows: int, cols: int, need: int, available, what: str):
    """The error for a raster that neither fits in memory nor streams without ``--chunks``.

    Examples
    --------
    >>> err = too_large_to_stream_unasked(300000, 300000, 2**41, 2**34, what="huge.tif")
    >>> str(err).split(";")[0]
    'huge.tif: 300000 × 300000 cells need about 2.0 TiB to shade in memory, but only 16.0 GiB is available'
    """
    have = "an unknown amount" if available is None else format_bytes(available)
    return RasterTooLargeError(
        f"{what}: {rows} × {cols} cells need about {format_bytes(need)} to shade in memory, but only "
        f"{have} is available; at {rows * cols:,} cells (more than {MAX_AUTO_STREAM_CELLS:,}) it is "
        f"streamed only when asked: pass --chunks 2048 to shade it tile by tile, or crop it first "
        f"(gdal_translate -srcwin)"
    )


def processing_mode(rows: int, cols: int, *, bytes_per_cell: int = BYTES_PER_CELL):
    """How the command line processes a raster it could stream, unless told otherwise.

    Returns
    -------
    mode : {"memory", "stream", "refuse"}
        ``"memory"`` when it fits comfortably (:func:`fits_comfortably`), or
        fits at all but is too large to stream unasked; ``"stream"`` when it
        does not fit comfortably and has at most :data:`MAX_AUTO_STREAM_CELLS`
        cells; ``"refuse"`` otherwise (``--chunks`` streams it anyway).
    need : int
        The estimated bytes to shade it in memory.
    available : int or None

    Examples
    --------
    >>> processing_mode(10, 10)[0]
    'memory'
    """
    fits, need, available = fits_comfortably(rows, cols, bytes_per_cell=bytes_per_cell)
    if fits:
        return "memory", need, available
    if int(rows) * int(cols) <= MAX_AUTO_STREAM_CELLS:
        return "stream", need, available
    if available is not None and need <= available:
        return "memory", need, available
    return "refuse", need, available
