"""The interactive desktop viewer (moderngl-window): orbit, zoom and pan a terrain lit with Lambert × ILM.

:class:`TerrainViewer` is the viewer itself: it takes a moderngl-window
*window* (a desktop one such as pyglet's, or the headless one in the tests),
hooks its callbacks, and draws with the same :class:`~.scene.TerrainScene`
as the headless renderer. Input handling lives here; the camera
(:class:`~.camera.OrbitCamera`) is only maths. No global context: the window's
own context is used, shaders are compiled from ``shaders/`` directly (no
moderngl-window resource registry).

Mouse: drag with the left button to orbit, with the right (or middle) button
to pan, wheel to zoom. Keys: see :data:`KEYS`. Changing D, L or z_factor
recomputes the ILM (and, for z_factor, the mesh) in a background thread —
the numba kernel releases the GIL — while the window keeps drawing the old
one; the result is uploaded when it is ready.

moderngl-window is imported only by :func:`run_viewer`, so this module (and
:class:`TerrainViewer`, which takes any window object) imports without it.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..contrast import resolve_contrast
from ..light import DEFAULT_LIGHT, Light
from ..params import ILM_PARAMETERS, IlmParams
from .camera import OrbitCamera
from .scene import BACKGROUND, Shading, TerrainScene, load_program

if TYPE_CHECKING:
    import moderngl

__all__ = ["KEYS", "KEY_LABELS", "ViewerSettings", "TerrainViewer", "run_viewer", "check_display", "keys_help",
           "help_text", "WINDOW_CLASSES", "NoDisplayError"]

#: Key bindings: moderngl-window key name, action, what it does (shown by ``ilmshade view --help``).
KEYS = (
    ("I", "toggle_ilm", "switch the ILM on / off (Lambert × ILM vs Lambert alone)"),
    ("LEFT", "light_left", "turn the light 15° anticlockwise (azimuth − 15°)"),
    ("RIGHT", "light_right", "turn the light 15° clockwise (azimuth + 15°)"),
    ("UP", "light_up", "raise the light 5° (altitude + 5°, at most 90° = overhead)"),
    ("DOWN", "light_down", "lower the light 5° (altitude − 5°)"),
    ("Z", "z_up", "more vertical exaggeration (z_factor × 1.25; mesh and ILM recomputed)"),
    ("X", "z_down", "less vertical exaggeration (z_factor ÷ 1.25; mesh and ILM recomputed)"),
    ("D", "toggle_directions", "ILM directions D: 4 → 8 → 16 → 32 → 4 (recomputed in the background)"),
    ("L", "levels_up", "ILM levels L + 1, every scale (recomputed in the background)"),
    ("K", "levels_down", "ILM levels L − 1, every scale, at least 1"),
    ("C", "toggle_color", "colour: gray ↔ hypsometric"),
    ("R", "reset_view", "reset: the first z_factor, ILM parameters, light, ILM on/off, colour and camera"),
    ("H", "toggle_help", "show / hide this list of keys over the view"),
)

#: Window backends of moderngl-window that ``ilmshade view --window`` accepts.
WINDOW_CLASSES = ("pyglet", "glfw", "sdl2", "pygame2", "pyqt5", "pyside2", "tk", "headless")

#: Degrees of orbit per pixel of mouse drag; zoom factor per wheel step.
ORBIT_PER_PIXEL = 0.3
ZOOM_PER_STEP = 0.9

#: Seconds between updates of the on-screen line.
STATUS_INTERVAL = 0.25


class NoDisplayError(RuntimeError):
    """The desktop viewer cannot open a window (no display, no window library)."""


#: How the keys are written for people (``--help``, the docs' table).
KEY_LABELS = {"LEFT": "←", "RIGHT": "→", "UP": "↑", "DOWN": "↓"}

#: Pillow's default font has few symbols besides ASCII and the degree sign: the on-screen help uses these.
_ASCII = str.maketrans({"←": "Left", "→": "->", "↑": "Up", "↓": "Down", "×": "x", "÷": "/", "−": "-",
                        "↔": "<->"})


def keys_help() -> str:
    """The key bindings as lines for ``--help``."""
    return "\n".join(f"  {KEY_LABELS.get(key, key):<3} {text}" for key, _, text in KEYS)


def help_text() -> str:
    """The key bindings as the lines of the on-screen help (``H``), in the default font's characters."""
    names = {"LEFT": "Left", "RIGHT": "Right", "UP": "Up", "DOWN": "Down"}
    lines = [f"{names.get(key, key)}\t{text.translate(_ASCII)}" for key, _, text in KEYS]
    return "\n".join(["Keys\t(H hides this)"] + lines + ["Esc\tquit"])


