"""The headless renderer (EGL; Mesa's llvmpipe without a GPU), checked by pixel statistics.

Known scenes: a flat plane (background around it, sin(altitude) on it), a
plane facing west (lit from the west, dark from the east), a plateau in one
corner (north at the top, east on the right), a pit (darker with the ILM
than without; identical when the ILM is all ones), a hole (background shows
through, its rim lit), and the tiled path (no cracks between levels).

Under CI (``CI=true``) a missing EGL fails these tests; elsewhere they are
skipped with the reason.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import require
from ilmshade.color import ColorRamp
from ilmshade.datasets import mountains_and_valleys
from ilmshade.ilm import intensity_level_map
from ilmshade.light import Light
from ilmshade.render3d import scene as scene_module
from ilmshade.render3d.camera import OrbitCamera
from ilmshade.render3d.lod import terrain_geometry
from ilmshade.render3d.mesh import terrain_mesh
from ilmshade.render3d.offscreen import (
    OffscreenRenderer,
    RenderContextError,
    create_context,
    headless_unavailable,
    render_offscreen,
)
from ilmshade.render3d.scene import BACKGROUND, Shading
from ilmshade.terrain import Heightmap

SKY = tuple(round(255 * c) for c in BACKGROUND)


def require_egl():
    """Skip (or, under CI, fail) when no headless OpenGL context can be made."""
    reason = headless_unavailable()
    require(not reason, f"headless rendering is unavailable: {reason}")


@pytest.fixture(scope="module")
def ctx():
    require_egl()
    context = create_context()
    yield context
    context.release()


def top_down(geometry, size, zoom=1.0):
    """Straight down from above, north up, the whole terrain in view (zoom < 1: closer)."""
    w, h = size
    cam = OrbitCamera.framing(geometry.bounds, w / h, azimuth=180, elevation=90,
                              points=geometry.framing_points())
    return cam.zoom(zoom) if zoom != 1.0 else cam


def is_sky(pixels):
    return np.all(np.abs(pixels.astype(int) - SKY) <= 1, axis=-1)


def render(ctx, geometry, camera=None, shading=Shading(), size=(64, 48), **kwargs):
    kwargs.setdefault("samples", 0)
    with OffscreenRenderer(geometry, size, ctx=ctx, **kwargs) as r:
        return r.render(camera or top_down(geometry, size), shading)


# --------------------------------------------------------------------------------------------

def test_flat_plane_sky_around_and_sin_altitude_on_it(ctx):
    geometry = terrain_mesh(np.zeros((9, 9)), cellsize=10.0)
    picture = render(ctx, geometry, shading=Shading(Light(altitude=30)))
    assert picture.shape == (48, 64, 3) and picture.dtype == np.uint8
    # The square plane fills the middle; the sides of the 4:3 picture are sky.
    assert is_sky(picture[:, :4]).all() and is_sky(picture[:, -4:]).all()
    middle = picture[8:40, 16:48].astype(int)
    assert np.all(np.abs(middle - round(255 * math.sin(math.radians(30)))) <= 1)
    overhead = render(ctx, geometry, shading=Shading(Light(altitude=90)))
    assert np.all(overhead[8:40, 16:48] >= 254)


def test_lit_from_the_side_the_light_comes_from(ctx):
    # Rises 1 m per 1 m towards the east: a 45° slope facing west.
    geometry = terrain_mesh(np.tile(np.arange(12.0), (12, 1)))
    cam = top_down(geometry, (64, 48))
    middle = (slice(16, 32), slice(26, 38))
    west = render(ctx, geometry, cam, Shading(Light(azimuth=270, altitude=45)))[middle]
    east = render(ctx, geometry, cam, Shading(Light(azimuth=90, altitude=45)))[middle]
    south = render(ctx, geometry, cam, Shading(Light(azimuth=180, altitude=45)))[middle]
    assert np.all(west >= 254)  # square on: N·L = 1
    assert np.all(east <= 1)  # from behind: max(0, N·L) = 0
    assert np.all(np.abs(south.astype(int) - 128) <= 1)  # cos 60° = 0.5


def test_north_is_up_and_east_is_right(ctx):
    z = np.zeros((20, 20))
    z[:6, :6] = 5.0  # a plateau in the north-west corner
    ramp = ColorRamp([(0, (255, 0, 0)), (5, (0, 0, 255))])  # low red, high blue
    geometry = terrain_mesh(Heightmap.from_array(z, cellsize=1.0))
    from_south = render(ctx, geometry, shading=Shading(Light(altitude=90)), color=ramp, size=(60, 60))
    blue = (from_south[..., 2] > 200) & (from_south[..., 0] < 50)
    rows, cols = np.nonzero(blue)
    assert rows.mean() < 25 and cols.mean() < 25  # upper left
    cam = OrbitCamera.framing(geometry.bounds, 1.0, azimuth=0, elevation=90)  # from the north
    from_north = render(ctx, geometry, cam, Shading(Light(altitude=90)), color=ramp, size=(60, 60))
    rows, cols = np.nonzero((from_north[..., 2] > 200) & (from_north[..., 0] < 50))
    assert rows.mean() > 35 and cols.mean() > 35  # turned round: lower right


def pit_terrain():
    z = np.zeros((21, 21))
    yy, xx = np.mgrid[0:21, 0:21]
    z -= 6.0 * np.exp(-((yy - 10) ** 2 + (xx - 10) ** 2) / 8.0)
    return Heightmap.from_array(z, cellsize=1.0)


def test_a_pit_is_darker_with_the_ilm(ctx):
    hm = pit_terrain()
    ilm = intensity_level_map(hm, 8, 5)
    geometry = terrain_mesh(hm, ilm)
    cam = top_down(geometry, (64, 64))
    light = dict(light=Light(azimuth=315, altitude=90))
    off = render(ctx, geometry, cam, Shading(ilm=False, **light), size=(64, 64)).astype(int)
    on = render(ctx, geometry, cam, Shading(ilm=True, **light), size=(64, 64)).astype(int)
    half = render(ctx, geometry, cam, Shading(ilm=True, strength=0.5, **light), size=(64, 64)).astype(int)
    centre = (slice(28, 36), slice(28, 36))
    assert on[centre].mean() < off[centre].mean() - 40  # the floor of the pit
    # Strength 1/2 is half-way: I_L × (1 − s·(1 − ILM)) is linear in s.
    assert np.all(np.abs(half - (on + off) / 2) <= 1)
    # On the flat ground far from the pit nothing is higher: ILM = 1, no change.
    corner = (slice(4, 10), slice(4, 10))
    assert np.array_equal(on[corner], off[corner])
    assert np.all(on <= off)  # the ILM only darkens


def test_an_ilm_of_ones_changes_nothing(ctx):
    hm = mountains_and_valleys(40)
    geometry = terrain_mesh(hm, np.ones(hm.shape), z_factor=1.5)
    cam = OrbitCamera.framing(geometry.bounds, 4 / 3, points=geometry.framing_points())
    off = render(ctx, geometry, cam, Shading(ilm=False), samples=4)
    on = render(ctx, geometry, cam, Shading(ilm=True), samples=4)
    assert np.array_equal(on, off)
    assert not is_sky(on).all() and is_sky(on[0]).all()  # sky along the top edge


def test_the_shader_stretches_the_darkening_as_the_2d_path_does(ctx):
    """Lambert × max(0, 1 − s·stretch(ILM)) in the shader equals ilmshade.lighting.combine's."""
    from ilmshade.lighting import combine

    flat = np.zeros((9, 9))
    cam = top_down(terrain_mesh(flat, cellsize=10.0), (64, 48))
    middle = (slice(12, 36), slice(20, 44))
    for level in (1.0, 0.96, 0.9, 0.8, 0.55):
        geometry = terrain_mesh(flat, np.full(flat.shape, level), cellsize=10.0)
        for strength, stretch in ((0.85, (0.05, 0.3)), (2.0, (0.05, 0.3)), (1.0, None)):
            picture = render(ctx, geometry, cam, Shading(Light(altitude=90), strength=strength,
                                                         contrast=stretch))[middle].astype(int)
            want = combine([1.0], [level], strength, stretch or "none")[0]
            assert np.all(np.abs(picture - 255 * want) <= 1), (level, strength, stretch)


