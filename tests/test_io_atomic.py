"""Atomic output: an existing file is never touched without overwrite, and failures leave nothing."""

from __future__ import annotations

import errno
import os
import stat

import numpy as np
import pytest

import ilmshade.io.atomic as atomic_module
from ilmshade.errors import OutputError
from ilmshade.io import atomic_output, check_output_path, geotiff, npy, png, write_raster


@pytest.fixture
def intensity():
    return np.linspace(0.0, 1.0, 12).reshape(3, 4)


def names(folder):
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.parametrize("name", ["out.tif", "out.tiff", "out.png", "out.npy"])
def test_existing_output_is_kept_without_overwrite(tmp_path, intensity, name):
    target = tmp_path / name
    target.write_bytes(b"precious")
    with pytest.raises(OutputError, match=rf"{name} exists; pass overwrite=True to replace it"):
        write_raster(target, intensity)
    assert target.read_bytes() == b"precious"
    assert names(tmp_path) == [name]


@pytest.mark.parametrize("name", ["out.tif", "out.png", "out.npy"])
def test_overwrite_replaces(tmp_path, intensity, name):
    target = tmp_path / name
    target.write_bytes(b"old")
    target.chmod(0o640)
    write_raster(target, intensity, overwrite=True)
    assert target.read_bytes() != b"old" and target.stat().st_size > 20
    assert stat.S_IMODE(target.stat().st_mode) == 0o640  # the replaced file's permissions are kept
    assert names(tmp_path) == [name]


def test_new_file_gets_umask_permissions(tmp_path, intensity):
    old = os.umask(0o027)
    try:
        out = write_raster(tmp_path / "out.tif", intensity)
    finally:
        os.umask(old)
    assert stat.S_IMODE(out.stat().st_mode) == 0o640  # not mkstemp's 0600


def test_missing_folder(tmp_path, intensity):
    with pytest.raises(OutputError, match=r"output folder .*missing does not exist; create it first"):
        write_raster(tmp_path / "missing" / "out.tif", intensity)
    assert names(tmp_path) == []


def test_parent_is_a_file_or_path_is_a_folder(tmp_path, intensity):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match=r"output folder .*file is not a folder"):
        check_output_path(tmp_path / "file" / "out.tif")
    (tmp_path / "dir.tif").mkdir()
    with pytest.raises(OutputError, match=r"dir\.tif is a folder; give the name of the file to write"):
        write_raster(tmp_path / "dir.tif", intensity, overwrite=True)


@pytest.mark.parametrize("name, message", [
    ("out.obj", r"out\.obj: cannot write '\.obj' files; the output must end in \.tif or \.tiff "
                r"\(GeoTIFF\), \.png, \.npy or the extension of a GDAL driver"),
    ("out", r"out: has no file extension; the output must end in"),
    ("out.docx", r"cannot write '\.docx' files"),
])
def test_unsupported_extension(tmp_path, intensity, name, message):
    with pytest.raises(OutputError, match=message):
        write_raster(tmp_path / name, intensity)
    assert names(tmp_path) == []


def test_upper_case_extension(tmp_path, intensity):
    assert write_raster(tmp_path / "OUT.TIF", intensity).exists()


def test_check_output_path(tmp_path):
    assert check_output_path(tmp_path / "a.tif") == tmp_path / "a.tif"
    (tmp_path / "a.tif").write_bytes(b"x")
    with pytest.raises(OutputError, match="exists"):
        check_output_path(tmp_path / "a.tif")
    assert check_output_path(tmp_path / "a.tif", overwrite=True) == tmp_path / "a.tif"


def _failing_after_temp_exists(tmp_path, real_name_pattern):
    """A writer stand-in that checks the temporary file is there, writes junk, and fails."""
    seen = []

    def fail(*args, **kwargs):
        # a temporary file beside OUT, or OUT's name in a set's temporary folder (world file and image together)
        suffix = "." + real_name_pattern.rsplit(".", 1)[-1]
        temps = [p for p in tmp_path.iterdir() if p.name.startswith(".out.") and p.name.endswith(real_name_pattern)]
        temps += [p for folder in tmp_path.iterdir() if folder.is_dir() and folder.name.startswith(".out.")
                  and folder.name.endswith(".tmp.d") for p in folder.iterdir() if p.name == "out" + suffix]
        assert len(temps) == 1, names(tmp_path)
        temps[0].write_bytes(b"half written")
        seen.append(temps[0])
        raise RuntimeError("disk on fire")

    return fail, seen


