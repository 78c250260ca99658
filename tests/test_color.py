"""Colour ramps, GDAL color-relief files, and equality with ``gdaldem color-relief``."""

from __future__ import annotations

import math
import pathlib
import subprocess

import numpy as np
import pytest

from ilmshade.color import (
    HYPSOMETRIC_STOPS,
    NAMED_COLORS,
    ColorRamp,
    ColorStop,
    gray_ramp,
    hypsometric_ramp,
    land_ramp,
    read_color_relief,
    resolve_color,
)
from ilmshade.datasets import jacksboro_dem, mountains_and_valleys
from ilmshade.errors import IlmshadeError


def write_text(tmp_path, text, name="ramp.txt") -> pathlib.Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# --------------------------------------------------------------------------------------------
# ColorRamp by hand
# --------------------------------------------------------------------------------------------

def test_linear_interpolation_by_hand():
    ramp = ColorRamp([(0, (0, 0, 0)), (100, (200, 100, 50))])
    got = ramp.rgba255([25.0, 50.0, 100.0])
    np.testing.assert_allclose(got, [[50, 25, 12.5, 255], [100, 50, 25, 255], [200, 100, 50, 255]])
    out = ramp([25.0])
    assert out.dtype == np.float32 and out.shape == (1, 4)
    np.testing.assert_allclose(out[0], np.array([50, 25, 12.5, 255]) / 255, rtol=1e-6)


def test_three_stops_pick_the_right_segment():
    ramp = ColorRamp([(0, (0, 0, 0)), (10, (100, 0, 0)), (30, (100, 200, 0))])
    np.testing.assert_allclose(ramp.rgba255([5.0, 10.0, 20.0])[:, :3],
                               [[50, 0, 0], [100, 0, 0], [100, 100, 0]])


def test_clamped_outside_the_stops():
    ramp = ColorRamp([(10, (10, 20, 30)), (20, (110, 120, 130))])
    np.testing.assert_allclose(ramp.rgba255([-1e9, 9.99, 20.01, 1e9])[:, :3],
                               [[10, 20, 30], [10, 20, 30], [110, 120, 130], [110, 120, 130]])


def test_stops_are_sorted():
    a = ColorRamp([(100, "white"), (0, "black")])
    b = ColorRamp([(0, "black"), (100, "white")])
    assert a == b
    assert [s.value for s in a.stops] == [0.0, 100.0]


def test_single_stop_is_flat():
    ramp = ColorRamp([(5, (1, 2, 3))])
    np.testing.assert_array_equal(ramp.to_bytes([-10.0, 5.0, 1e6])[:, :3], [[1, 2, 3]] * 3)
    np.testing.assert_array_equal(ColorRamp.flat((9, 8, 7)).to_bytes([[1.0, 2.0]])[..., :3],
                                  [[[9, 8, 7], [9, 8, 7]]])


def test_repeated_value_makes_a_step():
    ramp = ColorRamp([(0, "black"), (10, "red"), (10, "blue"), (20, "white")])
    got = ramp.rgba255([5.0, 9.999, 10.001, 15.0])[:, :3]
    np.testing.assert_allclose(got[0], [127.5, 0, 0])
    assert got[1][0] > 254 and got[1][2] < 1      # just below: red
    assert got[2][2] > 254 and got[2][0] < 1      # just above: blue
    np.testing.assert_allclose(got[3], [127.5, 127.5, 255])
    # Exactly at the step: the first of the repeated stops.
    assert ramp.to_bytes([10.0])[0].tolist() == [255, 0, 0, 255]


def test_alpha_is_interpolated():
    ramp = ColorRamp([(0, (0, 0, 0, 0)), (10, (0, 0, 0, 200))])
    assert ramp.rgba255([2.5])[0, 3] == pytest.approx(50)


def test_nan_gets_the_nodata_colour():
    ramp = ColorRamp([(0, "black"), (1, "white")], nodata=(1, 2, 3, 4))
    got = ramp.to_bytes([[np.nan, 0.5]])
    assert got[0, 0].tolist() == [1, 2, 3, 4]
    assert got[0, 1].tolist() == [128, 128, 128, 255]
    assert ramp.to_bytes([np.nan, np.nan]).tolist() == [[1, 2, 3, 4]] * 2
    assert ColorRamp([(0, "red")]).nodata == (0, 0, 0, 0)


