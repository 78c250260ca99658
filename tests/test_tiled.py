"""Dask arrays and xarray DataArrays: tiled results equal the in-memory ones, bit for bit.

Odd chunk sizes (3×3, 7×5, 64×33) so seams show, L from 1 to 12, the grid's edges, nodata holes
that straddle tile borders and per-row (geographic) cell sizes.
"""

import dask
import dask.array as da
import numpy as np
import pytest
import rasterio
import rioxarray
import xarray as xr
from affine import Affine
from rasterio.crs import CRS

from ilmshade import intensity_level_map, lambert, read_heightmap, shade, tiled
from ilmshade.terrain import geographic_cellsize
from ilmshade.tiled import lazy

CHUNKS = [(3, 3), (7, 5), (64, 33)]


@pytest.fixture(autouse=True)
def synchronous_dask():
    # One thread: the graphs of tiny chunks are large and threads add only overhead here.
    with dask.config.set(scheduler="sync"):
        yield


def terrain(rows=41, cols=37, seed=0, dtype=np.float32):
    """Rough terrain with plateaus (equal heights), pits, and nodata holes across tile borders."""
    rng = np.random.default_rng(seed)
    z = rng.normal(size=(rows, cols)).cumsum(0).cumsum(1) + 3 * rng.random((rows, cols))
    z = np.round(z, 1).astype(dtype)
    z[5:9, 2:4] = 7.0  # a plateau crossing the 7×5 and 3×3 borders
    z[2:5, 4:7] = np.nan  # a hole across rows 3, 4 and cols 5, 6 (3×3 and 7×5 borders)
    z[20:23, 9:16] = np.nan  # across the row border at 21 and column borders at 10, 12, 15
    z[:, 33] = np.nan  # a full nodata column near the east edge (64×33: the column border)
    z[-1, -1] = np.nan  # a corner
    return z


def geographic(rows, north=70.0, step=0.05):
    lat = north - (np.arange(rows) + 0.5) * step
    return geographic_cellsize(lat, step, step)


def same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape
    # Bit for bit: identical bytes, NaNs in the same places.
    assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("chunks", CHUNKS, ids=lambda c: f"{c[0]}x{c[1]}")
@pytest.mark.parametrize("levels", range(1, 13))
def test_ilm_equals_in_memory(chunks, levels):
    z = terrain()
    cellsize = geographic(z.shape[0])
    want = intensity_level_map(z, 8, levels, cellsize=cellsize)
    lazy = intensity_level_map(da.from_array(z, chunks=chunks), 8, levels, cellsize=cellsize)
    assert isinstance(lazy, da.Array)
    same(lazy.compute(), want)


@pytest.mark.parametrize("chunks", CHUNKS, ids=lambda c: f"{c[0]}x{c[1]}")
@pytest.mark.parametrize("levels,weights", [(2, "linear"), (5, "inverse"), (11, "uniform")])
def test_ilm_four_directions_weights_and_z_factor(chunks, levels, weights):
    z = terrain(seed=1)
    want = intensity_level_map(z, 4, levels, weights, cellsize=(2.0, 3.0), z_factor=2.5)
    got = intensity_level_map(da.from_array(z, chunks=chunks), 4, levels, weights,
                              cellsize=(2.0, 3.0), z_factor=2.5)
    same(got.compute(), want)


def test_ilm_numpy_backend_and_float64_and_integers():
    z64 = terrain(seed=2, dtype=np.float64)
    same(intensity_level_map(da.from_array(z64, chunks=(7, 5)), levels=4, backend="numpy").compute(),
         intensity_level_map(z64, levels=4, backend="numpy"))
    zi = np.nan_to_num(terrain(seed=3)).astype(np.int16)
    same(intensity_level_map(da.from_array(zi, chunks=(7, 5)), levels=3).compute(),
         intensity_level_map(zi, levels=3))


def test_chunks_are_kept_or_merged_to_the_halo():
    z = terrain()
    lazy = intensity_level_map(da.from_array(z, chunks=(7, 5)), levels=2)
    assert lazy.chunks == da.from_array(z, chunks=(7, 5)).chunks
    merged = intensity_level_map(da.from_array(z, chunks=(7, 5)), levels=5)  # a last column of 2
    assert merged.chunks == ((7,) * 5 + (6,), (5,) * 6 + (7,))
    merged = intensity_level_map(da.from_array(z, chunks=(3, 3)), levels=12)
    assert min(min(c) for c in merged.chunks) >= 12
    # A grid smaller than the halo is one block.
    tiny = np.array([[1.0, 2.0], [3.0, 0.0]], dtype=np.float32)
    same(intensity_level_map(da.from_array(tiny, chunks=1), levels=12).compute(),
         intensity_level_map(tiny, levels=12))


