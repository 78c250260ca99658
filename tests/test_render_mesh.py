"""The 3-D mesh, the orbit camera and the tiled level of detail: plain numpy, no OpenGL.

Hand-worked values: Horn's normal of the corner of a one-cell peak, the
triangles of a 2×3 grid, the positions of a geographic grid, the fans of
a stitched tile edge.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ilmshade.datasets import mountains_and_valleys
from ilmshade.kernels.horn import horn_gradient, lambert_from_gradient, light_vector
from ilmshade.light import Light
from ilmshade.lighting import lambert
from ilmshade.render3d.camera import OrbitCamera
from ilmshade.render3d.lod import (
    LOD_POINTS,
    auto_tile_size,
    geometric_errors,
    level_indices,
    lod_terrain,
    select_levels,
    terrain_geometry,
    variant_keys,
    visible_tiles,
)
from ilmshade.render3d.mesh import grid_triangles, terrain_mesh
from ilmshade.terrain import Heightmap


def signed_areas(positions, triangles):
    """Twice the signed area of each triangle seen from above (> 0: counter-clockwise)."""
    p = positions[triangles][:, :, :2].astype(np.float64)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]


# --------------------------------------------------------------------------------------------
# Topology
# --------------------------------------------------------------------------------------------

def test_two_triangles_per_square_by_hand():
    mesh = terrain_mesh(np.zeros((2, 3)))
    # Vertices 0 1 2 / 3 4 5; square (a, b, c, d) gives (a, c, b) and (b, c, d).
    assert mesh.indices.tolist() == [[0, 3, 1], [1, 3, 4], [1, 4, 2], [2, 4, 5]]
    assert mesh.indices.dtype == np.uint32
    assert mesh.vertex_count == 6 and mesh.triangle_count == 4


def test_the_papers_mesh_has_79202_triangles():
    mesh = terrain_mesh(mountains_and_valleys(200))
    assert mesh.vertex_count == 40_000 and mesh.triangle_count == 79_202
    assert np.all(signed_areas(mesh.positions, mesh.indices) > 0)  # all wound the same way
    # Every square is split along one diagonal: no triangle repeated, every vertex used.
    assert len({tuple(sorted(t)) for t in mesh.indices.tolist()}) == 79_202
    assert np.unique(mesh.indices).size == 40_000


def test_single_row_or_column_has_no_triangles():
    assert terrain_mesh(np.zeros((1, 5))).triangle_count == 0
    assert terrain_mesh(np.zeros((4, 1))).triangle_count == 0


# --------------------------------------------------------------------------------------------
# Positions
# --------------------------------------------------------------------------------------------

def test_positions_in_ground_units_centred_north_up():
    z = np.arange(6, dtype=np.float64).reshape(2, 3)
    mesh = terrain_mesh(Heightmap.from_array(z, cellsize=(10.0, 20.0)), z_factor=3.0)
    p = mesh.positions.reshape(2, 3, 3)
    assert p[..., 0].tolist() == [[-20, 0, 20], [-20, 0, 20]]  # x east, 20 m columns
    assert p[..., 1].tolist() == [[5, 5, 5], [-5, -5, -5]]  # row 0 north (y > 0), 10 m rows
    assert p[..., 2].tolist() == (z * 3).tolist()  # z_factor applied
    assert mesh.heights.tolist() == z.ravel().tolist()  # the ramp sees true heights
    assert mesh.bounds.tolist() == [[-20, -5, 0], [20, 5, 15]]


def test_per_row_cell_sizes_of_geographic_grids():
    dy = np.array([90.0, 92.0, 94.0])
    dx = np.array([40.0, 50.0, 60.0])
    mesh = terrain_mesh(Heightmap(np.zeros((3, 2), np.float32), dy, dx))
    p = mesh.positions.reshape(3, 2, 3)
    assert p[:, 1, 0].tolist() == [20.0, 25.0, 30.0]  # half a cell east of the middle, per row
    # Rows are half a cell of each neighbour apart: 91 and 93 m.
    assert np.diff(p[:, 0, 1]).tolist() == [-91.0, -93.0]
    assert p[0, 0, 1] == -p[2, 0, 1]


# --------------------------------------------------------------------------------------------
# Normals
# --------------------------------------------------------------------------------------------

def test_normals_of_a_tilted_plane():
    slope = 0.5  # rises 5 m per 10 m cell towards the east: faces west
    z = np.tile(np.arange(5) * 5.0, (4, 1))
    n = terrain_mesh(z, cellsize=10.0).normals.reshape(4, 5, 3)
    expected = np.array([-slope, 0.0, 1.0]) / math.hypot(slope, 1.0)
    np.testing.assert_allclose(n[:, 1:-1], np.broadcast_to(expected, (4, 3, 3)), atol=1e-7)
    # Edge columns: Horn's window repeats the edge column (SPEC §3), half the gradient.
    half = np.array([-slope / 2, 0.0, 1.0]) / math.hypot(slope / 2, 1.0)
    np.testing.assert_allclose(n[:, [0, -1]], np.broadcast_to(half, (4, 2, 3)), atol=1e-7)
    # z_factor 2 doubles the slope.
    n2 = terrain_mesh(z, cellsize=10.0, z_factor=2.0).normals.reshape(4, 5, 3)
    np.testing.assert_allclose(n2[1, 2], np.array([-1.0, 0, 1]) / math.sqrt(2), atol=1e-7)


def test_normal_of_the_corner_of_a_one_cell_peak_by_hand():
    z = np.zeros((3, 3))
    z[1, 1] = 1.0
    n = terrain_mesh(z).normals.reshape(3, 3, 3)
    # At (0, 0) Horn sees only i = z[1, 1] = 1: east (c + 2f + i) − (a + 2d + g) = 1 and
    # north (a + 2b + c) − (g + 2h + i) = −1, over 8 cells: p = 1/8, q = −1/8.
    expected = np.array([-1 / 8, 1 / 8, 1.0]) / math.sqrt(1 + 2 / 64)
    np.testing.assert_allclose(n[0, 0], expected, atol=1e-7)  # faces north-west, away from the peak
    np.testing.assert_allclose(n[1, 1], [0, 0, 1], atol=1e-7)  # the summit, by symmetry


def nearest_edge_lambert(z, dy, dx, az, alt):
    """Lambert with the mesh's edge rule (the nearest cell), which the 2-D shading had before
    it took gdaldem's -compute_edges extrapolation: the two differ on the outer ring only."""
    p, q = horn_gradient(z, np.broadcast_to(dy, z.shape[:1]), np.broadcast_to(dx, z.shape[:1]))
    return lambert_from_gradient(p, q, light_vector(Light(az, alt)))


