"""How much memory a raster needs, and refusing those that would not fit.

Every reader calls :func:`check_fits_in_memory` with the dimensions from the
file's header, before any pixel is allocated, so a huge (or corrupt, or
malicious) file fails with one clear line instead of exhausting the machine.
"""

from __future__ import annotations

import math
import os
import re

from ..errors import IlmshadeError, RasterTooLargeError

#: Bytes of memory per cell that shading a raster needs: the heights (4 or 8),
#: the ILM (4), the Lambertian term (4), the result (4), the byte output (1)
#: and slack for temporaries (masks, type conversion) — about 24 in all.
#: Measured as the peak resident memory (ru_maxrss) of an ``ilmshade shade``
#: process on 4000 × 4000 cells less that on 64 × 64: 15.1 bytes per cell for a
#: float32 GeoTIFF to Byte, 16.2 to float32, 17.0 for a float64 ``.npy``, 13.3
#: for a 16-bit PNG (its decoded buffer included); 24 leaves 40% over the largest.
#: ``--color`` (RGB output) measured about 30 per cell on 3000 × 3000 (206 before it coloured
#: the grid in blocks), above this estimate: its refusals come a little late. The default look
#: (``map``) measures 24.2 bytes a cell above its process since its wide scales are computed on
#: overviews (:data:`SHADE_PEAK_BYTES_PER_CELL`, 2026-12-20): about this estimate, with no margin.
BYTES_PER_CELL = 24

#: Peak memory of an ``ilmshade`` process on a tiny raster (measured 160–216 MiB:
#: numpy, numba, GDAL), counted on top of the cells.
PROCESS_BYTES = 256 * 2**20

#: Share of the system's available memory a job may plan to use: the rest is
#: left to the system and other programs, so a job that fits never makes the
#: machine swap or the OOM killer step in. Not applied to ``ILMSHADE_MEMORY_LIMIT``,
#: which is the limit itself.
USABLE_FRACTION = 0.8

#: No raster may claim more cells than this, whatever the memory: a header
#: beyond it is a corrupt file or a decompression bomb.
MAX_CELLS = 2**40

#: Nor a side longer than this.
MAX_SIDE = 2**31

#: The environment variable that overrides the available memory (bytes,
#: with an optional suffix K, M, G, T, P: ``8G``, ``512M``).
MEMORY_LIMIT_ENV = "ILMSHADE_MEMORY_LIMIT"

