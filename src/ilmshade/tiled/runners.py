"""Where tiles run: a few local threads, a local dask cluster, or a running dask scheduler.

A runner has ``slots`` (tasks at once), ``queued`` (tasks submitted a slot),
``submit``, ``wait`` and ``close``; :func:`run_all` keeps it fed with a
bounded queue. dask.distributed is imported only for ``--scheduler``.
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Callable
from typing import Any

from ..errors import IlmshadeError

__all__ = ["open_runner", "parse_scheduler", "run_all", "runner_for", "tiles_at_once", "LOCAL_THREADS"]

#: Tiles computed at once on local threads, each thread's kernels using its
#: share of the cores. Two tiles at once overlap one tile's reading (GDAL) and
#: its output's compression with the other's kernels, and keep memory at a few
#: tiles.
LOCAL_THREADS = 2

#: Seconds to wait for a dask scheduler to answer.
SCHEDULER_TIMEOUT_S = 5

#: Tasks kept submitted per worker of a dask cluster, so its workers never wait for the next one
#: to arrive while results come back. Local threads are given one each, the next as soon as a tile
#: is done and before its result is written (:func:`run_all`; results waiting to be written count
#: against the slots): a thread waits only for a writer slower than the threads, and no tile is
#: computed ahead of it. Two each, a thread could finish a tile while the writer was still busy
#: with the last and start a third: svf --openness streamed at 8000² held four tiles' float32
#: results at once and peaked at 466-487 MiB (391-407 now, in the same time).
QUEUE_PER_SLOT = 2


def parse_scheduler(text: str):
    """``"local"``, ``"local:N"`` or a scheduler address → ``("local", N)`` or ``("address", text)``.

    Examples
    --------
    >>> parse_scheduler("local:2"), parse_scheduler("tcp://10.0.0.5:8786")
    (('local', 2), ('address', 'tcp://10.0.0.5:8786'))
    """
    text = str(text).strip()
    if text.lower() == "local":
        return "local", usable_cores()
    if text.lower().startswith("local:"):
        count = text.split(":", 1)[1]
        if not count.isdigit() or int(count) < 1:
            raise IlmshadeError(f"--scheduler {text}: local:N needs a number of workers N ≥ 1")
        most = max_local_workers()
        if int(count) > most:
            raise IlmshadeError(f"--scheduler {text}: this machine runs at most local:{most} (one worker "
                                f"process a core, {usable_cores()} usable here)")
        return "local", int(count)
    if not text:
        raise IlmshadeError("--scheduler needs a scheduler address (tcp://HOST:8786) or local:N")
    return "address", text


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def max_local_workers() -> int:
    """The most ``local:N`` worker processes: one a core (two on a one-core machine).

    Each worker is a process with its own interpreter and tiles; more than the
    cores run nothing faster and ``local:1000`` started workers until memory
    ran out.
    """
    return max(2, usable_cores())


#: A local tile thread's own things (:func:`window_array`); other threads have none.
_tile_thread = threading.local()


def _start_tile_thread(tiles_at_once: int) -> None:
    """A local tile thread's start: its share of the cores, and an array for its windows' heights."""
    _share_cores(tiles_at_once)
    _tile_thread.heights = None


def window_array(shape, dtype, largest: int = 0):
    """An array of ``shape`` and ``dtype`` to read a tile's window into, reused from tile to tile by a local
    tile thread (None in any other thread: a dask worker's, the caller's).

    One array a thread, made for the job's ``largest`` window (cells) at once, a smaller window a view
    of its first cells. A window of heights is a tile's largest array (2720² float32, 28 MiB, for the
    map look's tiles): read into a new one each time, the space one thread's window left was taken
    by the other's smaller arrays, and the next window grew the threads' heap; an array grown
    window by window left its smaller self behind in the same way. The array is let go when the
    thread ends (the job's runner closes).
    """
    import numpy as np

    if not hasattr(_tile_thread, "heights"):
        return None
    cells = int(shape[0]) * int(shape[1])
    dtype = np.dtype(dtype)
    held = _tile_thread.heights
    if held is None or held.dtype != dtype or held.size < cells:
        _tile_thread.heights = held = None  # the smaller one goes first
        _tile_thread.heights = held = np.empty(max(cells, int(largest)), dtype=dtype)
    return held[:cells].reshape(shape)


def _share_cores(tiles_at_once: int) -> None:
    """In a tile thread: let its parallel kernels use this thread's share of the cores.

    numba's thread count is per calling thread, so two tile threads on two
    cores run one kernel thread each instead of competing with two each.
    """
    try:
        import numba

        # numba.config sets its options through globals(), out of mypy's sight.
        numba.set_num_threads(max(1, min(numba.config.NUMBA_NUM_THREADS,  # type: ignore[attr-defined]
                                         (os.cpu_count() or 1) // tiles_at_once)))
    except (ImportError, ValueError):  # pragma: no cover - numba without threading support
        pass


class _ThreadRunner:
    """Tiles on a few local threads (the kernels are parallel themselves)."""

    def __init__(self, threads: int):
        from concurrent.futures import ThreadPoolExecutor

        self.slots = max(1, int(threads))
        self.queued = 1  # tasks submitted a thread: see QUEUE_PER_SLOT
        self._pool = ThreadPoolExecutor(self.slots, thread_name_prefix="ilmshade-tile",
                                        initializer=_start_tile_thread, initargs=(self.slots,))
        self.description = f"on {self.slots} thread{'s' * (self.slots != 1)}"

    def submit(self, fn, arg):
        return self._pool.submit(fn, arg)

    def wait(self, futures):
        from concurrent.futures import FIRST_COMPLETED, wait

        done, pending = wait(futures, return_when=FIRST_COMPLETED)
        return done, pending

    def close(self, failed: bool = False):
        self._pool.shutdown(wait=not failed, cancel_futures=True)


class _DaskRunner:
    """Tiles on a dask.distributed cluster; results come back here and are written in one pass."""

    def __init__(self, client, cluster=None, description="on a dask cluster"):
        self._client = client
        self._cluster = cluster
        workers = client.nthreads()
        self.workers = len(workers)
        self.slots = max(1, sum(workers.values()))
        self.queued = QUEUE_PER_SLOT
        self.description = description

    def submit(self, fn, arg):
        return self._client.submit(fn, arg, pure=False)

    def wait(self, futures):
        from distributed import wait

        with self._client.as_current():  # wait() asks for the current client
            result = wait(list(futures), return_when="FIRST_COMPLETED")
        return set(result.done), set(result.not_done)

    def close(self, failed: bool = False):
        with contextlib.suppress(Exception):
            self._client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()


def _probe_scheduler(address: str, timeout: float = SCHEDULER_TIMEOUT_S) -> None:
    """Connect to ``address`` and ask the scheduler who it is, all within ``timeout`` seconds.

    dask.distributed's own connect times out only until the TCP connection is
    accepted, then waits for the handshake for good: a port that accepts and
    never answers (another service, a stopped process) hung the run. One clear
    error instead, before a Client exists (one that never connected hung for
    10 s again at exit, closing itself).
    """
    import asyncio

    from distributed.comm import connect
    from distributed.security import Security

    async def ask():
        comm = await connect(address, timeout=timeout,
                             **Security().get_connection_args("client"))
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:  # connect's own timeout first (a refused port says so), then the answer's
        asyncio.run(asyncio.wait_for(ask(), timeout + 1))
    except TimeoutError:
        reason = f"it accepted the connection but did not answer within {timeout + 1:g} s"
    except (OSError, ValueError, TypeError) as err:
        reason = " ".join(str(err).split()) or type(err).__name__
    else:
        return
    raise IlmshadeError(
        f"cannot reach the dask scheduler at {address} ({reason}); check that `dask scheduler` "
        "runs there and the address (tcp://HOST:8786), or use --scheduler local:N")


def _connect(address: str):
    """A distributed Client for a running scheduler, or one clear error."""
    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        # Before a Client exists: one made for an address without a port (``foo``) failed,
        # then hung for 10 s at exit closing itself and printed a TimeoutError traceback.
        scheme, location = parse_address(address)
        if scheme in ("tcp", "tls", "ws", "wss", "ucx"):
            parse_host_port(location)
    except (ValueError, TypeError) as err:
        raise IlmshadeError(f"--scheduler {address}: not a scheduler address ({err}); give "
                            "tcp://HOST:PORT (e.g. tcp://10.0.0.5:8786) or local:N") from None
    _probe_scheduler(address)
    try:
        client = Client(address, timeout=SCHEDULER_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as err:
        reason = " ".join(str(err).split()) or type(err).__name__
        raise IlmshadeError(
            f"cannot reach the dask scheduler at {address} ({reason}); check that `dask scheduler` "
            "runs there and the address (tcp://HOST:8786), or use --scheduler local:N"
        ) from None
    try:
        workers = client.nthreads()
    except Exception:  # pragma: no cover - the scheduler went away just now
        workers = {}
    if not workers:
        client.close()
        raise IlmshadeError(f"the dask scheduler at {address} has no workers; start some with "
                            f"`dask worker {address}`")
    return client


#: Where the local cluster listens: this machine only. Its scheduler and workers need a port
#: each to talk (on 127.0.0.1, chosen by the system); their HTTP servers cannot be turned off
#: in dask.distributed, and ``dashboard_address=None`` means the default, 0.0.0.0:8787 for
#: the scheduler, so they get a system-chosen port on 127.0.0.1 with no routes served.
LOCAL_HOST = "127.0.0.1"


def _cluster_credentials():
    """TLS credentials made for this run alone: only processes given them can use its cluster.

    A scheduler on 127.0.0.1 is still open to every process of the machine,
    and a dask client can run any code on the workers. With a certificate
    authority and key that exist only in this process's memory (and, handed
    over on start, in its workers'), the scheduler and workers require TLS
    with a certificate it signed: a connection without one is refused.
    """
    try:
        from distributed.security import Security

        return Security.temporary()
    except ImportError:
        raise IlmshadeError("--scheduler local:N needs the cryptography package for its private "
                            "connections: pip install 'ilmshade[dask]'") from None


def _local_cluster(workers: int):
    """A LocalCluster of ``workers`` processes on :data:`LOCAL_HOST`, which ignore Ctrl-C.

    Its connections are TLS with credentials of this run only (:func:`_cluster_credentials`).

    Ctrl-C at the terminal reaches the whole process group, and each worker
    printed its own traceback: the workers must ignore SIGINT, and a process
    inherits that only from its parent. They are forked from multiprocessing's
    fork server, started (:func:`_forkserver_ignoring_sigint`) with SIGINT
    ignored, which its children keep. The main process ignores SIGINT only the
    moment the server starts, not while the cluster starts (a Ctrl-C in those
    seconds was lost, and the run went on to the end). A Ctrl-C while the
    cluster starts is held until it has started (half a cluster cannot be
    closed: it printed tracebacks at exit), then the cluster is closed and
    the KeyboardInterrupt goes on.
    """
    import logging

    import dask
    from distributed import LocalCluster

    from ..io.atomic import signals_held
    from ..io.limits import stream_block_cache

    cores = os.cpu_count() or 1
    kernel_threads = str(max(1, cores // workers))
    security = _cluster_credentials()
    cluster = None
    try:
        with dask.config.set({"distributed.scheduler.http.routes": [],
                              "distributed.worker.http.routes": [],
                              "distributed.worker.multiprocessing-method": "forkserver"}):
            _forkserver_ignoring_sigint()
            with signals_held():
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       protocol="tls://", security=security,
                                       host=LOCAL_HOST, dashboard_address=f"{LOCAL_HOST}:0",
                                       worker_dashboard_address=f"{LOCAL_HOST}:0",
                                       # CRITICAL: a worker losing its scheduler as a run stops logs an ERROR
                                       silence_logs=logging.CRITICAL,
                                       env={"NUMBA_NUM_THREADS": kernel_threads,
                                            "OMP_NUM_THREADS": kernel_threads,
                                            # each worker's GDAL block cache, in MiB, as the job plans it
                                            "GDAL_CACHEMAX": os.environ.get("GDAL_CACHEMAX")
                                            or str(stream_block_cache() // 2**20)})
    except BaseException:
        if cluster is not None:  # the Ctrl-C held while it started
            with contextlib.suppress(Exception):
                cluster.close()
        raise
    return cluster


def _forkserver_ignoring_sigint() -> None:
    """Start multiprocessing's fork server (with dask's preloads) with SIGINT ignored, if not yet running.

    The server keeps SIGINT ignored and so do the processes forked from it
    (it restores the dispositions it started with). Only the main thread can
    change a signal's handler; elsewhere the server starts as it is.
    """
    import signal
    from multiprocessing import forkserver

    from distributed.utils import get_mp_context

    get_mp_context()  # sets dask's preloads of the fork server (distributed), which must precede its start
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if in_main else None
    try:
        forkserver.ensure_running()
    finally:
        if in_main:
            signal.signal(signal.SIGINT, previous)


def open_runner(scheduler: str | None = None, *, threads: int | None = None):
    """Where the tiles run: local threads (default), ``local:N`` worker processes, or a scheduler.

    Parameters
    ----------
    scheduler : str, optional
        ``None``: :data:`LOCAL_THREADS` threads here. ``"local:N"``: a
        dask.distributed ``LocalCluster`` of N worker processes (one thread
        each, the cores shared out among their kernels). Anything else: the
        address of a running dask scheduler (``tcp://host:8786``), given
        :data:`SCHEDULER_TIMEOUT_S` seconds to answer.
    threads : int, optional
        Local threads when ``scheduler`` is None.

    Returns
    -------
    A runner with ``slots`` (tasks at once), ``submit``, ``wait`` and ``close``.

    Raises
    ------
    IlmshadeError
        dask.distributed not installed, a bad ``local:N``, a scheduler that
        cannot be reached or has no workers.
    """
    if scheduler is None:
        return _ThreadRunner(threads or LOCAL_THREADS)
    kind, value = parse_scheduler(scheduler)
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise IlmshadeError("--scheduler needs dask.distributed: pip install 'ilmshade[dask]'") from None
    if kind == "address":
        client = _connect(value)
        workers = len(client.nthreads())
        return _DaskRunner(client, description=f"on {workers} dask worker{'s' * (workers != 1)} at {value}")
    from distributed import Client

    cluster = _local_cluster(value)
    try:
        client = Client(cluster, security=cluster.security, set_as_default=False)
    except BaseException:
        cluster.close()
        raise
    return _DaskRunner(client, cluster, description=f"on a local dask cluster of {value} "
                                                   f"worker{'s' * (value != 1)}")


def tiles_at_once(scheduler: str | None, threads: int | None):
    """``(tiles computed at once on this machine, how they run)``, or None on a remote cluster."""
    if scheduler is None:
        at_once = max(1, int(threads or LOCAL_THREADS))
        return at_once, f"on {at_once} thread{'s' * (at_once != 1)}"
    kind, value = parse_scheduler(scheduler)
    if kind != "local":
        return None
    return value, f"on {value} local worker{'s' * (value != 1)}"


def run_all(runner, fn, tasks, on_result: Callable[[Any], None], progress=None) -> None:
    """``fn(task)`` of every task on ``runner``, a bounded number at a time; each result handed on as it finishes."""
    total = len(tasks)
    queue = iter(tasks)
    pending: set = set()
    done_count = 0

    def top_up(waiting: int = 0):
        """Tasks submitted until the slots are full, counting ``waiting`` results not yet handed on."""
        while len(pending) + waiting < runner.slots * runner.queued:
            task = next(queue, None)
            if task is None:
                return
            pending.add(runner.submit(fn, task))

    top_up()
    while pending:
        done, pending = runner.wait(pending)
        failed = any(future.exception() for future in done)
        while done:  # each result let go once handed on: a future kept would hold it through the next wait
            future = done.pop()
            if not failed:  # the next tile starts while this one is handed on (written); those waiting count
                top_up(len(done))
            on_result(future.result())
            del future
            done_count += 1
            if progress is not None:
                progress(done_count, total)
        top_up()


@contextlib.contextmanager
def runner_for(runner, scheduler, threads):
    """``runner``, or one opened (:func:`open_runner`) and closed around the block."""
    own = runner is None
    if own:
        runner = open_runner(scheduler, threads=threads)
    failed = True
    try:
        yield runner
        failed = False
    finally:
        if own:
            runner.close(failed=failed)