def test_percent_stops_follow_the_height_range():
    ramp = ColorRamp([("0%", (0, 0, 0)), ("50%", (100, 0, 0)), ("100%", (100, 100, 0))])
    assert ramp.uses_percent
    z = np.array([200.0, 300.0, 400.0, 350.0, np.nan])
    np.testing.assert_allclose(ramp.rgba255(z)[:4, :3], [[0, 0, 0], [100, 0, 0], [100, 100, 0],
                                                          [100, 50, 0]])
    # An explicit range overrides the data's.
    np.testing.assert_allclose(ramp.rgba255([150.0], height_range=(100, 200))[0, :3], [100, 0, 0])
    assert not ColorRamp([(0, "red")]).uses_percent


def test_percent_and_height_stops_mix():
    ramp = ColorRamp([("100%", "white"), (0, "black"), ("50%", (255, 0, 0))])
    values, colors = ramp.resolve((-100.0, 300.0))
    assert values.tolist() == [0.0, 100.0, 300.0]
    assert colors[:, 0].tolist() == [0.0, 255.0, 255.0]


def test_to_bytes_rounds_half_up():
    ramp = ColorRamp([(0, (0, 0, 0)), (2, (1, 3, 5))])
    assert ramp.to_bytes([1.0])[0, :3].tolist() == [1, 2, 3]  # 0.5, 1.5, 2.5 → 1, 2, 3


@pytest.mark.parametrize("stops, exc, match", [
    ([], ValueError, "at least one stop"),
    ("0 red", TypeError, "stops"),
    ([(0, (256, 0, 0))], ValueError, "0..255"),
    ([(0, (1, 2))], ValueError, "R, G, B"),
    ([(0, "chartreuse")], ValueError, "unknown colour"),
    ([("120%", "red")], ValueError, "0%..100%"),
    ([("abc", "red")], ValueError, "percentage"),
    ([(math.nan, "red")], ValueError, "finite"),
    ([(0,)], TypeError, "stops"),
])
def test_bad_stops(stops, exc, match):
    with pytest.raises(exc, match=match):
        ColorRamp(stops)


def test_gray_ramp_is_flat_white():
    ramp = gray_ramp()
    np.testing.assert_array_equal(ramp([[-5.0, 0.0, 1e4]]), np.ones((1, 3, 4), dtype=np.float32))


def test_hypsometric_ramp():
    ramp = hypsometric_ramp()
    assert all(s.percent for s in ramp.stops)
    values = [s.value for s in ramp.stops]
    assert values[0] == 0 and values[-1] == 100 and values == sorted(values)
    low, mid, high = ramp.to_bytes([0.0, 50.0, 100.0], height_range=(0, 100))[:, :3].astype(int)
    assert low[1] > low[0] and low[1] > low[2]          # green at the bottom
    assert mid[0] > mid[2] and mid[1] > mid[2]          # tan in the middle
    assert high.tolist() == [255, 255, 255]             # snow on top


# --------------------------------------------------------------------------------------------
# read_color_relief
# --------------------------------------------------------------------------------------------

def test_parse_all_forms(tmp_path):
    path = write_text(tmp_path, "\n".join([
        "# comment line",
        "",
        "   # indented comment",
        "0 0 0 255",
        "10\t255\t0\t0\t128",
        "20,0,255,0",
        "30:1:2:3",
        "40 , 4 , 5 , 6",
        "50% white",
        "60% aqua 100",
        "nv 9 9 9 0",
        "70 7 8 9   # trailing comment",
        "/ a GRASS-style comment",
        "80 GREY",
    ]) + "\n")
    ramp = read_color_relief(path)
    stops = {(s.value, s.percent): s.rgba for s in ramp.stops}
    assert stops == {
        (0.0, False): (0, 0, 255, 255),
        (10.0, False): (255, 0, 0, 128),
        (20.0, False): (0, 255, 0, 255),
        (30.0, False): (1, 2, 3, 255),
        (40.0, False): (4, 5, 6, 255),
        (50.0, True): (255, 255, 255, 255),
        (60.0, True): (0, 191, 191, 100),
        (70.0, False): (7, 8, 9, 255),
        (80.0, False): (191, 191, 191, 255),
    }
    assert ramp.nodata == (9, 9, 9, 0)
    assert ramp.name == "ramp.txt"


def test_parse_negative_and_decimal_elevations(tmp_path):
    ramp = read_color_relief(write_text(tmp_path, "-100.5 1 2 3\n1e3 4 5 6\n12.5% 7 8 9\n"))
    assert [(s.value, s.percent) for s in ramp.stops] == [(-100.5, False), (1000.0, False),
                                                          (12.5, True)]


