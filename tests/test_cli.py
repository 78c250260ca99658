"""Every command through click's runner, checking the files it writes and how it fails."""

import subprocess
import sys

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner
from PIL import Image
from rasterio.crs import CRS

from ilmshade import intensity_level_map, read_heightmap
from ilmshade.cli import main
from ilmshade.datasets import mountains_and_valleys
from ilmshade.encoding import intensity_to_byte
from ilmshade.lighting import combine, lambert, shade

NODATA = -9999.0


def from_origin(west, north, xsize, ysize):
    return Affine(xsize, 0.0, west, 0.0, -ysize, north)


def run(*args):
    result = CliRunner().invoke(main, [str(a) for a in args])
    return result


def write_dem(path, z, *, crs="EPSG:32617", transform=None, nodata=NODATA, count=1):
    z = np.asarray(z, dtype=np.float32)
    transform = transform or from_origin(500000.0, 4000000.0, 30.0, 30.0)
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=count,
                       dtype="float32", crs=CRS.from_string(crs), transform=transform,
                       nodata=nodata) as dst:
        for band in range(1, count + 1):
            dst.write(z, band)
    return path


@pytest.fixture
def dem(tmp_path):
    z = mountains_and_valleys((60, 50), seed=5).z.copy()
    z[10:14, 20:25] = NODATA  # a nodata hole
    return write_dem(tmp_path / "dem.tif", z)


def expected_heightmap(path):
    """The heights as rasterio reads them, independently of ilmshade's reader."""
    with rasterio.open(path) as src:
        z = src.read(1, masked=True).astype(np.float64).filled(np.nan)
        return z, src.crs, src.transform


def assert_failed_cleanly(result, *paths, match):
    assert result.exit_code != 0
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines and lines[-1].startswith("Error: "), result.stderr
    assert match in lines[-1], lines[-1]
    assert "Traceback" not in result.output
    for path in paths:
        assert not path.exists(), f"{path} was written"


# --- commands producing files --------------------------------------------------------------

def test_ilm_writes_float32_geotiff_with_the_georeference(dem, tmp_path):
    out = tmp_path / "ilm.tif"
    result = run("ilm", dem, out, "-D", "4", "-L", "7", "--weights", "linear", "--rule", "height")
    assert result.exit_code == 0, result.output
    z, crs, transform = expected_heightmap(dem)
    want = intensity_level_map(z, 4, 7, "linear", cellsize=30.0)
    with rasterio.open(out) as src:
        assert src.dtypes[0] == "float32"
        assert src.crs == crs and src.transform == transform
        got = src.read(1)
    np.testing.assert_allclose(got, want, atol=1e-6, equal_nan=True)
    assert np.isnan(got[11, 22]) and np.nanmin(got) < 0.95


def test_ilm_variants_from_the_command_line(dem, tmp_path):
    z, _, _ = expected_heightmap(dem)
    for args, kw in [(("-D", "16", "-L", "5,20", "--rule", "angle"),
                      dict(directions=16, levels=(5, 20), rule="angle")),
                     (("-D", "6", "-L", "30", "--sampling", "sparse", "--step", "0.5", "--rule", "height"),
                      dict(directions=6, levels=30, sampling="sparse", step=0.5))]:
        out = tmp_path / "v.tif"
        result = run("ilm", dem, out, *args, "--overwrite")
        assert result.exit_code == 0, result.output
        with rasterio.open(out) as src:
            got = src.read(1)
        np.testing.assert_allclose(got, intensity_level_map(z, cellsize=30.0, **kw), atol=1e-6,
                                   equal_nan=True)
        assert f"D={kw['directions']}" in result.output
    assert "rule angle" in run("shade", dem, tmp_path / "s.tif", "--rule", "angle").output


def test_hillshade_matches_lambert_as_bytes(dem, tmp_path):
    out = tmp_path / "hs.tif"
    result = run("hillshade", dem, out, "-az", "200", "-alt", "30", "-z", "2")
    assert result.exit_code == 0, result.output
    z, _, _ = expected_heightmap(dem)
    want = intensity_to_byte(lambert(z, 200, 30, cellsize=30.0, z_factor=2.0))
    with rasterio.open(out) as src:
        assert src.dtypes[0] == "uint8" and src.nodata == 0
        np.testing.assert_array_equal(src.read(1), want)


