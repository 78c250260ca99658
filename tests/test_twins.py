"""The numpy twins equal the compiled kernels bit for bit, and the choice between them follows its rule.

Small jobs run the twins (nothing to load or compile); large ones, or any job once the compiled
kernels are loaded, run the kernels. A result must not depend on which ran, so every comparison
here is exact: ``np.array_equal``, NaN where NaN.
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
    lx, ly, lz = light_vector(azimuth, altitude)
    compiled = np.empty(z.shape, dtype=np.uint8 if as_bytes else np.float32)
    horn_numba.lambert_rows(z, dy, dx, lx, ly, lz, compiled, as_bytes)
    twin = twins.lambert(z, dy, dx, lx, ly, lz, as_bytes)
    assert twin.dtype == compiled.dtype
    assert np.array_equal(twin, compiled, equal_nan=True)
    if not as_bytes:  # and both are Horn's shading: the reference agrees to rounding
        reference = lambert_reference(z, dy, dx, azimuth, altitude)
        assert np.allclose(twin, reference, atol=1e-6, equal_nan=True)


@given(st.lists(st.one_of(st.floats(-0.5, 1.5, width=32), st.just(float("nan")),
                          st.sampled_from([0.5 / 254, 1.5 / 254, 0.0, 1.0])), min_size=1, max_size=300),
       st.sampled_from([np.float32, np.float64]))
def test_the_byte_twin_equals_the_compiled_kernel(values, dtype):
    values = np.array(values, dtype=dtype)
    compiled = np.empty(values.shape, dtype=np.uint8)
    intensity_bytes(values, compiled)
    assert np.array_equal(twins.intensity_bytes(values), compiled)


def test_auto_takes_the_twins_for_small_work_and_the_kernels_for_large():
    # (The compiled modules are loaded in this process, so "auto" is tried on a module name never loaded.)
    with choice.using("auto"):
        assert not choice.compiled_pays(choice.RAY_STEPS, choice.RAY_STEPS, "never_loaded")
        assert choice.compiled_pays(choice.RAY_STEPS + 1, choice.RAY_STEPS, "never_loaded")
        assert choice.compiled_pays(1, choice.RAY_STEPS, "ilm_numba")  # once loaded, always
        with choice.using(scale=1e9):  # the warm-up of a large raster decides as the raster will
            assert choice.compiled_pays(1, choice.RAY_STEPS, "never_loaded")
    with choice.using("twins"):
        assert not choice.compiled_pays(10 ** 15, choice.RAY_STEPS, "ilm_numba")
    assert choice.policy() == "compiled"  # this test process's own (tests/conftest.py), restored


def test_a_bad_policy_is_refused():
    with pytest.raises(ValueError, match="auto, compiled, twins"):
        choice.set_policy("fast")
    with pytest.raises(ValueError, match="auto, compiled, twins"):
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
            results[which] = (lambert_kernel(z, dy, dx, 300.0, 40.0, np.uint8),
                              lambert_kernel(z, dy, dx, 300.0, 40.0, edges="nodata"),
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
