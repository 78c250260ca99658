"""A streamed ``"auto"`` contrast walks the rays once: the first pass's ILMs are kept and read back (issue 24).

The streamed picture equals the in-memory one cell for cell whether the ILMs
are kept or computed again (too little disk, a remote cluster), the kept
files leave nothing behind, and the second pass computes no ILM.
"""

from __future__ import annotations

import collections
import shutil
from pathlib import Path

import numpy as np
import pytest
import rasterio
from affine import Affine

from ilmshade import ilm as ilm_module
from ilmshade.color import hypsometric_ramp
from ilmshade.datasets import mountains_and_valleys
from ilmshade.io.source import open_raster
from ilmshade.kernels import driver
from ilmshade.looks import LOOKS
from ilmshade.params import IlmParams
from ilmshade.tiled import WindowProduct, stream, stream_raster

MAP = LOOKS["map"]


def _dem(path, n=90):
    z = mountains_and_valleys(n, seed=4).z.astype(np.float32)
    z[30:41, 20:70] = np.nan  # nodata across tile borders
    with rasterio.open(path, "w", driver="GTiff", width=n, height=n, count=1, dtype="float32",
                       crs="EPSG:32633", transform=Affine(10, 0, 4e5, 0, -10, 5e6), nodata=np.nan) as dst:
        dst.write(z, 1)
    return path


def _map_product(**changes):
    levels = (3, 7, 12)
    product = WindowProduct("shade", IlmParams(levels=levels), contrast="auto", strength=0.85,
                            scale_weights=(0.5, 0.3, 0.2), ambient=MAP.ambient, lit_darkening=MAP.lit_darkening)
    return product.validate() if not changes else WindowProduct(**{**product.__dict__, **changes}).validate()


PRODUCTS = {
    "map-like": _map_product(),
    "one scale": WindowProduct("shade", IlmParams(levels=6), contrast="auto", strength=0.85),
    "colour": WindowProduct("shade", IlmParams(levels=5), contrast="auto", ramp=hypsometric_ramp()
                            ).with_height_range(0.0, 3000.0),
    "ilm": WindowProduct("ilm", IlmParams(levels=5), contrast="auto"),
    "ilm scales": WindowProduct("ilm", IlmParams(levels=(2, 6)), contrast="auto", scale_weights=(0.4, 0.6)),
}


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    return _dem(tmp_path_factory.mktemp("once") / "dem.tif")


def _in_memory(dem, product):
    """The whole raster in memory, through the same product with the whole raster's ranges."""
    source = open_raster(dem)
    heights = source.read((0, source.shape[0], 0, source.shape[1]))
    levels = [first(heights, source.dy, source.dx) for first in product.contrast_passes]
    from ilmshade.contrast import auto_range

    ranges = [auto_range(level) for level in levels]
    resolved = product.with_contrast_range(ranges if product.scale_weights is not None else ranges[0])
    return resolved(heights, source.dy, source.dx)


@pytest.mark.parametrize("name", sorted(PRODUCTS))
def test_from_levels_equals_computing_them(dem, name):
    product = PRODUCTS[name]
    source = open_raster(dem)
    heights = source.read((0, source.shape[0], 0, source.shape[1]))
    levels = [first(heights, source.dy, source.dx) for first in product.contrast_passes]
    resolved = product.with_contrast_range(
        [(0.001, 0.05)] * len(levels) if product.scale_weights is not None else (0.001, 0.05))
    np.testing.assert_array_equal(resolved.from_levels(heights, source.dy, source.dx, levels),
                                  resolved(heights, source.dy, source.dx))


def _streamed(dem, out, product, chunks=32, threads=2):
    stream_raster(open_raster(dem), out, product, chunks=chunks, output_type="float32", threads=threads,
                  overwrite=True)
    with rasterio.open(out) as src:
        data = src.read()
    return data[0] if data.shape[0] == 1 else np.moveaxis(data, 0, -1)


@pytest.mark.parametrize("name", sorted(PRODUCTS))
def test_streamed_auto_equals_in_memory_and_leaves_nothing(dem, tmp_path, name):
    product = PRODUCTS[name]
    got = _streamed(dem, tmp_path / "out.tif", product)
    np.testing.assert_array_equal(got, _in_memory(dem, product))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.tif"]


@pytest.fixture
def ilm_calls(monkeypatch) -> collections.Counter:
    """The ILMs computed from here on, counted by their reach (their levels: the grid's eight
    directions, one level a cell), wherever they are computed from (the kernels' driver)."""
    calls: collections.Counter = collections.Counter()
    real = driver.run_plan

    def counting(heights, plan, *args, **kwargs):
        calls[plan.reach] += 1
        return real(heights, plan, *args, **kwargs)

    monkeypatch.setattr(driver, "run_plan", counting)
    monkeypatch.setattr(ilm_module, "run_plan", counting)
    return calls


def test_the_second_pass_walks_no_ray(dem, tmp_path, ilm_calls):
    product = _map_product()
    tiles = len(stream.plan_tiles((90, 90), (32, 32), 0))
    _streamed(dem, tmp_path / "out.tif", product, threads=1)
    assert ilm_calls == {3: tiles, 7: tiles, 12: tiles}  # one ILM per scale and tile: the first pass's


