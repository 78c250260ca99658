"""A look's far scales on overviews (issue 24): block means, the far levels' sum, tiles equal the whole.

The references here are written apart from the code: block means by ``np.nanmean`` block by block,
the bilinear weights by hand, the far scale from the plain numpy ILM of the block means. The
overview is an approximation of walking every scale on the grid; how close it comes is held on a
real DEM (Jacksboro), and ``overview=0`` is the exact multi-scale picture, bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

import ilmshade
from ilmshade import overview as ov
from ilmshade import scales
from ilmshade.cli import main
from ilmshade.datasets import jacksboro_dem, mountains_and_valleys
from ilmshade.encoding import intensity_to_byte
from ilmshade.ilm import intensity_level_map
from ilmshade.io.source import open_raster
from ilmshade.kernels import choice, overview_numba, twins
from ilmshade.looks import LOOKS
from ilmshade.params import IlmParams
from ilmshade.tiled import WindowProduct, stream_raster

MAP = LOOKS["map"]


# --- the pieces, against hand-worked values ---------------------------------------------------

def test_factors_levels_and_halo_by_hand():
    # 30 / 2 = 15 ≥ 12 > 30 / 4; 100 / 8 = 12.5 ≥ 12; 300 / 16 = 18.75 ≥ 12 > 300 / 32.
    assert [ov.factor(scale, 12) for scale in (5, 23, 24, 30, 100, 300)] == [1, 1, 2, 2, 8, 16]
    assert [ov.coarse_levels(scale, block) for scale, block in ((30, 2), (100, 8), (300, 16))] == [15, 13, 19]
    assert ov.halo(19, 16) == 16 * 21 and ov.halo(7, 1) == 7
    assert scales.scale_blocks(IlmParams(levels=(5, 30, 100, 300)), 12) == [1, 2, 8, 16]
    assert scales.scale_blocks(IlmParams(levels=(5, 30, 100, 300), weights="linear"), 12) == [1, 1, 1, 1]
    assert scales.scale_blocks(IlmParams(levels=(5, 30, 100, 300)), 0) == [1, 1, 1, 1]
    halo, align = scales.scale_reach(IlmParams(levels=(5, 30, 100, 300), rule="angle", sampling="sparse"), 12)
    assert align == 16 and halo % 16 == 0 and halo >= 300


@pytest.mark.parametrize("bad", [-1, 1.5, "12", True, None, 10**7])
def test_an_overview_that_is_not_a_whole_number_of_levels_is_refused(bad):
    with pytest.raises(ValueError, match="overview must be a whole number of levels"):
        ov.check_overview(bad)


def test_axis_weights_by_hand():
    # Blocks of 4: centres at 1.5 and 5.5; cells 0, 1 take block 0; 2..5 lie between; 6, 7 take block 1.
    near, far, weight = ov.axis_weights(8, 2, 4)
    assert near.tolist() == [0, 0, 0, 0, 0, 0, 1, 1]
    assert far.tolist() == [1, 1, 1, 1, 1, 1, 1, 1]
    np.testing.assert_allclose(weight, [0, 0, 0.125, 0.375, 0.625, 0.875, 0, 0])


@st.composite
def grids(draw, most=70):
    rows, cols = draw(st.integers(1, most)), draw(st.integers(1, most))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    z = rng.normal(0, 50, (rows, cols)).astype(draw(st.sampled_from([np.float32, np.float64])))
    if draw(st.booleans()):
        z[rng.random((rows, cols)) < draw(st.floats(0.0, 0.9))] = np.nan
    return z


@settings(max_examples=60, deadline=None)
@given(z=grids(), block=st.sampled_from([1, 2, 4, 8, 16]))
def test_block_means_are_nanmeans_of_each_block_and_twin_equals_kernel(z, block):
    rows, cols = z.shape
    want = np.full((-(-rows // block), -(-cols // block)), np.nan)
    for i in range(want.shape[0]):
        for j in range(want.shape[1]):
            cells = z[i * block:(i + 1) * block, j * block:(j + 1) * block].astype(np.float64)
            if np.isfinite(cells).any():
                want[i, j] = np.nanmean(cells)
    twin, kernel = twins.block_mean(z, block), overview_numba.block_mean(z, block)
    np.testing.assert_array_equal(twin, kernel)
    np.testing.assert_allclose(twin, want, rtol=1e-6, atol=1e-5)
    assert np.array_equal(np.isnan(twin), np.isnan(want))


@settings(max_examples=40, deadline=None)
@given(z=grids(), block=st.sampled_from([2, 8, 16]), top=st.integers(0, 9), left=st.integers(0, 9))
def test_block_means_of_a_view_equal_those_of_its_copy(z, block, top, left):
    """The kernel reads a window's rows in place (no copy): a window, a transposed or strided grid
    gives what its contiguous copy gives."""
    for view in (z[top:, left:], z.T, z[::2, ::-1], z[top:top + 1, left:]):
        if view.size == 0:
            continue
        copy = np.ascontiguousarray(view)
        np.testing.assert_array_equal(overview_numba.block_mean(view, block), overview_numba.block_mean(copy, block))
        np.testing.assert_array_equal(overview_numba.block_mean(view, block), twins.block_mean(view, block))


@settings(max_examples=40, deadline=None)
@given(z=grids(), block=st.sampled_from([2, 4, 8]), split=st.integers(1, 8))
def test_a_window_starting_on_a_block_has_the_whole_grids_blocks(z, block, split):
    start = split * block
    if start >= z.shape[0]:
        return
    whole, part = ov.block_mean(z, block), ov.block_mean(z[start:], block)
    np.testing.assert_array_equal(part, whole[split:])


@settings(max_examples=40, deadline=None)
@given(value=st.floats(0, 1), rows=st.integers(1, 40), cols=st.integers(1, 40), block=st.sampled_from([2, 4, 8]))
def test_the_far_scale_keeps_a_constant_and_a_ramp_between_centres(value, rows, cols, block):
    """Scale 1 and no near levels: the level is 1 − the far sums interpolated back, in both forms."""
    shape = (-(-rows // block), -(-cols // block))
    axes = ov.axis_weights(rows, shape[0], block), ov.axis_weights(cols, shape[1], block)
    heights = np.ones((rows, cols), dtype=np.float32)
    constant = np.full(shape, value, dtype=np.float32)
    ramp = (np.arange(shape[1], dtype=np.float32) / max(1, shape[1] - 1))[None, :].repeat(shape[0], 0)
    centres = np.clip((np.arange(cols) - (block - 1) / 2) / block, 0, shape[1] - 1) / max(1, shape[1] - 1)
    for form in (twins.far_scale, overview_numba.far_scale):
        np.testing.assert_allclose(form(constant, *axes, heights, heights, 0.0, 1.0), 1 - np.float32(value),
                                   atol=1e-6)
        level = form(ramp, *axes, heights, heights, 0.0, 1.0)
        np.testing.assert_allclose(level[0], 1 - centres, atol=1e-6)  # linear in the block coordinate


def _far_reference(far, rows, cols, near, heights, near_levels, scale):
    """The far scale cell by cell, in float64: bilinear over the blocks with data, plus the near sum."""
    out = np.full(heights.shape, np.nan)
    for r in range(heights.shape[0]):
        for c in range(heights.shape[1]):
            if np.isnan(heights[r, c]):
                continue
            i0, i1, t = rows[0][r], rows[1][r], rows[2][r]
            j0, j1, s = cols[0][c], cols[1][c], cols[2][c]
            num = den = 0.0
            for i, j, w in ((i0, j0, (1 - t) * (1 - s)), (i0, j1, (1 - t) * s), (i1, j0, t * (1 - s)), (i1, j1, t * s)):
                if not np.isnan(far[i, j]):
                    num, den = num + w * far[i, j], den + w
            if den > 0:
                total = num / den + (near_levels * (1 - near[r, c]) if near_levels else 0.0)
                out[r, c] = min(1.0, max(0.0, 1 - total / scale))
    return out


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), rows=st.integers(1, 30), cols=st.integers(1, 30),
       block=st.sampled_from([2, 4, 8]), near_levels=st.sampled_from([0.0, 5.0]), holes=st.floats(0, 0.6))
def test_far_scale_twin_equals_kernel_and_the_plain_reference(seed, rows, cols, block, near_levels, holes):
    rng = np.random.default_rng(seed)
    shape = (-(-rows // block), -(-cols // block))
    far = (rng.random(shape) * 20).astype(np.float32)
    far[rng.random(shape) < holes] = np.nan
    heights = rng.random((rows, cols)).astype(np.float32)
    heights[rng.random((rows, cols)) < 0.1] = np.nan
    near = np.where(np.isnan(heights), np.nan, rng.random((rows, cols))).astype(np.float32)
    axes_r, axes_c = ov.axis_weights(rows, shape[0], block), ov.axis_weights(cols, shape[1], block)
    twin = twins.far_scale(far, axes_r, axes_c, near if near_levels else heights, heights, near_levels, 30.0)
    kernel = overview_numba.far_scale(far, axes_r, axes_c, near, heights, near_levels, 30.0)
    np.testing.assert_array_equal(twin, kernel)
    want = _far_reference(far, axes_r, axes_c, near, heights, near_levels, 30.0)
    np.testing.assert_allclose(kernel, want, atol=2e-6)
    assert np.array_equal(np.isnan(kernel), np.isnan(want))


# --- a scale on its overview ------------------------------------------------------------------

@pytest.fixture(scope="module")
def hills():
    return mountains_and_valleys(96, seed=11)


def test_without_an_overview_every_scale_is_its_own_ilm_bit_for_bit(hills):
    params = IlmParams(levels=(3, 9, 20), rule="angle", sampling="sparse")
    z, dy, dx = hills.z, hills.dy, hills.dx
    for scale, level in zip((3, 9, 20), scales.scale_levels(z, dy, dx, params, 0)):
        want = intensity_level_map(z, cellsize=(dy, dx), params=params.replace(levels=scale))
        np.testing.assert_array_equal(level, want)


def test_a_far_scale_is_its_near_levels_plus_the_overviews_far_ones(hills):
    """Worked apart: nanmean blocks, the reference ILM on them, the far levels' sum, bilinear back."""
    params = IlmParams(levels=(4, 32), rule="angle", sampling="sparse")
    z = hills.z.astype(np.float32)
    z[10:20, 30:60] = np.nan
    dy, dx = np.full(z.shape[0], 10.0), np.full(z.shape[0], 10.0)
    near, far_level = scales.scale_levels(z, dy, dx, params, overview=8)
    block = ov.factor(32, 8)
    assert block == 4
    coarse = ov.block_mean(z, block)
    coarse_ilm = {n: intensity_level_map(coarse, cellsize=(40.0, 40.0), backend="numpy",
                                         params=params.replace(levels=n)) for n in (8, 1)}
    far = np.maximum(8 * (1 - coarse_ilm[8]) - 1 * (1 - coarse_ilm[1]), 0) * block
    rows = ov.axis_weights(z.shape[0], coarse.shape[0], block)
    cols = ov.axis_weights(z.shape[1], coarse.shape[1], block)
    want = _far_reference(far, rows, cols, near, z, 4.0, 32.0)
    np.testing.assert_allclose(far_level, want, atol=1e-5)
    np.testing.assert_array_equal(near, intensity_level_map(z, cellsize=(dy, dx), params=params.replace(levels=4)))
    assert np.array_equal(np.isnan(far_level), np.isnan(z))


