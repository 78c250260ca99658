"""Streaming from the command line: ``--chunks``, ``--cog``, automatic streaming, and what is left behind."""

import hashlib

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner
from rasterio.crs import CRS

from ilmshade import tiled
from ilmshade.cli import main
from ilmshade.datasets import mountains_and_valleys
from ilmshade.io import limits, open_raster
from ilmshade.params import IlmParams
from ilmshade.tiled import stream

NODATA = -9999.0


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def write_dem(path, z, *, crs="EPSG:32633", transform=None, nodata=NODATA, dtype="float32"):
    transform = transform or Affine(10.0, 0.0, 400000.0, 0.0, -10.0, 6600000.0)
    data = np.where(np.isnan(z), nodata, z).astype(dtype) if nodata is not None else z.astype(dtype)
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1,
                       dtype=dtype, crs=CRS.from_string(crs), transform=transform, nodata=nodata,
                       tiled=True, compress="deflate") as dst:
        dst.write(data, 1)
    return path


def holey(rows, cols, seed):
    z = mountains_and_valleys((rows, cols), seed=seed).z.astype(np.float32)
    z[rows // 3: rows // 3 + 9, cols // 2 - 4: cols // 2 + 5] = np.nan  # straddles tile borders
    z[:, 0] = np.nan
    return z


@pytest.fixture(scope="module")
def big_dem(tmp_path_factory):
    """A few thousand cells a side, projected, with nodata holes."""
    path = tmp_path_factory.mktemp("big") / "dem.tif"
    return write_dem(path, holey(2100, 1900, seed=11))


@pytest.fixture
def geo_dem(tmp_path):
    """Geographic (per-row dx), odd sizes."""
    return write_dem(tmp_path / "geo.tif", holey(333, 271, seed=12), crs="EPSG:4326",
                     transform=Affine(0.002, 0.0, 15.0, 0.0, -0.002, 68.0))


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def assert_same_raster(streamed, in_memory):
    with rasterio.open(streamed) as a, rasterio.open(in_memory) as b:
        assert a.crs == b.crs and a.transform == b.transform
        assert a.count == b.count and a.dtypes == b.dtypes
        assert (a.nodata == b.nodata) or (np.isnan(a.nodata) and np.isnan(b.nodata))
        assert a.read().tobytes() == b.read().tobytes()


def test_streamed_shade_equals_in_memory_on_a_large_raster(big_dem, tmp_path):
    before = digest(big_dem)
    memory, streamed = tmp_path / "memory.tif", tmp_path / "streamed.tif"
    assert run("shade", big_dem, memory, "-L", "7", "-q").exit_code == 0
    result = run("shade", big_dem, streamed, "-L", "7", "--chunks", "512")
    assert result.exit_code == 0, result.output
    assert "streamed in 20 tiles of 512 × 512" in result.stdout
    assert_same_raster(streamed, memory)
    with rasterio.open(streamed) as src:
        assert src.profile["tiled"] and src.profile["compress"] == "deflate"
        assert src.block_shapes[0] == (256, 256)
    assert digest(big_dem) == before  # the input is never modified


@pytest.mark.parametrize("chunks", ["16", "100", "300"])
def test_streamed_ilm_equals_in_memory_geographic(geo_dem, tmp_path, chunks):
    memory, streamed = tmp_path / "m.tif", tmp_path / "s.tif"
    args = ("-L", "12", "-D", "4", "-z", "2", "--weights", "inverse")
    assert run("ilm", geo_dem, memory, *args, "-q").exit_code == 0
    result = run("ilm", geo_dem, streamed, *args, "--chunks", chunks)
    assert result.exit_code == 0, result.output
    assert_same_raster(streamed, memory)
    # The result line is the in-memory one plus how it was streamed.
    assert "range " in result.stdout and "streamed in" in result.stdout
    # The same creation defaults as in memory: DEFLATE with the floating-point predictor.
    with rasterio.open(streamed) as src:
        assert src.tags(ns="IMAGE_STRUCTURE")["PREDICTOR"] == "3"


@pytest.mark.parametrize("extra", [("--color", "hypsometric"), ("--output-type", "float32"),
                                   ("--strength", "0.3", "-alt", "90"), ("--strength", "0"),
                                   ("-D", "16", "-L", "3,9", "--rule", "angle"),
                                   ("-D", "7", "--step", "0.6", "--sampling", "every")])
def test_streamed_variants_equal_in_memory(geo_dem, tmp_path, extra):
    memory, streamed = tmp_path / "m.tif", tmp_path / "s.tif"
    assert run("shade", geo_dem, memory, *extra, "-q").exit_code == 0
    result = run("shade", geo_dem, streamed, *extra, "--chunks", "64", "-q")
    assert result.exit_code == 0, result.output
    assert_same_raster(streamed, memory)


LIGHT_MODES = [(), ("-multidirectional",), ("-combined",), ("-igor",), ("-alg", "ZevenbergenThorne"),
               ("-multidirectional", "-alg", "ZevenbergenThorne"), ("-igor", "--edges", "nodata"),
               ("-combined", "--edges", "nodata", "-alg", "ZevenbergenThorne")]


@pytest.mark.parametrize("command", ["hillshade", "shade"])
@pytest.mark.parametrize("flags", LIGHT_MODES, ids=lambda flags: "".join(flags) or "default")
def test_streamed_light_modes_equal_in_memory(geo_dem, tmp_path, command, flags):
    # Tiles' edges that are not the raster's lie in the halo: every mode and edge rule
    # streams to the in-memory result, cell for cell (the holes straddle tile borders).
    memory, streamed = tmp_path / "m.tif", tmp_path / "s.tif"
    extra = ("-L", "4") if command == "shade" else ()
    assert run(command, geo_dem, memory, *flags, *extra, "-q").exit_code == 0
    result = run(command, geo_dem, streamed, *flags, *extra, "--chunks", "64")
    assert result.exit_code == 0, result.output
    assert_same_raster(streamed, memory)
    mode = next((flag[1:] for flag in flags if flag in ("-multidirectional", "-combined", "-igor")), None)
    if mode is not None:
        assert f"{mode} light" in result.stdout


def test_streamed_gray_levels_with_height_range(tmp_path):
    gray = (mountains_and_valleys((150, 120), seed=2).z / 1000 * 65535).astype(np.uint16)
    path = write_dem(tmp_path / "gray.tif", gray, nodata=None, dtype="uint16")
    memory, streamed = tmp_path / "m.tif", tmp_path / "s.tif"
    args = ("--height-range", "100", "900", "-L", "6")
    assert run("shade", path, memory, *args, "-q").exit_code == 0
    assert run("shade", path, streamed, *args, "--chunks", "32", "-q").exit_code == 0
    assert_same_raster(streamed, memory)


def test_cog_has_overviews_and_the_same_cells(big_dem, tmp_path):
    memory, cog = tmp_path / "m.tif", tmp_path / "cog.tif"
    assert run("shade", big_dem, memory, "-q").exit_code == 0
    result = run("shade", big_dem, cog, "--cog", "--co", "COMPRESS=LZW", "-q")
    assert result.exit_code == 0, result.output
    with rasterio.open(cog) as src:
        assert src.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        assert src.overviews(1) and src.compression.name.upper() == "LZW"
        assert src.block_shapes[0] == (512, 512)
    assert_same_raster(cog, memory)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cog.tif", "m.tif"]  # no intermediate left


def test_creation_options_apply_to_streamed_output(geo_dem, tmp_path):
    out = tmp_path / "s.tif"
    result = run("shade", geo_dem, out, "--chunks", "100", "--co", "COMPRESS=LZW",
                 "--co", "BLOCKXSIZE=64", "--co", "BLOCKYSIZE=32", "-q")
    assert result.exit_code == 0, result.output
    with rasterio.open(out) as src:
        assert src.compression.name.upper() == "LZW" and src.block_shapes[0] == (32, 64)
    bad = run("shade", geo_dem, tmp_path / "b.tif", "--chunks", "100", "--co", "BLOCKXSIZE=50")
    assert bad.exit_code != 0 and "multiple of 16" in bad.stderr


def test_rasters_too_large_for_memory_stream_automatically(geo_dem, tmp_path, monkeypatch):
    memory, auto = tmp_path / "m.tif", tmp_path / "auto.tif"
    # the depth look: ten cells out, so that 16-cell tiles and their halo fit in the 1 MiB allowed
    # (the map look's halo of 300 cells would need 4 MiB: refused with one line, as it should be)
    assert run("shade", geo_dem, memory, "-q", "--look", "depth").exit_code == 0
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "1M")  # 333 × 271 cells need about 2 MiB
    info = run("info", geo_dem)
    assert info.exit_code == 0, info.output
    assert "processing: streamed in 2048 × 2048 tiles" in info.stdout
    assert "333 rows × 271 columns" in info.stdout and "cells)" in info.stdout
    result = run("shade", geo_dem, auto, "--look", "depth")
    assert result.exit_code == 0, result.output
    assert "streaming it tile by tile" in result.stderr
    assert_same_raster(auto, memory)
    png = run("shade", geo_dem, tmp_path / "auto.png")
    assert png.exit_code != 0 and "only GeoTIFF output can be streamed" in png.stderr
    assert not (tmp_path / "auto.png").exists()