def test_shade_is_lambert_times_ilm(dem, tmp_path):
    out = tmp_path / "shaded.tif"
    result = run("shade", dem, out, "--look", "paper", "-L", "6", "--strength", "0.5")
    assert result.exit_code == 0, result.output
    z, _, _ = expected_heightmap(dem)
    want = combine(lambert(z, 315, 45, cellsize=30.0),
                   intensity_level_map(z, 8, 6, cellsize=30.0), 0.5)
    with rasterio.open(out) as src:
        got = src.read(1)
    np.testing.assert_array_equal(got, intensity_to_byte(want))
    assert (got == 0).sum() == 20  # exactly the nodata hole


#: The commands' defaults in the library's spelling: the map look (docs/cli.md).
COMMAND_DEFAULTS = dict(look="map")


def test_shade_float32_png_npy_and_colour(dem, tmp_path):
    z, _, _ = expected_heightmap(dem)
    # the file's float32 heights, as the command computes with them (float64 moves the ILM by ~1e-6)
    want = shade(z.astype(np.float32), cellsize=30.0, **COMMAND_DEFAULTS)
    assert run("shade", dem, tmp_path / "f.tif", "--output-type", "float32").exit_code == 0
    with rasterio.open(tmp_path / "f.tif") as src:
        np.testing.assert_allclose(src.read(1), want, atol=1e-6, equal_nan=True)
    assert run("shade", dem, tmp_path / "s.png").exit_code == 0
    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "s.png")), intensity_to_byte(want))
    assert run("shade", dem, tmp_path / "s.npy").exit_code == 0
    np.testing.assert_allclose(np.load(tmp_path / "s.npy"), want, atol=1e-6, equal_nan=True)
    result = run("shade", dem, tmp_path / "c.tif", "--color", "hypsometric")
    assert result.exit_code == 0, result.output
    with rasterio.open(tmp_path / "c.tif") as src:
        rgb = src.read()
    assert rgb.shape == (3, 60, 50)
    assert not np.array_equal(rgb[0], rgb[2])  # coloured, not gray
    assert (rgb[:, 11, 22] == 0).all()


def test_shade_reads_png_heightmap_with_height_range(tmp_path):
    gray = (np.linspace(0, 1, 40)[None, :] * np.linspace(0, 1, 30)[:, None] * 65535).astype(np.uint16)
    Image.fromarray(gray).save(tmp_path / "h.png")
    out = tmp_path / "out.png"
    result = run("shade", tmp_path / "h.png", out, "--height-range", "100", "600", "--cellsize", "10", "10")
    assert result.exit_code == 0, result.output
    heights = 100 + gray.astype(np.float64) / 65535 * 500
    hm = read_heightmap(tmp_path / "h.png", height_range=(100, 600), cellsize=(10, 10))
    np.testing.assert_allclose(hm.z, heights, rtol=1e-6)  # the gray levels mapped onto the range
    want = intensity_to_byte(shade(hm, **COMMAND_DEFAULTS))
    np.testing.assert_array_equal(np.asarray(Image.open(out)), want)


def test_info_says_what_a_reach_is_in_cells(dem):
    # 30 m cells: the auto reach is ten cells, 30m one cell, 2km 67 cells
    for levels, line in (("auto", "-L auto → L=10 cells (300 m"), ("30m", "-L 30m → L=1 cell (30 m"),
                         ("2km", "-L 2km → L=67 cells (2.01e+03 m"), ("5,20", "-L 5,20 → L=5,20 cells")):
        result = run("info", dem, "-L", levels)
        assert result.exit_code == 0 and line in result.stdout, result.output


def test_info_describes_the_file(dem):
    result = run("info", dem)
    assert result.exit_code == 0, result.output
    text = result.stdout
    assert "60 rows × 50 columns" in text
    assert "EPSG:32617" in text
    assert "-9999" in text and "(20 cells)" in text
    assert "dy 30, dx 30" in text


