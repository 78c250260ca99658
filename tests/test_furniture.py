"""Map furniture on 3-D stills: the scale bar, the north arrow and the title.

No OpenGL: the cameras are built directly and the furniture is drawn on a flat gray picture,
so every pixel that changed was drawn. The expected scale is worked out by hand from the
camera's distance and field of view, and north's direction from its azimuth and elevation.
"""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest
from scipy import ndimage

from ilmshade.render3d import furniture
from ilmshade.render3d.camera import OrbitCamera
from ilmshade.render3d.furniture import add_furniture, north_arrow, scale_bar, scale_length, title

GRAY = 128
BOUNDS = np.array([[-1000.0, -1000.0, 0.0], [1000.0, 1000.0, 200.0]])
CENTRE = (0.0, 0.0, 100.0)  # the box's middle, on its mid-height plane


def gray(width=400, height=300):
    return np.full((height, width, 3), GRAY, np.uint8)


def dark(picture):
    """Pixels of the ink (near black), not of the light box or the gray picture."""
    return picture.max(axis=-1) < 70


def changed(before, after):
    return np.any(before != after, axis=-1)


def hand_pixels_per_unit(height, distance, fov_y):
    """Pixels one ground unit spans at ``distance`` in front of the camera, across the view."""
    return height / (2.0 * distance * math.tan(math.radians(fov_y) / 2.0))