@pytest.mark.parametrize("chunks", CHUNKS, ids=lambda c: f"{c[0]}x{c[1]}")
def test_lambert_equals_in_memory(chunks):
    z = terrain(seed=4)
    cellsize = geographic(z.shape[0])
    for azimuth, altitude in [(315, 45), (90, 10), (200, 90)]:
        same(lambert(da.from_array(z, chunks=chunks), azimuth, altitude, cellsize=cellsize,
                     z_factor=3.0).compute(),
             lambert(z, azimuth, altitude, cellsize=cellsize, z_factor=3.0))


@pytest.mark.parametrize("chunks", CHUNKS, ids=lambda c: f"{c[0]}x{c[1]}")
@pytest.mark.parametrize("levels", [1, 4, 12])
def test_shade_equals_in_memory(chunks, levels):
    z = terrain(seed=5)
    cellsize = geographic(z.shape[0])
    kw = dict(cellsize=cellsize, z_factor=1.5, levels=levels, strength=0.7)
    same(shade(da.from_array(z, chunks=chunks), 300, 30, **kw).compute(), shade(z, 300, 30, **kw))


def test_shade_with_a_given_ilm_and_no_strength():
    z = terrain(seed=6)
    ilm = intensity_level_map(z, levels=3)
    lazy_ilm = da.from_array(ilm, chunks=(9, 11))
    for given in (ilm, lazy_ilm):
        same(shade(da.from_array(z, chunks=(7, 5)), ilm=given, strength=0.5).compute(),
             shade(z, ilm=ilm, strength=0.5))
    same(shade(da.from_array(z, chunks=(7, 5)), strength=0.0).compute(), shade(z, strength=0.0))
    with pytest.raises(ValueError, match="shape"):
        shade(da.from_array(z, chunks=7), ilm=ilm[1:])


def test_a_tile_far_north_has_its_own_dx():
    # Per-row dx from 0° to 80°: a block's rows must get their own cell sizes, not the first rows'.
    rows = 90
    lat = 80.0 - (np.arange(rows) + 0.5) * (80.0 / rows)
    dy, dx = geographic_cellsize(lat, 80.0 / rows, 80.0 / rows)
    x = np.arange(30.0)
    z = (np.sin(x / 3.0)[None, :] * 5e4 + np.zeros((rows, 1))).astype(np.float32)
    got = lambert(da.from_array(z, chunks=(10, 30)), 270, 30, cellsize=(dy, dx)).compute()
    same(got, lambert(z, 270, 30, cellsize=(dy, dx)))
    # And the rows do differ (so a misplaced dx would show).
    assert not np.array_equal(got[5], got[85])


def test_errors_are_raised_at_call_time_not_compute_time():
    lazy = da.from_array(terrain(), chunks=7)
    with pytest.raises(ValueError, match="levels must be at least 1"):
        intensity_level_map(lazy, levels=0)
    with pytest.raises(ValueError, match="directions must be at least 1"):
        intensity_level_map(lazy, directions=0)
    with pytest.raises(ValueError, match="altitude"):
        lambert(lazy, altitude=95)
    with pytest.raises(ValueError, match="strength"):
        shade(lazy, strength=-1)
    with pytest.raises(ValueError, match="2-D"):
        intensity_level_map(da.zeros((2, 3, 4), chunks=2))
    with pytest.raises(ValueError, match="one value per row"):
        intensity_level_map(lazy, cellsize=(np.ones(3), np.ones(3)))


# --- xarray / rioxarray -------------------------------------------------------------------

def write_geotiff(path, z, *, crs="EPSG:4326", transform=None, nodata=-9999.0):
    transform = transform or Affine(0.05, 0.0, 10.0, 0.0, -0.05, 70.0)
    data = np.where(np.isnan(z), nodata, z).astype(np.float32)
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1,
                       dtype="float32", crs=CRS.from_string(crs), transform=transform,
                       nodata=nodata) as dst:
        dst.write(data, 1)
    return path


