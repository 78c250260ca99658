"""Lambert (SPEC §3), combination with the ILM (SPEC §4), and shade / shade_color.

Hand-worked values come from the textbook cosine
``cos γ = cos θ · sin(alt) + sin θ · cos(alt) · cos(az − aspect)``, θ the
slope angle and aspect the azimuth the slope faces: a formula independent of
the normal-vector form the kernel uses.
"""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ilmshade.color import ColorRamp, gray_ramp
from ilmshade.datasets import jacksboro_dem, mountains_and_valleys
from ilmshade.kernels.horn import horn_gradient, lambert_kernel, light_vector
from ilmshade.light import Light
from ilmshade.lighting import combine, lambert, shade, shade_color
from ilmshade.terrain import Heightmap


def cosine(slope_deg, aspect_deg, azimuth, altitude):
    """max(0, cos γ) for a plane of the given slope and aspect."""
    t, asp = math.radians(slope_deg), math.radians(aspect_deg)
    az, alt = math.radians(azimuth), math.radians(altitude)
    return max(0.0, math.cos(t) * math.sin(alt) + math.sin(t) * math.cos(alt) * math.cos(az - asp))


def east_plane(rows, cols, rise_per_cell):
    """A plane rising ``rise_per_cell`` per column towards the east (so it faces west)."""
    return np.tile(np.arange(cols, dtype=np.float64) * rise_per_cell, (rows, 1))


# --------------------------------------------------------------------------------------------
# Hand-worked values
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("azimuth, altitude", [(315, 45), (270, 45), (90, 30), (200, 70),
                                               (0, 10), (270, 0), (123.4, 90)])
@pytest.mark.parametrize("slope_deg", [10.0, 30.0, 45.0])
def test_east_tilted_plane_matches_the_analytic_cosine(azimuth, altitude, slope_deg):
    cell = 25.0
    z = east_plane(5, 6, math.tan(math.radians(slope_deg)) * cell)
    got = lambert(z, azimuth, altitude, cellsize=cell)
    assert got.dtype == np.float32
    # Interior columns see the whole plane: facing west (aspect 270).
    expected = cosine(slope_deg, 270.0, azimuth, altitude)
    np.testing.assert_allclose(got[:, 1:-1], expected, atol=2e-7)
    # Edge columns (gdaldem's -compute_edges): the missing column is extrapolated,
    # 2·u − v, which on a plane is the plane itself.
    np.testing.assert_allclose(got[1:-1, [0, -1]], expected, atol=2e-7)
    # The four corners extrapolate their missing row only and take the nearest
    # column, so Horn's difference spans one cell instead of two: half the gradient.
    half = math.degrees(math.atan(math.tan(math.radians(slope_deg)) / 2))
    np.testing.assert_allclose(got[[0, 0, -1, -1], [0, -1, 0, -1]], cosine(half, 270.0, azimuth, altitude),
                               atol=2e-7)


def test_north_facing_plane():
    # Rising towards the south (row index): faces north (aspect 0).
    z = np.tile(np.arange(5, dtype=np.float64)[:, None] * 10.0, (1, 4))
    got = lambert(z, azimuth=0, altitude=30, cellsize=10.0)
    np.testing.assert_allclose(got[1:-1], cosine(45.0, 0.0, 0, 30), atol=2e-7)
    got = lambert(z, azimuth=180, altitude=30, cellsize=10.0)
    np.testing.assert_allclose(got[1:-1], cosine(45.0, 0.0, 180, 30), atol=2e-7)


@pytest.mark.parametrize("azimuth", [0.0, 45.0, 315.0, 1000.0, -30.0])
def test_flat_terrain_under_an_overhead_light_is_one_everywhere(azimuth):
    got = lambert(np.full((4, 5), 123.0), azimuth=azimuth, altitude=90)
    assert np.array_equal(got, np.ones((4, 5), dtype=np.float32))


def test_flat_terrain_gives_sin_altitude():
    got = lambert(np.zeros((3, 3)), azimuth=10, altitude=30)
    np.testing.assert_allclose(got, 0.5, atol=1e-7)


def test_slope_facing_away_steeper_than_the_light_is_black():
    # A 60° slope facing west, lit from the east 20° up: self-shadowed.
    z = east_plane(4, 5, math.tan(math.radians(60.0)))
    assert np.all(lambert(z, azimuth=90, altitude=20)[:, 1:-1] == 0.0)
    # Shallower than the light: lit, at sin(alt − slope).
    z = east_plane(4, 5, math.tan(math.radians(10.0)))
    np.testing.assert_allclose(lambert(z, azimuth=90, altitude=20)[:, 1:-1],
                               math.sin(math.radians(10.0)), atol=2e-7)


def test_horizontal_light_on_flat_ground_is_black():
    assert np.all(lambert(np.zeros((3, 3)), azimuth=0, altitude=0) == 0.0)


