"""The finished 3-D look: cast shadows, the ambient term, the solid base, the background, -z chosen.

Pictures are read back and compared with values worked out from the lighting equation
(docs/rendering.md): ``I = level × (ambient + (1 − ambient) × lit × max(0, N·L))``, ``level =
max(0, 1 − s·(1 − ILM))``, times the colour.
"""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from ilmshade.cli import main
from ilmshade.ilm import intensity_level_map
from ilmshade.light import Light
from ilmshade.render3d.camera import OrbitCamera
from ilmshade.render3d.look import EXAGGERATIONS, default_exaggeration, parse_background, terrain_base
from ilmshade.render3d.mesh import terrain_mesh
from ilmshade.render3d.offscreen import OffscreenRenderer, create_context
from ilmshade.render3d.scene import BACKGROUND, Shading
from ilmshade.terrain import Heightmap
from test_render_offscreen import require_egl

SIZE = (200, 200)


@pytest.fixture(scope="module")
def ctx():
    require_egl()
    context = create_context()
    yield context
    context.release()


def wall_terrain():
    """Flat ground 81 × 81 cells of 1 m with a wall 40 m tall, three cells thick, down the middle-east."""
    z = np.zeros((81, 81))
    z[:, 50:53] = 40.0
    return Heightmap.from_array(z, cellsize=1.0)


def pixel_of(camera, mesh, r, c, size=SIZE):
    """Where grid point (r, c) of the mesh lands in the picture: (row, column) of the pixel."""
    cols = mesh.shape[1]
    ndc = camera.project(mesh.positions[[r * cols + c]].astype(np.float64), size[0] / size[1])[0]
    return int((1.0 - ndc[1]) / 2.0 * size[1]), int((ndc[0] + 1.0) / 2.0 * size[0])


def top_down(mesh, size=SIZE):
    return OrbitCamera.framing(mesh.bounds, size[0] / size[1], elevation=90, azimuth=180,
                               points=mesh.framing_points())


def test_ground_behind_a_tall_wall_is_in_shadow_and_keeps_the_ambient_light(ctx):
    hm = wall_terrain()
    mesh = terrain_mesh(hm)
    cam = top_down(mesh)
    low_east = dict(light=Light(azimuth=90.0, altitude=20.0), ilm=False, ambient=0.25)
    with OffscreenRenderer(mesh, SIZE, ctx=ctx, samples=0) as r:
        lit = r.render(cam, Shading(**low_east)).astype(float)
        shadowed = r.render(cam, Shading(**low_east, shadows=True)).astype(float)
    sin20 = np.sin(np.radians(20.0))
    west = pixel_of(cam, mesh, 40, 30)  # 20 m west of the wall: its shadow reaches 110 m
    east = pixel_of(cam, mesh, 40, 70)  # east of it, facing the light
    # Without shadows flat ground gets ambient + (1 - ambient) sin 20° everywhere.
    assert np.allclose(lit[west], 255 * (0.25 + 0.75 * sin20), atol=1.5)
    assert np.allclose(lit[east], 255 * (0.25 + 0.75 * sin20), atol=1.5)
    # With them the west side keeps the ambient share only; the east side is unchanged.
    assert np.allclose(shadowed[west], 255 * 0.25, atol=1.5)
    assert np.allclose(shadowed[east], lit[east], atol=1.5)
    # The wall's own sunlit east face and top are not shadowed by themselves (no acne).
    top = pixel_of(cam, mesh, 40, 51)
    assert np.allclose(shadowed[top], lit[top], atol=1.5)


def test_in_shadow_the_ilm_darkens_the_ambient_light(ctx):
    """At the wall's foot, in its shadow: ambient × level × colour, level from the ILM."""
    hm = wall_terrain()
    ilm = intensity_level_map(hm, 8, 10)
    mesh = terrain_mesh(hm, ilm)
    cam = top_down(mesh)
    shading = Shading(Light(azimuth=90.0, altitude=20.0), ambient=0.4, strength=1.0, shadows=True)
    with OffscreenRenderer(mesh, SIZE, ctx=ctx, samples=0) as r:
        picture = r.render(cam, shading).astype(float)
    for c in (44, 46, 48):  # 2-6 m west of the wall: the ILM is well below 1 there
        row, col = pixel_of(cam, mesh, 40, c)
        # The pixel lies between grid points c - 1 .. c + 1 (the ILM is the same along the wall).
        expected = 255 * 0.4 * ilm[40, c - 1:c + 2]
        assert ilm[40, c] < 0.9
        assert expected.min() - 1.5 <= picture[row, col, 0] <= expected.max() + 1.5, (c, picture[row, col])