@dataclass(frozen=True)
class ViewerSettings:
    """Everything the keys change.

    ``light`` (a :class:`~ilmshade.light.Light`) holds the light's direction,
    a uniform, and the z-factor, which with the ILM's parameters
    (``ilm_params``, an :class:`~ilmshade.params.IlmParams`) defines the mesh
    and its ILM (changing them starts a background job); the rest are
    uniforms. ``ilm`` says whether the ILM is shown.
    """

    light: Light = DEFAULT_LIGHT
    ilm: bool = True
    strength: float = 1.0
    ilm_params: IlmParams = IlmParams()
    color: str = "gray"
    contrast: Any = "none"  # "none", "auto" or (low, high), as for ilmshade.contrast
    stretch: tuple[float, float] | None = None  # the contrast's two numbers for the current ILM

    @property
    def z_factor(self) -> float:
        return self.light.z_factor

    def with_light(self, **changes) -> ViewerSettings:
        """These settings with the light's fields changed (``azimuth``, ``altitude``, ``z_factor``)."""
        return replace(self, light=self.light.replace(**changes))

    @property
    def shading(self) -> Shading:
        """The uniforms of these settings."""
        return Shading(self.light, self.ilm, self.strength, self.stretch)

    @property
    def terrain_key(self) -> tuple:
        """What the mesh and ILM depend on: ``(z_factor, ilm_params)``."""
        return (self.z_factor, self.ilm_params)


def _levels_text(levels) -> str:
    return str(levels) if isinstance(levels, (int, str)) else ",".join(map(str, levels))


def _build(hm, settings: ViewerSettings, lod, tile_size, viewport=None):
    """The geometry for these settings: ILM then mesh (runs in the background thread)."""
    from ..ilm import intensity_level_map
    from .lod import terrain_geometry

    ilm = intensity_level_map(hm, z_factor=settings.z_factor, params=settings.ilm_params)
    stretch = resolve_contrast(settings.contrast, ilm)  # "auto": from this ILM, the full-resolution one
    return terrain_geometry(hm, ilm, settings.z_factor, lod=lod, tile_size=tile_size,
                            viewport=viewport), stretch