def test_per_row_dx_is_honoured():
    # The same rise of 10 per column, but each row has its own dx: the slope
    # is 10/dx[r] in row r (a geographic raster, dx shrinking with latitude).
    rows = 6
    dx = np.array([5.0, 10.0, 20.0, 40.0, 10.0 / math.sqrt(3), 1000.0])
    dy = np.full(rows, 7.0)
    z = east_plane(rows, 5, 10.0)
    got = lambert(z, azimuth=270, altitude=35, cellsize=(dy, dx))
    for r in range(rows):
        slope = math.degrees(math.atan(10.0 / dx[r]))
        np.testing.assert_allclose(got[r, 1:-1], cosine(slope, 270.0, 270, 35), atol=2e-7,
                                   err_msg=f"row {r}")


def test_per_row_dy_is_honoured():
    # Heights rise by 10 per row towards the north; row r uses dy[r].
    rows = 5
    dy = np.array([1.0, 5.0, 10.0, 20.0, 3.0])
    z = np.tile((rows - np.arange(rows, dtype=np.float64))[:, None] * 10.0, (1, 4))
    got = lambert(z, azimuth=180, altitude=50, cellsize=(dy, np.full(rows, 2.0)))
    for r in range(1, rows - 1):
        slope = math.degrees(math.atan(10.0 / dy[r]))
        # Rises to the north: faces south (aspect 180).
        np.testing.assert_allclose(got[r], cosine(slope, 180.0, 180, 50), atol=2e-7)


def test_heightmap_cell_size_is_used_and_can_be_overridden():
    z = east_plane(4, 5, 10.0)
    hm = Heightmap.from_array(z, cellsize=10.0)
    np.testing.assert_array_equal(lambert(hm, 270, 45), lambert(z, 270, 45, cellsize=10.0))
    np.testing.assert_array_equal(lambert(hm, 270, 45, cellsize=5.0),
                                  lambert(z, 270, 45, cellsize=5.0))
    assert not np.array_equal(lambert(hm, 270, 45), lambert(z, 270, 45))


def test_z_factor_scales_the_slope():
    z = east_plane(3, 5, 1.0)
    np.testing.assert_allclose(lambert(z, 270, 45, z_factor=3.0), lambert(3.0 * z, 270, 45))


def test_horn_window_by_hand():
    # One 3×3 window worked through Horn's formula by hand.
    z = np.array([[1.0, 2.0, 4.0],
                  [2.0, 3.0, 7.0],
                  [0.0, 5.0, 6.0]])
    p, q = horn_gradient(z, np.full(3, 2.0), np.full(3, 4.0))
    east = (4 + 2 * 7 + 6) - (1 + 2 * 2 + 0)      # 19
    north = (1 + 2 * 2 + 4) - (0 + 2 * 5 + 6)     # -7
    assert p[1, 1] == pytest.approx(east / (8 * 4.0))
    assert q[1, 1] == pytest.approx(north / (8 * 2.0))
    lx, ly, lz = light_vector(Light(315.0, 45.0))
    pp, qq = east / 32.0, north / 16.0
    expected = (lz - pp * lx - qq * ly) / math.sqrt(1 + pp * pp + qq * qq)
    got = lambert(z, 315, 45, cellsize=(2.0, 4.0))
    assert got[1, 1] == pytest.approx(max(0.0, expected), abs=1e-7)


def test_light_vector_is_a_unit_vector_towards_the_light():
    lx, ly, lz = light_vector(Light(90.0, 0.0))  # from the east, on the horizon
    assert (lx, abs(ly), lz) == pytest.approx((1.0, 0.0, 0.0), abs=1e-15)
    lx, ly, lz = light_vector(Light(180.0, 30.0))  # from the south
    assert (lx, ly, lz) == pytest.approx((0.0, -math.cos(math.radians(30)), 0.5), abs=1e-15)
    assert math.hypot(*light_vector(Light(315.0, 45.0))) == pytest.approx(1.0)


# --------------------------------------------------------------------------------------------
# Nodata and degenerate shapes
# --------------------------------------------------------------------------------------------

def test_nan_cells_stay_nan_and_neighbours_use_the_centre_height():
    rng = np.random.default_rng(1)
    z = rng.normal(size=(6, 7)) * 5
    z[2, 3] = np.nan
    z[0, 0] = np.nan
    got = lambert(z, 315, 45)
    assert np.isnan(got[2, 3]) and np.isnan(got[0, 0])
    assert np.isnan(got).sum() == 2
    # Cell (1, 2) has the NaN at its bottom-right: replace it by (1, 2)'s height.
    window = z[0:3, 1:4].copy()
    window[2, 2] = window[1, 1]
    assert got[1, 2] == pytest.approx(lambert(window, 315, 45)[1, 1], abs=1e-7)
    # Cell (1, 1) has two NaNs in its window (0,0) and (2,3 is outside); (0, 0) → centre.
    window = z[0:3, 0:3].copy()
    window[0, 0] = window[1, 1]
    assert got[1, 1] == pytest.approx(lambert(window, 315, 45)[1, 1], abs=1e-7)