def test_info_geographic_per_row(tmp_path):
    z = np.arange(12.0).reshape(4, 3)
    path = write_dem(tmp_path / "geo.tif", z, crs="EPSG:4326",
                     transform=from_origin(10.0, 61.0, 0.5, 0.5))
    result = run("info", path)
    assert result.exit_code == 0, result.output
    assert "per row" in result.stdout and "WGS84" in result.stdout


def test_quiet_prints_nothing(dem, tmp_path):
    result = run("shade", dem, tmp_path / "q.tif", "-q")
    assert result.exit_code == 0 and result.output == ""


def test_demo_writes_the_papers_figures(tmp_path):
    outdir = tmp_path / "demo"
    result = run("demo", outdir, "--size", "64")
    assert result.exit_code == 0, result.output
    pngs = sorted(outdir.glob("*.png"))
    assert [p.name for p in pngs] == sorted(
        f"{t}_{f}.png" for t in ("mountains", "jacksboro")
        for f in ("fig1_lambert_vs_ilm", "fig3_heightmap_vs_ilm", "fig5_profile"))
    for png in pngs:
        with Image.open(png) as im:
            assert im.format == "PNG" and im.size[0] > 500
        assert str(png) in result.stdout
    # A second run refuses to replace them without --overwrite, and changes nothing.
    before = {p: p.read_bytes() for p in pngs}
    again = run("demo", outdir, "--size", "64")
    assert_failed_cleanly(again, match="--overwrite")
    assert {p: p.read_bytes() for p in pngs} == before
    assert run("demo", outdir, "--size", "64", "--overwrite", "-q").exit_code == 0


def test_help_of_every_command_has_an_example():
    for command in ("ilm", "hillshade", "shade", "info", "demo"):
        result = run(command, "--help")
        assert result.exit_code == 0
        assert "Example" in result.output and "ilmshade " + command in result.output


# --- bad inputs: one clear line, non-zero exit, nothing written ----------------------------

def test_missing_input(tmp_path):
    out = tmp_path / "o.tif"
    assert_failed_cleanly(run("shade", tmp_path / "nope.tif", out), out, match="nope.tif")


def test_input_that_is_not_a_raster(tmp_path):
    bad = tmp_path / "text.tif"
    bad.write_text("this is not a GeoTIFF\n")
    out = tmp_path / "o.tif"
    assert_failed_cleanly(run("shade", bad, out), out, match="text.tif")


def test_multiband_needs_band(tmp_path):
    path = write_dem(tmp_path / "two.tif", np.ones((5, 5)), count=2)
    out = tmp_path / "o.tif"
    assert_failed_cleanly(run("ilm", path, out), out, match="--band")
    assert run("ilm", path, out, "--band", "2").exit_code == 0


def test_all_nodata(tmp_path):
    path = write_dem(tmp_path / "empty.tif", np.full((4, 4), NODATA))
    out = tmp_path / "o.tif"
    assert_failed_cleanly(run("shade", path, out), out, match="nodata")


@pytest.mark.parametrize("shape", [(1, 1), (1, 9)])
def test_tiny_rasters_work(tmp_path, shape):
    path = write_dem(tmp_path / "tiny.tif", np.arange(np.prod(shape), dtype=float).reshape(shape))
    result = run("shade", path, tmp_path / "o.tif")
    assert result.exit_code == 0, result.output
    with rasterio.open(tmp_path / "o.tif") as src:
        assert src.shape == shape


@pytest.mark.parametrize(
    "args, match",
    [
        (["-L", "0"], "levels must be at least 1"),
        (["-D", "0"], "directions must be at least 1"),
        (["-D", "2000"], "directions must be at most 1024"),
        (["-L", "5,x"], "not a whole number"),
        (["-L", "5,5"], "names a scale twice"),
        (["-L", "5,20", "--weights", "0.5,0.5"], "must be a preset"),
        (["--step", "0"], "step must be a positive"),
        (["--rule", "slope"], "Invalid value for '--rule'"),
        (["-L", "3", "--weights", "0.5,0.5"], "weights has 2 value"),
        (["-L", "2", "--weights", "0.5,0.6"], "sum to 1"),
        (["-L", "2", "--weights", "1.5,-0.5"], "positive"),
        (["--cellsize", "0", "30"], "positive"),
        (["--cellsize", "30", "-1"], "positive"),
        (["-alt", "120"], "altitude"),
    ],
)
def test_bad_parameters(dem, tmp_path, args, match):
    out = tmp_path / "o.tif"
    assert_failed_cleanly(run("shade", dem, out, *args), out, match=match)


