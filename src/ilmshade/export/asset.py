"""The terrain as a glTF 2.0 asset in memory: the renderer's mesh, its normals, the ILM, the shading baked.

One mesh, one node, one scene; :mod:`.gltf` encodes and writes it. The
terrain primitive holds

- ``POSITION``: the vertices of :func:`ilmshade.render3d.mesh.terrain_mesh` —
  the same cell sizes (per row for geographic rasters), z_factor and nodata
  holes as ``ilmshade render`` — in glTF's axes: +X east, +Y up, −Z north
  (a right-handed turn of the mesh's x east, y north, z up), ground units;
- ``NORMAL``: Horn's vertex normals (the 2-D shading's);
- ``_ILM``: the Intensity Level Map per vertex (float), so an engine can relight
  the terrain with ``max(0, N·L) × max(0, 1 − s·(1 − ILM))``;
- ``COLOR_0``: the shading baked — ``ilmshade.shade_color`` (Lambert × ILM ×
  colour ramp), the same numbers as ``ilmshade shade``, decoded from sRGB
  to the linear values glTF defines, so a viewer shows shade's picture;
  or with ``texture``: ``TEXCOORD_0`` and a PNG texture of shade's bytes
  (one texel a grid point, sRGB as glTF defines it), which keeps every grid
  point's shading where the mesh is decimated.

Its material is unlit (``KHR_materials_unlit``, optional: a viewer without it
falls back to a rough, non-metallic material). Triangles are the renderer's
(two a grid square, none touching nodata); indices are 16-bit when every
vertex number fits, 32-bit otherwise, so there is no 65,536-vertex limit.
Vertices no triangle uses (nodata) are left out.

Large terrains are decimated with the renderer's level of detail
(:mod:`ilmshade.render3d.lod`): the terrain cut into tiles, each drawn at the
coarsest level whose geometric error is within one tolerance — the smallest
that keeps the asset within ``max_vertices`` — with the renderer's crack-free
edges between tiles of different levels. A solid base (``base``) adds walls
and a floor (:mod:`ilmshade.render3d.base`) as a second primitive.

``asset.extras`` holds the georeference (CRS, the CRS coordinates of the
origin, the transform, cell sizes) and how the asset was made, so it can be
placed again (see ``docs/export.md``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..light import DEFAULT_LIGHT, Light
from ..render3d.base import BASE_AMBIENT, BASE_GRAY
from ..render3d.decimate import decimate
from ..render3d.lod import LOD_POINTS
from ..render3d.mesh import IndexedMesh
from .quantize import EXTENSION as QUANTIZATION
from .quantize import bytes_per_vertex, position_grid

__all__ = ["terrain_asset", "TerrainAsset", "Primitive", "FULL_RESOLUTION_POINTS", "PAGE_POINTS",
           "DEFAULT_MAX_VERTICES", "MAX_TEXTURE_SIDE", "GLTF_AXES", "check_export_size", "check_base_depth",
           "check_tolerance", "default_max_vertices", "srgb_to_linear", "linear_to_srgb"]

#: Most grid points exported at full resolution (as the renderer's full mesh: 4096 × 4096);
#: beyond, the terrain must be decimated (``lod``, ``max_vertices``).
FULL_RESOLUTION_POINTS = LOD_POINTS

#: Most vertices in a web page's terrain (a browser holds the page's text in memory three times).
PAGE_POINTS = 1 << 21

#: Vertices kept by ``lod=True`` when ``max_vertices`` is not given.
DEFAULT_MAX_VERTICES = 1_000_000

#: Longest side of the shading texture; a larger grid is resampled to fit (WebGL's common limit).
MAX_TEXTURE_SIDE = 8192


#: How the asset's axes relate to the terrain's (written into ``asset.extras``).
GLTF_AXES = "+X east, +Y up, -Z north (glTF's right-handed Y-up); ground units; heights times z_factor"

# --------------------------------------------------------------------------------------------
# Colour spaces and axes
# --------------------------------------------------------------------------------------------

def srgb_to_linear(values) -> np.ndarray:
    """The sRGB transfer function undone: display values in [0, 1] → linear light (float32).

    Examples
    --------
    >>> [round(float(v), 4) for v in srgb_to_linear([0.0, 0.5, 1.0])]
    [0.0, 0.214, 1.0]
    """
    v = np.clip(np.asarray(values, dtype=np.float32), 0.0, 1.0)
    out = v + np.float32(0.055)
    out /= np.float32(1.055)
    np.power(out, np.float32(2.4), out=out)
    low = v <= 0.04045
    out[low] = v[low] / np.float32(12.92)
    return out


def linear_to_srgb(values) -> np.ndarray:
    """Linear light in [0, 1] → sRGB display values (float64); the inverse of :func:`srgb_to_linear`.

    Examples
    --------
    >>> [round(float(v), 4) for v in linear_to_srgb(srgb_to_linear([0.02, 0.5, 0.9]))]
    [0.02, 0.5, 0.9]
    """
    v = np.clip(np.asarray(values, dtype=np.float64), 0.0, 1.0)
    return np.where(v <= 0.0031308, v * 12.92, 1.055 * v ** (1.0 / 2.4) - 0.055)


def _to_gltf(xyz: np.ndarray) -> np.ndarray:
    """(east, north, up) → glTF's (east, up, south), float32."""
    xyz = np.asarray(xyz)
    out = np.empty(xyz.shape, dtype=np.float32)
    out[:, 0] = xyz[:, 0]
    out[:, 1] = xyz[:, 2]
    out[:, 2] = -xyz[:, 1]
    out += 0.0  # no negative zeros
    return out


