"""The terrain's GPU resources in one moderngl context, and drawing them.

:class:`TerrainScene` is used both by the headless renderer
(:mod:`ilmshade.render3d.offscreen`) and by the desktop viewer; it takes the
context it is given (never a global one) and draws a full
:class:`~ilmshade.render3d.mesh.TerrainMesh` with one call, or a tiled
:class:`~ilmshade.render3d.lod.LodTerrain` with one call per visible tile at
the level :func:`~ilmshade.render3d.lod.select_levels` picks.

Each vertex attribute has its own buffer, so switching the ILM parameters
rewrites only the ILM buffer; switching the ILM on or off, moving the light
or the camera changes uniforms only — nothing per vertex (Table 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..contrast import check_contrast
from ..light import DEFAULT_LIGHT, Light
from ..validation import check_strength
from .lod import DEFAULT_TOLERANCE, LodTerrain, level_indices, select_levels, shadow_levels, variant_keys
from .mesh import TerrainMesh

__all__ = ["Shading", "TerrainScene", "DrawStats", "load_program", "shader_source",
           "BACKGROUND", "RAMP_SIZE", "ATTRIBUTES"]

#: Colour of the sky behind the terrain (RGB in 0..1).
BACKGROUND = (0.80, 0.85, 0.91)

#: Tile index lists kept before the cache is emptied (the tiled path makes them on first use).
MAX_INDEX_LISTS = 256

#: GL_RENDERER names of CPU renderers (anisotropic filtering off by default there).
SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "software")

#: Entries of the colour-ramp texture.
RAMP_SIZE = 1024

#: Texels of the shadow map a side (2048: a 1000 × 1000-point terrain gets about two texels a
#: cell; the depth pass costs about 10 ms on llvmpipe, once per light and geometry).
SHADOW_MAP_SIZE = 2048

#: Screen-space error of the tiled path's levels in the shadow pass, shadow-map texels.
SHADOW_TOLERANCE = 1.0

#: Vertex attributes: shader name, mesh field, components.
ATTRIBUTES = (("in_position", "positions", 3), ("in_normal", "normals", 3), ("in_ilm", "ilm", 1),
              ("in_height", "heights", 1), ("in_valid", "valid", 1))


def shader_source(name: str) -> str:
    """The text of ``shaders/<name>.glsl``."""
    path = resources.files("ilmshade.render3d").joinpath("shaders", f"{name}.glsl")
    return path.read_text(encoding="utf-8")


def _stage(source: str, define: str) -> str:
    """The source with ``#define <define>`` right after its ``#version`` line."""
    head, sep, rest = source.partition("\n")
    if not head.startswith("#version"):
        raise ValueError("a shader file must start with its #version line")
    return f"{head}\n#define {define}\n{rest}"


def load_program(ctx, name: str):
    """Compile ``shaders/<name>.glsl``: one file, its vertex and fragment parts chosen by defines.

    Parameters
    ----------
    ctx : moderngl.Context
    name : str
        ``"terrain"`` or ``"overlay"``.

    Returns
    -------
    moderngl.Program
    """
    source = shader_source(name)
    return ctx.program(vertex_shader=_stage(source, "VERTEX_SHADER"),
                       fragment_shader=_stage(source, "FRAGMENT_SHADER"))


