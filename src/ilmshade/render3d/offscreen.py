"""The one headless render path: an EGL context, an offscreen framebuffer, pixels back.

The command line (``render``, ``orbit``, ``demo``), the tests and the Table 2
benchmark all draw through :class:`OffscreenRenderer` (or
:func:`render_offscreen` for a single picture). The context is a standalone
EGL one — ``moderngl.create_context(standalone=True, backend="egl")`` — so no
display is needed: on a machine without a GPU, Mesa's llvmpipe renders on the
CPU.

Examples
--------
The usual sequence (not run here: it needs EGL)::

    from ilmshade.render3d.lod import terrain_geometry
    from ilmshade.render3d.offscreen import OffscreenRenderer
    from ilmshade.render3d.scene import Shading

    geometry = terrain_geometry(hm, ilm)
    with OffscreenRenderer(geometry, size=(800, 600)) as r:
        camera = r.default_camera()
        lit = r.render(camera, Shading(ilm=False))
        deep = r.render(camera, Shading(ilm=True))
"""

from __future__ import annotations

import time
from functools import lru_cache

import numpy as np

from ..errors import IlmshadeError
from .camera import OrbitCamera
from .scene import BACKGROUND, Shading, TerrainScene

__all__ = ["RenderContextError", "create_context", "headless_unavailable", "OffscreenRenderer",
           "render_offscreen", "MESA_PACKAGES"]

#: Debian/Ubuntu packages that give EGL with Mesa's software renderer.
MESA_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libgl1"

#: OpenGL version the shaders need (3.3 core).
GL_REQUIRE = 330


class RenderContextError(IlmshadeError):
    """No OpenGL context could be made (no moderngl, no EGL, no usable driver)."""


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def create_context():
    """A standalone (headless) OpenGL 3.3 context through EGL.

    Returns
    -------
    moderngl.Context
        The caller owns it and releases it.

    Raises
    ------
    RenderContextError
        moderngl is missing, or EGL or a driver cannot be loaded; the message
        is one line and says what to install.
    """
    try:
        import moderngl
    except ImportError:
        raise RenderContextError(
            "3-D rendering needs moderngl: pip install moderngl (or pip install 'ilmshade[viewer]')"
        ) from None
    try:
        return moderngl.create_context(standalone=True, backend="egl", require=GL_REQUIRE)
    except Exception as exc:  # glcontext raises plain Exceptions
        raise RenderContextError(
            f"cannot create a headless OpenGL {GL_REQUIRE // 100}.{GL_REQUIRE // 10 % 10} context "
            f"with EGL ({_one_line(exc)}); install EGL and Mesa, e.g. apt-get install {MESA_PACKAGES}"
        ) from None


@lru_cache(maxsize=1)
def headless_unavailable() -> str | None:
    """Why headless rendering cannot work here, or None if it can (tried once, then cached)."""
    try:
        ctx = create_context()
    except RenderContextError as exc:
        return str(exc)
    ctx.release()
    return None