def test_keeping_some_cells_computes_them_as_the_whole(hills):
    params = MAP.ilm.replace(levels=(3, 24, 40))
    z, dy, dx = hills.z, hills.dy, hills.dx
    whole = list(scales.scale_levels(z, dy, dx, params, 6))
    keep = (slice(32, 64), slice(16, 48))  # starts on the largest block (8)
    for full, part in zip(whole, scales.scale_levels(z, dy, dx, params, 6, keep=keep)):
        np.testing.assert_array_equal(part, full[keep])
    only = next(scales.scale_levels(z, dy, dx, params, 6, only=2))
    np.testing.assert_array_equal(only, whole[2])


STRIPS_Z = mountains_and_valleys(80, seed=5).z.astype(np.float32)
STRIPS_Z[40:47, 12:30] = np.nan
STRIPS_PARAMS = IlmParams(levels=(3, 12, 40), rule="angle", sampling="sparse")


@pytest.mark.parametrize("policy", ["compiled", "twins"])
@settings(max_examples=25, deadline=None)
@given(cuts=st.lists(st.integers(1, 63), max_size=6, unique=True), at_once=st.sampled_from([1, 5, 256]),
       only=st.sampled_from([None, 0, 1, 2]))
def test_a_windows_scales_of_any_run_of_rows_are_those_rows_of_the_whole(policy, cuts, at_once, only):
    """The strips a streamed tile's picture is made of: every scale of rows first:stop, bit for bit."""
    dy = np.linspace(9.0, 11.0, 80)  # a cell size per row, as a geographic raster's
    keep = (slice(8, 72), slice(16, 64))  # starts on the largest block (4)
    with choice.using(policy):
        whole = list(scales.scale_levels(STRIPS_Z, dy, dy, STRIPS_PARAMS, 4, keep=keep, only=only))
        window = scales.ScaleWindow(STRIPS_Z, dy, dy, STRIPS_PARAMS, 4, keep=keep, only=only)
        edges = [0, *sorted(cuts), 64]
        old = scales.ROWS_AT_ONCE
        scales.ROWS_AT_ONCE = at_once  # runs of rows of the grid's scales split further
        try:
            for first, stop in zip(edges, edges[1:]):
                parts = list(window.levels(first, stop))
                assert len(parts) == len(whole)
                for full, part in zip(whole, parts):
                    np.testing.assert_array_equal(part, full[first:stop])
        finally:
            scales.ROWS_AT_ONCE = old