def test_a_hole_shows_the_sky_and_its_rim_is_lit(ctx):
    z = np.zeros((21, 21))
    z[8:13, 8:13] = np.nan
    geometry = terrain_mesh(Heightmap.from_array(z, cellsize=1.0))
    picture = render(ctx, geometry, shading=Shading(Light(altitude=90)), size=(64, 64))
    assert is_sky(picture[30:34, 30:34]).all()
    ground = ~is_sky(picture)
    assert ground.sum() > 0.5 * 64 * 64
    # No dark shading holes around it: all the ground is fully lit (flat, overhead light).
    assert np.all(picture[ground] >= 250)


def test_new_ilm_upload_and_frame_time(ctx):
    hm = pit_terrain()
    plain = terrain_mesh(hm)
    deep = terrain_mesh(hm, intensity_level_map(hm, 8, 5))
    with OffscreenRenderer(plain, (48, 48), ctx=ctx, samples=0) as r:
        cam = r.default_camera(elevation=90)
        before = r.render(cam, Shading(Light(altitude=90)))
        r.scene.set_geometry(deep, fields=("ilm",))
        after = r.render(cam, Shading(Light(altitude=90)))
        assert after[24, 24].mean() < before[24, 24].mean() - 40
        times = r.frame_time(cam, Shading(), frames=3, warmup=1)
        assert times.shape == (3,) and np.all(times > 0)
        assert r.scene.stats.triangles == plain.triangle_count


