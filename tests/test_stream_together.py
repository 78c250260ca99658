"""``svf --openness`` streamed walks the rays once (issue 24): one pass writes both outputs.

Each output is what the in-memory run writes (and what streaming each product alone writes), the
rays are walked by the one-walk kernel only, and a failure leaves neither output behind.
"""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from ilmshade import horizon
from ilmshade.cli import main
from ilmshade.datasets import mountains_and_valleys
from ilmshade.io.source import open_raster
from ilmshade.params import IlmParams
from ilmshade.tiled import WindowProduct, stream_together


def _dem(path, n=90):
    z = mountains_and_valleys(n, seed=3).z.astype(np.float32)
    z[20:31, 10:60] = np.nan  # nodata across tile borders
    with rasterio.open(path, "w", driver="GTiff", width=n, height=n - 5, count=1, dtype="float32",
                       crs="EPSG:32633", transform=Affine(10, 0, 4e5, 0, -10, 5e6), nodata=np.nan) as dst:
        dst.write(z[:n - 5], 1)
    return path


def _read(path):
    with rasterio.open(path) as src:
        return src.read(1), src.profile


def test_one_pass_writes_what_memory_and_separate_streams_write(tmp_path, monkeypatch):
    dem = _dem(tmp_path / "dem.tif")
    runner = CliRunner()
    whole = runner.invoke(main, ["svf", str(dem), str(tmp_path / "svf_mem.tif"), "--openness",
                                 str(tmp_path / "opn_mem.tif"), "-q"])
    assert whole.exit_code == 0, whole.output
    from ilmshade.cli.pipeline import warm_up_cells

    warm = warm_up_cells().shape  # the command's warm-up walks a few cells of its own first
    walks = {"both": 0, "one": 0}
    together, alone = horizon.sky_view_and_openness, horizon.sky_view_factor

    def count_both(z, *args, **kwargs):
        walks["both"] += np.shape(z) != warm
        return together(z, *args, **kwargs)

    def count_one(z, *args, **kwargs):
        walks["one"] += np.shape(z) != warm
        return alone(z, *args, **kwargs)

    monkeypatch.setattr(horizon, "sky_view_and_openness", count_both)
    monkeypatch.setattr(horizon, "sky_view_factor", count_one)
    streamed = runner.invoke(main, ["svf", str(dem), str(tmp_path / "svf.tif"), "--openness",
                                    str(tmp_path / "opn.tif"), "--chunks", "32"])
    assert streamed.exit_code == 0, streamed.output
    assert streamed.output.count("streamed in 9 tiles of 32 × 32") == 2
    assert walks == {"both": 9, "one": 0}  # one walk a tile, never the sky-view factor alone
    for name in ("svf", "opn"):
        got, profile = _read(tmp_path / f"{name}.tif")
        want, _ = _read(tmp_path / f"{name}_mem.tif")
        np.testing.assert_array_equal(got, want)
        assert profile["tiled"] and profile["dtype"] == "float32"
    monkeypatch.undo()
    alone_run = runner.invoke(main, ["openness", str(dem), str(tmp_path / "opn_alone.tif"), "--chunks", "32", "-q"])
    assert alone_run.exit_code == 0, alone_run.output
    np.testing.assert_array_equal(_read(tmp_path / "opn_alone.tif")[0], _read(tmp_path / "opn.tif")[0])