def test_geographic_latitude_outside_90(tmp_path):
    path = write_dem(tmp_path / "polar.tif", np.ones((4, 4)), crs="EPSG:4326",
                     transform=from_origin(0.0, 95.0, 1.0, 1.0))
    out = tmp_path / "o.tif"
    assert_failed_cleanly(run("shade", path, out), out, match="90")


def test_output_folder_missing(dem, tmp_path):
    out = tmp_path / "no" / "such" / "o.tif"
    assert_failed_cleanly(run("shade", dem, out), out, match="does not exist")


def test_existing_output_is_kept_without_overwrite(dem, tmp_path):
    out = tmp_path / "o.tif"
    out.write_bytes(b"precious")
    result = run("shade", dem, out)
    assert result.exit_code != 0 and "--overwrite" in result.stderr
    assert out.read_bytes() == b"precious"
    assert run("shade", dem, out, "--overwrite").exit_code == 0
    with rasterio.open(out) as src:
        assert src.count == 1


def test_output_may_not_replace_input(dem):
    before = dem.read_bytes()
    result = run("shade", dem, dem, "--overwrite")
    assert result.exit_code != 0 and "also the input" in result.stderr
    assert dem.read_bytes() == before


def test_unsupported_output_format(dem, tmp_path):
    out = tmp_path / "o.obj"
    assert_failed_cleanly(run("shade", dem, out), out, match=".tif")


def test_raster_too_large_is_refused_before_reading(tmp_path):
    path = tmp_path / "huge.tif"
    with rasterio.open(path, "w", driver="GTiff", width=300_000, height=300_000, count=1,
                       dtype="float32", tiled=True, compress="deflate", sparse_ok=True,
                       crs=CRS.from_epsg(32617), transform=from_origin(5e5, 4e6, 1, 1)):
        pass
    assert path.stat().st_size < 50_000_000
    out = tmp_path / "o.tif"
    assert_failed_cleanly(run("shade", path, out), out, match="300000")


def test_no_temporary_files_are_left(dem, tmp_path):
    run("shade", dem, tmp_path / "a.tif")
    run("shade", dem, tmp_path / "a.tif")  # refused
    run("shade", dem, tmp_path / "b.tif", "-L", "0")  # bad parameter
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.tif", "dem.tif"]


def test_read_heightmap_matches_the_cli_view(dem):
    hm = read_heightmap(dem)
    z, _, _ = expected_heightmap(dem)
    np.testing.assert_array_equal(hm.z, z.astype(np.float32))


def test_hillshade_streamed_in_tiles_equals_in_memory(dem, tmp_path):
    whole, tiled = tmp_path / "whole.tif", tmp_path / "tiled.tif"
    assert run("hillshade", dem, whole, "-az", "120").exit_code == 0
    result = run("hillshade", dem, tiled, "-az", "120", "--chunks", "32")
    assert result.exit_code == 0, result.output
    with rasterio.open(whole) as a, rasterio.open(tiled) as b:
        np.testing.assert_array_equal(a.read(1), b.read(1))
        assert b.crs == a.crs and b.transform == a.transform


def test_cli_ilm_options_are_the_libraries_parameters():
    import dataclasses
    import inspect

    from ilmshade.ilm import ILM_PARAMETERS, check_parameters, ray_plan
    from ilmshade.params import IlmParams

    assert ILM_PARAMETERS == tuple(f.name for f in dataclasses.fields(IlmParams))
    assert set(ILM_PARAMETERS) == set(inspect.signature(ray_plan).parameters) - {"shape"}
    assert set(ILM_PARAMETERS) == set(inspect.signature(check_parameters).parameters)
    # Every ILM option of the command line is a field, under the same name.
    ilm_command = main.commands["ilm"]
    option_names = {p.name for p in ilm_command.params}
    assert set(ILM_PARAMETERS) <= option_names


