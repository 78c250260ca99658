"""The ``"auto"`` contrast of a large raster counts every ``s``-th row (issue 24).

The same rows in memory, streamed and as a dask array, so the three still get
the same stretch and the same picture; a streamed first pass computes the ILMs
of those rows alone (``rows=``), which equal those rows of the whole ILM bit
for bit, by every form of the kernels.
"""

from __future__ import annotations

import collections

import numpy as np
import pytest
import rasterio
from affine import Affine
from hypothesis import given, settings
from hypothesis import strategies as st

from ilmshade import contrast
from ilmshade import ilm as ilm_module
from ilmshade.contrast import (
    HISTOGRAM_BINS,
    auto_range,
    darkening_histogram,
    sample_rows,
    sample_step,
    sampled_histogram,
)
from ilmshade.datasets import mountains_and_valleys
from ilmshade.ilm import intensity_level_map
from ilmshade.io.source import open_raster
from ilmshade.kernels import choice, driver
from ilmshade.params import IlmParams
from ilmshade.scales import scale_levels
from ilmshade.tiled import WindowProduct, stream, stream_raster


def test_the_sample_step_worked_by_hand():
    # 2048² is 4,194,304 cells, SAMPLE_CELLS itself: halving would leave fewer, so every row counts.
    assert sample_step((2048, 2048)) == 1
    assert sample_step((2897, 2897)) == 2  # 8,392,609 cells: half of them is still ≥ 2^22
    assert [sample_step((n, n)) for n in (4000, 8000, 12000, 20000)] == [2, 8, 32, 64]
    # 512 rows: a step of 4 would count 128 rows, fewer than SAMPLE_ROWS (256).
    assert sample_step((512, 100_000)) == 2
    assert sample_step((100_000_000,)) == 1 and sample_step((2, 3, 10**8)) == 1


@settings(max_examples=60, deadline=None)
@given(first=st.integers(0, 500), count=st.integers(0, 300), power=st.integers(0, 6))
def test_sample_rows_are_the_rasters_multiples_of_the_step(first, count, power):
    step = 1 << power
    rows = sample_rows(first, count, step) + first
    assert rows.tolist() == [r for r in range(first, first + count) if r % step == 0]


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**16), power=st.integers(0, 4), cuts=st.lists(st.integers(1, 59), max_size=4))
def test_tiles_sampled_histograms_add_up_to_the_whole_rasters(seed, power, cuts):
    rng = np.random.default_rng(seed)
    level = rng.random((60, 7), dtype=np.float32)
    level[rng.random(level.shape) < 0.1] = np.nan
    step = 1 << power
    edges = [0, *sorted(set(cuts)), 60]
    parts = sum(sampled_histogram(level[a:b], a, step) for a, b in zip(edges, edges[1:]))
    np.testing.assert_array_equal(parts, sampled_histogram(level, 0, step))
    np.testing.assert_array_equal(sampled_histogram(level, 0, step), darkening_histogram(level[::step]))


@pytest.fixture
def small_samples(monkeypatch):
    """Sampling from 256 cells and 4 rows on, so that small rasters sample as a 20000² one does."""
    monkeypatch.setattr(contrast, "SAMPLE_CELLS", 256)
    monkeypatch.setattr(contrast, "SAMPLE_ROWS", 4)


def test_auto_range_counts_the_sampled_rows_only(small_samples):
    level = np.ones((64, 64), dtype=np.float32)  # rows 0, 16, 32, 48 darken by 0.5, the others not at all
    level[::16] = 0.5
    assert sample_step(level.shape) == 16
    low, high = auto_range(level)
    assert abs(low - 0.5) < 1 / HISTOGRAM_BINS and abs(high - (0.5 + 1.5 / HISTOGRAM_BINS)) < 1e-12
    assert auto_range(np.ones((3, 3), dtype=np.float32)) == auto_range(np.ones(9, dtype=np.float32))


GRID = np.random.default_rng(5).normal(size=(41, 37)).cumsum(0).cumsum(1).astype(np.float32) * 3.0
GRID[10:14, 4:9] = np.nan