@pytest.mark.parametrize("command, extra", [("shade", ("--look", "depth")), ("ilm", ("-L", "5")),
                                            ("hillshade", ())])
def test_rasters_above_the_stream_size_stream_unasked(geo_dem, tmp_path, monkeypatch, command, extra):
    from ilmshade.cli.pipeline import STREAM_ABOVE_ENV

    memory, auto = tmp_path / "m.tif", tmp_path / "auto.tif"
    assert run(command, geo_dem, memory, "-q", *extra).exit_code == 0  # 333 × 271 cells: about 2 MiB
    monkeypatch.setenv(STREAM_ABOVE_ENV, "1M")
    result = run(command, geo_dem, auto, *extra)
    assert result.exit_code == 0, result.output
    assert "more than 1.0 MiB: streaming it tile by tile" in result.stderr
    assert "streamed in" in result.stdout
    assert_same_raster(auto, memory)
    # an output that cannot be streamed is still written whole, as below the size
    png = run(command, geo_dem, tmp_path / "whole.png", *extra)
    assert png.exit_code == 0, png.output
    assert "streaming" not in png.stderr and "streamed" not in png.stdout
    monkeypatch.setenv(STREAM_ABOVE_ENV, "1G")
    assert "streamed" not in run(command, geo_dem, tmp_path / "below.tif", *extra).stdout