def test_nan_edge_cell_padding_uses_the_centre():
    # Edge cell (0, 1): its missing north row copies row 0, whose (0, 0) is NaN → centre.
    z = np.array([[np.nan, 5.0, 6.0],
                  [1.0, 2.0, 3.0],
                  [4.0, 8.0, 9.0]])
    p, q = horn_gradient(z, np.ones(3), np.ones(3))
    a, b, c = 5.0, 5.0, 6.0           # padded row: NaN → centre (5), 5, 6
    d, f = 5.0, 6.0                   # (0, 0) NaN → centre
    g, h, i = 1.0, 2.0, 3.0
    assert p[0, 1] == pytest.approx(((c + 2 * f + i) - (a + 2 * d + g)) / 8)
    assert q[0, 1] == pytest.approx(((a + 2 * b + c) - (g + 2 * h + i)) / 8)


def test_all_nan_raster_is_all_nan_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = lambert(np.full((3, 4), np.nan))
    assert got.shape == (3, 4) and np.isnan(got).all()


def test_one_by_one_is_flat():
    got = lambert(np.array([[42.0]]), azimuth=0, altitude=30)
    assert got.shape == (1, 1)
    assert got[0, 0] == pytest.approx(0.5, abs=1e-7)
    assert np.isnan(lambert(np.array([[np.nan]])))[0, 0]


def test_one_row_and_one_column():
    row = np.array([[0.0, 1.0, 2.0, 3.0]])
    got = lambert(row, azimuth=270, altitude=45)
    assert got.shape == (1, 4)
    np.testing.assert_allclose(got[0, 1:-1], 1.0, atol=1e-7)  # 45° facing the light
    col = row.T[::-1].copy()  # rising to the north
    got = lambert(col, azimuth=180, altitude=45)
    assert got.shape == (4, 1)
    np.testing.assert_allclose(got[1:-1, 0], 1.0, atol=1e-7)
    # The 1×N row has no north-south gradient at all.
    np.testing.assert_allclose(lambert(row, azimuth=0, altitude=45)[0, 1:-1],
                               cosine(45.0, 270.0, 0, 45), atol=1e-7)


def test_integer_and_float32_inputs():
    z = (east_plane(3, 4, 2.0)).astype(np.int16)
    np.testing.assert_allclose(lambert(z, 270, 45), lambert(z.astype(np.float64), 270, 45))
    assert lambert(z.astype(np.float32)).dtype == np.float32


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("azimuth", [math.nan, math.inf, -math.inf])
def test_azimuth_must_be_finite(azimuth):
    with pytest.raises(ValueError, match="azimuth"):
        lambert(np.zeros((2, 2)), azimuth=azimuth)


@pytest.mark.parametrize("altitude", [-0.001, 90.5, 180, math.nan])
def test_altitude_must_be_in_range(altitude):
    with pytest.raises(ValueError, match=r"altitude.*\[0, 90\]|altitude.*finite"):
        lambert(np.zeros((2, 2)), altitude=altitude)


@pytest.mark.parametrize("bad", ["north", None, True, [1.0]])
def test_angles_must_be_numbers(bad):
    with pytest.raises(TypeError, match="azimuth"):
        lambert(np.zeros((2, 2)), azimuth=bad)
    with pytest.raises(TypeError, match="altitude"):
        lambert(np.zeros((2, 2)), altitude=bad)


def test_bad_shapes_and_cell_sizes():
    with pytest.raises(ValueError, match="2-D"):
        lambert(np.zeros(5))
    with pytest.raises(ValueError, match="cell size"):
        lambert(np.zeros((2, 2)), cellsize=0)
    with pytest.raises(ValueError, match="z_factor"):
        lambert(np.zeros((2, 2)), z_factor=-1)


def test_altitude_range_ends_are_accepted():
    flat = np.zeros((2, 2))
    # A flat grid faces straight up: N·L = sin(altitude).
    np.testing.assert_allclose(lambert(flat, altitude=0), 0.0, atol=1e-7)
    np.testing.assert_allclose(lambert(flat, altitude=90), 1.0, rtol=1e-6)
    tilted = np.add.outer(np.arange(3.0), np.arange(3.0))
    np.testing.assert_array_equal(lambert(tilted, azimuth=-720), lambert(tilted, azimuth=0))


# --------------------------------------------------------------------------------------------
# Properties
# --------------------------------------------------------------------------------------------

# Example counts and deadlines come from the profile in conftest.py.
heights = arrays(np.float64, st.tuples(st.integers(1, 7), st.integers(1, 7)),
                 elements=st.floats(-1000, 1000, allow_nan=False, width=64))
azimuths = st.floats(-720, 720, allow_nan=False)
altitudes = st.floats(0, 90)
sizes = st.floats(0.1, 100.0)


@given(heights, azimuths, altitudes, sizes, sizes)
def test_lambert_is_within_zero_and_one(z, az, alt, dy, dx):
    got = lambert(z, az, alt, cellsize=(dy, dx))
    assert got.dtype == np.float32 and got.shape == z.shape
    assert np.all((got >= 0) & (got <= 1))


