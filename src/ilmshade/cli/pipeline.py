"""What every command does around its work: errors and signals, progress, reading IN, checking OUT, streaming.

The option registry is :mod:`.options`; this module is the run pipeline the
commands share. Only click and the standard library are imported at the top:
the heavy modules are imported when a command runs, so ``ilmshade --help`` is fast.
"""

from __future__ import annotations

import contextlib
import functools
import sys
import threading
import warnings
from pathlib import Path

import click

from ..errors import STOP_REQUESTED, command_line
from ..progress import reporter, reporting_to
from .progress import RunProgress, lines_after_s, resolve_mode


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: unwinds like Ctrl-C (temporary outputs are removed), exit status 143."""


#: Set when a command has done all its work, result lines included.
FINISHED = threading.Event()

#: Whether SIGINT and SIGTERM are ignored once a command has finished: set by the ``ilmshade``
#: script (:func:`ilmshade.cli.run`), whose process then only has to exit; never in-process.
IGNORE_LATE_SIGNALS = False


def _finished() -> None:
    """A command has done all its work: from here on a signal has nothing left to stop."""
    FINISHED.set()
    if IGNORE_LATE_SIGNALS and threading.current_thread() is threading.main_thread():
        import signal

        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)

#: Set by the first SIGTERM: later ones are ignored so they cannot cut the clean-up short.
_terminating = False


def _raise_terminated(signum, frame):
    global _terminating
    if not _terminating:
        _terminating = True
        # Also a flag the writer checks before publishing: the exception below is lost where the
        # signal lands in a finaliser or weakref callback (Python ignores exceptions there).
        STOP_REQUESTED.set()
        raise Terminated


@contextlib.contextmanager
def interruptible_by_sigterm():
    """Treat SIGTERM (``kill``, ``timeout``, batch schedulers) like Ctrl-C meanwhile.

    When a run is stopped, its temporary output (which can be gigabytes) must
    be removed as after Ctrl-C, not left behind. :func:`reports_errors` does
    this for every command. Only the main thread can set signal handlers;
    elsewhere this does nothing.
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    unraisable = sys.unraisablehook

    def quietly(info):
        # Where the signal lands in a callback (an import's module lock, a finaliser) Python
        # prints the exception as "ignored": it is not, the run stops (_terminating is set).
        if not isinstance(info.exc_value, Terminated):
            unraisable(info)

    sys.unraisablehook = quietly
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        sys.unraisablehook = unraisable


def _published() -> list:
    """The outputs published so far by this process (none if nothing has imported the writer)."""
    atomic = sys.modules.get("ilmshade.io.atomic")
    return list(atomic.PUBLISHED) if atomic is not None else []


