"""Colour ramps: by height, GDAL's color-relief text files, and what ``--color`` accepts (SPEC §4).

- :class:`ColorRamp` — stops of heights or percentages of the height range to
  RGBA, interpolated linearly (as ``gdaldem color-relief``); :class:`ColorStop`.
- :func:`gray_ramp`, :func:`hypsometric_ramp` — the built-in ramps.
- :func:`read_color_relief` — a gdaldem color-relief text file.
- :func:`resolve_color` — a name, a path or a ramp, as ``--color`` takes them.

:func:`ilmshade.lighting.shade_color` multiplies a ramp's colours by the shading.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .errors import IlmshadeError
from .validation import real_number

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "ColorStop",
    "ColorRamp",
    "gray_ramp",
    "hypsometric_ramp",
    "read_color_relief",
    "resolve_color",
    "NAMED_COLORS",
    "HYPSOMETRIC_STOPS",
    "COLOR_NAMES",
    "land_ramp",
    "bathymetric_ramp",
    "check_color_range",
    "LAND_STOPS",
    "SEA_STOPS",
]



#: GDAL's named colours (gdaldem color-relief), RGB 0..255; ``none`` (transparent) is ours.
NAMED_COLORS: dict[str, tuple[int, int, int, int]] = {
    "white": (255, 255, 255, 255),
    "black": (0, 0, 0, 255),
    "red": (255, 0, 0, 255),
    "green": (0, 255, 0, 255),
    "blue": (0, 0, 255, 255),
    "yellow": (255, 255, 0, 255),
    "magenta": (255, 0, 255, 255),
    "cyan": (0, 255, 255, 255),
    "aqua": (0, 191, 191, 255),
    "grey": (191, 191, 191, 255),
    "gray": (191, 191, 191, 255),
    "orange": (255, 127, 0, 255),
    "brown": (191, 127, 63, 255),
    "purple": (127, 0, 255, 255),
    "violet": (127, 0, 255, 255),
    "indigo": (0, 127, 255, 255),
    "none": (0, 0, 0, 0),
}


def _rgba(color, what: str = "color") -> tuple[int, int, int, int]:
    if isinstance(color, str):
        key = color.strip().lower()
        if key in NAMED_COLORS:
            return NAMED_COLORS[key]
        raise ValueError(f"{what}: unknown colour name {color!r}; known: {', '.join(NAMED_COLORS)}")
    try:
        parts = [int(v) if float(v) == int(v) else None for v in color]
    except (TypeError, ValueError):
        raise TypeError(f"{what} must be (R, G, B) or (R, G, B, A) integers 0..255; got {color!r}") from None
    if len(parts) not in (3, 4) or any(v is None or not 0 <= v <= 255 for v in parts):
        raise ValueError(f"{what} must be (R, G, B) or (R, G, B, A) integers 0..255; got {color!r}")
    if len(parts) == 3:
        parts.append(255)
    return tuple(parts)  # type: ignore[return-value]


@dataclass(frozen=True)
class ColorStop:
    """One stop of a :class:`ColorRamp`.

    Parameters
    ----------
    value : float
        A height, or a percentage (0..100) of the height range when
        ``percent`` is true.
    rgba : (R, G, B, A)
        Integers 0..255.
    percent : bool
        Whether ``value`` is a percentage of the min..max height range.
    """

    value: float
    rgba: tuple[int, int, int, int]
    percent: bool = False

    def resolve(self, low: float, high: float) -> float:
        """The stop's height, given the height range ``low..high``."""
        if self.percent:
            return low + self.value / 100.0 * (high - low)
        return self.value


def _stop(item, index: int) -> ColorStop:
    if isinstance(item, ColorStop):
        return item
    try:
        value, color = item
    except (TypeError, ValueError):
        raise TypeError(
            f"stops[{index}] must be (value, (R, G, B[, A])) or a ColorStop; got {item!r}"
        ) from None
    percent = False
    if isinstance(value, str):
        text = value.strip()
        if not text.endswith("%"):
            raise ValueError(f"stops[{index}]: a text value must be a percentage like '50%'; got {value!r}")
        try:
            value = float(text[:-1])
        except ValueError:
            raise ValueError(f"stops[{index}]: not a percentage: {value!r}") from None
        percent = True
        if not 0.0 <= value <= 100.0:
            raise ValueError(f"stops[{index}]: a percentage must be within 0%..100%; got {text}")
    else:
        value = real_number(f"stops[{index}] value", value)
    return ColorStop(float(value), _rgba(color, f"stops[{index}] colour"), percent)


