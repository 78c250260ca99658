"""Nothing lost at the edges (issue 25): special files, runaway work, paths GDAL reads as given,
files a run would write over its own input, two outputs all or none, a cluster only this run can use.

Each bad case must fail cleanly (:func:`faultkit.assert_clean_failure`: non-zero exit, exactly one
``Error:`` line, nothing left behind, an existing output unchanged); each valid one must give the
same output as its plain spelling.
"""

from __future__ import annotations

import os
import shutil
import socket
import threading
import traceback
import zipfile

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner

from faultkit import assert_clean_failure, run_cli, snapshot
from ilmshade.cli import main

SHAPE = (50, 60)


def write_dem(path, z=None, driver="GTiff", **extra):
    z = np.add.outer(np.arange(SHAPE[0]) * 0.7, np.sin(np.arange(SHAPE[1]) / 3.0) * 9).astype(np.float32) \
        if z is None else z
    with rasterio.open(path, "w", driver=driver, width=z.shape[1], height=z.shape[0], count=1,
                       dtype="float32", crs="EPSG:32617",
                       transform=Affine(30.0, 0.0, 500000.0, 0.0, -30.0, 4000000.0), **extra) as dst:
        dst.write(z, 1)
    return path


@pytest.fixture
def folder(tmp_path):
    write_dem(tmp_path / "dem.tif")
    (tmp_path / "out.tif").write_bytes(b"an existing output that must survive\n")
    return tmp_path


def invoke(argv, env=None):
    """``ilmshade ARGV`` through click's runner: (exit status, stderr with any escaped traceback)."""
    result = CliRunner().invoke(main, [str(a) for a in argv], env=env, prog_name="ilmshade")
    stderr = result.stderr
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        stderr += "".join(traceback.format_exception(result.exception))
    return result.exit_code, stderr


def fails_cleanly(folder, argv, env=None) -> str:
    before = snapshot(folder)
    code, stderr = invoke(argv, env)
    return assert_clean_failure(code, stderr, folder, before)


def read(path):
    with rasterio.open(path) as src:
        return src.read(1)


# --- 9. Hangs and runaway work -------------------------------------------------------------------

def test_color_fifo_is_refused_without_waiting_for_a_writer(folder):
    os.mkfifo(folder / "ramp.txt")
    line = fails_cleanly(folder, ["shade", folder / "dem.tif", folder / "out.tif", "--overwrite",
                                  "--color", folder / "ramp.txt"])
    assert "not a regular file" in line


def test_color_device_is_refused_without_reading_it(folder):
    line = fails_cleanly(folder, ["shade", folder / "dem.tif", folder / "new.tif", "--color", "/dev/zero"])
    assert "not a regular file" in line