PARAMS = [IlmParams(levels=4), IlmParams(levels=(3, 9), rule="angle", sampling="sparse"),
          IlmParams(directions=16, levels=5, rule="angle"), IlmParams(directions=4, levels=6, step=1.5),
          IlmParams(levels="40m", rule="angle")]


@pytest.mark.parametrize("policy", ["compiled", "twins", "reference"])
@pytest.mark.parametrize("params", PARAMS, ids=str)
@settings(max_examples=8, deadline=None)
@given(picked=st.sets(st.integers(0, 40), max_size=12))
def test_the_ilm_of_some_rows_is_those_rows_of_the_whole(policy, params, picked):
    rows = sorted(picked)
    cellsize = (np.linspace(8.0, 12.0, 41), np.linspace(10.0, 14.0, 41))  # a reach in metres: bands of levels
    with choice.using(policy):
        whole = intensity_level_map(GRID, cellsize=cellsize, params=params)
        part = intensity_level_map(GRID, cellsize=cellsize, params=params, rows=rows)
    assert part.shape == (len(rows), 37)
    np.testing.assert_array_equal(part, whole[rows])


PLATEAU = np.full((90, 80), 10.0, dtype=np.float32)  # flat, but for a pit: most cells see nothing higher
PLATEAU[12:20, 6:15] = 4.0  # (large enough for a sample to be worth taking)


@pytest.mark.parametrize("grid, used", [(GRID, "paired"), (PLATEAU, "skip")], ids=["rough", "plateau"])
def test_one_run_of_rows_is_walked_as_the_whole_grid_is(monkeypatch, grid, used):
    """A strip of a streamed tile: consecutive rows skip and pair as the whole grid's, the same numbers."""
    from ilmshade.kernels import Mode, ilm_numba

    plan, dy = IlmParams(levels=4).plan(shape=grid.shape), np.full(grid.shape[0], 10.0)  # the height rule, grid rays
    run, want = driver.kernel_call(grid, plan, dy, dy, Mode.HEIGHT, skip=False, paired=False)
    run()  # every cell walked, one direction at a time
    seen = collections.Counter()
    paired, bound = ilm_numba.paired_rows, driver.unoccluded_bound

    def pairing(*args):
        seen["paired"] += 1
        return paired(*args)

    def skipping(*args, **kwargs):
        found = bound(*args, **kwargs)
        seen["skip"] += found.size > 0
        return found

    monkeypatch.setattr(ilm_numba, "paired_rows", pairing)
    monkeypatch.setattr(driver, "unoccluded_bound", skipping)
    with choice.using("compiled"):
        got = driver.run_rows(grid, plan, dy, dy, Mode.HEIGHT, np.arange(7, 30), skip="auto")
        scattered = driver.run_rows(grid, plan, dy, dy, Mode.HEIGHT, [3, 9, 10, 33], skip="auto")
    np.testing.assert_array_equal(got, want[7:30])
    np.testing.assert_array_equal(scattered, want[[3, 9, 10, 33]])
    assert seen[used] == 1  # the run of rows, not the scattered ones (every cell walked, no pairs)


@pytest.mark.parametrize("rows", [[3, 2], [5, 5], [41], [-1], [[1, 2]], [1.5]])
def test_rows_that_are_not_increasing_rows_of_the_grid_are_refused(rows):
    with pytest.raises(ValueError, match="rows must be increasing row indices of the grid's 41 rows"):
        intensity_level_map(GRID, rows=rows)


