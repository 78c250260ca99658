"""``--drape IMAGE`` (issue 26): an image resampled onto the terrain's grid, lit with Lambert × ILM.

The resampling is checked against hand-worked values (a linear ramp is kept exactly by both
averaging and bilinear interpolation, so every grid cell's value is the ramp at its centre),
the renderer and the exported asset against the image's colours times the shading, and every
bad drape against one clear line with nothing written.
"""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from rasterio.transform import from_origin

from ilmshade.errors import RasterReadError
from ilmshade.io.drape import read_drape
from ilmshade.light import Light
from ilmshade.terrain import Heightmap
from test_render_cli import assert_failed_cleanly, require, run

CRS = "EPSG:32633"


def write_image(path, bands, *, west=1000.0, north=2000.0, pixel=1.0, crs=CRS, nodata=None):
    bands = np.asarray(bands)
    with rasterio.open(path, "w", driver="GTiff", width=bands.shape[2], height=bands.shape[1],
                       count=bands.shape[0], dtype=bands.dtype, crs=crs, nodata=nodata,
                       transform=from_origin(west, north, pixel, pixel)) as dst:
        dst.write(bands)
    return path


def terrain(rows=20, cols=30, cell=10.0, z=None):
    """A flat grid of 10 m cells, its north-west corner at (1000, 2000) in UTM 33N."""
    heights = np.zeros((rows, cols)) if z is None else z
    return Heightmap.from_array(heights, transform=from_origin(1000.0, 2000.0, cell, cell), crs=CRS)


def ramp_image(width, height, pixel):
    """Red rising 0.5 a metre east, green 0.4 a metre south, blue 200; pixel centres at (i + ½)·pixel."""
    x = (np.arange(width) + 0.5) * pixel
    y = (np.arange(height) + 0.5) * pixel
    red = np.broadcast_to(0.5 * x[None, :], (height, width))
    green = np.broadcast_to(0.4 * y[:, None], (height, width))
    blue = np.full((height, width), 200.0)
    return np.stack([red, green, blue]).astype(np.float32)


@pytest.mark.parametrize("pixel", [2.5, 20.0], ids=["finer-averaged", "coarser-bilinear"])
def test_the_drape_at_a_cell_is_the_image_at_its_centre(tmp_path, pixel):
    hm = terrain()
    # The image spans 300 × 200 m and 60 m more each way, so no cell is at its edge.
    image = ramp_image(int(420 / pixel), int(320 / pixel), pixel)
    path = write_image(tmp_path / "ramp.tif", image, west=940.0, north=2060.0, pixel=pixel)
    colors = read_drape(path, hm)
    assert colors.shape == (20, 30, 3) and colors.dtype == np.float32
    centre_x = 60.0 + (np.arange(30) + 0.5) * 10.0  # from the image's west edge
    centre_y = 60.0 + (np.arange(20) + 0.5) * 10.0  # from its north edge
    # Float images over 1 are read as 0..255.
    np.testing.assert_allclose(colors[..., 0], np.broadcast_to(0.5 * centre_x / 255, (20, 30)), atol=2e-4)
    np.testing.assert_allclose(colors[..., 1], np.broadcast_to(0.4 * centre_y[:, None] / 255, (20, 30)),
                               atol=2e-4)
    np.testing.assert_allclose(colors[..., 2], 200 / 255, atol=1e-6)


def test_bytes_gray_alpha_and_nodata(tmp_path):
    hm = terrain(rows=4, cols=4)
    gray = np.full((1, 40, 40), 51, np.uint8)
    gray[0, :, :20] = 0  # the west half: the nodata value
    colors = read_drape(write_image(tmp_path / "gray.tif", gray, nodata=0), hm)
    assert np.isnan(colors[:, :2]).all()
    np.testing.assert_allclose(colors[:, 2:], 0.2)  # one band: gray in all three
    rgba = np.zeros((4, 40, 40), np.uint8)
    rgba[0] = 255
    rgba[3, 20:] = 255  # opaque in the south half only
    path = tmp_path / "rgba.tif"
    with rasterio.open(path, "w", driver="GTiff", width=40, height=40, count=4, dtype="uint8", crs=CRS,
                       transform=from_origin(1000, 2000, 1, 1), photometric="RGB", alpha="YES") as dst:
        dst.write(rgba)
    colors = read_drape(path, hm)
    assert np.isnan(colors[:2]).all() and np.allclose(colors[2:], [1.0, 0.0, 0.0])