def test_rows_outside_a_window_or_beside_picked_ones_are_refused():
    dy = np.full(80, 10.0)
    window = scales.ScaleWindow(STRIPS_Z, dy, dy, STRIPS_PARAMS, 4, keep=(slice(8, 72), slice(0, 80)))
    for first, stop in ((-1, 4), (5, 3), (0, 65)):
        with pytest.raises(ValueError, match=f"rows {first}:{stop} are not among the window's 64 wanted rows"):
            next(window.levels(first, stop))
    picked = scales.ScaleWindow(STRIPS_Z, dy, dy, STRIPS_PARAMS, 4, rows=[0, 9])
    with pytest.raises(ValueError, match="yields those rows only"):
        next(picked.levels(0, 5))


def test_the_map_look_on_overviews_stays_within_a_few_grey_levels_of_every_scale_walked():
    """On a real DEM (USGS Jacksboro, 90 m): the default picture against the exact one, in bytes."""
    hm = jacksboro_dem()
    fast = intensity_to_byte(ilmshade.shade(hm, look="map")).astype(int)
    exact = intensity_to_byte(ilmshade.shade(hm, look="map", overview=0)).astype(int)
    difference = np.abs(fast - exact)
    assert difference.mean() < 5.0 and np.percentile(difference, 99) < 25
    assert difference.max() > 0  # the overview is an approximation, not the same numbers