def test_without_room_to_keep_them_the_ilms_are_computed_again(dem, tmp_path, monkeypatch):
    product = _map_product()
    kept = _streamed(dem, tmp_path / "kept.tif", product)
    usage = shutil.disk_usage(tmp_path)
    monkeypatch.setattr(stream.shutil, "disk_usage", lambda path: usage._replace(free=1000))
    again = _streamed(dem, tmp_path / "again.tif", product)
    np.testing.assert_array_equal(kept, again)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["again.tif", "kept.tif"]


def test_a_failing_second_pass_removes_the_kept_ilms(dem, tmp_path, monkeypatch):
    real = stream._run_tile

    def failing(task):
        if task.kept is not None and task.output_type != "levels":
            raise OSError("disk on fire")
        return real(task)

    monkeypatch.setattr(stream, "_run_tile", failing)
    with pytest.raises(OSError, match="disk on fire"):
        _streamed(dem, tmp_path / "out.tif", _map_product())
    assert list(tmp_path.iterdir()) == []


def test_the_second_pass_tiles_split_the_first(dem):
    assert stream._second_pass_tiles((2048, 2048), (256, 256)) == (1024, 1024)
    assert stream._second_pass_tiles((256, 512), (256, 256)) == (256, 256)


def test_recomputing_walks_the_rays_twice(dem, tmp_path, monkeypatch, ilm_calls):
    """The count above is the kept path's: without it, the second pass computes every ILM again."""
    usage = shutil.disk_usage(tmp_path)
    monkeypatch.setattr(stream.shutil, "disk_usage", lambda path: usage._replace(free=1000))
    tiles = len(stream.plan_tiles((90, 90), (32, 32), 0))
    _streamed(dem, tmp_path / "out.tif", _map_product(), threads=1)
    assert ilm_calls == {3: 2 * tiles, 7: 2 * tiles, 12: 2 * tiles}


def test_an_unwritable_folder_fails_as_before(dem, tmp_path, monkeypatch):
    """Where the folder for the ILMs cannot be made, the run goes on without it (and OUT's own
    checks report an unwritable folder, as before)."""

    def refused(*args, **kwargs):
        raise PermissionError("read-only")

    monkeypatch.setattr(stream.tempfile, "mkdtemp", refused)
    product = _map_product()
    np.testing.assert_array_equal(_streamed(dem, tmp_path / "out.tif", product), _in_memory(dem, product))


def test_the_block_cache_is_bounded_while_streaming_unless_gdal_cachemax_is_set(dem, tmp_path, monkeypatch):
    from rasterio._env import get_gdal_config

    from ilmshade.io.limits import stream_block_cache

    seen = []
    real = stream._run_tile

    def noting(task):
        seen.append(get_gdal_config("GDAL_CACHEMAX"))
        return real(task)

    monkeypatch.setattr(stream, "_run_tile", noting)
    monkeypatch.delenv("GDAL_CACHEMAX", raising=False)
    before = get_gdal_config("GDAL_CACHEMAX")
    _streamed(dem, tmp_path / "out.tif", _map_product(), threads=1)
    assert set(seen) == {stream_block_cache()} and get_gdal_config("GDAL_CACHEMAX") == before
    seen.clear()
    monkeypatch.setenv("GDAL_CACHEMAX", "200")
    _streamed(dem, tmp_path / "out.tif", _map_product(), threads=1)
    assert stream_block_cache() not in seen


def test_no_room_for_the_kept_ilms_fails_naming_out(dem, tmp_path, monkeypatch):
    from ilmshade.errors import OutputError

    def full(path, mode="r", *args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(stream, "open", full, raising=False)  # the files of the kept ILMs
    out = tmp_path / "out.tif"
    with pytest.raises(OutputError, match=r"cannot write .*out\.tif: the ILMs .* disk full\? Nothing was written"):
        _streamed(dem, out, _map_product())
    assert list(tmp_path.iterdir()) == []


def test_the_kept_ilms_folder_is_one_the_next_run_sweeps(dem, tmp_path, monkeypatch):
    """Named as atomic_output's temporary folders, so a SIGKILLed run's is removed by the next."""
    from ilmshade.io import atomic

    seen = []
    real = stream._run_tile

    def noting(task):
        if task.kept is not None:
            seen.append(Path(task.kept).name)
        return real(task)

    monkeypatch.setattr(stream, "_run_tile", noting)
    _streamed(dem, tmp_path / "out.tif", _map_product(), threads=1)
    assert seen and all(atomic._is_temp_folder(name) for name in seen)


@pytest.mark.parametrize("row, col", [(0, 0), (45, 31), (89, 64)])
def test_a_height_beyond_the_kernels_range_fails_the_streamed_run_wherever_it_is(tmp_path, row, col):
    """Each tile checks its own cells once, and its functions trust its window after that (the
    halo is other tiles' own): one bad cell anywhere still fails the run, as in memory, with the
    same message, and nothing is written."""
    dem = _dem(tmp_path / "dem.tif")
    with rasterio.open(dem, "r+") as dst:
        z = dst.read(1)
        z[row, col] = 1e16  # beyond ±1e15 (ilmshade.terrain.MAX_HEIGHT)
        dst.write(z, 1)
    for product in (_map_product(), PRODUCTS["one scale"]):
        with pytest.raises(ValueError, match=r"heights must be within ±1e\+15 ground units; found 1e\+16"):
            _streamed(dem, tmp_path / "out.tif", product)
        assert sorted(p.name for p in tmp_path.iterdir()) == ["dem.tif"]