def test_tiled_path_matches_the_full_mesh_and_has_no_cracks(ctx, monkeypatch):
    hm = mountains_and_valleys(65)
    ilm = intensity_level_map(hm, 8, 3)
    full = terrain_geometry(hm, ilm)
    tiled = terrain_geometry(hm, ilm, lod=True, tile_size=17)
    size = (160, 120)
    cam = OrbitCamera.framing(full.bounds, 4 / 3, points=full.framing_points())
    with OffscreenRenderer(tiled, size, ctx=ctx, samples=0, lod_tolerance=1e-6) as r:
        fine = r.render(cam, Shading())
        assert r.scene.stats.tiles == 16 and r.scene.stats.triangles == full.triangle_count
        coarse = OffscreenRenderer(tiled, size, ctx=ctx, samples=0, lod_tolerance=3.0)
        with coarse:
            rough = coarse.render(cam, Shading())
            assert coarse.scene.stats.triangles < full.triangle_count / 2
    reference = render(ctx, full, cam, size=size).astype(int)
    # At level 0 the same triangles; the tiles shade from a filtered texture of the same
    # normals and ILM rather than from the vertices, so pixels differ a little.
    diff = np.abs(fine.astype(int) - reference)
    assert diff.mean() < 1.5 and np.percentile(diff, 95) <= 4
    assert np.abs(rough.astype(int) - reference).mean() < 4

    # Neighbours at very different levels (a checkerboard of 0 and 4): seen from above and
    # close, every pixel must be terrain; a crack would show the sky.
    checker = np.indices((4, 4)).sum(axis=0).ravel() % 2 * 4
    monkeypatch.setattr(scene_module, "select_levels", lambda lod, *a, **k: checker.copy())
    close = top_down(tiled, (64, 64), zoom=0.6)
    mixed = render(ctx, tiled, close, Shading(Light(altitude=90)), size=(64, 64))
    assert not is_sky(mixed).any()
    assert not is_sky(render(ctx, full, close, Shading(Light(altitude=90)), size=(64, 64))).any()


