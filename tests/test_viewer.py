"""The desktop viewer's render class, run in moderngl-window's headless window (EGL).

Frames are drawn, keys pressed programmatically (by action and through the
key callback), the mouse dragged and scrolled, and the background ILM job
checked not to block drawing. Under CI (``CI=true``) a missing EGL or
moderngl-window fails these tests; elsewhere they are skipped.
"""

from __future__ import annotations

import importlib.util
import threading
import time

import numpy as np
import pytest

from conftest import require
from ilmshade.datasets import mountains_and_valleys
from ilmshade.params import IlmParams
from ilmshade.render3d import viewer as viewer_module
from ilmshade.render3d.offscreen import headless_unavailable
from ilmshade.render3d.scene import BACKGROUND
from ilmshade.render3d.viewer import KEYS, TerrainViewer, ViewerSettings

SIZE = (96, 72)

# moderngl-window 3.1 imports PyGLM the old way; not ours to fix.
pytestmark = pytest.mark.filterwarnings("ignore:Importing PyGLM:PendingDeprecationWarning")


def require_viewer():
    reason = headless_unavailable()
    if reason is None and importlib.util.find_spec("moderngl_window") is None:
        reason = "moderngl-window is not installed (pip install 'ilmshade[viewer]')"
    require(not reason, f"the viewer cannot run: {reason}")


def headless_window(keys=None):
    from moderngl_window.context.headless import Window

    cls = Window
    if keys is not None:
        cls = type("KeyedWindow", (Window,), {"keys": keys})
    return cls(size=SIZE, gl_version=(3, 3), backend="egl", vsync=False)


@pytest.fixture
def viewer():
    require_viewer()
    wnd = headless_window()
    settings = ViewerSettings(ilm_params=IlmParams(levels=3), light_altitude=90)
    view = TerrainViewer(wnd, mountains_and_valleys(40), settings)
    yield view
    view.release()
    wnd.destroy()


def frame(view, dt=1 / 60):
    view.wnd.use()
    view.wnd.render(0.0, dt)
    view.wnd.swap_buffers()
    w, h = SIZE
    data = view.wnd.fbo.read(components=3, alignment=1)
    return np.frombuffer(data, dtype=np.uint8).reshape(h, w, 3)[::-1]


