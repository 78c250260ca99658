"""The contrast stretch of the ILM's darkening, and the reach in ground units (issue 13).

- ``"none"`` is the paper's equation 6 bit for bit; a fixed stretch is worked
  out by hand; ``"auto"``'s percentiles are within a bin of numpy's exact
  quantiles (hypothesis) and come out the same for a raster in memory, as a
  dask array and streamed tile by tile.
- A reach in metres gives the ILM of the levels it stands for.
"""

from __future__ import annotations

import dask.array as da
import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import ilmshade
from ilmshade.cli import main
from ilmshade.contrast import (
    HISTOGRAM_BINS,
    auto_range,
    check_contrast,
    darkening_histogram,
    range_from_histogram,
    stretch,
)
from ilmshade.datasets import mountains_and_valleys
from ilmshade.lighting import combine, lambert, shade
from ilmshade.rays import levels_in_cells


@pytest.fixture(scope="module")
def hills():
    hm = mountains_and_valleys(90, seed=4)
    z = hm.z.copy()
    z[30:36, 40:52] = np.nan
    return ilmshade.Heightmap(z, dy=hm.dy, dx=hm.dx)


def test_none_is_the_papers_equation_bit_for_bit(hills):
    ilm = ilmshade.intensity_level_map(hills, levels=6)
    light = lambert(hills)
    for strength in (1.0, 0.5, 0.0):
        paper = light * (np.float32(1) - np.float32(strength) * (np.float32(1) - ilm))
        got = shade(hills, levels=6, strength=strength, contrast="none")
        np.testing.assert_array_equal(got, paper if strength != 1.0 else light * ilm)
        np.testing.assert_array_equal(combine(light, ilm, strength), got)


def test_a_fixed_stretch_worked_by_hand():
    # d = 1 − ILM = 0, 0.05, 0.15, 0.25, 0.4 → stretched over 0.05..0.25: 0, 0, 0.5, 1, 1.
    ilm = np.array([1.0, 0.95, 0.85, 0.75, 0.6], dtype=np.float32)
    np.testing.assert_allclose(stretch(ilm, 0.05, 0.25), [0, 0, 0.5, 1, 1], atol=1e-6)
    got = combine(np.full(5, 0.8), ilm, strength=0.5, contrast=(0.05, 0.25))
    np.testing.assert_allclose(got, 0.8 * np.array([1, 1, 0.75, 0.5, 0.5]), atol=1e-6)
    black = combine(np.full(5, 0.8), ilm, strength=2.0, contrast="0.05,0.25")  # the text spelling
    np.testing.assert_allclose(black, 0.8 * np.array([1, 1, 0, 0, 0]), atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(values=arrays(np.float32, st.integers(1, 400), elements=st.floats(0, 1, width=32)),
       low=st.floats(0, 50), high=st.floats(50.5, 100))
def test_auto_percentiles_are_within_a_bin_of_the_exact_quantile(values, low, high):
    darkening = (np.float32(1) - values).astype(np.float64)
    got = range_from_histogram(darkening_histogram(values), (low, high))
    exact = np.quantile(darkening, [low / 100, high / 100], method="inverted_cdf")
    assert abs(got[0] - exact[0]) <= 1 / HISTOGRAM_BINS
    # high is moved a bin above low where both fall in one bin (a flat raster): the stretch exists
    assert abs(got[1] - exact[1]) <= 1 / HISTOGRAM_BINS or got[1] - got[0] <= 1.5 / HISTOGRAM_BINS
    assert got[0] < got[1]


def test_histograms_of_tiles_add_up_to_the_whole_rasters(hills):
    ilm = ilmshade.intensity_level_map(hills, levels=7)
    parts = [darkening_histogram(ilm[r:r + 17, c:c + 23]) for r in range(0, 90, 17) for c in range(0, 90, 23)]
    np.testing.assert_array_equal(sum(parts), darkening_histogram(ilm))
    assert auto_range(np.full((3, 3), np.nan)) is None


def test_auto_is_the_same_in_memory_as_a_dask_array(hills):
    want = shade(hills, levels=7, rule="angle", contrast="auto", strength=0.85)
    lazy = ilmshade.shade(da.from_array(hills.z, chunks=(13, 11)), cellsize=(hills.dy, hills.dx), levels=7,
                          rule="angle", contrast="auto", strength=0.85)
    np.testing.assert_array_equal(lazy.compute(), want)
    level = ilmshade.intensity_level_map(hills, levels=7)
    with_ilm = ilmshade.shade(da.from_array(hills.z, chunks=(13, 11)), cellsize=(hills.dy, hills.dx),
                              ilm=da.from_array(level, chunks=(20, 20)), contrast="auto")
    np.testing.assert_array_equal(with_ilm.compute(), shade(hills, ilm=level, contrast="auto"))
    assert not np.array_equal(want, shade(hills, levels=7, rule="angle", strength=0.85))  # it did stretch


def _write(path, z, cell=2.0):
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1,
                       dtype="float32", crs="EPSG:32633", nodata=-9999.0,
                       transform=Affine(cell, 0, 4e5, 0, -cell, 5e6)) as dst:
        dst.write(np.where(np.isnan(z), -9999.0, z).astype(np.float32), 1)
    return path


