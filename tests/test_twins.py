"""The numpy twins equal the compiled kernels bit for bit, and the registry's choice follows its rule.

Small jobs run the twins (nothing to load or compile); large ones, a process that keeps calling,
or any job once the compiled kernels are loaded, run the kernels. A result must not depend on
which ran, so every comparison here is exact: ``np.array_equal``, NaN where NaN.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ilmshade.encoding import intensity_to_byte
from ilmshade.ilm import ray_plan
from ilmshade.kernels import Mode, choice, horn_numba, twins
from ilmshade.kernels.bytes_numba import intensity_bytes
from ilmshade.kernels.driver import kernel_call
from ilmshade.kernels.horn import lambert_kernel, lambert_reference, light_vector
from ilmshade.light import Light
from ilmshade.params import IlmParams


@st.composite
def terrains(draw, most=40):
    """Rough, terraced or flat heights, float32 or float64, with or without nodata, one cell size per row."""
    rows = draw(st.integers(1, most))
    cols = draw(st.integers(1, most))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(["rough", "terraced", "flat", "walk"]))
    z = {"rough": lambda: rng.normal(0, 5, (rows, cols)),
         "terraced": lambda: np.round(rng.normal(0, 2, (rows, cols))),
         "flat": lambda: np.full((rows, cols), 3.0),
         "walk": lambda: np.cumsum(np.cumsum(rng.normal(size=(rows, cols)), 0), 1)}[kind]()
    if draw(st.booleans()):
        z[rng.random((rows, cols)) < draw(st.floats(0.01, 0.5))] = np.nan
    dtype = draw(st.sampled_from([np.float32, np.float64]))
    size = draw(st.floats(0.25, 30.0))
    dy = np.full(rows, size)
    # Geographic rasters: the east-west size shrinks towards the pole, row by row.
    dx = dy * (np.linspace(1.0, draw(st.floats(0.5, 1.0)), rows) if draw(st.booleans()) else 1.0)
    return np.ascontiguousarray(z.astype(dtype)), dy, dx


@st.composite
def plans(draw):
    directions = draw(st.sampled_from([1, 3, 4, 8, 12, 16]))
    levels = draw(st.one_of(st.integers(1, 12), st.just((2, 6))))
    return ray_plan(directions, levels, draw(st.sampled_from(["uniform", "inverse", "linear"])),
                    rule=draw(st.sampled_from(["height", "angle"])), step=draw(st.sampled_from([1.0, 1.5, 2.0])),
                    sampling=draw(st.sampled_from(["auto", "every", "sparse"])))


def compiled_rays(z, plan, dy, dx, skip):
    mode = Mode.HEIGHT if plan.rule == "height" else Mode.ANGLE
    run, out = kernel_call(z, plan, dy, dx, mode, skip=skip)
    run()
    return out


@given(terrains(), plans(), st.sampled_from([False, "auto", True]))
def test_the_ray_twin_equals_the_compiled_kernel(terrain, plan, skip):
    z, dy, dx = terrain
    mode = Mode.HEIGHT if plan.rule == "height" else Mode.ANGLE
    twin = twins.rays(z, plan.row_off, plan.col_off, plan.weights, dy, dx, mode)
    assert twin.dtype == np.float32
    assert np.array_equal(twin, compiled_rays(z, plan, dy, dx, skip), equal_nan=True)


def test_the_ray_twin_is_the_paired_kernel_too():
    """Grid rays on one cell size take the paired kernel; the twin equals it as well."""
    rng = np.random.default_rng(4)
    z = np.cumsum(rng.normal(size=(90, 70)), 0).astype(np.float32)
    one = np.ones(90)
    plan = ray_plan(8, 10)
    run, out = kernel_call(z, plan, one, one, Mode.HEIGHT, paired=True)
    run()
    assert np.array_equal(out, twins.rays(z, plan.row_off, plan.col_off, plan.weights, one, one, Mode.HEIGHT),
                          equal_nan=True)


def test_the_ray_twin_against_hand_worked_values():
    """A pit one unit deep, one level along the four axes: ILM = 1 − 1/√2 there, 1 on the rim's corners."""
    z = np.array([[1.0, 1, 1], [1, 0, 1], [1, 1, 1]], dtype=np.float32)
    axes = np.array([[0.0], [1.0], [0.0], [-1.0]]), np.array([[1.0], [0.0], [-1.0], [0.0]])
    ilm = twins.rays(z, *axes, [1.0], np.ones(3), np.ones(3), Mode.HEIGHT)
    assert ilm[1, 1] == np.float32(1.0 - (4 * np.float32(1 / np.sqrt(np.float32(2)))) / 4)
    assert ilm[0, 0] == 1.0


