"""Map furniture for 3-D stills: a scale bar, a north arrow and a title, drawn on the picture.

Everything is worked out from the :class:`~ilmshade.render3d.camera.OrbitCamera`
that made the picture and the terrain's box (``TerrainMesh.bounds`` /
``LodTerrain.bounds``, ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` in ground
units), at the terrain's *centre*: the middle of the box, on its mid-height
plane.

- **Scale bar** (bottom left): a round length — 1, 2 or 5 × 10^k ground units
  — drawn as long as that length looks at the centre, measured along the
  picture's horizontal (the camera's right vector, which lies in the ground
  plane and in the image plane, so the length does not depend on where along
  the bar it is measured). Perspective makes nearer ground larger: the scale is
  true at the centre only.
- **North arrow** (top right): the direction on screen of +y (north) at the
  centre, with an "N".
- **Title** (top left): one line of text, shortened with "…" when too long.

Each sits on a white box, 70 % opaque, in near-black ink, so it reads on the
renderer's pale background and on dark terrain alike. Pillow draws them in DejaVu
Sans (the file matplotlib ships: Latin, Greek and Cyrillic in full), or in a font
file given (``font=``: e.g. one with CJK); Pillow's own font where FreeType is
missing. No OpenGL is involved.

Examples
--------
>>> import numpy as np
>>> from ilmshade.render3d.camera import OrbitCamera
>>> bounds = [[-1500, -1500, 0], [1500, 1500, 400]]
>>> camera = OrbitCamera.framing(bounds, 4 / 3, azimuth=180, elevation=90)
>>> picture = np.full((300, 400, 3), 128, np.uint8)
>>> bar = scale_bar(picture, camera, bounds)
>>> bar.text, bar.length, bar.pixels
('1 km', 1000.0, 92)
>>> north_arrow(picture, camera, bounds).direction   # straight up the picture
(0.0, -1.0)
>>> out = add_furniture(picture, camera, bounds, scalebar=True, compass=True, title="Test")
>>> out.shape, bool((picture == 128).all())           # a new picture; the input is unchanged
((300, 400, 3), True)
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .camera import OrbitCamera

__all__ = ["add_furniture", "scale_bar", "north_arrow", "title", "scale_length", "terrain_centre",
           "Placed", "ScaleBar", "NorthArrow", "MIN_GRAZING_ANGLE"]

#: Ink (text, bar, arrow) and the box behind it (white, about 70 % opaque).
INK = (20, 20, 20)
BOX = (255, 255, 255, 178)

#: The scale bar aims at this fraction of the picture's width (the round length nearest it, on
#: a log scale: between about 13 % and 32 %, and within 15–25 % whenever a round length is).
BAR_FRACTION = 0.2

#: Below this angle (degrees) between the line of sight and the ground at the terrain's centre,
#: the ground is seen edge-on and no scale bar is drawn.
MIN_GRAZING_ANGLE = 1.0

#: Known ground units and the larger unit their lengths switch to (metres to km at 1000 m,
#: feet to miles at 5280 ft); any other name is shown as given, without a larger unit.
UNIT_STEPS: dict[str, tuple[tuple[str, float], ...]] = {
    "m": (("m", 1.0), ("km", 1000.0)),
    "ft": (("ft", 1.0), ("mi", 5280.0)),
}


@dataclass(frozen=True)
class Placed:
    """What one piece of furniture drew on a picture, or why it drew nothing.

    Attributes
    ----------
    image : ndarray of uint8, shape (height, width, 3)
        A new picture with the piece drawn (a copy of the input when nothing was drawn).
    box : (left, top, right, bottom) or None
        The pixels covered (right and bottom exclusive); None when nothing was drawn.
    text : str
        The text drawn ("500 m", "N", the title as shown); "" when nothing was drawn.
    skipped : str
        Why nothing was drawn; "" when something was.
    """

    image: np.ndarray
    box: tuple[int, int, int, int] | None
    text: str
    skipped: str = ""

    @property
    def drawn(self) -> bool:
        """Whether anything was drawn."""
        return not self.skipped


@dataclass(frozen=True)
class ScaleBar(Placed):
    """A scale bar: :class:`Placed` with its length in ground units and in pixels."""

    length: float = 0.0
    pixels: int = 0


@dataclass(frozen=True)
class NorthArrow(Placed):
    """A north arrow: :class:`Placed` with north's direction on screen.

    ``direction`` is a unit vector in picture axes (x to the right, y down the rows):
    ``(0, -1)`` is straight up. None when nothing was drawn.
    """

    direction: tuple[float, float] | None = None


# --- checks and shared geometry ------------------------------------------------------------

def _check_image(image) -> np.ndarray:
    picture = np.asarray(image)
    if picture.dtype != np.uint8 or picture.ndim != 3 or picture.shape[2] != 3 \
            or picture.shape[0] < 1 or picture.shape[1] < 1:
        raise ValueError(f"image must be a uint8 RGB array of shape (height, width, 3); "
                         f"got {picture.dtype} of shape {picture.shape}")
    return picture


def _check_camera(camera) -> OrbitCamera:
    if not isinstance(camera, OrbitCamera):
        raise TypeError(f"camera must be an OrbitCamera; got {type(camera).__name__}")
    return camera


def terrain_centre(bounds) -> np.ndarray:
    """The middle of a terrain's box, on its mid-height plane.

    Parameters
    ----------
    bounds : array_like, shape (2, 3)
        ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` in ground units.

    Examples
    --------
    >>> terrain_centre([[-10, 0, 100], [30, 20, 300]]).tolist()
    [10.0, 10.0, 200.0]
    """
    box = np.asarray(bounds, dtype=np.float64)
    if box.shape != (2, 3) or not np.all(np.isfinite(box)):
        raise ValueError(f"bounds must be [[xmin, ymin, zmin], [xmax, ymax, zmax]]; got {bounds!r}")
    return box.mean(axis=0)


def _to_pixels(camera: OrbitCamera, points, size: tuple[int, int]) -> np.ndarray:
    """Picture coordinates (x right, y down, in pixels) of world points."""
    width, height = size
    ndc = camera.project(points, width / height)
    return np.stack([(ndc[:, 0] + 1.0) * width / 2.0, (1.0 - ndc[:, 1]) * height / 2.0], axis=1)


def _centre_depth(camera: OrbitCamera, centre: np.ndarray) -> float:
    """How far in front of the camera the centre lies, along its line of sight."""
    return float((centre - camera.eye) @ camera.frame[2])


def _centre_scale(camera: OrbitCamera, bounds, size: tuple[int, int]) -> tuple[float, str]:
    """Pixels per ground unit at the terrain's centre along the picture's horizontal, or why none."""
    centre = terrain_centre(bounds)
    depth = _centre_depth(camera, centre)
    if not depth > 0:
        return math.nan, "the terrain's centre is behind the camera"
    sight = centre - camera.eye
    grazing = math.degrees(math.asin(min(1.0, abs(float(sight[2])) / float(np.linalg.norm(sight)))))
    if grazing < MIN_GRAZING_ANGLE:
        return math.nan, (f"the line of sight meets the ground at the terrain's centre at {grazing:.2g}°, "
                          f"under {MIN_GRAZING_ANGLE:g}°: the ground is seen edge-on there")
    # The screen's horizontal on the ground: the camera's right vector, flattened onto the ground
    # plane (an orbit camera's already lies in it). A step along it keeps its depth, so the step's
    # length on screen is proportional to its length on the ground.
    right = np.array(camera.frame[0], dtype=np.float64)
    right[2] = 0.0
    norm = float(np.linalg.norm(right))
    if norm < 1e-12:
        return math.nan, "the picture's horizontal has no direction on the ground"
    step = 0.1 * depth
    ends = _to_pixels(camera, [centre - step / 2 * right / norm, centre + step / 2 * right / norm], size)
    scale = float(np.linalg.norm(ends[1] - ends[0])) / step
    if not (math.isfinite(scale) and scale > 0):
        return math.nan, "the ground has no extent on screen at the terrain's centre"
    return scale, ""


def _screen_north(camera: OrbitCamera, bounds, size: tuple[int, int]) -> tuple[tuple[float, float] | None, str]:
    """Unit direction on screen (x right, y down) of +y at the terrain's centre, or why none."""
    centre = terrain_centre(bounds)
    depth = _centre_depth(camera, centre)
    if not depth > 0:
        return None, "the terrain's centre is behind the camera"
    step = 1e-4 * depth
    ends = _to_pixels(camera, [centre, centre + [0.0, step, 0.0]], size)
    delta = ends[1] - ends[0]
    length = float(np.linalg.norm(delta))
    # Compare with what the same step spans across the line of sight: a small fraction of it
    # means north points (nearly) straight into or out of the picture.
    across = step * camera.pixels_per_unit(size[1]) / depth
    if not (math.isfinite(length) and length > 0.01 * across):
        return None, "north points along the line of sight: it has no direction on screen"
    dx, dy = (float(v) / length for v in delta)
    return (round(dx, 12) + 0.0, round(dy, 12) + 0.0), ""


# --- lengths and labels --------------------------------------------------------------------

def _round_number(target: float) -> tuple[int, int]:
    """(mantissa, exponent): the number 1, 2 or 5 × 10^exponent nearest ``target`` on a log scale."""
    k = math.floor(math.log10(target))
    candidates = [(m, e) for e in (k - 1, k, k + 1) for m in (1, 2, 5)]
    return min(candidates, key=lambda c: abs(math.log(c[0] * 10.0 ** c[1] / target)))


def _format_number(mantissa: int, exponent: int) -> str:
    if exponent >= 0:
        return str(mantissa * 10 ** exponent)
    return f"{mantissa * 10.0 ** exponent:.{-exponent}f}"


def scale_length(target: float, units: str = "m") -> tuple[float, str]:
    """The round length nearest ``target`` ground units, and its label.

    Round: 1, 2 or 5 × 10^k of the unit shown, the nearest on a log scale. Metres are shown
    in km from 1000 m, feet in miles from 5280 ft; any other unit name is shown as given
    ("" shows the bare number).

    Parameters
    ----------
    target : float
        A positive length, ground units.
    units : str
        The ground units' name: "m" (default), "ft" or any other.

    Returns
    -------
    (float, str)
        The length in ground units, and the label.

    Examples
    --------
    >>> scale_length(430.0)
    (500.0, '500 m')
    >>> scale_length(1700.0)
    (2000.0, '2 km')
    >>> scale_length(0.013)
    (0.01, '0.01 m')
    >>> scale_length(8000.0, "ft")
    (10560.0, '2 mi')
    >>> scale_length(14.0, "px")
    (10.0, '10 px')
    """
    if not isinstance(units, str):
        raise TypeError(f"units must be a string (e.g. 'm' or 'ft'); got {type(units).__name__}")
    if isinstance(target, bool) or not isinstance(target, (int, float, np.integer, np.floating)) \
            or not math.isfinite(target) or target <= 0:
        raise ValueError(f"target length must be a positive number; got {target!r}")
    steps = UNIT_STEPS.get(units, ((units, 1.0),))
    for name, factor in reversed(steps):  # the largest unit in which the length is at least 1
        mantissa, exponent = _round_number(float(target) / factor)
        if exponent >= 0 or factor == steps[0][1]:
            number = _format_number(mantissa, exponent)
            length = float(mantissa * 10 ** exponent) * factor if exponent >= 0 \
                else float(number) * factor
            return length, f"{number} {name}" if name else number
    raise AssertionError("unreachable: the smallest unit always answers")  # pragma: no cover


# --- drawing -------------------------------------------------------------------------------

def default_font_path():
    """DejaVu Sans as matplotlib ships it (a path), or None where it is not there.

    Examples
    --------
    >>> default_font_path().name
    'DejaVuSans.ttf'
    """
    from pathlib import Path

    import matplotlib

    path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
    return path if path.is_file() else None


def check_font(path) -> str:
    """``path`` as a string if it is a font file FreeType reads (TrueType, OpenType, …), else a ValueError.

    Examples
    --------
    >>> check_font(default_font_path()).endswith("DejaVuSans.ttf")
    True
    >>> check_font(__file__)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: ...furniture.py is not a font file (give a TrueType or OpenType font, e.g. a .ttf or .otf)
    """
    from PIL import ImageFont

    name = str(path)
    try:
        ImageFont.truetype(name, 12)
    except ImportError:
        raise ValueError(f"cannot use the font {name}: this Pillow was built without FreeType") from None
    except (OSError, ValueError):
        import os

        if not os.path.isfile(name):
            raise ValueError(f"font {name} does not exist (or is not a file)") from None
        raise ValueError(f"{name} is not a font file (give a TrueType or OpenType font, "
                         "e.g. a .ttf or .otf)") from None
    return name


@lru_cache(maxsize=32)
def _font(size: int, path: str | None = None):
    """The font ``path`` (default :func:`default_font_path`) at ``size`` pixels.

    Without the file, or without FreeType: Pillow's bundled scalable font, or its bitmap one.
    """
    from PIL import ImageFont

    chosen = path if path is not None else default_font_path()
    if chosen is not None:
        try:
            return ImageFont.truetype(str(chosen), size)
        except (OSError, ImportError):
            if path is not None:
                check_font(path)  # raises, saying what is wrong with it
                raise
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError, ImportError):  # Pillow < 10.1, or built without FreeType
        return ImageFont.load_default()


def _font_name(font) -> str | None:
    return None if font is None else str(font)


def _scalable(font) -> bool:
    from PIL import ImageFont

    return isinstance(font, ImageFont.FreeTypeFont)


#: Stand-ins for characters the font lacks (Pillow's own holds ASCII and a little punctuation);
#: others lose their accents (é → e) or become "?" (CJK in DejaVu Sans: give a font that has it).
STAND_INS = {"—": "-", "–": "-", "‒": "-", "−": "-", "×": "x", "•": "·", "µ": "u", "ß": "ss",
             "ø": "o", "Ø": "O", "æ": "ae", "Æ": "AE", "œ": "oe", "Œ": "OE", "ł": "l", "Ł": "L",
             "đ": "d", "Đ": "D", "ð": "d", "Ð": "D", "þ": "th", "Þ": "Th", "ı": "i"}


def _has_glyph(font):
    """A test of whether ``font`` draws a character as itself (not as its missing-glyph box)."""
    if not _scalable(font):
        return lambda c: ord(c) < 256  # the bitmap font: Latin-1

    def signature(c: str):
        mask = font.getmask(c)
        return mask.size, bytes(mask)

    missing = signature("\U0010fffd")  # a private-use character: the missing-glyph box
    return lambda c: c == " " or signature(c) != missing


def _printable(text: str, font) -> str:
    """``text`` on one line, in characters the font can draw.

    Examples
    --------
    >>> _printable("Zürich —  Łódź\\n 2 × 3 北京", _font(12))
    'Zürich — Łódź 2 × 3 ??'
    """
    import unicodedata

    line = " ".join(text.split())
    has = _has_glyph(font)
    known: dict[str, str] = {}
    for c in set(line):
        if has(c):
            known[c] = c
        elif c in STAND_INS:
            known[c] = STAND_INS[c]
        else:
            plain = "".join(p for p in unicodedata.normalize("NFKD", c) if has(p) and p != " ")
            known[c] = plain or "?"
    return "".join(known[c] for c in line)


def _ink_box(text: str, font, *, line: bool = True) -> tuple[int, int, int, int]:
    """(left, top, right, bottom) of the text's ink drawn at (0, 0).

    With ``line``, as high as "Hg" at least: boxes of one height whatever the letters.
    """
    from PIL import Image, ImageDraw

    probe = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    left, top, right, bottom = probe.textbbox((0, 0), text or " ", font=font)
    if not line:
        return int(left), int(top), int(right), int(bottom)
    _, ref_top, _, ref_bottom = probe.textbbox((0, 0), "Hg", font=font)
    return int(left), int(min(top, ref_top)), int(right), int(max(bottom, ref_bottom))


def _layout(size: tuple[int, int]) -> tuple[int, int, int]:
    """(margin, label font size, padding) in pixels for a picture of this size."""
    width, height = size
    margin = max(4, round(0.02 * min(width, height)))
    label = max(10, round(0.03 * height))
    return margin, label, max(3, round(0.35 * label))


def _boxed(picture: np.ndarray, box: tuple[int, int, int, int]):
    """The picture as a Pillow RGB image with the light box composited at ``box``."""
    from PIL import Image

    base = Image.fromarray(picture, "RGB").convert("RGBA")
    overlay = Image.new("RGBA", base.size, (0, 0, 0, 0))
    left, top, right, bottom = box
    overlay.paste(BOX, (left, top, right, bottom))
    return Image.alpha_composite(base, overlay).convert("RGB")


def scale_bar(image, camera: OrbitCamera, bounds, *, units: str = "m", font=None) -> ScaleBar:
    """A scale bar in the bottom-left corner, true at the terrain's centre.

    The length is the round length (1, 2 or 5 × 10^k, see :func:`scale_length`) whose bar
    comes nearest a fifth of the picture's width; its pixels are that ground length as
    projected at the terrain's centre along the picture's horizontal.

    Parameters
    ----------
    image : ndarray of uint8, shape (height, width, 3)
        The rendered picture (row 0 at the top); not modified.
    camera : OrbitCamera
        The camera that made it.
    bounds : array_like, shape (2, 3)
        The terrain's box, ground units (``TerrainMesh.bounds``, ``LodTerrain.bounds``).
    units : str
        The ground units' name (see :func:`scale_length`).

    Returns
    -------
    ScaleBar
        ``skipped`` says why nothing was drawn: the ground seen edge-on at the centre
        (within :data:`MIN_GRAZING_ANGLE` of the horizon), the centre behind the camera,
        or a picture too small for the bar.
    """
    from PIL import ImageDraw

    picture = _check_image(image)
    _check_camera(camera)
    height, width = picture.shape[:2]
    size = (width, height)
    scale, why = _centre_scale(camera, bounds, size)
    if why:
        return ScaleBar(picture.copy(), None, "", why)
    length, label = scale_length(BAR_FRACTION * width / scale, units)
    pixels = int(round(length * scale))
    margin, font_size, pad = _layout(size)
    font = _font(font_size, _font_name(font))
    label = _printable(label, font)
    lx0, ly0, lx1, ly1 = _ink_box(label, font)
    label_w, label_h = lx1 - lx0, ly1 - ly0
    thick = max(3, round(0.3 * font_size))
    tick = max(2, round(0.4 * font_size))
    gap = max(2, round(0.25 * font_size))
    inner = max(pixels, label_w)
    box_w = inner + 2 * pad
    box_h = pad + label_h + gap + tick + thick + pad
    if pixels < 2 or box_w > width - 2 * margin or box_h > height - 2 * margin:
        return ScaleBar(picture.copy(), None, "",
                        f"a {width}×{height} picture is too small for a scale bar of {label} ({pixels} px)")
    left, bottom = margin, height - margin
    box = (left, bottom - box_h, left + box_w, bottom)
    canvas = _boxed(picture, box)
    draw = ImageDraw.Draw(canvas)
    x0 = left + pad
    bar_top = bottom - pad - thick
    draw.rectangle((x0, bar_top, x0 + pixels - 1, bar_top + thick - 1), fill=INK)
    tick_w = max(1, thick // 2)
    for tx in (x0, x0 + pixels - tick_w):
        draw.rectangle((tx, bar_top - tick, tx + tick_w - 1, bar_top - 1), fill=INK)
    text_x = min(max(x0 + (pixels - label_w) // 2, x0), x0 + inner - label_w)
    draw.text((text_x - lx0, box[1] + pad - ly0), label, font=font, fill=INK)
    return ScaleBar(np.array(canvas), box, label, "", length, pixels)


def north_arrow(image, camera: OrbitCamera, bounds, *, font=None) -> NorthArrow:
    """A north arrow in the top-right corner: where +y points on screen at the terrain's centre.

    Straight down with north up (azimuth 180, elevation 90) it points up the picture; from
    the north (azimuth 0) down; from the west (azimuth 270, looking east) to the left.

    Parameters
    ----------
    image, camera, bounds
        As for :func:`scale_bar`.

    Returns
    -------
    NorthArrow
        ``direction`` is north on screen (x right, y down); ``skipped`` says why nothing was
        drawn (north along the line of sight, the centre behind the camera, a picture too small).
    """
    from PIL import Image, ImageDraw

    picture = _check_image(image)
    _check_camera(camera)
    height, width = picture.shape[:2]
    size = (width, height)
    direction, why = _screen_north(camera, bounds, size)
    if direction is None:
        return NorthArrow(picture.copy(), None, "", why)
    margin, font_size, _ = _layout(size)
    side = max(round(0.14 * min(width, height)), 3 * font_size)
    if side > width - 2 * margin or side > height - 2 * margin:
        return NorthArrow(picture.copy(), None, "", f"a {width}×{height} picture is too small for a north arrow")
    box = (width - margin - side, margin, width - margin, margin + side)
    canvas = _boxed(picture, box)
    # Drawn four times larger on a transparent tile, then scaled down: smooth edges at any angle.
    k = 4
    big = side * k
    tile = Image.new("RGBA", (big, big), (*INK, 0))
    draw = ImageDraw.Draw(tile)
    ink = (*INK, 255)
    d = np.array(direction)
    n = np.array([-d[1], d[0]])  # across the arrow
    o = np.array([big / 2.0, big / 2.0])
    tip, tail = o + 0.12 * big * d, o - 0.38 * big * d
    base = o - 0.12 * big * d  # of the head
    half_shaft = max(0.035 * big, 1.0 * k)
    shaft = [tail + half_shaft * n, base + half_shaft * n, base - half_shaft * n, tail - half_shaft * n]
    head = [tip, base + 0.13 * big * n, base - 0.13 * big * n]
    draw.polygon([tuple(p) for p in shaft], fill=ink)
    draw.polygon([tuple(p) for p in head], fill=ink)
    font = _font(max(8, round(0.28 * big)), _font_name(font))
    nx0, ny0, nx1, ny1 = _ink_box("N", font, line=False)
    centre_n = o + 0.31 * big * d
    draw.text((centre_n[0] - (nx0 + nx1) / 2.0, centre_n[1] - (ny0 + ny1) / 2.0), "N", font=font, fill=ink)
    small = tile.resize((side, side), Image.Resampling.LANCZOS)
    composed = canvas.convert("RGBA")
    composed.alpha_composite(small, (box[0], box[1]))
    return NorthArrow(np.array(composed.convert("RGB")), box, "N", "", direction)


def title(image, text: str, *, max_width: int | None = None, font=None) -> Placed:
    """A title on one line at the top left, on a light box; shortened with "…" when too long.

    Parameters
    ----------
    image : ndarray of uint8, shape (height, width, 3)
        The picture; not modified.
    text : str
        The title; runs of white space (new lines included) become one space.
    max_width : int, optional
        The most pixels the box may span from the picture's left edge (e.g. to leave room for a
        north arrow); default the picture's width less its margins.
    font : str or path, optional
        A TrueType or OpenType file to draw it in; default DejaVu Sans
        (:func:`default_font_path`). Characters the font lacks lose their
        accents or become "?".

    Returns
    -------
    Placed
        ``text`` is the title as drawn; ``skipped`` says why nothing was (an empty title, a
        picture too small).

    Examples
    --------
    >>> import numpy as np
    >>> picture = np.full((120, 160, 3), 128, np.uint8)
    >>> title(picture, "Mountains and valleys").text
    'Mountains and valleys'
    >>> shown = title(picture, "Mountains and valleys, 200 × 200 points, from the south").text
    >>> shown.endswith("…"), len(shown) < 40
    (True, True)
    >>> title(picture, "  ").skipped
    'the title is empty'
    """
    from PIL import ImageDraw

    picture = _check_image(image)
    if not isinstance(text, str):
        raise TypeError(f"title must be a string; got {type(text).__name__}")
    height, width = picture.shape[:2]
    margin, _, _ = _layout((width, height))
    font_size = max(10, round(0.035 * height))
    pad = max(3, round(0.35 * font_size))
    font = _font(font_size, _font_name(font))
    line = _printable(text, font)
    if not line:
        return Placed(picture.copy(), None, "", "the title is empty")
    room = width - 2 * margin if max_width is None else min(int(max_width), width) - margin
    ellipsis = "…" if _scalable(font) else "..."

    def box_width(s: str) -> int:
        x0, _, x1, _ = _ink_box(s, font)
        return x1 - x0 + 2 * pad

    if box_width(line) > room:
        lo, hi = 0, len(line)  # the longest prefix that fits with the ellipsis: lo fits, hi does not
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if box_width(line[:mid].rstrip() + ellipsis) <= room:
                lo = mid
            else:
                hi = mid
        line = line[:lo].rstrip() + ellipsis
        if lo == 0 or box_width(line) > room:
            return Placed(picture.copy(), None, "", f"a {width}×{height} picture is too narrow for a title")
    x0, y0, x1, y1 = _ink_box(line, font)
    box_h = y1 - y0 + 2 * pad
    if box_h > height - 2 * margin:
        return Placed(picture.copy(), None, "", f"a {width}×{height} picture is too low for a title")
    box = (margin, margin, margin + x1 - x0 + 2 * pad, margin + box_h)
    canvas = _boxed(picture, box)
    ImageDraw.Draw(canvas).text((margin + pad - x0, margin + pad - y0), line, font=font, fill=INK)
    return Placed(np.array(canvas), box, line, "")


_title = title  # add_furniture's keyword ``title`` hides the function there


def add_furniture(image, camera: OrbitCamera, bounds, *, scalebar: bool = False, compass: bool = False,
                  title: str | None = None, units: str = "m", font=None) -> np.ndarray:
    """A rendered picture with a scale bar, a north arrow and a title, as asked.

    The scale bar goes bottom left, the north arrow top right, the title top left (shortened
    to leave room for the arrow). A piece that cannot be drawn — a scale bar when the ground
    is seen edge-on, north pointing into the picture, a picture too small — is left out with
    a :class:`UserWarning` saying why.

    Parameters
    ----------
    image : ndarray of uint8, shape (height, width, 3)
        The picture (row 0 at the top); not modified.
    camera : OrbitCamera
        The camera that made it.
    bounds : array_like, shape (2, 3)
        The terrain's box, ground units.
    scalebar, compass : bool
        Draw the scale bar / the north arrow.
    title : str, optional
        The title; None or "" draws none.
    units : str
        The ground units' name for the scale bar (see :func:`scale_length`).
    font : str or path, optional
        The font file of every label (see :func:`title`); default DejaVu Sans.

    Returns
    -------
    ndarray of uint8, shape (height, width, 3)
        A new array.
    """
    picture = _check_image(image).copy()
    _check_camera(camera)
    if font is not None:
        check_font(font)
    terrain_centre(bounds)  # bad bounds fail whatever is asked
    if scalebar:
        bar = scale_bar(picture, camera, bounds, units=units, font=font)
        if bar.skipped:
            warnings.warn(f"no scale bar: {bar.skipped}", UserWarning, stacklevel=2)
        picture = bar.image
    room = None
    if compass:
        arrow = north_arrow(picture, camera, bounds, font=font)
        if arrow.skipped:
            warnings.warn(f"no north arrow: {arrow.skipped}", UserWarning, stacklevel=2)
        elif arrow.box is not None:
            room = arrow.box[0] - _layout((picture.shape[1], picture.shape[0]))[0]
        picture = arrow.image
    if title is not None and title.strip():
        heading = _title(picture, title, max_width=room, font=font)
        if heading.skipped:
            warnings.warn(f"no title: {heading.skipped}", UserWarning, stacklevel=2)
        picture = heading.image
    return picture