class OffscreenRenderer:
    """Renders a terrain into an offscreen framebuffer and hands back the pixels.

    Parameters
    ----------
    geometry : TerrainMesh or LodTerrain
        What to draw (see :func:`ilmshade.render3d.lod.terrain_geometry`).
    size : (width, height)
        Pixels of every picture.
    color : str, path or ColorRamp
        Colour multiplied by the shading (``"gray"``, ``"hypsometric"``, a file).
    samples : int
        Multisample anti-aliasing samples (0 = none); capped at what the
        driver offers.
    background : (r, g, b), or ((r, g, b), (r, g, b))
        Colour behind the terrain, 0..1; or a vertical gradient from the first
        colour at the top to the second at the bottom (drawn first, over the
        whole picture).
    ctx : moderngl.Context, optional
        A context to draw in; by default a new EGL context, released with
        the renderer.

    Raises
    ------
    RenderContextError
        No context could be made.
    ValueError
        A bad size.
    """

    def __init__(self, geometry, size=(800, 600), *, color="gray", samples: int = 4,
                 background=BACKGROUND, ctx=None, lod_tolerance: float | None = None):
        width, height = (int(v) for v in size)
        if width < 1 or height < 1 or width > 16384 or height > 16384:
            raise ValueError(f"picture size must be 1..16384 pixels each way; got {width}×{height}")
        self.size = (width, height)
        colors = np.asarray(background, dtype=np.float64)
        if colors.shape not in ((3,), (2, 3)) or not np.all(np.isfinite(colors)):
            raise ValueError(f"background must be an RGB colour or two (top, bottom); got {background!r}")
        self.gradient = None
        if colors.shape == (2, 3) and not np.array_equal(colors[0], colors[1]):
            self.gradient = (tuple(float(v) for v in colors[0]), tuple(float(v) for v in colors[1]))
        self.background = tuple(float(v) for v in colors.reshape(-1, 3)[0])
        self._sky: tuple | None = None  # the gradient's program and vertex array, made with the context below
        self._own_ctx = ctx is None
        self.ctx = create_context() if ctx is None else ctx
        try:
            samples = max(0, min(int(samples), int(self.ctx.max_samples)))
            self.samples = samples
            self._color_rb = self.ctx.renderbuffer(self.size, 4, samples=samples)
            self._depth_rb = self.ctx.depth_renderbuffer(self.size, samples=samples)
            self.fbo = self.ctx.framebuffer([self._color_rb], self._depth_rb)
            self._resolve = None
            if samples:
                self._resolve_rb = self.ctx.renderbuffer(self.size, 4)
                self._resolve = self.ctx.framebuffer([self._resolve_rb])
            kwargs = {} if lod_tolerance is None else {"lod_tolerance": lod_tolerance}
            self.scene: TerrainScene | None = TerrainScene(self.ctx, geometry, color, **kwargs)
        except BaseException:
            self._release_targets()
            if self._own_ctx:
                self.ctx.release()
            raise

    # --- cameras ---------------------------------------------------------------------------

    @property
    def aspect(self) -> float:
        """Width / height."""
        return self.size[0] / self.size[1]

    def default_camera(self, azimuth: float = 180.0, elevation: float = 40.0,
                       distance: float | None = None, fov_y: float = 35.0) -> OrbitCamera:
        """The orbit camera that frames the whole terrain in this picture size."""
        assert self.scene is not None, "the renderer was released"
        geometry = self.scene.geometry
        assert geometry is not None  # set by TerrainScene.__init__
        return OrbitCamera.framing(geometry.bounds, self.aspect, azimuth=azimuth, elevation=elevation,
                                   distance=distance, fov_y=fov_y, points=geometry.framing_points())

    def orbit_camera(self, frames: int, azimuth: float = 180.0, elevation: float = 40.0,
                     distance: float | None = None, fov_y: float = 35.0) -> OrbitCamera:
        """The first camera of a turn of ``frames`` frames, each holding the whole terrain and its base.

        Frame ``i`` is ``camera.orbit(360 * i / frames, 0)``
        (:meth:`~ilmshade.render3d.camera.OrbitCamera.turntable`).
        """
        assert self.scene is not None, "the renderer was released"
        return OrbitCamera.turntable(self.scene.bounds, self.aspect, frames=frames, azimuth=azimuth,
                                     elevation=elevation, distance=distance, fov_y=fov_y,
                                     points=self.scene.framing_points())

    # --- drawing ---------------------------------------------------------------------------

    def draw(self, camera: OrbitCamera, shading: Shading = Shading()) -> None:
        """Draw one frame into the framebuffer (no read-back)."""
        assert self.scene is not None, "the renderer was released"
        self.scene.prepare_shadows(shading)  # its own pass, before the frame's framebuffer is bound
        self.fbo.use()
        self.fbo.clear(*self.background, 1.0, depth=1.0)
        if self.gradient is not None:
            if self._sky is None:
                from .scene import load_program

                program = load_program(self.ctx, "background")
                self._sky = (program, self.ctx.vertex_array(program, []))
            program, vao = self._sky
            program["top"].value, program["bottom"].value = self.gradient
            self.ctx.disable(self.ctx.DEPTH_TEST)
            vao.render(self.ctx.TRIANGLES, vertices=3)
        assert self.scene is not None, "the renderer was released"
        self.scene.draw(camera, self.size, shading)

    def read(self) -> np.ndarray:
        """The last frame's pixels: uint8 RGB, shape (height, width, 3), row 0 at the top."""
        source = self.fbo
        if self._resolve is not None:
            self.ctx.copy_framebuffer(self._resolve, self.fbo)
            source = self._resolve
        width, height = self.size
        data = source.read(components=3, alignment=1)
        return np.frombuffer(data, dtype=np.uint8).reshape(height, width, 3)[::-1].copy()

    def render(self, camera: OrbitCamera | None = None, shading: Shading = Shading()) -> np.ndarray:
        """One picture: uint8 RGB (height, width, 3); the default camera if none is given."""
        self.draw(camera if camera is not None else self.default_camera(), shading)
        return self.read()

    def frame_time(self, camera: OrbitCamera, shading: Shading, frames: int = 30,
                   warmup: int = 5) -> np.ndarray:
        """Seconds per frame of ``frames`` frames after ``warmup``, each waited for (``ctx.finish``)."""
        for _ in range(warmup):
            self.draw(camera, shading)
        self.ctx.finish()
        times = np.empty(frames)
        for i in range(frames):
            start = time.perf_counter()
            self.draw(camera, shading)
            self.ctx.finish()
            times[i] = time.perf_counter() - start
        return times

    # --- lifetime --------------------------------------------------------------------------

    def _release_targets(self) -> None:
        sky = getattr(self, "_sky", None)
        if sky is not None:
            for obj in reversed(sky):
                obj.release()
            self._sky = None
        for name in ("fbo", "_color_rb", "_depth_rb", "_resolve", "_resolve_rb"):
            obj = getattr(self, name, None)
            if obj is not None:
                obj.release()
                setattr(self, name, None)

    def release(self) -> None:
        """Free the framebuffers, the scene and (if it made it) the context."""
        scene = getattr(self, "scene", None)
        if scene is not None:
            scene.release()
            self.scene = None
        self._release_targets()
        if self._own_ctx and self.ctx is not None:
            self.ctx.release()
        self.ctx = None

    def __enter__(self) -> OffscreenRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def render_offscreen(geometry, camera: OrbitCamera | None = None, *, size=(800, 600),
                     shading: Shading = Shading(), color="gray", samples: int = 4,
                     ctx=None) -> np.ndarray:
    """One picture of a terrain, headless.

    Parameters
    ----------
    geometry : TerrainMesh or LodTerrain
    camera : OrbitCamera, optional
        Default: from the south, 40° up, the whole terrain in view.
    size : (width, height)
    shading : Shading
    color, samples, ctx
        As for :class:`OffscreenRenderer`.

    Returns
    -------
    ndarray of uint8, shape (height, width, 3)
    """
    with OffscreenRenderer(geometry, size, color=color, samples=samples, ctx=ctx) as renderer:
        return renderer.render(camera, shading)
