"""ilmshade in a notebook: a short repr, a quick-look picture, ``ilmshade.show``, the types, and the notebook.

``docs/notebook.ipynb`` is executed here with nbclient on an ipykernel (both in
the test extra): under CI a missing one fails; elsewhere the test is skipped.
"""

from __future__ import annotations

import io
import typing
from pathlib import Path

import matplotlib
import numpy as np
import pytest
import rasterio
from affine import Affine
from PIL import Image
from rasterio.crs import CRS

import ilmshade
from conftest import require
from ilmshade import api
from ilmshade.datasets import crater, jacksboro_dem, mountains_and_valleys
from test_export import run

matplotlib.use("Agg")

ROOT = Path(__file__).resolve().parents[1]


# --- the Heightmap in a notebook ---------------------------------------------------------------

def test_the_repr_is_one_short_line():
    long_wkt = CRS.from_proj4("+proj=tmerc +lat_0=0 +lon_0=15 +k=0.9999 +x_0=500000 +y_0=-5000000 +ellps=GRS80")
    heightmaps = [
        jacksboro_dem(),
        mountains_and_valleys(1000),
        ilmshade.Heightmap.from_array(np.zeros((3, 4)), cellsize=2.0, crs=long_wkt, source="/a/" + "long/" * 80),
        ilmshade.Heightmap.from_array(np.full((2, 2), np.nan)),
    ]
    for hm in heightmaps:
        text = repr(hm)
        assert len(text) <= 200 and "\n" not in text and text.startswith("Heightmap(") and text.endswith(")")
    assert repr(heightmaps[0]).startswith("Heightmap(344×403, cell 92.475 × 74.5736 (middle row), heights 236..1076, "
                                          "EPSG:4326, nodata 0%")
    assert "…long/long/)" not in repr(heightmaps[2]) and repr(heightmaps[2]).endswith("long/')")
    assert "no data" in repr(heightmaps[3]) and "nodata 100%" in repr(heightmaps[3])


def test_repr_png_is_a_small_quick_look():
    z = mountains_and_valleys(700).z.copy()
    z[:50, :50] = np.nan
    data = ilmshade.Heightmap.from_array(z, cellsize=30.0)._repr_png_()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(io.BytesIO(data)) as im:
        assert max(im.size) <= 320 and im.mode == "LA"
        gray, alpha = (np.asarray(band) for band in im.split())
    assert (alpha[:10, :10] == 0).all() and (alpha[-50:, -50:] == 255).all()  # nodata transparent
    assert gray[alpha > 0].std() > 10  # shaded, not flat
    flat = ilmshade.Heightmap.from_array(np.zeros((1, 5)))._repr_png_()
    assert flat[:8] == b"\x89PNG\r\n\x1a\n"


# --- ilmshade.show --------------------------------------------------------------------------

def test_show_draws_every_kind_of_result_with_a_colour_bar():
    import dask.array as da
    import xarray as xr

    hm = crater(32, radius=8)
    ilm = ilmshade.intensity_level_map(hm)
    for given in (ilm, da.from_array(ilm, chunks=16), xr.DataArray(ilm, dims=("y", "x"), name="ilm")):
        ax = ilmshade.show(given)
        np.testing.assert_array_equal(np.asarray(ax.images[0].get_array()), ilm)
        assert ax.images[0].colorbar is not None and ax.images[0].get_clim() == (0.0, 1.0)
    assert ax.images[0].colorbar.ax.get_ylabel() == "ilm"  # the DataArray's name
    ax = ilmshade.show(hm)
    assert ax.images[0].colorbar.ax.get_ylabel() == "height" and ax.images[0].get_cmap().name == "terrain"
    ax = ilmshade.show(ilmshade.lambert_bytes(hm), label="gdaldem bytes")
    assert ax.images[0].get_clim() == (0.0, 255.0)
    ax = ilmshade.show(ilmshade.shade_color(hm, "hypsometric"), title="colours")
    assert ax.get_title() == "colours" and ax.images[0].get_array().shape == (32, 32, 3)
    with pytest.raises(ValueError, match="show draws a 2-D result"):
        ilmshade.show(np.zeros(5))


# --- the types the functions return ---------------------------------------------------------

def test_each_overload_returns_what_it_says():
    import dask.array as da
    import xarray as xr
    from numpy.typing import ArrayLike

    from ilmshade.terrain import Heightmap

    names = {"xarray": xr, "dask": __import__("dask"), "np": np, "Heightmap": Heightmap, "ArrayLike": ArrayLike,
             "Any": typing.Any}
    overloads = typing.get_overloads(api.PublicFunction.__call__)
    assert len(overloads) == 3
    z = mountains_and_valleys(24).z
    inputs = {xr.DataArray: xr.DataArray(z, dims=("y", "x")), da.Array: da.from_array(z, chunks=12)}
    for function in (api.intensity_level_map, api.lambert, api.lambert_bytes, api.shade, api.shade_color,
                     api.sky_view_factor, api.positive_openness):
        for form in overloads:
            hints = typing.get_type_hints(form, globalns=names)
            given = hints["z"]
            value = inputs.get(given, z)
            returned = function(value, cellsize=30.0) if given in inputs else function(Heightmap.from_array(z, 30.0))
            assert isinstance(returned, hints["return"]), (function.__name__, given)


