"""SIGTERM and SIGKILL at several moments leave no temporary file behind for long (issue 11, class 5).

SIGTERM is caught by every command (``cli.pipeline.reports_errors``): the run
unwinds as after Ctrl-C, removes its temporary output, leaves the old output
byte-identical and exits 143 with one line. SIGKILL cannot be caught: its
temporary file (named ``.NAME.ilmshade-PID-HOST-XXXXXXXX.tmp.SUFFIX``) stays
until the next run into that folder, which removes it because PID is gone —
but never a file of a live process, nor one whose name is not exactly ours.

The moments are found without hooks in the code: "computation" is as soon as
the process has a SIGTERM handler (/proc SigCgt) and before any temporary file
exists; "write" is as soon as the temporary file appears (in-memory runs write
a float32 GeoTIFF at ZLEVEL=9 so the write lasts a while); "around the
rename" sends SIGTERM at increasing delays after the temporary file appears,
so some land just before, during and after the rename, and checks what must
hold whichever it hit.
"""

from __future__ import annotations

import hashlib
import os
import signal
import socket
import subprocess
import time

import pytest
import rasterio

from faultkit import (
    catches_signal,
    error_lines,
    group_alive,
    rough_dem,
    run_cli,
    snapshot,
    start_cli,
    temp_files,
    wait_until,
)

SLOW_WRITE = ("--output-type", "float32", "--co", "ZLEVEL=9", "--co", "NUM_THREADS=1")
STREAMED = ("--chunks", "64")


def _streamed(command):
    """STREAMED, with shade's depth look: the map look's 300-cell halo makes 64-cell tiles slow to start."""
    return STREAMED + (("--look", "depth") if command == "shade" else ())


def _host_tag() -> str:
    return hashlib.blake2s(socket.gethostname().encode(), digest_size=3).hexdigest()


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    """1000 × 1000 rough cells: about a second of work, long enough to be caught at each moment."""
    return rough_dem(tmp_path_factory.mktemp("dem") / "dem.tif", 1000, seed=5)


def _old_output(folder, name="out.tif"):
    out = folder / name
    out.write_bytes(b"the old output, which must survive")
    return out


def _finish(proc, timeout=240):
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise
    return proc.returncode, err


def _assert_terminated(returncode, stderr, folder, before):
    assert returncode == 143, f"exit {returncode}; stderr:\n{stderr}"
    assert error_lines(stderr) == ["Terminated: no output was written."], stderr
    assert not temp_files(folder)
    assert snapshot(folder) == before


@pytest.mark.parametrize("command", ["shade", "ilm", "hillshade"])
def test_sigterm_during_computation(dem, tmp_path, command):
    _old_output(tmp_path)
    before = snapshot(tmp_path)
    extra = ("-L", "60") if command != "hillshade" else ()
    proc = start_cli(command, dem, tmp_path / "out.tif", "--overwrite", *extra, *SLOW_WRITE)
    assert wait_until(lambda: catches_signal(proc.pid, signal.SIGTERM) or proc.poll() is not None,
                      timeout=240), "SIGTERM is never caught"
    assert not temp_files(tmp_path)  # still computing (or reading): nothing written yet
    proc.send_signal(signal.SIGTERM)
    _assert_terminated(*_finish(proc), tmp_path, before)


@pytest.mark.parametrize("mode", ["memory", "streamed"])
@pytest.mark.parametrize("command", ["shade", "ilm", "hillshade"])
def test_sigterm_during_write(dem, tmp_path, command, mode):
    _old_output(tmp_path)
    before = snapshot(tmp_path)
    extra = SLOW_WRITE if mode == "memory" else _streamed(command)
    proc = start_cli(command, dem, tmp_path / "out.tif", "--overwrite", *extra)
    assert wait_until(lambda: temp_files(tmp_path) or proc.poll() is not None, timeout=240)
    assert proc.poll() is None, "finished before its temporary file was seen"
    proc.send_signal(signal.SIGTERM)
    _assert_terminated(*_finish(proc), tmp_path, before)


