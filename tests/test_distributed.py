"""dask.distributed: a LocalCluster of 2 workers gives the in-memory result; clear errors otherwise."""

import logging

import dask.array as da
import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner
from distributed import Client, LocalCluster
from rasterio.crs import CRS

from ilmshade import intensity_level_map, shade, tiled
from ilmshade.cli import main
from ilmshade.datasets import mountains_and_valleys
from ilmshade.tiled import runners


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def cluster():
    """Two in-process workers (threads): starts in a second, no process spawning."""
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster:
        yield cluster


@pytest.fixture
def dem(tmp_path):
    z = mountains_and_valleys((301, 257), seed=21).z.astype(np.float32)
    z[140:150, 60:70] = -9999.0
    path = tmp_path / "dem.tif"
    with rasterio.open(path, "w", driver="GTiff", width=257, height=301, count=1, dtype="float32",
                       crs=CRS.from_epsg(4326), transform=Affine(0.01, 0, 5.0, 0, -0.01, 55.0),
                       nodata=-9999.0) as dst:
        dst.write(z, 1)
    return path


def same_file(a, b):
    with rasterio.open(a) as x, rasterio.open(b) as y:
        assert x.crs == y.crs and x.transform == y.transform
        assert x.nodata == y.nodata or (np.isnan(x.nodata) and np.isnan(y.nodata))
        assert x.read().tobytes() == y.read().tobytes()


def test_dask_arrays_on_a_local_cluster_equal_in_memory(cluster):
    z = mountains_and_valleys((120, 90), seed=3).z.astype(np.float32)
    z[30:40, 40:50] = np.nan
    with Client(cluster, set_as_default=False) as client:
        lazy = da.from_array(z, chunks=(25, 20))
        got = client.compute(intensity_level_map(lazy, levels=9, cellsize=30.0)).result()
        np.testing.assert_array_equal(got, intensity_level_map(z, levels=9, cellsize=30.0))
        assert got.tobytes() == intensity_level_map(z, levels=9, cellsize=30.0).tobytes()
        shaded = client.compute(shade(lazy, 200, 35, cellsize=30.0)).result()
        assert shaded.tobytes() == shade(z, 200, 35, cellsize=30.0).tobytes()


def test_cli_on_a_running_scheduler_equals_in_memory(cluster, dem, tmp_path):
    memory, remote = tmp_path / "m.tif", tmp_path / "r.tif"
    assert run("shade", dem, memory, "-L", "8", "-q").exit_code == 0
    result = run("shade", dem, remote, "-L", "8", "--chunks", "64",
                 "--scheduler", cluster.scheduler_address)
    assert result.exit_code == 0, result.output
    assert "on 2 dask workers at" in result.stdout
    same_file(remote, memory)


def test_cli_local_cluster_of_two_worker_processes(dem, tmp_path):
    memory, local = tmp_path / "m.tif", tmp_path / "l.tif"
    assert run("ilm", dem, memory, "-L", "6", "-q").exit_code == 0
    result = run("ilm", dem, local, "-L", "6", "--chunks", "128", "--scheduler", "local:2")
    assert result.exit_code == 0, result.output
    assert "local dask cluster of 2 workers" in result.stdout
    same_file(local, memory)


def test_unreachable_scheduler_is_one_clear_line(dem, tmp_path, monkeypatch):
    monkeypatch.setattr(runners, "SCHEDULER_TIMEOUT_S", 1)
    out = tmp_path / "o.tif"
    result = run("shade", dem, out, "--scheduler", "tcp://127.0.0.1:1")
    assert result.exit_code == 1
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert lines[-1].startswith("Error: cannot reach the dask scheduler at tcp://127.0.0.1:1")
    assert "Traceback" not in result.output
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["dem.tif"]


@pytest.mark.parametrize("bad", ["local:0", "local:two", " "])
def test_bad_local_scheduler(dem, tmp_path, bad):
    result = run("shade", dem, tmp_path / "o.tif", "--scheduler", bad)
    assert result.exit_code == 1 and "--scheduler" in result.stderr


def test_parse_scheduler():
    assert tiled.parse_scheduler("local:2") == ("local", 2)
    assert tiled.parse_scheduler("LOCAL")[0] == "local"
    assert tiled.parse_scheduler("tls://sched:8786") == ("address", "tls://sched:8786")