def test_tiled_path_keeps_holes_and_updates_the_ilm(ctx):
    hm = pit_terrain()
    z = hm.z.copy()
    z[2:5, 14:18] = np.nan
    holed = Heightmap.from_array(z, cellsize=1.0)
    tiled = terrain_geometry(holed, None, lod=True, tile_size=9)
    cam = top_down(tiled, (64, 64))
    with OffscreenRenderer(tiled, (64, 64), ctx=ctx, samples=0, lod_tolerance=1e-6) as r:
        plain = r.render(cam, Shading(Light(altitude=90)))
        r.scene.set_geometry(terrain_geometry(holed, intensity_level_map(holed, 8, 5), lod=True,
                                              tile_size=9), fields=("ilm",))
        deep = r.render(cam, Shading(Light(altitude=90)))
    full = render(ctx, terrain_mesh(holed), cam, Shading(Light(altitude=90)), size=(64, 64))
    # The same hole, nothing else missing. The full mesh leaves out every triangle that touches
    # a nodata point; the tiles cut the hole where the shading texture's coverage falls below
    # one half, halfway between the points with and without data: within the full mesh's hole,
    # and more than its nodata cells' share of it (3×4 of the 5×6 squares).
    open_sky = is_sky(render(ctx, terrain_mesh(hm), cam, Shading(Light(altitude=90)), size=(64, 64)))
    assert np.array_equal(is_sky(plain) & open_sky, open_sky)  # the terrain's own edges alike
    assert np.array_equal(is_sky(plain) & ~open_sky, is_sky(plain) & is_sky(full) & ~open_sky)
    tiled_hole, full_hole = is_sky(plain) & ~open_sky, is_sky(full) & ~open_sky
    assert 12 / 30 * full_hole.sum() < tiled_hole.sum() < full_hole.sum()
    rows, cols = np.nonzero(tiled_hole)  # one hole: a compact box
    assert tiled_hole[rows.min():rows.max() + 1, cols.min():cols.max() + 1].mean() > 0.8
    assert deep[32, 32].mean() < plain[32, 32].mean() - 40  # the pit, from the new ILM texture


def test_coarse_tiles_keep_holes_and_the_grid_edge_without_dark_seams(ctx):
    """Tiles drawn at their coarsest level over nodata cells and past the grid's edge.

    A flat plane of 150×150 points (tiles of 33: the last row and column of tiles run past the
    grid) with scattered single nodata cells, lit from overhead: every pixel drawn is fully lit
    (no dark seam from nodata or the points beyond the edge), the terrain's outline is the full
    mesh's, and the holes are cut out where the nodata cells are.
    """
    z = np.zeros((150, 150))
    rng = np.random.default_rng(3)
    cells = rng.integers(5, 145, size=(12, 2))
    z[cells[:, 0], cells[:, 1]] = np.nan
    hm = Heightmap.from_array(z, cellsize=1.0)
    tiled = terrain_geometry(hm, None, lod=True, tile_size=33)
    assert tiled.tiles[-1].inside == (150 - 4 * 32, 150 - 4 * 32)
    cam = top_down(tiled, (300, 300))
    with OffscreenRenderer(tiled, (300, 300), ctx=ctx, samples=0, lod_tolerance=1e6) as r:
        coarse = r.render(cam, Shading(Light(altitude=90)))
        assert r.scene.stats.triangles == 2 * len(tiled.tiles)  # every tile at its coarsest level
    full = render(ctx, terrain_mesh(hm), cam, Shading(Light(altitude=90)), size=(300, 300))
    outline = render(ctx, terrain_mesh(Heightmap.from_array(np.zeros((150, 150)), cellsize=1.0)), cam,
                     Shading(Light(altitude=90)), size=(300, 300))
    ground = ~is_sky(coarse)
    assert np.all(coarse[ground] >= 254)  # nothing dark anywhere
    assert np.array_equal(is_sky(coarse) & is_sky(outline), is_sky(outline))  # not past the edge
    assert (~is_sky(outline) & is_sky(coarse) & ~is_sky(full)).sum() == 0  # holes only where the mesh's are
    holes = is_sky(coarse) & ~is_sky(outline)
    assert 12 <= holes.sum() <= 12 * 4 * 4  # each nodata cell leaves a hole of about its own size


