"""Height metadata: a band's scale/offset and its vertical unit, in memory and streamed.

Heights are ``raw · scale + offset`` (nodata matched on the raw values first),
and heights in a unit other than the horizontal one are converted into it with
a one-line warning, or a warning that they cannot be, unless ``--cellsize`` or
``-s`` states the units.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner

from faultkit import run_cli
from ilmshade.cli import main
from ilmshade.io import open_raster, read_heightmap

UTM = "EPSG:32617"
TRANSFORM = Affine(2.0, 0.0, 500000.0, 0.0, -2.0, 4000000.0)
FOOT, US_FOOT = 0.3048, 1200 / 3937
RAW_NODATA = -32768


def raw_grid(rows=40, cols=44):
    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[0:rows, 0:cols]
    raw = (2000 * np.sin(yy / 6.0) * np.cos(xx / 7.0) + rng.integers(-50, 50, (rows, cols))).astype(np.int16)
    raw[5:8, 9:12] = RAW_NODATA
    return raw


def write(path, data, *, crs=UTM, transform=TRANSFORM, nodata=RAW_NODATA, scale=None, offset=None,
          unit=None):
    data = np.asarray(data)
    with rasterio.open(path, "w", driver="GTiff", width=data.shape[1], height=data.shape[0], count=1,
                       dtype=data.dtype.name, crs=crs, transform=transform, nodata=nodata) as dst:
        dst.write(data, 1)
        if scale is not None or offset is not None:
            dst.scales = (1.0 if scale is None else scale,)
            dst.offsets = (0.0 if offset is None else offset,)
        if unit is not None:
            dst.units = (unit,)
    return path


def expected(raw, scale=1.0, offset=0.0, factor=1.0, nodata=RAW_NODATA):
    z = (raw.astype(np.float64) * (scale * factor) + offset * factor).astype(np.float32)
    z[raw == nodata] = np.nan
    return z


def read_quietly(path, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        hm = read_heightmap(path, **kw)
    return hm, [str(w.message) for w in caught if issubclass(w.category, UserWarning)]


def streamed(path, **kw):
    source = open_raster(path, warn=False, **kw)
    rows, cols = source.shape
    tiles = [source.read((r, min(r + 16, rows), 0, cols)) for r in range(0, rows, 16)]
    return np.concatenate(tiles)


def test_scale_and_offset_are_applied_exactly(tmp_path):
    raw = raw_grid()
    path = write(tmp_path / "scaled.tif", raw, scale=0.01, offset=100.0)
    hm, caught = read_quietly(path)
    want = expected(raw, 0.01, 100.0)
    np.testing.assert_array_equal(hm.z, want)
    np.testing.assert_array_equal(streamed(path), want)
    assert not caught
    assert "× 0.01 + 100" in hm.meta["height_scale"]
    lo, hi = hm.height_range()
    assert 75 < lo and hi < 125  # true heights, not the raw thousands


def test_nodata_is_matched_on_the_raw_values(tmp_path):
    raw = raw_grid()
    raw[0, 0] = 1  # 1 · 1 − 32769 = −32768: the nodata value, but only after scaling
    path = write(tmp_path / "shifted.tif", raw.astype(np.int32), offset=-32769.0)
    hm, _ = read_quietly(path)
    assert hm.z[0, 0] == -32768.0
    assert np.isnan(hm.z[6, 10])
    np.testing.assert_array_equal(streamed(path), hm.z)


def test_scale_and_offset_from_a_pam_sidecar(tmp_path):
    raw = raw_grid()
    path = write(tmp_path / "pam.tif", raw)
    (tmp_path / "pam.tif.aux.xml").write_text(
        '<PAMDataset><PAMRasterBand band="1"><Offset>-5</Offset><Scale>0.5</Scale>'
        "<UnitType>ft</UnitType></PAMRasterBand></PAMDataset>")
    hm, caught = read_quietly(path)
    want = expected(raw, 0.5, -5.0, FOOT)
    np.testing.assert_array_equal(hm.z, want)
    np.testing.assert_array_equal(streamed(path), want)
    assert len(caught) == 1 and "ft" in caught[0] and "metre" in caught[0]


@pytest.mark.parametrize("unit, factor", [("ft", FOOT), ("foot", FOOT), ("feet", FOOT),
                                          ("US survey foot", US_FOOT), ("ftUS", US_FOOT)])
def test_feet_under_a_metre_crs_are_converted_with_a_warning(tmp_path, unit, factor):
    raw = raw_grid()
    path = write(tmp_path / "feet.tif", raw, unit=unit)
    hm, caught = read_quietly(path)
    want = expected(raw, factor=factor)
    np.testing.assert_array_equal(hm.z, want)
    np.testing.assert_array_equal(streamed(path), want)
    assert len(caught) == 1, caught
    assert "converting the heights to metre" in caught[0]
    assert f"{factor:.10g}" in hm.meta["vertical_units"]


@pytest.mark.parametrize("unit", ["m", "metre", "meters", ""])
def test_metres_under_a_metre_crs_are_left_alone(tmp_path, unit):
    raw = raw_grid()
    path = write(tmp_path / "m.tif", raw, unit=unit or None)
    hm, caught = read_quietly(path)
    np.testing.assert_array_equal(hm.z, expected(raw))
    assert not caught


def test_metres_under_a_feet_crs_become_feet(tmp_path):
    raw = raw_grid()
    path = write(tmp_path / "ftcrs.tif", raw, crs="EPSG:2263", unit="m",
                 transform=Affine(5.0, 0.0, 1000000.0, 0.0, -5.0, 200000.0))
    hm, caught = read_quietly(path)
    np.testing.assert_array_equal(hm.z, expected(raw, factor=1 / US_FOOT))
    assert len(caught) == 1 and "US survey foot" in caught[0]


def test_geographic_cell_sizes_are_metres_so_feet_are_converted(tmp_path):
    raw = raw_grid()
    path = write(tmp_path / "geo.tif", raw, crs="EPSG:4326", unit="ft",
                 transform=Affine(0.0001, 0.0, 15.0, 0.0, -0.0001, 46.0))
    hm, caught = read_quietly(path)
    np.testing.assert_array_equal(hm.z, expected(raw, factor=FOOT))
    assert len(caught) == 1
    # -s states the ratio of units itself: no conversion, no warning
    hm, caught = read_quietly(path, scale=111120.0)
    np.testing.assert_array_equal(hm.z, expected(raw))
    assert not caught


def test_an_unknown_unit_is_warned_about_and_not_converted(tmp_path):
    raw = raw_grid()
    path = write(tmp_path / "cubits.tif", raw, unit="cubits")
    hm, caught = read_quietly(path)
    np.testing.assert_array_equal(hm.z, expected(raw))
    assert len(caught) == 1 and "cubits" in caught[0] and "cannot" in caught[0]


@pytest.mark.parametrize("option", [("--cellsize", 2, 2), ("-s", 1)])
def test_cellsize_or_scale_given_means_no_conversion(tmp_path, option):
    raw = raw_grid()
    path = write(tmp_path / "feet.tif", raw, unit="ft")
    kw = {"cellsize": tuple(option[1:])} if option[0] == "--cellsize" else {"scale": option[1]}
    hm, caught = read_quietly(path, **kw)
    np.testing.assert_array_equal(hm.z, expected(raw))
    assert not caught


def test_cli_warns_once_and_streams_the_same(tmp_path):
    raw = raw_grid()
    path = write(tmp_path / "feet.tif", raw, unit="ft", scale=0.1, offset=50.0)
    metres = write(tmp_path / "metres.tif", expected(raw, 0.1, 50.0, FOOT), nodata=np.nan)
    res = run_cli("hillshade", path, tmp_path / "a.tif")
    assert res.returncode == 0, res.stderr
    warns = [line for line in res.stderr.splitlines() if line.startswith("Warning:")]
    assert len(warns) == 1 and "ft" in warns[0], res.stderr
    res = run_cli("hillshade", path, tmp_path / "b.tif", "--chunks", 16)
    assert res.returncode == 0, res.stderr
    assert len([line for line in res.stderr.splitlines() if line.startswith("Warning:")]) == 1
    assert CliRunner().invoke(main, ["hillshade", str(metres), str(tmp_path / "c.tif"), "-q"]).exit_code == 0
    arrays = []
    for name in "abc":
        with rasterio.open(tmp_path / f"{name}.tif") as ds:
            arrays.append(ds.read(1))
    np.testing.assert_array_equal(arrays[0], arrays[2])
    np.testing.assert_array_equal(arrays[1], arrays[2])


def test_info_shows_scale_offset_and_units(tmp_path):
    path = write(tmp_path / "feet.tif", raw_grid(), unit="ft", scale=0.1, offset=50.0)
    out = CliRunner().invoke(main, ["info", str(path)]).output
    assert "raw × 0.1 + 50" in out
    assert "ft" in out and "0.3048" in out