@pytest.mark.parametrize("delay", [0.0, 0.05, 0.15, 0.3, 0.5, 0.8])
def test_sigterm_around_the_rename(dem, tmp_path, delay):
    """Whenever SIGTERM lands, OUT is the old file or the complete new one, and no temporary file stays."""
    old = _old_output(tmp_path).read_bytes()
    proc = start_cli("shade", dem, tmp_path / "out.tif", "--overwrite", *SLOW_WRITE)
    assert wait_until(lambda: temp_files(tmp_path) or proc.poll() is not None, timeout=240)
    time.sleep(delay)
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    returncode, stderr = _finish(proc)
    assert "Traceback" not in stderr
    assert not temp_files(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.tif"]
    if (tmp_path / "out.tif").read_bytes() == old:
        assert returncode == 143 and stderr.strip() == "Terminated: no output was written."
    else:  # the signal came after the rename: the new file is whole and the message says so
        # (-15: it came as the process exited, after the command had returned and unset its handler)
        assert returncode in (0, 143, -signal.SIGTERM), stderr
        with rasterio.open(tmp_path / "out.tif") as src:
            assert src.read(1).shape == (1000, 1000)
        if returncode == 143:
            assert stderr.strip().startswith("Terminated: after writing ")


@pytest.mark.parametrize("name", ["out.gif", "out.mp4"])
def test_sigterm_orbit(dem, tmp_path, name):
    _old_output(tmp_path, name)
    before = snapshot(tmp_path)
    proc = start_cli("orbit", dem, tmp_path / name, "--overwrite", "--size", "64", "48",
                     "--frames", "3000", "-L", "3")
    assert wait_until(lambda: temp_files(tmp_path) or proc.poll() is not None, timeout=240)
    assert proc.poll() is None
    time.sleep(0.3)  # rendering frames (and, for MP4, ffmpeg writing them)
    proc.send_signal(signal.SIGTERM)
    _assert_terminated(*_finish(proc), tmp_path, before)
    assert wait_until(lambda: not group_alive(proc.pid), timeout=60), "ffmpeg outlived ilmshade"


def _gone_pid() -> int:
    child = subprocess.Popen(["true"])
    child.wait()
    return child.pid


@pytest.mark.parametrize("extra", [SLOW_WRITE, _streamed("shade"), ("--cog",)], ids=["memory", "streamed", "cog"])
def test_sigkill_leaves_a_temp_file_the_next_run_removes(dem, tmp_path, extra):
    _old_output(tmp_path)
    proc = start_cli("shade", dem, tmp_path / "out.tif", "--overwrite", *extra)
    assert wait_until(lambda: temp_files(tmp_path) or proc.poll() is not None, timeout=240)
    assert proc.poll() is None
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate()
    stale = temp_files(tmp_path)
    assert stale and all(f".ilmshade-{proc.pid}-{_host_tag()}-" in name for name in stale), stale
    assert (tmp_path / "out.tif").read_bytes() == b"the old output, which must survive"

    here = _host_tag()
    keep = [f".out.ilmshade-{os.getpid()}-{here}-abcdefgh.tmp.tif",  # a live process's (ours)
            f".out.ilmshade-{_gone_pid()}-ffffff-abcdefgh.tmp.tif",  # another host's
            f".out.ilmshade-{_gone_pid()}-{here}-abc.tmp.tif",  # not exactly our pattern
            ".out.x7k2m9qa.tmp.tif"]  # the old naming: not provably ours
    for name in keep:
        (tmp_path / name).write_bytes(b"not stale")
    dead = f".other.ilmshade-{_gone_pid()}-{here}-zz9_ab01.tmp.png"
    (tmp_path / dead).write_bytes(b"stale")

    run = run_cli("shade", dem, tmp_path / "other.png", "-L", "2")
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["out.tif", "other.png", "other.pgw", "other.png.aux.xml", *keep])  # shade's PNG: world file, CRS


def test_a_sigterm_whose_exception_was_swallowed_still_publishes_nothing(tmp_path, monkeypatch):
    """SIGTERM's exception is lost where it lands in a finaliser (Python ignores it there).

    The handler also sets a flag that the writer checks before the rename: the
    run still ends as terminated, with nothing written. (It went on and
    published its output with exit 0 when the signal landed in a weakref
    callback during a streamed write.)
    """
    from click.testing import CliRunner

    from ilmshade.cli import main, pipeline
    from ilmshade.errors import STOP_REQUESTED
    from ilmshade.io import geotiff

    dem = rough_dem(tmp_path / "dem.tif", 64, seed=2)
    real = geotiff.verify

    def verify_then_signal(path, **kwargs):
        real(path, **kwargs)
        try:
            pipeline._raise_terminated(signal.SIGTERM, None)
        except KeyboardInterrupt:
            pass  # swallowed, as in a finaliser

    monkeypatch.setattr(geotiff, "verify", verify_then_signal)
    monkeypatch.setattr(pipeline, "_terminating", False)
    before = snapshot(tmp_path)
    try:
        result = CliRunner().invoke(main, ["shade", str(dem), str(tmp_path / "out.tif")])
    finally:
        STOP_REQUESTED.clear()
    assert result.exit_code == 143, result.output
    assert result.stderr.strip() == "Terminated: no output was written."
    assert snapshot(tmp_path) == before and not temp_files(tmp_path)


def test_an_exception_wrapping_sigterm_still_ends_as_terminated(monkeypatch, capsys):
    """A SIGTERM that lands during class creation surfaces as __set_name__'s RuntimeError; one
    that lands in an import's lock callback is "ignored" by Python: either way the run ends as
    terminated, exit 143, with its one line and no traceback."""
    import sys as _sys
    from types import SimpleNamespace

    from ilmshade.cli import pipeline

    @pipeline.reports_errors
    def wrapped(quiet=False):
        monkeypatch.setattr(pipeline, "_terminating", True)
        _sys.unraisablehook(SimpleNamespace(exc_type=pipeline.Terminated, exc_value=pipeline.Terminated(),
                                            exc_traceback=None, err_msg="Exception ignored in", object=None))
        raise RuntimeError("Error calling __set_name__ on 'cached_property' instance")

    with pytest.raises(SystemExit) as stop:
        wrapped()
    assert stop.value.code == 143
    err = capsys.readouterr().err
    assert err.strip() == "Terminated: no output was written.", err