def test_vertex_light_is_the_2d_lambert():
    hm = mountains_and_valleys(48)
    mesh = terrain_mesh(hm, z_factor=1.7)
    for az, alt in [(315, 45), (90, 20), (200, 70)]:
        dot = np.clip(mesh.normals @ np.array(light_vector(Light(az, alt))), 0, 1).reshape(hm.shape)
        # Inside the outer ring, the 2-D shading's normals exactly.
        np.testing.assert_allclose(dot[1:-1, 1:-1], lambert(hm, az, alt, z_factor=1.7)[1:-1, 1:-1], atol=2e-6)
        # On it, the mesh keeps the nearest cell for the missing ones.
        np.testing.assert_allclose(dot, nearest_edge_lambert(hm.z * 1.7, hm.dy, hm.dx, az, alt), atol=2e-6)


# --------------------------------------------------------------------------------------------
# Nodata
# --------------------------------------------------------------------------------------------

def test_a_nodata_corner_drops_only_the_triangle_it_is_on():
    z = np.zeros((2, 2))
    for corner, kept in [((0, 0), [[1, 2, 3]]), ((1, 1), [[0, 2, 1]])]:
        hole = z.copy()
        hole[corner] = np.nan
        assert terrain_mesh(hole).indices.tolist() == kept
    for corner in [(0, 1), (1, 0)]:  # on the diagonal: both triangles touch it
        hole = z.copy()
        hole[corner] = np.nan
        assert terrain_mesh(hole).triangle_count == 0