def test_lod_auto_is_close_to_full_detail_on_a_2000_square_terrain(ctx):
    """The default (tiles chosen from the screen) against every grid point, 400×300 pixels.

    Measured: a mean difference of 2.2 levels, 95% of pixels within 10 (the full mesh, 8 million
    triangles for 120,000 pixels, speckles where the tiles' filtered shading does not).
    """
    from ilmshade.render3d.lod import LodTerrain

    hm = mountains_and_valleys(2000, seed=5)
    ilm = intensity_level_map(hm, 8, 10)
    auto = terrain_geometry(hm, ilm, viewport=(400, 300))
    assert isinstance(auto, LodTerrain)
    full = terrain_geometry(hm, ilm, lod=False)
    with OffscreenRenderer(auto, (400, 300), ctx=ctx, samples=4) as r:
        cam = r.default_camera()
        tiled = r.render(cam, Shading()).astype(int)
        assert r.scene.stats.triangles < 400 * 300
    detailed = render(ctx, full, cam, Shading(), size=(400, 300), samples=4).astype(int)
    diff = np.abs(tiled - detailed)
    assert diff.mean() < 4 and np.percentile(diff, 95) <= 16


def test_render_offscreen_in_one_call_with_its_own_context():
    require_egl()
    picture = render_offscreen(terrain_mesh(mountains_and_valleys(24)), size=(40, 30), samples=2,
                               color="hypsometric")
    assert picture.shape == (30, 40, 3)
    assert not is_sky(picture).all()


def test_bad_settings_are_refused(ctx):
    geometry = terrain_mesh(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="altitude"):
        Light(altitude=91)  # the light is checked as it is made
    with pytest.raises(ValueError, match="strength"):
        Shading(strength=-1)
    with pytest.raises(ValueError, match="contrast"):
        Shading(contrast=(0.5, 0.2))
    with pytest.raises(ValueError, match="size"):
        OffscreenRenderer(geometry, (0, 10), ctx=ctx)
    with pytest.raises(TypeError, match="geometry"):
        OffscreenRenderer(np.zeros((3, 3)), (8, 8), ctx=ctx)


def test_no_egl_is_one_clear_line(monkeypatch):
    require_egl()
    monkeypatch.setenv("GLCONTEXT_LINUX_LIBEGL", "/nonexistent/libEGL.so.1")
    with pytest.raises(RenderContextError) as info:
        create_context()
    message = str(info.value)
    assert "\n" not in message and "EGL" in message and "apt-get install libegl1" in message


def test_table_2_benchmark_runs_on_small_meshes():
    require_egl()
    from ilmshade.render3d.benchmark import PAPER_TABLE_2, table_2

    lines = []
    report, info, rows = table_2(sides=(100,), lod_sides=(33,), frames=2, warmup=1, size=(64, 48),
                                 echo=lines.append)
    assert [r["n"] for r in rows] == [10_000, 33 * 33] and rows[1]["lod"] and len(lines) == 2
    assert all(r["frame_off_ms"] > 0 and r["frame_on_ms"] > 0 for r in rows)
    assert "| 10,000 | 19,602 |" in report and "62 / 63" in report and PAPER_TABLE_2[10_000] == (62, 63)
    assert info["cores"] and info["renderer"] and info["date"]