def test_color_file_too_large_is_refused(folder):
    from ilmshade.color import MAX_COLOR_FILE_BYTES

    (folder / "huge.txt").write_bytes(b"0 0 0 0\n" * (MAX_COLOR_FILE_BYTES // 8 + 1))
    line = fails_cleanly(folder, ["shade", folder / "dem.tif", folder / "new.tif", "--color", folder / "huge.txt"])
    assert "larger than" in line


@pytest.fixture
def silent_port():
    """A port on 127.0.0.1 that accepts connections and never says a word."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    accepted = []
    stop = threading.Event()

    def accept():
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                accepted.append(server.accept()[0])
            except OSError:
                continue

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    yield server.getsockname()[1]
    stop.set()
    thread.join()
    for conn in accepted:
        conn.close()
    server.close()


def test_scheduler_that_accepts_and_never_answers_is_one_line(folder, silent_port):
    before = snapshot(folder)
    proc = run_cli("shade", folder / "dem.tif", folder / "out.tif", "--overwrite",
                   "--scheduler", f"tcp://127.0.0.1:{silent_port}", timeout=240)
    line = assert_clean_failure(proc.returncode, proc.stderr, folder, before)
    assert "did not answer" in line


def test_local_cluster_larger_than_the_machine_is_refused(folder):
    line = fails_cleanly(folder, ["shade", folder / "dem.tif", folder / "out.tif", "--overwrite",
                                  "--scheduler", "local:1000"])
    assert "at most local:" in line


@pytest.mark.parametrize("sampling", ["every", "rvt"])
@pytest.mark.parametrize("noise", [0, 1, 3])
def test_horizon_plan_cut_to_the_grid_changes_nothing(sampling, noise):
    from ilmshade.horizon import PRODUCTS, horizon_plan
    from ilmshade.kernels import Mode
    from ilmshade.kernels.driver import run_plan
    from ilmshade.terrain import as_grid

    shape = (23, 31)
    rng = np.random.default_rng(3)
    z = (rng.random(shape) * 40 + np.add.outer(np.arange(shape[0]), np.arange(shape[1]))).astype(np.float32)
    z[5:7, 9:12] = np.nan
    heights, dy, dx = as_grid(z, (2.0, 3.0), 1.0)
    for radius in (70, 250):  # beyond the grid; with noise 3 at 250 every ray starts outside it
        full = horizon_plan(16, radius, sampling=sampling, noise=noise)
        cut = horizon_plan(16, radius, sampling=sampling, noise=noise, shape=shape)
        assert cut.reach <= max(shape) - 1 or cut.samples == 1
        assert cut.samples < full.samples
        for mode in (PRODUCTS["svf"], PRODUCTS["openness"], Mode.HORIZONS):
            for backend in ("numba", "numpy"):
                a = run_plan(heights, full, dy, dx, mode, backend=backend)
                b = run_plan(heights, cut, dy, dx, mode, backend=backend)
                for x, y in zip(*((a, b) if isinstance(a, tuple) else ((a,), (b,)))):
                    np.testing.assert_array_equal(x, y)


def test_svf_radius_beyond_the_raster_is_cut_before_any_work(folder):
    # --radius 10**9 laid out 10**9 samples a ray (7.8 GB) before failing; now the grid's 59.
    for radius in ("59", "1000000000"):
        code, stderr = invoke(["svf", folder / "dem.tif", folder / f"svf{radius}.tif", "--radius", radius, "-q"])
        assert code == 0, stderr
    np.testing.assert_array_equal(read(folder / "svf59.tif"), read(folder / "svf1000000000.tif"))
    from ilmshade.tiled import WindowProduct

    assert WindowProduct("svf", horizon=(16, 10**9, "every")).halo_for(SHAPE) == max(SHAPE) - 1


# --- 12. Valid input refused or misread ---------------------------------------------------------

@pytest.mark.parametrize("command, suffix", [("shade", ".tif"), ("export", ".glb"), ("render", ".png")])
def test_file_names_that_are_not_utf8_are_read_and_written(folder, command, suffix):
    # Latin-1 bytes in a name: Python keeps them as surrogates, which GDAL (through rasterio) refused.
    latin = folder / (os.fsdecode(b"d\xe9m") + ".tif")
    shutil.copy(folder / "dem.tif", latin)
    out = folder / (os.fsdecode(b"r\xe9sultat") + suffix)
    extra = ["--size", "64", "48"] if command == "render" else []
    code, stderr = invoke([command, latin, out, "-q", *extra])
    assert code == 0, stderr
    code, stderr = invoke([command, folder / "dem.tif", folder / f"plain{suffix}", "-q", *extra])
    assert code == 0, stderr
    if suffix == ".glb":
        assert out.read_bytes()[:4] == b"glTF" and abs(out.stat().st_size - (folder / "plain.glb").stat().st_size) < 64
    else:
        shutil.copy(out, folder / f"got{suffix}")  # the test's own reader takes UTF-8 names only
        np.testing.assert_array_equal(read(folder / f"got{suffix}"), read(folder / f"plain{suffix}"))
    assert not [p for p in folder.iterdir() if ".tmp" in p.name]


def test_ascii_grid_number_with_underscore_is_refused_naming_the_line(folder):
    (folder / "u.asc").write_text("ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n4 1_000 6\n")
    line = fails_cleanly(folder, ["shade", folder / "u.asc", folder / "new.tif"])
    assert "line 7" in line and "'1_000' is not a number" in line


def test_absolute_vsizip_path_is_read_as_given(folder):
    with zipfile.ZipFile(folder / "dem.zip", "w") as archive:
        archive.write(folder / "dem.tif", "dem.tif")
    code, stderr = invoke(["hillshade", f"/vsizip/{folder}/dem.zip/dem.tif", folder / "zip.tif", "-q"])
    assert code == 0, stderr
    code, stderr = invoke(["hillshade", folder / "dem.tif", folder / "plain.tif", "-q"])
    assert code == 0, stderr
    np.testing.assert_array_equal(read(folder / "zip.tif"), read(folder / "plain.tif"))


def test_url_reaches_gdal_as_typed(folder):
    line = fails_cleanly(folder, ["shade", "https://host.invalid//dem.tif", folder / "new.tif"],
                         env={"GDAL_HTTP_TIMEOUT": "1", "GDAL_HTTP_MAX_RETRY": "0"})
    assert "https://host.invalid//dem.tif" in line


def test_dataarray_with_uneven_coordinates_is_refused():
    xr = pytest.importorskip("xarray")
    from ilmshade import shade

    z = np.random.default_rng(1).random((20, 30)).astype(np.float32) * 10
    x = np.r_[np.arange(15) * 10.0, 150 + np.arange(15) * 30.0]
    uneven = xr.DataArray(z, dims=("y", "x"), coords={"y": np.arange(20) * -10.0, "x": x})
    with pytest.raises(ValueError, match="'x' coordinates are not evenly spaced"):
        shade(uneven)
    even = uneven.assign_coords(x=np.arange(30) * 10.0 + 5e5)
    assert shade(even).shape == z.shape
    assert shade(uneven, cellsize=(10.0, 10.0)).shape == z.shape  # the user says what the cells are


# --- 3, 3b. No output over a file the input is read from ------------------------------------------

def test_gltf_buffer_is_not_written_over_an_envi_input(folder):
    write_dem(folder / "terrain.bin", driver="ENVI")
    assert (folder / "terrain.hdr").exists()
    line = fails_cleanly(folder, ["export", folder / "terrain.bin", folder / "terrain.gltf", "--overwrite"])
    assert "terrain.bin" in line and "the input is read from" in line


def test_output_a_vrt_reads_is_refused(folder):
    from rasterio.shutil import copy as gdal_copy

    gdal_copy(folder / "dem.tif", folder / "data.tif", driver="GTiff")
    gdal_copy(folder / "data.tif", folder / "in.vrt", driver="VRT")
    line = fails_cleanly(folder, ["ilm", folder / "in.vrt", folder / "data.tif", "--overwrite"])
    assert "data.tif" in line and "the input is read from" in line


def test_output_a_vrt_reads_through_a_hard_link_is_refused(folder):
    from rasterio.shutil import copy as gdal_copy

    gdal_copy(folder / "dem.tif", folder / "in.vrt", driver="VRT")
    os.link(folder / "dem.tif", folder / "alias.tif")  # another name, the same file
    fails_cleanly(folder, ["hillshade", folder / "in.vrt", folder / "alias.tif", "--overwrite"])


def test_world_file_of_the_output_is_not_the_inputs(folder):
    # dem.jpg's world file dem.wld is removed when dem.jpeg is published (a new output comes with its own)
    from PIL import Image

    Image.fromarray(np.full(SHAPE, 7, dtype=np.uint8)).save(folder / "img.jpg")
    (folder / "img.wld").write_text("30\n0\n0\n-30\n500015\n3999985\n")
    line = fails_cleanly(folder, ["hillshade", folder / "img.jpg", folder / "img.jpeg"])
    assert "img.wld" in line


def test_world_file_a_creation_option_writes_is_not_the_inputs(folder):
    # a.tif is georeferenced by a.tfw; a.tiff --co TFW=YES writes a.tfw too
    with rasterio.open(folder / "a.tif", "w", driver="GTiff", width=SHAPE[1], height=SHAPE[0], count=1,
                       dtype="float32") as dst:
        dst.write(np.add.outer(np.arange(SHAPE[0]), np.arange(SHAPE[1])).astype(np.float32), 1)
    (folder / "a.tfw").write_text("30\n0\n0\n-30\n500015\n3999985\n")
    line = fails_cleanly(folder, ["hillshade", folder / "a.tif", folder / "a.tiff", "--co", "TFW=YES"])
    assert "a.tfw" in line


def test_output_beside_the_input_with_its_own_names_is_fine(folder):
    write_dem(folder / "terrain.bin", driver="ENVI")
    code, stderr = invoke(["hillshade", folder / "terrain.bin", folder / "terrain.tif", "-q"])
    assert code == 0, stderr


# --- 7. Two outputs, all or none -----------------------------------------------------------------

def test_an_output_named_like_the_others_side_file_is_refused(folder):
    line = fails_cleanly(folder, ["openness", folder / "dem.tif", folder / "o.tif.aux.xml", "--svf", folder / "o.tif"])
    assert "o.tif.aux.xml" in line


@pytest.mark.parametrize("command, other", [("svf", "--openness"), ("openness", "--svf")])
def test_second_output_failing_leaves_the_first_unpublished(tmp_path, command, other):
    from faultkit import rough_dem

    rough_dem(tmp_path / "dem.tif", 200, seed=5)
    (tmp_path / "first.png").write_bytes(b"an existing first output\n")
    (tmp_path / "second.tif").write_bytes(b"an existing second output\n")
    before = snapshot(tmp_path)
    # The 8-bit PNG (about 40 kB) fits under the cap, the float32 GeoTIFF (about 120 kB) does not.
    proc = run_cli(command, tmp_path / "dem.tif", tmp_path / "first.png", other, tmp_path / "second.tif",
                   "--overwrite", fsize=80_000, timeout=120)
    assert_clean_failure(proc.returncode, proc.stderr, tmp_path, before)
    proc = run_cli(command, tmp_path / "dem.tif", tmp_path / "first.png", other, tmp_path / "second.tif",
                   "--overwrite", "-q", timeout=120)
    assert proc.returncode == 0, proc.stderr  # without the cap both are written
    assert (tmp_path / "first.png").stat().st_size > 1000 and (tmp_path / "second.tif").stat().st_size > 80_000


def test_two_streamed_outputs_are_published_together(folder):
    code, stderr = invoke(["svf", folder / "dem.tif", folder / "s.tif", "--openness", folder / "o.tif",
                           "--chunks", "16", "-q"])
    assert code == 0, stderr
    assert (folder / "s.tif").exists() and (folder / "o.tif").exists()


def test_output_a_vrt_of_a_vrt_reads_is_refused(folder):
    from rasterio.shutil import copy as gdal_copy

    gdal_copy(folder / "dem.tif", folder / "data.tif", driver="GTiff")
    gdal_copy(folder / "data.tif", folder / "inner.vrt", driver="VRT")
    gdal_copy(folder / "inner.vrt", folder / "outer.vrt", driver="VRT")
    line = fails_cleanly(folder, ["shade", folder / "outer.vrt", folder / "data.tif", "--overwrite"])
    assert "data.tif" in line