def test_full_ambient_lights_every_slope_alike(ctx):
    """ambient = 1: the direct light does not matter; Lambert alone gives white everywhere."""
    hm = wall_terrain()
    mesh = terrain_mesh(hm)
    cam = OrbitCamera.framing(mesh.bounds, 1.0, elevation=35, azimuth=200, points=mesh.framing_points())
    with OffscreenRenderer(mesh, SIZE, ctx=ctx, samples=0) as r:
        picture = r.render(cam, Shading(Light(altitude=10), ilm=False, ambient=1.0, shadows=True))
    sky = np.all(np.abs(picture.astype(int) - [round(255 * c) for c in BACKGROUND]) <= 1, axis=-1)
    assert (~sky).mean() > 0.2 and np.all(picture[~sky] >= 254)


def test_the_base_lies_below_the_lowest_point_and_shows_under_the_terrain(ctx):
    z = np.add.outer(np.linspace(0, 20, 60), np.linspace(0, 10, 80))
    z[20:30, 30:40] = np.nan  # a hole inside: the base has no walls there
    hm = Heightmap.from_array(z, cellsize=1.0)
    base = terrain_base(hm, 2.0)
    assert base.floor < 2.0 * np.nanmin(z)
    mesh = terrain_mesh(hm, None, 2.0)
    # The walls hang from the grid's outer ring only: their tops are the ring's points.
    tops = base.positions[base.top >= 0]
    assert np.isclose(tops[:, 2].max(), 2.0 * 30) and np.isclose(tops[:, 2][tops[:, 2] > base.floor].min(), 0.0)
    cam = OrbitCamera.framing(np.vstack([mesh.bounds[0] - [0, 0, 20], mesh.bounds[1]]), 1.0, elevation=15,
                              azimuth=200)
    with OffscreenRenderer(mesh, SIZE, ctx=ctx, samples=0) as r:
        bare = r.render(cam, Shading(Light(altitude=60))).astype(int)
        r.scene.set_base(base, (1.0, 0.0, 0.0))
        based = r.render(cam, Shading(Light(altitude=60))).astype(int)
    changed = np.any(based != bare, axis=-1)
    reddish = (based[..., 0] > 60) & (based[..., 1] < 10) & (based[..., 2] < 10)
    assert changed.sum() > 500 and np.array_equal(changed, changed & reddish)  # only the base changed
    # The base shows below the terrain: under the lowest row of terrain pixels there is base.
    ground_rows = np.nonzero(np.any(~np.all(np.abs(bare - [round(255 * c) for c in BACKGROUND]) <= 1, axis=-1),
                                    axis=1))[0]
    base_rows = np.nonzero(reddish.any(axis=1))[0]
    assert base_rows.max() > ground_rows.max()


def test_a_gradient_background_runs_from_top_to_bottom_behind_the_terrain(ctx):
    mesh = terrain_mesh(np.zeros((20, 20)))
    top, bottom = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    cam = OrbitCamera.framing(mesh.bounds, 1.0, elevation=90).zoom(3.0)  # small in the middle
    with OffscreenRenderer(mesh, (64, 64), ctx=ctx, samples=4, background=(top, bottom)) as r:
        picture = r.render(cam, Shading(Light(altitude=90), ilm=False)).astype(int)
    # Pixel centres: the top row is 0.5/64 of the way down, the bottom row 63.5/64.
    assert np.abs(picture[0, 0] - [255, 0, 0]).max() <= 3 and np.abs(picture[-1, 0] - [0, 0, 255]).max() <= 3
    assert abs(picture[32, 0, 0] - 127) <= 3 and abs(picture[32, 0, 2] - 127) <= 3
    assert np.all(np.diff(picture[:, 0, 0]) <= 0) and np.all(np.diff(picture[:, 0, 2]) >= 0)
    assert picture[32, 32].tolist() == [255, 255, 255]  # the terrain, drawn over it
    assert parse_background("#ff0000,blue") == (top, bottom)


@pytest.mark.parametrize("relief, extent, expected", [
    (70.0, 1000.0, 2.0),      # 1 m lidar of a lowland: flat at z = 1
    (840.0, 30000.0, 5.0),    # 0.028: 0.15 / 0.028 = 5.4, nearest in ratio is 5
    (1000.0, 6000.0, 1.0),    # mountains: already 17 %, never flattened
    (1.0, 100000.0, 10.0),    # at most 10
    (0.0, 1000.0, 1.0),       # flat: 1
])
def test_the_exaggeration_chosen_from_relief_and_extent(relief, extent, expected):
    n = 101
    z = np.outer(np.linspace(0.0, relief, n), np.ones(n))
    z_factor, why = default_exaggeration(Heightmap.from_array(z, cellsize=extent / (n - 1)))
    assert z_factor == expected and z_factor in EXAGGERATIONS
    assert f"over {extent:,.0f} m" in why


