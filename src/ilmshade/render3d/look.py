"""The finished look of a 3-D still or animation: exaggeration, a solid base, colours, background.

Plain numpy (and matplotlib's colour names); nothing here needs OpenGL.

- :func:`default_exaggeration`: the vertical exaggeration ``render`` and ``orbit`` use when
  ``-z`` is not given, from the relief against the terrain's extent;
- :func:`terrain_base`: the block diagram's sides and floor (:func:`.base.outline_base`) under a
  heightmap, as the renderer's mesh lies;
- :func:`parse_color` and :func:`parse_background`: the options' colours.
"""

from __future__ import annotations

import math

import numpy as np

from .base import BaseGeometry, default_floor, grid_outline, outline_base

__all__ = ["RELIEF_SHARE", "EXAGGERATIONS", "terrain_extent", "default_exaggeration", "terrain_base", "parse_color",
           "parse_background", "SOIL", "SKY"]

#: The share of the terrain's longest side its relief should span on screen: 70 m of relief over
#: 1 km of lidar reads as flat at z = 1 (7 %); 15 % reads as relief without caricature.
RELIEF_SHARE = 0.15

#: The exaggerations :func:`default_exaggeration` picks from (never below 1: it never flattens).
EXAGGERATIONS = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)

#: The base's colour by default: soil, lit like the terrain.
SOIL = (0.58, 0.47, 0.36)

#: The default background: a sky from a deeper blue at the top to a pale horizon at the bottom.
SKY = ((0.60, 0.70, 0.82), (0.93, 0.95, 0.97))


def terrain_extent(hm) -> tuple[float, float, float]:
    """(relief, east-west width, north-south depth) in ground units, before exaggeration.

    The box around the mesh's cells (:mod:`.mesh`): the widest row's width, the
    rows' spacing summed; a terrain without data has no relief.

    Examples
    --------
    >>> from ilmshade.terrain import Heightmap
    >>> terrain_extent(Heightmap.from_array(np.array([[0.0, 1.0], [np.nan, 4.0]]), cellsize=10.0))
    (4.0, 10.0, 10.0)
    """
    from ..terrain import as_grid

    z, dy, dx = as_grid(hm, None, 1.0)
    rows, cols = z.shape
    with np.errstate(invalid="ignore"):
        low, high = np.fmin.reduce(z, axis=None), np.fmax.reduce(z, axis=None)
    relief = float(high - low) if np.isfinite(high - low) else 0.0
    width = (cols - 1) * float(np.max(dx))
    depth = float(np.sum((dy[:-1] + dy[1:]) / 2.0))
    return relief, width, depth


def default_exaggeration(hm) -> tuple[float, str]:
    """The vertical exaggeration for a terrain, and why: ``(z, "relief 70 m over 1,000 m")``.

    ``RELIEF_SHARE`` × the longest side over the relief, rounded to the nearest
    of :data:`EXAGGERATIONS` (in ratio): at least 1, at most 10.

    Examples
    --------
    >>> from ilmshade.terrain import Heightmap
    >>> lowland = Heightmap.from_array(np.outer(np.linspace(0, 70, 101), np.ones(101)), cellsize=10.0)
    >>> default_exaggeration(lowland)
    (2.0, 'relief 70 m over 1,000 m')
    >>> default_exaggeration(Heightmap.from_array(np.zeros((5, 5)), cellsize=1.0))[0]
    1.0
    """
    relief, width, depth = terrain_extent(hm)
    longest = max(width, depth)
    why = f"relief {relief:,.4g} m over {longest:,.0f} m"
    if relief <= 0 or longest <= 0:
        return 1.0, why
    wanted = RELIEF_SHARE * longest / relief
    if wanted <= EXAGGERATIONS[0]:
        return EXAGGERATIONS[0], why
    chosen = min(EXAGGERATIONS, key=lambda z: abs(math.log(z / wanted)))
    return chosen, why


def terrain_base(hm, z_factor: float = 1.0, *, cellsize=None, depth: float | None = None) -> BaseGeometry:
    """The solid base under a heightmap drawn as the renderer's mesh: walls under its outer ring, a floor.

    ``depth``: how far below the lowest point the floor lies, ground units
    after exaggeration; default :func:`.base.default_floor`'s (a tenth of the
    relief, at least 1/50 of the width). Nodata points on the ring take the
    heights of their neighbours along it.

    Examples
    --------
    >>> base = terrain_base(np.add.outer(np.arange(4.0), np.arange(5.0)))
    >>> base.triangle_count, round(base.floor, 2)  # 14 walls of two triangles, a floor of 4
    (32, -0.7)
    """
    from ..terrain import as_grid
    from .mesh import grid_positions

    heights, dy, dx = as_grid(hm, cellsize, z_factor)
    rows, cols = heights.shape
    ring = grid_outline((rows, cols))
    z = np.array(heights, dtype=np.float64)
    if len(ring):
        line = z.reshape(-1)[ring]
        missing = np.isnan(line)
        if missing.all():
            line = np.zeros_like(line)
        elif missing.any():  # along the ring, which closes on itself
            at = np.arange(len(line))
            line = np.interp(at, at[~missing], line[~missing], period=len(line))
        z.reshape(-1)[ring] = line
    positions = grid_positions(z, dy, dx)
    finite = z[np.isfinite(z)]
    low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)
    width = max(float(np.ptp(positions[:, 0])), float(np.ptp(positions[:, 1])))
    floor = default_floor(low, high, width) if depth is None else low - float(depth)
    return outline_base(positions, (rows, cols), floor=floor)


def parse_color(text: str) -> tuple[float, float, float]:
    """An RGB colour 0..1 from a name (``soil``, ``white``, matplotlib's names) or ``#rrggbb``.

    Examples
    --------
    >>> parse_color("white"), parse_color("#ff8000")
    ((1.0, 1.0, 1.0), (1.0, 0.5019607843137255, 0.0))
    >>> parse_color("soil") == SOIL
    True
    """
    if text.strip().lower() == "soil":
        return SOIL
    from matplotlib.colors import to_rgb

    try:
        r, g, b = to_rgb(text.strip())
    except ValueError:
        raise ValueError(f"{text!r} is not a colour: give a name (soil, white, gray, tan, ...) or #rrggbb") from None
    return float(r), float(g), float(b)


def parse_background(text: str) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The background's top and bottom colours: ``sky`` (the default), ``COLOR``, or ``TOP,BOTTOM``.

    Examples
    --------
    >>> parse_background("white")
    ((1.0, 1.0, 1.0), (1.0, 1.0, 1.0))
    >>> parse_background("sky") == SKY
    True
    >>> parse_background("#000000,white")[1]
    (1.0, 1.0, 1.0)
    """
    if text.strip().lower() == "sky":
        return SKY
    parts = text.split(",")
    if len(parts) == 1:
        color = parse_color(parts[0])
        return color, color
    if len(parts) == 2:
        return parse_color(parts[0]), parse_color(parts[1])
    raise ValueError(f"background {text!r}: give sky, one colour, or TOP,BOTTOM (two colours)")