@given(heights, azimuths, altitudes, st.floats(-5000, 5000))
def test_adding_a_constant_changes_nothing(z, az, alt, c):
    np.testing.assert_allclose(lambert(z + c, az, alt, cellsize=3.0), lambert(z, az, alt, cellsize=3.0),
                               atol=1e-5)


@given(heights, azimuths, altitudes, sizes, sizes, st.floats(0.01, 100.0))
def test_scaling_heights_and_cells_together_changes_nothing(z, az, alt, dy, dx, k):
    np.testing.assert_allclose(lambert(z * k, az, alt, cellsize=(dy * k, dx * k)),
                               lambert(z, az, alt, cellsize=(dy, dx)), atol=1e-5)


@given(heights, azimuths, altitudes, sizes, sizes, st.integers(1, 3))
def test_rotating_grid_and_light_together(z, az, alt, dy, dx, k):
    # np.rot90 turns the grid anticlockwise: what faced north faces west, so a
    # light from azimuth a becomes a light from a − 90 (per quarter turn), and
    # rows ↔ columns swap the cell sizes.
    expected = np.rot90(lambert(z, az, alt, cellsize=(dy, dx)), k)
    cells = (dy, dx) if k % 2 == 0 else (dx, dy)
    got = lambert(np.rot90(z, k), az - 90.0 * k, alt, cellsize=cells)
    if k % 2 and min(z.shape) >= 2:
        # gdaldem's corners extrapolate the missing row and take the nearest
        # column: a quarter turn swaps the two, so corners are left out.
        corners = (np.array([0, 0, -1, -1]), np.array([0, -1, 0, -1]))
        got, expected = got.copy(), expected.copy()
        got[corners] = expected[corners] = 0.0
    np.testing.assert_allclose(got, expected, atol=1e-5)


@given(heights, azimuths, altitudes)
def test_public_function_equals_the_kernel(z, az, alt):
    np.testing.assert_array_equal(lambert(z, az, alt, cellsize=(2.0, 3.0)),
                                  lambert_kernel(z, np.full(z.shape[0], 2.0),
                                                 np.full(z.shape[0], 3.0), Light(az, alt)))


# --------------------------------------------------------------------------------------------
# combine
# --------------------------------------------------------------------------------------------

@pytest.fixture
def light_and_ilm():
    rng = np.random.default_rng(4)
    light = rng.uniform(0, 1, size=(5, 6)).astype(np.float32)
    ilm = rng.uniform(0, 1, size=(5, 6)).astype(np.float32)
    return light, ilm


def test_strength_zero_gives_lambert(light_and_ilm):
    light, ilm = light_and_ilm
    np.testing.assert_array_equal(combine(light, ilm, strength=0.0), light)


def test_strength_one_gives_lambert_times_ilm(light_and_ilm):
    light, ilm = light_and_ilm
    out = combine(light, ilm)
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out, light * ilm)
    np.testing.assert_array_equal(combine(light, ilm, strength=1), light * ilm)


def test_ilm_of_ones_gives_lambert(light_and_ilm):
    light, _ = light_and_ilm
    for s in (0.0, 0.3, 1.0):
        np.testing.assert_array_equal(combine(light, np.ones_like(light), s), light)


def test_partial_strength_by_hand():
    # 0.8 × (1 − 0.25 × (1 − 0.2)) = 0.8 × 0.8 = 0.64
    assert combine([0.8], [0.2], strength=0.25)[0] == pytest.approx(0.64, abs=1e-7)


def test_combine_propagates_nan():
    out = combine([np.nan, 0.5, 0.5], [0.5, np.nan, 0.5])
    assert np.isnan(out[:2]).all() and out[2] == pytest.approx(0.25)


@pytest.mark.parametrize("strength", [-0.01, -1, math.nan, math.inf])
def test_strength_is_validated(strength):
    with pytest.raises(ValueError, match="strength"):
        combine([0.5], [0.5], strength=strength)


def test_a_strength_above_one_darkens_more_and_stops_at_black():
    # 1 − s·(1 − ILM): s = 2 doubles the darkening, which stops at 0 (black), never below.
    out = combine([0.8, 0.8, 0.8], [1.0, 0.75, 0.25], strength=2.0)
    assert out.tolist() == [pytest.approx(0.8), pytest.approx(0.4), 0.0]


def test_combine_shapes_must_match():
    with pytest.raises(ValueError, match="ilm"):
        combine(np.ones((2, 3)), np.ones((3, 2)))


# --------------------------------------------------------------------------------------------
# shade
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def terrain():
    return mountains_and_valleys(48, seed=2)


def test_shade_with_a_given_ilm(terrain, light_and_ilm):
    rng = np.random.default_rng(0)
    ilm = rng.uniform(0, 1, size=terrain.shape).astype(np.float32)
    got = shade(terrain, 200, 30, ilm=ilm, strength=0.7)
    np.testing.assert_array_equal(got, combine(lambert(terrain, 200, 30), ilm, 0.7))
    np.testing.assert_array_equal(shade(terrain, ilm=np.ones(terrain.shape)), lambert(terrain))


