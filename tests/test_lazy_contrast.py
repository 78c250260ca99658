"""``contrast="auto"`` on a dask array stays lazy: the histogram is a dask reduction (issue 24).

Building the result computes nothing (no task runs until ``compute``); the
values equal the numpy result bit for bit, for one scale, a look's scales,
colour and a given ILM, on odd chunks that cut nodata holes.
"""

from __future__ import annotations

import dask
import dask.array as da
import numpy as np
import pytest
from dask.callbacks import Callback

import ilmshade
from ilmshade.datasets import mountains_and_valleys


class _Counting(Callback):
    """Counts the dask tasks that run."""

    def __init__(self):
        super().__init__()
        self.ran = 0

    def _posttask(self, key, result, dsk, state, worker_id):
        self.ran += 1


@pytest.fixture(scope="module")
def hills():
    z = mountains_and_valleys(61, seed=3).z
    z[20:27, 10:40] = np.nan
    return z


CASES = {
    "one scale": dict(levels=6, rule="angle", contrast="auto", strength=0.85),
    "map look": dict(look="map", levels=(3, 7, 12), scale_weights=(0.5, 0.3, 0.2)),
    "colour": dict(color="hypsometric", levels=4, contrast="auto"),
    "gray, percentage stops": dict(color="gray", look="map", levels=(2, 9), scale_weights=(0.5, 0.5)),
}


def _call(name, z):
    kwargs = dict(CASES[name])
    if "color" in kwargs:
        return ilmshade.shade_color(z, kwargs.pop("color"), **kwargs)
    return ilmshade.shade(z, **kwargs)


@pytest.mark.parametrize("name", sorted(CASES))
def test_building_auto_computes_nothing_and_computing_gives_numpy(hills, name):
    lazy_input = da.from_array(hills, chunks=(17, 23))
    with dask.config.set(scheduler="sync"), _Counting() as counting:
        lazy = _call(name, lazy_input)
        assert counting.ran == 0
        got = lazy.compute()
    assert counting.ran > 0
    np.testing.assert_array_equal(got, _call(name, hills))


def test_a_given_lazy_ilm_stays_lazy(hills):
    lazy_input = da.from_array(hills, chunks=(17, 23))
    level = ilmshade.intensity_level_map(hills, levels=5)
    with dask.config.set(scheduler="sync"), _Counting() as counting:
        with_ilm = ilmshade.shade(lazy_input, ilm=da.from_array(level, chunks=(20, 20)), contrast="auto")
        assert counting.ran == 0
    np.testing.assert_array_equal(with_ilm.compute(), ilmshade.shade(hills, ilm=level, contrast="auto"))


def test_the_ilm_product_with_auto_stays_lazy(hills):
    from ilmshade.params import IlmParams
    from ilmshade.tiled import WindowProduct
    from ilmshade.tiled.lazy import apply

    product = WindowProduct("ilm", IlmParams(levels=(2, 6)), contrast="auto", scale_weights=(0.4, 0.6))
    with dask.config.set(scheduler="sync"), _Counting() as counting:
        lazy = apply(da.from_array(hills, chunks=(17, 23)), None, product)
        assert counting.ran == 0
    np.testing.assert_array_equal(lazy.compute(), apply(da.from_array(hills, chunks=-1), None, product).compute())
    np.testing.assert_array_equal(lazy.compute(), product.with_contrast_range(
        [auto(hills, levels) for levels in (2, 6)])(hills, *_cells(hills)))


def _cells(z):
    return np.ones(z.shape[0]), np.ones(z.shape[0])


def auto(z, levels):
    from ilmshade.contrast import auto_range

    return auto_range(ilmshade.intensity_level_map(z, levels=levels))


def test_an_all_nodata_dask_array_gets_no_stretch(hills):
    empty = np.full((30, 30), np.nan)
    got = ilmshade.shade(da.from_array(empty, chunks=10), levels=3, contrast="auto").compute()
    assert np.isnan(got).all()
