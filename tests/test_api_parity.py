"""Every public function on numpy, dask and xarray input: equal values, and the type it was given back.

The in-memory result is the reference; a dask array (odd block sizes, so
blocks are smaller than the halo and merged) gives a dask array with the same
numbers bit for bit, a DataArray (numpy- or dask-backed) a DataArray with the
input's coordinates, CRS and attributes.
"""

from __future__ import annotations

import dask.array as da
import numpy as np
import pytest
import rioxarray  # noqa: F401  (the .rio accessor)
import xarray as xr
from affine import Affine

import ilmshade
from ilmshade.datasets import mountains_and_valleys

ROWS, COLS = 37, 41
CELL = 30.0


@pytest.fixture(scope="module")
def heights():
    z = mountains_and_valleys(48, seed=11).z[:ROWS, :COLS].astype(np.float32)
    z[10:14, 20:26] = np.nan  # a nodata hole across block edges
    return z


def _ilm_of(z):
    return ilmshade.intensity_level_map(z, levels=4, cellsize=CELL) if isinstance(z, np.ndarray) else None


#: name → call of the public function; every one with parameters away from its defaults.
CASES = {
    "intensity_level_map": lambda z, cs: ilmshade.intensity_level_map(z, 8, 6, cellsize=cs),
    "intensity_level_map_sectors": lambda z, cs: ilmshade.intensity_level_map(
        z, 16, (3, 9), cellsize=cs, rule="angle"),
    "lambert": lambda z, cs: ilmshade.lambert(z, 100, 30, cellsize=cs, z_factor=2.0),
    "lambert_bytes": lambda z, cs: ilmshade.lambert_bytes(z, 100, 30, cellsize=cs),
    "lambert_multidirectional": lambda z, cs: ilmshade.lambert(z, cellsize=cs, mode="multidirectional"),
    "lambert_combined_zt": lambda z, cs: ilmshade.lambert(z, 100, 30, cellsize=cs, mode="combined",
                                                          algorithm="zevenbergen-thorne"),
    "lambert_bytes_igor_nodata": lambda z, cs: ilmshade.lambert_bytes(z, cellsize=cs, mode="igor",
                                                                      edges="nodata"),
    "shade_multidirectional_zt": lambda z, cs: ilmshade.shade(z, cellsize=cs, levels=3, mode="multidirectional",
                                                              algorithm="zevenbergen-thorne"),
    "shade_color_igor_nodata": lambda z, cs: ilmshade.shade_color(z, "hypsometric", cellsize=cs, levels=3,
                                                                  mode="igor", edges="nodata"),
    "shade": lambda z, cs: ilmshade.shade(z, 200, 40, cellsize=cs, levels=5, strength=0.7),
    "shade_color_gray": lambda z, cs: ilmshade.shade_color(z, "gray", cellsize=cs, levels=3),
    "shade_color_hypsometric": lambda z, cs: ilmshade.shade_color(z, "hypsometric", cellsize=cs, levels=3),
    "sky_view_factor": lambda z, cs: ilmshade.sky_view_factor(z, 8, 5, cellsize=cs),
    "positive_openness": lambda z, cs: ilmshade.positive_openness(z, 8, 4, cellsize=cs, sampling="rvt"),
}


def as_dask(z):
    return da.from_array(z, chunks=(7, 5))


def as_dataarray(z, chunks=None):
    transform = Affine(CELL, 0, 500000.0, 0, -CELL, 4100000.0)
    xs = 500000.0 + CELL * (np.arange(COLS) + 0.5)
    ys = 4100000.0 - CELL * (np.arange(ROWS) + 0.5)
    arr = xr.DataArray(z if chunks is None else da.from_array(z, chunks=chunks), dims=("y", "x"),
                       coords={"y": ys, "x": xs}, attrs={"source": "parity test", "units": "m"})
    return arr.rio.write_crs("EPSG:32633").rio.write_transform(transform)


@pytest.mark.parametrize("name", sorted(CASES))
def test_dask_in_dask_out(heights, name):
    want = CASES[name](heights, CELL)
    got = CASES[name](as_dask(heights), CELL)
    assert isinstance(got, da.Array)
    assert got.dtype == want.dtype and got.shape == want.shape
    np.testing.assert_array_equal(got.compute(), want)


