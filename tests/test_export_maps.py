"""``ilmshade export IN OUT.png``: a game engine's terrain maps, held to the input.

The PNG's bit depth is read from its IHDR chunk (not through Pillow); the JSON's
extent and scale are compared with the GeoTIFF's own transform; the heights,
ILM and shading decoded from the maps with what the library computes.
"""

from __future__ import annotations

import json
import struct

import numpy as np
import rasterio
from affine import Affine
from PIL import Image
from rasterio.crs import CRS

import ilmshade
from ilmshade.datasets import mountains_and_valleys
from ilmshade.encoding import intensity_to_byte
from test_export import run
from test_render_cli import assert_failed_cleanly

ROWS, COLS, CELL = 36, 30, 20.0


def png_header(path):
    """(width, height, bit depth, colour type) from the IHDR chunk."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    width, height, depth, kind = struct.unpack(">IIBB", data[16:26])
    return width, height, depth, kind


def utm_dem(folder):
    z = mountains_and_valleys((ROWS, COLS), seed=2).z.copy() + 300.0
    z[10:14, 8:12] = np.nan
    path = folder / "utm.tif"
    transform = Affine(CELL, 0.0, 500000.0, 0.0, -CELL, 6000000.0)
    with rasterio.open(path, "w", driver="GTiff", width=COLS, height=ROWS, count=1, dtype="float32",
                       crs=CRS.from_epsg(32633), transform=transform, nodata=-9999.0) as dst:
        dst.write(np.where(np.isnan(z), -9999.0, z).astype(np.float32), 1)
    return path


def test_the_maps_are_16_bit_and_their_json_is_the_inputs_extent_and_scale(tmp_path):
    dem = utm_dem(tmp_path)
    out = tmp_path / "terrain.png"
    result = run("export", dem, out, "-L", 3, "-z", 1.5)
    assert result.exit_code == 0, result.output
    assert "(+ .raw, .shading.png, .ilm.png, .json)" in result.output and "z 1.5" in result.output
    assert png_header(out) == (COLS, ROWS, 16, 0)  # 16-bit gray
    assert png_header(tmp_path / "terrain.ilm.png") == (COLS, ROWS, 16, 0)
    assert png_header(tmp_path / "terrain.shading.png") == (COLS, ROWS, 8, 2)  # 8-bit RGB
    doc = json.loads((tmp_path / "terrain.json").read_text())

    with rasterio.open(dem) as src:
        z = src.read(1, masked=True).filled(np.nan).astype(np.float64)
        bounds, transform = src.bounds, src.transform
    low, high = float(np.nanmin(z)), float(np.nanmax(z))
    assert doc["size"] == {"columns": COLS, "rows": ROWS}
    assert (doc["extent"]["x"], doc["extent"]["z"]) == ((COLS - 1) * CELL, (ROWS - 1) * CELL)
    assert doc["extent"]["y"] == high - low
    assert (doc["scale"]["x"], doc["scale"]["z"]) == (transform.a, -transform.e) == (CELL, CELL)
    assert doc["scale"]["y"] == (high - low) / 65535
    assert (doc["height"]["min"], doc["height"]["max"]) == (low, high)
    assert doc["georeference"]["epsg"] == 32633 and doc["georeference"]["bounds"] == list(bounds)
    assert doc["z_factor"] == 1.5 and doc["importers"]["unity"]["terrain_size"][1] == 1.5 * (high - low)

    # The heights, from the gray levels and the JSON alone.
    with Image.open(out) as im:
        gray = np.asarray(im, dtype=np.float64)
    back = doc["height"]["min"] + gray / 65535 * doc["height"]["range"]
    data = ~np.isnan(z)
    assert np.abs(back[data] - z[data]).max() <= doc["scale"]["y"] / 2 + 1e-9
    assert (gray[~data] == 0).all()
    raw = np.frombuffer((tmp_path / "terrain.raw").read_bytes(), "<u2").reshape(ROWS, COLS)
    np.testing.assert_array_equal(raw, gray)
    # ilmshade reads its own heightmap back (the range is in the PNG).
    np.testing.assert_allclose(ilmshade.read_heightmap(out).z[data], z[data], atol=doc["scale"]["y"])

    hm = ilmshade.read_heightmap(dem)
    ilm = ilmshade.intensity_level_map(hm, z_factor=1.5, levels=3, rule="angle")
    with Image.open(tmp_path / "terrain.ilm.png") as im:
        np.testing.assert_array_equal(np.asarray(im)[data], np.rint(ilm[data] * 65535))
    shaded = ilmshade.shade_color(hm, "gray", z_factor=1.5, levels=3, rule="angle", contrast="auto", strength=0.85)
    with Image.open(tmp_path / "terrain.shading.png") as im:
        np.testing.assert_array_equal(np.asarray(im.convert("RGB")), intensity_to_byte(shaded))


def test_maps_refuse_mesh_options_and_existing_companions(tmp_path):
    dem = utm_dem(tmp_path)
    out = tmp_path / "maps.png"
    assert_failed_cleanly(run("export", dem, out, "--base"), out, match="--base is for a mesh")
    assert_failed_cleanly(run("export", dem, out, "--float"), out, match="--float is for a mesh")
    (tmp_path / "maps.json").write_text("mine")
    assert_failed_cleanly(run("export", dem, out), out, match="maps.json exists")
    assert (tmp_path / "maps.json").read_text() == "mine"
    assert not (tmp_path / "maps.raw").exists() and not (tmp_path / "maps.ilm.png").exists()
    result = run("export", dem, out, "--overwrite", "-q", "-L", 3)
    assert result.exit_code == 0 and result.output == "", result.output
    assert json.loads((tmp_path / "maps.json").read_text())["format"] == "ilmshade terrain maps 1"


def test_a_failed_write_leaves_no_map(tmp_path, monkeypatch):
    from ilmshade.io import png

    dem = utm_dem(tmp_path)
    out = tmp_path / "half.png"
    real = png.write
    calls = []

    def failing(path, array, **kwargs):
        calls.append(path)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        real(path, array, **kwargs)

    monkeypatch.setattr(png, "write", failing)
    assert_failed_cleanly(run("export", dem, out, "-L", 3), out, match="No space left")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["utm.tif"]
