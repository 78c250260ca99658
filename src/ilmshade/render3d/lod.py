"""Large terrains in tiles with level of detail: geometrical mipmapping (de Boer 2000).

The paper's reference [1]. A terrain of more than :data:`LOD_POINTS` grid
points (4k × 4k) is cut into square tiles of ``T = 2^k + 1`` points per side
that share their edge rows and columns. Every tile keeps all its vertices;
level ``l`` draws every ``2^l``-th of them, so the index lists depend only on
the level (and on the neighbours, below), never on the tile: all tiles share
them. Per frame each tile takes the coarsest level whose *geometric error* —
the largest vertical distance between the full-resolution heights and the
level's surface, worked out once when the tiles are built — projects to at
most ``tolerance`` pixels at the tile's distance from the camera; tiles
outside the view are not drawn.

Cracks: where a neighbour is drawn at a coarser level ``m``, the tile's
vertices along that edge are moved onto the neighbour's (every ``2^m``-th
point), turning the edge strip into de Boer's triangle fans; both tiles then
have exactly the same edge, so there are no cracks and no T-junctions.

Nodata: tiles keep every vertex, so triangles touching a nodata vertex cannot
be left out of the shared index lists; such a vertex has ``valid = 0`` and the
fragment shader discards what its triangles cover. Where the grid does not
fill the last row or column of tiles, the tile repeats the grid's last row or
column (triangles of no area), so the terrain keeps its border at every level.

Everything here is plain numpy (testable without OpenGL);
:class:`ilmshade.render3d.scene.TerrainScene` draws it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .mesh import TerrainMesh, mesh_bounds

__all__ = ["LOD_POINTS", "DEFAULT_TOLERANCE", "LodTerrain", "LodTile", "lod_terrain",
           "level_indices", "geometric_errors", "select_levels", "visible_tiles",
           "variant_keys", "tile_points", "shadow_levels", "auto_tile_size", "auto_tiles", "terrain_geometry"]

#: The picture size ``lod="auto"`` assumes when it is not told the real one (the commands' default).
DEFAULT_VIEWPORT = (800, 600)

#: ``lod="auto"`` draws tiles with level of detail where the full mesh would have more than this
#: many triangles per pixel of the picture: beyond it, triangles smaller than a pixel cost frame
#: time and speckle the shading (1000² points in 800×600: 4 triangles a pixel, 0.5 s a frame on
#: llvmpipe against 0.02 s in tiles).
TRIANGLES_PER_PIXEL = 1.0

#: Kept for the size beyond which even a full-screen 8K picture takes tiles (the old rule).
LOD_POINTS = 4096 * 4096

#: Default screen-space error tolerated per tile, pixels. The shading comes from every grid
#: point whatever the level, so the error shows only in the outline: 3 pixels draws the 1 m lidar
#: tile at z = 2 in 800×600 with 20,000 triangles (2 pixels: 68,000, twice the frame time).
DEFAULT_TOLERANCE = 3.0

#: The four sides of a tile, in the order of a variant key.
SIDES = ("north", "south", "west", "east")


def auto_tile_size(rows: int, cols: int, most_tiles: int = 16) -> int:
    """Points per tile side ``2^k + 1``: at least 129, at most ``most_tiles`` tiles a side.

    Every visible tile is one draw call a frame, so tiles are kept few (at most
    256 by default).

    Examples
    --------
    >>> auto_tile_size(200, 200), auto_tile_size(8193, 8193), auto_tile_size(20000, 100)
    (129, 513, 2049)
    """
    longest = max(rows, cols) - 1
    k = max(7, math.ceil(math.log2(max(longest / most_tiles, 1.0))))
    return 2 ** k + 1


def _check_tile(tile: int) -> int:
    tile = int(tile)
    if tile < 3 or (tile - 1) & (tile - 2):
        raise ValueError(f"tile_size must be 2^k + 1 (3, 5, 9, ..., 129, 257, ...); got {tile}")
    return tile


def _side_vertices(tile: int) -> list[np.ndarray]:
    """Tile-local vertex numbers along each side (SIDES order), west→east or north→south."""
    grid = np.arange(tile * tile, dtype=np.int64).reshape(tile, tile)
    return [grid[0, :], grid[-1, :], grid[:, 0], grid[:, -1]]


def level_indices(tile: int, level: int, sides=None) -> np.ndarray:
    """Triangles of one level of a tile (tile-local vertex numbers ``r · T + c``).

    Parameters
    ----------
    tile : int
        Points per side, ``2^k + 1``.
    level : int
        0 (every point) .. k (the four corners only).
    sides : (north, south, west, east), optional
        Levels the neighbours are drawn at; along a side whose neighbour is
        coarser, the edge vertices are moved onto the neighbour's spacing
        (triangle fans), so the two edges match. Default: all ``level``.

    Returns
    -------
    ndarray of uint32, shape (m, 3)
        Counter-clockwise seen from above; triangles of no area left out.

    Examples
    --------
    A 5×5 tile at level 1 is 2×2 squares, 8 triangles; with a coarser
    (level 2) neighbour in the north, the north edge loses its middle vertex
    (number 2): one triangle folds away, its neighbours fan from the corners.

    >>> len(level_indices(5, 1)), len(level_indices(5, 1, sides=(2, 1, 1, 1)))
    (8, 7)
    >>> 2 in level_indices(5, 1, sides=(2, 1, 1, 1))
    False
    """
    tile = _check_tile(tile)
    step = 2 ** level
    if level < 0 or (tile - 1) % step:
        raise ValueError(f"level {level} does not fit a tile of {tile} points")
    grid = np.arange(tile * tile, dtype=np.int64).reshape(tile, tile)
    sub = grid[::step, ::step]
    a, b, c, d = sub[:-1, :-1], sub[:-1, 1:], sub[1:, :-1], sub[1:, 1:]
    tris = np.stack([np.stack([a, c, b], -1), np.stack([b, c, d], -1)], axis=2).reshape(-1, 3)
    if sides is not None:
        remap = np.arange(tile * tile, dtype=np.int64)
        position = np.arange(tile)
        for edge, other in zip(_side_vertices(tile), sides):
            if other <= level:
                continue
            coarse = 2 ** int(other)
            if (tile - 1) % coarse:
                raise ValueError(f"neighbour level {other} does not fit a tile of {tile} points")
            below = (position // coarse) * coarse
            nearest = np.where(position - below < coarse / 2, below, below + coarse)
            remap[edge] = edge[np.minimum(nearest, tile - 1)]
        tris = remap[tris]
        keep = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
        tris = tris[keep]
    return np.ascontiguousarray(tris, dtype=np.uint32)


def _level_error(z: np.ndarray, step: int, corners: np.ndarray | None = None) -> float:
    """Largest |height − level surface| of one tile at the level with this step (NaNs ignored).

    The level's triangles are the grid's, ``step`` times larger: in each coarse square,
    ``(a, c, b)`` where ``u + v ≤ 1`` and ``(b, c, d)`` elsewhere (see :func:`level_indices`).
    ``corners``: the heights the level's vertices are drawn at, where they differ from
    ``z`` (nodata filled, points beyond the grid); default ``z``.
    """
    t = z.shape[0]
    n = (t - 1) // step
    coarse = (z if corners is None else corners)[::step, ::step]
    body = z[:-1, :-1].reshape(n, step, n, step)
    frac = np.arange(step, dtype=z.dtype) / step
    u = frac[None, None, None, :]
    v = frac[None, :, None, None]
    za, zb = coarse[:-1, :-1][:, None, :, None], coarse[:-1, 1:][:, None, :, None]
    zc, zd = coarse[1:, :-1][:, None, :, None], coarse[1:, 1:][:, None, :, None]
    with np.errstate(invalid="ignore"):
        surface = np.where(u + v <= 1, za + u * (zb - za) + v * (zc - za),
                           zd + (1 - u) * (zc - zd) + (1 - v) * (zb - zd))
        parts = [np.abs(body - surface).ravel()]
        # The last row and column lie on coarse edges: linear between coarse vertices.
        for line, ends in ((z[-1, :-1], coarse[-1]), (z[:-1, -1], coarse[:, -1])):
            seg = line.reshape(n, step)
            lo, hi = ends[:-1, None], ends[1:, None]
            parts.append(np.abs(seg - (lo + frac[None, :] * (hi - lo))).ravel())
    diff = np.concatenate(parts)
    finite = diff[np.isfinite(diff)]
    return float(finite.max()) if finite.size else 0.0


def geometric_errors(z: np.ndarray, levels: int, corners: np.ndarray | None = None) -> np.ndarray:
    """Largest vertical error of each level of one tile's heights (NaNs ignored).

    Parameters
    ----------
    z : ndarray, shape (T, T)
        The tile's heights (times ``z_factor``); NaN where there is no data.
    levels : int
        How many levels (``k + 1``).
    corners : ndarray, shape (T, T), optional
        The heights the vertices are drawn at (nodata filled, points beyond the
        grid), which the levels' surfaces pass through; default ``z``.

    Returns
    -------
    ndarray of float64, shape (levels,)
        Non-decreasing; level 0 has error 0.

    Examples
    --------
    A bump in a 5×5 tile: a vertex at level 0, interpolated across at levels 1 and 2:

    >>> z = np.zeros((5, 5)); z[1, 1] = 4.0
    >>> geometric_errors(z, 3).tolist()
    [0.0, 4.0, 4.0]
    """
    out = np.zeros(levels)
    z = np.asarray(z)
    if z.dtype not in (np.float32, np.float64):
        z = z.astype(np.float64)
    for level in range(1, levels):
        out[level] = max(out[level - 1], _level_error(z, 2 ** level, corners))
    return out


@dataclass
class LodTile:
    """One tile: its vertex arrays (T × T points in row order), place, box and errors.

    Attributes
    ----------
    row, col : int
        Grid row and column of the tile's north-west point; ``(i, j)`` its
        place among the tiles.
    positions, normals : ndarray of float32, shape (T², 3)
    ilm, heights, valid : ndarray of float32, shape (T²,)
        As in :class:`~ilmshade.render3d.mesh.TerrainMesh`; ``valid`` is 1.0 or 0.0.
    bounds : ndarray, shape (2, 3)
        Box of the valid vertices.
    errors : ndarray of float64, shape (levels,)
        Geometric error of each level, ground units.
    inside : (rows, cols)
        Points of the tile within the grid (T, T but for the last row and column
        of tiles, whose other points lie beyond the grid's edge).
    """

    row: int
    col: int
    i: int
    j: int
    positions: np.ndarray
    normals: np.ndarray
    ilm: np.ndarray
    heights: np.ndarray
    valid: np.ndarray
    bounds: np.ndarray
    errors: np.ndarray
    inside: tuple[int, int] = (0, 0)

    @property
    def empty(self) -> bool:
        """True if no vertex of the tile holds data."""
        return not bool(self.valid.any())


@dataclass
class LodTerrain:
    """A terrain cut into tiles with levels of detail.

    Attributes
    ----------
    shape : (rows, cols)
        The grid.
    tile_size : int
        Points per tile side, ``2^k + 1``.
    tiles : list of LodTile
        In row order, ``grid[0] × grid[1]`` of them.
    grid : (tile rows, tile cols)
    height_range : (float, float)
        True heights of the whole terrain, for the colour ramp.
    z_factor : float
    """

    shape: tuple[int, int]
    tile_size: int
    tiles: list
    grid: tuple[int, int]
    height_range: tuple[float, float]
    z_factor: float = 1.0

    def __post_init__(self):
        # What every frame's level selection reads, gathered once.
        n = len(self.tiles)
        self.boxes = np.stack([t.bounds for t in self.tiles]) if n else np.zeros((0, 2, 3))
        self.errors = np.stack([t.errors for t in self.tiles]) if n else np.zeros((0, self.levels))
        self.empty = np.array([t.empty for t in self.tiles], dtype=bool)

    @property
    def levels(self) -> int:
        """Number of levels, ``k + 1``."""
        return int(math.log2(self.tile_size - 1)) + 1

    @property
    def bounds(self) -> np.ndarray:
        """Box of every valid vertex."""
        boxes = self.boxes[~self.empty]
        if not len(boxes):
            return np.zeros((2, 3))
        return np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])

    @property
    def vertex_count(self) -> int:
        """Grid points of the terrain."""
        return int(self.shape[0] * self.shape[1])

    def framing_points(self) -> np.ndarray:
        """Vertices to fit a camera to: a sample of every tile's."""
        from .mesh import framing_points

        t = self.tile_size
        most = max(64, 40000 // max(len(self.tiles), 1))
        parts = [framing_points(tile.positions, tile.valid > 0, (t, t), most) for tile in self.tiles]
        return np.concatenate(parts) if parts else np.zeros((0, 3))

    @property
    def triangle_count(self) -> int:
        """Triangles of the full-resolution surface."""
        rows, cols = self.shape
        return int(2 * max(rows - 1, 0) * max(cols - 1, 0))


def _tile_block(grid: np.ndarray, row: int, col: int, t: int, fill=None) -> np.ndarray:
    """``grid[row:row+t, col:col+t]``; where it overflows, the last row / column repeated, or ``fill``."""
    block = grid[row:row + t, col:col + t]
    short_r, short_c = t - block.shape[0], t - block.shape[1]
    if not short_r and not short_c:
        return block
    pad = [(0, short_r), (0, short_c)] + [(0, 0)] * (grid.ndim - 2)
    if fill is not None:
        return np.pad(block, pad, mode="constant", constant_values=fill)
    return np.pad(block, pad, mode="edge")


def tile_points(shape: tuple[int, int], row: int, col: int, t: int) -> np.ndarray:
    """Grid point numbers ``r · cols + c`` of the t × t tile at (``row``, ``col``), row by row.

    Where the tile overflows the grid, its last row / column repeated: the
    points :func:`_tile_block` gives each tile's arrays.

    Examples
    --------
    >>> tile_points((2, 3), 0, 1, 3).reshape(3, 3).tolist()
    [[1, 2, 2], [4, 5, 5], [4, 5, 5]]
    """
    rows, cols = shape
    r = np.minimum(row + np.arange(t, dtype=np.int64), rows - 1)
    c = np.minimum(col + np.arange(t, dtype=np.int64), cols - 1)
    return (r[:, None] * cols + c[None, :]).reshape(-1)


def _tile_positions(pos: np.ndarray, row: int, col: int, t: int) -> np.ndarray:
    """:func:`_tile_block` of the vertex positions, the points beyond the grid carried on its spacing.

    Beyond the last row or column the grid goes on in x and y as its last two
    rows / columns do (heights repeat the edge's): the tile's level surfaces and
    shading texture then stay one affine map, and its points beyond the grid
    (no data) are cut away by the texture's coverage in the shader.
    """
    rows, cols = pos.shape[:2]
    block = np.array(_tile_block(pos, row, col, t))
    inside_r, inside_c = min(t, rows - row), min(t, cols - col)
    if inside_r < t and inside_r >= 2:
        step = block[inside_r - 1, :, :2] - block[inside_r - 2, :, :2]
        ahead = np.arange(1, t - inside_r + 1)[:, None, None]
        block[inside_r:, :, :2] = block[inside_r - 1, :, :2] + ahead * step
    if inside_c < t and inside_c >= 2:
        step = block[:, inside_c - 1, :2] - block[:, inside_c - 2, :2]
        ahead = np.arange(1, t - inside_c + 1)[None, :, None]
        block[:, inside_c:, :2] = block[:, inside_c - 1, None, :2] + ahead * step[:, None, :]
    return block


#: Passes of neighbour averaging that fill nodata heights for the levels' vertices.
FILL_PASSES = 32


def filled_heights(z: np.ndarray) -> np.ndarray:
    """``z`` with each NaN replaced by the mean of its valid neighbours, growing inwards; the rest: the lowest.

    What a tile's vertices in a nodata hole are drawn at: near the rim's heights,
    so a coarse level's triangle across a small hole keeps the ground's shape
    (the shader cuts the hole itself away). Holes wider than :data:`FILL_PASSES`
    cells take the lowest height in their middle.

    Examples
    --------
    >>> z = np.array([[1.0, 2, 3], [4, np.nan, 6], [7, 8, 9]])
    >>> float(filled_heights(z)[1, 1])
    5.0
    """
    out = np.array(z, dtype=np.float64)
    missing = np.isnan(out)
    if not missing.any() or missing.all():
        return np.where(missing, 0.0, out)
    rows, cols = out.shape
    for _ in range(FILL_PASSES):
        if not missing.any():
            break
        padded = np.pad(out, 1, constant_values=np.nan)
        total = np.zeros_like(out)
        count = np.zeros_like(out)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr or dc:
                    part = padded[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols]
                    have = ~np.isnan(part)
                    total += np.where(have, part, 0.0)
                    count += have
        grow = missing & (count > 0)
        out[grow] = total[grow] / count[grow]
        missing &= ~grow
    out[missing] = np.nanmin(out)
    return out


def lod_terrain(mesh: TerrainMesh, tile_size: int | None = None) -> LodTerrain:
    """Cut a mesh's vertices into tiles with levels of detail.

    Parameters
    ----------
    mesh : TerrainMesh
        The full-resolution vertices (its triangles are not used; build it
        with ``terrain_mesh(..., triangles=False)`` to save the memory).
    tile_size : int, optional
        Points per tile side, ``2^k + 1`` ≥ 3; default :func:`auto_tile_size`.

    Returns
    -------
    LodTerrain

    Examples
    --------
    >>> from ilmshade.render3d.mesh import terrain_mesh
    >>> lod = lod_terrain(terrain_mesh(np.zeros((300, 200)), triangles=False), tile_size=129)
    >>> len(lod.tiles), lod.grid, lod.levels
    (6, (3, 2), 8)
    """
    rows, cols = mesh.shape
    t = _check_tile(auto_tile_size(rows, cols) if tile_size is None else tile_size)
    levels = int(math.log2(t - 1)) + 1
    n_r = max(1, math.ceil((rows - 1) / (t - 1)))
    n_c = max(1, math.ceil((cols - 1) / (t - 1)))

    pos = mesh.positions.reshape(rows, cols, 3).copy()
    nrm = mesh.normals.reshape(rows, cols, 3)
    ilm = mesh.ilm.reshape(rows, cols)
    hgt = mesh.heights.reshape(rows, cols)
    valid = mesh.valid.reshape(rows, cols)
    z = np.where(valid, pos[..., 2], np.nan)
    # Vertices without data are drawn at heights filled in from their neighbours, so that a
    # coarse level's triangle across a hole keeps the ground's shape; the hole is cut away
    # per pixel by the shading texture's coverage (TerrainScene), not by dropping triangles.
    corners = filled_heights(z)
    pos[..., 2] = corners

    tiles = []
    for i in range(n_r):
        for j in range(n_c):
            r0, c0 = i * (t - 1), j * (t - 1)
            p = np.ascontiguousarray(_tile_positions(pos, r0, c0, t).reshape(-1, 3), dtype=np.float32)
            v = _tile_block(valid, r0, c0, t, fill=False).reshape(-1)  # no data beyond the grid
            tiles.append(LodTile(
                row=r0, col=c0, i=i, j=j, positions=p,
                normals=np.ascontiguousarray(_tile_block(nrm, r0, c0, t).reshape(-1, 3), dtype=np.float32),
                ilm=np.ascontiguousarray(_tile_block(ilm, r0, c0, t).reshape(-1), dtype=np.float32),
                heights=np.ascontiguousarray(_tile_block(hgt, r0, c0, t).reshape(-1), dtype=np.float32),
                valid=v.astype(np.float32),
                bounds=mesh_bounds(p, v),
                errors=geometric_errors(_tile_block(z, r0, c0, t, fill=np.nan), levels,
                                        _tile_block(corners, r0, c0, t)),
                inside=(min(t, rows - r0), min(t, cols - c0)),
            ))
    return LodTerrain(shape=(rows, cols), tile_size=t, tiles=tiles, grid=(n_r, n_c),
                      height_range=mesh.height_range, z_factor=mesh.z_factor)


def _box_distance(eye: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Distance from a point to each box (0 inside); boxes of shape (n, 2, 3)."""
    below = np.maximum(boxes[:, 0] - eye, 0.0)
    above = np.maximum(eye - boxes[:, 1], 0.0)
    return np.linalg.norm(np.maximum(below, above), axis=1)


def visible_tiles(boxes: np.ndarray, view_projection: np.ndarray) -> np.ndarray:
    """Which boxes may show in the view: False only when all 8 corners are beyond one clip plane.

    Parameters
    ----------
    boxes : ndarray, shape (n, 2, 3)
    view_projection : ndarray, shape (4, 4)

    Returns
    -------
    ndarray of bool, shape (n,)

    Examples
    --------
    >>> from ilmshade.render3d.camera import OrbitCamera
    >>> cam = OrbitCamera(target=(0, 0, 0), azimuth=180, elevation=90, distance=10, scene_radius=5)
    >>> boxes = np.array([[[-1, -1, 0], [1, 1, 0]], [[100, 100, 0], [101, 101, 0]]])
    >>> visible_tiles(boxes, cam.view_projection(1.0)).tolist()
    [True, False]
    """
    boxes = np.asarray(boxes, dtype=np.float64)
    pick = np.array([[sx, sy, sz] for sx in (0, 1) for sy in (0, 1) for sz in (0, 1)], dtype=bool)
    corners = np.where(pick[None], boxes[:, None, 1, :], boxes[:, None, 0, :])  # (n, 8, 3)
    homo = np.concatenate([corners, np.ones(corners.shape[:2] + (1,))], axis=2) @ view_projection.T
    x, y, zc, w = homo[..., 0], homo[..., 1], homo[..., 2], homo[..., 3]
    outside = ((x < -w).all(1) | (x > w).all(1) | (y < -w).all(1) | (y > w).all(1)
               | (zc < -w).all(1) | (zc > w).all(1))
    return ~outside


def select_levels(lod: LodTerrain, camera, viewport: tuple[int, int],
                  tolerance: float = DEFAULT_TOLERANCE) -> np.ndarray:
    """The level each tile is drawn at this frame; −1 for tiles not drawn.

    A tile takes the coarsest level whose geometric error, seen from the
    camera at the tile's nearest point, spans at most ``tolerance`` pixels;
    tiles outside the view, and tiles without data, are not drawn.

    Parameters
    ----------
    lod : LodTerrain
    camera : OrbitCamera
    viewport : (width, height)
        Pixels.
    tolerance : float
        Screen-space error allowed, pixels (> 0).

    Returns
    -------
    ndarray of int64, shape (len(lod.tiles),)

    Examples
    --------
    >>> from ilmshade.render3d.camera import OrbitCamera
    >>> from ilmshade.render3d.mesh import terrain_mesh
    >>> z = np.random.default_rng(0).normal(size=(257, 257))
    >>> lod = lod_terrain(terrain_mesh(z, triangles=False), tile_size=129)
    >>> near = OrbitCamera.framing(lod.bounds, 1.0, elevation=90)
    >>> far = near.zoom(20)
    >>> int(select_levels(lod, near, (800, 800)).max()) < int(select_levels(lod, far, (800, 800)).min())
    True
    """
    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) \
            or not math.isfinite(tolerance) or tolerance <= 0:
        raise ValueError(f"LOD tolerance must be a positive number of pixels; got {tolerance!r}")
    n = len(lod.tiles)
    if n == 0:
        return np.empty(0, dtype=np.int64)
    width, height = viewport
    boxes, errors, empty = lod.boxes, lod.errors, lod.empty  # errors non-decreasing per row
    near, _ = camera.clip_planes()
    distance = np.maximum(_box_distance(camera.eye, boxes), near)
    pixels = errors * (camera.pixels_per_unit(height) / distance)[:, None]
    level = (pixels <= tolerance).sum(axis=1) - 1  # level 0 always qualifies (error 0)
    show = visible_tiles(boxes, camera.view_projection(width / height)) & ~empty
    return np.where(show, level, -1).astype(np.int64)


def shadow_levels(lod: LodTerrain, texels_per_unit: float, tolerance: float = 1.0) -> np.ndarray:
    """The level of each tile in an orthographic view (the shadow map): error within ``tolerance`` texels.

    Every tile with data is drawn (a tile off screen still casts shadows into it); −1 for empty ones.

    Examples
    --------
    >>> from ilmshade.render3d.mesh import terrain_mesh
    >>> lod = lod_terrain(terrain_mesh(np.zeros((65, 65)), triangles=False), tile_size=33)
    >>> shadow_levels(lod, 1.0).tolist()  # flat: the coarsest level everywhere
    [5, 5, 5, 5]
    """
    levels = (lod.errors * float(texels_per_unit) <= tolerance).sum(axis=1) - 1
    return np.where(lod.empty, -1, levels).astype(np.int64)


def variant_keys(lod: LodTerrain, levels: np.ndarray) -> list:
    """Per tile, the index list it needs: ``(level, north, south, west, east)``, or None if not drawn.

    A side's entry is the neighbour's level where that is coarser and the
    neighbour is drawn, else the tile's own level.

    Examples
    --------
    >>> from ilmshade.render3d.mesh import terrain_mesh
    >>> lod = lod_terrain(terrain_mesh(np.zeros((9, 17)), triangles=False), tile_size=9)
    >>> variant_keys(lod, np.array([0, 2]))
    [(0, 0, 0, 0, 2), (2, 2, 2, 2, 2)]
    """
    n_r, n_c = lod.grid
    grid = np.asarray(levels, dtype=np.int64).reshape(n_r, n_c)
    padded = np.full((n_r + 2, n_c + 2), -1, dtype=np.int64)
    padded[1:-1, 1:-1] = grid
    keys: list[tuple[int, ...] | None] = []
    for i in range(n_r):
        for j in range(n_c):
            level = int(grid[i, j])
            if level < 0:
                keys.append(None)
                continue
            around = (padded[i, j + 1], padded[i + 2, j + 1], padded[i + 1, j], padded[i + 1, j + 2])
            keys.append((level,) + tuple(int(max(level, m)) for m in around))
    return keys


def auto_tiles(shape, viewport=None) -> bool:
    """Whether ``lod="auto"`` draws a terrain of ``shape`` points in tiles: more triangles than pixels.

    Examples
    --------
    >>> auto_tiles((400, 400)), auto_tiles((1000, 1000)), auto_tiles((1000, 1000), (2000, 1500))
    (False, True, False)
    """
    width, height = DEFAULT_VIEWPORT if viewport is None else viewport
    rows, cols = shape
    triangles = 2 * max(rows - 1, 0) * max(cols - 1, 0)
    return triangles > TRIANGLES_PER_PIXEL * width * height or rows * cols > LOD_POINTS


def terrain_geometry(hm, ilm=None, z_factor: float = 1.0, *, lod="auto", tile_size=None,
                     cellsize=None, viewport=None):
    """What to draw for a heightmap: the full mesh, or tiles with level of detail.

    Parameters
    ----------
    hm : Heightmap or ndarray
    ilm : ndarray, optional
        Its ILM (computed with the same ``z_factor``); default all ones.
    z_factor : float
    lod : {"auto", True, False}
        Tiles with level of detail where the full mesh would have more
        triangles than the picture has pixels ("auto", :func:`auto_tiles`),
        always, or never. Each frame, each tile is drawn at the coarsest level
        whose error spans at most the tolerance in pixels (:func:`select_levels`),
        shaded from its full-resolution normals and ILM.
    tile_size : int, optional
        Points per tile side (``2^k + 1``); default :func:`auto_tile_size`.
    cellsize : optional
        Overrides the Heightmap's cell size.
    viewport : (width, height), optional
        The picture's size, for ``"auto"``; default :data:`DEFAULT_VIEWPORT`.

    Returns
    -------
    TerrainMesh or LodTerrain

    Examples
    --------
    >>> type(terrain_geometry(np.zeros((10, 10)))).__name__
    'TerrainMesh'
    >>> type(terrain_geometry(np.zeros((10, 10)), lod=True)).__name__
    'LodTerrain'
    """
    from .mesh import terrain_mesh

    if lod not in ("auto", True, False):
        raise ValueError(f"lod must be 'auto', True or False; got {lod!r}")
    shape = hm.shape if hasattr(hm, "shape") else np.shape(hm)
    tiled = lod is True or (lod == "auto" and auto_tiles(shape[:2], viewport))
    mesh = terrain_mesh(hm, ilm, z_factor, cellsize=cellsize, triangles=not tiled)
    return lod_terrain(mesh, tile_size) if tiled else mesh