def test_a_drape_in_another_crs_is_reprojected(tmp_path):
    """A lon/lat image over a UTM grid: each cell takes the colour of the block it falls in."""
    from rasterio.warp import transform_bounds

    hm = terrain(rows=10, cols=10, cell=100.0)
    west, south, east, north = transform_bounds(CRS, "EPSG:4326", 1000.0, 1000.0, 2000.0, 2000.0)
    pad = 0.2 * (east - west)
    blocks = np.zeros((3, 64, 64), np.uint8)
    blocks[0, :, 32:] = 255  # the east half red
    path = tmp_path / "lonlat.tif"
    width = (east - west + 2 * pad) / 64
    with rasterio.open(path, "w", driver="GTiff", width=64, height=64, count=3, dtype="uint8",
                       crs="EPSG:4326", transform=rasterio.transform.from_bounds(
                           west - pad, south - pad, east + pad, north + pad, 64, 64)) as dst:
        dst.write(blocks)
    colors = read_drape(path, hm)
    # The image's middle meridian, in UTM: cells well east of it are red, well west black.
    from rasterio.warp import transform

    middle = (west - pad) + 32 * width
    xs, _ = transform("EPSG:4326", CRS, [middle], [(south + north) / 2])
    centres = 1000.0 + (np.arange(10) + 0.5) * 100.0
    east_cells, west_cells = centres > xs[0] + 150, centres < xs[0] - 150
    assert east_cells.any() and west_cells.any()
    assert np.allclose(colors[:, east_cells, 0], 1.0) and np.allclose(colors[:, west_cells, 0], 0.0)


def test_a_drape_that_does_not_overlap_or_cannot_be_read(tmp_path):
    hm = terrain()
    far = write_image(tmp_path / "far.tif", np.zeros((3, 10, 10), np.uint8), west=9e5)
    with pytest.raises(RasterReadError, match="does not overlap the terrain"):
        read_drape(far, hm)
    junk = tmp_path / "junk.tif"
    junk.write_text("not a raster")
    with pytest.raises(RasterReadError, match="cannot read the drape"):
        read_drape(junk, hm)
    with pytest.raises(RasterReadError, match="cannot read the drape"):
        read_drape(tmp_path / "missing.tif", hm)
    plain = Heightmap.from_array(np.zeros((5, 5)))  # no CRS: a georeferenced image cannot be placed
    with pytest.raises(RasterReadError, match="has a CRS and the terrain has none"):
        read_drape(far, plain)


def test_an_image_without_crs_is_stretched_over_a_terrain_without_one(tmp_path):
    from PIL import Image

    picture = np.zeros((20, 40, 3), np.uint8)
    picture[:, 20:] = (0, 0, 255)
    path = tmp_path / "plain.png"
    Image.fromarray(picture).save(path)
    colors = read_drape(path, Heightmap.from_array(np.zeros((4, 8))))
    assert np.allclose(colors[:, :4], 0.0) and np.allclose(colors[:, 4:], [0.0, 0.0, 1.0])


# --- lit by the shading: the renderer and the export ------------------------------------------

def quadrants():
    """Four colours, one a quadrant of a 40 × 40 m terrain of 1 m cells (north-west first)."""
    colors = np.empty((40, 40, 3), np.float32)
    colors[:20, :20] = (1.0, 0.2, 0.2)
    colors[:20, 20:] = (0.2, 1.0, 0.2)
    colors[20:, :20] = (0.2, 0.2, 1.0)
    colors[20:, 20:] = (0.8, 0.6, 0.4)
    return colors


@pytest.mark.parametrize("lod", [False, True], ids=["full-mesh", "tiles"])
def test_rendered_drape_is_the_image_times_the_shading(lod):
    require("egl")
    from ilmshade.render3d.camera import OrbitCamera
    from ilmshade.render3d.lod import terrain_geometry
    from ilmshade.render3d.offscreen import OffscreenRenderer
    from ilmshade.render3d.scene import Shading

    hm = Heightmap.from_array(np.zeros((40, 40)), cellsize=1.0)
    geometry = terrain_geometry(hm, np.ones((40, 40)), 1.0, lod=lod, tile_size=17 if lod else None)
    size = (200, 200)
    colors = quadrants()
    with OffscreenRenderer(geometry, size, samples=0) as r:
        r.scene.set_drape(colors)
        cam = OrbitCamera.framing(geometry.bounds, 1.0, azimuth=180, elevation=90,
                                  points=geometry.framing_points())
        low = r.render(cam, Shading(Light(altitude=30.0), ilm=False)).astype(float)
        lit = r.render(cam, Shading(Light(altitude=30.0), ilm=True, strength=1.0, ambient=0.5)).astype(float)
    # Flat ground: Lambert = sin 30° = 0.5; the ILM of flat ground is 1. North is up the picture.
    for (row, col), (r0, c0) in (((50, 50), (0, 0)), ((50, 150), (0, 20)), ((150, 50), (20, 0)),
                                 ((150, 150), (20, 20))):
        expected = 255 * colors[r0 + 5, c0 + 5]
        np.testing.assert_allclose(low[row, col], 0.5 * expected, atol=1.5)
        np.testing.assert_allclose(lit[row, col], (0.5 + 0.5 * 0.5) * expected, atol=1.5)


