"""Outputs cartographers open as they are (issue 14, part 3): -of DRIVER, -co, --alpha, world files, overviews."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner
from rasterio.enums import ColorInterp

from faultkit import snapshot, temp_files
from ilmshade.cli import main
from ilmshade.errors import OutputError
from ilmshade.io import read_heightmap, write_raster

TRANSFORM = Affine(2.0, 0.0, 563999.5, 0.0, -2.0, 146999.5)
CRS = "EPSG:32633"


def run(*args):
    result = CliRunner().invoke(main, [str(a) for a in args])
    assert result.exit_code == 0, result.output + (result.stderr or "")
    return result


def _dem(path, *, south_up=False, nodata=True):
    rng = np.random.default_rng(3)
    z = (np.add.outer(np.arange(40.0), np.arange(50.0)) + rng.random((40, 50)) * 5).astype(np.float32)
    if nodata:
        z[5:8, 10:14] = -9999
    transform = TRANSFORM
    if south_up:
        transform = Affine(2.0, 0.0, 563999.5, 0.0, 2.0, 146999.5 - 80)
        z = z[::-1].copy()
    with rasterio.open(path, "w", driver="GTiff", width=50, height=40, count=1, dtype="float32",
                       crs=CRS, transform=transform, nodata=-9999 if nodata else None) as dst:
        dst.write(z, 1)
    return path


@pytest.fixture
def dem(tmp_path):
    return _dem(tmp_path / "dem.tif")


def _read(path):
    with rasterio.open(path) as src:
        return src.read(), src.transform, src.crs, src.driver, tuple(src.colorinterp)


def _drivers():
    with rasterio.Env() as env:
        have = env.drivers()
    rows = [("GTiff", ".gtif", 0), ("PNG", ".png", 0), ("HFA", ".img", 0), ("ENVI", ".bil", 0),
            ("JPEG", ".jpg", 12), ("netCDF", ".nc", 0)]
    return [pytest.param(*row, id=row[0]) for row in rows if row[0] in have]


@pytest.mark.parametrize("driver, suffix, tolerance", _drivers())
@pytest.mark.parametrize("south_up", [False, True], ids=["north-up", "south-up"])
def test_round_trip_per_driver_matches_the_geotiff(tmp_path, driver, suffix, tolerance, south_up):
    dem = _dem(tmp_path / "dem.tif", south_up=south_up)
    run("hillshade", dem, tmp_path / "ref.tif", "-q")
    out = tmp_path / f"out{suffix}"
    run("hillshade", dem, out, "-of", driver.lower(), "-q")
    ref, ref_transform, ref_crs, _, _ = _read(tmp_path / "ref.tif")
    got, transform, crs, written, _ = _read(out)
    assert written == driver
    assert got.dtype == ref.dtype and got.shape == ref.shape
    if driver == "netCDF" and south_up:  # netCDF keeps rows bottom-up; GDAL hands them out north-up
        ref = ref[:, ::-1]
        ref_transform = Affine(2.0, 0.0, 563999.5, 0.0, -2.0, 146999.5)
    assert transform == ref_transform  # on the input's own grid, flipped rasters included
    assert crs == ref_crs
    if tolerance:  # JPEG is lossy
        assert np.abs(got.astype(int) - ref.astype(int)).mean() < tolerance
    else:
        np.testing.assert_array_equal(got, ref)
    assert temp_files(tmp_path) == []


@pytest.mark.parametrize("suffix, driver", [(".jpg", "JPEG"), (".jpeg", "JPEG"), (".img", "HFA")])
def test_the_driver_is_guessed_from_the_extension_as_gdaldem_does(tmp_path, dem, suffix, driver):
    """Without -of, OUT's extension names the GDAL driver: the same file as with -of."""
    run("hillshade", dem, tmp_path / f"guessed{suffix}", "-q")
    run("hillshade", dem, tmp_path / f"named{suffix}", "-of", driver, "-q")
    guessed, named = _read(tmp_path / f"guessed{suffix}"), _read(tmp_path / f"named{suffix}")
    assert guessed[3] == named[3] == driver
    np.testing.assert_array_equal(guessed[0], named[0])
    assert guessed[1] == named[1] == TRANSFORM
    if suffix == ".jpg":  # with its world file, as with -of JPEG
        assert (tmp_path / "guessed.jgw").read_text() == (tmp_path / "named.jgw").read_text()


def test_a_float32_png_is_refused_before_any_work(tmp_path, dem, monkeypatch):
    """PNG holds bytes: --output-type float32 is refused before the ILM is computed, nothing written."""
    from click.testing import CliRunner

    import ilmshade.ilm
    from ilmshade.cli import main

    def no_work(*args, **kwargs):
        raise AssertionError("the ILM was computed before OUT was checked")

    monkeypatch.setattr(ilmshade.ilm, "intensity_level_map", no_work)
    before = sorted(p.name for p in tmp_path.iterdir())
    result = CliRunner().invoke(main, ["shade", str(dem), str(tmp_path / "f.png"), "--output-type", "float32"])
    assert result.exit_code == 1
    assert "PNG output is 8-bit; use --output-type byte" in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_float32_through_hfa_and_envi_equals_the_geotiff(tmp_path, dem):
    run("ilm", dem, tmp_path / "ref.tif", "-q")
    for driver, name in (("HFA", "ilm.img"), ("ENVI", "ilm.bil")):
        run("ilm", dem, tmp_path / name, "-of", driver, "-q")
        np.testing.assert_array_equal(_read(tmp_path / name)[0], _read(tmp_path / "ref.tif")[0])
    assert (tmp_path / "ilm.hdr").exists()  # ENVI's header travelled with the atomic rename