def test_named_colours_are_gdals():
    assert NAMED_COLORS["aqua"][:3] == (0, 191, 191)
    assert NAMED_COLORS["brown"][:3] == (191, 127, 63)
    assert NAMED_COLORS["orange"][:3] == (255, 127, 0)
    assert NAMED_COLORS["none"] == (0, 0, 0, 0)


@pytest.mark.parametrize("text, line, match", [
    ("0 0 0 0\n100 255 0\n", 2, "colour value"),
    ("0 0 0 0\n\n# c\nabc 1 2 3\n", 4, "elevation"),
    ("10 300 0 0\n", 1, "0..255"),
    ("10 1 2 -3\n", 1, "0..255"),
    ("10 1.5 2 3\n", 1, "unknown colour|integer"),
    ("10 chartreuse\n", 1, "unknown colour"),
    ("150% 1 2 3\n", 1, "0%..100%"),
    ("x% 1 2 3\n", 1, "percentage"),
    ("5\n", 1, "expected"),
    ("1 2 3 4 5 6\n", 1, "too many"),
    ("1 red 7 8\n", 1, "alpha"),
    ("1 red 300\n", 1, "alpha"),
    ("inf 1 2 3\n", 1, "finite"),
    ("1 2 3 x\n", 1, "blue"),
])
def test_parse_errors_name_file_and_line(tmp_path, text, line, match):
    path = write_text(tmp_path, text)
    with pytest.raises(IlmshadeError, match=match) as info:
        read_color_relief(path)
    assert str(path) in str(info.value)
    assert f"line {line}:" in str(info.value)


@pytest.mark.parametrize("text", ["", "# only a comment\n\n", "nv 0 0 0\n"])
def test_file_without_entries(tmp_path, text):
    with pytest.raises(IlmshadeError, match="no colour entries"):
        read_color_relief(write_text(tmp_path, text))


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(IlmshadeError, match="does not exist"):
        read_color_relief(tmp_path / "nope.txt")
    with pytest.raises(IlmshadeError, match="folder"):
        read_color_relief(tmp_path)


def test_binary_file(tmp_path):
    path = tmp_path / "bin.txt"
    path.write_bytes(b"\xff\xfe\x00\x01garbage\x80")
    with pytest.raises(IlmshadeError, match="UTF-8"):
        read_color_relief(path)


def test_hypsometric_ramp_round_trips_through_a_file(tmp_path):
    text = "".join(f"{v} {r} {g} {b}\n" for v, (r, g, b) in HYPSOMETRIC_STOPS)
    assert read_color_relief(write_text(tmp_path, text)) == hypsometric_ramp()


# --------------------------------------------------------------------------------------------
# resolve_color
# --------------------------------------------------------------------------------------------

def test_resolve_color(tmp_path):
    assert resolve_color("gray") == gray_ramp()
    assert resolve_color(" Grey ") == gray_ramp()
    assert resolve_color("relative") == hypsometric_ramp()  # the tints over the raster's own range
    assert resolve_color("hypsometric") == land_ramp()  # the same tints in metres
    ramp = ColorRamp([(0, "red")])
    assert resolve_color(ramp) is ramp
    path = write_text(tmp_path, "0 red\n1 blue\n")
    assert resolve_color(str(path)) == resolve_color(path) == read_color_relief(path)
    with pytest.raises(IlmshadeError, match="gray, hypsometric, bathymetric, relative"):
        resolve_color("viridis")
    with pytest.raises(TypeError, match="color"):
        resolve_color(42)
    bad = write_text(tmp_path, "0 red\nwhat\n", "bad.txt")
    with pytest.raises(IlmshadeError, match="line 2"):
        resolve_color(str(bad))


def test_color_stop_resolve():
    assert ColorStop(25.0, (0, 0, 0, 255), percent=True).resolve(100, 300) == 150
    assert ColorStop(25.0, (0, 0, 0, 255)).resolve(100, 300) == 25


# --------------------------------------------------------------------------------------------
# Against gdaldem color-relief
# --------------------------------------------------------------------------------------------

RAMP_TEXT = """\
# heights and percentages, every separator, a named colour, nodata
nv 10 20 30 40
5%\t40\t90\t20
150,90,160,60
35%:200:190:120
600 brown
70% 180 120 70 200
90% 250 250 250
"""