class ColorRamp:
    """Colours by height: stops with linear interpolation between them, clamped outside.

    Stop values are heights or percentages of the heightmap's min..max
    height range (``"N%"``), as in GDAL's color-relief files. Between two
    stops the colour is interpolated linearly (per channel, alpha too);
    below the first and above the last stop it is the end colour. Where two
    stops share a value the colour steps there (a height exactly at the step
    takes the first of them). NaN heights get the ``nodata`` colour.

    Parameters
    ----------
    stops : sequence of (value, colour) or ColorStop
        ``value`` a height or a string ``"N%"`` (0 ≤ N ≤ 100); ``colour``
        ``(R, G, B)`` or ``(R, G, B, A)`` integers 0..255, or a named colour
        (:data:`NAMED_COLORS`). At least one stop. They are kept sorted
        (stably) by value; mixed height/percent stops are sorted once the
        height range is known.
    nodata : colour
        The colour of nodata cells; default transparent black ``(0, 0, 0, 0)``.
    name : str
        A label, shown in messages.

    Examples
    --------
    >>> ramp = ColorRamp([(0, (0, 0, 0)), (100, (255, 255, 255))])
    >>> (ramp([[50.0, 200.0]]) * 255).round().tolist()
    [[[128.0, 128.0, 128.0, 255.0], [255.0, 255.0, 255.0, 255.0]]]
    >>> pct = ColorRamp([("0%", "black"), ("100%", "white")])
    >>> (pct([[10.0, 15.0, 20.0]]) * 255).round()[0, :, 0].tolist()
    [0.0, 128.0, 255.0]
    """

    def __init__(self, stops: Iterable[ColorStop | tuple[float | str, str | Sequence[int]]],
                 nodata: str | Sequence[int] = (0, 0, 0, 0), name: str = "custom") -> None:
        if isinstance(stops, (str, bytes)):
            raise TypeError("stops must be a sequence of (value, colour) pairs")
        items = [_stop(item, i) for i, item in enumerate(stops)]
        if not items:
            raise ValueError("a colour ramp needs at least one stop")
        if len({s.percent for s in items}) == 1:
            items.sort(key=lambda s: s.value)
        self.stops: tuple[ColorStop, ...] = tuple(items)
        self.nodata: tuple[int, int, int, int] = _rgba(nodata, "nodata colour")
        self.name = name

    @classmethod
    def flat(cls, color: str | Sequence[int], nodata: str | Sequence[int] = (0, 0, 0, 0)) -> ColorRamp:
        """One colour for every height.

        Examples
        --------
        >>> (ColorRamp.flat("orange")([[1.0]]) * 255).round().tolist()
        [[[255.0, 127.0, 0.0, 255.0]]]
        """
        return cls([(0.0, color)], nodata=nodata, name=f"flat {color}")

    @property
    def uses_percent(self) -> bool:
        """Whether any stop is a percentage of the height range."""
        return any(s.percent for s in self.stops)

    def __repr__(self) -> str:
        return f"ColorRamp({self.name!r}, {len(self.stops)} stops)"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ColorRamp):
            return NotImplemented
        return self.stops == other.stops and self.nodata == other.nodata

    def resolve(self, height_range: tuple[float, float] = (0.0, 100.0)) -> tuple[np.ndarray, np.ndarray]:
        """Stop heights and colours for a given height range.

        Parameters
        ----------
        height_range : (low, high)
            The range percentages refer to.

        Returns
        -------
        values : ndarray of float64, shape (n,)
            Stop heights, sorted (stably).
        colors : ndarray of float64, shape (n, 4)
            RGBA 0..255 of each stop.

        Examples
        --------
        >>> v, c = ColorRamp([("50%", "red"), (0, "blue")]).resolve((0, 1000))
        >>> v.tolist(), c[:, 0].tolist()
        ([0.0, 500.0], [0.0, 255.0])
        """
        low, high = (float(v) for v in height_range)
        values = np.array([s.resolve(low, high) for s in self.stops], dtype=np.float64)
        colors = np.array([s.rgba for s in self.stops], dtype=np.float64)
        order = np.argsort(values, kind="stable")
        return values[order], colors[order]

    def rgba255(self, z: ArrayLike, height_range: tuple[float, float] | None = None) -> np.ndarray:
        """Colours of heights as float64 RGBA in 0..255 (unrounded).

        Parameters
        ----------
        z : array_like of float
            Heights; NaN gets the nodata colour.
        height_range : (low, high), optional
            What percentages refer to; default the min..max of ``z``.

        Returns
        -------
        ndarray of float64, shape ``z.shape + (4,)``
        """
        heights = np.asarray(z, dtype=np.float64)
        nan = np.isnan(heights)
        out = np.empty(heights.shape + (4,), dtype=np.float64)
        out[...] = self.nodata
        if nan.all():
            return out
        if height_range is None:
            valid = heights[~nan]
            height_range = (valid.min(), valid.max())
        values, colors = self.resolve(height_range)
        v = heights[~nan]
        n = len(values)
        i = np.searchsorted(values, v, side="left")  # first stop not below v
        hi = np.minimum(i, n - 1)
        lo = np.clip(i - 1, 0, n - 1)
        span = values[hi] - values[lo]
        t = np.ones_like(v)
        np.divide(v - values[lo], span, out=t, where=span > 0)
        t = np.clip(t, 0.0, 1.0)[:, None]
        out[~nan] = colors[lo] + t * (colors[hi] - colors[lo])
        return out

    def __call__(self, z: ArrayLike, height_range: tuple[float, float] | None = None) -> np.ndarray:
        """Colours of heights as float32 RGBA in [0, 1].

        Parameters
        ----------
        z : array_like of float
            Heights; NaN gets the nodata colour.
        height_range : (low, high), optional
            What percentages refer to; default the min..max of ``z``.

        Returns
        -------
        ndarray of float32, shape ``z.shape + (4,)``
        """
        return (self.rgba255(z, height_range) / 255.0).astype(np.float32)

    def to_bytes(self, z: ArrayLike, height_range: tuple[float, float] | None = None) -> np.ndarray:
        """Colours as uint8 RGBA, rounded half up as ``gdaldem color-relief`` does.

        (GDAL 3.6 adds 0.45 instead of 0.5 before truncating, so an exact
        ``.5`` can come out one level lower there.)

        Examples
        --------
        >>> ColorRamp([(0, "black"), (2, "white")]).to_bytes([1.0]).tolist()
        [[128, 128, 128, 255]]
        """
        return np.floor(self.rgba255(z, height_range) + 0.5).clip(0, 255).astype(np.uint8)


