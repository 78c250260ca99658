"""The ILM's parameters as one frozen value (SPEC §2 and §6): :class:`IlmParams`.

The six parameters beside the heights — directions, levels, weights, rule,
step, sampling — travel together from the command line to the kernels: the
CLI builds one :class:`IlmParams` from its options, the public functions take
one (``params=``, their keywords staying as a convenience), the tiled product
and the viewer hold one, and it lays out the rays (:meth:`IlmParams.plan`). A
new parameter is added here, once.

Only the standard library is imported here, so the command line's ``--help``
stays fast; validation imports :mod:`ilmshade.rays` when it runs.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any

__all__ = ["IlmParams", "ILM_PARAMETERS", "resolve_params"]


def _hashable(value: Any) -> Any:
    """Lists and arrays of levels or weights as tuples of Python numbers; other values unchanged."""
    if isinstance(value, (str, bytes, int, float)) or value is None:
        return value
    try:
        items = list(value)
    except TypeError:
        return value
    return tuple(item.item() if hasattr(item, "item") else item for item in items)


@dataclass(frozen=True)
class IlmParams:
    """The Intensity Level Map's parameters beside the heights, validated, hashable.

    Parameters
    ----------
    directions : int
        D, the directions looked along (default 8; see
        :func:`ilmshade.ilm.intensity_level_map`).
    levels : int, tuple of int or str
        L, the steps looked out (default 5), or several scales (``(5, 20, 80)``
        or ``"5,20,80"``); or a reach in ground units, ``"30m"``, ``"2km"``,
        ``"10m,40m,160m"``, or ``"auto"`` (ten cells, held within 10 m and
        1 km of ground), turned into cells row by row from each row's cell
        size by :meth:`row_bands` (:func:`ilmshade.rays.levels_in_cells`).
    weights : str or tuple of float
        ``"uniform"`` (default), ``"linear"``, ``"inverse"`` or L weights.
    rule : {"height", "angle"}
        Which levels count (default the paper's height rule).
    step : float
        Cells between levels along a ray (default 1).
    sampling : {"auto", "every", "sparse"}
        Every level, or sparse far levels (default auto).

    Examples
    --------
    >>> p = IlmParams(levels=10)
    >>> p.describe(), p == IlmParams(8, "10"), p.replace(rule="angle").describe()
    ('D=8, L=10', True, 'D=8, L=10, rule angle')
    >>> IlmParams(levels=0).validate()
    Traceback (most recent call last):
    ...
    ValueError: levels must be at least 1; got 0
    """

    directions: int = 8
    levels: Any = 5
    weights: Any = "uniform"
    rule: str = "height"
    step: float = 1.0
    sampling: str = "auto"

    def __post_init__(self):
        levels = _hashable(self.levels)
        if isinstance(levels, str) and levels.strip().isdigit():
            levels = int(levels)
        object.__setattr__(self, "levels", levels)
        object.__setattr__(self, "weights", _hashable(self.weights))

    def keywords(self) -> dict:
        """The parameters as keywords of :func:`ilmshade.ilm.ray_plan` (and the public functions)."""
        return {name: getattr(self, name) for name in ILM_PARAMETERS}

    def replace(self, **changes) -> IlmParams:
        """A copy with some parameters changed."""
        return dataclasses.replace(self, **changes)

    @property
    def ground(self) -> bool:
        """Whether ``levels`` is a reach in ground units (or ``"auto"``), to be turned into cells."""
        from .rays import ground_reach

        return ground_reach(self.levels) is not None

    def in_cells(self, dy, dx) -> IlmParams:
        """These parameters with a ground reach turned into levels for cells of ``dy`` × ``dx``.

        ``dy``, ``dx``: the raster's cell sizes (numbers, or one per row). One
        cell size stands for the raster (:func:`ilmshade.rays.representative_cell`,
        its middle rows'): what ``ilmshade info`` reports; the ILM itself takes
        each row's (:meth:`row_bands`). Unchanged where ``levels`` are cells already.

        Examples
        --------
        >>> IlmParams(levels="30m").in_cells(2.0, 2.0).levels, IlmParams(levels=7).in_cells(2.0, 2.0).levels
        (15, 7)
        """
        if not self.ground:
            return self
        import numpy as np

        from .rays import levels_in_cells, representative_cell

        cell = representative_cell(np.atleast_1d(dy), np.atleast_1d(dx))
        return self.replace(levels=levels_in_cells(self.levels, cell))

    def row_bands(self, dy, dx) -> list[tuple[int, int, IlmParams]]:
        """``(first row, row after the last, parameters in cells)`` of each band of rows sharing levels.

        A ground reach becomes levels row by row, from each row's own cell size
        (``(dy + dx) / 2``): on a geographic raster, whose dx shrinks towards
        the pole, the same ground reach is more cells far north. Consecutive
        rows with the same levels form one band; a projected raster (or levels
        in cells) is one band.

        Examples
        --------
        >>> import numpy as np
        >>> dx = np.array([30.0, 30.0, 20.0, 20.0, 20.0])
        >>> [(a, b, p.levels) for a, b, p in IlmParams(levels="300m").row_bands(np.full(5, 30.0), dx)]
        [(0, 2, 10), (2, 5, 12)]
        """
        import numpy as np

        from .rays import levels_in_cells

        dy, dx = np.atleast_1d(np.asarray(dy, dtype=np.float64)), np.atleast_1d(np.asarray(dx, dtype=np.float64))
        rows = max(dy.size, dx.size)
        if not self.ground:
            return [(0, rows, self)]
        cells = np.broadcast_to((dy + dx) / 2.0, (rows,))
        levels_of: dict[float, Any] = {}
        bands: list[tuple[int, int, IlmParams]] = []
        for row, cell in enumerate(cells.tolist()):
            if cell not in levels_of:
                levels_of[cell] = levels_in_cells(self.levels, cell)
            levels = levels_of[cell]
            if bands and bands[-1][2].levels == levels:
                bands[-1] = (bands[-1][0], row + 1, bands[-1][2])
            else:
                bands.append((row, row + 1, self.replace(levels=levels)))
        return bands

    def widest(self, dy, dx) -> IlmParams:
        """The parameters of the band of rows that looks farthest (:meth:`row_bands`): the tiles' halo."""
        from .rays import resolve_levels

        bands = self.row_bands(dy, dx)
        return max((p for _, _, p in bands), key=lambda p: resolve_levels(p.levels)[-1])

    def validate(self) -> IlmParams:
        """Check every parameter without laying out the rays (cheap for any L); returns self.

        Raises
        ------
        ValueError, TypeError
            Naming the parameter and the accepted values (:func:`ilmshade.ilm.check_parameters`).
        """
        if self.ground:
            from .rays import ground_reach

            ground_reach(self.levels)  # the reach's own checks; the rest with one level
            self.replace(levels=1).plan(shape=(1, 1))
            return self
        self.plan(shape=(1, 1))  # a plan cut to one cell: every check, no rays laid out
        return self

    def plan(self, shape=None):
        """The rays (:func:`ilmshade.ilm.ray_plan`), cut to a grid of ``shape`` if given."""
        key = None if shape is None else tuple(shape)
        try:
            return _plan_of(self, key)
        except TypeError:  # weights or levels that do not hash: laid out afresh
            from .rays import ray_plan

            return ray_plan(**self.keywords(), shape=key)

    def describe(self) -> str:
        """``D=8, L=5`` and whatever else differs from the paper's settings, for result lines."""
        levels = self.levels
        if not isinstance(levels, (int, str)):
            levels = ",".join(map(str, levels))
        text = f"D={self.directions}, L={str(levels).replace(' ', '')}"
        for name, paper in (("rule", "height"), ("step", 1.0), ("sampling", "auto")):
            value = getattr(self, name)
            if value != paper:
                text += f", {name} {value:g}" if name == "step" else f", {name} {value}"
        return text


#: The parameters' names, in order: the fields of :class:`IlmParams`.
ILM_PARAMETERS = tuple(f.name for f in dataclasses.fields(IlmParams))

_DEFAULTS = IlmParams()


@functools.lru_cache(maxsize=128, typed=True)
def _plan_of(params: IlmParams, shape):
    """:meth:`IlmParams.plan`, remembered per value and shape (a call costs a dict look-up)."""
    from .rays import ray_plan

    return ray_plan(**params.keywords(), shape=shape)


@functools.lru_cache(maxsize=128, typed=True)
def _params_of(directions, levels, weights, rule, step, sampling) -> IlmParams:
    return IlmParams(directions, levels, weights, rule, step, sampling)


def resolve_params(params: IlmParams | None, **keywords) -> IlmParams:
    """The one value a public function computes with: ``params``, or one made of ``keywords``.

    The keywords are the convenience spelling (``levels=10``); with ``params``
    given, any keyword that differs from its default is refused, so no
    parameter is silently dropped.

    Examples
    --------
    >>> resolve_params(None, directions=4, levels=3).describe()
    'D=4, L=3'
    >>> resolve_params(IlmParams(levels=3), directions=8).describe()
    'D=8, L=3'
    >>> resolve_params(IlmParams(levels=3), levels=7)
    Traceback (most recent call last):
    ...
    TypeError: give the ILM's parameters either as params= or as keywords, not both (levels=7)
    """
    if params is None:
        values = tuple(keywords.get(name, getattr(_DEFAULTS, name)) for name in ILM_PARAMETERS)
        try:
            return _params_of(*values)  # the same keywords, the same value, no new object
        except TypeError:  # a list or array of levels or weights
            return IlmParams(*values)
    if not isinstance(params, IlmParams):
        raise TypeError(f"params must be an IlmParams; got {type(params).__name__}")
    given = {name: value for name, value in keywords.items()
             if _hashable(value) != getattr(_DEFAULTS, name)}
    if given:
        listed = ", ".join(f"{name}={value!r}" for name, value in given.items())
        raise TypeError(f"give the ILM's parameters either as params= or as keywords, not both ({listed})")
    return params
