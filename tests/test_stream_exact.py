"""Streamed and in-memory Byte outputs are equal cell for cell, for every command (issue 14).

A property over tile sizes, light directions and the commands that write
bytes: the same file streamed with ``--chunks N`` (tiles of N cells, rounded
to the GeoTIFF's blocks, with the halo the rays need) and held in memory give
the same bytes. Projected and geographic rasters, with a nodata hole across
tile borders.
"""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ilmshade.cli import main
from ilmshade.datasets import mountains_and_valleys

COMMANDS = {
    "hillshade": ["hillshade"],
    "hillshade-multidirectional": ["hillshade", "-multidirectional"],
    "shade": ["shade"],
    "shade-paper": ["shade", "-L", "5", "--rule", "height", "--contrast", "none"],
    "shade-colour": ["shade", "--color", "hypsometric", "-L", "3"],
    "ilm-bytes": ["ilm", "--output-type", "byte", "-L", "4"],
}


def _dem(folder, geographic: bool):
    z = mountains_and_valleys(70, seed=9).z.astype(np.float32)
    z[20:31, 30:44] = -9999.0  # nodata across tile borders
    if geographic:
        transform, crs = Affine(1 / 1200, 0, 14.0, 0, -1 / 1200, 46.5), "EPSG:4326"
    else:
        transform, crs = Affine(30, 0, 4e5, 0, -30, 5e6), "EPSG:32633"
    path = folder / f"dem_{'geo' if geographic else 'utm'}.tif"
    if not path.exists():
        with rasterio.open(path, "w", driver="GTiff", width=70, height=70, count=1, dtype="float32",
                           crs=crs, transform=transform, nodata=-9999.0) as dst:
            dst.write(z, 1)
    return path


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("exact")


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(command=st.sampled_from(sorted(COMMANDS)), chunks=st.integers(16, 48), geographic=st.booleans(),
       azimuth=st.floats(0, 360), altitude=st.floats(5, 90))
def test_streamed_bytes_equal_the_in_memory_ones(folder, command, chunks, geographic, azimuth, altitude):
    dem = _dem(folder, geographic)
    args = list(COMMANDS[command])
    if args[0] != "ilm" and "-multidirectional" not in args:
        args += ["-az", f"{azimuth:.3f}", "-alt", f"{altitude:.3f}"]
    elif "-multidirectional" in args:
        args += ["-alt", f"{altitude:.3f}"]
    runner = CliRunner()
    whole, tiled = folder / "whole.tif", folder / "tiled.tif"
    a = runner.invoke(main, [args[0], str(dem), str(whole), *args[1:], "--overwrite", "-q"])
    b = runner.invoke(main, [args[0], str(dem), str(tiled), *args[1:], "--overwrite", "-q",
                             "--chunks", str(chunks)])
    assert a.exit_code == 0 and b.exit_code == 0, a.output + b.output
    with rasterio.open(whole) as x, rasterio.open(tiled) as y:
        assert x.dtypes == y.dtypes and x.dtypes[0] == "uint8"
        np.testing.assert_array_equal(x.read(), y.read())