def test_geotiff_failure_leaves_nothing(tmp_path, intensity, monkeypatch):
    fail, seen = _failing_after_temp_exists(tmp_path, ".tmp.tif")
    monkeypatch.setattr(geotiff, "_write_bands", fail)
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_raster(tmp_path / "out.tif", intensity)
    assert seen and names(tmp_path) == []


def test_geotiff_failure_keeps_the_existing_file(tmp_path, intensity, monkeypatch):
    (tmp_path / "out.tif").write_bytes(b"precious")
    fail, seen = _failing_after_temp_exists(tmp_path, ".tmp.tif")
    monkeypatch.setattr(geotiff, "_write_bands", fail)
    with pytest.raises(RuntimeError):
        write_raster(tmp_path / "out.tif", intensity, overwrite=True)
    assert seen and names(tmp_path) == ["out.tif"]
    assert (tmp_path / "out.tif").read_bytes() == b"precious"


def test_png_and_npy_failures_leave_nothing(tmp_path, intensity, monkeypatch):
    fail, seen = _failing_after_temp_exists(tmp_path, ".tmp.png")
    monkeypatch.setattr("PIL.Image.Image.save", fail)
    with pytest.raises(RuntimeError):
        write_raster(tmp_path / "out.png", intensity)
    assert seen and names(tmp_path) == []
    fail, seen = _failing_after_temp_exists(tmp_path, ".tmp.npy")
    monkeypatch.setattr(np, "save", fail)
    with pytest.raises(RuntimeError):
        write_raster(tmp_path / "out.npy", intensity)
    assert seen and names(tmp_path) == []


