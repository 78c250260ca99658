"""``ilmshade svf`` and ``ilmshade openness``: the Python functions cell for cell, RVT's values, one pass for both."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from click.testing import CliRunner
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from conftest import require
from ilmshade import positive_openness, sky_view_factor
from ilmshade.cli import main
from ilmshade.horizon import first_radius, horizon_plan, sky_view_and_openness


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    """The built-in Jacksboro DEM (90 m cells) as a GeoTIFF, and its heights as read back."""
    from ilmshade.datasets import jacksboro_dem
    from ilmshade.io import read_heightmap, write_raster

    path = tmp_path_factory.mktemp("horizon") / "dem.tif"
    write_raster(path, jacksboro_dem(), kind="height")
    return path, read_heightmap(path)


def _ok(argv):
    result = CliRunner().invoke(main, [str(a) for a in argv])
    assert result.exit_code == 0, result.output
    return result.output


def _read(path):
    if str(path).endswith(".npy"):
        return np.load(path)
    with rasterio.open(path) as src:
        assert src.dtypes[0] == "float32"
        return src.read(1)


@pytest.mark.parametrize("streamed", [False, True])
def test_commands_equal_the_python_functions(dem, tmp_path, streamed):
    path, hm = dem
    chunks = ["--chunks", "32"] if streamed else []
    options = ["--directions", "8", "--radius", "6"]
    out = _ok(["svf", path, tmp_path / "svf.tif", *options, *chunks])
    assert "wrote" in out and "sky-view factor of 344×403 cells, D=8, radius 6 cells" in out
    _ok(["openness", path, tmp_path / "opns.tif", *options, *chunks])
    _ok(["svf", path, tmp_path / "svf2.tif", *options, "--openness", tmp_path / "opns2.tif", *chunks])
    _ok(["openness", path, tmp_path / "opns3.tif", *options, "--svf", tmp_path / "svf3.tif", *chunks])
    svf = sky_view_factor(hm, 8, 6)
    opn = positive_openness(hm, 8, 6)
    for name in ("svf.tif", "svf2.tif", "svf3.tif"):
        np.testing.assert_array_equal(_read(tmp_path / name), svf)
    for name in ("opns.tif", "opns2.tif", "opns3.tif"):
        np.testing.assert_array_equal(_read(tmp_path / name), opn)
    assert svf.min() < 0.9 and opn.min() < 85  # valleys: the comparison is not vacuous


def test_options_reach_the_functions(dem, tmp_path):
    path, hm = dem
    _ok(["svf", path, tmp_path / "svf.npy", "--sampling", "rvt", "--noise", "2", "-z", "2",
         "--openness", tmp_path / "opns.npy"])
    np.testing.assert_array_equal(_read(tmp_path / "svf.npy"),
                                  sky_view_factor(hm, sampling="rvt", noise=2, z_factor=2.0))
    np.testing.assert_array_equal(_read(tmp_path / "opns.npy"),
                                  positive_openness(hm, sampling="rvt", noise=2, z_factor=2.0))
    _ok(["openness", path, tmp_path / "opns.png", "--svf", tmp_path / "svf.png", "-q"])
    assert (tmp_path / "opns.png").stat().st_size > 0 and (tmp_path / "svf.png").stat().st_size > 0


@pytest.mark.parametrize("noise", [0, 1, 3])
def test_rvt_sampling_agrees_with_rvt(dem, tmp_path, noise):
    """``--sampling rvt`` against RVT's ``sky_view_factor`` (svf and openness), within 1e-3 off the edge."""
    try:
        import rvt.vis
    except ImportError:
        rvt = None
    require(rvt is not None, "rvt-py is not installed (pip install --no-deps rvt-py)")
    path, hm = dem
    _ok(["svf", path, tmp_path / "svf.tif", "--sampling", "rvt", "--noise", noise, "--cellsize", 90, 90,
         "--openness", tmp_path / "opns.tif"])  # RVT takes one cell size
    theirs = rvt.vis.sky_view_factor(hm.z.astype(np.float32), 90.0, compute_svf=True, compute_opns=True,
                                     svf_n_dir=16, svf_r_max=10, svf_noise=noise)
    inner = (slice(10, -10), slice(10, -10))  # RVT pads the edge by reflection
    assert np.abs(_read(tmp_path / "svf.tif") - theirs["svf"])[inner].max() < 1e-3
    assert np.abs(_read(tmp_path / "opns.tif") - theirs["opns"])[inner].max() < 1e-3