def bar_pixels(picture):
    """Length in pixels of the scale bar: the longest row of ink in the bottom-left quarter."""
    height, width = picture.shape[:2]
    quarter = dark(picture[height // 2:, : width // 2])
    return int(quarter.sum(axis=1).max())


# --- the scale bar -------------------------------------------------------------------------

@pytest.mark.parametrize("elevation, distance, fov_y", [
    (90, 5000.0, 35.0), (90, 12000.0, 35.0), (90, 5000.0, 60.0), (90, 800.0, 20.0),
    (40, 6000.0, 35.0), (15, 9000.0, 50.0)])
def test_scale_bar_is_the_ground_length_at_the_centre(elevation, distance, fov_y):
    # The target is the terrain's centre, so the centre lies `distance` in front of the camera,
    # at any elevation: one ground unit across the view spans H / (2 d tan(fov/2)) pixels there.
    camera = OrbitCamera(target=CENTRE, azimuth=180, elevation=elevation, distance=distance,
                         fov_y=fov_y, scene_radius=1500.0)
    picture = gray(400, 300)
    bar = scale_bar(picture, camera, BOUNDS)
    assert bar.drawn, bar.skipped
    expected = bar.length * hand_pixels_per_unit(300, distance, fov_y)
    assert abs(bar.pixels - expected) <= 1.0
    assert abs(bar_pixels(bar.image) - expected) <= 1.5
    # Roughly a fifth of the width: the round length nearest it.
    assert 0.12 * 400 <= bar.pixels <= 0.32 * 400
    # Bottom left, on the light box; nothing drawn elsewhere.
    left, top, right, bottom = bar.box
    assert left < 400 * 0.1 and bottom > 300 * 0.9 and right < 400 * 0.5
    rows, cols = np.nonzero(changed(picture, bar.image))
    assert rows.min() >= top and rows.max() < bottom and cols.min() >= left and cols.max() < right
    assert np.all(bar.image[bottom - 2, left + 1] > GRAY + 60)  # the light box, not the bar's ink


def test_scale_bar_of_a_framed_camera_uses_the_terrain_centre():
    # framing() pans the target across the view, never along it: the centre stays `distance` away.
    camera = OrbitCamera.framing(BOUNDS, 4 / 3, azimuth=230, elevation=35)
    bar = scale_bar(gray(), camera, BOUNDS)
    expected = bar.length * hand_pixels_per_unit(300, camera.distance, camera.fov_y)
    assert abs(bar_pixels(bar.image) - expected) <= 1.5


def test_scale_bar_is_measured_at_the_centre_not_at_the_target():
    # Target 500 m north of the centre and 100 m below it; camera from the south, 40° up, looking
    # along forward = (0, cos 40°, −sin 40°): the centre is nearer by 500 cos 40° + 100 sin 40°.
    camera = OrbitCamera(target=(0.0, 500.0, 0.0), azimuth=180, elevation=40, distance=4000.0,
                         scene_radius=1500.0)
    depth = 4000.0 - 500.0 * math.cos(math.radians(40)) - 100.0 * math.sin(math.radians(40))
    bar = scale_bar(gray(), camera, BOUNDS)
    expected = bar.length * hand_pixels_per_unit(300, depth, camera.fov_y)
    assert abs(bar.pixels - expected) <= 1.0
    assert abs(bar_pixels(bar.image) - expected) <= 1.5


@pytest.mark.parametrize("distance", np.geomspace(40.0, 4e6, 23))
def test_scale_bar_label_is_1_2_or_5_times_a_power_of_ten(distance):
    radius = distance / 3.0
    bounds = [[-radius, -radius, 0.0], [radius, radius, radius / 5]]
    camera = OrbitCamera(target=(0, 0, radius / 10), azimuth=180, elevation=90, distance=distance,
                         scene_radius=2 * radius)
    bar = scale_bar(gray(320, 240), camera, bounds)
    number, unit = bar.text.split(" ")
    value = float(number)
    mantissa = value / 10 ** math.floor(math.log10(value))
    assert round(mantissa, 9) in (1.0, 2.0, 5.0)
    if bar.length >= 1000:
        assert unit == "km" and value == pytest.approx(bar.length / 1000)
    else:
        assert unit == "m" and value == pytest.approx(bar.length)
    assert 0.12 * 320 <= bar.pixels <= 0.32 * 320


@pytest.mark.parametrize("target, units, length, label", [
    (430.0, "m", 500.0, "500 m"), (700.0, "m", 500.0, "500 m"), (800.0, "m", 1000.0, "1 km"),
    (999.0, "m", 1000.0, "1 km"), (1700.0, "m", 2000.0, "2 km"), (3.6e5, "m", 5e5, "500 km"),
    (0.013, "m", 0.01, "0.01 m"), (0.17, "m", 0.2, "0.2 m"),
    (12.0, "ft", 10.0, "10 ft"), (3000.0, "ft", 2000.0, "2000 ft"), (4000.0, "ft", 5280.0, "1 mi"),
    (8000.0, "ft", 10560.0, "2 mi"),
    (14.0, "units", 10.0, "10 units"), (14.0, "", 10.0, "10")])
def test_scale_length(target, units, length, label):
    assert scale_length(target, units) == (pytest.approx(length), label)


def test_scale_bar_feet_and_miles():
    camera = OrbitCamera(target=CENTRE, azimuth=180, elevation=90, distance=5000.0, scene_radius=1500.0)
    assert scale_bar(gray(), camera, BOUNDS, units="ft").text.endswith(" ft")
    far = OrbitCamera(target=CENTRE, azimuth=180, elevation=90, distance=90000.0, scene_radius=1500.0)
    assert scale_bar(gray(), far, BOUNDS, units="ft").text.endswith(" mi")


def test_scale_bar_horizon_view_draws_nothing():
    picture = gray()
    level = OrbitCamera(target=CENTRE, azimuth=180, elevation=0, distance=5000.0, scene_radius=1500.0)
    bar = scale_bar(picture, level, BOUNDS)
    assert not bar.drawn and "edge-on" in bar.skipped and bar.box is None
    assert np.array_equal(bar.image, picture)
    with pytest.warns(UserWarning, match="no scale bar: .*edge-on"):
        out = add_furniture(picture, level, BOUNDS, scalebar=True)
    assert np.array_equal(out, picture)
    # Just above the limit, it is drawn.
    low = OrbitCamera(target=CENTRE, azimuth=180, elevation=2 * furniture.MIN_GRAZING_ANGLE,
                      distance=5000.0, scene_radius=1500.0)
    assert scale_bar(picture, low, BOUNDS).drawn


def test_nothing_is_drawn_for_a_centre_behind_the_camera():
    # The camera stands 8 km north of the terrain, looking further north.
    away = OrbitCamera(target=(0, 9000, 100), azimuth=180, elevation=10, distance=1000.0,
                       scene_radius=1500.0)
    picture = gray()
    assert "behind the camera" in scale_bar(picture, away, BOUNDS).skipped
    assert "behind the camera" in north_arrow(picture, away, BOUNDS).skipped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = add_furniture(picture, away, BOUNDS, scalebar=True, compass=True)
    assert len(caught) == 2 and np.array_equal(out, picture)


def test_too_small_a_picture_draws_nothing():
    camera = OrbitCamera.framing(BOUNDS, 1.5, elevation=90)
    tiny = gray(24, 16)
    assert "too small" in scale_bar(tiny, camera, BOUNDS).skipped
    assert "too small" in north_arrow(tiny, camera, BOUNDS).skipped


# --- the north arrow -----------------------------------------------------------------------

def arrow_points(arrow):
    """Which way the drawn arrow points, from its pixels: a unit vector (x right, y down).

    In the arrow's box the largest patch of ink is the arrow, the rest the "N". The arrow points
    from its own middle to the "N", and its head is the heavier half of it on that side.
    """
    left, top, right, bottom = arrow.box
    ink = arrow.image[top:bottom, left:right].max(axis=-1) < 150
    labels, count = ndimage.label(ink, structure=np.ones((3, 3)))
    assert count >= 2
    sizes = ndimage.sum(ink, labels, range(1, count + 1))
    body = labels == 1 + int(np.argmax(sizes))
    rows, cols = np.nonzero(body)
    n_rows, n_cols = np.nonzero(ink & ~body)
    points = np.stack([cols, rows], axis=1).astype(float)
    towards = np.array([n_cols.mean(), n_rows.mean()]) - points.mean(axis=0)
    towards /= np.linalg.norm(towards)
    along = points @ towards
    middle = (along.min() + along.max()) / 2.0
    assert np.sum(along > middle) > 1.3 * np.sum(along < middle)  # the head is on the "N" side
    return towards


@pytest.mark.parametrize("azimuth, elevation, expected", [
    (180, 90, (0.0, -1.0)),   # from the south, north up: up the picture
    (0, 90, (0.0, 1.0)),      # from the north: down
    (270, 90, (-1.0, 0.0)),   # from the west looking east: north on the left hand
    (90, 90, (1.0, 0.0)),     # from the east looking west: north on the right
    (180, 35, (0.0, -1.0)),   # oblique: still up, the far side of the terrain
    (270, 35, (-1.0, 0.0)),
])
def test_north_arrow_points_north(azimuth, elevation, expected):
    camera = OrbitCamera.framing(BOUNDS, 4 / 3, azimuth=azimuth, elevation=elevation)
    picture = gray()
    arrow = north_arrow(picture, camera, BOUNDS)
    assert arrow.drawn and arrow.text == "N"
    assert arrow.direction == pytest.approx(expected, abs=1e-9)
    assert arrow_points(arrow) @ np.array(expected) > 0.97
    # Top right, and nothing drawn elsewhere.
    left, top, right, bottom = arrow.box
    assert left > 400 * 0.6 and bottom < 300 * 0.4
    rows, cols = np.nonzero(changed(picture, arrow.image))
    assert rows.min() >= top and rows.max() < bottom and cols.min() >= left and cols.max() < right


@pytest.mark.parametrize("azimuth, elevation", [(225, 90), (200, 35), (60, 50), (315, 20)])
def test_north_arrow_direction_between_the_axes(azimuth, elevation):
    # With the target at the centre, the centre is in the middle of the picture: a step north moves
    # ŷ·right = sin(az) to the right and ŷ·up = −cos(az)·sin(el) up the picture, so down the rows
    # by cos(az)·sin(el) (for az 225 from above: up and to the left).
    camera = OrbitCamera(target=CENTRE, azimuth=azimuth, elevation=elevation, distance=5000.0,
                         scene_radius=1500.0)
    az, el = math.radians(azimuth), math.radians(elevation)
    x, y = math.sin(az), math.cos(az) * math.sin(el)
    expected = (x / math.hypot(x, y), y / math.hypot(x, y))
    arrow = north_arrow(gray(), camera, BOUNDS)
    assert arrow.direction == pytest.approx(expected, abs=1e-6)
    assert arrow_points(arrow) @ np.array(expected) > 0.95


def test_north_along_the_line_of_sight_draws_no_arrow():
    level = OrbitCamera(target=CENTRE, azimuth=180, elevation=0, distance=5000.0, scene_radius=1500.0)
    picture = gray()
    arrow = north_arrow(picture, level, BOUNDS)
    assert "line of sight" in arrow.skipped and np.array_equal(arrow.image, picture)
    # Looking east along the horizon, north is to the left as ever.
    east = OrbitCamera(target=CENTRE, azimuth=270, elevation=0, distance=5000.0, scene_radius=1500.0)
    assert north_arrow(picture, east, BOUNDS).direction == pytest.approx((-1.0, 0.0))


# --- the title -----------------------------------------------------------------------------

def test_title_in_the_top_band_and_input_unchanged():
    picture = gray(400, 300)
    before = picture.copy()
    shown = title(picture, "Mountains and valleys")
    assert shown.drawn and shown.text == "Mountains and valleys"
    assert np.array_equal(picture, before)
    rows, cols = np.nonzero(changed(picture, shown.image))
    assert rows.max() < 0.15 * 300 and cols.min() < 0.1 * 400
    assert dark(shown.image).sum() > 100  # ink was drawn
    # The text is sized to the picture: about 3.5 % of its height, at least 10 px.
    big = title(gray(800, 600), "Mountains and valleys")
    small = title(gray(200, 150), "Mountains and valleys")
    assert big.box[3] - big.box[1] > 1.6 * (shown.box[3] - shown.box[1])
    ink_rows = np.nonzero(dark(small.image).any(axis=1))[0]
    assert ink_rows.max() - ink_rows.min() + 1 >= 9


def test_long_title_is_ellipsised_to_fit():
    picture = gray(300, 200)
    text = "A very long title about mountains and valleys seen from the south-west at dusk"
    shown = title(picture, text)
    assert shown.text.endswith("…") and len(shown.text) < len(text)
    assert text.startswith(shown.text[:-1].rstrip())
    margin = shown.box[0]
    assert shown.box[2] <= 300 - margin
    cols = np.nonzero(changed(picture, shown.image).any(axis=0))[0]
    assert cols.max() < 300 - margin


@pytest.mark.parametrize("text", ["", "   ", "\n"])
def test_empty_title_draws_nothing(text):
    picture = gray()
    shown = title(picture, text)
    assert not shown.drawn and np.array_equal(shown.image, picture)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.array_equal(add_furniture(picture, OrbitCamera(), BOUNDS, title=text), picture)


def test_title_keeps_the_letters_of_latin_greek_and_cyrillic():
    """Issue 26: DejaVu Sans (matplotlib's) draws them; CJK, which it lacks, becomes "?"."""
    shown = title(gray(900, 200), "Zürich — Łódź Αθήνα Москва 2 × 3 北京")
    assert shown.text == "Zürich — Łódź Αθήνα Москва 2 × 3 ??"
    assert furniture.default_font_path().name == "DejaVuSans.ttf"


def test_title_characters_the_font_lacks_are_stood_in_for(monkeypatch):
    """Without DejaVu Sans, Pillow's own font: accents dropped, dashes and signs stood in for."""
    monkeypatch.setattr(furniture, "default_font_path", lambda: None)
    furniture._font.cache_clear()
    try:
        shown = title(gray(600, 200), "Zürich — 2 × 3")
    finally:
        furniture._font.cache_clear()
    assert shown.text == "Zurich - 2 x 3"


def test_a_font_file_given_draws_the_title():
    from pathlib import Path

    serif = Path(furniture.default_font_path()).with_name("DejaVuSerif.ttf")
    picture = gray(400, 120)
    sans = title(picture, "Łódź")
    other = title(picture, "Łódź", font=serif)
    assert other.text == sans.text == "Łódź"
    assert not np.array_equal(other.image, sans.image)
    out = add_furniture(picture, OrbitCamera(), BOUNDS, title="Łódź", font=str(serif))
    assert np.array_equal(out, other.image)


def test_a_file_that_is_not_a_font_is_refused(tmp_path):
    text = tmp_path / "notes.ttf"
    text.write_text("not a font")
    with pytest.raises(ValueError, match="is not a font file"):
        furniture.check_font(text)
    with pytest.raises(ValueError, match="does not exist"):
        furniture.check_font(tmp_path / "missing.ttf")
    with pytest.raises(ValueError, match="is not a font file"):
        add_furniture(gray(), OrbitCamera(), BOUNDS, title="x", font=text)


def test_title_with_the_bitmap_font_when_freetype_is_missing(monkeypatch):
    from PIL import ImageFont

    bitmap = getattr(ImageFont, "load_default_imagefont", None)
    if bitmap is None:
        pytest.skip("this Pillow has no separate bitmap default font")

    def no_freetype(size=None):
        if size is not None:
            raise ImportError("The _imagingft C module is not installed")
        return bitmap()

    def no_truetype(*args, **kwargs):
        raise ImportError("The _imagingft C module is not installed")

    monkeypatch.setattr(ImageFont, "load_default", no_freetype)
    monkeypatch.setattr(ImageFont, "truetype", no_truetype)
    furniture._font.cache_clear()  # fonts loaded with FreeType before
    picture = gray(200, 100)
    try:
        shown = title(picture, "Grand Canyon — a very long title for so small a picture")
    finally:
        furniture._font.cache_clear()  # no bitmap font for the tests after this one
    assert shown.drawn and shown.text.endswith("...") and "?" not in shown.text
    assert dark(shown.image).sum() > 20


# --- all together --------------------------------------------------------------------------

def test_add_furniture_draws_all_three_apart_and_leaves_the_input():
    camera = OrbitCamera.framing(BOUNDS, 4 / 3, azimuth=200, elevation=35)
    picture = gray(400, 300)
    before = picture.copy()
    text = "Mountains and valleys from the south-south-west, Lambert × ILM, D = 8, L = 5"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = add_furniture(picture, camera, BOUNDS, scalebar=True, compass=True, title=text)
    assert np.array_equal(picture, before) and out is not picture
    assert out.shape == picture.shape and out.dtype == np.uint8
    drawn = changed(picture, out)
    assert drawn[:50, :100].any() and drawn[-50:, :100].any() and drawn[:60, -60:].any()
    assert not drawn[100:200].any()  # the middle band holds none of it
    # The long title stops short of the north arrow: some column between them is untouched.
    top = drawn[:60]
    cols = np.nonzero(top.any(axis=0))[0]
    assert not top[:, cols.min():cols.max() + 1].any(axis=0).all()
    # Nothing asked, nothing drawn (but still a new array).
    plain = add_furniture(picture, camera, BOUNDS)
    assert np.array_equal(plain, picture) and plain is not picture


def test_bad_inputs_are_refused():
    camera = OrbitCamera()
    with pytest.raises(ValueError, match="uint8 RGB"):
        add_furniture(np.zeros((10, 10), np.uint8), camera, BOUNDS)
    with pytest.raises(ValueError, match="uint8 RGB"):
        scale_bar(np.zeros((10, 10, 3)), camera, BOUNDS)
    with pytest.raises(ValueError, match="bounds"):
        add_furniture(gray(), camera, [[0, 0], [1, 1]])
    with pytest.raises(TypeError, match="OrbitCamera"):
        north_arrow(gray(), "camera", BOUNDS)
    with pytest.raises(TypeError, match="units"):
        scale_length(10.0, units=3)
    with pytest.raises(ValueError, match="positive"):
        scale_length(0.0)
    assert re.fullmatch(r"[0-9.]+ km", scale_length(1234.0)[1])