def gray_ramp() -> ColorRamp:
    """Flat white: :func:`shade_color` with it is :func:`shade` in three channels.

    Examples
    --------
    >>> gray_ramp()([[0.0, 5.0]]).tolist()
    [[[1.0, 1.0, 1.0, 1.0], [1.0, 1.0, 1.0, 1.0]]]
    """
    return ColorRamp([("0%", (255, 255, 255)), ("100%", (255, 255, 255))], name="gray")


#: The built-in hypsometric tints, percent of the height range → RGB.
HYPSOMETRIC_STOPS = (
    ("0%", (62, 112, 64)),      # deep lowland green
    ("12%", (94, 142, 74)),
    ("25%", (140, 172, 96)),    # light green
    ("38%", (196, 196, 128)),   # olive-yellow
    ("50%", (222, 206, 154)),   # tan
    ("62%", (200, 164, 112)),   # light brown
    ("75%", (164, 122, 82)),    # brown
    ("87%", (150, 130, 118)),   # bare rock
    ("95%", (214, 208, 204)),
    ("100%", (255, 255, 255)),  # snow
)


def hypsometric_ramp() -> ColorRamp:
    """The built-in cartographic ramp: greens → tans → browns → white, by percent of height.

    Examples
    --------
    >>> ramp = hypsometric_ramp()
    >>> ramp.uses_percent, ramp.to_bytes([[0.0, 100.0]])[0, :, :3].tolist()
    (True, [[62, 112, 64], [255, 255, 255]])
    """
    return ColorRamp(HYPSOMETRIC_STOPS, name="hypsometric")


