"""What a format reader hands back (:class:`RasterContent`), shared by the format modules.

Its own module, below :mod:`ilmshade.io` and the format modules alike, so that
they import it without importing the package that imports them.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["RasterContent", "warn_luminance"]


@dataclass
class RasterContent:
    """What a format reader hands back: gray levels or heights plus georeference.

    ``z`` is float32/float64 with nodata already NaN, north-up; ``transform``
    is the north-up one and ``flipped`` how the file's grid is stored (see
    :class:`ilmshade.terrain.Heightmap`); ``gray_max`` is 255 or 65535 where
    the values are 8- or 16-bit gray levels a height range can map;
    ``default_range`` is a height range the file itself records. Readers
    take ``convert_units`` (heights into the horizontal unit, where the file
    says both).
    """

    z: np.ndarray
    nodata: float | None
    transform: Any
    crs: Any
    meta: dict
    gray_max: int | None = None
    default_range: tuple[float, float] | None = None
    flipped: tuple[bool, bool] = (False, False)


def warn_luminance(name: str) -> None:
    """Warn that an RGB image's luminance is used as height (from a format reader)."""
    warnings.warn(
        f"{name} is an RGB image; using its luminance 0.299 R + 0.587 G + 0.114 B as the height "
        "(save heights as one gray band, or pick a band with --band N)",
        UserWarning,
        stacklevel=4,
    )
