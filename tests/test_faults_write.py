"""Nothing lost at the edges of writing through GDAL (issue 25, causes 1, 2, 4, 5, 6, 8 and 11).

Every driver's output is checked before it is published (every cell read back and compared, its
georeference compared with the intended one, any error GDAL reports failing the write), a driver's
set of files is written in a private temporary folder under the final names and renamed together,
and the side files GDAL would read for OUT are those of the new output. Each failing run is checked
with ``faultkit.assert_clean_failure``: a non-zero exit, exactly one ``Error:`` line, nothing left
behind, an existing output unchanged. The full-disk cases of other drivers are in
tests/test_faults_disk.py.
"""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from affine import Affine

from faultkit import assert_clean_failure, rough_dem, run_cli, snapshot, temp_files


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    return rough_dem(tmp_path_factory.mktemp("dem") / "dem.tif", 64, seed=25)


@pytest.fixture(scope="module")
def plain_dem(tmp_path_factory):
    """The DEM without any georeference (a bare GeoTIFF): an output of it has none of its own."""
    path = tmp_path_factory.mktemp("plain") / "plain.tif"
    z = np.add.outer(np.arange(64.0), np.sin(np.arange(64.0) / 5) * 20).astype(np.float32)
    with rasterio.open(path, "w", driver="GTiff", width=64, height=64, count=1, dtype="float32") as dst:
        dst.write(z, 1)
    return path


@pytest.fixture(scope="module")
def mirrored_dem(tmp_path_factory, dem):
    """The DEM stored east to west (negative pixel width): a grid HFA cannot hold."""
    path = tmp_path_factory.mktemp("mirrored") / "mirrored.tif"
    with rasterio.open(dem) as src:
        z, profile, t = src.read(1), src.profile, src.transform
    profile["transform"] = Affine(-t.a, 0.0, t.c + t.a * src.width, 0.0, t.e, t.f)
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(z[:, ::-1], 1)
    return path


def _good_output(folder, *args):
    """A good existing output for the --overwrite half of a case, written by the same command."""
    folder.mkdir()
    ok = run_cli(*args, "-q")
    assert ok.returncode == 0, ok.stderr
    return folder


def _fails_cleanly(tmp_path, args, name, good_args=None):
    """``args`` (OUT = fresh/NAME, then good/NAME with --overwrite) fail cleanly, both times."""
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    before = snapshot(fresh)
    run = run_cli(*[str(a).replace("OUT", str(fresh / name)) for a in args])
    line = assert_clean_failure(run.returncode, run.stderr, fresh, before)
    good = _good_output(tmp_path / "good", *[str(a).replace("OUT", str(tmp_path / "good" / name))
                                             for a in (good_args or args)])
    before = snapshot(good)
    run = run_cli(*[str(a).replace("OUT", str(good / name)) for a in args], "--overwrite")
    assert_clean_failure(run.returncode, run.stderr, good, before)
    return line


# -- cause 2: an error GDAL only reports fails the run -----------------------------------------------

@pytest.mark.parametrize("command, option, good", [
    ("shade", "COMPRESS=WEBP", "COMPRESS=LZW"),  # WEBP needs 3 or 4 bands: every tile left empty
    ("ilm", "COMPRESS=JPEG", "COMPRESS=LZW"),  # JPEG cannot hold float32: every cell NaN
])
def test_an_error_gdal_only_reports_fails_the_run(dem, tmp_path, command, option, good):
    line = _fails_cleanly(tmp_path, (command, dem, "OUT", "-co", option), "out.tif",
                          good_args=(command, dem, "OUT", "-co", good))
    assert "--co" in line


# -- cause 8: a driver that cannot hold the georeference is refused ----------------------------------

def test_a_mirrored_grid_hfa_cannot_hold_is_refused(mirrored_dem, tmp_path):
    line = _fails_cleanly(tmp_path, ("hillshade", mirrored_dem, "OUT"), "out.img",
                          good_args=("hillshade", mirrored_dem, "OUT", "-of", "GTiff"))
    assert "HFA" in line and "georeference" in line


