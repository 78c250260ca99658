"""``--scheduler local:N``: listens on this machine only, no dashboard, and Ctrl-C is one line.

The local dask cluster's scheduler and workers need ports to talk to each
other; each must be on 127.0.0.1, none on the dashboard's 8787 (which
``dashboard_address=None`` used to open on every interface). Ctrl-C reaches
the whole process group: the workers ignore it, and the main process stops
them, printing one line instead of a traceback from every worker.
"""

from __future__ import annotations

import os
import signal
import time

import distributed  # noqa: F401,E402  (the test extra installs it: never skipped)
import numpy as np
import pytest
import rasterio
from affine import Affine

from faultkit import error_lines, start_cli, temp_files

DASHBOARD_PORT = 8787


def _listening(pids) -> list[tuple[int, str, int]]:
    """(pid, address, port) of every TCP socket listening in these processes."""
    try:
        import psutil
    except ImportError:  # pragma: no cover - psutil comes with distributed
        return _listening_proc(pids)
    out = []
    for pid in pids:
        for conn in psutil.Process(pid).net_connections(kind="tcp"):
            if conn.status == psutil.CONN_LISTEN:
                out.append((pid, conn.laddr.ip, conn.laddr.port))
    return out


def _listening_proc(pids):  # pragma: no cover - without psutil
    inodes = {}
    for pid in pids:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
            if target.startswith("socket:["):
                inodes[target[8:-1]] = pid
    out = []
    for table, family in (("/proc/net/tcp", 4), ("/proc/net/tcp6", 6)):
        with open(table) as fh:
            for line in fh.readlines()[1:]:
                parts = line.split()
                if parts[3] != "0A" or parts[9] not in inodes:  # 0A: LISTEN
                    continue
                address, port = parts[1].split(":")
                if family == 4:
                    ip = ".".join(str(int(address[i:i + 2], 16)) for i in (6, 4, 2, 0))
                else:
                    ip = "::1" if address == "0" * 24 + "01000000" else address
                out.append((inodes[parts[9]], ip, int(port, 16)))
    return out


def _family(pid):
    import psutil

    me = psutil.Process(pid)
    return [pid] + [child.pid for child in me.children(recursive=True)]


def test_local_cluster_listens_on_localhost_only():
    from ilmshade.tiled import open_runner

    before = set(_listening([os.getpid()]))
    runner = open_runner("local:2")
    try:
        assert runner.submit(sum, [1, 2]).result() == 3
        sockets = [s for s in _listening(_family(os.getpid())) if s not in before]
    finally:
        runner.close()
    assert len(sockets) >= 3  # the scheduler and two workers at least
    assert all(port != DASHBOARD_PORT for _, _, port in sockets), sockets
    assert all(ip == "127.0.0.1" for _, ip, _ in sockets), sockets


@pytest.mark.parametrize("moment", ["while-the-cluster-starts", "while-the-workers-run"])
def test_ctrl_c_on_local_cluster_is_one_line(tmp_path, moment):
    # While the cluster started, SIGINT was ignored in the main process too (so that the workers
    # inherited it): a Ctrl-C then was lost and the run went on to its end.
    n = 3000
    z = (np.add.outer(np.sin(np.arange(n) / 37.0), np.cos(np.arange(n) / 23.0)) * 500).astype(np.float32)
    dem = tmp_path / "dem.tif"
    with rasterio.open(dem, "w", driver="GTiff", width=n, height=n, count=1, dtype="float32",
                       crs="EPSG:32617", transform=Affine(30, 0, 5e5, 0, -30, 4e6), tiled=True) as dst:
        dst.write(z, 1)
    out = tmp_path / "out"
    out.mkdir()
    proc = start_cli("shade", dem, out / "shaded.tif", "--chunks", "256", "--scheduler", "local:2",
                     "-L", "80")
    try:
        import psutil

        deadline = time.monotonic() + 120
        starting = moment == "while-the-cluster-starts"
        # The first worker process (beside the fork server and resource tracker): the cluster is
        # still starting (its workers import and connect for a second or more); or a second later.
        while len(_family(proc.pid)) < 4 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02 if starting else 0.1)
        if not starting:
            time.sleep(1.0)
        assert proc.poll() is None, "the run finished before Ctrl-C; make the raster larger"
        family = _family(proc.pid)
        os.killpg(proc.pid, signal.SIGINT)  # as the terminal does: the whole process group
        _, stderr = proc.communicate(timeout=120)  # seconds when it works; a busy machine is slow
    finally:
        if proc.poll() is None:  # pragma: no cover - only if the test failed
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    lines = error_lines(stderr)  # the first run's "compiling" note is no error
    assert proc.returncode != 0
    assert "Traceback" not in stderr, stderr
    assert len(lines) <= 1, stderr
    assert not list(out.iterdir()) and not temp_files(out)
    time.sleep(0.5)
    alive = [pid for pid in family if psutil.pid_exists(pid)
             and psutil.Process(pid).status() != psutil.STATUS_ZOMBIE]
    assert not alive, f"worker processes left running: {alive}"  # the workers went with it


def _answers(address: str, security) -> bool:
    """Whether the dask server at ``address`` answers an ``identity`` call made with ``security``'s credentials."""
    import asyncio

    from distributed.comm import connect

    async def ask():
        comm = await connect(address, timeout=2, **security.get_connection_args("client"))
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        reply = asyncio.run(asyncio.wait_for(ask(), 4))
    except Exception:  # noqa: BLE001 - refused, in whatever way the TLS layer says it
        return False
    return isinstance(reply, dict) and "type" in reply


def test_local_cluster_refuses_connections_without_this_runs_credentials():
    from distributed.security import Security

    from ilmshade.tiled import open_runner

    runner = open_runner("local:2")
    try:
        assert runner.submit(sum, [1, 2]).result() == 3
        client = runner._client
        own = client.security
        addresses = [client.scheduler.address, *client.nthreads()]  # the scheduler and each worker
        assert all(address.startswith("tls://") for address in addresses), addresses
        for address in addresses:
            assert _answers(address, own)  # the run itself gets in
            plain = address.replace("tls://", "tcp://", 1)
            assert not _answers(plain, Security()), plain  # a plain client, as any local process
            assert not _answers(address, Security()), address  # TLS without a certificate
            assert not _answers(address, Security.temporary()), address  # a certificate of its own
    finally:
        runner.close()