def test_shade_computes_the_ilm(terrain):
    from ilmshade.ilm import intensity_level_map

    got = shade(terrain, 315, 45, directions=4, levels=3, weights="linear")
    ilm = intensity_level_map(terrain, directions=4, levels=3, weights="linear")
    np.testing.assert_array_equal(got, combine(lambert(terrain, 315, 45), ilm))
    assert got.dtype == np.float32 and np.all((got >= 0) & (got <= 1))
    # Somewhere the ILM really darkens.
    assert np.any(got < lambert(terrain) - 0.05)


def test_shade_passes_cellsize_and_z_factor_to_both_parts(terrain):
    from ilmshade.ilm import intensity_level_map

    got = shade(terrain.z, 90, 30, cellsize=(20.0, 40.0), z_factor=2.0, backend="numpy")
    ilm = intensity_level_map(terrain.z, cellsize=(20.0, 40.0), z_factor=2.0, backend="numpy")
    light = lambert(terrain.z, 90, 30, cellsize=(20.0, 40.0), z_factor=2.0)
    np.testing.assert_array_equal(got, combine(light, ilm))


def test_shade_per_row_cell_sizes_of_a_geographic_dem():
    from ilmshade.ilm import intensity_level_map

    hm = jacksboro_dem()
    got = shade(hm)
    np.testing.assert_array_equal(got, combine(lambert(hm), intensity_level_map(hm)))


def test_shade_strength_zero_is_lambert(terrain):
    np.testing.assert_array_equal(shade(terrain, strength=0), lambert(terrain))


def test_shade_validates(terrain):
    with pytest.raises(ValueError, match="ilm"):
        shade(terrain, ilm=np.ones((3, 3)))
    with pytest.raises(ValueError, match="strength"):
        shade(terrain, strength=-1)
    with pytest.raises(ValueError, match="altitude"):
        shade(terrain, altitude=-5)
    with pytest.raises(ValueError, match="directions"):
        shade(terrain, directions=0, strength=0)
    with pytest.raises(ValueError, match="backend"):
        shade(terrain, backend="fortran")


def test_shade_nan_cells():
    z = mountains_and_valleys(20, seed=1).z.copy()
    z[5, 5] = np.nan
    got = shade(z)
    assert np.isnan(got[5, 5]) and np.isnan(got).sum() == 1


# --------------------------------------------------------------------------------------------
# shade_color
# --------------------------------------------------------------------------------------------

def test_shade_color_gray_is_shade_in_three_channels(terrain):
    ilm = np.full(terrain.shape, 0.75, dtype=np.float32)
    rgb = shade_color(terrain, "gray", ilm=ilm)
    assert rgb.shape == terrain.shape + (3,) and rgb.dtype == np.float32
    for ch in range(3):
        np.testing.assert_allclose(rgb[..., ch], shade(terrain, ilm=ilm), atol=1e-7)
    np.testing.assert_array_equal(shade_color(terrain, gray_ramp(), ilm=ilm), rgb)


def test_shade_color_colours_by_true_height(terrain):
    ramp = ColorRamp([(0, (255, 0, 0)), (1000, (0, 0, 255))])
    ilm = np.ones(terrain.shape)
    for zf in (1.0, 3.0):
        rgb = shade_color(terrain, ramp, z_factor=zf, ilm=ilm)
        intensity = shade(terrain, z_factor=zf, ilm=ilm)
        colours = ramp(terrain.z)[..., :3]
        np.testing.assert_allclose(rgb, colours * intensity[..., None], atol=1e-6)
    # z_factor changes the light but never the colour: the hue ratio stays.
    a = shade_color(terrain, ramp, z_factor=1.0, ilm=ilm)
    b = shade_color(terrain, ramp, z_factor=3.0, ilm=ilm)
    lit = (a.sum(-1) > 0.05) & (b.sum(-1) > 0.05)
    a, b = a[lit], b[lit]
    np.testing.assert_allclose(a[:, 0] / a.sum(-1), b[:, 0] / b.sum(-1), atol=1e-4)


def test_shade_color_hypsometric_and_nan():
    z = mountains_and_valleys(24, seed=3).z.copy()
    z[3, 4] = np.nan
    rgb = shade_color(z, "hypsometric", levels=2)
    assert np.isnan(rgb[3, 4]).all()
    assert np.isnan(rgb).sum() == 3
    valid = ~np.isnan(rgb)
    assert np.all((rgb[valid] >= 0) & (rgb[valid] <= 1))


def test_shade_color_rejects_unknown_colour(terrain):
    from ilmshade.errors import IlmshadeError

    with pytest.raises(IlmshadeError, match="gray"):
        shade_color(terrain, "no-such-ramp-or-file")


# --- the numba kernel against the numpy reference ------------------------------------------