def test_nodata_leaves_no_spikes_and_no_shading_holes():
    hm = mountains_and_valleys(40)
    z = hm.z.copy()
    z[10:14, 20:25] = np.nan
    z[0, 0] = np.nan
    hole = Heightmap.from_array(z, cellsize=30.0)
    ilm = np.where(np.isnan(z), np.nan, 0.5)
    mesh = terrain_mesh(hole, ilm, z_factor=2.0)
    invalid = np.flatnonzero(np.isnan(z).ravel())
    assert not np.isin(mesh.indices, invalid).any()
    # Exact count: every triangle with three valid corners stays.
    valid = ~np.isnan(z)
    assert mesh.triangle_count == len(grid_triangles(valid))
    assert np.isfinite(mesh.positions).all() and np.isfinite(mesh.normals).all()
    lo, hi = np.nanmin(z) * 2, np.nanmax(z) * 2
    assert mesh.positions[:, 2].min() >= lo and mesh.positions[:, 2].max() <= hi  # no spikes
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-6)
    assert mesh.valid.sum() == valid.sum()
    assert np.all(mesh.ilm[mesh.valid] == 0.5) and np.all(mesh.ilm[~mesh.valid] == 1.0)
    # Next to the hole the normals are Horn's with the centre height for missing neighbours.
    dot = np.clip(mesh.normals @ np.array(light_vector(Light(315, 45))), 0, 1)
    inner = np.zeros(z.shape, dtype=bool)
    inner[1:-1, 1:-1] = True
    np.testing.assert_allclose(dot[(valid & inner).ravel()],
                               lambert(hole, 315, 45, z_factor=2.0)[valid & inner], atol=2e-6)
    np.testing.assert_allclose(dot[valid.ravel()], nearest_edge_lambert(z * 2.0, 30.0, 30.0, 315, 45)[valid],
                               atol=2e-6)
    assert mesh.height_range == (float(np.nanmin(z)), float(np.nanmax(z)))


def test_ilm_of_the_wrong_shape_is_refused():
    with pytest.raises(ValueError, match="shape"):
        terrain_mesh(np.zeros((3, 3)), np.ones((3, 4)))


# --------------------------------------------------------------------------------------------
# Camera
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("azimuth, elevation, eye", [
    (180, 0, (0, -10, 0)), (0, 0, (0, 10, 0)), (90, 0, (10, 0, 0)), (270, 0, (-10, 0, 0)),
    (180, 90, (0, 0, 10)), (45, 30, (10 * math.cos(math.radians(30)) / math.sqrt(2),) * 2 + (5,)),
])
def test_camera_position_follows_the_compass(azimuth, elevation, eye):
    cam = OrbitCamera(target=(0, 0, 0), azimuth=azimuth, elevation=elevation, distance=10)
    np.testing.assert_allclose(cam.eye, eye, atol=1e-3)
    # The target is straight ahead at the distance, the camera's up has no downward tilt.
    view = cam.view_matrix()
    np.testing.assert_allclose(view @ [0, 0, 0, 1], [0, 0, -10, 1], atol=1e-9)
    right, up, forward = cam.frame
    np.testing.assert_allclose([right @ up, right @ forward, up @ forward], 0, atol=1e-12)
    assert up[2] >= -1e-12


def test_camera_from_the_south_puts_east_right_and_north_up():
    cam = OrbitCamera(target=(0, 0, 0), azimuth=180, elevation=90, distance=10, scene_radius=2)
    east, north = cam.project([[1, 0, 0], [0, 1, 0]], 1.0)[:, :2]
    assert east[0] > 0 and abs(east[1]) < 1e-6
    assert north[1] > 0 and abs(north[0]) < 1e-6


def test_framing_fits_every_point_and_centres_the_view():
    mesh = terrain_mesh(mountains_and_valleys(60))
    points = mesh.framing_points()
    for aspect, az, el in [(4 / 3, 180, 40), (0.5, 30, 10), (2.0, 300, 89)]:
        cam = OrbitCamera.framing(mesh.bounds, aspect, azimuth=az, elevation=el, points=points)
        ndc = cam.project(mesh.positions, aspect)
        assert np.abs(ndc[:, :2]).max() <= 0.96 + 1e-6  # the default margin: 4% of the half-width
        assert np.abs(ndc[:, :2]).max() >= 0.94  # as close as it can
        assert np.all(np.abs(ndc[:, 2]) < 1)  # inside the clip planes
        x_mid = (ndc[:, 0].max() + ndc[:, 0].min()) / 2
        y_mid = (ndc[:, 1].max() + ndc[:, 1].min()) / 2
        assert abs(x_mid) < 0.02 and abs(y_mid) < 0.02