def test_draws_frames_with_the_status_line(viewer):
    for _ in range(3):
        picture = frame(viewer)
    sky = np.array([round(255 * c) for c in BACKGROUND])
    assert np.any(np.abs(picture[SIZE[1] // 2].astype(int) - sky) > 2)  # terrain in the middle
    assert np.all(np.abs(picture[-1, -1].astype(int) - sky) <= 1)  # sky in a corner
    assert viewer.frames == 3 and viewer.scene.stats.triangles == 2 * 39 * 39
    line = viewer.status_line()
    assert "ILM on (D=8, L=3)" in line and "light 315°/90°" in line and "frame" in line and "fps" in line
    assert viewer.overlay.text is not None  # drawn on screen


def test_key_actions(viewer):
    frame(viewer)
    with_ilm = frame(viewer).astype(int)
    viewer.act("toggle_ilm")
    assert viewer.settings.ilm is False
    without = frame(viewer).astype(int)
    assert without.sum() > with_ilm.sum()  # valleys brighter without the ILM
    assert "ILM off" in viewer.status_line()
    viewer.act("toggle_ilm")

    viewer.act("light_left")
    viewer.act("light_down")
    assert (viewer.settings.light_azimuth, viewer.settings.light_altitude) == (300, 85)
    for _ in range(20):
        viewer.act("light_up")
    assert viewer.settings.light_altitude == 90
    viewer.act("light_right")
    assert viewer.settings.light_azimuth == 315

    viewer.act("toggle_color")
    coloured = frame(viewer).astype(int)
    assert np.ptp(coloured, axis=-1).max() > 40 and viewer.settings.color == "hypsometric"

    camera = viewer.camera
    viewer.camera = camera.orbit(90, -20).zoom(2)
    viewer.act("reset_view")
    assert viewer.camera == camera
    with pytest.raises(ValueError, match="unknown viewer action"):
        viewer.act("fly")


def test_ilm_and_z_factor_change_in_the_background(viewer):
    frame(viewer)
    z_before = viewer.scene.geometry.positions[:, 2].max()
    viewer.act("levels_up")
    viewer.act("toggle_directions")
    viewer.act("z_up")
    assert viewer.busy and "computing" in viewer.status_line()
    viewer.wait(timeout=60)
    frame(viewer)
    s = viewer.settings
    assert (s.ilm_params.levels, s.ilm_params.directions, s.z_factor) == (4, 16, 1.25)
    assert viewer.scene.geometry.z_factor == 1.25
    assert viewer.scene.geometry.positions[:, 2].max() == pytest.approx(1.25 * z_before, rel=1e-6)
    assert "ILM on (D=16, L=4)" in viewer.status_line() and "z x1.25" in viewer.status_line()
    viewer.act("z_down")
    viewer.act("levels_down")
    viewer.act("levels_down")
    viewer.act("levels_down")
    viewer.act("levels_down")  # stops at 1
    viewer.wait(timeout=60)
    assert viewer.settings.ilm_params.levels == 1 and viewer.scene.geometry.z_factor == 1.0


def test_drawing_goes_on_while_the_ilm_is_computed(viewer, monkeypatch):
    release = threading.Event()
    real_build = viewer_module._build

    def slow_build(*args, **kwargs):
        release.wait(10)
        return real_build(*args, **kwargs)

    monkeypatch.setattr(viewer_module, "_build", slow_build)
    viewer.act("levels_up")
    start = time.perf_counter()
    for _ in range(5):
        frame(viewer)
    elapsed = time.perf_counter() - start
    assert viewer.busy and elapsed < 5  # five frames drawn while the job waits
    release.set()
    viewer.wait(timeout=30)
    assert not viewer.busy and viewer.settings.ilm_params.levels == 4


def test_a_failing_setting_is_reported_on_screen(monkeypatch):
    require_viewer()
    wnd = headless_window()
    settings = ViewerSettings(ilm_params=IlmParams(levels=2, weights="0.6,0.4"))
    view = TerrainViewer(wnd, mountains_and_valleys(24), settings)
    try:
        before = view.scene.geometry
        view.act("levels_up")  # three levels, two weights
        view.wait(timeout=30)
        assert "weights" in view.status_line() and view.scene.geometry is before
        frame(view)
    finally:
        view.release()
        wnd.destroy()


def test_key_callback_and_mouse(monkeypatch):
    require_viewer()
    from moderngl_window.context.base import BaseKeys, KeyModifiers

    # The headless window has no key codes; give each key its name as its code.
    keys = type("NamedKeys", (BaseKeys,), {name: name for name, _, _ in KEYS}
                | {"ACTION_PRESS": "press", "ACTION_RELEASE": "release"})
    wnd = headless_window(keys)
    view = TerrainViewer(wnd, mountains_and_valleys(24), ViewerSettings(ilm_params=IlmParams(levels=2)))
    try:
        wnd.key_event_func("I", "press", KeyModifiers())
        assert view.settings.ilm is False
        wnd.key_event_func("I", "release", KeyModifiers())  # releases do nothing
        assert view.settings.ilm is False
        wnd.key_event_func("RIGHT", "press", KeyModifiers())
        assert view.settings.light_azimuth == 330
        wnd.key_event_func("Q", "press", KeyModifiers())  # not bound

        camera = view.camera
        wnd.mouse_states.left = True
        wnd.mouse_drag_event_func(10, 10, 20, 0)
        assert view.camera.azimuth == pytest.approx((camera.azimuth - 6) % 360)
        wnd.mouse_states.left = False
        wnd.mouse_states.right = True
        wnd.mouse_drag_event_func(10, 10, 0, 12)
        assert view.camera.target != camera.target and view.camera.azimuth != camera.azimuth
        wnd.mouse_states.right = False
        distance = view.camera.distance
        wnd.mouse_scroll_event_func(0, 2)
        assert view.camera.distance == pytest.approx(distance * 0.81)
        frame(view)
    finally:
        view.release()
        wnd.destroy()


def test_every_key_has_an_action():
    names = [action for _, action, _ in KEYS]
    assert len(set(names)) == len(names)
    assert all(hasattr(TerrainViewer, "_" + action) for action in names)