class TextOverlay:
    """Text drawn over the view (rasterised with Pillow when it changes).

    One line or several (``"\\n"``); a tab in a line starts a second column, aligned
    across the lines (the on-screen key list).
    """

    def __init__(self, ctx, font_size: int = 14):
        from PIL import ImageFont

        self.ctx = ctx
        self.program = load_program(ctx, "overlay")
        corners = np.array([0, 0, 1, 0, 0, 1, 1, 1], dtype=np.float32)
        self._vbo = ctx.buffer(corners.tobytes())
        self.vao = ctx.vertex_array(self.program, [(self._vbo, "2f", "in_corner")])
        try:
            self.font = ImageFont.load_default(size=font_size)
        except (TypeError, OSError):  # Pillow without FreeType: the small bitmap font
            self.font = ImageFont.load_default()
        self.text: str | None = None
        self.texture: moderngl.Texture | None = None
        self.size = (0, 0)

    def set_text(self, text: str) -> None:
        if text == self.text:
            return
        from PIL import Image, ImageDraw

        self.text = text
        probe = ImageDraw.Draw(Image.new("RGBA", (1, 1)))
        rows = [line.split("\t", 1) for line in text.split("\n")]
        boxes = [[probe.textbbox((0, 0), cell or " ", font=self.font) for cell in row] for row in rows]
        top = min(box[1] for row in boxes for box in row)
        line_height = max(box[3] for row in boxes for box in row) - top + 3
        column = max((row[0][2] for row in boxes if len(row) > 1), default=0) + 10  # second column's x
        width = max(row[-1][2] + (column if len(row) > 1 else 0) for row in boxes)
        width, height = int(width) + 12, int(line_height * len(rows) - 3) + 10
        image = Image.new("RGBA", (width, height), (0, 0, 0, 150))
        draw = ImageDraw.Draw(image)
        for i, row in enumerate(rows):
            for j, cell in enumerate(row):
                draw.text((6 + j * column, 5 - top + i * line_height), cell, font=self.font,
                          fill=(255, 255, 255, 255))
        if self.texture is None or self.texture.size != (width, height):
            if self.texture is not None:
                self.texture.release()
            self.texture = self.ctx.texture((width, height), 4)
        self.texture.write(image.tobytes())
        self.size = (width, height)

    def draw(self, viewport: tuple[int, int], margin: int = 8, *, top: float | None = None) -> None:
        """Draw at ``margin`` pixels from the left and the top (or ``top`` pixels from the top)."""
        if self.texture is None:
            return
        ctx = self.ctx
        ctx.disable(ctx.DEPTH_TEST)
        ctx.enable(ctx.BLEND)
        ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
        self.program["viewport"].value = (float(viewport[0]), float(viewport[1]))
        y = float(margin if top is None else top)
        self.program["rect"].value = (float(margin), y, float(self.size[0]), float(self.size[1]))
        self.program["text"].value = 0
        self.texture.use(0)
        self.vao.render(ctx.TRIANGLE_STRIP)
        ctx.disable(ctx.BLEND)

    def release(self) -> None:
        self.vao.release()
        self._vbo.release()
        self.program.release()
        if self.texture is not None:
            self.texture.release()


