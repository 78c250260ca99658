"""The Intensity Level Map against equation (4) evaluated literally, hand-worked cases and properties."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ilmshade import Heightmap, intensity_level_map, resolve_weights
from ilmshade.ilm import direction_steps


def ilm_literal(z, directions, weights, dy, dx):
    """Equation (4) point by point, in plain Python: the independent oracle.

    For every test point, every direction, every level i: the level's cell,
    its distance i·hypot(drow·dy, dcol·dx) with the test point's row's cell
    size, and v(i) by the two conditions of section 4.2 written out as they
    read — (a) the test point is higher, (b) some earlier level of the same
    direction (inside the grid, with data) is higher.
    """
    rows, cols = len(z), len(z[0])
    steps = direction_steps(directions)
    out = [[0.0] * cols for _ in range(rows)]
    for r in range(rows):
        for c in range(cols):
            z0 = z[r][c]
            if math.isnan(z0):
                out[r][c] = math.nan
                continue
            ip = 0.0
            for drow, dcol in steps:
                earlier = []
                i_d = 0.0
                for i, w in enumerate(weights, start=1):
                    rr, cc = r + i * drow, c + i * dcol
                    if not (0 <= rr < rows and 0 <= cc < cols):
                        continue
                    zi = z[rr][cc]
                    if math.isnan(zi):
                        continue
                    dist = i * math.hypot(drow * dy[r], dcol * dx[r])
                    dh = zi - z0
                    sin_theta = dh / math.sqrt(dh * dh + dist * dist)
                    v = 0 if (z0 > zi or any(zi < zj for zj in earlier)) else 1
                    i_d += v * w * sin_theta
                    earlier.append(zi)
                ip += i_d
            out[r][c] = 1.0 - ip / len(steps)
    return np.array(out)


@st.composite
def ilm_cases(draw):
    rows = draw(st.integers(1, 9))
    cols = draw(st.integers(1, 9))
    # Small integers make ties (rule (b)'s "<" against "≤") frequent; floats make the rest.
    if draw(st.booleans()):
        elements = st.integers(-3, 3).map(float)
    else:
        elements = st.floats(-100, 100, allow_nan=False, width=32)
    z = draw(arrays(np.float64, (rows, cols), elements=elements))
    holes = draw(arrays(np.bool_, (rows, cols), elements=st.booleans()))
    if draw(st.booleans()):
        z[holes & draw(arrays(np.bool_, (rows, cols), elements=st.booleans()))] = np.nan
    z = z.astype(draw(st.sampled_from([np.float32, np.float64])))
    directions = draw(st.sampled_from([4, 8]))
    levels = draw(st.integers(1, 12))
    raw = draw(st.lists(st.floats(0.05, 1.0), min_size=levels, max_size=levels))
    weights = np.array(raw) / sum(raw)
    if draw(st.booleans()):
        dy = np.full(rows, draw(st.floats(0.1, 10.0)))
        dx = np.full(rows, draw(st.floats(0.1, 10.0)))
    else:  # per-row cell sizes, as for a geographic raster
        dy = np.array(draw(st.lists(st.floats(0.1, 10.0), min_size=rows, max_size=rows)))
        dx = np.array(draw(st.lists(st.floats(0.1, 10.0), min_size=rows, max_size=rows)))
    return z, directions, weights, dy, dx


@pytest.mark.parametrize("backend, skip", [("numba", False), ("numba", True), ("numpy", "auto")])
@given(case=ilm_cases())
def test_equals_equation_4_evaluated_literally(backend, skip, case):
    z, directions, weights, dy, dx = case
    got = intensity_level_map(z, directions, len(weights), weights, cellsize=(dy, dx),
                              backend=backend, skip=skip)
    want = ilm_literal(z.astype(np.float64).tolist(), directions, weights, dy, dx)
    assert got.dtype == np.float32
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-5, equal_nan=True)


@given(case=ilm_cases())
def test_numba_equals_numpy_reference(case):
    z, directions, weights, dy, dx = case
    args = (z, directions, len(weights), weights, (dy, dx))
    fast = intensity_level_map(*args, backend="numba")
    ref = intensity_level_map(*args, backend="numpy")
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-5, equal_nan=True)


@st.composite
def plateau_terrain(draw):
    """Terrain with flats, plateaus and nodata: many cells that nothing occludes."""
    rows, cols = draw(st.integers(1, 40)), draw(st.integers(1, 70))
    z = draw(arrays(np.float32, (rows, cols), elements=st.sampled_from([0.0, 0.0, 0.0, 1.0, 2.0, 5.0, np.nan])))
    return z, draw(st.sampled_from([4, 8])), draw(st.integers(1, 12))


@given(case=plateau_terrain())
def test_skipping_unoccluded_cells_changes_nothing(case):
    z, d, L = case
    skipped = intensity_level_map(z, d, L, skip=True)
    np.testing.assert_array_equal(skipped, intensity_level_map(z, d, L, skip=False))
    np.testing.assert_array_equal(skipped, intensity_level_map(z, d, L, skip="auto"))


@given(case=plateau_terrain(), radius=st.integers(0, 6))
def test_square_max_is_the_highest_cell_within_the_square(case, radius):
    from ilmshade.kernels.ilm_numba import square_max

    z = case[0]
    got = np.empty_like(z)
    square_max(z, radius, got)
    padded = np.pad(np.where(np.isnan(z), -np.inf, z), radius, constant_values=-np.inf)
    rows, cols = z.shape
    want = np.max([padded[radius + a:radius + a + rows, radius + b:radius + b + cols]
                   for a in range(-radius, radius + 1) for b in range(-radius, radius + 1)], axis=0)
    np.testing.assert_array_equal(got, want)


def test_skipping_is_chosen_where_it_pays_and_changes_nothing():
    from ilmshade.kernels.driver import unoccluded_bound

    z = np.zeros((50, 60), dtype=np.float32)
    z[20:25, 30:34] = 3.0  # a hill on a plain: most of the plain is out of the hill's reach
    rough = np.random.default_rng(0).random((50, 60)).astype(np.float32)
    assert unoccluded_bound(z, 5, "auto").shape == z.shape  # most cells qualify: skip
    assert unoccluded_bound(rough, 5, "auto").size == 0  # too few cells qualify: no skipping
    assert unoccluded_bound(rough, 5, True).shape == rough.shape  # True always skips,
    assert unoccluded_bound(rough, 5, False).size == 0  # False never
    # "auto" never pays for its sample where the kernel's work is tiny; True still skips.
    assert unoccluded_bound(z, 5, "auto", work=1).size == 0
    assert unoccluded_bound(z, 5, True, work=1).shape == z.shape
    # Whatever is chosen, the ILM is the same.
    for heights in (z, rough):
        results = [intensity_level_map(heights, 8, 5, skip=skip) for skip in ("auto", True, False)]
        np.testing.assert_array_equal(results[0], results[2])
        np.testing.assert_array_equal(results[1], results[2])


def test_sampled_share_estimates_the_skippable_share():
    from ilmshade.kernels.ilm_numba import sampled_unoccluded_share, square_max

    rng = np.random.default_rng(1)
    for flat in (0.0, 0.3, 0.9):
        z = rng.random((120, 130)).astype(np.float32)
        z[: int(flat * 120)] = 0.0  # a plain: those rows, bar the border with the hills, qualify
        bound = np.empty_like(z)
        square_max(z, 3, bound)
        share = float(np.mean(z >= bound))
        assert abs(sampled_unoccluded_share(z, 3, 512) - share) < 0.08


def test_numba_equals_reference_on_real_dem():
    from ilmshade.datasets import jacksboro_dem

    hm = jacksboro_dem()
    for d, L in [(8, 5), (4, 10)]:
        fast = intensity_level_map(hm, d, L)
        ref = intensity_level_map(hm, d, L, backend="numpy")
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-5)
        assert fast.min() < 0.9  # the DEM has valleys: the test is not vacuous


def test_progress_blocks_give_the_same_map():
    from ilmshade.datasets import mountains_and_valleys

    hm = mountains_and_valleys((600, 37), seed=3)
    seen = []
    blocked = intensity_level_map(hm, progress=lambda done, total: seen.append((done, total)))
    np.testing.assert_array_equal(blocked, intensity_level_map(hm))
    # Reported as rows finish: more than once on a tall raster, rising, ending with every row.
    assert len(seen) > 1 and all(total == 600 for _, total in seen)
    assert [done for done, _ in seen] == sorted({done for done, _ in seen}) and seen[-1] == (600, 600)


# --- hand-worked cases ---------------------------------------------------------------------

@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_flat_terrain_is_one_everywhere(backend):
    ilm = intensity_level_map(np.full((7, 9), 123.0), backend=backend)
    np.testing.assert_array_equal(ilm, 1.0)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_single_raised_cell_is_one_on_it(backend):
    z = np.zeros((11, 11))
    z[5, 5] = 10.0
    ilm = intensity_level_map(z, backend=backend)
    assert ilm[5, 5] == 1.0
    # Its neighbours see it: darker than 1.
    assert ilm[5, 6] < 1.0 and ilm[4, 4] < 1.0


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_pit_in_a_ring_of_known_height(backend):
    # 5×5, every cell 1 m high except the centre at 0; 1 m cells; D = 8, L = 2, w = 1/2.
    # Axis directions: level 1 rises 1 over 1 (sin = 1/√2), level 2 rises 1 over 2 (1/√5),
    #   and level 2 is not below level 1 (equal), so it counts: I = (1/√2 + 1/√5)/2 = 0.577160.
    # Diagonals: 1 over √2 (1/√3) and 1 over 2√2 (1/3): I = (1/√3 + 1/3)/2 = 0.455342.
    # I_p = (4·0.577160 + 4·0.455342)/8 = 0.516251, ILM = 0.483749.
    z = np.ones((5, 5))
    z[2, 2] = 0.0
    ilm = intensity_level_map(z, directions=8, levels=2, backend=backend)
    assert ilm[2, 2] == pytest.approx(0.483749, abs=1e-6)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_pit_with_the_grid_edge_inside_reach(backend):
    # 3×3 ring of 1 around a 0, L = 2 (w = 1/2): level 2 is outside the grid and adds nothing.
    # I_p = ((4/√2 + 4/√3)/8)/2 = 0.321115, ILM = 0.678885.
    z = np.ones((3, 3))
    z[1, 1] = 0.0
    ilm = intensity_level_map(z, directions=8, levels=2, backend=backend)
    assert ilm[1, 1] == pytest.approx(0.678885, abs=1e-6)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_rule_b_on_a_ridge_profile_like_figure_2(backend):
    # One row, test point at column 0, looking east with L = 5, w = 1/5, dx = 1.
    # Levels: 2 (v=1, sin 2/√5), 3 (v=1, 3/√13), 1 and 2 (v=0: lower than level 2, as the
    # paper's L3 and L4), 4 (v=1, 4/√41). I_E = (0.894427 + 0.832050 + 0.624695)/5 = 0.470234.
    # D = 4; W, N and S leave the grid at once: I_p = 0.470234/4, ILM = 0.882441.
    z = np.array([[0.0, 2.0, 3.0, 1.0, 2.0, 4.0]])
    ilm = intensity_level_map(z, directions=4, levels=5, backend=backend)
    assert ilm[0, 0] == pytest.approx(0.882441, abs=1e-6)
    # Without rule (b) levels 3 and 4 would add (1/√10 + 2/√20)/5 and give 0.850476.
    assert ilm[0, 0] != pytest.approx(0.850476, abs=1e-3)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_nodata_is_skipped_and_the_ray_goes_on(backend):
    # [0, NaN, 5]: level 1 has no data and is no "earlier level"; level 2 (dist 2) counts.
    z = np.array([[0.0, np.nan, 5.0]])
    ilm = intensity_level_map(z, directions=4, levels=2, backend=backend)
    assert np.isnan(ilm[0, 1])
    assert ilm[0, 0] == pytest.approx(1 - 0.5 * (5 / math.sqrt(29)) / 4, abs=1e-6)
    assert ilm[0, 2] == 1.0


@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (7, 1)])
def test_degenerate_shapes_work(shape):
    z = np.arange(np.prod(shape), dtype=float).reshape(shape)
    ilm = intensity_level_map(z)
    assert ilm.shape == shape
    np.testing.assert_allclose(ilm, intensity_level_map(z, backend="numpy"), atol=1e-6)


def test_cell_size_of_the_test_points_row_is_used():
    # Two rows; the lower cell looks north (up) at a rise of 1 over its own dy.
    z = np.array([[1.0], [0.0]])
    ilm = intensity_level_map(z, directions=4, levels=1, cellsize=([5.0, 2.0], [1.0, 1.0]))
    assert ilm[1, 0] == pytest.approx(1 - (1 / math.sqrt(1 + 4)) / 4, abs=1e-6)


def test_heightmap_cellsize_and_z_factor():
    z = np.ones((3, 3))
    z[1, 1] = 0.0
    hm = Heightmap.from_array(z, cellsize=2.0)
    # Doubling the cell size and doubling the heights cancel.
    np.testing.assert_allclose(intensity_level_map(hm, z_factor=2.0), intensity_level_map(z), atol=1e-6)


# --- properties ----------------------------------------------------------------------------

@st.composite
def integer_terrain(draw):
    rows, cols = draw(st.integers(1, 12)), draw(st.integers(1, 12))
    z = draw(arrays(np.float64, (rows, cols), elements=st.integers(0, 50).map(float)))
    weights = draw(st.sampled_from(["uniform", "linear", "inverse"]))
    return z, draw(st.sampled_from([4, 8])), draw(st.integers(1, 8)), weights


@given(case=integer_terrain())
def test_range_is_0_to_1(case):
    z, d, L, w = case
    ilm = intensity_level_map(z, d, L, w)
    assert np.all((ilm >= 0) & (ilm <= 1))
    # The highest cell sees nothing higher.
    assert ilm.flat[np.argmax(z)] == 1.0


@given(case=integer_terrain(), offset=st.integers(-1000, 1000))
def test_adding_a_constant_changes_nothing(case, offset):
    z, d, L, w = case
    np.testing.assert_array_equal(intensity_level_map(z + offset, d, L, w), intensity_level_map(z, d, L, w))


@given(case=integer_terrain(), power=st.integers(-4, 4), dy=st.floats(0.5, 4), dx=st.floats(0.5, 4))
def test_scaling_heights_and_cell_sizes_together_changes_nothing(case, power, dy, dx):
    z, d, L, w = case
    k = 2.0**power  # exact in binary floating point, so comparisons and ties are kept
    a = intensity_level_map(z, d, L, w, cellsize=(dy, dx))
    b = intensity_level_map(z * k, d, L, w, cellsize=(dy * k, dx * k))
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-6)


@given(case=integer_terrain(), dy=st.floats(0.5, 4), dx=st.floats(0.5, 4))
def test_transposing_the_grid_permutes_directions_only(case, dy, dx):
    z, d, L, w = case
    a = intensity_level_map(z, d, L, w, cellsize=(dy, dx))
    b = intensity_level_map(np.ascontiguousarray(z.T), d, L, w, cellsize=(dx, dy))
    np.testing.assert_allclose(b.T, a, rtol=0, atol=1e-6)


# --- validation ----------------------------------------------------------------------------

@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(levels=0), "levels must be at least 1"),
        (dict(levels=2.5), "levels must be an integer"),
        (dict(directions=0), "directions must be at least 1"),
        (dict(directions=2.5), "directions must be an integer"),
        (dict(directions=5000), "directions must be at most 1024"),
        (dict(levels=(5, 5)), "names a scale twice"),
        (dict(levels=()), "at least one scale"),
        (dict(levels="a,b"), "not a whole number"),
        (dict(levels=(5, 20), weights=[0.5, 0.5]), "must be a preset"),
        (dict(rule="slope"), "rule must be one of height, angle"),
        (dict(step=0), "step must be a positive"),
        (dict(step=float("nan")), "step must be a positive"),
        (dict(step="far"), "step must be a number"),
        (dict(sampling="some"), "sampling must be one of"),
        (dict(levels=10, step=2e5), "at most 1,000,000 cells"),
        (dict(directions=0), "directions must be at least 1"),
        (dict(levels=3, weights=[0.5, 0.5]), "weights has 2 value"),
        (dict(levels=2, weights=[1.5, -0.5]), "must all be positive"),
        (dict(levels=2, weights=[0.5, 0.6]), "must sum to 1"),
        (dict(weights="cubic"), "unknown weights 'cubic'"),
        (dict(levels=2, weights="0.5,abc"), "not a list of numbers"),
        (dict(backend="cuda"), "backend must be one of"),
        (dict(skip="sometimes"), "skip must be"),
        (dict(cellsize=0.0), "cell size dy must be a positive number of ground units; got 0"),
        (dict(cellsize=float("nan")), "cell size dy must be a positive number of ground units; got nan"),
        (dict(cellsize=np.float32("inf")), "cell size dy must be a positive number of ground units; got inf"),
        (dict(cellsize=(1.0, -2.0)), "must be a positive number"),
        (dict(z_factor=0), "z_factor must be a positive number"),
    ],
)
def test_bad_parameters_raise_clear_errors(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        intensity_level_map(np.zeros((4, 4)), **kwargs)


def test_bad_arrays_raise_clear_errors():
    with pytest.raises(ValueError, match="2-D"):
        intensity_level_map(np.zeros(5))
    with pytest.raises(TypeError, match="must be numbers"):
        intensity_level_map(np.array([["a", "b"]]))


def test_weight_presets():
    assert resolve_weights("uniform", 4).tolist() == [0.25] * 4
    np.testing.assert_allclose(resolve_weights("linear", 4), np.array([4, 3, 2, 1]) / 10)
    np.testing.assert_allclose(resolve_weights("inverse", 3), np.array([1, 1 / 2, 1 / 3]) / (11 / 6))
    # Within tolerance of 1 is accepted.
    assert resolve_weights([0.5, 0.5 + 5e-7], 2).size == 2
