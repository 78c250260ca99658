"""The rays' reach never exceeds the grid, and cutting it changes nothing, bit for bit.

A sample farther out than the grid's longer side lies outside the grid from
every cell: it contributes nothing and blocks nothing (SPEC §2). The plan for
a grid drops those samples and keeps every other sample's weight, so the ILM
equals, bit for bit, the one computed with the whole plan (what ilmshade did
before), in the numba kernel and in the numpy reference; the in-memory path,
the streamed tiles' halo and the dask halo all use the cut plan.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner

from ilmshade import intensity_level_map
from ilmshade.cli import main
from ilmshade.ilm import MAX_REACH, RULE_MODES, check_parameters, ray_plan, run_plan
from ilmshade.kernels.reference import rays_reference
from ilmshade.params import IlmParams
from ilmshade.terrain import as_grid
from ilmshade.tiled import WindowProduct

SHAPE = (23, 31)  # longest side 31: samples beyond 30 steps are outside the grid

PARAMETERS = [
    dict(directions=8, levels=37),                        # the paper's rays, a bit beyond the grid
    dict(directions=4, levels=60, weights="linear"),
    dict(directions=8, levels=45, rule="angle"),
    dict(directions=16, levels=50, step=0.7),             # bilinear samples
    dict(directions=8, levels=(5, 20, 80)),               # multi-scale, sparse levels and blockers
    dict(directions=6, levels=120, sampling="sparse", weights="inverse"),
]


@pytest.fixture(scope="module")
def heights():
    rng = np.random.default_rng(7)
    z = (rng.random(SHAPE) * 50 + np.add.outer(np.arange(SHAPE[0]), np.arange(SHAPE[1]))).astype(np.float32)
    z[5:8, 10:14] = np.nan  # nodata along the rays
    return z


def _full_plan(params):
    return ray_plan(params["directions"], params["levels"], params.get("weights", "uniform"),
                    rule=params.get("rule", "height"), step=params.get("step", 1.0),
                    sampling=params.get("sampling", "auto"))


@pytest.mark.parametrize("params", PARAMETERS, ids=lambda p: ",".join(f"{k}={v}" for k, v in p.items()))
def test_cut_plan_gives_the_same_ilm_bit_for_bit(heights, params):
    full = _full_plan(params)
    cut = ray_plan(**params, shape=SHAPE)
    assert full.reach > max(SHAPE) - 1  # the case is one the cut applies to
    assert cut.reach <= max(SHAPE) - 1
    assert cut.samples < full.samples
    # every kept sample weighs exactly what it weighs in the whole plan
    kept = cut.samples
    assert np.array_equal(cut.weights, full.weights[:kept])
    assert np.array_equal(cut.row_off, full.row_off[:, :kept])

    z, dy, dx = as_grid(heights)
    mode = RULE_MODES[full.rule]
    before = run_plan(z, full, dy, dx, mode)  # what the code computed before the cut
    now = intensity_level_map(heights, **params)
    assert np.array_equal(now, before, equal_nan=True)

    reference_full = rays_reference(z, full.row_off, full.col_off, full.weights, dy, dx, mode)
    reference_now = intensity_level_map(heights, **params, backend="numpy")
    assert np.array_equal(reference_now, reference_full, equal_nan=True)
    np.testing.assert_allclose(now, reference_full, atol=2e-5)


def test_plan_inside_the_grid_is_untouched():
    assert ray_plan(8, 5, shape=(50, 60)) is ray_plan(8, 5)  # the remembered plan, shared


def test_reach_is_refused_before_any_array():
    started = time.process_time()  # CPU time: work done, however busy the machine
    for levels in (10**9, "5,1000000000", 10**400):
        with pytest.raises(ValueError, match="at most 1,000,000 cells"):
            check_parameters(8, levels)
    with pytest.raises(ValueError, match="at most 1,000,000 cells"):
        check_parameters(8, MAX_REACH // 2, step=3)
    assert time.process_time() - started < 1.0


def test_large_levels_on_a_small_raster_are_quick(heights):
    grid = np.tile(heights, (3, 2))[:50, :60]
    intensity_level_map(grid, levels=5)  # the kernels loaded (or compiled, on a fresh cache) first
    started = time.process_time()  # CPU time (all threads): work done, however busy the machine
    ilm = intensity_level_map(grid, levels=5000)
    assert ilm.shape == (50, 60)
    assert time.process_time() - started < 5.0  # was 25 s and 1 GB: the raster padded by L
    assert ray_plan(8, 5000, shape=(50, 60)).reach == 59


def test_halo_is_cut_for_tiles_and_dask(heights, tmp_path):
    assert WindowProduct("ilm", IlmParams(levels=5000)).halo_for((50, 60)) == 59
    assert WindowProduct("ilm", IlmParams(levels=5)).halo_for((50, 60)) == 5
    assert WindowProduct("lambert").halo_for((50, 60)) == 1

    import dask.array as da  # the test extra installs it: never skipped
    params = dict(directions=8, levels=37)
    lazy = intensity_level_map(da.from_array(heights, chunks=(7, 5)), **params).compute()
    assert np.array_equal(lazy, intensity_level_map(heights, **params), equal_nan=True)

    path = tmp_path / "dem.tif"
    with rasterio.open(path, "w", driver="GTiff", width=SHAPE[1], height=SHAPE[0], count=1,
                       dtype="float32", crs="EPSG:32617", transform=Affine(30, 0, 5e5, 0, -30, 4e6),
                       nodata=np.nan) as dst:
        dst.write(heights, 1)
    runner = CliRunner()
    for name, extra in (("memory.tif", []), ("streamed.tif", ["--chunks", "16"])):
        result = runner.invoke(main, ["ilm", str(path), str(tmp_path / name), "-L", "37", "-q", *extra])
        assert result.exit_code == 0, result.output + result.stderr
    with rasterio.open(tmp_path / "memory.tif") as a, rasterio.open(tmp_path / "streamed.tif") as b:
        assert np.array_equal(a.read(1), b.read(1), equal_nan=True)