@st.composite
def _lambert_cases(draw):
    rows, cols = draw(st.integers(1, 12)), draw(st.integers(1, 12))
    z = draw(arrays(np.float64, (rows, cols), elements=st.floats(-50, 50, allow_nan=False)))
    if draw(st.booleans()):
        z[draw(arrays(np.bool_, (rows, cols), elements=st.booleans()))] = np.nan
    z = z.astype(draw(st.sampled_from([np.float32, np.float64])))
    dy = np.array(draw(st.lists(st.floats(0.1, 10), min_size=rows, max_size=rows)))
    dx = np.array(draw(st.lists(st.floats(0.1, 10), min_size=rows, max_size=rows)))
    return z, dy, dx, draw(st.floats(0, 360)), draw(st.floats(0, 90))


@given(case=_lambert_cases())
def test_numba_kernel_equals_numpy_reference(case):
    from ilmshade.kernels.horn import lambert_kernel, lambert_reference

    z, dy, dx, az, alt = case
    fast = lambert_kernel(z, dy, dx, Light(az, alt))
    ref = lambert_reference(z, dy, dx, Light(az, alt))
    np.testing.assert_array_equal(np.isnan(fast), np.isnan(z))
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-6, equal_nan=True)


@given(values=arrays(np.float32, st.integers(1, 300_000),
                       elements=st.floats(-0.5, 1.5, width=32) | st.just(float("nan"))))
def test_byte_kernel_equals_numpy_rounding(values):
    from ilmshade.encoding import intensity_to_byte
    from ilmshade.kernels.bytes_numba import intensity_bytes

    want = np.rint(1.0 + 254.0 * np.clip(values.astype(np.float64), 0.0, 1.0))
    want[np.isnan(values)] = 0
    got = np.empty(values.shape, dtype=np.uint8)
    intensity_bytes(values, got)
    np.testing.assert_array_equal(got, want.astype(np.uint8))
    np.testing.assert_array_equal(intensity_to_byte(values), want.astype(np.uint8))


@given(case=_lambert_cases())
def test_lambert_bytes_equal_encoded_lambert(case):
    from ilmshade.encoding import intensity_to_byte
    from ilmshade.lighting import lambert, lambert_bytes

    z, dy, dx, az, alt = case
    got = lambert_bytes(z, az, alt, cellsize=(dy, dx))
    assert got.dtype == np.uint8
    np.testing.assert_array_equal(got, intensity_to_byte(lambert(z, az, alt, cellsize=(dy, dx))))


# --- gdaldem's light modes, gradient algorithms and edge rule -----------------------------

MODES = ("single", "multidirectional", "combined", "igor")
ALGORITHMS = ("horn", "zevenbergen-thorne")


@st.composite
def _mode_cases(draw):
    z, dy, dx, az, alt = draw(_lambert_cases())
    return (z, dy, dx, az, alt, draw(st.sampled_from(MODES)), draw(st.sampled_from(ALGORITHMS)),
            draw(st.sampled_from(["compute", "nodata"])))


@given(case=_mode_cases())
def test_numba_kernels_equal_the_numpy_reference_in_every_mode(case):
    from ilmshade.kernels.horn import incomplete_windows, lambert_kernel, lambert_reference

    z, dy, dx, az, alt, mode, algorithm, edges = case
    light = Light(az, alt, mode=mode, algorithm=algorithm, edges=edges)
    fast = lambert_kernel(z, dy, dx, light)
    ref = lambert_reference(z, dy, dx, light)
    blank = np.isnan(z) | (incomplete_windows(z) if edges == "nodata" else False)
    np.testing.assert_array_equal(np.isnan(fast), blank)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-6, equal_nan=True)
    # The byte pass encodes each float64 intensity, intensity_to_byte its float32
    # copy: they may round a value at a level's boundary apart, by one level.
    from ilmshade.encoding import intensity_to_byte

    as_bytes = lambert_kernel(z, dy, dx, light, np.uint8)
    np.testing.assert_array_equal(as_bytes == 0, blank)
    assert np.abs(as_bytes.astype(int) - intensity_to_byte(fast)).max(initial=0) <= 1


def test_default_kernel_equals_the_general_one_in_single_mode():
    # lambert_rows (the vectorised default) and shade_rows (every mode) agree on Horn's single light.
    from ilmshade.kernels import horn_numba
    from ilmshade.kernels.horn import MODE_CODES, igor_reference_angle, lambert_kernel, light_vector

    z = mountains_and_valleys(40, seed=2).z.copy()
    z[10:13, 5:9] = np.nan
    dy, dx = np.full(40, 30.0), np.full(40, 25.0)
    lx, ly, lz = light_vector(Light(123.0, 33.0))
    general = np.empty(z.shape, dtype=np.float32)
    horn_numba.shade_rows(z, dy, dx, MODE_CODES["single"], 0, lx, ly, lz, math.cos(math.radians(33.0)),
                          igor_reference_angle(Light(123.0, 33.0)), general, False)
    np.testing.assert_allclose(lambert_kernel(z, dy, dx, Light(123.0, 33.0)), general, atol=1e-7, equal_nan=True)