@pytest.mark.parametrize("masked", [False, True])
def test_rioxarray_dataarray_keeps_coordinates_crs_and_cell_size(tmp_path, masked):
    path = write_geotiff(tmp_path / "geo.tif", terrain(seed=7))
    hm = read_heightmap(path)  # the in-memory view: per-row metres from WGS84
    arr = rioxarray.open_rasterio(path, chunks={"band": 1, "y": 7, "x": 5}, masked=masked)
    arr.attrs["source"] = "survey 7"
    result = intensity_level_map(arr, levels=6)
    assert isinstance(result, xr.DataArray) and isinstance(result.data, da.Array)
    assert result.dims == arr.dims and result.shape == arr.shape
    for name in ("x", "y", "band"):
        np.testing.assert_array_equal(result[name].values, arr[name].values)
    assert result.rio.crs == arr.rio.crs and result.rio.transform() == arr.rio.transform()
    assert result.attrs["source"] == "survey 7" and result.attrs["long_name"] == "Intensity Level Map"
    assert np.isnan(result.rio.nodata)  # nodata is NaN, whatever the input's was
    same(result.values[0], intensity_level_map(hm, levels=6))
    shaded = shade(arr, 315, 45, levels=6)
    same(shaded.values[0], shade(hm, 315, 45, levels=6))
    with_ilm = shade(arr, 315, 45, ilm=result, strength=0.8)  # both (band, y, x)
    assert with_ilm.dims == arr.dims
    same(with_ilm.values[0], shade(hm, 315, 45, levels=6, strength=0.8))
    same(lambert(arr.isel(band=0)).values, lambert(hm))


def test_dataarray_without_georeference_and_numpy_backed():
    z = terrain(seed=8)
    arr = xr.DataArray(z, dims=("y", "x"), coords={"y": np.arange(41) * -2.0, "x": np.arange(37) * 3.0})
    eager = intensity_level_map(arr, levels=4)  # numpy inside: computed now
    assert isinstance(eager, xr.DataArray) and isinstance(eager.data, np.ndarray)
    same(eager.values, intensity_level_map(z, levels=4, cellsize=(2.0, 3.0)))
    lazy = intensity_level_map(arr.chunk({"y": 7, "x": 5}), levels=4)
    same(lazy.values, eager.values)
    bare = xr.DataArray(da.from_array(z, chunks=7), dims=("a", "b"))
    same(lambert(bare).values, lambert(z))


def test_lazy_input_works_under_dask_threads():
    z = terrain(rows=80, cols=70, seed=9)
    got = intensity_level_map(da.from_array(z, chunks=(20, 15)), levels=5).compute(scheduler="threads")
    same(got, intensity_level_map(z, levels=5))


def test_min_chunks_and_plan_tiles():
    assert lazy._min_chunks((7, 7, 7, 1), 5) == (7, 7, 8)
    tiles = tiled.plan_tiles((10, 9), (4, 4), halo=3)
    assert len(tiles) == 9
    covered = np.zeros((10, 9), dtype=int)
    for t in tiles:
        r0, r1, c0, c1 = t.window
        covered[r0:r1, c0:c1] += 1
        q0, q1, p0, p1 = t.read_window
        assert (q0, p0) == (max(0, r0 - 3), max(0, c0 - 3)) and (q1, p1) == (min(10, r1 + 3), min(9, c1 + 3))
    assert (covered == 1).all()


@pytest.mark.parametrize("flip", [{"y": slice(None, None, -1)}, {"x": slice(None, None, -1)},
                                  {"y": slice(None, None, -1), "x": slice(None, None, -1)}],
                         ids=["south-up", "mirrored", "both"])
def test_dataarray_not_north_up_is_lit_as_the_ground_lies(tmp_path, flip):
    # The same ground stored in another order: every result is the north-up one in that order
    # (Lambert is directional; lit as if mirrored it differed by up to 200 levels).
    path = write_geotiff(tmp_path / "geo.tif", terrain(seed=9))
    north_up = rioxarray.open_rasterio(path, chunks={"band": 1, "y": 7, "x": 5}).isel(band=0)
    stored = north_up.isel(flip)
    transform = stored.rio.transform(recalc=True)
    assert (transform.e > 0) == ("y" in flip) and (transform.a < 0) == ("x" in flip)
    for fn in (lambda a: lambert(a, 200, 30), lambda a: shade(a, 200, 30, levels=6),
               lambda a: intensity_level_map(a, levels=6)):
        got = fn(stored)
        np.testing.assert_array_equal(got.x.values, stored.x.values)
        np.testing.assert_array_equal(got.y.values, stored.y.values)
        same(got.values, fn(north_up).isel(flip).values)


@pytest.mark.parametrize("mode", ["single", "multidirectional", "combined", "igor"])
@pytest.mark.parametrize("algorithm", ["horn", "zevenbergen-thorne"])
def test_light_modes_need_a_halo_of_one_and_tile_to_the_whole(mode, algorithm):
    from ilmshade.light import Light
    from ilmshade.lighting import lambert_bytes
    from ilmshade.tiled.product import WindowProduct

    light = dict(mode=mode, algorithm=algorithm, edges="nodata")
    assert WindowProduct("lambert", light=Light(**light)).validate().halo_for((50, 60)) == 1
    assert WindowProduct("lambert_bytes", light=Light(**light)).halo == 1
    z = np.random.default_rng(5).normal(size=(29, 31)).cumsum(0) * 4
    z[9:12, 14:17] = np.nan
    got = lambert(da.from_array(z, chunks=(6, 7)), cellsize=10.0, **light).compute()
    np.testing.assert_array_equal(got, lambert(z, cellsize=10.0, **light))
    bytes_ = ilmshade_lambert_bytes(da.from_array(z, chunks=(6, 7)), cellsize=10.0, **light).compute()
    np.testing.assert_array_equal(bytes_, lambert_bytes(z, cellsize=10.0, **light))