def test_the_ray_twin_refuses_the_horizon_modes():
    with pytest.raises(ValueError, match="ILM modes only"):
        twins.rays(np.zeros((3, 3), np.float32), np.ones((1, 1)), np.ones((1, 1)), [1.0], np.ones(3), np.ones(3),
                   Mode.SKY_VIEW)


@given(terrains(), st.floats(0, 360), st.floats(0.5, 90), st.booleans())
def test_the_lambert_twin_equals_the_compiled_kernel(terrain, azimuth, altitude, as_bytes):
    z, dy, dx = terrain
    lx, ly, lz = light_vector(Light(azimuth, altitude))
    compiled = np.empty(z.shape, dtype=np.uint8 if as_bytes else np.float32)
    horn_numba.lambert_rows(z, dy, dx, lx, ly, lz, compiled, as_bytes)
    twin = twins.lambert(z, dy, dx, lx, ly, lz, as_bytes)
    assert twin.dtype == compiled.dtype
    assert np.array_equal(twin, compiled, equal_nan=True)
    if not as_bytes:  # and both are Horn's shading: the reference agrees to rounding
        reference = lambert_reference(z, dy, dx, Light(azimuth, altitude))
        assert np.allclose(twin, reference, atol=1e-6, equal_nan=True)


@given(st.lists(st.one_of(st.floats(-0.5, 1.5, width=32), st.just(float("nan")),
                          st.sampled_from([0.5 / 254, 1.5 / 254, 0.0, 1.0])), min_size=1, max_size=300),
       st.sampled_from([np.float32, np.float64]))
def test_the_byte_twin_equals_the_compiled_kernel(values, dtype):
    values = np.array(values, dtype=dtype)
    compiled = np.empty(values.shape, dtype=np.uint8)
    intensity_bytes(values, compiled)
    assert np.array_equal(twins.intensity_bytes(values), compiled)