#: The land ramp of ``hypsometric``, in metres above sea level: the same tints as
#: :data:`HYPSOMETRIC_STOPS`, at heights a cartographer expects (snow only above 4000 m).
LAND_STOPS = (
    (0.0, (62, 112, 64)),
    (150.0, (94, 142, 74)),
    (400.0, (140, 172, 96)),
    (800.0, (196, 196, 128)),
    (1300.0, (222, 206, 154)),
    (1900.0, (200, 164, 112)),
    (2600.0, (164, 122, 82)),
    (3300.0, (150, 130, 118)),
    (4000.0, (214, 208, 204)),
    (5000.0, (255, 255, 255)),
)

#: The sea of ``bathymetric``, in metres (negative below sea level): deep blue to the shallow shelf.
SEA_STOPS = (
    (-8000.0, (8, 29, 88)),
    (-4000.0, (27, 58, 140)),
    (-1500.0, (54, 100, 180)),
    (-200.0, (110, 160, 220)),
    (-1e-3, (172, 212, 240)),
)

#: The named ramps of ``--color`` (besides a color-relief file).
COLOR_NAMES = ("gray", "hypsometric", "bathymetric", "relative")


def land_ramp() -> ColorRamp:
    """``hypsometric``: green lowlands to white summits, by height in metres (below 0: the lowland green).

    Examples
    --------
    >>> land_ramp().to_bytes([[0.0, 5000.0]])[0, :, :3].tolist()
    [[62, 112, 64], [255, 255, 255]]
    """
    return ColorRamp(LAND_STOPS, name="hypsometric")


def bathymetric_ramp() -> ColorRamp:
    """``bathymetric``: blues below sea level (0), then the land ramp above it.

    Examples
    --------
    >>> ramp = bathymetric_ramp()
    >>> ramp.to_bytes([[-8000.0, -200.0, 0.0]])[0, :, :3].tolist()
    [[8, 29, 88], [110, 160, 220], [62, 112, 64]]
    """
    return ColorRamp(SEA_STOPS + LAND_STOPS, name="bathymetric")


def _stretched(ramp: ColorRamp, color_range: tuple[float, float]) -> ColorRamp:
    """A named ramp's stops in metres moved onto ``MIN..MAX`` (``--color-range``).

    Sea level stays at 0 where the range spans it: the sea's stops go onto
    MIN..0 and the land's onto 0..MAX; otherwise the whole ramp is stretched
    linearly over the range.
    """
    values, colors = ramp.resolve((0.0, 100.0))
    values = np.asarray(values, dtype=np.float64)
    low, high = color_range
    sea, land = values < 0, values >= 0
    out = np.empty_like(values)
    if sea.any() and low < 0.0 < high:
        out[sea] = values[sea] / -values[sea].min() * -low
        out[land] = values[land] / values[land].max() * high
    else:
        out = low + (values - values.min()) / (values.max() - values.min()) * (high - low)
    stops = [(float(v), tuple(int(c) for c in rgba)) for v, rgba in zip(out, colors)]
    return ColorRamp(stops, nodata=ramp.nodata, name=ramp.name)


def check_color_range(color_range) -> tuple[float, float]:
    """``(MIN, MAX)`` as finite floats with MIN < MAX; an error naming ``color_range`` otherwise.

    Examples
    --------
    >>> check_color_range((5, 1))
    Traceback (most recent call last):
    ...
    ValueError: color range MIN MAX must have MIN < MAX; got 5 1
    """
    low, high = (real_number("color range", v) for v in color_range)
    if not low < high:
        raise ValueError(f"color range MIN MAX must have MIN < MAX; got {low:g} {high:g}")
    return low, high


_SEPARATORS = re.compile(r"[ \t,:]+")
_LINE_FORMAT = "expected 'elevation R G B [A]' or 'elevation colour-name [A]'"


def _channel(token: str, where: str, what: str) -> int:
    try:
        value = int(token)
    except ValueError:
        raise IlmshadeError(f"{where}: {what} must be an integer 0..255; got {token!r}") from None
    if not 0 <= value <= 255:
        raise IlmshadeError(f"{where}: {what} must be within 0..255; got {value}")
    return value