#: The largest size :func:`parse_size` accepts (8 EiB): any real memory is far below it.
MAX_SIZE = 2**63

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
        if 1 <= value <= MAX_SIZE:  # 1e400 is inf as a float: no int of it
            return int(value)
    raise IlmshadeError(
        f"{MEMORY_LIMIT_ENV} must be a positive number of bytes up to 2⁶³, optionally with "
        f"a suffix K, M, G or T (for example 8G or 512M); got {text!r}"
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


def usable_memory() -> tuple[int | None, int | None, str]:
    """Memory a job may plan to use: ``(usable, available, source)``.

    ``ILMSHADE_MEMORY_LIMIT`` as it is; otherwise :data:`USABLE_FRACTION` of
    the available memory less :data:`PROCESS_BYTES` (see :func:`available_memory`).
    """
    available, source = available_memory()
    if available is None or source == "env":
        return available, available, source
    return max(0, int(available * USABLE_FRACTION) - PROCESS_BYTES), available, source


#: Peak resident memory per cell of ``ilmshade shade`` with its defaults (the ``map`` look, its
#: wide scales on overviews) in memory, above :data:`SHADE_PROCESS_BYTES`. Measured with
#: ``/usr/bin/time`` (max RSS) on synthetic float32 GeoTIFFs (benchmarks/synthetic_dem.py),
#: 2026-12-20, 2 threads: 4000² 630 MiB, 6000² 1097 MiB, 8000² (``ILMSHADE_STREAM_ABOVE=10G``)
#: 1791 MiB — 24.2 bytes a cell above about 260 MiB.
SHADE_PEAK_BYTES_PER_CELL = 24.5

#: The same process before its cells (Python, numpy, numba's compiled kernels, GDAL): measured
#: 245 MiB as the first tile starts.
SHADE_PROCESS_BYTES = 250 * 2**20

#: Peak memory per cell of a window shaded at once, streamed (heights, ILM, light, result and
#: their temporaries, as in memory): 8000² with ``-L 5 --rule height --contrast none``, 2048-cell
#: tiles (windows of 2058²) on 2 threads peaked at 415 MiB — 19.5 bytes a window cell.
STREAM_WINDOW_BYTES = 20.0

#: The same for the first pass of a streamed ``"auto"`` that keeps its ILMs (heights, one ILM at a
#: time and the kernel's own; the picture pass after it reads them back in quarter tiles, with
#: less at once): 8000² with the defaults, 2048-cell tiles and the ``map`` look's halo of 300
#: (windows of 2648²) on 2 threads peaked at 430 MiB — 13.5 bytes a window cell.
KEEP_WINDOW_BYTES = 13.0

#: The same for a streamed ``"auto"`` whose look has scales on overviews (the ``map`` look): both
#: passes compute every scale's ILM, each on its own halo (the near scale a few cells around the
#: tile, the far ones on the whole window, on overviews; the first pass only the rows its
#: histograms count), the second a strip of rows at a time, every scale of the strip, lit and
#: encoded before the next; each thread reads its windows into one array. 2048-cell tiles with the
#: look's halo of 336 (windows of 2720²) on 2 threads, a 16 MiB block cache and one heap
#: (:data:`STREAM_ARENAS`), 2026-12-20, medians of series: 8000² 316–326 MiB, 12000² 329 MiB,
#: 20000² 335–342 MiB — 5–6 bytes a window cell (the window's heights are 4).
RECOMPUTE_WINDOW_BYTES = 5.5


def shade_peak(rows: int, cols: int) -> int:
    """Bytes ``ilmshade shade`` with its defaults is expected to peak at on rows × cols in memory.

    :data:`SHADE_PROCESS_BYTES` plus :data:`SHADE_PEAK_BYTES_PER_CELL` a cell;
    within 3% of the peaks measured from 4000² to 8000² (:func:`check_fits_in_memory`
    refuses with the more cautious :data:`BYTES_PER_CELL`).

    Examples
    --------
    >>> round(shade_peak(12000, 12000) / 2**30, 2)
    3.53
    """
    return SHADE_PROCESS_BYTES + int(int(rows) * int(cols) * SHADE_PEAK_BYTES_PER_CELL)


def streamed_peak(tile: int, halo: int, at_once: int, *, shape=None, keeps_levels: bool = True,
                  recomputes: bool = False) -> int:
    """Bytes a streamed ``shade`` is expected to peak at: its process, and ``at_once`` windows.

    Parameters
    ----------
    tile, halo : int
        The tile side and the halo (the rays' reach) in cells.
    at_once : int
        Windows computed at the same time (threads, or ``local:N`` workers: then per worker).
    shape : (rows, cols), optional
        The raster's, to clip the windows to.
    keeps_levels : bool
        Whether the run is an ``"auto"`` contrast keeping its first pass's ILMs
        (:data:`KEEP_WINDOW_BYTES` a window cell; :data:`STREAM_WINDOW_BYTES` otherwise).
    recomputes : bool
        Whether its look has scales on overviews, computed again in the
        second pass (:data:`RECOMPUTE_WINDOW_BYTES`; ``keeps_levels`` is then not read).

    Examples
    --------
    >>> round(streamed_peak(2048, 300, 2) / 2**20)
    424
    >>> round(streamed_peak(2048, 336, 2, recomputes=True) / 2**20)
    328
    """
    rows, cols = (None, None) if shape is None else (int(shape[0]), int(shape[1]))
    side = int(tile) + 2 * int(halo)
    window = (side if rows is None else min(rows, side)) * (side if cols is None else min(cols, side))
    per_cell = RECOMPUTE_WINDOW_BYTES if recomputes else KEEP_WINDOW_BYTES if keeps_levels else STREAM_WINDOW_BYTES
    return SHADE_PROCESS_BYTES + int(max(1, int(at_once)) * window * per_cell)


#: GDAL's block cache for a streamed job, at most. GDAL's default is 5% of the machine's memory
#: (1.2 GiB on 24 GiB), which a streamed run filled: every input block it read and every output
#: block it wrote and read back stayed there. A streamed run reads each tile's window once and
#: writes each block once, so a small cache costs it no time: the default ``shade`` streamed in
#: the same time with 16 MiB as with 64 (20000², a pair: 14.8 s each), and peaked 45–50 MiB lower
#: (8000²: 455 against 500 MiB; 20000²: 492 against 544).
STREAM_BLOCK_CACHE = 16 * 2**20

#: The least block cache a streamed job is given.
MIN_BLOCK_CACHE = 8 * 2**20


def stream_block_cache(usable: int | None = None) -> int:
    """Bytes of GDAL's block cache a streamed job plans for: :data:`STREAM_BLOCK_CACHE`, or 1/16
    of the memory it may use (``usable``; default :func:`usable_memory`) where that is less, and
    never below :data:`MIN_BLOCK_CACHE`.

    Examples
    --------
    >>> stream_block_cache(2**34) // 2**20, stream_block_cache(128 * 2**20) // 2**20
    (16, 8)
    """
    if usable is None:
        usable = usable_memory()[0]
    if usable is None:
        return STREAM_BLOCK_CACHE
    return max(MIN_BLOCK_CACHE, min(STREAM_BLOCK_CACHE, int(usable) // 16))


#: Allocations of at least this many bytes are mapped apart and handed back to the system when
#: freed, in a streamed job (:func:`return_freed_memory`). 32 MiB, glibc's own ceiling: a tile's
#: temporaries (a 2720² float32 window is 28 MiB) are then reused from the heap, not mapped, faulted
#: in and zeroed anew each time — at 1 MiB that cost the default 8000² shade 8.8 s of system time
#: in 11.4 s (7.0 s and 2.4 s at 32 MiB, the peak 610 MiB against 631).
FREED_MAPPING_BYTES = 2**25

#: Free memory at the top of a heap kept for the next tile's temporaries rather than handed back
#: (glibc's ``M_TRIM_THRESHOLD``): 8000² streamed spent 1.1 s less in the system (3.8 against 2.7 s),
#: its peak the same (689 and 701 MiB, medians of 5).
KEPT_HEAP_BYTES = 2**27


#: glibc heaps (``M_ARENA_MAX``) the threads a streamed job starts share: one. With an arena a tile
#: thread (glibc's default), each kept its own free memory: the default 8000² shade peaked at
#: 453–481 MiB, with one 414–432 MiB, in the same time.
STREAM_ARENAS = 1


def return_freed_memory() -> bool:
    """Have large blocks (≥ :data:`FREED_MAPPING_BYTES`) go back to the system when freed, smaller ones
    reused (up to :data:`KEPT_HEAP_BYTES` kept free), and the threads to come share one heap
    (:data:`STREAM_ARENAS`); glibc only.

    glibc raises its mapping threshold as large blocks are freed (up to 32 MiB),
    so a streamed job's tile-sized temporaries then come from the heap of each
    thread, which keeps them: on 8000² cells streamed on 2 threads the peak
    grew by 70 MiB in the first pass and 100 MiB in the second. A fixed
    threshold (``mallopt(M_MMAP_THRESHOLD)``) keeps it where it was. Returns
    whether it was set (False off glibc).
    """
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    m_mmap_threshold, m_trim_threshold, m_arena_max = -3, -1, -8  # malloc.h
    # Fixing the mapping threshold fixes the trim threshold too (128 KiB): the heap's free top would
    # then go back to the system after every tile and be faulted in again by the next one.
    mallopt(m_trim_threshold, KEPT_HEAP_BYTES)
    # One heap for the threads to come: each tile thread's own arena kept its free top apart.
    mallopt(m_arena_max, STREAM_ARENAS)
    return bool(mallopt(m_mmap_threshold, FREED_MAPPING_BYTES))


def _memory_refusal(need: int, usable: int, available: int | None, source: str) -> tuple[str, str]:
    """``(have, hint)`` for a refusal: how much may be used, and how to change it."""
    if source == "env":
        return (f"{MEMORY_LIMIT_ENV} allows only {format_bytes(usable)}",
                f"or raise {MEMORY_LIMIT_ENV}")
    assert available is not None  # usable_memory() derives a known usable from a known available
    return (f"only {format_bytes(usable)} of the {format_bytes(available)} available can be used "
            "safely", f"or set {MEMORY_LIMIT_ENV}")


def check_tile_fits(window_cells: int, at_once: int, *, tile: int, halo: int, where: str,
                    what: str, bytes_per_cell: int = BYTES_PER_CELL) -> int:
    """Refuse a streamed run whose tiles (with their halo, ``at_once`` at a time) would not fit.

    Parameters
    ----------
    window_cells : int
        Cells of the largest window read (a tile and its halo, clipped to the grid).
    at_once : int
        Windows computed at the same time on this machine (threads or local workers).
    tile, halo : int
        The tile side and the halo, for the message.
    where : str
        How the tiles run, e.g. ``"on 2 threads"``.
    what : str
        The input, to start the message with.

    Returns
    -------
    int
        The estimated bytes needed.

    Examples
    --------
    >>> check_tile_fits(100, 2, tile=8, halo=1, where="on 2 threads", what="dem.tif")
    4800
    """
    need = int(window_cells) * int(bytes_per_cell) * max(1, int(at_once))
    usable, available, source = usable_memory()
    if usable is None or need <= usable:
        return need
    have, hint = _memory_refusal(need, usable, available, source)
    side = math.isqrt(max(0, usable // (int(bytes_per_cell) * max(1, int(at_once))))) - 2 * int(halo)
    suggest = side // 16 * 16
    fix = (f"use a smaller --chunks (at most about {suggest})" if suggest >= 16 and suggest < tile
           else "use a smaller -L or --step (the halo is the rays' reach)")
    raise RasterTooLargeError(
        f"{what}: tiles of {tile} × {tile} cells with a halo of {halo} ({window_cells:,} cells "
        f"read at once), {at_once} at a time {where}, need about {format_bytes(need)}, but {have}; "
        f"{fix}, fewer workers, {hint}"
    )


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
        memory a job may use (:func:`usable_memory`: 80% of the available
        memory less the process's own, or ``ILMSHADE_MEMORY_LIMIT``).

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
    usable, available, source = usable_memory()
    if usable is not None and need > usable:
        have, hint = _memory_refusal(need, usable, available, source)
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
    usable, _, _ = usable_memory()
    if usable is not None and need <= usable:
        return "memory", need, available
    return "refuse", need, available