@pytest.mark.parametrize("together", [False, True], ids=["svf", "svf and openness"])
def test_the_horizon_products_stream_unasked_in_their_own_smaller_tiles(geo_dem, tmp_path, monkeypatch, together):
    """svf and openness (alone or together) start from cli.pipeline.HORIZONS_TILE, the others from 2048
    (here halved to the 256 of the memory rule's floor)."""
    from ilmshade.cli import pipeline

    def svf(name):
        openness = ("--openness", str(tmp_path / f"opn_{name}.tif")) if together else ()
        return run("svf", geo_dem, tmp_path / f"svf_{name}.tif", *openness)

    assert svf("memory").exit_code == 0
    monkeypatch.setenv(pipeline.STREAM_ABOVE_ENV, "1M")
    monkeypatch.setattr(pipeline, "HORIZONS_TILE", 128)  # (1024 is larger than this 333 × 271 raster)
    result = svf("streamed")
    assert result.exit_code == 0, result.output
    assert result.stdout.count("streamed in 9 tiles of 128 × 128") == 1 + together
    for name in ("svf", "opn") if together else ("svf",):
        assert_same_raster(tmp_path / f"{name}_streamed.tif", tmp_path / f"{name}_memory.tif")
    hillshade = run("hillshade", geo_dem, tmp_path / "h.tif")
    assert hillshade.exit_code == 0 and "streamed in 4 tiles of 256 × 256" in hillshade.stdout, hillshade.output