def _number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number; got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Shading:
    """What the fragment shader is told each frame (all uniforms, nothing per vertex).

    Parameters
    ----------
    light : Light
        Where the light comes from (:class:`ilmshade.light.Light`: degrees
        clockwise from north, SPEC §3, and above the horizon, 0..90; default
        315°, 45°). Only its direction is used here: the mesh holds the z-factor.
    ilm : bool
        Multiply by the ILM (True) or show Lambert alone.
    strength : float
        ``s`` ≥ 0: ``I = I_L × max(0, 1 − s·d)`` with ``d = 1 − ILM`` (SPEC §4); 1
        is the paper's.
    contrast : (low, high), optional
        The darkening stretched between these two numbers first, as in 2-D
        (:func:`ilmshade.contrast.stretch`; resolve ``"auto"`` with
        :func:`ilmshade.contrast.resolve_contrast` on the full-resolution ILM).
    shadows : bool
        Cast shadows (a shadow map from the light): where the light is
        blocked, the direct term is 0.
    ambient : float
        0..1: the share of the light that reaches every point, whatever its
        slope or shadow: ``I = level × (ambient + (1 − ambient) × lit × max(0, N·L))``
        with ``level = max(0, 1 − s·d)``; in shadow ``ambient × level``. The
        ILM is the terrain's diffuse sky term, so the ambient light is
        darkened by it as the direct light is. Default 0: the paper's Lambert × ILM.

    Examples
    --------
    >>> Shading(ilm=False).ilm_strength, Shading(strength=0.5).ilm_strength
    (0.0, 0.5)
    >>> Shading(Light(azimuth=270)).light.azimuth
    270.0
    """

    light: Light = DEFAULT_LIGHT
    ilm: bool = True
    strength: float = 1.0
    contrast: tuple[float, float] | None = None
    shadows: bool = False
    ambient: float = 0.0

    def __post_init__(self):
        if not isinstance(self.light, Light):
            raise TypeError(f"light must be a Light (ilmshade.light.Light); got {type(self.light).__name__}")
        check_strength(self.strength)
        ambient = _number("ambient", self.ambient)
        if not 0.0 <= ambient <= 1.0:
            raise ValueError(f"ambient must be in [0, 1] (the share of light that reaches every point); "
                             f"got {ambient:g}")
        if self.contrast is not None:
            stretch = check_contrast(tuple(self.contrast))
            if not isinstance(stretch, tuple):
                raise ValueError("Shading's contrast is two numbers (low, high); resolve 'auto' first")

    @property
    def ilm_strength(self) -> float:
        """The shader's ``ilm_strength``: 0 when the ILM is off."""
        return float(self.strength) if self.ilm else 0.0

    @property
    def light_direction(self) -> tuple[float, float, float]:
        """Unit vector towards the light (east, north, up)."""
        from ..kernels.horn import light_vector

        return light_vector(self.light)


@dataclass
class DrawStats:
    """What the last draw call drew."""

    triangles: int = 0
    tiles: int = 0
    calls: int = 0


def ramp_colors(color, height_range) -> np.ndarray:
    """:data:`RAMP_SIZE` RGB colours (float32) of a ramp evenly over ``height_range``.

    Examples
    --------
    >>> ramp_colors("gray", (0.0, 1.0))[[0, -1]].tolist()
    [[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]]
    """
    from ..color import resolve_color

    ramp = resolve_color(color)
    low, high = (float(v) for v in height_range)
    heights = np.linspace(low, high, RAMP_SIZE) if high > low else np.full(RAMP_SIZE, low)
    return np.ascontiguousarray(ramp(heights, height_range=(low, high))[:, :3], dtype=np.float32)