def test_keyboard_interrupt_removes_temp(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with atomic_output(tmp_path / "out.tif") as tmp:
            tmp.write_bytes(b"partial")
            (tmp.parent / (tmp.name + ".aux.xml")).write_text("<PAMDataset/>")
            raise KeyboardInterrupt
    assert names(tmp_path) == []


def test_temp_name_and_location(tmp_path):
    with atomic_output(tmp_path / "shaded.tif") as tmp:
        assert tmp.parent == tmp_path
        assert tmp.name.startswith(".shaded.") and tmp.name.endswith(".tmp.tif")
        assert tmp.exists() and not (tmp_path / "shaded.tif").exists()
        tmp.write_bytes(b"data")
    assert names(tmp_path) == ["shaded.tif"]
    assert (tmp_path / "shaded.tif").read_bytes() == b"data"


def test_side_files_travel_with_the_output(tmp_path):
    with atomic_output(tmp_path / "out.tif") as tmp:
        tmp.write_bytes(b"data")
        (tmp.parent / (tmp.name + ".aux.xml")).write_text("<PAMDataset/>")
    assert names(tmp_path) == ["out.tif", "out.tif.aux.xml"]


def test_file_appearing_meanwhile_is_not_replaced(tmp_path):
    with pytest.raises(OutputError, match="exists; pass overwrite=True"):
        with atomic_output(tmp_path / "out.npy") as tmp:
            tmp.write_bytes(b"mine")
            (tmp_path / "out.npy").write_bytes(b"theirs")
    assert (tmp_path / "out.npy").read_bytes() == b"theirs"
    assert names(tmp_path) == ["out.npy"]


def test_without_hard_links(tmp_path, monkeypatch):
    def no_link(src, dst):
        raise OSError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(atomic_module.os, "link", no_link)
    with atomic_output(tmp_path / "out.npy") as tmp:
        tmp.write_bytes(b"mine")
    assert (tmp_path / "out.npy").read_bytes() == b"mine"
    assert names(tmp_path) == ["out.npy"]


def test_existing_file_refused_before_any_temp(tmp_path):
    (tmp_path / "out.tif").write_bytes(b"x")
    entered = False
    with pytest.raises(OutputError):
        with atomic_output(tmp_path / "out.tif"):
            entered = True
    assert not entered and names(tmp_path) == ["out.tif"]


def test_format_writers_write_to_the_given_name(tmp_path):
    # the temporary name must not confuse format detection (GTiff is named explicitly)
    target = tmp_path / "x.weird"
    geotiff.write(target, [np.zeros((2, 2), np.uint8)], dtype="uint8", nodata=0)
    assert target.read_bytes()[:2] in (b"II", b"MM")
    png.write(tmp_path / "y.weird", np.zeros((2, 2), np.uint8))
    assert (tmp_path / "y.weird").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    npy.write(tmp_path / "z.weird", np.zeros((2, 2)))
    assert (tmp_path / "z.weird").read_bytes()[:6] == b"\x93NUMPY"


def test_temp_name_holds_the_pid_and_matches_the_stale_pattern(tmp_path):
    with atomic_output(tmp_path / "shaded.tif") as tmp:
        assert f".ilmshade-{os.getpid()}-" in tmp.name
        assert atomic_module.TEMP_PATTERN.fullmatch(tmp.name)
        tmp.write_bytes(b"data")


def test_stale_temporaries_of_gone_processes_only_are_removed(tmp_path):
    import subprocess

    child = subprocess.Popen(["true"])
    child.wait()
    host = atomic_module._host_tag()
    stale = f".a.ilmshade-{child.pid}-{host}-abcdefgh.tmp.tif"
    other_host = "000000" if host != "000000" else "111111"
    kept = [f".a.ilmshade-{os.getpid()}-{host}-abcdefgh.tmp.tif",  # alive: this process
            f".a.ilmshade-{os.getppid()}-{host}-abcdefgh.tmp.tif",  # alive: its parent
            f".a.ilmshade-{child.pid}-{other_host}-abcdefgh.tmp.tif",  # judged on its own host only
            f".a.ilmshade-{child.pid}-{host}-abcdefgh.tmp.tif.bak", "a.tif"]  # not our pattern
    for name in [stale, stale + ".aux.xml", *kept]:
        (tmp_path / name).write_bytes(b"x")
    (tmp_path / f".d.ilmshade-{child.pid}-{host}-abcdefgh.tmp.tif").mkdir()  # not a file
    removed = atomic_module.remove_stale_temporaries(tmp_path)
    assert sorted(p.name for p in removed) == sorted([stale, stale + ".aux.xml"])
    assert not (tmp_path / stale).exists()
    assert all((tmp_path / name).exists() for name in kept)


def test_stale_temporary_folders_of_gone_processes_are_removed_with_their_files(tmp_path):
    """A set written ``together`` (issue 25) leaves a folder when its process is killed: the sweep removes it."""
    import subprocess

    child = subprocess.Popen(["true"])
    child.wait()
    host = atomic_module._host_tag()
    stale = tmp_path / f".a.ilmshade-{child.pid}-{host}-abcdefgh.tmp.d"
    live = tmp_path / f".a.ilmshade-{os.getpid()}-{host}-abcdefgh.tmp.d"
    for folder in (stale, live):
        folder.mkdir()
        (folder / "a.ers").write_text("header")
        (folder / "a").write_bytes(b"data")
    removed = atomic_module.remove_stale_temporaries(tmp_path)
    assert removed == [stale] and not stale.exists() and sorted(p.name for p in live.iterdir()) == ["a", "a.ers"]


def test_a_set_written_together_is_published_under_its_own_names(tmp_path):
    (tmp_path / "out.ers").write_text("old header")
    with atomic_output(tmp_path / "out.ers", overwrite=True, together=True) as tmp:
        assert tmp.name == "out.ers" and atomic_module._is_temp_folder(tmp.parent.name)
        tmp.write_text("header naming out")
        (tmp.parent / "out").write_bytes(b"data")
    assert names(tmp_path) == ["out", "out.ers"] and (tmp_path / "out.ers").read_text() == "header naming out"
    with pytest.raises(OSError, match="disk on fire"):
        with atomic_output(tmp_path / "out.ers", overwrite=True, together=True) as tmp:
            (tmp.parent / "out").write_bytes(b"half")
            raise OSError("disk on fire")
    assert names(tmp_path) == ["out", "out.ers"] and (tmp_path / "out").read_bytes() == b"data"


def test_without_overwrite_a_set_replaces_side_files_only(tmp_path):
    (tmp_path / "out.pgw").write_text("orphan world file")  # of a deleted out.png: replaced
    with atomic_output(tmp_path / "out.png", together=True) as tmp:
        tmp.write_bytes(b"png")
        (tmp.parent / "out.pgw").write_text("new world file")
    assert (tmp_path / "out.pgw").read_text() == "new world file"
    (tmp_path / "out").write_bytes(b"someone's file")  # an ERS data file's name: never replaced
    with pytest.raises(OutputError, match="out exists"):
        with atomic_output(tmp_path / "out.ers", together=True) as tmp:
            tmp.write_text("header")
            (tmp.parent / "out").write_bytes(b"data")
    assert names(tmp_path) == ["out", "out.pgw", "out.png"] and (tmp_path / "out").read_bytes() == b"someone's file"


def test_an_older_files_sidecars_are_removed_with_the_rename(tmp_path):
    out = tmp_path / "out.tif"
    out.write_bytes(b"old")
    for suffix in atomic_module.SIDECAR_SUFFIXES:
        (tmp_path / f"out.tif{suffix}").write_bytes(b"old side file")
    with atomic_output(out, overwrite=True) as tmp:
        tmp.write_bytes(b"new")
        (tmp.parent / (tmp.name + ".aux.xml")).write_text("<PAMDataset/>")
    assert names(tmp_path) == ["out.tif", "out.tif.aux.xml"]
    assert (tmp_path / "out.tif.aux.xml").read_text() == "<PAMDataset/>"


def test_output_group_writes_all_or_none(tmp_path):
    (tmp_path / "b.txt").write_text("old")
    with pytest.raises(OSError, match="disk on fire"):
        with atomic_module.output_group():
            with atomic_output(tmp_path / "a.txt") as tmp:
                tmp.write_text("a")
            assert [n for n in names(tmp_path) if not n.startswith(".")] == ["b.txt"]  # not renamed yet
            with atomic_output(tmp_path / "b.txt", overwrite=True) as tmp:
                raise OSError("disk on fire")
    assert names(tmp_path) == ["b.txt"] and (tmp_path / "b.txt").read_text() == "old"
    with atomic_module.output_group():
        for name in ("a.txt", "b.txt"):
            with atomic_output(tmp_path / name, overwrite=True) as tmp:
                tmp.write_text("new")
    assert names(tmp_path) == ["a.txt", "b.txt"] and (tmp_path / "b.txt").read_text() == "new"


def test_verify_rejects_a_truncated_geotiff(tmp_path):
    out = tmp_path / "out.tif"
    write_raster(out, np.random.default_rng(0).random((300, 300)))
    data = out.read_bytes()
    cut = tmp_path / "cut.tif"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(OutputError, match="incomplete"):
        geotiff.verify(cut)
    geotiff.verify(out)


def test_signals_held_defers_sigterm_whichever_thread_the_kernel_hands_it_to():
    # A process-directed signal goes to any thread that does not block it (numba's and GDAL's
    # workers), and Python then runs the handler in the main thread: a signal mask on the
    # main thread alone held nothing, and a temporary file could be left unnamed.
    import signal
    import threading
    import time

    from ilmshade.io.atomic import signals_held

    order = []
    stop = threading.Event()
    worker = threading.Thread(target=stop.wait, daemon=True)  # a thread that blocks no signal
    worker.start()
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: order.append("handled"))
    try:
        with signals_held():
            os.kill(os.getpid(), signal.SIGTERM)
            deadline = time.monotonic() + 0.5
            while time.monotonic() < deadline and not order:
                time.sleep(0.01)  # time for the handler to run, were it not held
            order.append("block ended")
        deadline = time.monotonic() + 60.0  # at once, unless the machine is very busy
        while time.monotonic() < deadline and len(order) < 2:
            time.sleep(0.01)
    finally:
        signal.signal(signal.SIGTERM, previous)
        stop.set()
    assert order == ["block ended", "handled"]


def test_an_image_written_without_gdal_loses_an_older_world_file_in_any_case(tmp_path):
    """A rendered frame over an older georeferenced out.png must not inherit its .pgw or .PGW."""
    for name in ("out.png", "out.pgw", "out.PGW", "out.wld", "other.pgw"):
        (tmp_path / name).write_text("old")
    with atomic_output(tmp_path / "out.png", overwrite=True) as tmp:
        tmp.write_bytes(b"frame")
    assert names(tmp_path) == ["other.pgw", "out.png"]