class TerrainViewer:
    """An interactive view of a terrain in a moderngl-window window.

    Parameters
    ----------
    wnd : moderngl_window BaseWindow
        The window (pyglet, glfw, ..., or headless); its context is used and
        its callbacks are set to this viewer's methods.
    hm : Heightmap
        The terrain.
    settings : ViewerSettings
        Starting light, ILM and z_factor.
    geometry : TerrainMesh or LodTerrain, optional
        Already built for ``settings`` (saves computing the ILM again).
    lod : {"auto", True, False}
        Tiles with level of detail (see :func:`~.lod.terrain_geometry`).
    tile_size : int, optional
        Points per tile side of the tiled path.
    camera : OrbitCamera, optional
        Default: the whole terrain from the south, 40° up.
    """

    def __init__(self, wnd, hm, settings: ViewerSettings = ViewerSettings(), *, geometry=None,
                 lod="auto", tile_size=None, camera: OrbitCamera | None = None, drape=None):
        self.wnd = wnd
        self.ctx = wnd.ctx
        self.hm = hm
        self.settings = settings
        self.lod = lod
        self.tile_size = tile_size
        if geometry is None:
            geometry, stretch = _build(hm, settings, lod, tile_size, tuple(wnd.buffer_size))
            settings = replace(settings, stretch=stretch)
            self.settings = settings
        self._built_key = settings.terrain_key
        self.scene = TerrainScene(self.ctx, geometry, settings.color)
        self.scene.set_drape(drape)  # on the grid: it holds whatever z_factor the keys give
        width, height = self.viewport
        # The camera follows the terrain when z_factor changes: it keeps its place relative to
        # the terrain's framing (see _follow_terrain), one framing per z_factor built.
        self._frame_aspect = width / height
        self._framings = {settings.z_factor: self._framing(geometry)}
        self._camera_z = settings.z_factor  # the z_factor whose framing self.camera is relative to
        self.camera = camera or OrbitCamera.framing(geometry.bounds, width / height,
                                                    points=geometry.framing_points())
        self._first = (settings, self.camera)  # what R goes back to
        # The camera the z_factor changes move from, and the z_factor it belongs to: each new
        # camera is worked out from it, so going back to its z_factor gives it back exactly.
        self._anchor = (self.camera, settings.z_factor)
        self._followed = self.camera  # the camera _follow_terrain last set (moved since: a new anchor)
        self.overlay = TextOverlay(self.ctx)
        self.help_overlay = TextOverlay(self.ctx)
        self.show_help = False
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ilmshade-ilm")
        self._job: Future | None = None
        self._job_key: tuple | None = None
        self._failed_key: tuple | None = None
        self.error: str | None = None
        self.frame_ms = 0.0
        self.draw_ms = 0.0
        self.frames = 0
        self._status_at = -math.inf
        self._actions = {action: getattr(self, "_" + action) for _, action, _ in KEYS}
        self._keymap = self._bind_keys(wnd)
        for name in ("render", "resize", "close", "key_event", "mouse_drag_event", "mouse_scroll_event"):
            setattr(wnd, f"{name}_func", getattr(self, f"on_{name}"))

    # --- state ------------------------------------------------------------------------------

    @property
    def viewport(self) -> tuple[int, int]:
        """Framebuffer size in pixels."""
        width, height = self.wnd.buffer_size
        return max(int(width), 1), max(int(height), 1)

    @property
    def busy(self) -> bool:
        """Whether an ILM / mesh computation is running or waiting to be uploaded."""
        return self._job is not None

    def status_line(self) -> str:
        """The on-screen line: what is shown (and what is being computed), light, frame time."""
        s = self.settings
        z, built = self._built_key  # what the terrain on screen was built with
        ilm = f"ILM on (D={built.directions}, L={_levels_text(built.levels)})" if s.ilm else "ILM off"
        if self.busy:
            assert self._job_key is not None  # set with the job
            jz, job = self._job_key
            ilm += (f" - computing D={job.directions}, L={_levels_text(job.levels)}"
                    + (f", z x{jz:.3g}" if jz != z else "") + "...")
        if self.error:
            ilm += f" - {self.error}"
        fps = 1000.0 / self.frame_ms if self.frame_ms > 0 else 0.0
        # Plain ASCII besides the degree sign: Pillow's default font has few other symbols.
        return (f"{ilm} | light {s.light.azimuth % 360:g}°/{s.light.altitude:g}° | z x{z:.3g} | "
                f"{s.color} | {self.scene.stats.triangles:,} triangles | "
                f"frame {self.frame_ms:.1f} ms ({fps:.0f} fps), draw {self.draw_ms:.1f} ms")

    # --- actions (what the keys do; public for scripts and tests) ------------------------------

    def act(self, action: str) -> None:
        """Do what a key does, by action name (see :data:`KEYS`)."""
        try:
            self._actions[action]()
        except KeyError:
            raise ValueError(f"unknown viewer action {action!r}; known: {', '.join(self._actions)}") from None

    def _set(self, **changes) -> None:
        """Change settings; the ILM's parameters by name (``levels=6``) change ``ilm_params``, the
        light's (``azimuth``, ``altitude``, ``z_factor``) ``light``."""
        ilm_changes = {name: changes.pop(name) for name in ILM_PARAMETERS if name in changes}
        if ilm_changes:
            changes["ilm_params"] = self.settings.ilm_params.replace(**ilm_changes)
        light_changes = {name: changes.pop(name) for name in ("azimuth", "altitude", "z_factor") if name in changes}
        if light_changes:
            changes["light"] = self.settings.light.replace(**light_changes)
        self.settings = replace(self.settings, **changes)
        self._start_job()

    def _toggle_ilm(self):
        self._set(ilm=not self.settings.ilm)

    def _light_left(self):
        self._set(azimuth=(self.settings.light.azimuth - 15.0) % 360.0)

    def _light_right(self):
        self._set(azimuth=(self.settings.light.azimuth + 15.0) % 360.0)

    def _light_up(self):
        self._set(altitude=min(90.0, self.settings.light.altitude + 5.0))

    def _light_down(self):
        self._set(altitude=max(0.0, self.settings.light.altitude - 5.0))

    def _z_up(self):
        self._set(z_factor=self.settings.z_factor * 1.25)

    def _z_down(self):
        self._set(z_factor=self.settings.z_factor / 1.25)

    def _toggle_directions(self):
        cycle = (4, 8, 16, 32)
        current = self.settings.ilm_params.directions
        self._set(directions=cycle[(cycle.index(current) + 1) % 4] if current in cycle else 8)

    def _shift_levels(self, delta: int):
        from ..ilm import resolve_levels

        scales = resolve_levels(self.settings.ilm_params.levels)
        if min(scales) + delta < 1:
            return
        shifted = tuple(scale + delta for scale in scales)
        self._set(levels=shifted[0] if len(shifted) == 1 else shifted)

    def _levels_up(self):
        self._shift_levels(1)

    def _levels_down(self):
        self._shift_levels(-1)

    def _toggle_color(self):
        color = "hypsometric" if self.settings.color == "gray" else "gray"
        self.settings = replace(self.settings, color=color)
        self.scene.set_color(color)

    def _reset_view(self):
        settings, camera = self._first
        self.settings = settings
        self.scene.set_color(settings.color)
        self.camera = camera
        self._camera_z = settings.z_factor
        self._anchor = (camera, settings.z_factor)
        self._followed = camera
        self.show_help = False  # the first picture has no key list
        self.error = None
        self._start_job()  # the first z_factor and ILM parameters, if the terrain shown has others

    def _toggle_help(self):
        self.show_help = not self.show_help

    # --- the camera follows z_factor -----------------------------------------------------------

    def _framing(self, geometry) -> OrbitCamera:
        return OrbitCamera.framing(geometry.bounds, self._frame_aspect, points=geometry.framing_points())

    def _follow_terrain(self, geometry) -> None:
        """Move the camera with the terrain just built for its ``z_factor`` (heights scale about 0).

        The camera keeps its place relative to the terrain's framing: its target moves as the
        framing's target does (with the terrain's centre), its distance and scene radius scale as
        the framing's do, its direction stays. The first camera under the first z_factor is the
        framing, so Z, X keep the terrain in the picture and Z then X give back the same camera.
        """
        z_factor = geometry.z_factor
        new = self._framings.get(z_factor)
        if new is None:
            new = self._framings[z_factor] = self._framing(geometry)
        if z_factor == self._camera_z:
            return
        if self.camera is not self._followed:  # moved by the user since: it is the new anchor
            self._anchor = (self.camera, self._camera_z)
        cam, anchor_z = self._anchor
        if z_factor != anchor_z:
            old = self._framings[anchor_z]
            target = np.asarray(cam.target) + (np.asarray(new.target) - np.asarray(old.target))
            cam = replace(cam, target=tuple(float(v) for v in target),
                          distance=cam.distance * new.distance / old.distance,
                          scene_radius=cam.scene_radius * new.scene_radius / old.scene_radius)
        self.camera = self._followed = cam
        self._camera_z = z_factor

    # --- background ILM ----------------------------------------------------------------------

    def _start_job(self) -> None:
        """Compute the mesh and ILM of the current settings if they need it and nothing runs."""
        if self._job is not None:
            return  # a newer request is picked up when this one ends
        settings = self.settings
        if settings.terrain_key in (self._built_key, self._failed_key):
            return
        self._job_key = settings.terrain_key
        self._job = self._executor.submit(_build, self.hm, settings, self.lod, self.tile_size, self.viewport)

    def poll(self) -> bool:
        """Upload a finished background result (call once a frame); True if one was uploaded."""
        job = self._job
        if job is None or not job.done():
            return False
        self._job = None
        key = self._job_key
        assert key is not None  # set with the job
        if key != self.settings.terrain_key and self.settings.terrain_key == self._built_key:
            # Asked for and taken back while it ran (R, or Z then X): what is shown is what is
            # asked for, camera included; uploading it would move the camera there and back.
            self._start_job()
            return False
        try:
            geometry, stretch = job.result()
        except Exception as exc:  # a bad setting: keep the old terrain, say why on screen
            self.error = " ".join(str(exc).split())
            self._failed_key = key
            uploaded = False
        else:
            self.error = None
            self._failed_key = None
            z_same = key[0] == self._built_key[0]
            self.scene.set_geometry(geometry, fields=("ilm",) if z_same else None)
            self._follow_terrain(geometry)  # built for key[0], its z_factor
            self.settings = replace(self.settings, stretch=stretch)
            self._built_key = key
            uploaded = True
        self._start_job()  # the keys may have moved on while it ran
        return uploaded

    def wait(self, timeout: float = 60.0) -> None:
        """Block until no background job is left (for scripts and tests)."""
        from concurrent.futures import wait

        deadline = time.monotonic() + timeout
        while self._job is not None:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("the background ILM computation did not finish in time")
            wait([self._job], timeout=left)
            self.poll()

    # --- window callbacks ---------------------------------------------------------------------

    def _bind_keys(self, wnd) -> dict:
        keys = wnd.keys
        undefined = "undefined"  # moderngl-window's value for keys a window library lacks
        mapping = {}
        for name, action, _ in KEYS:
            code = getattr(keys, name, undefined)
            if code is not None and code != undefined and code not in mapping:
                mapping[code] = action
        return mapping

    def on_key_event(self, key, action, modifiers) -> None:
        if action == self.wnd.keys.ACTION_PRESS and key in self._keymap:
            self.act(self._keymap[key])

    def on_mouse_drag_event(self, x: int, y: int, dx: int, dy: int) -> None:
        buttons = self.wnd.mouse_states
        if buttons.left and not (self.wnd.modifiers.shift):
            self.camera = self.camera.orbit(-dx * ORBIT_PER_PIXEL, dy * ORBIT_PER_PIXEL)
        elif buttons.right or buttons.middle or buttons.left:
            height = self.viewport[1]
            self.camera = self.camera.pan(-dx / height, dy / height)

    def on_mouse_scroll_event(self, x_offset: float, y_offset: float) -> None:
        self.camera = self.camera.zoom(ZOOM_PER_STEP ** float(y_offset))

    def on_resize(self, width: int, height: int) -> None:
        pass  # the viewport is read from the window every frame

    def on_close(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)

    def on_render(self, t: float, frame_time: float) -> None:
        """Draw one frame into the window's framebuffer."""
        start = time.perf_counter()
        self.poll()
        viewport = self.viewport
        self.ctx.viewport = (0, 0) + viewport
        self.wnd.clear(*BACKGROUND, 1.0)
        self.scene.draw(self.camera, viewport, self.settings.shading)
        self.frames += 1
        if frame_time > 0:  # smoothed, so the number is readable
            self.frame_ms = 1000.0 * frame_time if self.frame_ms == 0 else \
                0.9 * self.frame_ms + 100.0 * frame_time
        self.draw_ms = 1000.0 * (time.perf_counter() - start)
        now = time.monotonic()
        if now - self._status_at >= STATUS_INTERVAL or self.overlay.text is None:
            self._status_at = now
            self.overlay.set_text(self.status_line())
        self.overlay.draw(viewport)
        if self.show_help:
            self.help_overlay.set_text(help_text())
            self.help_overlay.draw(viewport, top=self.overlay.size[1] + 16)

    def release(self) -> None:
        """Stop the background thread and free the GPU resources (the window stays)."""
        self._executor.shutdown(wait=True, cancel_futures=True)
        self.overlay.release()
        self.help_overlay.release()
        self.scene.release()