@st.composite
def darkenings(draw, most=3000):
    """A level map and a light of one shape (float32, NaN here and there), and a scale's stretch."""
    shape = (draw(st.integers(1, most // 50)), draw(st.integers(1, 50)))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    level = (rng.random(shape, dtype=np.float32) * np.float32(1.2) - np.float32(0.1))
    level[rng.random(shape) < 0.1] = np.nan
    light = rng.random(shape, dtype=np.float32)
    light[rng.random(shape) < 0.05] = np.nan
    low = draw(st.floats(0.0, 0.5))
    stretched = draw(st.one_of(st.none(), st.just((low, low + draw(st.floats(1e-4, 0.5))))))
    return level, light, stretched


@given(darkenings(), st.floats(0.0, 1.0))
def test_the_darkening_twins_equal_the_compiled_kernels(case, weight):
    """A look's scales added up (``add_stretched``) and combined with the light (``combine_lit``):
    one pass over the cells compiled, the numpy array operations in the twins."""
    from ilmshade.kernels import combine_numba

    level, light, stretched = case
    start = np.random.default_rng(1).random(level.shape, dtype=np.float32)
    twin = twins.add_stretched(start.copy(), level, stretched, weight)
    compiled = combine_numba.add_stretched(start.copy(), level, stretched, weight)
    assert np.array_equal(twin, compiled, equal_nan=True)
    for lit in (0.0, 1.0, 2.0, 1.5):  # 1.5: the compiled form hands it to the twin
        for ambient in (0.0, 0.2):
            twin = twins.combine_lit(light.copy(), level, 0.9, stretched, ambient, lit)
            compiled = combine_numba.combine_lit(light.copy(), level, 0.9, stretched, ambient, lit)
            assert np.array_equal(twin, compiled, equal_nan=True), (lit, ambient)


def test_the_map_look_is_the_same_picture_by_the_twins_and_the_kernels():
    from ilmshade.datasets import mountains_and_valleys
    from ilmshade.lighting import shade

    z = mountains_and_valleys(150, seed=2).z.astype(np.float32)
    z[60:70, 20:90] = np.nan
    with choice.using("twins"):
        twin = shade(z, look="map", overview=6)
    with choice.using("compiled"):
        compiled = shade(z, look="map", overview=6)
    assert np.array_equal(twin, compiled, equal_nan=True)


@pytest.fixture
def fresh_auto(monkeypatch):
    """``"auto"`` as in a fresh process: no compiled module loaded, no twin work counted yet.

    A compiled form counts as loaded from the first time ``"auto"`` chooses it (as importing it
    would make it): the real modules are loaded in this test process.
    """
    chosen: set[str] = set()
    real_choose = choice.choose

    def choose(family, work, **kwargs):
        kind = real_choose(family, work, **kwargs)
        if kind == "compiled":
            chosen.add(choice.FAMILIES[family].module)
        return kind

    monkeypatch.setattr(choice, "loaded", lambda module: module in chosen)
    monkeypatch.setattr(choice, "choose", choose)
    monkeypatch.setattr("ilmshade.kernels.driver.choose", choose)
    choice.forget()
    with choice.using("auto"):
        yield choice
    choice.forget()


def test_auto_takes_the_twins_for_small_work_and_the_kernels_for_large(fresh_auto):
    limit = choice.RAY_STEPS
    assert choice.choose("rays", limit) == "twin"  # a first call: its own work against the limit
    choice.forget()
    assert choice.choose("rays", limit + 1) == "compiled"
    assert choice.choose("rays", 1) == "compiled"  # once loaded, always
    assert choice.choose("lambert", 10) == "twin"  # each family on its own
    choice.forget()
    with choice.using(scale=1e9):  # the warm-up of a large raster decides as the raster will
        assert choice.choose("bytes", 1 << 20) == "compiled"
    with choice.using("twins"):
        assert choice.choose("rays", 10 ** 15) == "twin"
        assert choice.choose("rays", 10, twin=False) == "compiled"  # the horizon products have no twin
    assert choice.choose("rays", 10 ** 15, backend="numpy") == "reference"
    assert choice.choose("bytes", 100) == "twin"  # tiny arrays: the twin even when loaded


def test_a_warm_up_counts_no_work(fresh_auto):
    with choice.using(scale=2.0):
        for _ in range(100):
            assert choice.choose("rays", choice.RAY_STEPS // 4) == "twin"
    assert choice.choose("rays", choice.RAY_STEPS // 4) == "twin"  # the process's first real call


def test_a_process_that_keeps_calling_moves_to_the_compiled_kernels(fresh_auto):
    """Twin calls until their work, with the next few repeats, would have paid for loading the kernels."""
    limit, repeats = choice.RAY_STEPS, choice.REPEATS
    # 400×400 cells, D = 8, L = 10: the second call already takes the compiled kernel.
    big = 400 * 400 * 8 * 10
    assert [choice.choose("rays", big) for _ in range(4)] == ["twin", "compiled", "compiled", "compiled"]
    choice.forget()
    fresh_auto.loaded = lambda module: False  # (forget the load too)
    small = limit // 100
    kinds = [choice.choose("rays", small) for _ in range(200)]
    twins_ran = kinds.index("compiled")
    assert set(kinds[:twins_ran]) == {"twin"}
    # The last twin call's work so far plus its repeats was within the limit; the next was not.
    assert (twins_ran - 1) * small + (1 + repeats) * small <= limit < twins_ran * small + (1 + repeats) * small


def test_one_job_of_different_calls_stays_with_the_twins(fresh_auto):
    """Calls that repeat nothing (the `map` look's four scales of ILM) count their own work only."""
    limit = choice.RAY_STEPS
    works = [limit // 40, limit // 8, limit // 5, limit // 4]  # a sum within the limit
    assert [choice.choose("rays", work) for work in works] == ["twin"] * 4
    assert choice.choose("rays", limit // 2) == "compiled"  # and then past it


def test_the_strips_of_a_tile_choose_as_the_whole_tile_would(fresh_auto):
    """part_of: a tile of 8 strips takes the kernel the tile would, each strip counting its own work."""
    limit = choice.RAY_STEPS
    with choice.part_of(8):  # a tile past the limit: compiled from its first strip
        assert choice.choose("rays", limit // 4) == "compiled"
    choice.forget()
    fresh_auto.loaded = lambda module: False
    tile = limit // 2  # a tile within the limit, in 8 strips: the first strip's twin counts an eighth
    with choice.part_of(8):
        kinds = [choice.choose("rays", tile // 8) for _ in range(8)]
    assert kinds == ["twin"] + ["compiled"] * 7  # the next strips repeat the tile: as its next tiles would
    choice.forget()
    with choice.part_of(8):
        assert choice.choose("rays", tile // 8) == "twin"
    assert choice.choose("rays", tile // 2) == "twin"  # counted: 1/16 and 1/4 of the limit so far
    with choice.part_of(4), choice.part_of(2):  # parts of parts: 8 in all
        assert choice.choose("rays", limit // 4) == "compiled"


def test_some_rows_count_the_rows_the_twin_walks_around_them(monkeypatch):
    """run_rows weighs the twin by what it walks: each run of rows and the rows within the rays' reach."""
    from ilmshade.kernels import driver

    works = []
    monkeypatch.setattr(driver, "choose", lambda family, work, **kwargs: works.append(work) or "twin")
    z = np.zeros((41, 30), dtype=np.float32)
    plan = IlmParams(levels=4).plan(shape=z.shape)
    assert plan.reach == 4
    driver.run_rows(z, plan, np.ones(41), np.ones(41), Mode.HEIGHT, [2, 3, 20, 40])
    walked = (4 + 4 - 0) + (21 + 4 - 16) + (41 - 36)  # rows 0..7, 16..24, 36..40
    assert works == [walked * 30 * plan.directions * plan.samples]


@given(st.lists(st.integers(1, choice.RAY_STEPS), min_size=1, max_size=30))
def test_the_twins_never_do_more_than_the_limit_of_work(works):
    choice.forget()
    done = 0
    with choice.using("auto"):
        saved = choice.loaded
        choice.loaded = lambda module: False
        try:
            for work in works:
                if choice.choose("rays", work) == "twin":
                    done += work
        finally:
            choice.loaded = saved
    choice.forget()
    assert done <= choice.RAY_STEPS


def test_results_are_identical_across_the_switch(fresh_auto, monkeypatch):
    """The same ILM, Lambert and bytes from the twin calls before the switch and the compiled ones after."""
    import dataclasses

    from ilmshade.ilm import intensity_level_map
    from ilmshade.lighting import lambert

    rng = np.random.default_rng(12)
    z = np.cumsum(rng.normal(size=(60, 50)), 0).astype(np.float32)
    z[10:14, 20:30] = np.nan
    values = rng.uniform(-0.1, 1.1, 1 << 17)
    works = {"rays": z.size * 8 * 6, "lambert": z.size, "bytes": values.size}
    # Limits that let the first round's calls take the twins (the rays: two calls of the same work,
    # the second a repeat) and no more.
    calls = {"rays": 2, "lambert": 1, "bytes": 1}
    families = {name: dataclasses.replace(choice.FAMILIES[name], limit=(calls[name] + choice.REPEATS) * work)
                for name, work in works.items()}
    monkeypatch.setattr(choice, "FAMILIES", families)
    results, kinds = [], []
    for _ in range(3):
        results.append((intensity_level_map(z, 8, 6, rule="angle"), intensity_level_map(z, 8, 6),
                        lambert(z, cellsize=2.0), intensity_to_byte(values)))
        kinds.append([choice.last_choice(name) for name in works])
    assert kinds == [["twin"] * 3, ["compiled"] * 3, ["compiled"] * 3]
    for later in results[1:]:
        for first, then in zip(results[0], later):
            assert np.array_equal(first, then, equal_nan=True)


def test_a_fresh_process_in_a_loop_moves_to_the_compiled_kernels():
    """The default policy, in a fresh interpreter: 400×400, D = 8, L = 10 — the twin once, then compiled."""
    code = """
import sys
from ilmshade import intensity_level_map
from ilmshade.datasets import mountains_and_valleys
from ilmshade.kernels import choice
z = mountains_and_valleys(400, seed=2).z
first = intensity_level_map(z, 8, 10)
seen = [(choice.last_choice("rays"), "numba" in sys.modules)]
for _ in range(2):
    again = intensity_level_map(z, 8, 10)
    assert (again == first).all()
    seen.append((choice.last_choice("rays"), "numba" in sys.modules))
print(seen)
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "[('twin', False), ('compiled', True), ('compiled', True)]", run.stderr


def test_a_bad_policy_is_refused():
    with pytest.raises(ValueError, match="auto, compiled, twins, reference"):
        choice.set_policy("fast")
    with pytest.raises(ValueError, match="auto, compiled, twins, reference"):
        with choice.using("numba"):
            pass


def test_the_public_functions_give_the_same_bytes_either_way():
    """lambert_kernel and intensity_to_byte under "twins" and "compiled": equal outputs."""
    rng = np.random.default_rng(7)
    z = np.cumsum(rng.normal(size=(300, 260)), 1).astype(np.float32)
    z[40:60, 100:140] = np.nan
    dy = dx = np.full(300, 2.0)
    values = rng.uniform(-0.1, 1.1, 1 << 17)
    results = {}
    for which in ("twins", "compiled"):
        with choice.using(which):
            results[which] = (lambert_kernel(z, dy, dx, Light(300.0, 40.0), np.uint8),
                              lambert_kernel(z, dy, dx, Light(300.0, 40.0, edges="nodata")),
                              intensity_to_byte(values))
    for twin, compiled in zip(results["twins"], results["compiled"]):
        assert np.array_equal(twin, compiled, equal_nan=True)


def test_a_fresh_process_shading_a_small_grid_loads_no_compiled_kernel():
    code = """
import sys
import numpy as np
from ilmshade import shade
from ilmshade.datasets import crater
hm = crater(120)
out = shade(hm, 315, 45, levels=10, rule="angle", contrast="auto")
assert out.shape == hm.shape
print(sorted(m for m in sys.modules if m == "numba" or m.endswith("_numba")))
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "[]", run.stdout + run.stderr