@pytest.mark.parametrize("policy", ["compiled", "twins"])
@pytest.mark.parametrize("at_once", [256, 4])
def test_a_looks_scales_of_some_rows_are_those_rows_of_the_whole(monkeypatch, policy, at_once):
    from ilmshade import scales

    monkeypatch.setattr(scales, "ROWS_AT_ONCE", at_once)  # 4: the rows computed a few at a time
    z = mountains_and_valleys(120, seed=9).z.astype(np.float32)
    z[50:58, 10:40] = np.nan
    params, dy = IlmParams(levels=(3, 24, 60), rule="angle", sampling="sparse"), np.full(120, 30.0)
    keep = (slice(16, 112), slice(8, 100))
    rows = np.array([0, 1, 5, 16, 40, 41, 95])
    with choice.using(policy):
        for kept in (None, keep):
            whole = list(scale_levels(z, dy, dy, params, 6, keep=kept))
            part = list(scale_levels(z, dy, dy, params, 6, keep=kept, rows=rows))
            for full, some in zip(whole, part, strict=True):
                np.testing.assert_array_equal(some, full[rows])
        only = next(scale_levels(z, dy, dy, params, 6, keep=keep, only=2, rows=rows))
        np.testing.assert_array_equal(only, whole[2][rows])


def _dem(path, n=90):
    z = mountains_and_valleys(n, seed=4).z.astype(np.float32)
    z[30:41, 20:70] = np.nan
    with rasterio.open(path, "w", driver="GTiff", width=n, height=n, count=1, dtype="float32",
                       crs="EPSG:32633", transform=Affine(10, 0, 4e5, 0, -10, 5e6), nodata=np.nan) as dst:
        dst.write(z, 1)
    return path


PRODUCTS = {
    "look": WindowProduct("shade", IlmParams(levels=(3, 7, 12)), contrast="auto", strength=0.85,
                          scale_weights=(0.5, 0.3, 0.2), ambient=0.2, lit_darkening=2.0),
    "look on overviews": WindowProduct("shade", IlmParams(levels=(3, 12, 40), rule="angle", sampling="sparse"),
                                       contrast="auto", strength=0.9, scale_weights=(0.5, 0.3, 0.2),
                                       overview=4),
    "one scale": WindowProduct("shade", IlmParams(levels=6), contrast="auto", strength=0.85),
    "ilm": WindowProduct("ilm", IlmParams(levels=5), contrast="auto"),
}


def _in_memory(path, product):
    source = open_raster(path)
    heights = source.read((0, source.shape[0], 0, source.shape[1]))
    level, ranges = product.level_of(heights, source.dy, source.dx)
    return product.resolved_on(level, ranges)(heights, source.dy, source.dx)


@pytest.mark.parametrize("name", sorted(PRODUCTS))
def test_streamed_sampled_auto_equals_in_memory_and_computes_the_counted_rows_first(
        small_samples, tmp_path, monkeypatch, name):
    path = _dem(tmp_path / "dem.tif")
    assert sample_step((90, 90)) == 16
    product = PRODUCTS[name].validate()
    first_pass = collections.Counter()
    real = driver.run_plan

    def noting(*args, rows=None, **kwargs):
        if rows is not None:
            first_pass[len(rows)] += 1
        return real(*args, rows=rows, **kwargs)

    monkeypatch.setattr(driver, "run_plan", noting)  # whether called by intensity_level_map or a look's scales
    monkeypatch.setattr(ilm_module, "run_plan", noting)
    stream_raster(open_raster(path), tmp_path / "out.tif", product, chunks=32, output_type="float32", threads=2)
    with rasterio.open(tmp_path / "out.tif") as src:
        got = src.read(1)
    np.testing.assert_array_equal(got, _in_memory(path, product))
    # Tiles of 32 rows: rows 0 and 16 of each counted, so no first-pass ILM has more than two rows of
    # the grid (an overview's, four at most: the block rows they lie between); no ILMs were kept.
    assert first_pass and max(first_pass) <= (4 if product.on_overviews else 2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dem.tif", "out.tif"]


def test_the_dask_histograms_count_the_same_rows(small_samples):
    import dask.array as da

    import ilmshade

    z = mountains_and_valleys(90, seed=4).z.astype(np.float32)
    lazy = ilmshade.shade(da.from_array(z, chunks=(23, 40)), look="map", overview=4).compute()
    np.testing.assert_array_equal(lazy, ilmshade.shade(z, look="map", overview=4))
    assert stream.sample_step((90, 90)) == 16