def test_exported_drape_is_the_image_times_the_baked_shading():
    from ilmshade.export.asset import srgb_to_linear, terrain_asset
    from ilmshade.ilm import intensity_level_map
    from ilmshade.light import Light
    from ilmshade.lighting import shade_color

    z = np.add.outer(np.linspace(0, 8, 40), np.sin(np.linspace(0, 6, 40)) * 3)
    hm = Heightmap.from_array(z, cellsize=1.0)
    ilm = intensity_level_map(hm, 8, 5)
    colors = quadrants()
    colors[:5, :5] = np.nan  # no image there: the ramp's colour
    asset = terrain_asset(hm, ilm, light=Light(azimuth=300, altitude=35), drape=colors)
    gray = shade_color(hm, "gray", 300, 35, ilm=ilm)  # the intensity, in three channels
    expected = np.where(np.isfinite(colors), gray * colors, gray).reshape(-1, 3)
    np.testing.assert_allclose(asset.terrain.colors, srgb_to_linear(expected), atol=1e-6)
    assert not np.allclose(asset.terrain.colors[45], srgb_to_linear(gray.reshape(-1, 3)[45]))


# --- the commands: bad drapes fail cleanly ----------------------------------------------------

@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    folder = tmp_path_factory.mktemp("drape")
    z = np.add.outer(np.linspace(0, 40, 30), np.linspace(0, 20, 30)).astype(np.float32)[None]
    return write_image(folder / "dem.tif", z, pixel=10.0)


@pytest.mark.parametrize("command, name", [("render", "v.png"), ("orbit", "t.gif"), ("export", "t.glb")])
def test_commands_refuse_a_bad_drape_with_one_line(dem, tmp_path, command, name):
    far = write_image(tmp_path / "far.tif", np.zeros((3, 10, 10), np.uint8), west=9e5)
    junk = tmp_path / "junk.tif"
    junk.write_text("not a raster")
    out = tmp_path / name
    assert_failed_cleanly(run(command, dem, out, "--drape", far), out, match="does not overlap the terrain")
    assert_failed_cleanly(run(command, dem, out, "--drape", junk), out, match="cannot read the drape")
    out.write_bytes(b"keep")
    assert_failed_cleanly(run(command, dem, out, "--drape", junk, "--overwrite"), match="cannot read the drape")
    assert out.read_bytes() == b"keep"


def test_view_refuses_a_bad_drape_with_one_line(dem, tmp_path):
    require("egl")
    require("moderngl_window")
    far = write_image(tmp_path / "far.tif", np.zeros((3, 10, 10), np.uint8), west=9e5)
    assert_failed_cleanly(run("view", dem, "--window", "headless", "--frames", 1, "--drape", far),
                          match="does not overlap the terrain")


def test_commands_drape_an_image(dem, tmp_path):
    require("egl")
    from PIL import Image

    image = write_image(tmp_path / "ortho.tif", np.stack([np.full((150, 150), 250), np.full((150, 150), 30),
                                                          np.full((150, 150), 30)]).astype(np.uint8), pixel=2.0)
    out = tmp_path / "v.png"
    result = run("render", dem, out, "--drape", image, "--size", 80, 60, "--base", "none", "--background",
                 "white", "-q")
    assert result.exit_code == 0, result.output
    pixels = np.asarray(Image.open(out)).astype(int)
    ground = np.any(pixels < 250, axis=-1)
    assert ground.mean() > 0.2
    assert np.all(pixels[ground][:, 0] >= pixels[ground][:, 1])  # red everywhere on the terrain
    result = run("orbit", dem, tmp_path / "t.gif", "--drape", image, "--frames", 2, "--size", 40, 30, "-q")
    assert result.exit_code == 0, result.output
    result = run("export", dem, tmp_path / "t.glb", "--drape", image, "-q")
    assert result.exit_code == 0, result.output