def test_orbit_zoom_pan_and_home():
    cam = OrbitCamera(target=(0, 0, 0), azimuth=350, elevation=80, distance=10, scene_radius=5)
    turned = cam.orbit(20, 30)
    assert turned.azimuth == pytest.approx(10) and turned.elevation < 90
    assert cam.orbit(0, -400).elevation > -90
    assert cam.zoom(0.5).distance == 5 and cam.zoom(1e-9).distance == pytest.approx(0.05)
    assert cam.zoom(1e9).distance == 100
    moved = cam.pan(0.1, 0)
    np.testing.assert_allclose(np.asarray(moved.target) @ cam.frame[0],
                               0.1 * 2 * 10 * math.tan(math.radians(cam.fov_y) / 2))
    assert moved.orbit(40, -20).zoom(2).home() == cam


@pytest.mark.parametrize("kwargs, match", [
    (dict(distance=0), "distance"), (dict(elevation=-90), "elevation"), (dict(fov_y=0.5), "field of view"),
    (dict(azimuth=float("nan")), "azimuth"), (dict(target=(1, 2)), "target"),
])
def test_camera_refuses_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        OrbitCamera(**kwargs)
    with pytest.raises(ValueError, match="zoom"):
        OrbitCamera().zoom(0)


# --------------------------------------------------------------------------------------------
# Tiles and level of detail
# --------------------------------------------------------------------------------------------

def edges_of(tris):
    """Undirected edges used by exactly one triangle (the boundary of the covered area)."""
    e = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    unique, count = np.unique(e, axis=0, return_counts=True)
    return {tuple(x) for x in unique[count == 1]}