def test_a_driver_that_holds_the_grid_keeps_it_exactly(mirrored_dem, tmp_path):
    out = tmp_path / "out.bil"
    run = run_cli("hillshade", mirrored_dem, out, "-of", "EHdr", "-q")
    assert run.returncode == 0, run.stderr
    with rasterio.open(mirrored_dem) as src, rasterio.open(out) as got:
        assert got.transform == src.transform and got.crs == src.crs


# -- cause 4: drivers whose header names its data file -----------------------------------------------

@pytest.mark.parametrize("driver, name, files", [
    ("ERS", "out.ers", {"out.ers", "out", "out.ers.aux.xml"}),
    ("ILWIS", "out.mpr", {"out.mpr", "out.mp#", "out.grf", "out.csy", "out.mpr.aux.xml"}),
])
def test_a_header_names_the_published_data_file(dem, tmp_path, driver, name, files):
    out = tmp_path / name
    run = run_cli("hillshade", dem, out, "-of", driver, "-q")
    assert run.returncode == 0, run.stderr
    assert {p.name for p in tmp_path.iterdir()} == files
    assert not any(".ilmshade-" in p.read_text(errors="replace") for p in tmp_path.iterdir()
                   if p.suffix in (".ers", ".mpr", ".grf"))
    with rasterio.open(dem) as src, rasterio.open(out) as got:
        assert got.transform.almost_equals(src.transform) and got.crs is not None  # ILWIS lost it
        assert got.read(1).shape == (src.height, src.width)


def test_a_pds4_label_names_the_published_image(plain_dem, tmp_path):
    out = tmp_path / "out.xml"
    run = run_cli("hillshade", plain_dem, out, "-of", "PDS4", "-q")
    assert run.returncode == 0, run.stderr
    assert {p.name for p in tmp_path.iterdir()} == {"out.xml", "out.img"}
    assert "<file_name>out.img</file_name>" in out.read_text()
    with rasterio.open(out) as got:
        assert got.read(1).shape == (64, 64)


def test_pds4_dropping_the_origin_is_refused(dem, tmp_path):
    """GDAL's PDS4 driver writes a UTM grid's x origin as 0: refused, not published wrong."""
    line = _fails_cleanly(tmp_path, ("hillshade", dem, "OUT", "-of", "PDS4"), "out.xml",
                          good_args=("hillshade", dem, "OUT", "-of", "ENVI"))
    assert "georeference" in line


# -- cause 5: a folder that is writable but not listable ---------------------------------------------

@pytest.mark.parametrize("args, files", [
    (("export", "OUT/t.gltf"), {"t.gltf", "t.bin"}),
    (("hillshade", "OUT/o.envi", "-of", "ENVI"), {"o.envi", "o.hdr", "o.envi.aux.xml"}),
    (("hillshade", "OUT/o.jpg"), {"o.jpg", "o.jgw", "o.jpg.aux.xml"}),
])
def test_a_folder_that_cannot_be_listed_gets_the_whole_set(dem, tmp_path, args, files):
    folder = tmp_path / "drop"
    folder.mkdir()
    command, out, *rest = args
    run = run_cli(command, dem, out.replace("OUT", str(folder)), *rest, "-q", unlistable=folder)
    assert run.returncode == 0, run.stderr
    assert {p.name for p in folder.iterdir()} == files  # the .bin, .hdr, .jgw under their own names


# -- cause 6: stale side files on --overwrite --------------------------------------------------------

WORLD = "10.0\n0.0\n0.0\n-10.0\n500005.0\n3999995.0\n"
TAB = ('!table\n!version 300\n!charset WindowsLatin1\n\nDefinition Table\n  File "out.tif"\n'
       '  Type "RASTER"\n  (500000,4000000) (0,0) Label "Pt 1",\n  (500640,4000000) (64,0) Label "Pt 2",\n'
       '  (500000,3999360) (0,64) Label "Pt 3"\n  CoordSys Earth Projection 8, 104, "m", 15, 0, 0.9996, '
       '500000, 0\n  Units "m"\n')


