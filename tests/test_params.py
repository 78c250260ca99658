"""IlmParams: the ILM's six parameters as one value, the same numbers as the keywords."""

from __future__ import annotations

import pickle

import dask.array as da
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ilmshade import intensity_level_map, shade, shade_color
from ilmshade.datasets import mountains_and_valleys
from ilmshade.ilm import ray_plan
from ilmshade.params import ILM_PARAMETERS, IlmParams, resolve_params
from ilmshade.tiled import WindowProduct


def same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape
    assert a.tobytes() == b.tobytes()


def test_defaults_are_the_papers_and_the_keywords():
    p = IlmParams()
    assert p.keywords() == {"directions": 8, "levels": 5, "weights": "uniform", "rule": "height",
                            "step": 1.0, "sampling": "auto"}
    assert tuple(p.keywords()) == ILM_PARAMETERS
    assert p.describe() == "D=8, L=5"


def test_values_are_normalised_so_equal_settings_are_equal_and_hashable():
    assert IlmParams(levels="7") == IlmParams(levels=7)
    assert IlmParams(levels=[5, 20]) == IlmParams(levels=(5, 20))
    assert IlmParams(levels=3, weights=np.array([0.5, 0.3, 0.2])) == IlmParams(levels=3, weights=(0.5, 0.3, 0.2))
    assert len({IlmParams(levels=[5, 20]), IlmParams(levels=(5, 20))}) == 1
    p = IlmParams(16, (5, 20, 80), rule="angle", step=2, sampling="sparse")
    assert p.describe() == "D=16, L=5,20,80, rule angle, step 2, sampling sparse"
    assert pickle.loads(pickle.dumps(p)) == p  # travels to dask workers


@pytest.mark.parametrize("bad, message", [
    (dict(levels=0), "levels must be at least 1"),
    (dict(directions=0), "directions must be at least 1"),
    (dict(weights="0.5,0.6", levels=2), "sum to 1"),
    (dict(rule="steep"), "rule"),
    (dict(step=0), "step must be a positive number"),
    (dict(levels=10**9), "at most 1,000,000 cells"),
])
def test_validate_gives_the_keywords_messages(bad, message):
    with pytest.raises((ValueError, TypeError), match=message):
        IlmParams(**bad).validate()
    z = np.zeros((4, 4))
    with pytest.raises((ValueError, TypeError), match=message):
        intensity_level_map(z, **bad)
    with pytest.raises((ValueError, TypeError), match=message):
        intensity_level_map(z, params=IlmParams(**bad))


def test_the_plan_is_ray_plans():
    p = IlmParams(levels=12, weights="linear")
    assert p.plan() is ray_plan(8, 12, "linear")
    assert p.plan(shape=(5, 6)).reach == 5


def test_params_and_keywords_together_are_refused_unless_the_keywords_are_defaults():
    z = mountains_and_valleys(20).z
    with pytest.raises(TypeError, match="either as params= or as keywords, not both"):
        intensity_level_map(z, levels=7, params=IlmParams(levels=3))
    with pytest.raises(TypeError, match="not both"):
        shade(z, directions=4, params=IlmParams())
    same(intensity_level_map(z, directions=8, params=IlmParams(levels=3)),
         intensity_level_map(z, levels=3))
    with pytest.raises(TypeError, match="params must be an IlmParams"):
        resolve_params({"levels": 3})


settings = st.builds(
    IlmParams,
    directions=st.sampled_from([4, 8, 16]),
    levels=st.one_of(st.integers(1, 9), st.sampled_from([(2, 6), "3,7"])),
    weights=st.sampled_from(["uniform", "linear", "inverse"]),
    rule=st.sampled_from(["height", "angle"]),
    step=st.sampled_from([1.0, 1.5, 2.0]),
    sampling=st.sampled_from(["auto", "every", "sparse"]),
)


@given(p=settings, seed=st.integers(0, 2**16))
def test_every_public_function_gives_the_same_numbers_with_params_as_with_keywords(p, seed):
    z = mountains_and_valleys(24, seed=seed).z
    same(intensity_level_map(z, params=p), intensity_level_map(z, **p.keywords()))
    same(shade(z, 200, 35, params=p, strength=0.7), shade(z, 200, 35, strength=0.7, **p.keywords()))
    same(shade_color(z, "hypsometric", params=p), shade_color(z, "hypsometric", **p.keywords()))


def test_lazy_paths_and_the_tiled_product_take_the_same_value():
    z = mountains_and_valleys(40).z
    p = IlmParams(levels=(3, 9), directions=16)
    lazy = intensity_level_map(da.from_array(z, chunks=(13, 11)), params=p)
    same(lazy.compute(), intensity_level_map(z, params=p))
    lazy_shade = shade(da.from_array(z, chunks=(13, 11)), 90, 60, params=p)
    same(lazy_shade.compute(), shade(z, 90, 60, params=p))
    product = WindowProduct("ilm", p)
    assert product.halo == p.plan().reach == 9
    same(product(z, np.ones(z.shape[0]), np.ones(z.shape[0])), intensity_level_map(z, params=p))


def test_ilmparams_is_public():
    import ilmshade

    assert ilmshade.IlmParams is IlmParams and "IlmParams" in ilmshade.__all__