def test_level_indices_cover_the_tile_at_every_level():
    t = 17
    grid = np.arange(t * t).reshape(t, t)
    positions = np.stack(np.meshgrid(np.arange(t), -np.arange(t)), -1).reshape(-1, 2).astype(float)
    positions = np.hstack([positions, np.zeros((t * t, 1))])
    for level in range(5):
        tris = level_indices(t, level)
        assert len(tris) == 2 * ((t - 1) // 2 ** level) ** 2
        area = signed_areas(positions, tris)
        assert np.all(area > 0) and area.sum() / 2 == pytest.approx((t - 1) ** 2)
        used = np.unique(tris)
        assert np.array_equal(used, np.sort(grid[::2 ** level, ::2 ** level].ravel()))
    with pytest.raises(ValueError):
        level_indices(16, 0)
    with pytest.raises(ValueError):
        level_indices(17, 5)


def test_stitched_edges_match_the_coarser_neighbour():
    t = 17
    positions = np.stack(np.meshgrid(np.arange(t), -np.arange(t)), -1).reshape(-1, 2).astype(float)
    positions = np.hstack([positions, np.zeros((t * t, 1))])
    grid = np.arange(t * t).reshape(t, t)
    for level in range(4):
        for other in range(level + 1, 5):
            for side, line in zip(range(4), (grid[0], grid[-1], grid[:, 0], grid[:, -1])):
                sides = [level] * 4
                sides[side] = other
                tris = level_indices(t, level, sides=sides)
                # Still covers the whole tile, no folds.
                area = signed_areas(positions, tris)
                assert np.all(area > 0) and area.sum() / 2 == pytest.approx((t - 1) ** 2)
                # Along that side the boundary is exactly the neighbour's: every 2^other-th point.
                step = 2 ** other
                wanted = {tuple(sorted((int(line[k]), int(line[k + step])))) for k in range(0, t - 1, step)}
                on_side = {e for e in edges_of(tris) if e[0] in set(line) and e[1] in set(line)}
                assert on_side == wanted


def test_geometric_errors_by_hand():
    z = np.zeros((5, 5))
    z[2, 2] = 8.0
    # Level 1 keeps the peak as a vertex but its slopes reach twice as far: half-way down
    # them the surface is at 4 where the grid is 0. Level 2 has no vertex there at all.
    assert geometric_errors(z, 3).tolist() == [0.0, 4.0, 8.0]
    plane = np.add.outer(np.arange(9.0), 2 * np.arange(9.0))
    assert geometric_errors(plane, 4).tolist() == [0, 0, 0, 0]  # planes are exact at every level
    z = np.full((3, 3), np.nan)
    assert geometric_errors(z, 2).tolist() == [0.0, 0.0]


def test_tiles_share_their_edges_and_keep_the_border():
    hm = mountains_and_valleys((70, 45))
    mesh = terrain_mesh(hm, triangles=False)
    lod = lod_terrain(mesh, tile_size=17)
    assert lod.grid == (5, 3) and len(lod.tiles) == 15 and lod.levels == 5
    p = mesh.positions.reshape(70, 45, 3)
    dx, dy = p[0, 1, 0] - p[0, 0, 0], p[1, 0, 1] - p[0, 0, 1]
    for tile in lod.tiles:
        block = tile.positions.reshape(17, 17, 3)
        valid = tile.valid.reshape(17, 17)
        n_r, n_c = tile.inside
        assert (n_r, n_c) == (min(17, 70 - tile.row), min(17, 45 - tile.col))
        # Within the grid, the mesh's own points (its border kept where the tile ends on it).
        np.testing.assert_array_equal(block[:n_r, :n_c], p[tile.row:tile.row + n_r, tile.col:tile.col + n_c])
        assert valid[:n_r, :n_c].all() and not valid[n_r:].any() and not valid[:, n_c:].any()
        # Beyond it, the grid's spacing carried on (heights repeat the edge's): one affine map.
        np.testing.assert_allclose(np.diff(block[..., 0], axis=1), dx, rtol=1e-5)
        np.testing.assert_allclose(np.diff(block[..., 1], axis=0), dy, rtol=1e-5)
        np.testing.assert_array_equal(block[n_r:, :n_c, 2], np.broadcast_to(block[n_r - 1, :n_c, 2],
                                                                             (17 - n_r, n_c)))
        assert tile.errors[0] == 0 and np.all(np.diff(tile.errors) >= 0)
    np.testing.assert_allclose(lod.bounds, mesh.bounds)
    assert lod.triangle_count == 2 * 69 * 44 and lod.vertex_count == 70 * 45


def test_levels_coarsen_with_distance_and_hidden_tiles_are_not_drawn():
    lod = lod_terrain(terrain_mesh(mountains_and_valleys(129), triangles=False), tile_size=33)
    near = OrbitCamera.framing(lod.bounds, 1.0, elevation=30)
    near_levels = select_levels(lod, near, (400, 400))
    far_levels = select_levels(lod, near.zoom(15), (400, 400))
    assert far_levels.min() >= 0 and np.all(far_levels >= near_levels)
    assert far_levels.sum() > near_levels.sum()
    assert np.all(select_levels(lod, near, (400, 400), tolerance=1e-9)[near_levels >= 0] == 0)
    # Looking straight down at one corner from close by: the other tiles are culled.
    corner = lod.tiles[0].bounds.mean(axis=0)
    close = OrbitCamera(target=tuple(corner), azimuth=180, elevation=90, distance=5,
                        scene_radius=float(np.ptp(lod.bounds[:, :2])))
    shown = select_levels(lod, close, (100, 100))
    assert shown[0] >= 0 and (shown < 0).sum() >= 10
    assert visible_tiles(np.stack([t.bounds for t in lod.tiles]), close.view_projection(1)).sum() < 16
    with pytest.raises(ValueError, match="tolerance"):
        select_levels(lod, near, (400, 400), tolerance=0)


def test_variant_keys_take_the_coarser_neighbour():
    lod = lod_terrain(terrain_mesh(np.zeros((17, 25)), triangles=False), tile_size=9)  # 2×3 tiles
    keys = variant_keys(lod, np.array([0, 1, 2, 3, -1, 0]))
    # (level, north, south, west, east)
    assert keys == [(0, 0, 3, 0, 1), (1, 1, 1, 1, 2), (2, 2, 2, 2, 2), (3, 3, 3, 3, 3), None,
                    (0, 2, 0, 0, 0)]


def test_lod_is_used_beyond_4k_by_4k_points():
    assert LOD_POINTS == 4096 * 4096
    assert auto_tile_size(4097, 4097) == 257 and auto_tile_size(16385, 16385) == 1025
    assert type(terrain_geometry(np.zeros((5, 5)))).__name__ == "TerrainMesh"
    assert type(terrain_geometry(np.zeros((5, 5)), lod=True, tile_size=5)).__name__ == "LodTerrain"
    with pytest.raises(ValueError, match="lod"):
        terrain_geometry(np.zeros((5, 5)), lod="yes")
    with pytest.raises(ValueError, match="tile_size"):
        terrain_geometry(np.zeros((5, 5)), lod=True, tile_size=6)
