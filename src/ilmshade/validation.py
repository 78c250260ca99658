"""Checks of the numbers users give, one message each, used by every layer above.

Each returns the value as a float and raises :class:`TypeError` (not a number)
or :class:`ValueError` (out of range) naming the parameter and what it accepts.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["real_number", "whole_number", "check_azimuth", "check_altitude", "check_strength",
           "check_z_factor", "check_mode", "check_algorithm", "check_edges", "check_shading", "SHADING_MODES",
           "GRADIENT_ALGORITHMS", "EDGE_RULES"]

#: Light modes of Lambert (gdaldem hillshade: default, -multidirectional, -combined, -igor).
SHADING_MODES = ("single", "multidirectional", "combined", "igor")
#: Gradient algorithms (gdaldem's -alg Horn, -alg ZevenbergenThorne).
GRADIENT_ALGORITHMS = ("horn", "zevenbergen-thorne")
#: Edge rules: gdaldem -compute_edges ("compute"), or its default, the edge ring and the
#: neighbours of nodata written as nodata ("nodata").
EDGE_RULES = ("compute", "nodata")


def real_number(name: str, value: object) -> float:
    """``value`` as a finite float, or an error naming ``name``.

    Examples
    --------
    >>> real_number("azimuth", 315)
    315.0
    >>> real_number("azimuth", float("nan"))
    Traceback (most recent call last):
    ...
    ValueError: azimuth must be a finite number; got nan
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number; got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number; got {value!r}")
    return value


def whole_number(name: str, value: object, minimum: int) -> int:
    """``value`` as an int of at least ``minimum``, or an error naming ``name``.

    Examples
    --------
    >>> whole_number("levels", 5, 1)
    5
    >>> whole_number("levels", 0, 1)
    Traceback (most recent call last):
    ...
    ValueError: levels must be at least 1; got 0
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer; got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be at least {minimum}; got {value}")
    return int(value)


def check_azimuth(azimuth: object) -> float:
    """A light azimuth: any finite number of degrees, clockwise from north."""
    return real_number("azimuth", azimuth)


def check_altitude(altitude: object) -> float:
    """A light altitude: 0..90 degrees above the horizon (90 = overhead)."""
    altitude = real_number("altitude", altitude)
    if not 0.0 <= altitude <= 90.0:
        raise ValueError(
            f"altitude must be in [0, 90] degrees above the horizon (90 = overhead); got {altitude:g}"
        )
    return altitude


def check_strength(strength: object) -> float:
    """The ILM's strength in ``Lambert × max(0, 1 − s·d)``: any number ≥ 0 (1 is the paper's)."""
    strength = real_number("strength", strength)
    if strength < 0.0:
        raise ValueError(
            f"strength must be at least 0 (0 = Lambert only, 1 = Lambert × ILM, more darkens more); "
            f"got {strength:g}"
        )
    return strength


def check_z_factor(z_factor: object) -> float:
    """A vertical exaggeration: a positive finite number (1 = heights as they are).

    Examples
    --------
    >>> check_z_factor(0)
    Traceback (most recent call last):
    ...
    ValueError: z_factor must be a positive number; got 0
    """
    if not (isinstance(z_factor, (int, float, np.integer, np.floating)) and math.isfinite(z_factor)
            and z_factor > 0):
        raise ValueError(f"z_factor must be a positive number; got {z_factor!r}")
    return float(z_factor)


def _one_of(name: str, value, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}; got {value!r}")
    return value


def check_mode(mode) -> str:
    """A light mode of Lambert: one of :data:`SHADING_MODES`.

    Examples
    --------
    >>> check_mode("igor")
    'igor'
    >>> check_mode("Igor")
    Traceback (most recent call last):
    ...
    ValueError: mode must be one of 'single', 'multidirectional', 'combined', 'igor'; got 'Igor'
    """
    return _one_of("mode", mode, SHADING_MODES)


def check_algorithm(algorithm) -> str:
    """A gradient algorithm: one of :data:`GRADIENT_ALGORITHMS`.

    Examples
    --------
    >>> check_algorithm("zevenbergen-thorne")
    'zevenbergen-thorne'
    >>> check_algorithm("ZevenbergenThorne")
    Traceback (most recent call last):
    ...
    ValueError: algorithm must be one of 'horn', 'zevenbergen-thorne'; got 'ZevenbergenThorne'
    """
    return _one_of("algorithm", algorithm, GRADIENT_ALGORITHMS)


def check_edges(edges) -> str:
    """An edge rule: one of :data:`EDGE_RULES`.

    Examples
    --------
    >>> check_edges("nodata")
    'nodata'
    """
    return _one_of("edges", edges, EDGE_RULES)


def check_shading(mode, algorithm, edges) -> dict[str, str]:
    """The light mode, gradient algorithm and edge rule of Lambert, checked, as keywords.

    Examples
    --------
    >>> check_shading("combined", "horn", "compute")
    {'mode': 'combined', 'algorithm': 'horn', 'edges': 'compute'}
    """
    return {"mode": check_mode(mode), "algorithm": check_algorithm(algorithm), "edges": check_edges(edges)}
