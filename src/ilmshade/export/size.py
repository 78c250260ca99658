"""Which mesh an export keeps: the whole grid where it fits the file size asked for, else decimated to fit.

``ilmshade export`` (and :func:`ilmshade.export_gltf`) write at most
:data:`DEFAULT_MAX_BYTES` by default: the full mesh where its asset fits, else
the renderer's level of detail (:func:`ilmshade.render3d.decimate.decimate`)
with the smallest geometric error whose asset fits. The vertices the budget
allows come from the bytes a vertex costs (:mod:`.quantize`) and about two
triangles a vertex; the asset built is then measured and, where the estimate
was short, decimated again with a budget shrunk by the overshoot.

A page (``.html``) holds the GLB in base64 (4 bytes for 3) besides three.js:
its budget is the file's less the page's own size, times 3/4.

Plain numpy.
"""

from __future__ import annotations

import math

import numpy as np

from .quantize import bytes_per_vertex, triangle_bytes

__all__ = ["DEFAULT_MAX_BYTES", "check_max_bytes", "mesh_budget", "asset_bytes", "fitted_triangles"]

#: The largest file ``export`` writes by default, bytes (16 MB).
DEFAULT_MAX_BYTES = 16_000_000

#: Room left for the glTF JSON (the extras, the accessors), bytes.
JSON_ROOM = 32_768

#: Tries at shrinking the vertex budget before giving the last result.
TRIES = 6


def check_max_bytes(value) -> int:
    """A file size in bytes: a whole number of at least 100 kB."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or value < 100_000:
        raise ValueError(f"max_bytes must be a number of bytes, at least 100,000; got {value!r}")
    return int(value)


def mesh_budget(max_bytes: int, *, page_bytes: int | None = None, texture_bytes: int = 0) -> int:
    """Bytes the meshes' binary buffer may take in a file of ``max_bytes``.

    ``page_bytes``: the page's own size (three.js, the viewer) for a ``.html``,
    whose GLB is written in base64.

    Examples
    --------
    >>> mesh_budget(16_000_000)
    15967232
    >>> mesh_budget(16_000_000, page_bytes=1_200_000)
    11067232
    """
    room = max_bytes
    if page_bytes is not None:
        room = (max_bytes - page_bytes) * 3 // 4
    return max(0, room - JSON_ROOM - int(texture_bytes))


def asset_bytes(vertices: int, triangles: int, *, quantized: bool, texture: bool) -> int:
    """The terrain's attributes and indices, bytes.

    Examples
    --------
    >>> asset_bytes(1_000_000, 1_996_002, quantized=True, texture=False)
    51952024
    """
    return vertices * bytes_per_vertex(quantized=quantized, texture=texture) + triangles * triangle_bytes(vertices)


def _vertices_for(budget: int, *, quantized: bool, texture: bool) -> int:
    """The vertices of about two triangles each that ``budget`` bytes hold."""
    per = bytes_per_vertex(quantized=quantized, texture=texture)
    small = budget // (per + 2 * triangle_bytes(1))
    if small <= 65535:
        return int(small)
    return int(max(65536, budget // (per + 2 * triangle_bytes(65536))))


def fitted_triangles(mesh, budget: int, *, quantized: bool, texture: bool, extra_bytes: int = 0,
                     tile_size: int | None = None, most_vertices: int | None = None):
    """The triangles that keep the terrain's buffer within ``budget`` bytes.

    Parameters
    ----------
    mesh : TerrainMesh
        The full-resolution vertices (with or without its triangles).
    budget : int
        Bytes for the whole buffer (:func:`mesh_budget`).
    quantized, texture : bool
        How the vertices are stored (:func:`ilmshade.export.quantize.bytes_per_vertex`).
    extra_bytes : int
        Bytes of the buffer besides the terrain (a base).
    tile_size : int, optional
        The level-of-detail tiles' side.
    most_vertices : int, optional
        The format's most vertices (:func:`ilmshade.export.asset.check_export_size`), whatever the size.

    Returns
    -------
    indices : ndarray, shape (m, 3)
        Grid point numbers.
    tolerance : float or None
        The geometric error in ground units; None for the full mesh.
    max_vertices : int or None
        The vertex budget the decimation kept.

    Raises
    ------
    ValueError
        The budget is too small for the coarsest level.
    """
    from ..render3d.decimate import decimate
    from ..render3d.mesh import grid_triangles

    rows, cols = mesh.shape
    room = budget - extra_bytes
    valid = mesh.valid.reshape(rows, cols)
    points = int(np.count_nonzero(valid))
    whole = asset_bytes(points, 2 * max(rows - 1, 0) * max(cols - 1, 0), quantized=quantized, texture=texture)
    if whole <= room and (most_vertices is None or points <= most_vertices):
        tris = mesh.indices if len(mesh.indices) else grid_triangles(valid)
        return tris, None, None
    vertices = max(3, _vertices_for(room, quantized=quantized, texture=texture))
    if most_vertices is not None:
        vertices = min(vertices, most_vertices)
    for _ in range(TRIES):
        try:
            tris, tolerance, _ = decimate(mesh, vertices, tile_size)
        except ValueError:
            raise ValueError(f"{room:,} bytes hold fewer vertices ({vertices:,}) than the coarsest level of "
                             "detail keeps; give a larger size") from None
        used = len(np.unique(tris))
        size = asset_bytes(used, len(tris), quantized=quantized, texture=texture)
        if size <= room:
            return tris, tolerance, vertices
        vertices = max(3, int(vertices * room / size * 0.98))
    return tris, tolerance, vertices
