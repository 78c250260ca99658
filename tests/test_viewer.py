"""The desktop viewer's render class, run in moderngl-window's headless window (EGL).

Frames are drawn, keys pressed programmatically (by action and through the
key callback), the mouse dragged and scrolled, and the background ILM job
checked not to block drawing. Under CI (``CI=true``) a missing EGL or
moderngl-window fails these tests; elsewhere they are skipped.
"""

from __future__ import annotations

import importlib.util
import threading

import numpy as np
import pytest

from conftest import require
from ilmshade.datasets import mountains_and_valleys
from ilmshade.light import Light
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
    settings = ViewerSettings(ilm_params=IlmParams(levels=3), light=Light(altitude=90))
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
    assert (viewer.settings.light.azimuth, viewer.settings.light.altitude) == (300, 85)
    for _ in range(20):
        viewer.act("light_up")
    assert viewer.settings.light.altitude == 90
    viewer.act("light_right")
    assert viewer.settings.light.azimuth == 315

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
    # The job waits until released (or 120 s); were drawing to wait for it, the frames below would
    # come only after it had returned. No stopwatch: a busy machine draws slowly but still draws.
    release = threading.Event()
    returned = threading.Event()
    real_build = viewer_module._build

    def slow_build(*args, **kwargs):
        release.wait(120)
        try:
            return real_build(*args, **kwargs)
        finally:
            returned.set()

    monkeypatch.setattr(viewer_module, "_build", slow_build)
    viewer.act("levels_up")
    for _ in range(5):
        frame(viewer)
    assert viewer.busy and not returned.is_set()  # five frames drawn while the job waits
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
        assert view.settings.light.azimuth == 330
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


# --- Z / X keep the terrain framed; R resets everything; H shows the keys; the docs' table ----------

def raised_terrain(n=40, base=500.0):
    """A terrain on a base of ``base`` metres, as real DEMs are (Z used to lift it out of the view)."""
    from ilmshade.terrain import Heightmap

    return Heightmap.from_array(mountains_and_valleys(n).z + base, cellsize=30.0)


def steady(view):
    """Fix the on-screen line (it shows the frame time), so that pictures compare pixel for pixel."""
    view.status_line = lambda: "ILM test"
    return view


def edges(picture, overlay):
    """The picture's border pixels, less those under the on-screen line (drawn 8 pixels in)."""
    h, w = picture.shape[:2]
    border = np.zeros((h, w), bool)
    border[[0, -1]] = border[:, [0, -1]] = True
    border[8:8 + overlay.size[1], 8:8 + overlay.size[0]] = False
    return picture[border].astype(int)


def test_z_keeps_the_terrain_in_the_view():
    require_viewer()
    wnd = headless_window()
    view = TerrainViewer(wnd, raised_terrain(), ViewerSettings(ilm_params=IlmParams(levels=2)))
    try:
        aspect = SIZE[0] / SIZE[1]
        first = view.camera
        sky = np.array([round(255 * c) for c in BACKGROUND])
        for presses in range(1, 11):
            view.act("z_up")
            view.wait(timeout=60)
            geometry = view.scene.geometry
            assert geometry.z_factor == pytest.approx(1.25 ** presses)
            # The terrain's projected bounding box is inside the picture (and still fills much of it).
            ndc = view.camera.project(geometry.framing_points(), aspect)
            low, high = ndc[:, :2].min(axis=0), ndc[:, :2].max(axis=0)
            assert np.all(low >= -1.0) and np.all(high <= 1.0), presses
            assert np.max(high - low) > 1.0
            assert np.all(np.abs(ndc[:, 2]) <= 1.0)  # between the clip planes
            picture = frame(view)
        assert np.all(np.abs(edges(picture, view.overlay) - sky) <= 1)  # sky all round: nothing cut off
        assert np.any(np.abs(picture[SIZE[1] // 2].astype(int) - sky) > 2)  # the terrain in the middle
        for _ in range(10):
            view.act("z_down")
        view.wait(timeout=60)
        assert view.settings.z_factor == pytest.approx(1.0)
        assert view.camera.target == pytest.approx(first.target)
        assert view.camera.distance == pytest.approx(first.distance)
    finally:
        view.release()
        wnd.destroy()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_r_gives_back_the_first_picture(seed):
    require_viewer()
    wnd = headless_window()
    settings = ViewerSettings(ilm_params=IlmParams(levels=2), contrast="auto")
    view = steady(TerrainViewer(wnd, raised_terrain(32), settings))
    try:
        frame(view)
        first = frame(view)
        first_settings, first_camera = view.settings, view.camera
        rng = np.random.default_rng(seed)
        actions = [action for _, action, _ in KEYS if action != "reset_view"]
        for step in range(25):
            view.act(actions[rng.integers(len(actions))])
            if step % 5 == 0:
                view.camera = view.camera.orbit(float(rng.uniform(-90, 90)), -10).zoom(0.7).pan(0.1, 0)
                frame(view)
            if step == 12:
                view.wait(timeout=60)
        view.act("z_up")  # a job is running when R is pressed (seed 0..2 all end so)
        changed = frame(view)
        assert not np.array_equal(changed, first)
        view.act("reset_view")
        view.wait(timeout=60)
        assert view.settings == first_settings and view.camera == first_camera
        assert view.camera.scene_radius == first_camera.scene_radius and not view.show_help
        frame(view)
        assert np.array_equal(frame(view), first)
    finally:
        view.release()
        wnd.destroy()


def test_h_shows_and_hides_the_keys(viewer):
    steady(viewer)
    frame(viewer)
    plain = frame(viewer)
    viewer.act("toggle_help")
    assert viewer.show_help
    helped = frame(viewer)
    text = viewer.help_overlay.text
    assert text == viewer_module.help_text()
    assert len(text.splitlines()) == len(KEYS) + 2 and "Esc\tquit" in text
    for key, _, _ in KEYS:
        assert any(line.split("\t")[0] in (key, key.title()) for line in text.splitlines())
    assert all(ord(ch) < 128 or ch == "°" for ch in text)  # what Pillow's default font can draw
    assert viewer.help_overlay.size[1] > 5 * viewer.overlay.size[1]  # several lines
    assert not np.array_equal(helped, plain)
    viewer.act("toggle_help")
    assert not viewer.show_help and np.array_equal(frame(viewer), plain)


def test_the_docs_key_table_is_keys():
    from pathlib import Path

    from ilmshade.render3d.viewer import KEY_LABELS

    text = (Path(__file__).resolve().parents[1] / "docs" / "rendering.md").read_text(encoding="utf-8")
    lines = text.splitlines()
    start = lines.index("| key | does |")
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append(tuple(cell.strip() for cell in line.strip().strip("|").split("|")))
    assert rows == [(KEY_LABELS.get(key, key), text) for key, _, text in KEYS] + [("Esc", "quit")]