# --- files and messages from Python ---------------------------------------------------------

def test_write_raster_writes_the_commands_world_file_and_aux_xml(tmp_path):
    dem = tmp_path / "utm.tif"
    z = mountains_and_valleys((20, 24), seed=1).z
    with rasterio.open(dem, "w", driver="GTiff", width=24, height=20, count=1, dtype="float32",
                       crs=CRS.from_epsg(32633), transform=Affine(10.0, 0, 400000.0, 0, -10.0, 5000000.0)) as dst:
        dst.write(z.astype(np.float32), 1)
    assert run("ilm", dem, tmp_path / "cli.png", "-q", "-L", 5, "--rule", "height").exit_code == 0
    hm = ilmshade.read_heightmap(dem)
    ilmshade.write_raster(tmp_path / "py.png", ilmshade.intensity_level_map(hm), like=hm)
    assert (tmp_path / "py.pgw").read_text() == (tmp_path / "cli.pgw").read_text()
    assert (tmp_path / "py.png.aux.xml").read_text() == (tmp_path / "cli.png.aux.xml").read_text()
    assert np.array_equal(np.asarray(Image.open(tmp_path / "py.png")), np.asarray(Image.open(tmp_path / "cli.png")))


def test_python_messages_name_the_python_argument(tmp_path):
    out = tmp_path / "kept.png"
    out.write_bytes(b"mine")
    with pytest.raises(ilmshade.OutputError, match=r"pass overwrite=True to replace it") as caught:
        ilmshade.write_raster(out, np.zeros((3, 3)))
    assert "--overwrite" not in str(caught.value)
    with pytest.raises(ilmshade.OutputError, match=r"alpha=True applies"):
        ilmshade.write_raster(tmp_path / "a.npy", np.zeros((3, 3)), alpha=True)
    with pytest.raises(ilmshade.OutputError, match=r"use output_type='byte'"):
        ilmshade.write_raster(tmp_path / "a.png", np.zeros((3, 3)), output_type="float32")
    (tmp_path / "pair.bin").write_bytes(b"x")
    with pytest.raises(ilmshade.OutputError, match=r"pass overwrite=True"):
        ilmshade.export_gltf(crater(16, radius=4), tmp_path / "pair.gltf")
    # The command line names its option.
    result = run("ilm", tmp_path / "missing.npy", out)
    assert result.exit_code != 0
    np.save(tmp_path / "dem.npy", np.zeros((8, 8)))
    result = run("ilm", tmp_path / "dem.npy", out)
    assert "pass --overwrite to replace it" in result.output and "overwrite=True" not in result.output


def test_an_ilm_does_not_carry_the_heights_statistics():
    import xarray as xr

    z = mountains_and_valleys(24).z
    attrs = {"STATISTICS_MAXIMUM": 1000.0, "STATISTICS_MINIMUM": 0.0, "STATISTICS_MEAN": 412.0,
             "STATISTICS_STDDEV": 200.0, "STATISTICS_VALID_PERCENT": 100.0, "title": "my survey"}
    heights = xr.DataArray(z, dims=("y", "x"), coords={"y": np.arange(24.0)[::-1] * 30, "x": np.arange(24.0) * 30},
                           attrs=attrs)
    ilm = ilmshade.intensity_level_map(heights)
    assert not [k for k in ilm.attrs if k.upper().startswith("STATISTICS")]
    assert ilm.attrs["title"] == "my survey"


# --- the example notebook -------------------------------------------------------------------

def test_the_example_notebook_runs(tmp_path):
    try:
        import nbclient
        import nbformat
    except ImportError:
        nbclient = None
    require(nbclient is not None, "nbclient is not installed (pip install -e '.[test]')")
    from jupyter_client.kernelspec import KernelSpecManager

    require("python3" in KernelSpecManager().find_kernel_specs(), "no python3 kernel (ipykernel)")
    notebook = nbformat.read(ROOT / "docs" / "notebook.ipynb", as_version=4)
    assert all(not cell.get("outputs") for cell in notebook.cells if cell.cell_type == "code")  # kept clean
    nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs)
    first = notebook.cells[1].outputs[0]["data"]
    assert first["text/plain"].startswith("Heightmap(200×200") and "image/png" in first