def test_info_says_a_raster_above_the_stream_size_streams_unasked(geo_dem, tmp_path, monkeypatch):
    from ilmshade.cli.pipeline import STREAM_ABOVE_ENV

    assert "processing: in memory" in run("info", geo_dem).stdout
    monkeypatch.setenv(STREAM_ABOVE_ENV, "1M")
    result = run("info", geo_dem)
    assert result.exit_code == 0, result.output
    processing = [ln for ln in result.stdout.splitlines() if ln.startswith("processing:")]
    assert len(processing) == 1 and "streamed unasked into GeoTIFF outputs" in processing[0], result.stdout
    assert "more than the 1.0 MiB of ILMSHADE_STREAM_ABOVE" in processing[0]
    # the tile side info names is the one shade takes when it streams unasked
    shaded = run("shade", geo_dem, tmp_path / "auto.tif")
    side = processing[0].split("in ")[1].split(" ×")[0]
    assert shaded.exit_code == 0 and f"tiles of {side}" in shaded.stdout + shaded.stderr, (processing, shaded.output)


def test_the_stream_size_must_be_a_size(geo_dem, tmp_path, monkeypatch):
    from ilmshade.cli.pipeline import STREAM_ABOVE_ENV

    monkeypatch.setenv(STREAM_ABOVE_ENV, "lots")
    out = tmp_path / "o.tif"
    result = run("shade", geo_dem, out)
    assert result.exit_code == 1 and not out.exists()
    assert [line for line in result.stderr.splitlines() if line.startswith("Error:")] == [
        line for line in result.stderr.splitlines() if line.strip()]
    assert STREAM_ABOVE_ENV in result.stderr


def test_info_counts_the_same_when_streamed(geo_dem, monkeypatch):
    small = run("info", geo_dem)
    assert small.exit_code == 0 and "processing: in memory" in small.stdout
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "1M")
    streamed = run("info", geo_dem)
    keep = ("size", "cell size", "derived", "CRS", "nodata", "heights")
    def pick(text):
        return [ln for ln in text.splitlines() if ln.split(":")[0] in keep]
    assert pick(streamed.stdout) == pick(small.stdout)


def test_interrupted_run_leaves_nothing_and_keeps_the_input(big_dem, tmp_path, monkeypatch):
    before = digest(big_dem)
    out = tmp_path / "out.tif"
    calls = []
    original = stream._run_tile

    def interrupting(task):
        calls.append(task.tile.index)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return original(task)

    monkeypatch.setattr(stream, "_run_tile", interrupting)
    result = run("shade", big_dem, out, "--chunks", "256")
    assert result.exit_code == 130
    assert "no output was written" in result.stderr
    assert list(tmp_path.iterdir()) == []  # neither the output nor a temporary file
    assert digest(big_dem) == before


def test_failing_tile_leaves_nothing(geo_dem, tmp_path, monkeypatch):
    out = tmp_path / "out.tif"

    def failing(task):
        raise OSError("disk on fire")

    monkeypatch.setattr(stream, "_run_tile", failing)
    for extra in ((), ("--cog",)):
        result = run("ilm", geo_dem, out, "--chunks", "64", *extra)
        assert result.exit_code == 1 and "disk on fire" in result.stderr
        assert sorted(p.name for p in tmp_path.iterdir()) == ["geo.tif"]