# --------------------------------------------------------------------------------------------
# The asset in memory
# --------------------------------------------------------------------------------------------

@dataclass
class Primitive(IndexedMesh):
    """One glTF primitive's arrays, in glTF's axes.

    Attributes
    ----------
    name : str
    positions, normals : ndarray of float32, shape (n, 3)
    ilm : ndarray of float32, shape (n,)
    indices : ndarray of uint32, shape (m, 3)
    colors : ndarray of float32, shape (n, 3), optional
        Linear RGB (``COLOR_0``).
    uvs : ndarray of float32, shape (n, 2), optional
        ``TEXCOORD_0`` into the shading texture.
    """

    name: str
    positions: np.ndarray
    normals: np.ndarray
    ilm: np.ndarray
    indices: np.ndarray
    colors: np.ndarray | None = None
    uvs: np.ndarray | None = None


@dataclass
class TerrainAsset:
    """What is written: the terrain (and base) primitives, the texture, the extras.

    Attributes
    ----------
    terrain : Primitive
    base : Primitive or None
    texture : bytes or None
        The PNG of the shading, when baked as a texture.
    grid_index : ndarray of int64
        For each terrain vertex, its grid point ``r · cols + c``.
    extras : dict
        ``asset.extras``: georeference and how the asset was made.
    page : dict
        What the web page needs besides the asset (the ramp, the shading, the camera's bounds).
    quantized : bool
        Written with 16-bit attributes (``KHR_mesh_quantization``, :mod:`.quantize`).
    """

    terrain: Primitive
    base: Primitive | None
    texture: bytes | None
    grid_index: np.ndarray
    extras: dict
    page: dict = field(default_factory=dict)
    quantized: bool = False

    @property
    def primitives(self) -> list[Primitive]:
        return [self.terrain] + ([self.base] if self.base is not None else [])

    @property
    def vertex_count(self) -> int:
        return sum(p.vertex_count for p in self.primitives)

    @property
    def triangle_count(self) -> int:
        return sum(p.triangle_count for p in self.primitives)


# --------------------------------------------------------------------------------------------
# Checks before any work
# --------------------------------------------------------------------------------------------

def check_export_size(shape, kind: str, decimated: bool, max_vertices: int | None = None, *,
                      how: str = "max_bytes, tolerance or max_vertices (leave out full_resolution=True)") -> None:
    """Refuse a terrain too large to export at full resolution, or a vertex budget too large.

    Parameters
    ----------
    shape : (rows, cols)
    kind : str
        A value of :data:`ilmshade.export.gltf.FORMATS`: a page holds at most :data:`PAGE_POINTS`.
    decimated : bool
        Level of detail asked for.
    max_vertices : int, optional
        The budget asked for.
    how : str
        How the caller asks for decimation, for the message (``--max-size`` on the command line).

    Raises
    ------
    RasterTooLargeError

    Examples
    --------
    >>> check_export_size((5000, 5000), "GLB", decimated=False)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ilmshade.errors.RasterTooLargeError: 5000 × 5000 = 25,000,000 points, more than the 16,777,216 ...
    """
    from ..errors import RasterTooLargeError

    rows, cols = (int(v) for v in shape)
    most = PAGE_POINTS if kind == "HTML" else FULL_RESOLUTION_POINTS
    if max_vertices is not None and max_vertices > most:
        raise RasterTooLargeError(f"max_vertices {max_vertices:,} is more than the {most:,} vertices a "
                                  f"{kind} export holds; give at most {most:,}")
    if not decimated and rows * cols > most:
        raise RasterTooLargeError(f"{rows} × {cols} = {rows * cols:,} points, more than the {most:,} exported "
                                  f"at full resolution to {kind}; decimate it with {how}")


