"""A solid base under the terrain, in plain numpy: walls from the mesh's open edges down to a floor.

The terrain mesh (:mod:`.mesh`) is a surface; a model printed, placed in a
scene or shown as a block diagram wants a solid. :func:`base_geometry` adds

- **walls**: one vertical quad under every *open edge* of the mesh — an edge
  that belongs to one triangle only. That is the outer border of the grid,
  and just as well the rim of every nodata hole and the border of a mesh
  decimated by level of detail (whatever triangles it keeps); each wall faces
  away from the surface it hangs from (out of the terrain, into a hole);
- **a floor**: a flat polygon at height ``floor`` under the given outline
  (:func:`grid_outline`: the grid's outer ring of points), facing down.

Axes as the mesh's: x east, y north, z up, ground units. Walls and floor get
their own vertices (flat normals: horizontal out of each wall, (0, 0, −1) for
the floor), so the returned arrays are appended to the mesh's, their indices
offset by the mesh's vertex count. Nothing here needs OpenGL.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import IndexedMesh

#: Gray of the base's walls and floor (sRGB), and the share of it lit whatever the light:
#: ``BASE_GRAY × (BASE_AMBIENT + (1 − BASE_AMBIENT) · max(0, N·L))``, so no wall is black.
BASE_GRAY = 0.6
BASE_AMBIENT = 0.4

__all__ = ["BaseGeometry", "base_geometry", "outline_base", "open_edges", "grid_outline", "default_floor"]


@dataclass
class BaseGeometry(IndexedMesh):
    """The base's own vertex and index arrays.

    Attributes
    ----------
    positions : ndarray of float32, shape (k, 3)
        x east, y north, z up.
    normals : ndarray of float32, shape (k, 3)
        Unit normals: horizontal on the walls, (0, 0, −1) on the floor.
    indices : ndarray of uint32, shape (m, 3)
        Triangles numbering the base's own vertices from 0 (add the mesh's
        vertex count to append them to it); counter-clockwise seen from
        outside the solid.
    top : ndarray of int64, shape (k,)
        For each base vertex, the mesh vertex it hangs from (the top of its
        wall, or the one straight above its bottom), −1 for the floor's.
    floor : float
        Height of the floor.
    """

    positions: np.ndarray
    normals: np.ndarray
    indices: np.ndarray
    top: np.ndarray
    floor: float


def open_edges(indices: np.ndarray) -> np.ndarray:
    """The edges that belong to one triangle only, directed as that triangle runs them.

    Parameters
    ----------
    indices : ndarray, shape (m, 3)
        Triangles, counter-clockwise seen from above.

    Returns
    -------
    ndarray of int64, shape (k, 2)
        ``(a, b)`` per open edge: the surface lies to the left of a → b seen
        from above, so outside is to the right.

    Examples
    --------
    Two triangles of one square: its four sides are open, the diagonal is not.

    >>> open_edges(np.array([[0, 2, 1], [1, 2, 3]])).tolist()
    [[0, 2], [2, 3], [1, 0], [3, 1]]
    """
    tris = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
    if not len(tris):
        return np.empty((0, 2), dtype=np.int64)
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    n = int(tris.max()) + 1
    keys = np.minimum(edges[:, 0], edges[:, 1]) * n + np.maximum(edges[:, 0], edges[:, 1])
    _, first, counts = np.unique(keys, return_index=True, return_counts=True)
    return edges[np.sort(first[counts == 1])]


def grid_outline(shape: tuple[int, int]) -> np.ndarray:
    """Vertex numbers ``r · cols + c`` of a grid's outer ring, counter-clockwise seen from above.

    From the south-west corner east along the south row, north up the east
    column, west along the north row and south down the west column; each
    corner once.

    Examples
    --------
    >>> grid_outline((3, 3)).tolist()
    [6, 7, 8, 5, 2, 1, 0, 3]
    """
    rows, cols = (int(v) for v in shape)
    if rows < 2 or cols < 2:
        return np.empty(0, dtype=np.int64)
    grid = np.arange(rows * cols, dtype=np.int64).reshape(rows, cols)
    return np.concatenate([grid[-1, :], grid[-2::-1, -1], grid[0, -2::-1], grid[1:-1, 0]])


def default_floor(z_low: float, z_high: float, width: float) -> float:
    """A floor below the lowest point: a tenth of the relief down, at least 1/50 of the width.

    Examples
    --------
    >>> default_floor(100.0, 600.0, 1000.0), default_floor(0.0, 0.0, 1000.0)
    (50.0, -20.0)
    """
    return float(z_low) - max(0.1 * (float(z_high) - float(z_low)), 0.02 * float(width), 1e-6)


def base_geometry(positions: np.ndarray, indices: np.ndarray, outline: np.ndarray, *,
                  floor: float) -> BaseGeometry:
    """Walls under every open edge of a mesh down to ``floor``, and the floor under ``outline``.

    Parameters
    ----------
    positions : ndarray, shape (n, 3)
        The mesh's vertices (x east, y north, z up).
    indices : ndarray, shape (m, 3)
        Its triangles, counter-clockwise seen from above.
    outline : ndarray, shape (k, 3) or (k,)
        The floor's polygon, counter-clockwise seen from above: points (their
        z is ignored), or vertex numbers into ``positions``
        (:func:`grid_outline`). The floor is a fan from the outline's centre,
        which suits the (star-shaped) outline of a grid.
    floor : float
        Height of the floor; below the lowest vertex.

    Returns
    -------
    BaseGeometry

    Raises
    ------
    ValueError
        ``floor`` is not finite or not below every vertex the triangles use.

    Examples
    --------
    One square of 2 × 2 points: four walls of two triangles, a floor of four.

    >>> p = np.array([[0, 1, 5], [1, 1, 5], [0, 0, 5], [1, 0, 5]], dtype=np.float32)
    >>> base = base_geometry(p, np.array([[0, 2, 1], [1, 2, 3]]), grid_outline((2, 2)), floor=0.0)
    >>> base.vertex_count, base.triangle_count
    (21, 12)
    >>> sorted({tuple(float(v) for v in n) for n in base.normals})
    [(-1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)]
    """
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    tris = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
    floor = float(floor)
    if not np.isfinite(floor):
        raise ValueError(f"the base's floor must be a finite height; got {floor!r}")
    if len(tris):
        lowest = float(pos[np.unique(tris), 2].min())
        if floor >= lowest:
            raise ValueError(f"the base's floor ({floor:g}) must be below the lowest point ({lowest:g})")

    return _walls_and_floor(pos, open_edges(tris), outline, floor, bool(len(tris)))


#: Wall segments of :func:`outline_base` at most: longer rings are walled in runs of points.
MOST_WALLS = 1024


def outline_base(positions: np.ndarray, shape: tuple[int, int], *, floor: float,
                 most_walls: int | None = MOST_WALLS) -> BaseGeometry:
    """Walls under a grid's outer ring only, down to ``floor``, and the floor: the renderer's base.

    Unlike :func:`base_geometry` it needs no triangles (the renderer's tiles
    have none of their own) and leaves nodata holes without walls: a block
    diagram's sides. ``positions``: the grid's points, row by row (a
    :class:`~ilmshade.render3d.mesh.TerrainMesh`'s), with the heights of any
    nodata points on the ring filled in by the caller. A ring of more than
    ``most_walls`` points is walled in runs of points (each wall spans a run,
    its top at the run's highest point, so no gap opens under the terrain's
    edge): thousands of one-cell walls cost a software renderer more than the
    terrain itself. None: a wall under every ring edge.

    Examples
    --------
    >>> p = np.array([[0, 1, 5], [1, 1, 5], [0, 0, 5], [1, 0, 5]], dtype=np.float32)
    >>> base = outline_base(p, (2, 2), floor=0.0)
    >>> base.vertex_count, base.triangle_count  # four walls of two triangles, a floor of four
    (21, 12)
    """
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    ring = grid_outline(shape)
    floor = float(floor)
    if not np.isfinite(floor):
        raise ValueError(f"the base's floor must be a finite height; got {floor!r}")
    if len(ring) and floor >= float(pos[ring, 2].min()):
        raise ValueError(f"the base's floor ({floor:g}) must be below the lowest point "
                         f"({float(pos[ring, 2].min()):g})")
    if most_walls is not None and len(ring) > most_walls:
        # Runs of `step` ring points: the wall from each run's first point to the next run's, its
        # top at the highest point in between (the corners always start a run: walls stay straight).
        step = -(-len(ring) // int(most_walls))
        rows, cols = shape
        corner_at = np.nonzero(np.isin(ring, [(rows - 1) * cols, rows * cols - 1, cols - 1, 0]))[0]
        starts = np.unique(np.concatenate([np.arange(0, len(ring), step), corner_at]))
        ends = np.append(starts[1:], len(ring))
        tops = np.array([pos[ring[np.arange(a, b + 1) % len(ring)], 2].max() for a, b in zip(starts, ends)])
        pos = pos.copy()
        kept = ring[starts]
        pos[kept, 2] = np.maximum(pos[kept, 2], np.maximum(tops, np.roll(tops, 1)))
        ring_walls = kept
    else:
        ring_walls = ring
    # The ring runs counter-clockwise seen from above: the surface is on the left of a → b.
    edges = (np.stack([ring_walls, np.roll(ring_walls, -1)], axis=1) if len(ring_walls)
             else np.empty((0, 2), dtype=np.int64))
    # The floor under the four corners only: four triangles, where a fan from every ring point
    # would rasterise thousands of slivers over the whole footprint each frame.
    rows, cols = shape
    corners = np.array([(rows - 1) * cols, rows * cols - 1, cols - 1, 0]) if len(ring) else ring
    return _walls_and_floor(pos, edges, corners, floor, bool(len(ring)))


def _walls_and_floor(pos: np.ndarray, edges: np.ndarray, outline, floor: float, any_surface: bool) -> BaseGeometry:
    """Walls under ``edges`` (a → b, the surface on the left) and a floor under ``outline``."""
    # Walls: a → b along the surface's edge, the surface on the left; the quad a, b, b', a' faces right.
    a, b = pos[edges[:, 0]], pos[edges[:, 1]]
    k = len(edges)
    along = b[:, :2] - a[:, :2]
    length = np.hypot(along[:, 0], along[:, 1])
    length = np.where(length > 0, length, 1.0)
    out = np.stack([along[:, 1] / length, -along[:, 0] / length, np.zeros(k)], axis=1)
    a_low, b_low = a.copy(), b.copy()
    a_low[:, 2] = floor
    b_low[:, 2] = floor
    wall_positions = np.stack([a, b, b_low, a_low], axis=1).reshape(-1, 3)  # 4 per edge
    wall_normals = np.repeat(out, 4, axis=0)
    first = 4 * np.arange(k, dtype=np.int64)[:, None]
    # (a, a', b') and (a, b', b): counter-clockwise seen from outside.
    wall_tris = np.concatenate([first + [0, 3, 2], first + [0, 2, 1]], axis=1).reshape(-1, 3)
    wall_top = np.stack([edges[:, 0], edges[:, 1], edges[:, 1], edges[:, 0]], axis=1).reshape(-1)

    # Floor: a fan from the outline's centre, facing down: (centre, p[i+1], p[i]).
    ring = np.asarray(outline)
    if ring.ndim == 1:
        ring = pos[ring.astype(np.int64)] if ring.size else np.empty((0, 3))
    ring = np.asarray(ring, dtype=np.float64).reshape(-1, 3)
    if len(ring) >= 3 and any_surface:
        centre = ring.mean(axis=0)
        floor_positions = np.vstack([ring, centre[None]])
        floor_positions[:, 2] = floor
        m = len(ring)
        i = np.arange(m, dtype=np.int64)
        floor_tris = np.stack([np.full(m, m), (i + 1) % m, i], axis=1) + len(wall_positions)
    else:
        floor_positions = np.empty((0, 3))
        floor_tris = np.empty((0, 3), dtype=np.int64)
    floor_normals = np.tile([0.0, 0.0, -1.0], (len(floor_positions), 1))

    return BaseGeometry(
        positions=np.ascontiguousarray(np.vstack([wall_positions, floor_positions]), dtype=np.float32),
        normals=np.ascontiguousarray(np.vstack([wall_normals, floor_normals]), dtype=np.float32) + 0.0,
        indices=np.ascontiguousarray(np.vstack([wall_tris, floor_tris]), dtype=np.uint32),
        top=np.concatenate([wall_top, np.full(len(floor_positions), -1, dtype=np.int64)]),
        floor=floor,
    )