def test_all_nodata_streamed_is_refused_without_output(tmp_path):
    path = write_dem(tmp_path / "empty.tif", np.full((40, 30), np.nan, dtype=np.float32))
    result = run("shade", path, tmp_path / "o.tif", "--chunks", "16")
    assert result.exit_code == 1 and "holds no data" in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.tif"]


def test_streaming_refusals(geo_dem, tmp_path):
    existing = tmp_path / "exists.tif"
    existing.write_bytes(b"keep me")
    result = run("shade", geo_dem, existing, "--chunks", "64")
    assert result.exit_code == 1 and "--overwrite" in result.stderr
    assert existing.read_bytes() == b"keep me"
    assert run("shade", geo_dem, existing, "--chunks", "64", "--overwrite", "-q").exit_code == 0
    png_out = run("shade", geo_dem, tmp_path / "o.png", "--chunks", "64")
    assert png_out.exit_code == 1 and "must end in .tif or .tiff" in png_out.stderr
    npy = tmp_path / "z.npy"
    np.save(npy, np.zeros((5, 5), dtype=np.float32))
    npy_in = run("shade", npy, tmp_path / "o.tif", "--chunks", "64")
    assert npy_in.exit_code == 1 and "read whole, not in tiles" in npy_in.stderr
    small = run("shade", geo_dem, tmp_path / "o.tif", "--chunks", "8")
    assert small.exit_code == 2 and "--chunks" in small.output


def test_stream_raster_reports_progress_over_tiles(geo_dem, tmp_path):
    source = open_raster(geo_dem)
    product = tiled.WindowProduct("ilm", IlmParams(levels=3)).validate()
    seen = []
    summary = tiled.stream_raster(source, tmp_path / "p.tif", product, chunks=128, output_type="float32",
                                  progress=lambda done, total: seen.append((done, total)))
    assert summary.tile_shape == (128, 128) and summary.tiles == 9  # 333 × 271 cells
    assert seen == [(i, summary.tiles) for i in range(1, summary.tiles + 1)]
    assert 0 <= summary.low <= summary.high <= 1


def test_streamed_rgb_luminance_and_alpha_masks_equal_in_memory(tmp_path):
    from rasterio.enums import ColorInterp

    z = mountains_and_valleys((90, 70), seed=4).z
    gray = (z / 1000 * 255).astype(np.uint8)
    alpha = np.full(gray.shape, 255, np.uint8)
    alpha[30:40, 20:50] = 0
    profile = dict(driver="GTiff", width=70, height=90, dtype="uint8",
                   transform=Affine(5.0, 0, 0, 0, -5.0, 450.0), crs=CRS.from_epsg(32633))
    rgb = tmp_path / "rgb.tif"
    with rasterio.open(rgb, "w", count=4, **profile) as dst:
        for i, band in enumerate((gray, gray // 2, 255 - gray, alpha), start=1):
            dst.write(band, i)
        dst.colorinterp = (ColorInterp.red, ColorInterp.green, ColorInterp.blue, ColorInterp.alpha)
    gray_alpha = tmp_path / "ga.tif"
    with rasterio.open(gray_alpha, "w", count=2, **profile) as dst:
        dst.write(gray, 1)
        dst.write(alpha, 2)
        dst.colorinterp = (ColorInterp.gray, ColorInterp.alpha)
    for path in (rgb, gray_alpha):
        memory, streamed = tmp_path / f"m_{path.name}", tmp_path / f"s_{path.name}"
        assert run("shade", path, memory, "-L", "4", "-q").exit_code == 0
        result = run("shade", path, streamed, "-L", "4", "--chunks", "16")
        assert result.exit_code == 0, result.output
        assert result.stderr.count("is an RGB image") == (path == rgb)  # warned once, RGB only
        assert_same_raster(streamed, memory)
        with rasterio.open(streamed) as src:
            assert (src.read(1)[30:40, 20:50] == 0).all()  # transparent cells are nodata
