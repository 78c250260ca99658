"""How a heightmap is read, as one frozen value: :class:`ReadOptions` (band, height range, cell size, scale).

The four options every raster command has beside IN (``-b``, ``--height-range``,
``--cellsize``, ``-s``) travel together to :func:`ilmshade.io.read_heightmap`
and :func:`ilmshade.io.open_raster`, which check their values against the file
and name it in their messages; here they are put in shape (tuples of floats)
and their form is checked.

Only the standard library is imported here.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ReadOptions"]


def _pair(name: str, value):
    if value is None:
        return None
    try:
        first, second = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be two numbers; got {value!r}") from None
    return (first, second)


@dataclass(frozen=True)
class ReadOptions:
    """The reading options of a heightmap; None everywhere reads the file as it is.

    Parameters
    ----------
    band : int, optional
        The band holding the heights (1-based).
    height_range : (min, max), optional
        Heights of gray 0 and gray max for image heightmaps.
    cellsize : (dy, dx), optional
        Cell size in height units, overriding the file's.
    scale : float, optional
        gdaldem's ``-s``, the ratio of vertical to horizontal units.

    Examples
    --------
    >>> ReadOptions(cellsize=[30, 30]).keywords
    {'band': None, 'height_range': None, 'cellsize': (30, 30), 'scale': None}
    >>> ReadOptions(band=0)
    Traceback (most recent call last):
    ...
    ValueError: band must be a whole number of at least 1 (1-based); got 0
    """

    band: int | None = None
    height_range: tuple[float, float] | None = None
    cellsize: tuple[float, float] | None = None
    scale: float | None = None

    def __post_init__(self):
        if self.band is not None and (isinstance(self.band, bool) or not isinstance(self.band, int)
                                      or self.band < 1):
            raise ValueError(f"band must be a whole number of at least 1 (1-based); got {self.band!r}")
        object.__setattr__(self, "height_range", _pair("height_range", self.height_range))
        object.__setattr__(self, "cellsize", _pair("cellsize", self.cellsize))

    @property
    def keywords(self) -> dict:
        """The keywords of :func:`ilmshade.io.read_heightmap` and :func:`ilmshade.io.open_raster`."""
        return {"band": self.band, "height_range": self.height_range, "cellsize": self.cellsize,
                "scale": self.scale}