@pytest.mark.parametrize("command, name, stale, text", [
    ("hillshade", "out.tif", "out.tfw", WORLD),
    ("hillshade", "out.tif", "out.TFW", WORLD),
    ("hillshade", "out.tif", "out.tab", TAB),
    ("hillshade", "out.png", "out.PGW", WORLD),
    ("hillshade", "out.bil", "out.prj", None),
])
def test_a_stale_side_file_never_georeferences_the_new_output(plain_dem, dem, tmp_path, command, name, stale,
                                                              text):
    out = tmp_path / name
    extra = ("-of", "EHdr") if name.endswith(".bil") else ()
    if text is None:  # an older output's .prj: that of a georeferenced run
        assert run_cli(command, dem, out, *extra, "-q").returncode == 0
        assert (tmp_path / stale).exists()
    else:
        assert run_cli(command, plain_dem, out, *extra, "-q").returncode == 0
        (tmp_path / stale).write_text(text)
    with rasterio.open(out) as src:
        assert src.crs is not None or not src.transform.is_identity  # GDAL does apply it
    run = run_cli(command, plain_dem, out, *extra, "--overwrite", "-q")
    assert run.returncode == 0, run.stderr
    assert not (tmp_path / stale).exists()
    with rasterio.open(out) as src:
        assert src.transform.is_identity and src.crs is None
        assert not any(f.endswith(stale) for f in src.files)


# -- cause 11: clean lines instead of tracebacks ----------------------------------------------------

@pytest.mark.parametrize("args, name, words", [
    (("hillshade", "DEM", "OUT", "-of", "RMF"), "out.rsw", "RMF"),  # SystemError: Unknown GDAL Error
    (("hillshade", "DEM", "OUT", "-of", "Zarr"), "out.zarr", "folder"),  # "Is a directory", folder left
])
def test_a_driver_gdal_cannot_write_is_one_line(dem, tmp_path, args, name, words):
    args = [dem if a == "DEM" else a for a in args]
    line = _fails_cleanly(tmp_path, args, name,
                          good_args=[a if a not in ("RMF", "Zarr") else "ENVI" for a in args])
    assert words in line


def test_bench_checks_the_plot_format_before_the_benchmark(tmp_path):
    before = snapshot(tmp_path)
    run = run_cli("bench", "--quick", "--plot", tmp_path / "r.md", timeout=240)
    line = assert_clean_failure(run.returncode, run.stderr, tmp_path, before)
    assert ".png" in line and "Table" not in run.stdout


def test_no_temporary_folder_is_left_by_a_successful_set(dem, tmp_path):
    run = run_cli("export", dem, tmp_path / "t.gltf", "-q")
    assert run.returncode == 0, run.stderr
    assert temp_files(tmp_path) == [] and {p.name for p in tmp_path.iterdir()} == {"t.gltf", "t.bin"}


def test_a_result_line_stdout_cannot_take_leaves_a_successful_run(dem, tmp_path):
    """``> /dev/full`` after publishing: the output is complete, so the run succeeds, with one warning."""
    import subprocess

    from faultkit import cli_command

    out = tmp_path / "out.tif"
    with open("/dev/full", "w") as full:
        run = subprocess.run(cli_command("hillshade", dem, out), stdout=full, stderr=subprocess.PIPE,
                             text=True, timeout=240)
    assert run.returncode == 0, run.stderr
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("Warning: the result line could not be written")
    with rasterio.open(out) as src:
        assert src.read(1).shape == (64, 64)
    assert temp_files(tmp_path) == []


#: The ``ilmshade`` script's entry point, run with a thread that sends SIGINT once the command has
#: finished and the interpreter is exiting (it waits for this thread): the moment after publishing.
LATE_SIGINT = """
import importlib.metadata, os, signal, sys, threading, time
entry = next(e for e in importlib.metadata.entry_points(group="console_scripts") if e.name == "ilmshade")
def late():
    while threading.main_thread().is_alive():
        time.sleep(0.001)
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.5)
threading.Thread(target=late).start()
sys.argv[0] = "ilmshade"
entry.load()()
"""


def test_a_signal_after_the_work_is_done_is_no_traceback(dem, tmp_path):
    import subprocess
    import sys

    out = tmp_path / "out.tif"
    run = subprocess.run([sys.executable, "-c", LATE_SIGINT, "hillshade", str(dem), str(out)],
                         capture_output=True, text=True, timeout=240)
    assert run.returncode == 0 and run.stdout.startswith(f"wrote {out}"), run.stderr
    assert run.stderr == "" and out.exists() and temp_files(tmp_path) == []
