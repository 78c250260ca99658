"""Sky-view factor and positive openness: hand-worked values, the numpy reference, and RVT's."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from conftest import require
from ilmshade.horizon import horizon_plan, positive_openness, sky_view_factor


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_pit_walls_at_45_degrees(backend):
    z = np.ones((3, 3))
    z[1, 1] = 0
    assert sky_view_factor(z, 4, 1, backend=backend)[1, 1] == pytest.approx(1 - math.sqrt(0.5), abs=1e-7)
    assert positive_openness(z, 4, 1, backend=backend)[1, 1] == pytest.approx(45.0, abs=1e-5)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_plane_and_summit(backend):
    flat = np.zeros((9, 9))
    np.testing.assert_array_equal(sky_view_factor(flat, 16, 3, backend=backend), 1.0)
    np.testing.assert_allclose(positive_openness(flat, 16, 3, backend=backend), 90.0, atol=1e-5)
    cone = -np.hypot(*np.mgrid[-4:5, -4:5].astype(float))  # a summit falling 1 per cell all round
    assert sky_view_factor(cone, 8, 3, backend=backend)[4, 4] == 1.0
    # Every horizon is the first sample, 45° down along the axes; diagonals fall 1 per cell too.
    assert positive_openness(cone, 4, 3, backend=backend)[4, 4] == pytest.approx(135.0, abs=1e-4)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_valley_with_known_horizons(backend):
    """A V-shaped valley, sides rising 1 per cell, 2 m cells: across it the horizon is atan(1/2).

    Along the valley (north, south) the horizon is flat; across it (east,
    west) the first sample rises 1 over 2 m, and so on at the same angle.
    """
    cols = np.arange(-5, 6, dtype=float)
    z = np.tile(np.abs(cols), (11, 1))
    svf = sky_view_factor(z, 4, 3, cellsize=2.0, backend=backend)[5, 5]
    opn = positive_openness(z, 4, 3, cellsize=2.0, backend=backend)[5, 5]
    gamma = math.atan(0.5)
    assert svf == pytest.approx(1 - 2 * math.sin(gamma) / 4, abs=1e-6)
    assert opn == pytest.approx(90 - math.degrees(2 * gamma) / 4, abs=1e-4)


@st.composite
def horizon_cases(draw):
    rows, cols = draw(st.integers(1, 9)), draw(st.integers(1, 9))
    z = draw(arrays(np.float64, (rows, cols), elements=st.floats(-50, 50, allow_nan=False)))
    if draw(st.booleans()):
        z[draw(arrays(np.bool_, (rows, cols), elements=st.booleans()))] = np.nan
    return (z, draw(st.integers(1, 20)), draw(st.integers(1, 6)),
            draw(st.sampled_from(["every", "rvt"])), draw(st.floats(0.3, 4.0)))


@given(case=horizon_cases())
def test_numba_equals_numpy_reference(case):
    z, directions, radius, sampling, cell = case
    for product in (sky_view_factor, positive_openness):
        fast = product(z, directions, radius, cellsize=cell, sampling=sampling)
        ref = product(z, directions, radius, cellsize=cell, sampling=sampling, backend="numpy")
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-4, equal_nan=True)
    svf = sky_view_factor(z, directions, radius, cellsize=cell, sampling=sampling)
    assert np.all(((svf >= 0) & (svf <= 1)) | np.isnan(z))


def test_rvt_sampling_rounds_radii_in_thirds():
    plan = horizon_plan(8, 3, sampling="rvt")
    # East: radii 1, 1⅓, …, 3 round to columns 1, 1, 2, 2, 2, 3, 3 (2.5 rounds to even: 2).
    assert plan.col_off[0].tolist() == [1.0, 2.0, 3.0] and plan.row_off[0].tolist() == [0.0] * 3
    # South-east: 0.707·r for r = 1 … 3 rounds to 1, 1, 1, 2, 2, 2, 2 … and 0.707·3 = 2.1 → (2, 2).
    assert list(zip(plan.row_off[1], plan.col_off[1])) == [(1.0, 1.0), (2.0, 2.0), (2.0, 2.0)]


def test_agrees_with_rvt_on_the_real_dem():
    """RVT's ``sky_view_factor``, configured the same way, within 1e-3 away from the edge."""
    try:
        import rvt.vis
    except ImportError:
        rvt = None
    require(rvt is not None, "rvt-py is not installed (pip install --no-deps rvt-py)")
    from ilmshade.datasets import jacksboro_dem

    z = jacksboro_dem().z.astype(np.float32)
    resolution = 90.0  # RVT takes one cell size
    for directions, radius in [(8, 10), (16, 10), (32, 6)]:
        theirs = rvt.vis.sky_view_factor(z, resolution, compute_svf=True, compute_opns=True,
                                         svf_n_dir=directions, svf_r_max=radius, svf_noise=0)
        inner = (slice(radius, -radius), slice(radius, -radius))  # RVT pads the edge by reflection
        svf = sky_view_factor(z, directions, radius, cellsize=resolution, sampling="rvt")
        opn = positive_openness(z, directions, radius, cellsize=resolution, sampling="rvt")
        assert np.abs(svf - theirs["svf"])[inner].max() < 1e-3
        assert np.abs(opn - theirs["opns"])[inner].max() < 1e-3  # degrees
        assert svf[inner].min() < 0.95  # the DEM has valleys: the comparison is not vacuous


@pytest.mark.parametrize("kwargs, match", [
    (dict(directions=0), "directions must be at least 1"),
    (dict(radius=0), "radius must be at least 1"),
    (dict(radius=2.5), "radius must be an integer"),
    (dict(sampling="thirds"), "sampling must be one of every, rvt"),
    (dict(backend="cuda"), "backend must be one of"),
])
def test_bad_parameters(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        sky_view_factor(np.zeros((4, 4)), **kwargs)