@pytest.mark.parametrize("strip", [1, 7])
def test_a_tile_walked_in_strips_writes_what_memory_writes(tmp_path, monkeypatch, strip):
    from ilmshade.tiled import stream

    dem = _dem(tmp_path / "dem.tif")
    runner = CliRunner()
    whole = runner.invoke(main, ["svf", str(dem), str(tmp_path / "svf_mem.tif"), "--openness",
                                 str(tmp_path / "opn_mem.tif"), "-D", "8", "--radius", "6", "-q"])
    assert whole.exit_code == 0, whole.output
    monkeypatch.setattr(stream, "PICTURE_STRIP_ROWS", strip)  # each tile's rows walked a few at a time
    streamed = runner.invoke(main, ["svf", str(dem), str(tmp_path / "svf.tif"), "--openness",
                                    str(tmp_path / "opn.tif"), "-D", "8", "--radius", "6", "--chunks", "32", "-q"])
    assert streamed.exit_code == 0, streamed.output
    for name in ("svf", "opn"):
        np.testing.assert_array_equal(_read(tmp_path / f"{name}.tif")[0], _read(tmp_path / f"{name}_mem.tif")[0])
    for command, name in (("svf", "svf"), ("openness", "opn")):  # each alone, in strips too
        alone = runner.invoke(main, [command, str(dem), str(tmp_path / f"{name}_alone.tif"), "-D", "8", "--radius",
                                     "6", "--chunks", "32", "-q"])
        assert alone.exit_code == 0, alone.output
        np.testing.assert_array_equal(_read(tmp_path / f"{name}_alone.tif")[0], _read(tmp_path / f"{name}_mem.tif")[0])


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@settings(max_examples=15, deadline=None)
@given(picked=st.sets(st.integers(0, 84), max_size=20), sampling=st.sampled_from(["every", "rvt"]))
def test_the_horizons_of_some_rows_are_those_rows_of_the_whole(backend, picked, sampling):
    z = mountains_and_valleys(85, seed=3).z.astype(np.float32)
    z[20:31, 10:60] = np.nan
    cellsize = (np.linspace(9.0, 11.0, 85), np.linspace(9.0, 11.0, 85))
    rows = sorted(picked)
    whole = horizon.sky_view_and_openness(z, 8, 6, cellsize, sampling=sampling, backend=backend)
    part = horizon.sky_view_and_openness(z, 8, 6, cellsize, sampling=sampling, backend=backend, rows=rows)
    alone = [function(z, 8, 6, cellsize, sampling=sampling, backend=backend, rows=rows)
             for function in (horizon.sky_view_factor, horizon.positive_openness)]
    for full, some, one in zip(whole, part, alone, strict=True):
        assert some.shape == one.shape == (len(rows), 85)
        np.testing.assert_array_equal(some, full[rows])
        np.testing.assert_array_equal(one, full[rows])


def test_products_other_than_horizons_are_not_computed_on_some_rows():
    from ilmshade.tiled.product import compute_together

    products = [WindowProduct("svf", horizon=(8, 6, "every")), WindowProduct("lambert")]
    with pytest.raises(ValueError, match="only the sky-view factor and openness are computed on some rows"):
        compute_together(products, np.zeros((5, 5), dtype=np.float32), np.ones(5), np.ones(5), rows=[1])


def test_a_second_output_that_cannot_be_written_leaves_neither(tmp_path):
    dem = _dem(tmp_path / "dem.tif")
    (tmp_path / "opn.tif").mkdir()  # a folder where the second output should go
    result = CliRunner().invoke(main, ["svf", str(dem), str(tmp_path / "svf.tif"), "--openness",
                                       str(tmp_path / "opn.tif"), "--chunks", "32", "--overwrite"])
    assert result.exit_code != 0
    assert "Traceback" not in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dem.tif", "opn.tif"]  # nothing else written


def test_stream_together_refuses_products_that_need_the_whole_raster_first(tmp_path):
    dem = _dem(tmp_path / "dem.tif")
    product = WindowProduct("shade", IlmParams(levels=5), contrast="auto")
    with pytest.raises(ValueError, match="need nothing of the whole raster"):
        stream_together(open_raster(dem), [(tmp_path / "a.tif", product)], chunks=32)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dem.tif"]


def test_stream_together_summaries_name_each_output(tmp_path):
    dem = _dem(tmp_path / "dem.tif")
    products = [WindowProduct("svf", horizon=(8, 5, "every")), WindowProduct("openness", horizon=(8, 5, "every"))]
    summaries = stream_together(open_raster(dem), [(tmp_path / "s.tif", products[0]), (tmp_path / "o.tif",
                                                                                       products[1])], chunks=48)
    assert [s.path.name for s in summaries] == ["s.tif", "o.tif"]
    assert all(s.tiles == 4 and s.tile_shape == (48, 48) for s in summaries)
    svf, _ = _read(tmp_path / "s.tif")
    assert summaries[0].low == pytest.approx(np.nanmin(svf)) and summaries[0].high == pytest.approx(np.nanmax(svf))