def read_color_relief(path: str | os.PathLike[str]) -> ColorRamp:
    """Read a GDAL color-relief text file (the format ``gdaldem color-relief`` reads).

    Each line is ``elevation R G B [A]`` or ``elevation colour-name [A]``;
    the elevation is a number, a percentage ``N%`` of the raster's min..max,
    or ``nv`` (the nodata colour). Fields are separated by spaces, tabs,
    commas or colons; lines starting with ``#`` (or ``/``) and blank lines
    are skipped, and so is anything after a ``#`` on a line. Colour names
    are GDAL's (:data:`NAMED_COLORS`); ``none`` (transparent) is an
    ilmshade extension. Colours are interpolated linearly between entries
    (gdaldem's default).

    Parameters
    ----------
    path : str or os.PathLike
        The text file.

    Returns
    -------
    ColorRamp

    Raises
    ------
    IlmshadeError
        The file is missing or unreadable, or a line is malformed (the
        message names the file and line), or it holds no colour entries.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "ramp.txt"
    >>> _ = f.write_text("# a ramp\\n0 0 0 255\\n50% 255,255,0\\nnv 0 0 0 0\\n100% white\\n")
    >>> ramp = read_color_relief(f)
    >>> [(s.value, s.percent) for s in ramp.stops], ramp.nodata
    ([(0.0, False), (50.0, True), (100.0, True)], (0, 0, 0, 0))
    """
    name = os.fspath(path)
    if not os.path.exists(name):
        raise IlmshadeError(f"colour file {name!r} does not exist")
    if os.path.isdir(name):
        raise IlmshadeError(f"colour file {name!r} is a folder, not a text file")
    try:
        lines = _read_small_text(name).splitlines()
    except UnicodeDecodeError:
        raise IlmshadeError(f"colour file {name!r} is not UTF-8 text") from None
    except OSError as exc:
        raise IlmshadeError(f"cannot read colour file {name!r}: {exc.strerror or exc}") from None

    stops: list[ColorStop] = []
    nodata = None
    for number, raw in enumerate(lines, start=1):
        where = f"{name}, line {number}"
        line = raw.strip()
        if not line or line[0] in "#/":
            continue
        line = line.split("#", 1)[0]
        tokens = [t for t in _SEPARATORS.split(line.strip()) if t]
        if len(tokens) < 2:
            raise IlmshadeError(f"{where}: {_LINE_FORMAT}; got {raw.strip()!r}")
        if len(tokens) > 5:
            raise IlmshadeError(f"{where}: too many fields ({len(tokens)}); {_LINE_FORMAT}")
        head, rest = tokens[0], tokens[1:]
        if rest[0].lower() in NAMED_COLORS:
            if len(rest) > 2:
                raise IlmshadeError(f"{where}: a colour name takes at most an alpha after it; "
                                    f"{_LINE_FORMAT}")
            rgba = list(NAMED_COLORS[rest[0].lower()])
            if len(rest) == 2:
                rgba[3] = _channel(rest[1], where, "alpha")
        elif re.fullmatch(r"[+-]?\d+", rest[0]):
            if len(rest) < 3:
                raise IlmshadeError(f"{where}: {len(rest)} colour value(s); {_LINE_FORMAT}")
            rgba = [_channel(t, where, what) for t, what in zip(rest, ("red", "green", "blue", "alpha"))]
            if len(rgba) == 3:
                rgba.append(255)
        else:
            raise IlmshadeError(f"{where}: unknown colour {rest[0]!r}; use R G B numbers or one of "
                                f"{', '.join(NAMED_COLORS)}")
        rgba_t = (rgba[0], rgba[1], rgba[2], rgba[3])  # four channels by construction above
        if head.lower() == "nv":
            if nodata is None:
                nodata = rgba_t
            continue
        if head.endswith("%"):
            try:
                pct = float(head[:-1])
            except ValueError:
                raise IlmshadeError(f"{where}: not a percentage: {head!r}") from None
            if not 0.0 <= pct <= 100.0:
                raise IlmshadeError(f"{where}: a percentage must be within 0%..100%; got {head}")
            stops.append(ColorStop(pct, rgba_t, percent=True))
            continue
        try:
            value = float(head)
        except ValueError:
            raise IlmshadeError(f"{where}: elevation must be a number, 'N%' or 'nv'; got {head!r}") from None
        if not math.isfinite(value):
            raise IlmshadeError(f"{where}: elevation must be finite; got {head!r}")
        stops.append(ColorStop(value, rgba_t))
    if not stops:
        raise IlmshadeError(f"colour file {name!r} holds no colour entries ({_LINE_FORMAT})")
    return ColorRamp(stops, nodata=nodata if nodata is not None else (0, 0, 0, 0),
                     name=os.path.basename(name))