def check_base_depth(value) -> float | None:
    """The base's depth below the lowest point: None (the default) or a positive number of ground units."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or value <= 0:
        raise ValueError(f"base depth must be a positive number of ground units; got {value!r}")
    return float(value)


def check_tolerance(value) -> float:
    """A geometric error in ground units: a number, at least 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or value < 0:
        raise ValueError(f"tolerance must be a number of ground units, at least 0; got {value!r}")
    return float(value)


def default_max_vertices(kind: str) -> int:
    """The budget of ``lod=True`` (``--lod``) without ``max_vertices``.

    :data:`DEFAULT_MAX_VERTICES`, or the format's limit where that is lower.
    """
    return min(DEFAULT_MAX_VERTICES, PAGE_POINTS if kind == "HTML" else FULL_RESOLUTION_POINTS)


# --------------------------------------------------------------------------------------------
# Building the asset
# --------------------------------------------------------------------------------------------

def _compact(tris: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The vertices the triangles use (grid numbers, in order) and the triangles renumbered."""
    used = np.zeros(n, dtype=bool)
    used[tris.reshape(-1)] = True
    if used.all():
        return np.arange(n, dtype=np.int64), np.ascontiguousarray(tris, dtype=np.uint32)
    number = np.cumsum(used, dtype=np.int64) - 1
    return np.flatnonzero(used), np.ascontiguousarray(number[tris], dtype=np.uint32)


def _png(rgb: np.ndarray) -> bytes:
    """shade's bytes of an RGB float grid (1 + 254·I, 0 = nodata) as a PNG, at most MAX_TEXTURE_SIDE a side."""
    import io

    from PIL import Image

    from ..encoding import intensity_to_byte

    image = Image.fromarray(np.ascontiguousarray(intensity_to_byte(rgb)), mode="RGB")
    if max(image.size) > MAX_TEXTURE_SIDE:
        scale = MAX_TEXTURE_SIDE / max(image.size)
        image = image.resize((max(1, round(image.size[0] * scale)), max(1, round(image.size[1] * scale))),
                             Image.Resampling.BOX)
    out = io.BytesIO()
    image.save(out, format="PNG", compress_level=1)
    return out.getvalue()


def _georeference(hm, mesh, dy: np.ndarray, dx: np.ndarray) -> dict:
    """Where the asset's origin is and how large its cells are, for ``asset.extras``; ``mesh``: the
    :class:`~ilmshade.render3d.mesh.TerrainMesh` exported (its shape and z-factor)."""
    from ..terrain import Heightmap

    rows, cols = mesh.shape
    z_factor = mesh.z_factor
    middle = rows // 2
    geo: dict[str, Any] = {"axes": GLTF_AXES, "crs": None, "epsg": None, "origin": None, "transform": None,
                           "cell_size": [float(dy[middle]), float(dx[middle])], "shape": [rows, cols],
                           "z_factor": float(z_factor)}
    geo["origin_is"] = "the grid's centre: column (cols - 1) / 2, midway between the first and last rows"
    if not bool(np.all(dx == dx[0])) or not bool(np.all(dy == dy[0])):
        geo["cell_size_north_row"] = [float(dy[0]), float(dx[0])]
        geo["cell_size_south_row"] = [float(dy[-1]), float(dx[-1])]
    if isinstance(hm, Heightmap):
        if hm.crs is not None:
            geo["crs"] = hm.crs.to_wkt()
            epsg = hm.crs.to_epsg()
            geo["epsg"] = int(epsg) if epsg is not None else None
            geo["geographic"] = bool(hm.crs.is_geographic)
        if hm.transform is not None:
            t = hm.transform
            geo["transform"] = [t.c, t.a, t.b, t.f, t.d, t.e]  # GDAL's order, north-up
            col, row = (cols - 1) / 2.0 + 0.5, (rows - 1) / 2.0 + 0.5  # the centre point, pixel corners at 0
            geo["origin"] = [float(t.c + t.a * col + t.b * row), float(t.f + t.d * col + t.e * row), 0.0]
        geo["cell_size_from"] = hm.cellsize_source
    return geo


def terrain_asset(hm, ilm: np.ndarray, *, light: Light = DEFAULT_LIGHT, cellsize=None,
                  strength: float = 1.0, contrast: tuple[float, float] | None = None,
                  color="gray", texture: bool = False, max_vertices: int | None = None,
                  base: bool = False, base_depth: float | None = None, tile_size: int | None = None,
                  describe: dict | None = None, tolerance: float | None = None, max_bytes: int | None = None,
                  quantize: bool = False, kind: str = "GLB", drape: np.ndarray | None = None) -> TerrainAsset:
    """The arrays of the asset of a heightmap and its ILM (nothing is written).

    Parameters
    ----------
    hm : Heightmap or ndarray
    ilm : ndarray
        Its ILM, computed with the light's z-factor.
    light : Light
        The light baked (its azimuth and altitude, :func:`ilmshade.shade`) and the
        mesh's exaggeration (its z-factor, as :func:`ilmshade.render3d.mesh.terrain_mesh`'s).
    cellsize
        As for :func:`ilmshade.render3d.mesh.terrain_mesh`.
    strength
        How much the ILM darkens (:func:`ilmshade.shade`).
    contrast : (low, high), optional
        The darkening's stretch, resolved (:func:`ilmshade.contrast.resolve_contrast`).
    color : str, path or ColorRamp
    texture : bool
        Bake the shading as a PNG texture instead of vertex colours.
    max_vertices : int, optional
        Decimate with level of detail to at most this many terrain vertices.
    base : bool
        Add walls and a floor.
    base_depth : float, optional
        How far below the lowest point the floor is, ground units (heights × z_factor);
        default :func:`ilmshade.render3d.base.default_floor`'s.
    tile_size : int, optional
        The level-of-detail tiles' side (``2^k + 1``).
    describe : dict, optional
        More to record in ``asset.extras["ilmshade"]`` (the ILM's parameters, the source).
    tolerance : float, optional
        Decimate to the coarsest levels within this geometric error (ground units).
    max_bytes : int, optional
        Keep the file within this many bytes: the full mesh where it fits, else
        decimated to fit (:mod:`.size`). At most one of ``max_vertices``,
        ``tolerance`` and ``max_bytes``; none of them: full resolution.
    quantize : bool
        16-bit attributes (``KHR_mesh_quantization``, :mod:`.quantize`).
    kind : str
        The format (a value of :data:`ilmshade.export.gltf.FORMATS`) ``max_bytes`` is for.
    drape : ndarray, shape (rows, cols, 3), optional
        Colours on the grid (:func:`ilmshade.io.drape.read_drape`) baked in place of the
        ramp's: ``drape × Lambert × level``; the ramp's where they are NaN.

    Returns
    -------
    TerrainAsset
    """
    from ..color import resolve_color
    from ..kernels.horn import light_vector
    from ..lighting import shade_color
    from ..render3d.base import base_geometry, default_floor, grid_outline
    from ..render3d.mesh import terrain_mesh
    from ..terrain import as_grid

    ramp = resolve_color(color)
    azimuth, altitude, z_factor = light.azimuth, light.altitude, light.z_factor
    _, dy, dx = as_grid(hm, cellsize, z_factor)
    if sum(v is not None for v in (max_vertices, tolerance, max_bytes)) > 1:
        raise ValueError("give at most one of max_vertices, tolerance and max_bytes")
    whole = max_vertices is None and tolerance is None and max_bytes is None
    mesh = terrain_mesh(hm, ilm, z_factor, cellsize=cellsize, triangles=whole)
    rows, cols = mesh.shape
    rgb = shade_color(hm, ramp, azimuth, altitude, cellsize, z_factor, ilm=ilm, strength=strength,
                      contrast="none" if contrast is None else contrast)
    if drape is not None:  # the image's colours times the same intensity (gray: I in each channel)
        intensity = shade_color(hm, "gray", azimuth, altitude, cellsize, z_factor, ilm=ilm, strength=strength,
                                contrast="none" if contrast is None else contrast)
        rgb = np.where(np.isfinite(drape), intensity * drape, rgb).astype(np.float32)
    png = _png(rgb) if texture else None
    reached = None
    if max_vertices is not None:
        tris, reached, _ = decimate(mesh, int(max_vertices), tile_size)
    elif tolerance is not None:
        tris, reached, _ = decimate(mesh, tile_size=tile_size, tolerance=tolerance)
    elif max_bytes is not None:
        from .size import fitted_triangles, mesh_budget

        page_bytes = None
        if kind == "HTML":
            from .page import page_overhead

            page_bytes = page_overhead()
        budget = mesh_budget(max_bytes, page_bytes=page_bytes, texture_bytes=len(png or b""))
        outline = 2 * (rows + cols)
        walls = outline * (4 * bytes_per_vertex(quantized=quantize, texture=False) + 24) if base else 0
        most = PAGE_POINTS if kind == "HTML" else FULL_RESOLUTION_POINTS
        tris, reached, max_vertices = fitted_triangles(mesh, budget, quantized=quantize, texture=texture,
                                                       extra_bytes=walls, tile_size=tile_size, most_vertices=most)
    else:
        tris = mesh.indices
    grid_index, indices = _compact(tris, rows * cols)
    if not len(indices):
        raise ValueError("the terrain has no triangle to export: it needs at least 2 × 2 points with data")

    positions = mesh.positions[grid_index]
    terrain = Primitive(name="terrain", positions=_to_gltf(positions), normals=_to_gltf(mesh.normals[grid_index]),
                        ilm=np.ascontiguousarray(mesh.ilm[grid_index], dtype=np.float32), indices=indices)
    if texture:
        r, c = np.divmod(grid_index, cols)
        terrain.uvs = np.ascontiguousarray(np.stack([(c + 0.5) / cols, (r + 0.5) / rows], axis=1),
                                           dtype=np.float32)
    else:
        terrain.colors = srgb_to_linear(rgb.reshape(-1, 3)[grid_index])

    low, high = float(positions[:, 2].min()), float(positions[:, 2].max())
    base_part = None
    floor = None
    if base:
        extent = float(np.ptp(positions[:, :2], axis=0).max())
        depth = check_base_depth(base_depth)
        floor = default_floor(low, high, extent) if depth is None else low - depth
        solid = base_geometry(positions, indices, mesh.positions[grid_outline(mesh.shape)], floor=floor)
        toward = np.asarray(light_vector(light), dtype=np.float64)
        lambert = np.maximum(solid.normals.astype(np.float64) @ toward, 0.0)
        lit = BASE_GRAY * (BASE_AMBIENT + (1.0 - BASE_AMBIENT) * lambert)
        base_part = Primitive(name="base", positions=_to_gltf(solid.positions), normals=_to_gltf(solid.normals),
                              ilm=np.ones(solid.vertex_count, dtype=np.float32), indices=solid.indices,
                              colors=np.repeat(srgb_to_linear(lit)[:, None], 3, axis=1))

    heights = mesh.height_range
    made: dict[str, Any] = {
        "shape": [rows, cols], "z_factor": float(z_factor), "height_range": list(heights),
        "vertices": int(len(grid_index)), "triangles": int(len(indices)),
        "level_of_detail": None if reached is None else {
            "max_vertices": None if max_vertices is None else int(max_vertices), "tolerance": reached,
            "chosen_for": ("max_bytes" if max_bytes is not None else
                           "tolerance" if tolerance is not None else "max_vertices"),
            "max_bytes": max_bytes, "tolerance_asked": tolerance},
        "shading": {"equation": "max(0, N.L) * max(0, 1 - strength * d) * ramp(height), d = 1 - ILM "
                                "(or clamp((1 - ILM - low) / (high - low), 0, 1) with a contrast stretch)",
                    "light_azimuth": float(azimuth), "light_altitude": float(altitude),
                    "strength": float(strength), "contrast": None if contrast is None else list(contrast),
                    "color": str(color) if isinstance(color, (str, os.PathLike)) else "ramp",
                    "baked_as": "texture (sRGB)" if texture else "COLOR_0 (linear)"},
        "attributes": {"_ILM": "the Intensity Level Map per vertex, 0..1 (1 = nothing higher within reach)"},
        "base": None if floor is None else {"floor": floor},
    }
    made.update(describe or {})
    extras = {"georeference": _georeference(hm, mesh, dy, dx), "ilmshade": made}
    page = {"height_range": heights, "ramp": ramp, "color": color, "light": (float(azimuth), float(altitude)),
            "strength": float(strength), "contrast": contrast, "bounds": mesh.bounds,
            "framing": mesh.framing_points()}
    if quantize:
        everything = np.concatenate([p.positions for p in ([terrain] + ([base_part] if base_part else []))])
        _, _, step = position_grid(everything)
        made["quantization"] = {"extension": QUANTIZATION, "position_step": step,
                                "attributes": "POSITION int16 (node translation and scale); NORMAL int16, "
                                              "_ILM, COLOR_0 and TEXCOORD_0 uint16, normalized"}
    return TerrainAsset(terrain=terrain, base=base_part, texture=png, grid_index=grid_index, extras=extras,
                        page=page, quantized=quantize)
