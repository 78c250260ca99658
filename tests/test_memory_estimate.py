"""What ``info`` says shading will take (issue 24): the measured model, and the GDAL cache bound.

The numbers are the measured model of io/limits.py (docs/benchmarks.md): these
tests hold its arithmetic, worked by hand, and what ``info`` prints from it.
"""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner

from ilmshade.cli import main
from ilmshade.io import limits


def test_the_in_memory_peak_is_the_process_and_24_5_bytes_a_cell():
    assert limits.shade_peak(1000, 2000) == 250 * 2**20 + int(2_000_000 * 24.5)
    # the measured peaks (MiB) the model was fitted to, each within 5%
    for side, measured in ((4000, 630), (6000, 1097), (8000, 1791)):
        assert limits.shade_peak(side, side) / 2**20 == pytest.approx(measured, rel=0.05)


def test_the_streamed_peak_counts_the_windows_computed_at_once():
    # 2048-cell tiles with a halo of 300: windows of 2648², clipped to a 1000-row raster
    assert limits.streamed_peak(2048, 300, 2) == 250 * 2**20 + int(2 * 2648**2 * 13.0)
    assert limits.streamed_peak(2048, 300, 1, shape=(1000, 5000)) == 250 * 2**20 + int(1000 * 2648 * 13.0)
    assert limits.streamed_peak(2048, 5, 2, keeps_levels=False) == 250 * 2**20 + int(2 * 2058**2 * 20.0)
    # a look on overviews computes its ILMs in both passes, a strip at a time: 5.5 bytes a cell of its
    # windows of 2720²
    assert limits.streamed_peak(2048, 336, 2, recomputes=True) == 250 * 2**20 + int(2 * 2720**2 * 5.5)
    for measured in (316, 326, 329, 335, 342):  # 8000², 12000² and 20000² streamed with the defaults, MiB
        assert limits.streamed_peak(2048, 336, 2, recomputes=True) / 2**20 == pytest.approx(measured, rel=0.1)


def test_the_block_cache_is_bounded_by_the_plan():
    assert limits.stream_block_cache(2**34) == 16 * 2**20
    assert limits.stream_block_cache(2**27 + 2**26) == (2**27 + 2**26) // 16  # 12 MiB of 192
    assert limits.stream_block_cache(2**20) == 8 * 2**20  # never below the floor


def test_the_block_cache_follows_the_memory_limit(monkeypatch):
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "160M")
    assert limits.stream_block_cache() == 10 * 2**20


def test_freed_memory_goes_back_on_glibc():
    assert limits.return_freed_memory() in (True, False)  # False off glibc, never an error


def test_info_prints_the_peaks(tmp_path):
    path = tmp_path / "dem.tif"
    with rasterio.open(path, "w", driver="GTiff", width=300, height=200, count=1, dtype="float32",
                       crs="EPSG:32633", transform=Affine(10, 0, 4e5, 0, -10, 5e6)) as dst:
        dst.write(np.zeros((1, 200, 300), dtype=np.float32))
    result = CliRunner().invoke(main, ["info", str(path)])
    assert result.exit_code == 0, result.output
    peak = limits.format_bytes(limits.shade_peak(200, 300))
    assert f"in memory:  about {peak} at the peak to shade with the defaults" in result.output
    # streamed: windows clipped to the raster (the map look's halo of 336 is wider than it)
    from ilmshade.tiled.runners import tiles_at_once

    at_once = tiles_at_once(None, None)[0]
    streamed = limits.format_bytes(limits.streamed_peak(2048, 336, at_once, shape=(200, 300), recomputes=True))
    assert f"streams it in about {streamed} at the peak on" in result.output