#: The largest colour file read, in bytes: gdaldem's colour tables are a few kilobytes; a special
#: file (``/dev/zero``) or a mistaken huge one is refused instead of read until memory runs out.
MAX_COLOR_FILE_BYTES = 1 << 20


def _read_small_text(name: str) -> str:
    """The text of a regular file of at most :data:`MAX_COLOR_FILE_BYTES` (UTF-8, BOM dropped).

    A FIFO, a device or a socket is refused from its ``stat`` before it is
    opened (opening a FIFO waits for a writer, reading ``/dev/zero`` never ends).
    """
    import stat

    info = os.stat(name)
    if not stat.S_ISREG(info.st_mode):
        raise IlmshadeError(f"colour file {name!r} is not a regular file (a FIFO, device or socket); "
                            "give a text file")
    with open(name, "rb") as fh:
        data = fh.read(MAX_COLOR_FILE_BYTES + 1)
    if len(data) > MAX_COLOR_FILE_BYTES:
        raise IlmshadeError(f"colour file {name!r} is larger than {MAX_COLOR_FILE_BYTES >> 20} MiB; "
                            "a colour table holds a few lines")
    return data.decode("utf-8-sig")


#: The names :func:`resolve_color` accepts besides paths.


def resolve_color(color: str | os.PathLike[str] | ColorRamp,
                  color_range: tuple[float, float] | None = None) -> ColorRamp:
    """Turn what ``--color`` accepts into a :class:`ColorRamp`.

    Parameters
    ----------
    color : str, os.PathLike or ColorRamp
        ``"gray"`` (or ``"grey"``): :func:`gray_ramp`; ``"hypsometric"``:
        :func:`land_ramp` (by height in metres); ``"bathymetric"``:
        :func:`bathymetric_ramp` (blues below sea level 0); ``"relative"``:
        :func:`hypsometric_ramp`, the same tints stretched over each raster's own
        height range; a path to a GDAL color-relief text file
        (:func:`read_color_relief`); or a ColorRamp, returned as it is.
    color_range : (MIN, MAX), optional
        The heights a named ramp spans instead of its own metres (sea level
        kept at 0 where MIN < 0 < MAX), so tiles of a mosaic match; for a ramp
        with percentage stops (``relative``, a file), the range its percentages
        refer to.

    Returns
    -------
    ColorRamp

    Raises
    ------
    IlmshadeError
        A string that is neither a known name nor an existing file, or a bad file.
    TypeError
        Anything else.

    Examples
    --------
    >>> resolve_color("hypsometric").name
    'hypsometric'
    >>> resolve_color("GRAY") == gray_ramp()
    True
    """
    if color_range is not None:
        color_range = check_color_range(color_range)
        ramp = resolve_color(color)
        if ramp.uses_percent:
            values, colors = ramp.resolve(color_range)
            return ColorRamp([(float(v), tuple(int(c) for c in rgba)) for v, rgba in zip(values, colors)],
                             nodata=ramp.nodata, name=ramp.name)
        return _stretched(ramp, color_range)
    if isinstance(color, ColorRamp):
        return color
    if isinstance(color, str):
        key = color.strip().lower()
        if key in ("gray", "grey"):
            return gray_ramp()
        if key == "hypsometric":
            return land_ramp()
        if key == "bathymetric":
            return bathymetric_ramp()
        if key == "relative":
            return hypsometric_ramp()
        if not os.path.exists(color):
            raise IlmshadeError(
                f"color must be one of {', '.join(COLOR_NAMES)} or the path of a GDAL color-relief file; "
                f"no file named {color!r}"
            )
        return read_color_relief(color)
    if isinstance(color, os.PathLike):
        return read_color_relief(color)
    raise TypeError(
        f"color must be 'gray', 'hypsometric', a path to a color-relief file or a ColorRamp; "
        f"got {type(color).__name__}"
    )