def reports_errors(fn):
    """Turn bad input into one ``Error: ...`` line and a non-zero exit; show warnings as one line.

    Warnings (for example "RGB converted to luminance") go to stderr unless
    ``--quiet``. Ctrl-C exits with status 130 and SIGTERM with 143, after
    removing the temporary outputs: outputs are written atomically, so
    nothing half-written is left behind.
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        quiet = kwargs.get("quiet", False)

        def show(message, category, filename, lineno, file=None, line=None):
            if not quiet:
                run.finish()  # on a line of its own, not after a bar
                click.echo(f"Warning: {message}", err=True)

        already = len(_published())
        run = run_progress(quiet)
        with warnings.catch_warnings(), reporting_to(run):
            warnings.simplefilter("ignore")
            warnings.simplefilter("always", UserWarning)
            warnings.showwarning = show
            try:
                with interruptible_by_sigterm(), command_line():
                    try:
                        result = fn(*args, **kwargs)
                    finally:
                        run.finish()
                if _terminating:  # SIGTERM's exception was swallowed (see _raise_terminated)
                    raise Terminated
                _finished()
                return result
            except (KeyboardInterrupt, Exception) as exc:
                # After a SIGTERM any exception is its: Python wraps the signal's exception where
                # it lands in some places (during class creation it becomes the RuntimeError of
                # __set_name__, as when a module is first imported mid-run).
                if isinstance(exc, KeyboardInterrupt) or _terminating:
                    terminated = isinstance(exc, Terminated) or _terminating
                    written = _published()[already:]
                    done = (f"after writing {', '.join(map(str, written))}" if written
                            else "no output was written")
                    click.echo(f"{'Terminated' if terminated else 'Interrupted'}: {done}.", err=True)
                    sys.exit(143 if terminated else 130)
                if isinstance(exc, click.ClickException):
                    raise
                if isinstance(exc, (ValueError, TypeError, OSError, MemoryError)):
                    message = " ".join(str(exc).split()) or type(exc).__name__
                    raise click.ClickException(message) from exc
                raise

    return wrapper


#: Where ``--progress`` is kept in click's context (``ctx.meta``); set by :mod:`.options`.
PROGRESS_KEY = "ilmshade.progress"


def run_progress(quiet: bool):
    """A :class:`.progress.RunProgress` for this run: ``--progress`` (kept by :mod:`.options`) and ``-q``."""
    ctx = click.get_current_context(silent=True)
    asked = ctx.meta.get(PROGRESS_KEY, "auto") if ctx is not None else "auto"
    return RunProgress(resolve_mode(asked, quiet))


@contextlib.contextmanager
def progress_bar(name: str, quiet: bool, label: str | None = None):
    """The ``callback(done, total)`` of phase ``name`` (see :data:`.progress.PHASES`); ``None`` when not shown.

    A bar on a terminal, ``Progress:`` lines otherwise, JSON with ``--progress
    json``, nothing with ``-q``: shown by the run's reporter
    (:func:`reports_errors`), or by one of its own where none is in force.
    """
    run = reporter()
    if not isinstance(run, RunProgress):
        run = run_progress(quiet)
    try:
        yield run.phase(name, label)
    finally:
        run.finish()


#: The note of a run that waits for numba to compile its kernels (measured on the 2-core VM of
#: docs/benchmarks.md, 2026-12-19, an empty cache: shade 17 s, ilm 23 s, svf 9 s of 1000 × 1000 cells).
COMPILING_NOTE = "Note: compiling the kernels for this machine, first run only (10–30 s)…"

_said_compiling = False


def _compiles_started() -> int:
    """numba's compilations so far in this process (:func:`ilmshade.kernels.jit.compiles_started`).

    Looked up, not imported: importing the kernels' JIT module imports numba,
    which a job small enough for the numpy twins never loads.
    """
    counted = getattr(sys.modules.get("ilmshade.kernels.jit"), "compiles_started", None)
    return counted() if counted is not None else 0  # (None also while the module is being imported)


@contextlib.contextmanager
def warming_up(work, quiet: bool = False, scale: float = 1.0):
    """Run ``work`` — the command's kernels on a few cells — in a background thread meanwhile.

    The first call of any compiled kernel in a process costs about half a
    second (numba loads its disk cache and starts LLVM), as much as reading
    and shading a large raster takes. Reading spends most of its time in
    GDAL with the GIL released, so the two overlap; the thread is joined when
    the block ends, before the real computation starts. Errors in ``work``
    are ignored: the real call reports them.

    ``work`` chooses its kernels as if it were ``scale`` times larger
    (:func:`ilmshade.kernels.choice.using`): as the real raster will, so a
    job small enough for the numpy twins loads and compiles nothing.

    Where the block ends with the warm-up still running and numba compiling
    (its cache lacks the kernels: numba's ``numba:compile`` event, counted by
    :func:`ilmshade.kernels.jit.compiles_started`), one ``Note:`` line,
    :data:`COMPILING_NOTE`, says so unless ``quiet``, instead of seconds of
    silence. Kernels loaded from the cache say nothing, however slow the
    machine. ``ILMSHADE_PROGRESS_AFTER_S`` (:func:`.progress.lines_after_s`)
    holds the note back too, until the warm-up has run that many seconds: the
    tests that compare a run's stderr line for line set it high, so a kernel
    their run happens to be the first to compile adds no line.
    """
    import threading
    import time

    global _said_compiling

    from ..kernels.choice import using

    def quietly():
        try:
            with using(scale=scale):
                work()
        except Exception:  # noqa: BLE001 - the real call raises it where it can be reported
            pass

    before = _compiles_started()
    note_after = time.monotonic() + lines_after_s(0.0)
    thread = threading.Thread(target=quietly, name="ilmshade-warm-up", daemon=True)
    thread.start()
    try:
        yield
        while not quiet and not _said_compiling and thread.is_alive():
            if _compiles_started() > before and time.monotonic() >= note_after:
                _said_compiling = True
                run = reporter()
                if isinstance(run, RunProgress):
                    run.finish()  # on a line of its own, not after the reading's bar
                click.echo(COMPILING_NOTE, err=True)
                break
            thread.join(timeout=0.05)
    finally:
        thread.join()


def warm_up_cells():
    """The few cells :func:`warming_up` computes on: float32, as most heightmaps are read.

    A tilted plane of 128 × 100 cells, so the ILM takes the kernels a real
    projected raster takes: the paired one (bands as tall as the reach, up to
    L = 64), after the sample that decides against skipping (which runs where
    the ILM's work pays for it: here up to L = 10 with D = 8); a flat grid
    would be all skippable.
    """
    import numpy as np

    return np.add.outer(np.arange(128), np.arange(100)).astype(np.float32)


@contextlib.contextmanager
def steps(name: str, active: bool = True):
    """Report the block as phase ``name`` of one step: its start and its end (work with no finer count).

    ``active`` False: the block is no such phase this time (nothing reported).

    A bar or ``Progress:`` line waits until the run has taken a while
    (:mod:`.progress`); a block still running then shows its phase at 0%
    from a timer, so a long read or shading is not silent until it ends.
    """
    from ..progress import phase

    run = reporter()
    tick = phase(name) if active else None
    if tick is None:
        yield
        return
    tick(0, 1)
    wait = run.seconds_until_shown() if isinstance(run, RunProgress) else None
    timer = threading.Timer(wait + 0.01, tick, (0, 1)) if wait else None
    if timer is not None:
        timer.daemon = True
        timer.start()
    try:
        yield
    finally:
        if timer is not None:
            timer.cancel()
            timer.join()
    tick(1, 1)


#: Set once stdout could not take a result line: nothing more is written to it.
_stdout_lost = False


def say(quiet: bool, message: str) -> None:
    """Print a result line to stdout unless ``--quiet`` (after the last progress bar).

    A result line reports outputs already published. Where stdout cannot take
    it (``> /dev/full``, a full disk, a closed pipe) the outputs stay and the
    run still succeeds (exit 0), as its outputs did: one warning on stderr
    says the line was lost, and stdout is pointed at ``/dev/null`` so that
    nothing later (Python's flush at exit) fails on it again.
    """
    global _stdout_lost
    run = reporter()
    if isinstance(run, RunProgress):
        run.finish()
    if quiet or _stdout_lost:
        return
    try:
        click.echo(message)
    except OSError as err:
        _stdout_lost = True
        import os

        with contextlib.suppress(OSError, ValueError, AttributeError):
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, sys.stdout.fileno())
            os.close(null)
        warnings.warn(f"the result line could not be written to stdout ({err.strerror or err}); "
                      "the output is complete", UserWarning, stacklevel=2)


def read_input(path: Path, read=None):
    """Read IN whole with the reading options (a :class:`~ilmshade.readopts.ReadOptions`), as phase ``reading``."""
    from ..io import read_heightmap
    from ..readopts import ReadOptions

    with steps("reading"):
        hm = read_heightmap(path, **(read or ReadOptions()).keywords)
    return _named_as_given(hm, path)


def _named_as_given(hm, path: Path):
    """``hm`` with its source named as IN was given where it was read through an alias (:mod:`.options`)."""
    import os

    if os.fspath(path) == str(path):
        return hm
    hm.source = str(path).encode("utf-8", "surrogateescape").decode("utf-8", "replace")
    return hm


def check_ilm_parameters(ilm_params) -> None:
    """Validate the ILM options (an :class:`~ilmshade.params.IlmParams`) before reading a possibly large input."""
    ilm_params.validate()


def describe_ilm(asked, dy, dx) -> str:
    """The ILM's parameters for a result line, a ground reach with the levels it became.

    ``asked``: the :class:`~ilmshade.params.IlmParams` from the options;
    ``dy``, ``dx``: the raster's cell sizes (metres, or the CRS's unit). E.g.
    ``D=8, L=10 (auto: 10 m), rule angle``; a geographic raster whose rows
    need different levels for the same reach, ``L=10..12 (1km: 1e+03 m)``.
    """
    bands = asked.row_bands(dy, dx)
    resolved = bands[0][2]
    text = resolved.describe()
    if asked.ground:
        from ..rays import representative_cell, resolve_levels

        how = "auto" if str(asked.levels).strip().lower() == "auto" else str(asked.levels).replace(" ", "")
        first = _levels_text(resolved.levels)
        shown = sorted({_levels_text(p.levels) for _, _, p in bands}, key=lambda t: resolve_levels(t)[-1])
        levels = shown[0] if len(shown) == 1 else f"{shown[0]}..{shown[-1]}"
        middle = bands[len(bands) // 2][2]  # the rows in the middle, as info reports
        scales = resolve_levels(middle.levels)
        cell = representative_cell(dy, dx)
        ground = ",".join(f"{level * cell:.3g}" for level in scales)
        text = text.replace(f"L={first}", f"L={levels} ({how}: {ground} m)", 1)
    return text


def _levels_text(levels) -> str:
    return ",".join(map(str, levels)) if isinstance(levels, tuple) else str(levels)


def prepare_output(input_path: Path, output_path: Path, overwrite: bool, formats=None, *,
                   creation_options=None, cog: bool = False, output_type: str = "byte",
                   driver=None, bands: int = 1) -> None:
    """Check OUT before any work: writable folder, supported format, not IN, not clobbering.

    ``formats`` (extension → name) replaces the raster formats for other outputs.
    ``creation_options`` (``--co``) are tried on a GeoTIFF in memory, so an
    option GDAL would ignore is refused now, not after the computation; so is
    an output ``driver`` (``-of``) that cannot hold ``bands`` bands of the type.
    """
    from ..errors import OutputError
    from ..io import check_output_format, check_output_path

    if output_path.exists() and input_path.exists() and output_path.resolve() == input_path.resolve():
        raise OutputError(f"{output_path} is also the input; write the result to another file")
    check_output_path(output_path, overwrite=overwrite, formats=formats, driver=driver)
    dtype = "uint8" if output_type == "byte" else "float32"
    if cog and creation_options and output_path.suffix.lower() in (".tif", ".tiff"):
        from ..io.geotiff import check_creation_options

        check_creation_options(creation_options, cog=cog, dtype=dtype)
    elif formats is None:
        check_output_format(output_path, driver, dtype=dtype, bands=bands,
                            creation_options=creation_options)
    check_files_apart(input_path, {output_path: dict(driver=driver, creation_options=creation_options,
                                                     raster=formats is None)})


def check_files_apart(input_path: Path, outputs: dict) -> None:
    """Before any work: no file an output writes (side files included) is one IN is made of, or another's.

    ``outputs``: each OUT → the keywords of :func:`ilmshade.io.footprint.files_written`
    (its ``driver``, ``creation_options``, whether it is a raster). IN's files
    are GDAL's list of them (an ENVI ``.bin`` and its ``.hdr``, the files a VRT
    reads).
    """
    from ..io.footprint import check_apart, files_read, files_written

    check_apart(files_read(input_path), {out: files_written(out, **how) for out, how in outputs.items()})


#: Above this many bytes (the in-memory estimate of :func:`ilmshade.io.limits.processing_mode`,
#: 24 bytes a cell), a raster whose outputs can be streamed streams unasked, as gdaldem keeps its
#: memory flat: 1 GiB, about 45 million cells (6 700 × 6 700). The
#: tiles are then as large as keep the tiles computed at once within half of it
#: (:func:`auto_tile_side`), so the run's peak stays near 1 GB whatever the raster.
#: ``ILMSHADE_STREAM_ABOVE`` (bytes, or a size such as 512M or 2G) changes it.
STREAM_ABOVE_BYTES = 2**30

#: The environment variable that overrides :data:`STREAM_ABOVE_BYTES`.
STREAM_ABOVE_ENV = "ILMSHADE_STREAM_ABOVE"


def stream_above_bytes() -> int:
    """The in-memory size above which a streamable raster streams unasked (:data:`STREAM_ABOVE_BYTES`).

    ``ILMSHADE_STREAM_ABOVE`` overrides it (a size as ``ILMSHADE_MEMORY_LIMIT`` takes it: ``512M``).
    """
    import os

    from ..io.limits import parse_size

    text = os.environ.get(STREAM_ABOVE_ENV, "").strip()
    if not text:
        return STREAM_ABOVE_BYTES
    try:
        return parse_size(text)
    except ValueError as err:
        raise ValueError(f"{STREAM_ABOVE_ENV}={text!r}: {err}") from None


#: The tile side the sky-view factor and openness stream in when not given, alone or together
#: (``svf --openness``): a tile's results are float32 (16 MiB a product at 2048 cells) and their
#: writer, compressing them, is slower than the threads, so up to three tiles' wait in memory. At
#: 8000², ``svf --openness`` in 2048-cell tiles peaked at 384–456 MiB and in 1024-cell ones at
#: 317–323 MiB; ``svf`` at 371–395 and 295–297 MiB; each in about 5% more time (2026-12-20,
#: docs/benchmarks.md). Their rays' halo is a few cells, so the smaller tiles read little more.
HORIZONS_TILE = 1024


def auto_tile_side(shape, halo: int, scheduler, preferred: int | None = None) -> int:
    """The tile side of a raster streamed unasked: ``preferred`` (default ``tiled.DEFAULT_CHUNKS``) or as
    large as fits in memory (``tiled.fitting_chunks``), halved while the tiles computed at once would
    take more than half of :func:`stream_above_bytes` (less the process's own
    :data:`~ilmshade.io.limits.PROCESS_BYTES`), down to 256 cells.

    Examples
    --------
    >>> auto_tile_side((100, 100), 5, None)
    2048
    >>> auto_tile_side((100, 100), 5, None, preferred=HORIZONS_TILE)
    1024
    """
    from ..io.limits import BYTES_PER_CELL, PROCESS_BYTES
    from ..tiled import DEFAULT_CHUNKS, fitting_chunks
    from ..tiled.runners import tiles_at_once

    side = fitting_chunks(shape, halo, scheduler, preferred=preferred or DEFAULT_CHUNKS)
    here = tiles_at_once(scheduler, None)
    if here is None:  # a remote cluster: its workers' memory is theirs
        return side
    budget = (stream_above_bytes() - PROCESS_BYTES) / 2
    rows, cols = (int(n) for n in shape)
    while side > 256:
        window = min(rows, side + 2 * halo) * min(cols, side + 2 * halo)
        if window * BYTES_PER_CELL * here[0] <= budget:
            break
        side //= 2
    return side


def streaming_plan(input_path: Path, output_path: Path, *, streaming, read, quiet: bool,
                   streamable: bool = True):
    """Decide how IN is processed: ``(None, shape)`` (read whole, in memory) or ``((source, chunks), shape)``.

    ``shape`` is IN's (rows, cols), or None where it is known only once read
    (the formats read whole: ``.npy``, images). ``streaming``: the run's
    :class:`.runner.StreamOptions`; ``read``: its :class:`~ilmshade.readopts.ReadOptions`.

    ``--chunks``, ``--cog`` or ``--scheduler`` stream. Otherwise a GDAL
    raster streams, with a note on stderr, where holding it in memory would
    take more than :func:`stream_above_bytes` (1 GiB) and every output can be
    streamed (``streamable``: GeoTIFFs without an alpha band), or where it is
    too large to hold comfortably in memory (more than half the available
    memory, see :func:`ilmshade.io.limits.fits_comfortably`); anything else
    is read whole.
    The tile side is then as large as fits (:func:`stream`: 2048 cells, or
    smaller ones where those would not fit in memory).
    """
    from ..errors import OutputError
    from ..io.limits import format_bytes, processing_mode, too_large_to_stream_unasked
    from ..io.source import WHOLE_FILE_SUFFIXES, open_raster

    terrain = read.keywords
    if not streaming.asked:
        if input_path.suffix.lower() in WHOLE_FILE_SUFFIXES or not input_path.is_file():
            return None, None  # read whole; the in-memory reader reports any problem
        source = open_raster(input_path, **terrain, warn=False)  # warned once, below or by the reader
        rows, cols = source.shape
        mode, need, available = processing_mode(rows, cols)
        threshold = stream_above_bytes()
        large = mode == "memory" and streamable and need > threshold
        if mode == "memory" and not large:
            return None, source.shape
        if mode == "refuse":
            raise too_large_to_stream_unasked(rows, cols, need, available, what=str(input_path))
        if large:
            why = (f"{input_path}: {rows} × {cols} cells need about {format_bytes(need)} to shade in "
                   f"memory, more than {format_bytes(threshold)}")
        else:
            why = (f"{input_path}: {rows} × {cols} cells need about {format_bytes(need)} to shade in "
                   f"memory, more than half of the {format_bytes(available)} available")
        if output_path.suffix.lower() not in (".tif", ".tiff"):
            raise OutputError(f"{why}; only GeoTIFF output can be streamed tile by tile: write a .tif")
        if not quiet:
            click.echo(f"Note: {why}: streaming it tile by tile (--chunks N to choose the tile side)",
                       err=True)
        source.warn()  # RGB to luminance, heights converted between units
        return (source, None), source.shape  # the tile side: as large as fits, up to DEFAULT_CHUNKS (stream)
    chunks, cog, scheduler = streaming.chunks, streaming.cog, streaming.scheduler
    flags = " / ".join(name for name, given in (("--chunks", chunks is not None), ("--cog", cog),
                                                ("--scheduler", scheduler is not None)) if given)
    if output_path.suffix.lower() not in (".tif", ".tiff"):
        raise OutputError(f"{flags} stream{'s' * (' / ' not in flags)} into a GeoTIFF; "
                          f"{output_path} must end in .tif or .tiff")
    source = open_raster(input_path, **terrain)
    return (source, chunks), source.shape


def open_input(input_path: Path, output_path: Path, *, warm_up, streaming, read, quiet: bool,
               streamable: bool = True):
    """How IN is processed, and its Heightmap when it is read whole: ``(plan, hm)``.

    ``plan`` is :func:`streaming_plan`'s: ``None`` to read IN whole (then
    ``hm`` is its Heightmap), else the tiles to stream (``hm`` is None).
    Meanwhile ``warm_up(cells)`` — the command's kernels on
    :func:`warm_up_cells` — runs in the background (:func:`warming_up`),
    choosing its kernels as IN's size will (IN's header gives it; the
    formats read whole are read first).
    """
    plan, shape = streaming_plan(input_path, output_path, streaming=streaming, read=read, quiet=quiet,
                                 streamable=streamable)

    def whole():
        return read_input(input_path, read)

    hm = whole() if plan is None and shape is None else None  # its shape is known only once read
    shape = hm.shape if hm is not None else shape
    cells = warm_up_cells()
    with warming_up(lambda: warm_up(cells), quiet=quiet, scale=shape[0] * shape[1] / cells.size):
        if plan is None and hm is None:
            hm = whole()
    return plan, hm


def _check_streamable(output: Path, driver, alpha: bool) -> None:
    """Streaming writes a GeoTIFF: refuse ``-of`` another driver and ``--alpha`` before any tile."""
    from ..errors import OutputError
    from ..io import output_format

    if (driver is not None and output_format(output, driver) != "GeoTIFF") or alpha:
        what = "--alpha" if alpha else f"-of {driver}"
        raise OutputError(f"{output}: streamed tile by tile, OUT is a GeoTIFF; {what} applies to outputs "
                          "written whole (drop --chunks/--cog/--scheduler, or write a .tif)")


def stream(plan, output: Path, product, *, label: str, output_type: str, creation_options,
           cog: bool, overwrite: bool, scheduler, quiet: bool, driver=None,
           alpha: bool = False, overviews: bool = False, tags=None):
    """Stream IN tile by tile into OUT (the plan from :func:`streaming_plan`), with a progress bar.

    ``product``: the :class:`ilmshade.tiled.WindowProduct` every tile runs.
    Returns ``((rows, cols), summary)``.
    """
    from ..tiled import stream_raster

    source, tile = plan
    _check_streamable(output, driver, alpha)
    product = product.for_raster(source.dy, source.dx).validate()
    if tile is None:  # not given: the default, or smaller tiles where memory is tight
        from ..tiled.product import horizons_only

        tile = auto_tile_side(source.shape, product.halo_for(source.shape), scheduler,
                              preferred=HORIZONS_TILE if horizons_only([product]) else None)
    run = reporter()
    if isinstance(run, RunProgress):
        run.labels["tiles"] = label  # the passes before it have their own names (stream_raster)
    with interruptible_by_sigterm():
        summary = stream_raster(source, output, product, chunks=tile, output_type=output_type,
                                creation_options=creation_options, cog=cog, overwrite=overwrite,
                                scheduler=scheduler, overviews=overviews, tags=tags)
    return source.shape, summary


def stream_several(plan, outputs, *, label: str, creation_options, cog: bool, overwrite: bool, scheduler,
                   overviews: bool = False, tags=None):
    """Stream IN once into several outputs of the same rays (``[(path, product), ...]``: the sky-view
    factor and openness), with a progress bar. Returns ``((rows, cols), [summary, ...])``."""
    from ..tiled import stream_together

    source, tile = plan
    for path, _ in outputs:
        _check_streamable(path, None, False)
    products = [product.for_raster(source.dy, source.dx).validate() for _, product in outputs]
    if tile is None:
        tile = auto_tile_side(source.shape, max(p.halo_for(source.shape) for p in products), scheduler,
                              preferred=HORIZONS_TILE)
    run = reporter()
    if isinstance(run, RunProgress):
        run.labels["tiles"] = label
    with interruptible_by_sigterm():
        summaries = stream_together(source, [(path, product) for (path, _), product in zip(outputs, products)],
                                    chunks=tile, creation_options=creation_options, cog=cog,
                                    overwrite=overwrite, scheduler=scheduler, overviews=overviews, tags=tags)
    return source.shape, summaries