@pytest.mark.parametrize("command", [["shade"], ["shade", "--color", "hypsometric"], ["ilm", "--contrast", "auto"]])
def test_streamed_auto_equals_in_memory(hills, tmp_path, command):
    dem = _write(tmp_path / "dem.tif", hills.z)
    runner = CliRunner()
    whole = runner.invoke(main, [command[0], str(dem), str(tmp_path / "whole.tif"), *command[1:]])
    tiled = runner.invoke(main, [command[0], str(dem), str(tmp_path / "tiled.tif"), *command[1:],
                                 "--chunks", "32"])
    assert whole.exit_code == 0 and tiled.exit_code == 0, whole.output + tiled.output
    assert "contrast auto" in whole.output and "streamed in 9 tiles" in tiled.output
    with rasterio.open(tmp_path / "whole.tif") as a, rasterio.open(tmp_path / "tiled.tif") as b:
        np.testing.assert_array_equal(a.read(), b.read())


def test_the_depth_look_is_the_stretched_horizon_rule_ten_cells_out(hills, tmp_path):
    dem = _write(tmp_path / "dem.tif", hills.z, cell=2.0)
    result = CliRunner().invoke(main, ["shade", str(dem), str(tmp_path / "s.tif"), "--output-type", "float32",
                                       "--look", "depth"])
    assert result.exit_code == 0, result.output
    # 2 m cells: ten cells would be 20 m, more than the 10 m floor of the auto reach
    assert "L=10 (auto: 20 m), rule angle; contrast auto" in result.output and "strength 0.85" in result.output
    with rasterio.open(tmp_path / "s.tif") as src:
        got = src.read(1)
    hm = ilmshade.read_heightmap(dem)
    np.testing.assert_array_equal(got, shade(hm, levels=10, rule="angle", contrast="auto", strength=0.85))


@pytest.mark.parametrize("cell, reach, levels", [
    (1.0, "30m", 30), (1.0, "0.3km", 300), (1.0, "10m,40m", (10, 40)),
    (2.5, "30m", 12), (2.5, "0.3km", 120), (2.5, "10m, 40m", (4, 16)),
    (30.0, "30m", 1), (30.0, "0.3km", 10), (30.0, "10m,40m", 1),  # both scales are one cell
])
def test_a_reach_in_metres_is_the_levels_it_stands_for(hills, cell, reach, levels):
    hm = ilmshade.Heightmap(hills.z, dy=cell, dx=cell)
    want = ilmshade.intensity_level_map(hm, levels=levels)
    np.testing.assert_array_equal(ilmshade.intensity_level_map(hm, levels=reach), want)
    lazy = ilmshade.intensity_level_map(da.from_array(hm.z, chunks=(31, 29)), cellsize=cell, levels=reach)
    np.testing.assert_array_equal(lazy.compute(), want)


def test_the_auto_reach_is_ten_cells_held_within_10_m_and_1_km_and_5_to_40_cells():
    # 0.1 m: 10 m would be 100 cells, held at 40; 250 m and 2.4 km: 1 km is under 5 cells, held at 5
    assert [levels_in_cells("auto", c) for c in (0.1, 0.5, 1.0, 30.0, 90.0, 250.0, 2400.0, 5000.0)] == \
        [40, 20, 10, 10, 10, 5, 5, 5]


@pytest.mark.parametrize("bad, match", [("0.9,0.1", "LOW < HIGH"), ("strong", "auto, none or LOW,HIGH"),
                                        ((0.1, 1.5), "LOW < HIGH"), ("0.1,nan", "finite"), ((), "auto")])
