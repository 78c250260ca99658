"""A terrain mesh decimated for an asset: the renderer's level-of-detail tiles, one level a tile.

Where the renderer picks each tile's level per frame from the camera
(:mod:`.lod`), an exported asset has no camera: every tile takes the coarsest
level whose geometric error is within one tolerance ε (ground units), and
neighbours of different levels meet with the renderer's crack-free edges.
ε is either given or the smallest that keeps a vertex budget.

Plain numpy; used by :mod:`ilmshade.export.asset`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["decimate", "check_max_vertices"]


def check_max_vertices(value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 3:
        raise ValueError(f"max_vertices must be a whole number of at least 3; got {value!r}")
    return int(value)


def decimate(mesh, max_vertices: int | None = None, tile_size: int | None = None, *,
             tolerance: float | None = None):
    """The mesh's triangles at the levels of detail that keep at most ``max_vertices`` vertices.

    Or, with ``tolerance`` instead, at the coarsest levels whose geometric
    error is within it.

    The renderer's tiles (:func:`ilmshade.render3d.lod.lod_terrain`): each takes
    the coarsest level whose geometric error is within a tolerance ε, the
    smallest ε of the tiles' errors for which the vertices used are at most
    ``max_vertices``; neighbours of different levels meet without cracks
    (:func:`~ilmshade.render3d.lod.level_indices` with the
    :func:`~ilmshade.render3d.lod.variant_keys`). Triangles touching nodata
    are left out, as in the full mesh.

    Parameters
    ----------
    mesh : TerrainMesh
        The full-resolution vertices (its triangles are not used).
    max_vertices : int, optional
    tile_size : int, optional
        Points per tile side (``2^k + 1``); default the renderer's.
    tolerance : float, optional
        The largest geometric error, ground units (heights times z_factor),
        instead of ``max_vertices``.

    Returns
    -------
    indices : ndarray of int64, shape (m, 3)
        Grid point numbers ``r · cols + c``, counter-clockwise seen from above.
    tolerance : float
        ε, in ground units (heights times z_factor).
    levels : ndarray of int64
        Each tile's level (−1: no data).

    Raises
    ------
    ValueError
        ``max_vertices`` is fewer than the coarsest levels keep.

    Examples
    --------
    >>> from ilmshade.render3d.mesh import terrain_mesh
    >>> z = np.add.outer(np.arange(257.0), np.arange(257.0)) % 7
    >>> tris, tol, levels = decimate(terrain_mesh(z, triangles=False), 20000)
    >>> len(np.unique(tris)) <= 20000, levels.tolist()
    (True, [1, 1, 1, 1])
    >>> decimate(terrain_mesh(z, triangles=False), tolerance=0.0)[2].tolist()  # rough: full resolution
    [0, 0, 0, 0]
    """
    from .lod import lod_terrain

    if (max_vertices is None) == (tolerance is None):
        raise ValueError("decimate takes either max_vertices or tolerance")
    if tolerance is not None and not (float(tolerance) >= 0.0 and np.isfinite(tolerance)):
        raise ValueError(f"tolerance must be a number of ground units, at least 0; got {tolerance!r}")
    rows, cols = mesh.shape
    if rows < 2 or cols < 2:
        return np.empty((0, 3), dtype=np.int64), 0.0, np.zeros(0, dtype=np.int64)
    lod = lod_terrain(mesh, tile_size)
    valid = mesh.valid.reshape(rows, cols)
    t = lod.tile_size
    errors, empty = lod.errors, lod.empty

    def levels_within(tolerance: float) -> np.ndarray:
        return np.where(empty, -1, (errors <= tolerance).sum(axis=1) - 1).astype(np.int64)

    def most_vertices(levels: np.ndarray) -> int:
        """The valid grid points the levels' vertices cover: at least the vertices used."""
        mask = np.zeros((rows, cols), dtype=bool)
        for tile, level in zip(lod.tiles, levels):
            if level >= 0:
                step = 2 ** int(level)
                r = np.minimum(tile.row + np.arange(0, t, step), rows - 1)
                c = np.minimum(tile.col + np.arange(0, t, step), cols - 1)
                mask[np.ix_(r, c)] = True
        return int(np.count_nonzero(mask & valid))

    if tolerance is not None:
        levels = levels_within(float(tolerance))
        reached = np.where(empty, 0.0, errors[np.arange(len(levels)), np.maximum(levels, 0)]) if len(levels) else 0
        return _tile_triangles(lod, levels, valid.reshape(-1)), float(np.max(reached, initial=0.0)), levels
    max_vertices = check_max_vertices(max_vertices)
    candidates = np.unique(errors[~empty]) if (~empty).any() else np.zeros(1)
    coarsest = most_vertices(levels_within(float(candidates[-1])))
    if coarsest > max_vertices:
        raise ValueError(f"max_vertices {max_vertices:,} is fewer than the coarsest level of detail keeps "
                         f"({coarsest:,} vertices); give at least {coarsest:,}")
    low, high = 0, len(candidates) - 1  # candidates[high] fits
    while low < high:
        middle = (low + high) // 2
        if most_vertices(levels_within(float(candidates[middle]))) <= max_vertices:
            high = middle
        else:
            low = middle + 1
    tolerance = float(candidates[high])
    levels = levels_within(tolerance)
    return _tile_triangles(lod, levels, valid.reshape(-1)), tolerance, levels


def _tile_triangles(lod, levels: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Every drawn tile's triangles at its level, as grid point numbers; none touching nodata."""
    from .lod import level_indices, tile_points, variant_keys

    t = lod.tile_size
    lists: dict = {}
    parts = []
    for tile, key in zip(lod.tiles, variant_keys(lod, levels)):
        if key is None:
            continue
        if key not in lists:
            lists[key] = level_indices(t, key[0], sides=key[1:]).astype(np.int64)
        tris = tile_points(lod.shape, tile.row, tile.col, t)[lists[key]]
        keep = ((tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
                & valid[tris].all(axis=1))
        parts.append(tris[keep])
    return np.concatenate(parts) if parts else np.empty((0, 3), dtype=np.int64)