@pytest.mark.parametrize("backing", ["numpy", "dask"])
@pytest.mark.parametrize("name", sorted(CASES))
def test_dataarray_in_dataarray_out(heights, name, backing):
    want = CASES[name](heights, CELL)
    arr = as_dataarray(heights, None if backing == "numpy" else (13, 11))
    got = CASES[name](arr, None)  # the cell size from the transform
    assert isinstance(got, xr.DataArray)
    assert isinstance(got.data, da.Array) == (backing == "dask")
    np.testing.assert_array_equal(got.values, want)
    assert got.dims[:2] == ("y", "x") and got.shape == want.shape
    np.testing.assert_array_equal(got.x.values, arr.x.values)
    np.testing.assert_array_equal(got.y.values, arr.y.values)
    assert got.rio.crs == arr.rio.crs
    assert got.rio.transform() == arr.rio.transform()
    assert got.attrs["source"] == "parity test" and got.attrs["units"] != "m"  # heights' unit dropped
    if want.ndim == 3:
        assert got.dims[2] == "rgb" and list(got.rgb.values) == ["red", "green", "blue"]


@pytest.mark.parametrize("kind", ["numpy", "dask"])
@pytest.mark.parametrize("function", ["shade", "shade_color"])
def test_a_precomputed_ilm_gives_the_same_numbers_on_every_type(heights, kind, function):
    level = _ilm_of(heights)
    call = getattr(ilmshade, function)
    want = call(heights, cellsize=CELL, ilm=level, strength=0.5)
    ilm_in = level if kind == "numpy" else da.from_array(level, chunks=(9, 10))
    got = call(as_dask(heights), cellsize=CELL, ilm=ilm_in, strength=0.5)
    assert isinstance(got, da.Array)
    np.testing.assert_array_equal(got.compute(), want)
    light = dict(mode="combined", algorithm="zevenbergen-thorne", edges="nodata")
    np.testing.assert_array_equal(call(as_dask(heights), cellsize=CELL, ilm=ilm_in, strength=0.5, **light),
                                  call(heights, cellsize=CELL, ilm=level, strength=0.5, **light))
    from_dataarray = call(as_dataarray(heights), ilm=level, strength=0.5)
    assert isinstance(from_dataarray, xr.DataArray)
    np.testing.assert_array_equal(from_dataarray.values, want)


def test_numpy_and_heightmaps_stay_numpy(heights):
    hm = ilmshade.Heightmap(heights, dy=CELL, dx=CELL)
    for name, call in CASES.items():
        for z, cs in ((heights, CELL), (hm, None)):
            assert type(call(z, cs)) is np.ndarray, name


def test_lambert_bytes_of_a_dataarray_marks_nodata_zero(heights):
    got = ilmshade.lambert_bytes(as_dataarray(heights, (13, 11)))
    assert got.dtype == np.uint8 and got.rio.nodata == 0
    assert (got.values[np.isnan(heights)] == 0).all()


def test_the_in_memory_functions_refuse_lazy_arrays_by_name(heights):
    from ilmshade import horizon, ilm, lighting

    for function, public in ((ilm.intensity_level_map, "intensity_level_map"), (lighting.lambert, "lambert"),
                             (lighting.lambert_bytes, "lambert_bytes"), (lighting.shade, "shade"),
                             (lighting.shade_color, "shade_color"), (horizon.sky_view_factor, "sky_view_factor"),
                             (horizon.positive_openness, "positive_openness")):
        with pytest.raises(TypeError, match=f"ilmshade.{public} takes dask arrays"):
            function(as_dask(heights))


def test_the_public_functions_keep_the_in_memory_signatures_and_documentation():
    import inspect

    from ilmshade import api, horizon, ilm, lighting

    for name in api.__all__:
        in_memory = next(getattr(m, name) for m in (ilm, lighting, horizon) if hasattr(m, name))
        public = getattr(ilmshade, name)
        assert public is getattr(api, name)
        assert inspect.signature(public) == inspect.signature(in_memory)
        assert public.__doc__.startswith(in_memory.__doc__.rstrip()) and "dask array" in public.__doc__