# --- the command-line process's environment defaults ------------------------------------------

def _environment_after(code: str, **env) -> str:
    import os
    import subprocess
    import sys

    clean = {k: v for k, v in os.environ.items() if k not in ("NUMPY_MADVISE_HUGEPAGE", "OPENBLAS_NUM_THREADS")}
    return subprocess.run([sys.executable, "-c", code], env={**clean, **env}, check=True,
                          capture_output=True, text=True).stdout.split()


SHOW = ("import os, numpy; from numpy._core import multiarray as m; "
        "print(os.environ.get('NUMPY_MADVISE_HUGEPAGE'), os.environ.get('OPENBLAS_NUM_THREADS'), "
        "m._get_madvise_hugepage())")


def test_the_command_line_process_turns_numpys_huge_pages_and_blas_threads_off():
    assert _environment_after("import ilmshade.cli; " + SHOW) == ["0", "1", "False"]


def test_the_users_own_settings_win():
    plain = _environment_after(SHOW, NUMPY_MADVISE_HUGEPAGE="1")[2]  # numpy's own rule for this kernel
    got = _environment_after("import ilmshade.cli; " + SHOW, NUMPY_MADVISE_HUGEPAGE="1",
                             OPENBLAS_NUM_THREADS="2")
    assert got == ["1", "2", plain]


def test_programs_importing_the_library_keep_numpys_defaults():
    got = _environment_after("import ilmshade, ilmshade.ilm, ilmshade.lighting; " + SHOW)
    assert got == ["None", "None", _environment_after(SHOW)[2]]