def gdal_color_relief(gdaldem, src, ramp_file, out):
    subprocess.run([gdaldem, "color-relief", str(src), str(ramp_file), str(out), "-alpha", "-q"],
                   check=True, capture_output=True)
    import rasterio

    with rasterio.open(out) as ds:
        return np.moveaxis(ds.read(), 0, -1).astype(np.int64)


def write_geotiff(path, z, dtype="float32", nodata=None):
    import rasterio
    from affine import Affine

    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1,
                       dtype=dtype, transform=Affine(30.0, 0, 500000.0, 0, -30.0, 4000000.0),
                       crs="EPSG:32617", nodata=nodata) as dst:
        dst.write(z.astype(dtype), 1)


def test_parser_matches_gdaldem_color_relief(gdaldem, tmp_path):
    pytest.importorskip("rasterio")
    z = mountains_and_valleys((60, 70), seed=9).z.astype(np.float64)   # 0..1000 m
    z[10:13, 20:24] = np.nan
    z[0, 0] = np.nan
    z[-1, -1] = np.nan
    src = tmp_path / "dem.tif"
    write_geotiff(src, np.where(np.isnan(z), -9999.0, z), nodata=-9999)
    ramp_file = write_text(tmp_path, RAMP_TEXT)
    ref = gdal_color_relief(gdaldem, src, ramp_file, tmp_path / "out.tif")
    ours = read_color_relief(ramp_file).to_bytes(z).astype(np.int64)
    diff = np.abs(ours - ref)
    assert diff[..., :3].max() <= 1, f"RGB differs by up to {diff[..., :3].max()}"
    assert diff[..., 3].max() <= 1
    # Nodata cells: the nv colour, in both.
    nan = np.isnan(z)
    assert (ref[nan] == [10, 20, 30, 40]).all() and (ours[nan] == [10, 20, 30, 40]).all()
    # The ramp really varies over this DEM: low, middle and clamped high colours all occur.
    assert len(np.unique(ref[~nan][:, :3], axis=0)) > 100


def test_hypsometric_ramp_matches_gdaldem_on_a_real_dem(gdaldem, tmp_path):
    # Int16 rasters larger than 65536 cells take gdaldem's lookup-table path.
    pytest.importorskip("rasterio")
    hm = jacksboro_dem()
    src = tmp_path / "dem.tif"
    write_geotiff(src, hm.z, dtype="int16")
    text = "".join(f"{v} {r} {g} {b}\n" for v, (r, g, b) in HYPSOMETRIC_STOPS)
    ramp_file = write_text(tmp_path, text)
    ref = gdal_color_relief(gdaldem, src, ramp_file, tmp_path / "out.tif")
    ours = hypsometric_ramp().to_bytes(hm.z).astype(np.int64)
    assert np.abs(ours - ref)[..., :3].max() <= 1


def test_grey_named_colours_match_gdaldem(gdaldem, tmp_path):
    pytest.importorskip("rasterio")
    z = np.linspace(0, 160, 17 * 3).reshape(3, 17)
    src = tmp_path / "dem.tif"
    write_geotiff(src, z)
    names = [n for n in NAMED_COLORS if n != "none"]
    text = "".join(f"{10 * i} {name}\n" for i, name in enumerate(names))
    ramp_file = write_text(tmp_path, text)
    ref = gdal_color_relief(gdaldem, src, ramp_file, tmp_path / "out.tif")
    ours = read_color_relief(ramp_file).to_bytes(z).astype(np.int64)
    assert np.abs(ours - ref).max() <= 1


def test_shade_color_in_blocks_equals_the_whole_grid_coloured_at_once():
    # 300 columns: 218 rows a block, so the grid is coloured in two blocks; percentages of the
    # ramp must still refer to the whole grid's min..max.
    from ilmshade.color import hypsometric_ramp
    from ilmshade.lighting import COLOR_BLOCK_CELLS, shade, shade_color

    rng = np.random.default_rng(7)
    z = np.cumsum(rng.normal(size=(400, 300)), axis=0).astype(np.float32)
    z[5:9, 10:20] = np.nan
    assert z.shape[0] * z.shape[1] > COLOR_BLOCK_CELLS
    ramp = hypsometric_ramp()
    got = shade_color(z, ramp, altitude=60)
    intensity = shade(z, altitude=60)
    expected = (ramp(z)[..., :3] * intensity[..., None]).astype(np.float32)
    np.testing.assert_array_equal(got, expected)
    assert got.dtype == np.float32
