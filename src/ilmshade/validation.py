"""Checks of the numbers users give, one message each, used by every layer above.

Each returns the value as a float and raises :class:`TypeError` (not a number)
or :class:`ValueError` (out of range) naming the parameter and what it accepts.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["real_number", "whole_number", "check_azimuth", "check_altitude", "check_strength",
           "check_z_factor"]


def real_number(name: str, value) -> float:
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


def whole_number(name: str, value, minimum: int) -> int:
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


def check_azimuth(azimuth) -> float:
    """A light azimuth: any finite number of degrees, clockwise from north."""
    return real_number("azimuth", azimuth)


def check_altitude(altitude) -> float:
    """A light altitude: 0..90 degrees above the horizon (90 = overhead)."""
    altitude = real_number("altitude", altitude)
    if not 0.0 <= altitude <= 90.0:
        raise ValueError(
            f"altitude must be in [0, 90] degrees above the horizon (90 = overhead); got {altitude:g}"
        )
    return altitude


def check_strength(strength) -> float:
    """The ILM's strength in ``Lambert × (1 − s·(1 − ILM))``: 0..1."""
    strength = real_number("strength", strength)
    if not 0.0 <= strength <= 1.0:
        raise ValueError(
            f"strength must be in [0, 1] (0 = Lambert only, 1 = Lambert × ILM); got {strength:g}"
        )
    return strength


def check_z_factor(z_factor) -> float:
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