def test_the_warm_up_compiles_the_kernel_a_projected_raster_takes():
    """After the background warm-up, shading a real projected DEM compiles (or loads) no kernel more.

    In a fresh interpreter, so that nothing else has compiled anything yet.
    """
    code = """
import numpy as np
from ilmshade import lighting
from ilmshade.cli.pipeline import warm_up_cells
from ilmshade.datasets import mountains_and_valleys
from ilmshade.kernels import bytes_numba, horn_numba, ilm_numba

def compiled():
    return {f"{m.__name__}.{n}": len(f.signatures) for m in (ilm_numba, horn_numba, bytes_numba)
            for n, f in vars(m).items() if hasattr(f, "signatures")}

from ilmshade.kernels.choice import using

with using(scale=1000.0):  # as the warm-up of a raster a thousand times larger
    lighting.shade(warm_up_cells(), 315, 45)
before = compiled()
hm = mountains_and_valleys(120, seed=1)
lighting.shade(hm.z.astype(np.float32), 315, 45, cellsize=(hm.dy, hm.dx))
after = compiled()
print(sum(before.values()), [k for k in after if after[k] != before[k]])
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    warmed, more = out.stdout.split(" ", 1)
    assert int(warmed) > 0  # the warm-up did load kernels
    assert more.strip() == "[]"


def test_one_version_source():
    # pyproject.toml reads the version from ilmshade.__version__: the installed metadata agrees.
    import importlib.metadata

    import ilmshade

    assert importlib.metadata.version("ilmshade") == ilmshade.__version__
    assert CliRunner().invoke(main, ["--version"]).output.strip() == f"ilmshade, version {ilmshade.__version__}"


def test_progress_is_written_as_lines_in_a_log_after_five_seconds():
    from ilmshade.cli import progress

    now = [0.0]
    lines = []
    update = progress.progress_lines("ILM", clock=lambda: now[0])
    import click

    original = click.echo
    try:
        click.echo = lambda message, err=False: lines.append((message, err))
        for done, at in [(100, 1.0), (200, 4.9), (300, 5.1), (320, 5.2), (350, 11.0), (400, 12.0), (1000, 13.0)]:
            now[0] = at
            update(done, 1000)
    finally:
        click.echo = original
    # Nothing in the first 5 s; then at each new tenth, or after 5 s without one; the end.
    assert [m for m, _ in lines] == ["Progress: ILM 30% (300 of 1,000)", "Progress: ILM 35% (350 of 1,000)",
                                     "Progress: ILM 40% (400 of 1,000)", "Progress: ILM 100% (1,000 of 1,000)"]
    assert all(err for _, err in lines)


def test_the_first_run_says_it_is_compiling_once(tmp_path):
    """With an empty kernel cache a run large enough for the compiled kernels says why it is slow, once.

    The next run says nothing. (1500² cells: more than the numpy twin of Lambert takes.)
    """
    import os

    from ilmshade.io import write_raster
    from ilmshade.kernels.choice import LAMBERT_CELLS

    dem = tmp_path / "dem.tif"
    write_raster(dem, mountains_and_valleys(1500, seed=2), kind="height")
    assert 1500 * 1500 > LAMBERT_CELLS
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("ILMSHADE_PROGRESS_AFTER_S", None)  # which holds the note back (docs/cli.md)
    command = [sys.executable, "-m", "ilmshade", "hillshade", str(dem), str(tmp_path / "out.tif"), "--overwrite"]
    first = subprocess.run(command, capture_output=True, text=True, env=env, check=True)
    second = subprocess.run(command, capture_output=True, text=True, env=env, check=True)
    quiet = subprocess.run([*command, "-q"], capture_output=True, text=True,
                           env=dict(env, NUMBA_CACHE_DIR=str(tmp_path / "cache2")), check=True)
    from ilmshade.cli.pipeline import COMPILING_NOTE as note

    assert first.stderr.count(note) == 1, first.stderr
    assert note not in second.stderr and quiet.stderr == ""


def test_a_small_first_run_compiles_nothing(tmp_path):
    """A small job with an empty kernel cache runs the numpy twins: numba is never imported, no note.

    ``ilmshade shade`` and ``hillshade`` of 200×200 cells in a fresh interpreter; the outputs equal
    those of the compiled kernels in this process (whose policy is "compiled"), byte for byte.
    """
    import os

    from ilmshade.io import read_heightmap, write_raster

    dem = tmp_path / "dem.tif"
    write_raster(dem, mountains_and_valleys(200, seed=3), kind="height")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    for command in ("shade", "hillshade"):
        out = tmp_path / f"{command}.tif"
        code = (f"import sys\nfrom ilmshade.cli import main\n"
                f"try:\n    main({[command, str(dem), str(out)]!r})\nexcept SystemExit as e:\n    assert not e.code\n"
                "print(sorted(m for m in sys.modules if m == 'numba' or m.startswith('ilmshade.kernels.')))")
        run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
        loaded = eval(run.stdout.strip().splitlines()[-1])
        assert "numba" not in loaded and not any(m.endswith("_numba") for m in loaded), loaded
        assert "ilmshade.kernels.twins" in loaded
        assert "Note:" not in run.stderr
        twin = read_heightmap(out).z
        result = CliRunner().invoke(main, [command, str(dem), str(tmp_path / f"compiled-{command}.tif"), "-q"])
        assert result.exit_code == 0, result.output
        assert np.array_equal(twin, read_heightmap(tmp_path / f"compiled-{command}.tif").z, equal_nan=True)


def test_the_script_hides_scipy_from_numbas_blas_check_only_until_the_kernels_load():
    """The ``ilmshade`` script hides scipy from numba's BLAS check (0.1 s a command where scipy is
    installed); scipy imports as usual once the kernels have loaded numba, and a library user's
    process keeps numba's BLAS (``np.dot`` in the user's own compiled code)."""
    code = ("import sys\nfrom ilmshade.cli import hide_scipy_from_numba\n{hide}"
            "import ilmshade.kernels.jit\nimport numba.np.arraymath as m\n"
            "print('scipy.linalg' in sys.modules, m._HAVE_BLAS)\n"
            "import scipy.linalg\nprint(scipy.linalg.norm([3.0, 4.0]))\n")
    for hide, expected in (("hide_scipy_from_numba()\n", "False False"), ("", "True True")):
        run = subprocess.run([sys.executable, "-c", code.format(hide=hide)], capture_output=True, text=True,
                             check=True)
        assert run.stdout.split("\n")[:2] == [expected, "5.0"], run.stdout + run.stderr