# --- tiles, dask and the command line ---------------------------------------------------------

def _dem(path, n=100):
    z = mountains_and_valleys(n, seed=4).z.astype(np.float32)
    z[30:41, 20:70] = np.nan
    with rasterio.open(path, "w", driver="GTiff", width=n, height=n - 7, count=1, dtype="float32",
                       crs="EPSG:32633", transform=Affine(10, 0, 4e5, 0, -10, 5e6), nodata=np.nan) as dst:
        dst.write(z[:n - 7], 1)
    return path


def _overview_product(contrast="auto", ramp=None):
    product = WindowProduct("shade", IlmParams(levels=(3, 12, 40), rule="angle", sampling="sparse"),
                            contrast=contrast, strength=0.9, scale_weights=(0.5, 0.3, 0.2), ambient=0.2,
                            lit_darkening=2.0, overview=4, ramp=ramp)
    return (product if ramp is None else product.with_height_range(-500.0, 2500.0)).validate()


@pytest.mark.parametrize("strip", [256, 5])
def test_a_colour_ramp_streams_on_overviews_as_in_memory(tmp_path, monkeypatch, strip):
    from ilmshade.color import hypsometric_ramp
    from ilmshade.tiled import stream

    monkeypatch.setattr(stream, "PICTURE_STRIP_ROWS", strip)

    product = _overview_product(ramp=hypsometric_ramp())
    dem = _dem(tmp_path / "dem.tif")
    source = open_raster(dem)
    heights = source.read((0, source.shape[0], 0, source.shape[1]))
    level, ranges = product.level_of(heights, source.dy, source.dx)
    want = product.resolved_on(level, ranges)(heights, source.dy, source.dx, level=level)
    stream_raster(source, tmp_path / "out.tif", product, chunks=32, output_type="float32", threads=2)
    with rasterio.open(tmp_path / "out.tif") as src:
        np.testing.assert_array_equal(np.moveaxis(src.read(), 0, -1), want)