def test_noise_starts_the_rays_further_out():
    assert [first_radius(10, n) for n in range(4)] == [1, 1, 2, 4]
    assert first_radius(5, 1) == 1  # round(0.5) is 0, and at least one cell
    assert horizon_plan(4, 10, noise=3).col_off[0].tolist() == [4.0, 5, 6, 7, 8, 9, 10]
    assert horizon_plan(4, 10, sampling="rvt", noise=2).col_off[0][0] == 2.0
    with pytest.raises(ValueError, match="noise must be 0, 1, 2 or 3"):
        horizon_plan(4, 10, noise=4)
    with pytest.raises(TypeError, match="noise must be an integer"):
        sky_view_factor(np.zeros((4, 4)), noise=1.5)


def test_lazy_arrays_take_noise():
    da = pytest.importorskip("dask.array")
    z = (50 * np.random.default_rng(2).random((60, 50))).astype(np.float32)
    lazy = sky_view_factor(da.from_array(z, chunks=20), 8, 5, noise=2).compute()
    np.testing.assert_array_equal(lazy, sky_view_factor(z, 8, 5, noise=2))


@st.composite
def horizon_cases(draw):
    rows, cols = draw(st.integers(1, 12)), draw(st.integers(1, 12))
    dtype = draw(st.sampled_from([np.float32, np.float64]))
    z = draw(arrays(dtype, (rows, cols), elements=st.floats(-50, 50, allow_nan=False, width=32)))
    if draw(st.booleans()):
        z[draw(arrays(np.bool_, (rows, cols), elements=st.booleans()))] = np.nan
    return (z, draw(st.integers(1, 20)), draw(st.integers(1, 6)), draw(st.sampled_from(["every", "rvt"])),
            draw(st.floats(0.3, 4.0)), draw(st.integers(0, 3)), draw(st.integers(1, rows)),
            draw(st.integers(0, rows)))


@given(case=horizon_cases())
def test_one_walk_gives_both_bit_for_bit(case):
    """Mode 4 is modes 2 and 3 bit for bit, whatever the band or block of rows; the reference holds it."""
    from ilmshade.kernels import Mode
    from ilmshade.kernels.ilm_numba import ray_rows
    from ilmshade.kernels.reference import rays_reference

    z, directions, radius, sampling, cell, noise, band, split = case
    svf, opn = sky_view_and_openness(z, directions, radius, cellsize=cell, sampling=sampling, noise=noise)
    kwargs = dict(cellsize=cell, sampling=sampling, noise=noise)
    np.testing.assert_array_equal(svf, sky_view_factor(z, directions, radius, **kwargs))
    np.testing.assert_array_equal(opn, positive_openness(z, directions, radius, **kwargs))
    plan = horizon_plan(directions, radius, sampling=sampling, noise=noise)
    rows, cols = z.shape
    dy = dx = np.full(rows, cell)
    got = np.full((2 * rows, cols), -7.0, dtype=np.float32)
    for start, stop in [(0, split), (split, rows)]:
        ray_rows(z, plan.reach + 1, plan.row_off, plan.col_off, plan.weights, dy, dx, int(Mode.HORIZONS), got,
                 start, stop, band, np.empty((0, 0), dtype=z.dtype))
    np.testing.assert_array_equal(got[:rows], svf)
    np.testing.assert_array_equal(got[rows:], opn)
    want = rays_reference(z, plan.row_off, plan.col_off, plan.weights, dy, dx, Mode.HORIZONS)
    np.testing.assert_allclose(got[:rows], want[0], rtol=0, atol=1e-5, equal_nan=True)
    np.testing.assert_allclose(got[rows:], want[1], rtol=0, atol=1e-4, equal_nan=True)  # degrees