def test_edge_cells_extrapolate_as_gdaldem_compute_edges():
    # One 3×4 grid worked through gdaldem's rule by hand (GDALGeneric3x3Processing, INTERPOL).
    z = np.array([[1.0, 2.0, 4.0, 7.0],
                  [2.0, 3.0, 7.0, 8.0],
                  [0.0, 5.0, 6.0, 9.0]])
    p, q = _gradient(z)
    # Top row, column 1: the missing row is 2·row0 − row1 at columns 0..2.
    a, b, c = 2 * 1 - 2, 2 * 2 - 3, 2 * 4 - 7
    d, f, g, h, i = 1.0, 4.0, 2.0, 3.0, 7.0
    assert p[0, 1] == pytest.approx(((c + 2 * f + i) - (a + 2 * d + g)) / 8)
    assert q[0, 1] == pytest.approx(((a + 2 * b + c) - (g + 2 * h + i)) / 8)
    # Middle row, column 0: the missing column is 2·col0 − col1 on rows 0..2.
    a, d, g = 2 * 1 - 2, 2 * 2 - 3, 2 * 0 - 5
    b, c, f, h, i = 1.0, 2.0, 3.0, 0.0, 5.0
    assert p[1, 0] == pytest.approx(((c + 2 * f + i) - (a + 2 * d + g)) / 8)
    assert q[1, 0] == pytest.approx(((a + 2 * b + c) - (g + 2 * h + i)) / 8)
    # Top-left corner: the missing row extrapolated, the missing column the nearest.
    a, b, c = 2 * 1 - 2, 2 * 1 - 2, 2 * 2 - 3
    d, f, g, h, i = 1.0, 2.0, 2.0, 2.0, 3.0
    assert p[0, 0] == pytest.approx(((c + 2 * f + i) - (a + 2 * d + g)) / 8)
    assert q[0, 0] == pytest.approx(((a + 2 * b + c) - (g + 2 * h + i)) / 8)
    # Bottom-right corner: the missing row 2·row2 − row1, the column the nearest.
    g, h, i = 2 * 6 - 7, 2 * 9 - 8, 2 * 9 - 8
    a, b, c, d, f = 7.0, 8.0, 8.0, 6.0, 9.0
    assert p[2, 3] == pytest.approx(((c + 2 * f + i) - (a + 2 * d + g)) / 8)
    assert q[2, 3] == pytest.approx(((a + 2 * b + c) - (g + 2 * h + i)) / 8)


def _gradient(z, algorithm="horn"):
    from ilmshade.kernels.horn import gradient

    return gradient(z, np.ones(z.shape[0]), np.ones(z.shape[0]), algorithm)


def test_an_extrapolation_from_nodata_takes_the_centre():
    # Edge cell (0, 1): its missing north row is 2·row0 − row1; at column 2 the
    # inner cell (1, 2) is NaN, so that extrapolation is NaN and takes the centre (5),
    # as does (1, 2) itself; (0, 0) NaN → centre, and so its extrapolation.
    z = np.array([[np.nan, 5.0, 6.0],
                  [1.0, 2.0, np.nan],
                  [4.0, 8.0, 9.0]])
    p, q = _gradient(z)
    a, b, c = 5.0, 2 * 5 - 2, 5.0
    d, f = 5.0, 6.0
    g, h, i = 1.0, 2.0, 5.0
    assert p[0, 1] == pytest.approx(((c + 2 * f + i) - (a + 2 * d + g)) / 8)
    assert q[0, 1] == pytest.approx(((a + 2 * b + c) - (g + 2 * h + i)) / 8)
    got = lambert(z, 315, 45)
    assert np.isnan(got).sum() == 2
    assert got[0, 1] == pytest.approx(lambert_from_pq(p[0, 1], q[0, 1], 315, 45), abs=1e-7)


def lambert_from_pq(p, q, azimuth, altitude):
    lx, ly, lz = light_vector(Light(azimuth, altitude))
    return max(0.0, (lz - p * lx - q * ly) / math.sqrt(1 + p * p + q * q))


def test_edges_nodata_blanks_the_ring_and_the_neighbours_of_nodata():
    z = mountains_and_valleys(20, seed=4).z.copy()
    z[8, 9] = np.nan
    full = lambert(z)
    blank = lambert(z, edges="nodata")
    expected = np.zeros(z.shape, dtype=bool)
    expected[[0, -1], :] = expected[:, [0, -1]] = True
    expected[7:10, 8:11] = True
    np.testing.assert_array_equal(np.isnan(blank), expected)
    np.testing.assert_array_equal(blank[~expected], full[~expected])
    from ilmshade.lighting import lambert_bytes

    np.testing.assert_array_equal(lambert_bytes(z, edges="nodata") == 0, expected)
    assert np.isnan(lambert(np.ones((2, 5)), edges="nodata")).all()  # every cell is an edge