def test_dash_co_is_accepted_like_double_dash(tmp_path, dem):
    run("hillshade", dem, tmp_path / "a.tif", "-co", "COMPRESS=LZW", "-q")
    run("hillshade", dem, tmp_path / "b.img", "-of", "HFA", "-co", "COMPRESSED=YES", "-q")
    with rasterio.open(tmp_path / "a.tif") as src:
        assert src.compression.name.lower() == "lzw"


def test_world_file_numbers_worked_out_by_hand(tmp_path, dem):
    run("hillshade", dem, tmp_path / "h.png", "-q")
    # pixel 2 m, no rotation, -2 m; the centre of the upper-left pixel: 563999.5 + 1, 146999.5 - 1
    assert (tmp_path / "h.pgw").read_text().split() == ["2.0", "0.0", "0.0", "-2.0", "564000.5", "146998.5"]
    assert "WGS 84 / UTM zone 33N" in (tmp_path / "h.png.aux.xml").read_text()
    with rasterio.open(tmp_path / "h.png") as src:
        assert src.transform == TRANSFORM and src.crs == rasterio.crs.CRS.from_string(CRS)
    run("hillshade", dem, tmp_path / "h.jpg", "-of", "JPEG", "-q")
    assert (tmp_path / "h.jgw").read_text().split() == ["2.0", "0.0", "0.0", "-2.0", "564000.5", "146998.5"]


def test_no_world_file_without_a_georeference(tmp_path):
    np.save(tmp_path / "dem.npy", np.add.outer(np.arange(20.0), np.arange(30.0)))
    run("hillshade", tmp_path / "dem.npy", tmp_path / "h.png", "-q")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dem.npy", "h.png"]


def test_overwriting_drops_the_older_world_file(tmp_path, dem):
    run("hillshade", dem, tmp_path / "h.png", "-q")
    np.save(tmp_path / "flat.npy", np.zeros((10, 10)))
    run("hillshade", tmp_path / "flat.npy", tmp_path / "h.png", "--overwrite", "-q")
    assert not (tmp_path / "h.pgw").exists() and not (tmp_path / "h.png.aux.xml").exists()


@pytest.mark.parametrize("name, args", [("s.tif", []), ("s.png", []), ("g.png", ["-of", "PNG", "-co", "ZLEVEL=9"])])
def test_alpha_is_zero_exactly_where_nodata(tmp_path, dem, name, args):
    run("shade", dem, tmp_path / "plain.tif", "--color", "hypsometric", "-q")
    run("shade", dem, tmp_path / name, "--color", "hypsometric", "--alpha", *args, "-q")
    plain = _read(tmp_path / "plain.tif")[0]
    data, _, _, _, interp = _read(tmp_path / name)
    assert data.shape[0] == 4
    assert interp == (ColorInterp.red, ColorInterp.green, ColorInterp.blue, ColorInterp.alpha)
    nodata = (plain == 0).all(axis=0)
    assert nodata[5:8, 10:14].all() and nodata.sum() == 12
    np.testing.assert_array_equal(data[3], np.where(nodata, 0, 255))
    np.testing.assert_array_equal(data[:3], plain)


def test_gray_alpha(tmp_path, dem):
    run("shade", dem, tmp_path / "g.tif", "--alpha", "-q")
    data, _, _, _, interp = _read(tmp_path / "g.tif")
    assert interp == (ColorInterp.gray, ColorInterp.alpha)
    np.testing.assert_array_equal(data[1], np.where(data[0] == 0, 0, 255))


def test_overviews(tmp_path, dem):
    run("hillshade", dem, tmp_path / "h.tif", "--overviews", "-q")
    run("hillshade", dem, tmp_path / "s.tif", "--overviews", "--chunks", "16", "-q")
    for name in ("h.tif", "s.tif"):
        with rasterio.open(tmp_path / name) as src:
            assert src.overviews(1) == [2]
    out = write_raster(tmp_path / "big.tif", np.random.default_rng(0).random((600, 300)), overviews=True)
    with rasterio.open(out) as src:
        assert src.overviews(1) == [2, 4]
        assert src.tags(ns="rio_overview").get("resampling") == "average"


def test_ilm_png_is_written_8_bit_and_says_so(tmp_path, dem):
    result = run("ilm", dem, tmp_path / "i.png")
    assert "(8-bit: 1 + 254·ILM, 0 = nodata)" in result.output
    run("ilm", dem, tmp_path / "i.tif", "--output-type", "byte", "-q")
    np.testing.assert_array_equal(_read(tmp_path / "i.png")[0], _read(tmp_path / "i.tif")[0])


def test_info_prints_the_exact_origin(dem):
    result = run("info", dem)
    assert "origin (563999.5, 146999.5), pixel (2, -2)" in result.output


def test_failed_write_leaves_an_existing_output_untouched(tmp_path, dem):
    hm = read_heightmap(dem)
    out = tmp_path / "out.jpg"
    out.write_bytes(b"an older image")
    (tmp_path / "out.jgw").write_text("1\n0\n0\n-1\n0\n0\n")
    before = snapshot(tmp_path)
    rgb = np.full((*hm.shape, 3), 0.5)
    with pytest.raises(OutputError, match="JPEG driver"):  # 4 bands: past the command's check
        write_raster(out, rgb, like=hm, kind="rgb", driver="JPEG", alpha=True, overwrite=True)
    with pytest.raises(OutputError, match="cannot hold float32"):
        write_raster(out, rgb[:, :, 0], like=hm, driver="JPEG", output_type="float32", overwrite=True)
    assert snapshot(tmp_path) == before and temp_files(tmp_path) == []
