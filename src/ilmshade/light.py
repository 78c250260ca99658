"""The light as one frozen value: :class:`Light`, the direction, exaggeration and mode of Lambert's shading.

Azimuth, altitude, z-factor, gdaldem's light mode, gradient and edge rule
travel together from the command line to the kernels: the commands build one
:class:`Light` from their options, the tiled product, the renderer's uniforms
and the viewer's settings hold one, and the public functions build one from
their keywords. A new light option is added here, once.

Only the standard library and :mod:`ilmshade.validation` are imported here, so
the command line's ``--help`` stays fast.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .validation import check_altitude, check_azimuth, check_shading, check_z_factor

__all__ = ["Light", "DEFAULT_LIGHT"]


@dataclass(frozen=True)
class Light:
    """Where the light comes from, how the heights are exaggerated and how Lambert's law is applied.

    Validated on construction (:mod:`ilmshade.validation`: one message each);
    the numbers are kept as floats.

    Parameters
    ----------
    azimuth : float
        Degrees clockwise from north (up the raster), any finite number; default 315.
    altitude : float
        Degrees above the horizon, in [0, 90] (90 = overhead); default 45.
    z_factor : float
        Vertical exaggeration, positive: heights are multiplied by it first; default 1.
    mode : {"single", "multidirectional", "combined", "igor"}
        gdaldem hillshade's light modes (:func:`ilmshade.lighting.lambert`).
    algorithm : {"horn", "zevenbergen-thorne"}
        The gradient.
    edges : {"compute", "nodata"}
        Edge cells and neighbours of nodata computed (``-compute_edges``) or nodata.

    Examples
    --------
    >>> Light(altitude=30).describe()
    'light azimuth 315°, altitude 30°'
    >>> Light(altitude=91)
    Traceback (most recent call last):
    ...
    ValueError: altitude must be in [0, 90] degrees above the horizon (90 = overhead); got 91
    """

    azimuth: float = 315.0
    altitude: float = 45.0
    z_factor: float = 1.0
    mode: str = "single"
    algorithm: str = "horn"
    edges: str = "compute"

    def __post_init__(self):
        object.__setattr__(self, "azimuth", check_azimuth(self.azimuth))
        object.__setattr__(self, "altitude", check_altitude(self.altitude))
        object.__setattr__(self, "z_factor", check_z_factor(self.z_factor))
        check_shading(self.mode, self.algorithm, self.edges)

    @property
    def shading(self) -> dict[str, str]:
        """``{"mode", "algorithm", "edges"}``: the keywords of :func:`ilmshade.lighting.lambert` beside the angles."""
        return {"mode": self.mode, "algorithm": self.algorithm, "edges": self.edges}

    @property
    def keywords(self) -> dict:
        """Every field as the public functions' keywords (``azimuth=…, z_factor=…, mode=…``)."""
        return dataclasses.asdict(self)

    def replace(self, **changes) -> Light:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @property
    def is_plain(self) -> bool:
        """One light, Horn's gradient, edges computed: the default mode (the angles may be any)."""
        return self.shading == {"mode": "single", "algorithm": "horn", "edges": "compute"}

    def describe(self) -> str:
        """The light for a result line: the mode when it is not the default, and the angles it uses.

        Examples
        --------
        >>> Light(mode="multidirectional", algorithm="zevenbergen-thorne", edges="nodata", altitude=30).describe()
        'multidirectional light (225°, 270°, 315°, 360°), altitude 30°, Zevenbergen–Thorne gradient, edges nodata'
        """
        azimuth, altitude = self.azimuth, self.altitude
        parts = {"single": [f"light azimuth {azimuth:g}°, altitude {altitude:g}°"],
                 "combined": [f"combined light, azimuth {azimuth:g}°, altitude {altitude:g}°"],
                 "multidirectional": [f"multidirectional light (225°, 270°, 315°, 360°), altitude {altitude:g}°"],
                 "igor": [f"igor light, azimuth {azimuth:g}°"]}[self.mode]
        if self.algorithm != "horn":
            parts.append("Zevenbergen–Thorne gradient")
        if self.edges != "compute":
            parts.append("edges nodata")
        return ", ".join(parts)

    def brief(self) -> str:
        """``light 315°/45°``, or :meth:`describe` in full when the mode is not the default.

        Examples
        --------
        >>> Light().brief(), Light(mode="igor").brief()
        ('light 315°/45°', 'igor light, azimuth 315°')
        """
        return f"light {self.azimuth:g}°/{self.altitude:g}°" if self.is_plain else self.describe()


#: The default light: 315° (north-west), 45° up, heights as they are, Horn's gradient, edges computed.
DEFAULT_LIGHT = Light()