def test_bad_contrasts_are_refused_by_name(bad, match):
    with pytest.raises(ValueError, match=match):
        check_contrast(bad)


def _geographic(tmp_path):
    """5' cells from 60°N to 50°N: dx 4.6..6.0 km, dy 9.3 km, so 100 km is 14 cells north, 13 south."""
    z = mountains_and_valleys(120, seed=5).z.astype(np.float32)
    path = tmp_path / "geo.tif"
    with rasterio.open(path, "w", driver="GTiff", width=120, height=120, count=1, dtype="float32",
                       crs="EPSG:4326", transform=Affine(1 / 12, 0, 10.0, 0, -1 / 12, 60.0),
                       nodata=-9999.0) as dst:
        dst.write(z, 1)
    return path


def test_a_ground_reach_is_the_same_ground_on_every_row_of_a_geographic_raster(tmp_path):
    hm = ilmshade.read_heightmap(_geographic(tmp_path))
    bands = ilmshade.IlmParams(levels="100km").row_bands(hm.dy, hm.dx)
    assert [p.levels for _, _, p in bands] == [14, 13]  # more cells where dx is smaller (north)
    got = ilmshade.intensity_level_map(hm, levels="100km")
    for start, stop, params in bands:  # each band as if the whole raster had its levels
        np.testing.assert_array_equal(got[start:stop], ilmshade.intensity_level_map(hm, params=params)[start:stop])
    np.testing.assert_allclose(ilmshade.intensity_level_map(hm, levels="100km", backend="numpy"), got, atol=1e-5)
    lazy = ilmshade.intensity_level_map(da.from_array(hm.z, chunks=(17, 23)), cellsize=(hm.dy, hm.dx),
                                        levels="100km")
    np.testing.assert_array_equal(lazy.compute(), got)


def test_a_streamed_ground_reach_equals_in_memory_on_a_geographic_raster(tmp_path):
    dem = _geographic(tmp_path)
    runner = CliRunner()
    args = ["shade", str(dem), "-L", "100km"]
    whole = runner.invoke(main, [*args[:2], str(tmp_path / "whole.tif"), *args[2:]])
    tiled = runner.invoke(main, [*args[:2], str(tmp_path / "tiled.tif"), *args[2:], "--chunks", "32"])
    assert whole.exit_code == 0 and tiled.exit_code == 0, whole.output + tiled.output
    assert "L=13..14 (100km:" in whole.output
    with rasterio.open(tmp_path / "whole.tif") as a, rasterio.open(tmp_path / "tiled.tif") as b:
        np.testing.assert_array_equal(a.read(), b.read())


@settings(max_examples=60, deadline=None)
@given(values=st.lists(st.one_of(st.floats(-0.5, 1.5, width=32), st.just(float("nan")), st.just(1.0),
                                 st.just(0.0)), min_size=0, max_size=600),
       block=st.integers(1, 64))
def test_darkening_histogram_by_blocks_counts_every_bin_as_one_pass(values, block):
    """Counting a block at a time (issue 24: small temporaries) gives the bins of one pass in float64,
    and so does the compiled kernel, by rows of any shape."""
    from ilmshade.kernels import overview_numba, twins

    level = np.array(values, dtype=np.float32)
    finite = level[~np.isnan(level)]
    darkening = (np.float32(1.0) - finite).astype(np.float64)  # 1 − ILM is float32, as the stretch has it
    index = np.clip(np.floor(darkening * HISTOGRAM_BINS), 0, HISTOGRAM_BINS - 1)
    expected = np.bincount(index.astype(np.int64), minlength=HISTOGRAM_BINS)
    saved = twins._HISTOGRAM_BLOCK
    twins._HISTOGRAM_BLOCK = block
    try:
        got = twins.darkening_histogram(level.reshape(-1, 1) if level.size else level, HISTOGRAM_BINS)
    finally:
        twins._HISTOGRAM_BLOCK = saved
    np.testing.assert_array_equal(got, expected)
    shaped = level.reshape(-1, 1) if level.size % 3 else level.reshape(3, -1)
    np.testing.assert_array_equal(overview_numba.darkening_histogram(shaped, HISTOGRAM_BINS), expected)
    np.testing.assert_array_equal(darkening_histogram(shaped), expected)