def test_zevenbergen_thorne_takes_the_four_neighbours():
    z = np.array([[1.0, 2.0, 4.0],
                  [2.0, 3.0, 7.0],
                  [0.0, 5.0, 6.0]])
    p, q = _gradient(z, "zevenbergen-thorne")
    assert (p[1, 1], q[1, 1]) == pytest.approx(((7 - 2) / 2, (2 - 5) / 2))
    assert lambert(z, 315, 45, algorithm="zevenbergen-thorne")[1, 1] == pytest.approx(
        lambert_from_pq(2.5, -1.5, 315, 45), abs=1e-7)
    # On a plane both algorithms find the plane's own gradient (edges extrapolated).
    plane = east_plane(5, 6, 0.7) + np.arange(5.0)[:, None] * 0.3
    for mode in MODES:
        np.testing.assert_allclose(lambert(plane, mode=mode, algorithm="zevenbergen-thorne")[1:-1, 1:-1],
                                   lambert(plane, mode=mode)[1:-1, 1:-1], atol=1e-6)


@pytest.mark.parametrize("altitude", [10.0, 30.0, 45.0, 90.0])
def test_flat_ground_in_every_mode(altitude):
    flat = np.full((4, 5), 7.0)
    sin_alt = math.sin(math.radians(altitude))
    for mode, expected in [("single", sin_alt), ("multidirectional", sin_alt), ("combined", 1.0),
                           ("igor", 1.0)]:
        np.testing.assert_allclose(lambert(flat, 100.0, altitude, mode=mode), expected, atol=1e-7)


@pytest.mark.parametrize("slope_deg", [10.0, 30.0, 60.0])
def test_multidirectional_by_hand(slope_deg):
    # A plane facing west (p = tan θ, q = 0): the 270° light has all the weight
    # p², the 225° and 315° lights p²/2 each, 360° none (gdaldem's weights).
    t = math.tan(math.radians(slope_deg))
    z = east_plane(4, 5, t)
    alt = 35.0
    west = cosine(slope_deg, 270, 270, alt)
    diagonal = cosine(slope_deg, 270, 225, alt)
    expected = (t * t * west + 0.5 * t * t * 2 * diagonal) / (2 * t * t)
    np.testing.assert_allclose(lambert(z, altitude=alt, mode="multidirectional")[1:-1, 1:-1], expected,
                               atol=2e-7)
    # The azimuth is not used.
    np.testing.assert_array_equal(lambert(z, 10.0, alt, mode="multidirectional"),
                                  lambert(z, 200.0, alt, mode="multidirectional"))


def test_combined_by_hand():
    t = math.tan(math.radians(30.0))
    z = east_plane(4, 5, t)
    cos_gamma = cosine(30.0, 270, 315, 45)
    expected = max(0.0, 1 - math.acos(cos_gamma) * math.radians(30.0) * 4 / math.pi ** 2)
    np.testing.assert_allclose(lambert(z, 315, 45, mode="combined")[1:-1, 1:-1], expected, atol=2e-7)


@pytest.mark.parametrize("azimuth, facing, expected_share", [(270, 270, 0.0), (90, 270, 1.0), (0, 270, 0.5)])
def test_igor_by_hand(azimuth, facing, expected_share):
    # S = 1 − slope/90° · (1 − Δ/π), Δ between the aspect and 3π/2 − azimuth:
    # a 30° slope facing the light keeps all its light, one facing away a third of it darker.
    z = east_plane(4, 5, math.tan(math.radians(30.0)))  # faces west
    shadowness = 1 - 30.0 / 90.0 * expected_share
    got = lambert(z, azimuth, 45, mode="igor")[1:-1, 1:-1]
    np.testing.assert_allclose(got, (255 * shadowness - 1) / 254, atol=2e-7)
    # The altitude is not used.
    np.testing.assert_array_equal(lambert(z, azimuth, 10, mode="igor"), lambert(z, azimuth, 80, mode="igor"))


@pytest.mark.parametrize("name, value, message", [
    ("mode", "Igor", "mode must be one of 'single', 'multidirectional', 'combined', 'igor'; got 'Igor'"),
    ("mode", None, "mode must be one of"),
    ("algorithm", "ZevenbergenThorne", "algorithm must be one of 'horn', 'zevenbergen-thorne'"),
    ("edges", "nearest", "edges must be one of 'compute', 'nodata'; got 'nearest'"),
])
def test_mode_algorithm_and_edges_are_validated(name, value, message):
    from ilmshade.lighting import lambert_bytes

    z = np.zeros((3, 3))
    for function in (lambert, lambert_bytes, shade, shade_color):
        with pytest.raises(ValueError, match=re.escape(message)):
            function(z, **{name: value})


def test_shade_passes_the_light_mode_on(terrain):
    ilm = np.full(terrain.shape, 0.5, dtype=np.float32)
    for mode in MODES:
        for algorithm in ALGORITHMS:
            options = dict(mode=mode, algorithm=algorithm)
            light = lambert(terrain, **options)
            np.testing.assert_allclose(shade(terrain, ilm=ilm, **options), light * 0.5, atol=1e-7)
            np.testing.assert_allclose(shade_color(terrain, ilm=ilm, **options)[..., 1], light * 0.5,
                                       atol=1e-6)
    got = shade(terrain, levels=2, edges="nodata", mode="igor")
    assert np.isnan(got[0]).all() and not np.isnan(got[1:-1, 1:-1]).any()