def ilmshade_lambert_bytes(*args, **kwargs):
    import ilmshade

    return ilmshade.lambert_bytes(*args, **kwargs)


def test_window_product_checks_the_light_mode():
    from ilmshade.light import Light
    from ilmshade.tiled.product import WindowProduct

    for field, value in [("mode", "sideways"), ("algorithm", "sobel"), ("edges", "wrap")]:
        with pytest.raises(ValueError, match=f"{field} must be one of"):
            Light(**{field: value})  # the light is checked as it is made, before any product holds it
    with pytest.raises(TypeError, match="light must be a Light"):
        WindowProduct("lambert", light={"mode": "single"}).validate()


def test_a_local_tile_thread_reads_its_windows_into_one_array():
    """The largest window so far is one array a thread; a smaller one is a view of it; other threads get none."""
    from ilmshade.tiled import runners

    assert runners.window_array((3, 4), np.float32) is None  # the caller's thread: a new array each read

    def arrays(largest):
        shapes = [((3, 4), np.float32), ((2, 5), np.float32), ((5, 5), np.float32), ((4, 6), np.float32),
                  ((4, 6), np.float64)]
        return [runners.window_array(shape, dtype, largest) for shape, dtype in shapes]

    with runners.runner_for(None, None, 1) as runner:
        small, smaller, larger, again, wider = runner.submit(arrays, 0).result()
    assert [a.shape for a in (small, smaller, larger, again)] == [(3, 4), (2, 5), (5, 5), (4, 6)]
    assert all(a.flags.c_contiguous for a in (small, smaller, larger, again, wider))
    assert np.shares_memory(small, smaller) and np.shares_memory(larger, again)
    assert not np.shares_memory(small, larger) and wider.dtype == np.float64 and not np.shares_memory(again, wider)
    with runners.runner_for(None, None, 1) as runner:  # the job's largest window known: one array from the start
        small, smaller, larger, again, wider = runner.submit(arrays, 25).result()
    assert np.shares_memory(small, larger) and np.shares_memory(small, again) and larger.base.size == 25


def test_a_local_thread_starts_its_next_tile_before_the_last_is_written_and_results_are_let_go():
    """run_all on local threads: one task a thread, the next submitted before a result is handed on
    (the writer never holds a thread up), and no result kept once handed on (while the next is computed)."""
    import threading
    import time
    import weakref

    from ilmshade.tiled import runners

    class Result:
        def __init__(self, index):
            self.index = index

    count = 5
    started = [threading.Event() for _ in range(count)]
    handed = [threading.Event() for _ in range(count)]
    refs: list = [None] * count
    gone = [False] * count

    def compute(index):
        started[index].set()
        if index:  # the last result, once written, is let go while this tile is computed
            assert handed[index - 1].wait(timeout=10)
            deadline = time.monotonic() + 10
            while refs[index - 1]() is not None and time.monotonic() < deadline:
                time.sleep(0.001)
            gone[index - 1] = refs[index - 1]() is None
        return Result(index)

    def write(result):
        if result.index + 1 < count:
            assert started[result.index + 1].wait(timeout=10)  # the next tile runs while this one is written
        refs[result.index] = weakref.ref(result)
        handed[result.index].set()

    with runners.runner_for(None, None, 1) as runner:
        assert runner.queued == 1
        runners.run_all(runner, compute, list(range(count)), write)
    assert gone[:-1] == [True] * (count - 1)


def test_results_waiting_to_be_written_count_against_the_slots():
    """Tiles submitted and results not yet handed on stay within the slots, the one being written aside:
    with every tile done at once, the writer never has more than one more tile in flight than slots."""
    from concurrent.futures import Future

    from ilmshade.tiled import runners

    class AtOnce:  # every tile done as soon as submitted, and every done tile handed back together
        slots, queued = 2, 1

        def __init__(self):
            self.submitted = 0

        def submit(self, fn, arg):
            future = Future()
            future.set_result(fn(arg))
            self.submitted += 1
            return future

        def wait(self, futures):
            return set(futures), set()

    runner, handed, in_flight = AtOnce(), [], []

    def write(result):
        in_flight.append(runner.submitted - len(handed))  # this one and every other not yet handed on
        handed.append(result)

    runners.run_all(runner, lambda index: index, list(range(9)), write)
    assert sorted(handed) == list(range(9))
    assert max(in_flight) == runner.slots * runner.queued + 1