def test_render_defaults_and_the_paper_look_on_request(tmp_path, ctx):
    """The defaults say what they chose; with every extra off, the CLI draws what Shading() draws."""
    z = np.outer(np.linspace(0.0, 70.0, 101), np.ones(101)) + np.random.default_rng(1).normal(0, 1, (101, 101))
    dem = tmp_path / "lowland.npy"
    np.save(dem, z)
    out = tmp_path / "view.png"
    result = CliRunner().invoke(main, ["render", str(dem), str(out), "--cellsize", "10", "10", "--size", "96",
                                       "72", "-L", "5"])
    assert result.exit_code == 0, result.output
    assert "z 2 (auto: relief" in result.output and "shadows, ambient 0.25, base" in result.output
    sky = "#" + "".join(f"{round(255 * c):02x}" for c in BACKGROUND)
    paper = tmp_path / "paper.png"
    result = CliRunner().invoke(main, ["render", str(dem), str(paper),
                                       "--cellsize", "10", "10", "--size", "96", "72", "-L", "5", "-z", "1",
                                       "--no-shadows", "--ambient", "0", "--base", "none", "--background", sky,
                                       "--contrast", "none", "--strength", "1", "--rule", "height", "-q"])
    assert result.exit_code == 0, result.output
    hm = Heightmap.from_array(z, cellsize=10.0)
    from ilmshade.render3d.lod import terrain_geometry

    with OffscreenRenderer(terrain_geometry(hm, intensity_level_map(hm, 8, 5), viewport=(96, 72)), (96, 72),
                           ctx=ctx) as r:
        expected = r.render(r.default_camera(), Shading())
    assert np.array_equal(np.asarray(Image.open(paper)), expected)


def test_bad_look_options_fail_cleanly(tmp_path):
    dem = tmp_path / "d.npy"
    np.save(dem, np.zeros((10, 10)))
    for option, value, message in (("--base", "mud-ish", "is not a colour"), ("--background", "a,b,c", "TOP,BOTTOM"),
                                   ("--ambient", "1.5", "1.5")):
        out = tmp_path / "x.png"
        result = CliRunner().invoke(main, ["render", str(dem), str(out), option, value])
        assert result.exit_code == 2 and message in result.output, result.output
        assert not out.exists()  # refused before anything is read or drawn


def ditched_fields():
    """Flat fields 513 × 513 cells of 1 m with ditches 3 m deep every 64 cells, and a block 20 m tall.

    Every vertex of the coarse levels (every 64th point and coarser) lies in a ditch, so a tile drawn
    at a coarse level lies 3 m below the fields: the lidar tile's flat fields between ditches and
    roads, made plain. The block, its foot at cells 280..290, is a real occluder.
    """
    z = np.zeros((513, 513))
    z[::64, :] = -3.0
    z[:, ::64] = -3.0
    z[280:291, 280:291] = 20.0
    return Heightmap.from_array(z, cellsize=1.0)


@pytest.mark.parametrize("altitude", [10.0, 25.0])
def test_flat_fields_of_coarse_tiles_are_not_in_their_own_shadow(ctx, altitude):
    """Issue 26: away from real occluders, shadows on leave flat ground as it is, to 2 levels."""
    from ilmshade.render3d.lod import LodTerrain, terrain_geometry

    hm = ditched_fields()
    size = (400, 300)
    geometry = terrain_geometry(hm, None, 1.0, lod=True, viewport=size)
    assert isinstance(geometry, LodTerrain) and geometry.errors[:, -1].min() >= 3.0
    low = dict(light=Light(azimuth=315.0, altitude=altitude), ilm=False, ambient=0.25)
    with OffscreenRenderer(geometry, size, ctx=ctx, samples=0) as r:
        cam = r.default_camera(azimuth=160.0)
        lit = r.render(cam, Shading(**low)).astype(int)
        shadowed = r.render(cam, Shading(**low, shadows=True)).astype(int)
    mesh = terrain_mesh(hm, triangles=False)
    rows, cols = np.mgrid[0:513, 0:513]
    from_ditch = np.minimum(np.minimum(rows % 64, 64 - rows % 64), np.minimum(cols % 64, 64 - cols % 64))
    # The block, what it hides from the camera, and its shadow (113 m long under a sun 10° up).
    block_and_shadow = (rows >= 200) & (rows < 420) & (cols >= 200) & (cols < 420)
    field = (from_ditch >= 12) & ~block_and_shadow
    where = [pixel_of(cam, mesh, r, c, size) for r, c in zip(rows[field][::7], cols[field][::7])]
    pix = np.array([p for p in where if 0 <= p[0] < size[1] and 0 <= p[1] < size[0]])
    assert len(pix) > 10_000
    darker = lit[pix[:, 0], pix[:, 1], 0] - shadowed[pix[:, 0], pix[:, 1], 0]
    assert darker.max() <= 2, f"{(darker > 2).sum()} of {len(pix)} field pixels darker, by up to {darker.max()}"
    # The block still casts its shadow on the fields south-east of it: the ambient share only.
    foot = pixel_of(cam, mesh, 296, 296, size)
    assert lit[foot][0] > 255 * 0.25 + 20
    assert abs(shadowed[foot][0] - 255 * 0.25) <= 2
