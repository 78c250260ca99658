"""The ILM beyond the paper (SPEC §6): angle sectors, the horizon rule, multi-scale and sparse levels.

The independent oracle is :func:`ilm_along_rays`: equation (4) point by point
in plain Python, with every sample taken by bilinear interpolation at its
position along the ray, and rule (b) by heights or by elevation angles.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ilmshade import intensity_level_map
from ilmshade.kernels import HORIZON_TOLERANCE
from ilmshade.rays import (
    SPARSE_DENSE,
    blocker_distances,
    direction_steps,
    direction_vectors,
    level_distances,
    ray_plan,
    resolve_levels,
    resolve_weights,
)


def bilinear(z, r, c, ro, co):
    """z at the offset (ro, co) from cell (r, c), in a list-of-lists grid; None outside the grid.

    "Outside" is beyond the outermost cell centres. The interpolation weights
    are the offset's fractions (the same for every cell). Linear
    interpolation along the columns, then along the rows, each as
    ``a + t·(b − a)``: exact where the cells mixed are equal (a weighted sum
    ``(1 − t)·a + t·b`` may be off by an ulp there, which would break the
    ties rule (b) depends on). A cell with weight 0 is not read at all.
    """
    rows, cols = len(z), len(z[0])
    r0, c0 = r + math.floor(ro), c + math.floor(co)
    tr, tc = ro - math.floor(ro), co - math.floor(co)
    if not (0 <= r0 and r0 + (tr > 0) <= rows - 1 and 0 <= c0 and c0 + (tc > 0) <= cols - 1):
        return None

    def along_row(rr):
        a = z[rr][c0]
        return a if tc == 0 else a + tc * (z[rr][c0 + 1] - a)  # NaN spreads: nodata

    top = along_row(r0)
    return top if tr == 0 else top + tr * (along_row(r0 + 1) - top)


def ilm_along_rays(z, directions, weights, dy, dx, *, rule="height", step=1.0):
    """Equation (4) with bilinear samples at i·step along D evenly spaced rays, literally."""
    rows, cols = len(z), len(z[0])
    out = [[0.0] * cols for _ in range(rows)]
    rays = []
    for k in range(directions):
        a = 2 * math.pi * k / directions
        s, c = math.sin(a), math.cos(a)
        m = max(abs(s), abs(c))
        rays.append((s / m, c / m))
    for r in range(rows):
        for c in range(cols):
            z0 = z[r][c]
            if math.isnan(z0):
                out[r][c] = math.nan
                continue
            ip = 0.0
            for vr, vc in rays:
                vr = round(vr) if abs(vr - round(vr)) < 1e-9 else vr
                vc = round(vc) if abs(vc - round(vc)) < 1e-9 else vc
                earlier_heights, earlier_angles = [], []
                for i, w in enumerate(weights, start=1):
                    ro, co = i * step * vr, i * step * vc
                    ro = round(ro) if abs(ro - round(ro)) < 1e-9 else ro
                    co = round(co) if abs(co - round(co)) < 1e-9 else co
                    zi = bilinear(z, r, c, ro, co)
                    if zi is None or math.isnan(zi):
                        continue
                    dist = math.hypot(ro * dy[r], co * dx[r])
                    dh = zi - z0
                    tangent = dh / dist
                    if rule == "height":
                        blocked = any(zi < zj for zj in earlier_heights)
                    else:
                        # Below the horizon, beyond the tolerance that keeps a slope's levels tied.
                        blocked = any(tangent < tj - HORIZON_TOLERANCE * abs(tj) for tj in earlier_angles)
                    if not (z0 > zi or blocked):
                        ip += w * dh / math.sqrt(dh * dh + dist * dist)
                    earlier_heights.append(zi)
                    earlier_angles.append(tangent)
            out[r][c] = 1.0 - ip / directions
    return np.array(out)


@st.composite
def ray_cases(draw):
    rows, cols = draw(st.integers(1, 8)), draw(st.integers(1, 8))
    if draw(st.booleans()):
        elements = st.integers(-3, 3).map(float)
    else:
        elements = st.floats(-100, 100, allow_nan=False)
    z = draw(arrays(np.float64, (rows, cols), elements=elements))
    if draw(st.booleans()):
        z[draw(arrays(np.bool_, (rows, cols), elements=st.booleans()))] = np.nan
    directions = draw(st.integers(1, 24))
    levels = draw(st.integers(1, 6))
    raw = draw(st.lists(st.floats(0.05, 1.0), min_size=levels, max_size=levels))
    weights = np.array(raw) / sum(raw)
    dy = np.array(draw(st.lists(st.floats(0.2, 5.0), min_size=rows, max_size=rows)))
    dx = np.array(draw(st.lists(st.floats(0.2, 5.0), min_size=rows, max_size=rows)))
    step = draw(st.sampled_from([1.0, 0.5, 0.75, 1.5]))
    rule = draw(st.sampled_from(["height", "angle"]))
    return z, directions, weights, dy, dx, step, rule


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@given(case=ray_cases())
def test_sectors_and_rules_equal_the_literal_oracle(backend, case):
    z, directions, weights, dy, dx, step, rule = case
    got = intensity_level_map(z, directions, len(weights), weights, cellsize=(dy, dx), rule=rule,
                              step=step, backend=backend)
    want = ilm_along_rays(z.tolist(), directions, weights, dy, dx, rule=rule, step=step)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-5, equal_nan=True)


@given(case=ray_cases(), skip=st.sampled_from([False, True]))
def test_numba_equals_numpy_reference_float64(case, skip):
    z, directions, weights, dy, dx, step, rule = case
    args = (z, directions, len(weights), weights, (dy, dx))
    fast = intensity_level_map(*args, rule=rule, step=step, skip=skip)
    ref = intensity_level_map(*args, rule=rule, step=step, backend="numpy")
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-6, equal_nan=True)


@st.composite
def band_cases(draw):
    """A ray case laid out as the kernel sees it: cell sizes in runs of equal rows, a band height."""
    z, directions, weights, dy, dx, step, rule = draw(ray_cases())
    rows = z.shape[0]
    # Projected rasters have one cell size, geographic ones one per row; anything between too.
    run = np.cumsum(draw(arrays(np.bool_, rows, elements=st.booleans())))
    dy, dx = dy[run % rows], dx[run % rows]
    mode = draw(st.sampled_from([0, 1, 2, 3]))
    return (z, directions, weights, dy, dx, step, mode, draw(st.integers(1, rows)),
            draw(st.integers(0, rows)), draw(st.booleans()))


@given(case=band_cases())
def test_bands_of_rows_equal_the_numpy_reference(case):
    """The kernel's bands (several rows as one run of cells, NaN padding between them) change nothing.

    Whatever the band height, wherever a block of rows ends and whether or
    not unoccluded cells are skipped.
    """
    from ilmshade.kernels.ilm_numba import ray_rows, square_max
    from ilmshade.kernels.reference import rays_reference

    z, directions, weights, dy, dx, step, mode, band, split, skip = case
    plan = ray_plan(directions, len(weights), weights, rule="angle" if mode == 1 else "height", step=step)
    rows, cols = z.shape
    bound = np.empty((0, 0))
    if skip and mode < 2:
        bound = np.empty_like(z)
        square_max(z, plan.reach, bound)
    got = np.full(z.shape, -7.0, dtype=np.float32)
    for start, stop in [(0, split), (split, rows)]:
        ray_rows(z, plan.reach + 1, plan.row_off, plan.col_off, plan.weights, dy, dx, mode, got,
                 start, stop, band, bound)
    want = rays_reference(z, plan.row_off, plan.col_off, plan.weights, dy, dx, mode)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-4 if mode == 3 else 1e-5, equal_nan=True)


@st.composite
def grid_cases(draw):
    """What the paired kernel takes: grid rays (D = 4 or 8, a whole step), one cell size."""
    rows, cols = draw(st.integers(1, 30)), draw(st.integers(1, 30))
    dtype = draw(st.sampled_from([np.float32, np.float64]))
    z = draw(arrays(dtype, (rows, cols), elements=st.one_of(
        st.integers(-3, 3).map(float), st.floats(-100, 100, allow_nan=False, width=32))))
    if draw(st.booleans()):
        z[draw(arrays(np.bool_, (rows, cols), elements=st.booleans()))] = np.nan
    levels = draw(st.integers(1, 6))
    raw = draw(st.lists(st.floats(0.05, 1.0), min_size=levels, max_size=levels))
    plan = ray_plan(draw(st.sampled_from([4, 8])), levels, list(np.array(raw) / sum(raw)),
                    step=draw(st.sampled_from([1, 2, 3])))
    cell = draw(st.tuples(st.floats(0.2, 5.0), st.floats(0.2, 5.0)))
    return z, plan, cell, draw(st.integers(1, rows)), draw(st.integers(0, rows))


@given(case=grid_cases())
def test_paired_directions_equal_the_ray_kernel_bit_for_bit(case):
    """One square root for A looking at B and B looking back changes no bit of the ILM.

    Whatever the band height and wherever a block of rows ends; and so the
    numpy reference holds it too.
    """
    from ilmshade.kernels.driver import grid_pairs
    from ilmshade.kernels.ilm_numba import paired_rows, ray_rows
    from ilmshade.kernels.reference import rays_reference

    z, plan, (cell_y, cell_x), band, split = case
    rows, cols = z.shape
    step_r, step_c = grid_pairs(plan)
    dy, dx = np.full(rows, cell_y), np.full(rows, cell_x)
    pad = plan.reach + 1
    paired = np.full(z.shape, -7.0, dtype=np.float32)
    single = np.full(z.shape, -7.0, dtype=np.float32)
    for start, stop in [(0, split), (split, rows)]:
        paired_rows(z, pad, step_r, step_c, plan.samples, plan.weights, cell_y, cell_x,
                    plan.directions, paired, start, stop, band)
    ray_rows(z, pad, plan.row_off, plan.col_off, plan.weights, dy, dx, 0, single, 0, rows,
             max(1, band // 2), np.empty((0, 0), dtype=z.dtype))
    np.testing.assert_array_equal(paired, single)
    want = rays_reference(z, plan.row_off, plan.col_off, plan.weights, dy, dx, 0)
    np.testing.assert_allclose(paired, want, rtol=0, atol=1e-5, equal_nan=True)


def test_only_grid_rays_are_paired():
    from ilmshade.kernels.driver import grid_pairs

    assert grid_pairs(ray_plan(4, 5)) is not None
    assert grid_pairs(ray_plan(8, 5, step=2)) is not None
    assert grid_pairs(ray_plan(16, 5)) is None  # bilinear samples
    assert grid_pairs(ray_plan(8, 5, step=0.5)) is None  # half steps
    assert grid_pairs(ray_plan(8, 40, sampling="sparse")) is None  # levels not evenly spaced
    assert grid_pairs(ray_plan(6, 5)) is None  # sectors at 60°: not whole steps
    assert grid_pairs(ray_plan(1, 5)) is None  # no opposite direction


def test_the_ilm_is_the_same_whichever_kernel_runs():
    """Paired or one direction at a time, the public ILM equals the one-direction kernel bit for bit.

    On the paper's rays with one cell size (where the paired kernel may run),
    with per-row cell sizes and with angle sectors (where it cannot).
    """
    from ilmshade.kernels.driver import kernel_call

    z = (300 * np.random.default_rng(4).random((200, 150))).astype(np.float32)
    cases = [(8, 30.0), (4, 30.0), (8, (np.full(200, 30.0), np.linspace(20, 21, 200))), (16, 30.0)]
    for directions, cellsize in cases:
        public = intensity_level_map(z, directions, 10, cellsize=cellsize)
        dy, dx = cellsize if isinstance(cellsize, tuple) else (np.full(200, cellsize),) * 2
        for paired in (False, "auto", True):
            run, single = kernel_call(z, ray_plan(directions, 10), dy, dx, 0, paired=paired)
            run()
            np.testing.assert_array_equal(public, single)
        assert public.min() < 0.9  # rough ground: the comparison is not vacuous


def test_float32_sectors_agree_with_float64_on_a_real_dem():
    """Bilinear samples in float32 round differently; rule (b) may flip on a near-tie, rarely."""
    from ilmshade.datasets import jacksboro_dem

    hm = jacksboro_dem()
    for rule in ("height", "angle"):
        single = intensity_level_map(hm.z.astype(np.float32), 16, 10, cellsize=(hm.dy, hm.dx), rule=rule)
        double = intensity_level_map(hm.z.astype(np.float64), 16, 10, cellsize=(hm.dy, hm.dx), rule=rule)
        close = np.abs(single - double) < 1e-5
        assert close.mean() > 0.999
        assert single.min() < 0.9  # not vacuous


# --- D = 4 and 8 are the paper's grid directions ---------------------------------------------

@pytest.mark.parametrize("directions", [4, 8])
def test_grid_directions_are_the_papers_steps(directions):
    vectors = direction_vectors(directions)
    assert vectors.tolist() == [list(map(float, s)) for s in direction_steps(directions)]
    plan = ray_plan(directions, 7)
    levels = np.arange(1, 8)
    for d, (drow, dcol) in enumerate(direction_steps(directions)):
        assert plan.row_off[d].tolist() == (drow * levels).tolist()
        assert plan.col_off[d].tolist() == (dcol * levels).tolist()
    assert plan.reach == 7 and plan.weights.tolist() == resolve_weights("uniform", 7).tolist()


def test_sixteen_directions_interleave_the_eight():
    vectors = direction_vectors(16)
    assert vectors[::2].tolist() == direction_vectors(8).tolist()
    # Between east and south-east: 22.5° below east, one column per step.
    np.testing.assert_allclose(vectors[1], [math.tan(math.radians(22.5)), 1.0])
    assert np.abs(vectors).max(axis=1).tolist() == [1.0] * 16  # one row or column per step


# --- hand-worked values ----------------------------------------------------------------------

@pytest.mark.parametrize("directions", [3, 5, 12, 16, 32])
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_tilted_plane_has_the_closed_form(directions, backend):
    """On a plane z = g·col bilinear samples are exact: every uphill ray rises at one angle.

    A ray at angle a (cos a > 0 uphill) rises g·cos a per unit of distance, so
    sin θ = g cos a / √(1 + g² cos² a) at every level, and
    ILM = 1 − (1/D) Σ_{cos a > 0} g cos a / √(1 + g² cos² a).
    """
    g, L = 0.7, 4
    cols = np.arange(41, dtype=np.float64)
    z = np.tile(g * cols, (41, 1))
    got = intensity_level_map(z, directions, L, backend=backend)
    total = 0.0
    for k in range(directions):
        cos_a = math.cos(2 * math.pi * k / directions)
        if cos_a > 1e-12:
            total += g * cos_a / math.sqrt(1 + (g * cos_a) ** 2)
    want = 1 - total / directions
    np.testing.assert_allclose(got[L:-L, L:-L], want, atol=1e-6)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_height_rule_and_angle_rule_differ_as_worked_out(backend):
    """A profile east of the test point: level 1 rises 2 (tan 2), level 2 rises 3 over 2 (tan 1.5).

    Height rule: both count (3 ≥ 2). Angle rule: level 2 is below the horizon
    (1.5 < 2) and does not. D = 4, L = 2, w = ½; only the east ray sees higher ground.
    """
    z = np.array([[0.0, 2.0, 3.0]])
    sin1, sin2 = 2 / math.sqrt(5), 3 / math.sqrt(13)
    height = intensity_level_map(z, 4, 2, backend=backend)
    angle = intensity_level_map(z, 4, 2, rule="angle", backend=backend)
    assert height[0, 0] == pytest.approx(1 - (sin1 + sin2) / 2 / 4, abs=1e-7)
    assert angle[0, 0] == pytest.approx(1 - sin1 / 2 / 4, abs=1e-7)
    # Level 2 is higher than level 1 either way, so a lower level 2 is dropped by both rules.
    low = np.array([[0.0, 2.0, 1.0]])
    assert intensity_level_map(low, 4, 2, backend=backend)[0, 0] == pytest.approx(
        intensity_level_map(low, 4, 2, rule="angle", backend=backend)[0, 0])


@given(case=ray_cases())
def test_the_angle_rule_counts_no_more_than_the_height_rule(case):
    """Above the horizon implies higher than every earlier level, never the reverse (z0 ≤ zi)."""
    z, directions, weights, dy, dx, step, _ = case
    args = (z, directions, len(weights), weights, (dy, dx))
    height = intensity_level_map(*args, step=step)
    angle = intensity_level_map(*args, step=step, rule="angle")
    assert np.all((angle >= height - 1e-6) | np.isnan(z))


def test_step_half_samples_between_the_cells():
    z = np.array([[0.0, 4.0, 4.0]])  # east of cell 0: half a cell out the ground is 2 high
    got = intensity_level_map(z, 4, 1, step=0.5)
    assert got[0, 0] == pytest.approx(1 - (2 / math.sqrt(4 + 0.25)) / 4, abs=1e-7)


# --- multi-scale and sparse levels -----------------------------------------------------------

@pytest.mark.parametrize("weights", ["uniform", "linear", "inverse"])
@pytest.mark.parametrize("rule", ["height", "angle"])
def test_multiscale_is_the_mean_of_the_scales(weights, rule):
    from ilmshade.datasets import mountains_and_valleys

    z = mountains_and_valleys(120, seed=4).z.astype(np.float64)
    scales = (2, 5, 13)
    together = intensity_level_map(z, 8, scales, weights, rule=rule, sampling="every")
    apart = np.mean([intensity_level_map(z, 8, s, weights, rule=rule) for s in scales], axis=0)
    np.testing.assert_allclose(together, apart, atol=2e-6)
    assert together.min() < 0.9


def test_levels_accept_ints_sequences_and_strings():
    assert resolve_levels(7) == (7,) and resolve_levels([20, 5]) == (5, 20)
    assert resolve_levels("5,20,80") == (5, 20, 80) == resolve_levels(" 80,20 , 5")
    z = np.random.default_rng(0).random((30, 30))
    np.testing.assert_array_equal(intensity_level_map(z, levels="3,9"),
                                  intensity_level_map(z, levels=(3, 9)))


def test_sparse_levels_grow_geometrically_and_keep_the_weights():
    assert level_distances(SPARSE_DENSE, "sparse").tolist() == list(range(1, SPARSE_DENSE + 1))
    for longest in (17, 40, 80, 320, 5000):
        d = level_distances(longest, "sparse")
        assert d[0] == 1 and d[-1] == longest and np.all(np.diff(d) >= 1)
        assert np.all(d[SPARSE_DENSE:] <= np.ceil(d[SPARSE_DENSE - 1:-1] * 1.2) + 1)
        plan = ray_plan(8, longest, sampling="sparse")
        weighted = plan.weights > 0
        assert plan.weights.sum() == pytest.approx(1.0) and weighted.sum() == d.size
        assert plan.col_off[0][weighted].tolist() == d.tolist()  # east: column offsets = levels
        assert np.all(np.diff(plan.col_off[0]) > 0)  # blockers in order between them
    # O(log L): ten times the reach costs a few dozen more samples, not ten times as many.
    assert ray_plan(8, 320, sampling="sparse").samples < ray_plan(8, 32, sampling="sparse").samples + 50
    assert ray_plan(8, 320, sampling="sparse").samples < 80


def test_blockers_fill_the_gaps_without_weight():
    gaps = np.array([1, 2, 3, 7, 8, 20])
    assert blocker_distances(gaps).tolist() == [4, 6, 12, 16]
    plan = ray_plan(4, 20, sampling="sparse")  # weighted 1..16, 19, 20; a blocker at 17 or 18
    east = plan.col_off[0].tolist()
    assert east[:16] == list(range(1, 17)) and east[-1] == 20 and 19 in east
    blockers = [c for c, w in zip(east, plan.weights) if w == 0]
    assert blockers and all(16 < b < 19 for b in blockers)


def test_sparse_weights_go_to_the_nearest_sample():
    plan = ray_plan(4, 20, sampling="sparse")
    weighted = plan.weights > 0
    assert plan.col_off[0][weighted].tolist() == list(range(1, 17)) + [19, 20]
    w = plan.weights[weighted] * 20
    # Level 17 is nearest 16, 18 and 19 go to 19, 20 to itself.
    assert w.tolist()[-3:] == pytest.approx([2.0, 2.0, 1.0])


def test_blockers_hide_later_levels():
    """A ridge between two sparse samples hides the ground beyond it, as with every level.

    East of the test cell (L = 40): the weighted samples nearest the ridge are
    28 and 34; 30 is read between them for condition (b) only. The ground
    from 34 on is higher than the test cell but lower than the ridge: with
    the blocker it is hidden (nothing counts: ILM 1); without it, sample 34
    would count with the weight of levels 32..37.
    """
    from ilmshade.kernels.driver import RayPlan, run_plan

    z = np.zeros((1, 60))
    z[0, 30] = 50.0
    z[0, 34:] = 10.0
    plan = ray_plan(4, 40, sampling="sparse")
    assert 30 in plan.col_off[0][plan.weights == 0].tolist()
    assert intensity_level_map(z, 4, 40, sampling="sparse")[0, 0] == 1.0
    weighted = plan.weights > 0
    bare = RayPlan(np.ascontiguousarray(plan.row_off[:, weighted]),
                   np.ascontiguousarray(plan.col_off[:, weighted]), plan.weights[weighted])
    one = np.ones(1)
    assert run_plan(z, bare, one, one, 0)[0, 0] < 0.995  # sample 34 counts without the blocker
    every = intensity_level_map(z, 4, 40, sampling="every")[0, 0]
    assert every == pytest.approx(1 - (50 / math.hypot(50, 30)) / 40 / 4, abs=1e-7)  # the ridge only


def test_sparse_sampling_is_close_to_every_level():
    from ilmshade.datasets import mountains_and_valleys

    hm = mountains_and_valleys(300, seed=2)
    every = intensity_level_map(hm, 16, (5, 20, 80), sampling="every")
    sparse = intensity_level_map(hm, 16, (5, 20, 80))
    assert np.abs(every - sparse).mean() < 0.02
    assert np.corrcoef(every.ravel(), sparse.ravel())[0, 1] > 0.99


# --- tiles -----------------------------------------------------------------------------------

@pytest.mark.parametrize("chunks", [(3, 3), (7, 5), (64, 33)], ids=lambda c: f"{c[0]}x{c[1]}")
@pytest.mark.parametrize("kw", [dict(directions=16, levels=4), dict(directions=5, levels=3, step=0.7),
                                dict(directions=8, levels=(2, 6), rule="angle"),
                                dict(directions=12, levels=20, sampling="sparse")],
                         ids=["D16", "D5-step", "multiscale-angle", "sparse"])
def test_tiles_equal_the_whole_raster(chunks, kw):
    import dask
    import dask.array as da

    z = np.random.default_rng(5).random((45, 52)).astype(np.float32) * 30
    z[10:14, 20:40] = np.nan
    want = intensity_level_map(z, **kw)
    with dask.config.set(scheduler="synchronous"):
        got = intensity_level_map(da.from_array(z, chunks=chunks), **kw).compute()
    np.testing.assert_array_equal(got, want)