def _window_class(name: str):
    if name not in WINDOW_CLASSES:
        raise ValueError(f"window must be one of {', '.join(WINDOW_CLASSES)}; got {name!r}")
    try:
        import moderngl_window
    except ImportError:
        raise NoDisplayError(
            "the viewer needs moderngl-window: pip install 'ilmshade[viewer]'") from None
    try:
        return moderngl_window.get_window_cls(f"moderngl_window.context.{name}.Window")
    except ImportError as exc:
        raise NoDisplayError(f"window library {name!r} is not usable here ({exc}); "
                             f"pip install {name} or choose another --window") from None


def check_display(window: str = "pyglet"):
    """The window class to use; raise :class:`NoDisplayError` (one line) if there is no display for it."""
    import os
    import sys

    if window != "headless" and sys.platform.startswith("linux") \
            and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise NoDisplayError("no display to open a window on (DISPLAY is not set); "
                             "use 'ilmshade render' or 'ilmshade orbit' for pictures without one")
    return _window_class(window)


def run_viewer(hm, settings: ViewerSettings = ViewerSettings(), *, geometry=None, window: str = "pyglet",
               size=(1280, 800), lod="auto", frames: int | None = None, samples: int = 4,
               drape=None) -> TerrainViewer:
    """Open a window on the terrain and run until it is closed (or for ``frames`` frames).

    Parameters
    ----------
    hm : Heightmap
    settings : ViewerSettings
    geometry : optional
        Built for ``settings`` already.
    window : str
        moderngl-window backend (:data:`WINDOW_CLASSES`); ``"headless"`` draws
        offscreen through EGL (for tests and scripts).
    size : (width, height)
    lod : {"auto", True, False}
    frames : int, optional
        Stop after this many frames.
    samples : int
        Multisampling of the window's framebuffer.
    drape : ndarray, shape (rows, cols, 3), optional
        Colours on the terrain's grid instead of the ramp
        (:meth:`~ilmshade.render3d.scene.TerrainScene.set_drape`).

    Returns
    -------
    TerrainViewer
        The (released) viewer, with its last settings and camera.

    Raises
    ------
    NoDisplayError
        No display, no moderngl-window, or the window cannot be opened.
    """
    cls = check_display(window)
    options = dict(title="ilmshade view", size=tuple(size), gl_version=(3, 3), vsync=True,
                   resizable=True, samples=samples, aspect_ratio=None)
    if window == "headless":
        options["backend"] = "egl"
    try:
        try:
            wnd = cls(**options)
        except Exception:
            if not samples:
                raise
            wnd = cls(**dict(options, samples=0))  # no multisampled framebuffer offered
    except Exception as exc:
        raise NoDisplayError(f"cannot open a {window} window ({' '.join(str(exc).split()) or type(exc).__name__}); "
                             "use 'ilmshade render' or 'ilmshade orbit' for pictures without one") from None
    from moderngl_window.timers.clock import Timer

    viewer = None
    try:
        viewer = TerrainViewer(wnd, hm, settings, geometry=geometry, lod=lod, drape=drape)
        timer = Timer()
        timer.start()
        count = 0
        while not wnd.is_closing and (frames is None or count < frames):
            current, delta = timer.next_frame()
            wnd.use()
            wnd.render(current, delta)
            if not wnd.is_closing:
                wnd.swap_buffers()
            count += 1
        timer.stop()
    finally:
        if viewer is not None:
            viewer.release()
        wnd.destroy()
    return viewer