class _Part:
    """The attribute buffers of one drawable piece (the whole mesh, or one tile) and its vertex arrays.

    A piece has one vertex array per index list it is drawn with (one for the
    full mesh; one per neighbour configuration for a tile), made on first use.
    """

    def __init__(self, ctx, program, arrays, texture_points: int | None = None,
                 anisotropy: float = 1.0, inside: tuple[int, int] | None = None):
        self.ctx = ctx
        self.program = program
        self.texture = None
        # A tile's texture coordinates of its last point within the grid (east, south): beyond
        # them the tile's points carry the grid on past its edge, and are not drawn.
        # Tiles within the grid cut nothing (2: beyond any coordinate), so that rounding cannot open a
        # seam where they meet; a slack of a thousandth of a texel keeps the last points' own pixels.
        self.extent = (2.0, 2.0)
        self.origin = (0.0, 0.0)  # a tile's first point in the grid (column, row), for the drape
        if texture_points and inside is not None:
            east, south = (2.0 if n >= texture_points else (n - 0.5 + 1e-3) / texture_points
                           for n in (inside[1], inside[0]))
            self.extent = (east, south)
        self.surface = None
        if texture_points:  # a tile: normals and ILM also as a mipmapped texture
            self.texture = ctx.texture((texture_points, texture_points), 4, dtype="f2")
            self.texture.repeat_x = False
            self.texture.repeat_y = False
            self.texture.filter = (ctx.LINEAR_MIPMAP_LINEAR, ctx.LINEAR)
            self.texture.anisotropy = anisotropy
            self._write_texture(arrays)
            # The full-resolution heights, where a fragment of a coarse level looks itself up in
            # the shadow map: its own triangle may lie up to the level's error off the surface.
            self.surface = ctx.texture((texture_points, texture_points), 1, dtype="f4")
            self.surface.repeat_x = False
            self.surface.repeat_y = False
            self.surface.filter = (ctx.LINEAR, ctx.LINEAR)
            self._write_surface(arrays)
        self.buffers = {}
        self.content = []
        for attr, field, comps in ATTRIBUTES:
            data = np.ascontiguousarray(arrays[field], dtype=np.float32)
            self.buffers[field] = ctx.buffer(data.tobytes())
            self.content.append((self.buffers[field], f"{comps}f", attr))
        self.vaos: dict = {}  # index list key -> vertex array

    def vao(self, key, index_buffer):
        vao = self.vaos.get(key)
        if vao is None:
            vao = self.ctx.vertex_array(self.program, self.content, index_buffer=index_buffer,
                                        index_element_size=4)
            self.vaos[key] = vao
        return vao

    def depth_vao(self, program, key, index_buffer):
        """The vertex array of the shadow pass (positions only)."""
        key = ("depth", key)
        vao = self.vaos.get(key)
        if vao is None:
            vao = self.ctx.vertex_array(program, [(self.buffers["positions"], "3f", "in_position")],
                                        index_buffer=index_buffer, index_element_size=4)
            self.vaos[key] = vao
        return vao

    def forget_vaos(self) -> None:
        for vao in self.vaos.values():
            vao.release()
        self.vaos = {}

    def _write_texture(self, arrays) -> None:
        # Weighted by coverage (1 with data, 0 without), so the mipmaps average the valid
        # points only and the shader can cut nodata away: (nx·v, ny·v, ILM·v, v). The
        # normal's z, always up for a height field, is rebuilt from its x and y.
        coverage = np.asarray(arrays["valid"], dtype=np.float32)
        texels = np.empty((len(arrays["ilm"]), 4), dtype=np.float16)
        texels[:, :2] = np.nan_to_num(arrays["normals"][:, :2]) * coverage[:, None]
        texels[:, 2] = np.nan_to_num(arrays["ilm"], nan=1.0) * coverage
        texels[:, 3] = coverage
        assert self.texture is not None  # called for tiles only, which have one
        self.texture.write(texels.tobytes())
        self.texture.build_mipmaps()

    def _write_surface(self, arrays) -> None:
        assert self.surface is not None  # called for tiles only, which have one
        heights = np.ascontiguousarray(np.asarray(arrays["positions"])[:, 2], dtype=np.float32)
        self.surface.write(heights.tobytes())

    def write(self, arrays, fields) -> None:
        for field in fields:
            self.buffers[field].write(np.ascontiguousarray(arrays[field], dtype=np.float32).tobytes())
        if self.texture is not None and {"normals", "ilm", "valid"} & set(fields):
            self._write_texture(arrays)
        if self.surface is not None and "positions" in fields:
            self._write_surface(arrays)

    def release(self) -> None:
        self.forget_vaos()
        for buf in self.buffers.values():
            buf.release()
        if self.texture is not None:
            self.texture.release()
        if self.surface is not None:
            self.surface.release()


def _arrays(obj) -> dict:
    return {field: getattr(obj, field) for _, field, _ in ATTRIBUTES}