@pytest.mark.parametrize("contrast", ["auto", ((0.0, 0.05), (0.0, 0.03), (0.0, 0.02))])
@pytest.mark.parametrize("chunks, strip", [(16, 256), (32, 256), (48, 256), (48, 7), (32, 1)])
def test_streamed_tiles_equal_the_whole_raster_on_overviews(tmp_path, monkeypatch, contrast, chunks, strip):
    from ilmshade.tiled import stream

    monkeypatch.setattr(stream, "PICTURE_STRIP_ROWS", strip)  # a tile's picture in strips of these many rows
    product = _overview_product(contrast)
    assert product.on_overviews and product.alignment == 8 and product.halo_for(None) % 8 == 0
    dem = _dem(tmp_path / "dem.tif")
    source = open_raster(dem)
    heights = source.read((0, source.shape[0], 0, source.shape[1]))
    level, ranges = product.level_of(heights, source.dy, source.dx)
    want = product.resolved_on(level, ranges)(heights, source.dy, source.dx, level=level)
    summary = stream_raster(source, tmp_path / "out.tif", product, chunks=chunks, output_type="float32",
                            threads=2, overwrite=True)
    assert summary.tile_shape[0] % 8 == 0
    with rasterio.open(tmp_path / "out.tif") as src:
        np.testing.assert_array_equal(src.read(1), want)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dem.tif", "out.tif"]  # nothing kept beside it


def test_a_tiles_histogram_on_overviews_counts_its_strips_as_the_whole(tmp_path, monkeypatch):
    from ilmshade.contrast import darkening_histogram
    from ilmshade.tiled import stream

    monkeypatch.setattr(stream, "PICTURE_STRIP_ROWS", 7)
    product = _overview_product(((0.0, 0.05), (0.0, 0.03), (0.0, 0.02)))
    source = open_raster(_dem(tmp_path / "dem.tif"))
    heights = source.read((0, source.shape[0], 0, source.shape[1]))
    want = darkening_histogram(product(heights, source.dy, source.dx))
    tiles = stream.plan_tiles(source.shape, (32, 32), product.halo_for(source.shape))
    got = sum(stream._run_tile(task).data for task in stream._tasks(source, tiles, product, "histogram"))
    np.testing.assert_array_equal(got, want)


def test_dask_blocks_equal_the_whole_raster_on_overviews(hills):
    import dask.array as da

    z = hills.z.astype(np.float32)
    want = ilmshade.shade(z, cellsize=10.0, look="map", levels=(3, 12, 40), scale_weights=(0.5, 0.3, 0.2), overview=4)
    got = ilmshade.shade(da.from_array(z, chunks=(27, 35)), cellsize=10.0, look="map", levels=(3, 12, 40),
                         scale_weights=(0.5, 0.3, 0.2), overview=4)
    np.testing.assert_array_equal(np.asarray(got), want)


def test_the_command_takes_overview_and_records_it(tmp_path):
    dem = _dem(tmp_path / "dem.tif")
    runner = CliRunner()
    for value in ("0", "12"):
        result = runner.invoke(main, ["shade", str(dem), str(tmp_path / f"s{value}.tif"), "--overview-levels", value])
        assert result.exit_code == 0, result.output
        with rasterio.open(tmp_path / f"s{value}.tif") as src:
            assert src.tags()["ILMSHADE_OVERVIEW"] == value
            got = src.read(1)
        hm = ilmshade.read_heightmap(dem)
        np.testing.assert_array_equal(got, intensity_to_byte(ilmshade.shade(hm, look="map", overview=int(value))))


@pytest.mark.parametrize("bad", ["-1", "abc", "1.5"])
def test_a_bad_overview_is_refused_with_one_line_and_nothing_written(tmp_path, bad):
    dem = _dem(tmp_path / "dem.tif")
    result = CliRunner().invoke(main, ["shade", str(dem), str(tmp_path / "s.tif"), "--overview-levels", bad])
    assert result.exit_code == 2 and "--overview-levels" in result.output
    assert not (tmp_path / "s.tif").exists()


def test_library_calls_keep_compiled_and_twin_forms_in_step(hills):
    """The same picture whichever form the registry chose for the overview kernels."""
    z = hills.z
    with choice.using("twins"):
        twin = ilmshade.shade(z, look="map", levels=(3, 12, 40), scale_weights=(0.5, 0.3, 0.2), overview=4)
    with choice.using("compiled"):
        compiled = ilmshade.shade(z, look="map", levels=(3, 12, 40), scale_weights=(0.5, 0.3, 0.2), overview=4)
    np.testing.assert_array_equal(twin, compiled)


def test_info_says_which_scales_are_on_overviews(tmp_path):
    dem = _dem(tmp_path / "dem.tif")
    result = CliRunner().invoke(main, ["info", str(dem)])
    assert result.exit_code == 0, result.output
    assert "of the map look → L=5,30,100,300 cells" in result.output
    assert "the 3 wide ones on overviews of 2, 8, 16-cell blocks (--overview-levels 12)" in result.output
