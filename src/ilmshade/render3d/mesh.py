"""The terrain as a triangle mesh, in plain numpy (SPEC §5): no OpenGL here.

Every grid point is a vertex, in ground units:

- ``x`` east and ``y`` north, centred on the grid's middle; column ``c`` of
  row ``r`` lies at ``x = (c − (cols − 1)/2) · dx[r]`` (per-row cell sizes of
  geographic rasters give the true, slightly trapezoidal, shape) and row ``r``
  at ``y`` = minus the distance from row 0 (row 0 is north, at the top);
- ``z`` up: the height times ``z_factor``.

The vertex normal is Horn's, exactly the normal of the 2-D shading (SPEC §3,
:func:`ilmshade.kernels.horn.horn_gradient`), so a render seen from straight
above matches ``ilmshade shade`` — but on the outer ring of vertices, where the
mesh takes the nearest cell for the missing ones and the 2-D shading
extrapolates them as ``gdaldem -compute_edges`` does. The ILM is one value per vertex. Each grid
square becomes two triangles, split along the diagonal from its north-east to
its south-west corner and wound counter-clockwise seen from above
(200×200 points → 79,202 triangles).

Nodata: a triangle is kept only if its three corners hold data, so holes have
no spikes, and a square with one missing corner keeps its other triangle. The
normals of valid vertices next to a hole are finite (Horn takes the centre's
height for missing neighbours), so there are no holes in the shading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..terrain import Heightmap

__all__ = ["TerrainMesh", "terrain_mesh", "grid_positions", "vertex_normals", "grid_triangles"]


class IndexedMesh:
    """What every indexed triangle mesh here counts from its ``positions`` (n, 3) and ``indices`` (m, 3)."""

    positions: np.ndarray
    indices: np.ndarray

    @property
    def vertex_count(self) -> int:
        """Number of vertices."""
        return int(self.positions.shape[0])

    @property
    def triangle_count(self) -> int:
        """Number of triangles drawn."""
        return int(self.indices.shape[0])


@dataclass
class TerrainMesh(IndexedMesh):
    """Vertex and index arrays of a terrain, ready to upload.

    Attributes
    ----------
    positions : ndarray of float32, shape (n, 3)
        x east, y north, z up in ground units (z already times ``z_factor``).
    normals : ndarray of float32, shape (n, 3)
        Unit vertex normals (east, north, up).
    ilm : ndarray of float32, shape (n,)
        The Intensity Level Map per vertex, in [0, 1] (1 where there is no data).
    heights : ndarray of float32, shape (n,)
        True heights (before ``z_factor``), for the colour ramp.
    valid : ndarray of bool, shape (n,)
        Whether the vertex holds data.
    indices : ndarray of uint32, shape (m, 3)
        Triangles, counter-clockwise seen from above.
    shape : (rows, cols)
        The grid the mesh came from: vertex ``r · cols + c`` is grid point (r, c).
    z_factor : float
        The vertical exaggeration the positions carry.
    """

    positions: np.ndarray
    normals: np.ndarray
    ilm: np.ndarray
    heights: np.ndarray
    valid: np.ndarray
    indices: np.ndarray
    shape: tuple[int, int]
    z_factor: float = 1.0

    @property
    def bounds(self) -> np.ndarray:
        """``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` of the vertices that hold data."""
        return mesh_bounds(self.positions, self.valid)

    def framing_points(self) -> np.ndarray:
        """Vertices to fit a camera to (see :func:`framing_points`)."""
        return framing_points(self.positions, self.valid, self.shape)

    @property
    def height_range(self) -> tuple[float, float]:
        """(min, max) of the true heights that hold data."""
        values = self.heights[self.valid]
        if values.size == 0:
            return (0.0, 0.0)
        return float(values.min()), float(values.max())


def framing_points(positions: np.ndarray, valid: np.ndarray, shape, most: int = 40000) -> np.ndarray:
    """Valid vertices to fit a camera to: every border point and an even sample of the rest.

    Examples
    --------
    >>> p = grid_positions(np.zeros((300, 300)), np.ones(300), np.ones(300))
    >>> len(framing_points(p, np.ones(len(p), bool), (300, 300))) < 300 * 300
    True
    """
    rows, cols = shape
    grid = np.arange(rows * cols).reshape(rows, cols)
    stride = max(1, int(math.ceil(math.sqrt(rows * cols / most))))
    chosen = np.concatenate([grid[::stride, ::stride].ravel(), grid[0], grid[-1], grid[:, 0], grid[:, -1]])
    chosen = np.unique(chosen)
    chosen = chosen[valid[chosen]]
    return positions[chosen].astype(np.float64)


def mesh_bounds(positions: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Bounding box ``[[min xyz], [max xyz]]`` of the valid vertices (all zeros if none)."""
    points = positions if bool(np.all(valid)) else positions[np.asarray(valid, dtype=bool)]
    if points.size == 0:
        return np.zeros((2, 3))
    return np.stack([points.min(axis=0), points.max(axis=0)]).astype(np.float64)


def grid_positions(z: np.ndarray, dy: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """Ground positions of every grid point, centred on the grid, heights as given.

    Parameters
    ----------
    z : ndarray, 2-D
        Heights (already times ``z_factor``); NaN cells get the lowest valid
        height, so no vertex is ever at infinity.
    dy, dx : ndarray, shape (rows,)
        Cell size of every row in ground units.

    Returns
    -------
    ndarray of float32, shape (rows · cols, 3)

    Examples
    --------
    Two rows of three points on 10 m (north-south) by 20 m (east-west) cells:

    >>> p = grid_positions(np.zeros((2, 3)), np.full(2, 10.0), np.full(2, 20.0))
    >>> p[:, 0].tolist(), p[:, 1].tolist()
    ([-20.0, 0.0, 20.0, -20.0, 0.0, 20.0], [5.0, 5.0, 5.0, -5.0, -5.0, -5.0])
    """
    rows, cols = z.shape
    dy = np.asarray(dy, dtype=np.float64)
    dx = np.asarray(dx, dtype=np.float64)
    # Row r lies the sum of half cells between rows 0..r south of row 0.
    south = np.concatenate([[0.0], np.cumsum((dy[:-1] + dy[1:]) / 2.0)])
    y = (south[-1] / 2.0) - south
    x = (np.arange(cols, dtype=np.float64) - (cols - 1) / 2.0)[None, :] * dx[:, None]
    heights = np.asarray(z, dtype=np.float64)
    nan = np.isnan(heights)
    if nan.any():
        heights = np.where(nan, np.nanmin(heights) if not nan.all() else 0.0, heights)
    out = np.empty((rows, cols, 3), dtype=np.float32)
    out[..., 0] = x
    out[..., 1] = y[:, None]
    out[..., 2] = heights
    return out.reshape(-1, 3)


def vertex_normals(z: np.ndarray, dy: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """Unit normals from Horn's gradient (SPEC §3), (0, 0, 1) at nodata points.

    Parameters
    ----------
    z : ndarray, 2-D
        Heights (already times ``z_factor``); NaN is nodata.
    dy, dx : ndarray, shape (rows,)
        Cell size of every row.

    Returns
    -------
    ndarray of float32, shape (rows · cols, 3)

    Examples
    --------
    A plane rising 1 per 1 m towards the east faces west, 45° from vertical:

    >>> z = np.tile(np.arange(4.0), (3, 1))
    >>> n = vertex_normals(z, np.ones(3), np.ones(3)).reshape(3, 4, 3)
    >>> [round(float(v), 6) for v in n[1, 1]]
    [-0.707107, 0.0, 0.707107]
    """
    from ..kernels.horn import horn_gradient

    p, q = horn_gradient(z, dy, dx)
    nan = np.isnan(p)
    p = np.where(nan, 0.0, p)
    q = np.where(nan, 0.0, q)
    length = np.sqrt(1.0 + p * p + q * q)
    out = np.empty(z.shape + (3,), dtype=np.float32)
    out[..., 0] = -p / length + 0.0  # + 0.0: no negative zeros
    out[..., 1] = -q / length + 0.0
    out[..., 2] = 1.0 / length
    return out.reshape(-1, 3)


def grid_triangles(valid: np.ndarray) -> np.ndarray:
    """Two triangles per grid square, those with a nodata corner left out.

    The square with corners ``a = (r, c)``, ``b = (r, c+1)``, ``c = (r+1, c)``,
    ``d = (r+1, c+1)`` gives ``(a, c, b)`` and ``(b, c, d)``: counter-clockwise
    seen from above (x east, y north).

    Parameters
    ----------
    valid : ndarray of bool, 2-D
        Which grid points hold data.

    Returns
    -------
    ndarray of uint32, shape (m, 3)
        Vertex indices ``r · cols + c``, square by square in row order.

    Examples
    --------
    >>> grid_triangles(np.ones((2, 3), dtype=bool)).tolist()
    [[0, 3, 1], [1, 3, 4], [1, 4, 2], [2, 4, 5]]
    >>> grid_triangles(np.array([[False, True], [True, True]])).tolist()
    [[1, 2, 3]]
    """
    valid = np.asarray(valid, dtype=bool)
    rows, cols = valid.shape
    if rows < 2 or cols < 2:
        return np.empty((0, 3), dtype=np.uint32)
    index = np.arange(rows * cols, dtype=np.uint32).reshape(rows, cols)
    a, b = index[:-1, :-1], index[:-1, 1:]
    c, d = index[1:, :-1], index[1:, 1:]
    va, vb = valid[:-1, :-1], valid[:-1, 1:]
    vc, vd = valid[1:, :-1], valid[1:, 1:]
    tris = np.stack([np.stack([a, c, b], axis=-1), np.stack([b, c, d], axis=-1)], axis=2)
    keep = np.stack([va & vc & vb, vb & vc & vd], axis=-1)
    return np.ascontiguousarray(tris[keep].reshape(-1, 3))


def terrain_mesh(hm, ilm=None, z_factor: float = 1.0, *, cellsize=None,
                 triangles: bool = True) -> TerrainMesh:
    """The mesh of a heightmap, with the ILM as a vertex attribute (SPEC §5).

    Parameters
    ----------
    hm : Heightmap or ndarray
        The terrain; a plain array has cells of ``cellsize`` (default 1).
    ilm : ndarray, optional
        Its Intensity Level Map (same shape), computed with the same
        ``z_factor``; default all ones (Lambert alone).
    z_factor : float
        Vertical exaggeration of the positions and normals.
    cellsize : optional
        Overrides the Heightmap's cell size.
    triangles : bool
        Build the index array (the tiled level-of-detail path builds its own).

    Returns
    -------
    TerrainMesh

    Raises
    ------
    ValueError
        ``ilm`` has another shape, or a bad ``z_factor`` or cell size.

    Examples
    --------
    >>> mesh = terrain_mesh(np.zeros((200, 200)))
    >>> mesh.vertex_count, mesh.triangle_count
    (40000, 79202)
    """
    from ..terrain import as_grid, float_heights

    heights, dy, dx = as_grid(hm, cellsize, z_factor)
    true_heights = hm.z if isinstance(hm, Heightmap) else float_heights(hm)
    rows, cols = heights.shape
    valid = ~np.isnan(heights)
    if ilm is None:
        level = np.ones(rows * cols, dtype=np.float32)
    else:
        level = np.asarray(ilm, dtype=np.float32)
        if level.shape != heights.shape:
            raise ValueError(f"ilm must have the heightmap's shape {heights.shape}; got {level.shape}")
        level = np.where(valid & ~np.isnan(level), level, np.float32(1.0)).reshape(-1)
    low = float(np.nanmin(true_heights)) if valid.any() else 0.0
    shown = np.where(valid, true_heights, low).astype(np.float32).reshape(-1)
    indices = grid_triangles(valid) if triangles else np.empty((0, 3), dtype=np.uint32)
    return TerrainMesh(
        positions=grid_positions(heights, dy, dx),
        normals=vertex_normals(heights, dy, dx),
        ilm=np.ascontiguousarray(level, dtype=np.float32),
        heights=shown,
        valid=valid.reshape(-1),
        indices=indices,
        shape=(rows, cols),
        z_factor=float(z_factor),
    )