class TerrainScene:
    """A terrain uploaded to a moderngl context, drawn with Lambert × ILM.

    Parameters
    ----------
    ctx : moderngl.Context
        The context to use (the caller owns it).
    geometry : TerrainMesh or LodTerrain
        What to draw.
    color : str, path or ColorRamp
        ``"gray"`` (white), ``"hypsometric"``, a color-relief file or a
        ColorRamp (see :func:`ilmshade.color.resolve_color`).
    lod_tolerance : float
        Screen-space error of the tiled path, pixels.
    anisotropy : float, optional
        Anisotropic filtering of the tiled path's shading textures; default 8
        on a GPU and 1 (off: trilinear only) on a software renderer such as
        llvmpipe, where it would double the frame time.
    """

    def __init__(self, ctx, geometry, color="gray", *, lod_tolerance: float = DEFAULT_TOLERANCE,
                 anisotropy: float | None = None):
        self.ctx = ctx
        if anisotropy is None:
            renderer = str(ctx.info.get("GL_RENDERER", "")).lower()
            software = any(name in renderer for name in SOFTWARE_RENDERERS)
            anisotropy = 1.0 if software else 8.0
        self.anisotropy = float(min(max(anisotropy, 1.0), float(ctx.max_anisotropy or 1.0)))
        self.program = load_program(ctx, "terrain")
        self.ramp = ctx.texture((RAMP_SIZE, 1), 3, dtype="f4")
        self.ramp.repeat_x = False
        self.ramp.repeat_y = False
        self.lod_tolerance = float(lod_tolerance)
        self.geometry: TerrainMesh | LodTerrain | None = None
        self._parts: list[_Part] = []
        self._index_buffers: dict = {}  # index list key -> (buffer, number of indices)
        self._color = color
        self.stats = DrawStats()
        self._version = 0  # counts geometry and base changes: the shadow map is made again after one
        self._base: tuple | None = None  # (part, index buffer, count, colour, floor) of the base, if any
        self._base_points: np.ndarray | None = None  # its walls' vertices, to frame a camera to
        self._shadow: tuple | None = None  # (program, depth texture, framebuffer), made on first use
        self._drape = None  # an RGBA texture over the grid (alpha: the image has data), or None
        self._shadow_key: tuple | None = None
        self._light_view_projection = np.eye(4)
        self._shadow_offset = 0.0
        self.set_geometry(geometry)

    # --- what is drawn ---------------------------------------------------------------------

    @property
    def bounds(self) -> np.ndarray:
        """Box of the terrain's valid vertices."""
        assert self.geometry is not None  # set in __init__
        return self.geometry.bounds

    def framing_points(self) -> np.ndarray:
        """Points to fit a camera to: the terrain's (``geometry.framing_points()``) and its base's corners."""
        assert self.geometry is not None  # set in __init__
        points = self.geometry.framing_points()
        if self._base_points is not None:
            points = np.concatenate([points, self._base_points])
        return points

    def set_drape(self, colors) -> None:
        """Colour the terrain with an image on its grid instead of the ramp, or (None) stop.

        ``colors``: RGB 0..1, shape (rows, cols, 3) as the heightmap's grid, NaN where
        the image has no data (the ramp's colour shows there), e.g. from
        :func:`ilmshade.io.drape.read_drape`. Lit as the ramp's colours are. A grid
        larger than the driver's largest texture is sampled every k-th point.
        """
        if self._drape is not None:
            self._drape.release()
            self._drape = None
        if colors is None:
            return
        assert self.geometry is not None  # set in __init__
        rgb = np.asarray(colors, dtype=np.float32)
        rows, cols = self.geometry.shape
        if rgb.shape != (rows, cols, 3):
            raise ValueError(f"drape colours must be of shape ({rows}, {cols}, 3), the terrain's grid; "
                             f"got {rgb.shape}")
        largest = int(self.ctx.info.get("GL_MAX_TEXTURE_SIZE", 8192) or 8192)
        step = max(1, -(-max(rows, cols) // largest))
        rgb = rgb[::step, ::step]
        height, width = rgb.shape[0], rgb.shape[1]
        texels = np.empty((height, width, 4), dtype=np.uint8)
        have = np.isfinite(rgb).all(axis=-1)
        texels[..., :3] = np.round(np.clip(np.nan_to_num(rgb), 0.0, 1.0) * 255.0)
        texels[..., 3] = np.where(have, 255, 0)
        texture = self.ctx.texture((width, height), 4, texels.tobytes())
        texture.repeat_x = texture.repeat_y = False
        texture.filter = (self.ctx.LINEAR_MIPMAP_LINEAR, self.ctx.LINEAR)
        texture.anisotropy = self.anisotropy
        texture.build_mipmaps()
        self._drape = texture

    def set_color(self, color) -> None:
        """Change the colour ramp."""
        self._color = color
        assert self.geometry is not None  # set in __init__
        self.ramp.write(ramp_colors(color, self.geometry.height_range).tobytes())

    def set_base(self, base, color=(0.55, 0.45, 0.35)) -> None:
        """Draw a solid base under the terrain (:func:`ilmshade.render3d.base.outline_base`), or none.

        ``color``: RGB 0..1, lit by the same light (and ambient, and shadows) as the terrain.
        """
        self._release_base()
        self._base_points = None
        if base is not None and base.triangle_count:
            self._base_points = np.asarray(base.positions, dtype=np.float64)[np.asarray(base.top) >= 0]
            n = base.vertex_count
            arrays = {"positions": base.positions, "normals": base.normals, "ilm": np.ones(n),
                      "heights": np.zeros(n), "valid": np.ones(n)}
            data = np.ascontiguousarray(base.indices, dtype=np.uint32)
            self._base = (_Part(self.ctx, self.program, arrays), self.ctx.buffer(data.tobytes()), data.size,
                          tuple(float(v) for v in color), float(base.floor))
        self._version += 1

    def _release_base(self) -> None:
        if self._base is not None:
            part, buffer = self._base[:2]
            part.release()
            buffer.release()
            self._base = None

    def set_geometry(self, geometry, fields=None) -> None:
        """Upload a new mesh or tiled terrain; with ``fields`` (e.g. ``("ilm",)``) rewrite only those.

        Buffers are reused when the new geometry has the same layout, so a
        new ILM or z_factor costs one buffer write per attribute.
        """
        self._version += 1
        if not isinstance(geometry, (TerrainMesh, LodTerrain)):
            raise TypeError(f"geometry must be a TerrainMesh or LodTerrain; got {type(geometry).__name__}")
        old = self.geometry
        # The ignores: mypy does not narrow `old` from type(old) is type(geometry).
        same = (old is not None and type(old) is type(geometry) and old.shape == geometry.shape
                and (not isinstance(geometry, TerrainMesh)
                     or np.array_equal(old.indices, geometry.indices))  # type: ignore[union-attr]
                and (not isinstance(geometry, LodTerrain)
                     or old.tile_size == geometry.tile_size))  # type: ignore[union-attr]
        if same and self._parts:
            fields = tuple(fields) if fields else tuple(f for _, f, _ in ATTRIBUTES)
            if isinstance(geometry, TerrainMesh):
                self._parts[0].write(_arrays(geometry), fields)
            else:
                for part, tile in zip(self._parts, geometry.tiles):
                    part.write(_arrays(tile), fields)
            self.geometry = geometry
        else:
            self._release_parts()
            self.geometry = geometry
            if isinstance(geometry, TerrainMesh):
                if geometry.triangle_count:
                    data = np.ascontiguousarray(geometry.indices, dtype=np.uint32)
                    self._index_buffers["full"] = (self.ctx.buffer(data.tobytes()), data.size)
                    self._parts = [_Part(self.ctx, self.program, _arrays(geometry))]
            else:
                self._parts = [_Part(self.ctx, self.program, _arrays(t), geometry.tile_size,
                                     self.anisotropy, t.inside) for t in geometry.tiles]
                for part, tile in zip(self._parts, geometry.tiles):
                    part.origin = (float(tile.col), float(tile.row))
        self.set_color(self._color)

    # --- shadows ---------------------------------------------------------------------------

    def _light_frame(self, light) -> tuple[np.ndarray, float]:
        """The light's orthographic view-projection around the terrain (and base), and a texel's size."""
        from .camera import look_at

        box = np.array(self.bounds, dtype=np.float64)
        if self._base is not None:
            box[0, 2] = min(box[0, 2], self._base[4])  # down to the base's floor
        corners = np.array([[box[i, 0], box[j, 1], box[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        towards = np.asarray(light, dtype=np.float64)
        forward = -towards
        reference = np.array([0.0, 0.0, 1.0]) if abs(towards[2]) < 0.999 else np.array([0.0, 1.0, 0.0])
        right = np.cross(forward, reference)
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        radius = max(float(np.linalg.norm(box[1] - box[0])) / 2.0, 1e-6)
        view = look_at(corners.mean(axis=0) + towards * 2.0 * radius, right, up, forward)
        seen = (view @ np.c_[corners, np.ones(8)].T).T[:, :3]
        x0, y0 = seen[:, 0].min(), seen[:, 1].min()
        x1, y1 = seen[:, 0].max(), seen[:, 1].max()
        near, far = -seen[:, 2].max() - 0.01 * radius, -seen[:, 2].min() + 0.01 * radius
        width, height = max(x1 - x0, 1e-6), max(y1 - y0, 1e-6)
        ortho = np.zeros((4, 4))
        ortho[0, 0], ortho[0, 3] = 2.0 / width, -(x1 + x0) / width
        ortho[1, 1], ortho[1, 3] = 2.0 / height, -(y1 + y0) / height
        ortho[2, 2], ortho[2, 3] = -2.0 / (far - near), -(far + near) / (far - near)
        ortho[3, 3] = 1.0
        return ortho @ view, max(width, height) / SHADOW_MAP_SIZE

    def prepare_shadows(self, shading: Shading) -> None:
        """Draw the shadow map for ``shading``'s light if shadows are on and it is not drawn yet.

        Call before binding the frame's framebuffer: it binds its own. The map
        depends on the light and the geometry only, so the frames of an orbit
        share one.
        """
        if not shading.shadows:
            return
        light = tuple(float(v) for v in shading.light_direction)
        key = (light, self._version)
        if key == self._shadow_key:
            return
        ctx = self.ctx
        if self._shadow is None:
            program = load_program(ctx, "shadow")
            depth = ctx.depth_texture((SHADOW_MAP_SIZE, SHADOW_MAP_SIZE))
            depth.compare_func = "<="
            depth.filter = (ctx.LINEAR, ctx.LINEAR)
            depth.repeat_x = depth.repeat_y = False
            self._shadow = (program, depth, ctx.framebuffer(depth_attachment=depth))
        program, depth, fbo = self._shadow
        matrix, texel = self._light_frame(light)
        self._light_view_projection = matrix
        self._shadow_offset = 1.5 * texel
        fbo.use()
        fbo.clear(depth=1.0)
        ctx.enable(ctx.DEPTH_TEST)
        ctx.disable(ctx.CULL_FACE)
        ctx.polygon_offset = (1.0, 2.0)
        program["light_view_projection"].write(np.ascontiguousarray(matrix.T, dtype=np.float32).tobytes())
        program["tiled"].value = False
        try:
            if isinstance(self.geometry, TerrainMesh):
                for part in self._parts:
                    buffer, count = self._index_buffers["full"]
                    part.depth_vao(program, "full", buffer).render(ctx.TRIANGLES, vertices=count)
            elif isinstance(self.geometry, LodTerrain):
                lod = self.geometry
                levels = shadow_levels(lod, 1.0 / texel, SHADOW_TOLERANCE)
                program["tiled"].value = True
                program["tile_points"].value = int(lod.tile_size)
                for part, variant in zip(self._parts, variant_keys(lod, levels)):
                    if variant is None:
                        continue
                    buffer, count = self._index_list(variant)
                    program["tile_extent"].value = part.extent
                    part.depth_vao(program, variant, buffer).render(ctx.TRIANGLES, vertices=count)
            if self._base is not None:
                part, buffer, count = self._base[:3]
                program["tiled"].value = False
                part.depth_vao(program, "base", buffer).render(ctx.TRIANGLES, vertices=count)
        finally:
            ctx.polygon_offset = (0.0, 0.0)
        self._shadow_key = key

    # --- drawing ---------------------------------------------------------------------------

    def draw(self, camera, viewport: tuple[int, int], shading: Shading) -> DrawStats:
        """Draw into the bound framebuffer (depth test on, no culling).

        Parameters
        ----------
        camera : OrbitCamera
        viewport : (width, height)
            Pixels of the target, for the aspect ratio and the LOD.
        shading : Shading

        Returns
        -------
        DrawStats
        """
        ctx = self.ctx
        width, height = viewport
        prog = self.program
        assert self.geometry is not None  # set in __init__
        prog["view_projection"].write(
            np.ascontiguousarray(camera.view_projection(width / height).T, dtype=np.float32).tobytes())
        prog["light"].value = tuple(float(v) for v in shading.light_direction)
        prog["ilm_strength"].value = shading.ilm_strength
        prog["ilm_stretched"].value = shading.contrast is not None
        prog["ilm_stretch"].value = tuple(float(v) for v in (shading.contrast or (0.0, 1.0)))
        prog["height_range"].value = tuple(float(v) for v in self.geometry.height_range)
        prog["ramp"].value = 0
        self.ramp.use(0)
        prog["ambient"].value = float(shading.ambient)
        prog["solid"].value = False
        prog["draped"].value = self._drape is not None
        if self._drape is not None:
            self._drape.use(4)
            prog["drape"].value = 4
            prog["grid_points"].value = (float(self.geometry.shape[1]), float(self.geometry.shape[0]))
            prog["tile_origin"].value = (0.0, 0.0)
        # Shadows need this light's map of this geometry (prepare_shadows, before the frame's framebuffer).
        shadows = bool(shading.shadows) and self._shadow is not None \
            and self._shadow_key == (tuple(float(v) for v in shading.light_direction), self._version)
        prog["shadows"].value = shadows
        if shadows:
            assert self._shadow is not None
            self._shadow[1].use(2)
            prog["shadow_map"].value = 2
            prog["light_view_projection"].write(
                np.ascontiguousarray(self._light_view_projection.T, dtype=np.float32).tobytes())
            prog["shadow_offset"].value = float(self._shadow_offset)
            prog["surface"].value = 3
        tiled = isinstance(self.geometry, LodTerrain)
        prog["shade_from_texture"].value = tiled
        if isinstance(self.geometry, LodTerrain):
            prog["tile_points"].value = int(self.geometry.tile_size)
            prog["shading"].value = 1
        ctx.enable(ctx.DEPTH_TEST)
        ctx.disable(ctx.CULL_FACE)
        stats = DrawStats()
        if isinstance(self.geometry, TerrainMesh):
            for part in self._parts:
                buffer, count = self._index_buffers["full"]
                part.vao("full", buffer).render(ctx.TRIANGLES, vertices=count)
                stats.triangles += count // 3
                stats.calls += 1
        else:
            lod = self.geometry
            levels = select_levels(lod, camera, (width, height), self.lod_tolerance)
            keys = variant_keys(lod, levels)
            if len(self._index_buffers) > MAX_INDEX_LISTS:
                self._forget_index_lists()
            for part, key in zip(self._parts, keys):
                if key is None:
                    continue
                buffer, count = self._index_list(key)
                assert part.texture is not None  # tiles have one
                part.texture.use(1)
                prog["tile_extent"].value = part.extent
                if self._drape is not None:
                    prog["tile_origin"].value = part.origin
                if shadows:  # the full-resolution heights, for the shadow lookup
                    assert part.surface is not None
                    part.surface.use(3)
                part.vao(key, buffer).render(ctx.TRIANGLES, vertices=count)
                stats.triangles += count // 3
                stats.tiles += 1
                stats.calls += 1
        if self._base is not None:
            part, buffer, count, color = self._base[:4]
            prog["shade_from_texture"].value = False
            prog["solid"].value = True
            prog["solid_color"].value = color
            part.vao("base", buffer).render(ctx.TRIANGLES, vertices=count)
            stats.triangles += count // 3
            stats.calls += 1
        self.stats = stats
        return stats

    def _index_list(self, key):
        """The shared index buffer of a tile variant ``(level, north, south, west, east)``."""
        found = self._index_buffers.get(key)
        if found is None:
            data = level_indices(self.geometry.tile_size, key[0], sides=key[1:])
            found = (self.ctx.buffer(data.tobytes()), data.size)
            self._index_buffers[key] = found
        return found

    def _forget_index_lists(self) -> None:
        for part in self._parts:
            part.forget_vaos()
        for buffer, _ in self._index_buffers.values():
            buffer.release()
        self._index_buffers = {}

    def _release_parts(self) -> None:
        self._forget_index_lists()
        for part in self._parts:
            part.release()
        self._parts = []

    def release(self) -> None:
        """Free the GPU resources (the context stays the caller's)."""
        self._release_parts()
        self._release_base()
        self.set_drape(None)
        if self._shadow is not None:
            for obj in reversed(self._shadow):
                obj.release()
            self._shadow = None
        self.ramp.release()
        self.program.release()
