"""The ILM's rays: its parameters checked and laid out as a plan of samples (SPEC §2, §6).

Which cells every ray samples and what each sample weighs: the grid
directions or angle sectors (D), the levels (L, several scales, sparse far
levels), the weights and the rule of condition (b). :func:`ray_plan` turns
the parameters into a :class:`~ilmshade.kernels.driver.RayPlan`, which the
kernels' driver runs (:mod:`ilmshade.kernels.driver`). The public ILM is
:func:`ilmshade.ilm.intensity_level_map`.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable

import numpy as np

from .kernels import STEPS_4, STEPS_8
from .kernels.driver import RayPlan
from .validation import whole_number

#: Weight presets: name → function of L giving unnormalised w_1..w_L.
WEIGHT_PRESETS: dict[str, Callable[[int], np.ndarray]] = {
    "uniform": lambda L: np.ones(L),
    "linear": lambda L: np.arange(L, 0, -1, dtype=np.float64),
    "inverse": lambda L: 1.0 / np.arange(1, L + 1, dtype=np.float64),
}

#: The paper's grid directions (SPEC §2 order); other D are angle sectors (SPEC §6).
DIRECTION_STEPS = {8: STEPS_8, 4: STEPS_4}

#: Most directions accepted (one every 0.35°: far more than any grid can tell apart).
MAX_DIRECTIONS = 1024

#: Rules for condition (b) of v(i): ``height`` (the paper: a level below an earlier
#: level does not count) and ``angle`` (a level below the horizon seen so far does not count).
RULES = ("height", "angle")

#: How levels are sampled along a ray: every one, or sparse (:func:`level_distances`).
SAMPLINGS = ("auto", "every", "sparse")

#: Sparse sampling takes every level up to this one, then levels that grow by
#: :data:`SPARSE_RATIO` each, so a ray of L levels costs O(log L) samples.
SPARSE_DENSE = 16
SPARSE_RATIO = 1.2

#: Between two sparse levels, this many levels (evenly spread) are read only as
#: "earlier levels" for condition (b), with no weight of their own: without them
#: a far sample is hidden by fewer earlier levels than it would be with every
#: level, and the ILM comes out darker (by 11% of the mean darkening at L = 80,
#: D = 16; with them 2.5%, at a fraction of a weighted sample's cost).
SPARSE_BLOCKERS = 2

#: Offsets closer than this to a whole number of cells are that whole number, so
#: the axes and diagonals land exactly on cells (cos 90° is 6e-17, not 0).
SNAP = 1e-9

#: The ILM's parameters beside the heights, ``ILM_PARAMETERS`` (from :mod:`ilmshade.params`),
#: are the keywords :func:`ray_plan` takes and the fields of :class:`~ilmshade.params.IlmParams`.

#: Farthest a ray may look, in cells (levels × step): checked before any array is
#: built, so an absurd ``-L`` is refused at once (``-L 1000000000`` took 44 s and
#: 15 GB to be refused when the weights were built first).
MAX_REACH = 1_000_000

#: Smallest ``step``: below it every level falls within the test point's own cell.
MIN_STEP = 1e-3

#: Sum-of-weights tolerance (SPEC §2).
WEIGHT_SUM_TOLERANCE = 1e-6

def resolve_weights(weights, levels: int) -> np.ndarray:
    """The level weights w_1..w_L as a float64 array.

    Parameters
    ----------
    weights : str or sequence of float
        A preset name — ``"uniform"`` (w_i = 1/L, the paper's), ``"linear"``
        (w_i ∝ L + 1 − i) or ``"inverse"`` (w_i ∝ 1/i), each normalised to
        sum 1 — or L positive numbers summing to 1, given as a sequence or
        as a comma-separated string ``"0.5,0.3,0.2"``.
    levels : int
        L, the number of levels (≥ 1).

    Returns
    -------
    ndarray of float64, shape (levels,)

    Raises
    ------
    ValueError
        Unknown preset, wrong number of weights, a weight that is not
        positive, or weights that do not sum to 1 (within 1e-6).

    Examples
    --------
    >>> resolve_weights("linear", 3).round(4).tolist()
    [0.5, 0.3333, 0.1667]
    >>> resolve_weights("0.5,0.3,0.2", 3).tolist()
    [0.5, 0.3, 0.2]
    """
    levels = whole_number("levels", levels, 1)
    if isinstance(weights, str):
        key = weights.strip().lower()
        if key in WEIGHT_PRESETS:
            w = WEIGHT_PRESETS[key](levels)
            return w / w.sum()
        if "," not in key:
            try:
                float(key)
            except ValueError:
                raise ValueError(
                    f"unknown weights {weights!r}: use one of {', '.join(WEIGHT_PRESETS)} "
                    "or L comma-separated numbers summing to 1"
                ) from None
        try:
            weights = [float(part) for part in key.split(",")]
        except ValueError:
            raise ValueError(
                f"weights {weights!r} is not a list of numbers: give L comma-separated numbers "
                "summing to 1, e.g. 0.5,0.3,0.2"
            ) from None
    try:
        w = np.asarray(weights, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"weights must be a preset name or a sequence of numbers; got {weights!r}") from None
    if w.ndim != 1:
        raise ValueError(f"weights must be one number per level; got an array of shape {w.shape}")
    if w.size != levels:
        raise ValueError(
            f"weights has {w.size} value(s) but levels is {levels}: give one weight per level"
        )
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ValueError(f"weights must all be positive; got {w.tolist()}")
    if abs(w.sum() - 1.0) > WEIGHT_SUM_TOLERANCE:
        raise ValueError(f"weights must sum to 1 (within 1e-6); they sum to {w.sum():.9g}")
    return w


def direction_steps(directions: int) -> tuple[tuple[int, int], ...]:
    """Grid steps (drow, dcol) of the paper's D = 4 or 8 directions, in SPEC §2 order.

    Examples
    --------
    >>> direction_steps(4)
    ((0, 1), (1, 0), (0, -1), (-1, 0))
    """
    directions = whole_number("directions", directions, 1)
    if directions not in DIRECTION_STEPS:
        raise ValueError(
            f"directions must be 4 or 8 for grid steps; got {directions} (other D are angle sectors: "
            "see direction_vectors)"
        )
    return DIRECTION_STEPS[directions]


def _snap(values: np.ndarray) -> np.ndarray:
    nearest = np.round(values)
    return np.where(np.abs(values - nearest) < SNAP, nearest, values) + 0.0  # no −0


def direction_vectors(directions: int) -> np.ndarray:
    """One step (drow, dcol) along each of D evenly spaced azimuths (SPEC §6), shape (D, 2).

    Direction k points at the angle 2πk/D clockwise from east on the map
    (east, then south-east, south, ...: the order of SPEC §2). A step is one
    cell along the ray's major axis, as a line-drawing algorithm steps: it
    reaches the next row or column, so for D = 4 and 8 the steps are exactly
    the paper's grid steps, and level i lands on the i-th cell along them.

    Examples
    --------
    >>> direction_vectors(8).astype(int).tolist() == [list(s) for s in direction_steps(8)]
    True
    >>> direction_vectors(16)[1].round(4).tolist()  # east-south-east, 22.5° below east
    [0.4142, 1.0]
    """
    directions = whole_number("directions", directions, 1)
    if directions > MAX_DIRECTIONS:
        raise ValueError(f"directions must be at most {MAX_DIRECTIONS}; got {directions}")
    angle = 2.0 * np.pi * np.arange(directions) / directions
    unit = np.stack([np.sin(angle), np.cos(angle)], axis=1)
    return _snap(unit / np.abs(unit).max(axis=1, keepdims=True))


def resolve_levels(levels, name: str = "levels") -> tuple[int, ...]:
    """L as a tuple of scales: one int for the paper's ILM, several for a multi-scale ILM.

    Accepts an int, a sequence of ints or a comma-separated string (``"5,20,80"``);
    ``name`` is the parameter named in error messages.

    Examples
    --------
    >>> resolve_levels(5), resolve_levels("80, 5,20")
    ((5,), (5, 20, 80))
    """
    if isinstance(levels, str):
        if ground_reach(levels) is not None:
            raise ValueError(f"{name} {levels!r} is a reach in ground units: turn it into cells with the "
                             "cell size first (IlmParams.in_cells; the public functions do)")
        try:
            levels = [int(part) for part in levels.split(",")]
        except ValueError:
            raise ValueError(
                f"{name} {levels!r} is not a whole number or a list of them: give L, e.g. 10, "
                "or several scales, e.g. 5,20,80"
            ) from None
    if isinstance(levels, (int, np.integer)) and not isinstance(levels, bool):
        return (whole_number(name, levels, 1),)
    try:
        scales = [whole_number(name, value, 1) for value in levels]
    except TypeError:
        raise TypeError(f"{name} must be an integer or a sequence of integers; got {levels!r}") from None
    if not scales:
        raise ValueError(f"{name} must hold at least one scale, e.g. 5,20,80")
    if len(set(scales)) != len(scales):
        raise ValueError(f"{name} {scales} names a scale twice; give each scale once")
    return tuple(sorted(scales))


#: Ground units a reach may be given in (``-L 30m``, ``-L 2km``), in metres.
REACH_UNITS = {"m": 1.0, "km": 1000.0}

#: ``levels="auto"``: this many cells, held within :data:`AUTO_REACH_GROUND` of ground, so
#: that the ILM looks as far on a 1 m lidar tile (10 cells, 10 m) as it needs to, and no
#: farther than a valley's width on a 90 m DEM (10 cells, 900 m). Chosen with the depth
#: contrast and rank score of docs/compare.md.
AUTO_REACH_CELLS = 10
AUTO_REACH_GROUND = (10.0, 1000.0)

#: ``levels="auto"`` never looks fewer cells out than this (nor more than :data:`AUTO_REACH_MAX_CELLS`),
#: whatever the ground: on a 2.4 km grid 1 km is less than a cell, and one level leaves single-cell marks.
AUTO_REACH_MIN_CELLS = 5
AUTO_REACH_MAX_CELLS = 40

_LOOKS_LIKE_DISTANCE = re.compile(r"[+-]?[0-9.]+(?:e[+-]?[0-9]+)?\s*[a-z]+")
_DISTANCE = re.compile(r"(\d+(?:\.\d*)?|\.\d+)(?:e([+-]?\d+))?\s*([a-z]+)")


def ground_reach(levels):
    """The reach ``levels`` gives in ground units: metres (a tuple), ``"auto"``, or None for cells.

    ``levels`` in cells (``5``, ``"5,20,80"``, ``(5, 20)``) give None. A
    distance has a unit of :data:`REACH_UNITS`: ``"30m"``, ``"2km"``, and
    several scales ``"10m,40m,160m"``.

    Raises
    ------
    ValueError
        A distance that is not positive, or an unknown unit, naming it.

    Examples
    --------
    >>> ground_reach("30m"), ground_reach("10m, 2km"), ground_reach("auto"), ground_reach("5,20")
    ((30.0,), (10.0, 2000.0), 'auto', None)
    >>> ground_reach("5ft")
    Traceback (most recent call last):
    ...
    ValueError: levels '5ft': unknown unit 'ft'; give a distance in m or km (e.g. 30m, 2km), or levels in cells
    """
    if not isinstance(levels, str):
        return None
    text = levels.strip().lower()
    if text == "auto":
        return "auto"
    parts = [part.strip() for part in text.split(",")]
    if not any(_LOOKS_LIKE_DISTANCE.fullmatch(part) for part in parts):
        return None  # levels in cells (or not numbers at all: resolve_levels says so)
    metres = []
    for part in parts:
        match = _DISTANCE.fullmatch(part)
        if match is None:
            raise ValueError(f"levels {levels!r}: {part!r} is not a distance; give a positive distance "
                             "with a unit on every scale (e.g. 30m or 10m,40m,160m), or levels in cells")
        number, exponent, unit = match.groups()
        if unit not in REACH_UNITS:
            raise ValueError(f"levels {levels!r}: unknown unit {unit!r}; give a distance in "
                             f"{' or '.join(REACH_UNITS)} (e.g. 30m, 2km), or levels in cells")
        value = float(number) * 10.0 ** int(exponent or 0) * REACH_UNITS[unit]
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"levels {levels!r}: a reach must be a positive distance; got {part!r}")
        metres.append(value)
    return tuple(metres)


def levels_in_cells(levels, cell: float):
    """``levels`` with a ground reach turned into whole cells of ``cell`` ground units; else unchanged.

    A reach becomes ``round(reach / cell)`` levels (at least 1); ``"auto"``
    becomes :data:`AUTO_REACH_CELLS`, held within :data:`AUTO_REACH_GROUND` and within
    :data:`AUTO_REACH_MIN_CELLS`..:data:`AUTO_REACH_MAX_CELLS` cells.

    Examples
    --------
    >>> levels_in_cells("30m", 1.0), levels_in_cells("2km", 30.0), levels_in_cells("10m,40m", 2.0)
    (30, 67, (5, 20))
    >>> levels_in_cells("auto", 1.0), levels_in_cells("auto", 0.1), levels_in_cells("auto", 250.0)
    (10, 40, 5)
    >>> levels_in_cells("auto", 2400.0)   # a 2.4 km grid: five cells, not the one 1 km would give
    5
    >>> levels_in_cells(7, 30.0)
    7
    """
    reach = ground_reach(levels)
    if reach is None:
        return levels
    if not (math.isfinite(cell) and cell > 0):
        raise ValueError(f"a reach in ground units needs a positive cell size; got {cell!r}")
    if reach == "auto":
        low, high = AUTO_REACH_GROUND
        auto = min(max(AUTO_REACH_CELLS, math.ceil(low / cell)), math.floor(high / cell))
        return max(AUTO_REACH_MIN_CELLS, min(AUTO_REACH_MAX_CELLS, auto))
    cells = sorted({max(1, round(value / cell)) for value in reach})
    return cells[0] if len(cells) == 1 else tuple(cells)


def representative_cell(dy, dx) -> float:
    """One cell size that stands for a raster: the median over rows of (dy + dx) / 2.

    What a reach is "in cells" for a whole raster (``ilmshade info``, the
    result lines); the ILM itself turns a reach into levels row by row
    (:meth:`ilmshade.params.IlmParams.row_bands`).
    """
    dy, dx = np.asarray(dy, dtype=np.float64), np.asarray(dx, dtype=np.float64)
    return float(np.median((dy + dx) / 2.0))


def level_distances(longest: int, sampling: str) -> np.ndarray:
    """The weighted levels a ray samples, in steps: every level 1..L, or sparse ones.

    Sparse sampling takes every level up to :data:`SPARSE_DENSE`, then levels
    that grow by :data:`SPARSE_RATIO` each (rounded to whole steps) up to L,
    so a ray costs O(log L) samples; each sample stands for the levels nearest
    to it (:func:`ray_plan` adds up their weights, and reads
    :func:`blocker_distances` between them for condition (b)).

    Examples
    --------
    >>> level_distances(5, "every").tolist()
    [1, 2, 3, 4, 5]
    >>> level_distances(40, "sparse").tolist()
    [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 19, 23, 28, 34, 40]
    """
    if sampling == "every" or longest <= SPARSE_DENSE:
        return np.arange(1, longest + 1)
    distances = list(range(1, SPARSE_DENSE + 1))
    while distances[-1] < longest:
        distances.append(min(longest, max(distances[-1] + 1, round(distances[-1] * SPARSE_RATIO))))
    return np.array(distances)


def blocker_distances(distances: np.ndarray) -> np.ndarray:
    """Levels read between sparse samples only to hide later ones (condition (b)), no weight.

    :data:`SPARSE_BLOCKERS` levels, evenly spread, in every gap between two
    consecutive ``distances`` (fewer where the gap holds fewer levels).

    Examples
    --------
    >>> blocker_distances(np.array([1, 2, 3, 7, 8, 20])).tolist()
    [4, 6, 12, 16]
    """
    blockers = []
    for near, far in zip(distances[:-1], distances[1:]):
        inside = np.round(np.linspace(near, far, SPARSE_BLOCKERS + 2)[1:-1]).astype(int)
        blockers.extend(sorted(set(int(b) for b in inside if near < b < far)))
    return np.array(blockers, dtype=np.int64)


def _bucket_weights(distances: np.ndarray, level_weights: np.ndarray) -> np.ndarray:
    """Weights of sampled levels: each level 1..L gives its weight to the nearest sample."""
    levels = np.arange(1, level_weights.size + 1)
    above = np.searchsorted(distances, levels)  # distances[above] >= level
    below = np.maximum(above - 1, 0)
    nearer_below = (levels - distances[below]) < (distances[above] - levels)
    nearest = np.where(nearer_below, below, above)
    return np.bincount(nearest, weights=level_weights, minlength=distances.size)


def ray_plan(directions: int = 8, levels=5, weights="uniform", *, rule: str = "height",
             step: float = 1.0, sampling: str = "auto", shape=None) -> RayPlan:
    """Validate the ILM's parameters and lay out its rays (SPEC §2 and §6).

    Plans of hashable parameters (every CLI and preset use) are remembered:
    laying one out costs tens of µs, a tenth of a small raster's ILM. Their
    arrays are read-only, since they are shared.

    Parameters
    ----------
    directions : int
        D ≥ 1 evenly spaced azimuths (:func:`direction_vectors`); 4 and 8 are the paper's.
    levels : int, sequence of int or str
        L, or several scales (e.g. ``(5, 20, 80)``) for a multi-scale ILM: the
        mean of the ILMs of every scale, computed in one pass (a level's v(i)
        does not depend on L, so the scales share their levels; each level
        weighs the mean of its weights in every scale that reaches it).
    weights : str or sequence of float
        As for :func:`resolve_weights`; with several scales, a preset name
        applied to each scale.
    rule : {"height", "angle"}
        Condition (b) of v(i): ``"height"`` (the paper) — a level lower than
        an earlier level of the ray does not count; ``"angle"`` (the horizon
        rule) — a level whose elevation angle is lower than an earlier
        level's, i.e. below the horizon seen so far, does not count.
    step : float
        Levels are ``i·step`` steps out (default 1: every cell); a step is one
        cell along the ray's major axis (:func:`direction_vectors`).
    sampling : {"auto", "every", "sparse"}
        Sample every level, or sparse levels (:func:`level_distances`; far
        levels stand for their neighbours, and :func:`blocker_distances`
        between them take part in condition (b) only). An approximation: on
        rough terrain it darkens a little more than every level does (by
        about 2.5% of the mean darkening at L = 80). ``"auto"``: every level
        for one L, sparse for several scales.
    shape : (rows, cols), optional
        The grid the plan is for: samples farther out than the grid's longer
        side (a sample ``t`` steps out is ``t`` cells along its ray's major
        axis) fall outside the grid from every cell, so they contribute
        nothing and block nothing (SPEC §2) and are left out. Every other
        sample keeps its weight, so the ILM is the same bit for bit, while
        the reach (the kernels' padding, the tiles' halo) never exceeds the
        grid: ``-L 5000`` on 50 × 60 cells pads by 59 cells, not 5000.

    Raises
    ------
    ValueError, TypeError
        Any parameter out of range, naming it and what it accepts.

    Examples
    --------
    >>> plan = ray_plan(8, 3)
    >>> plan.row_off[1].tolist(), plan.col_off[1].tolist()  # south-east: (1, 1), (2, 2), (3, 3)
    ([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    >>> multi = ray_plan(16, (5, 20, 80))  # 25 weighted levels, 18 read for condition (b) only
    >>> int((multi.weights > 0).sum()), multi.samples, multi.reach
    (25, 43, 80)
    >>> ray_plan(8, 5000, shape=(50, 60)).reach  # nothing beyond the grid's 60 columns
    59
    """
    key = (directions, levels, weights, rule, step, sampling, _farthest_in_grid(levels, step, shape))
    try:
        hash(key)
    except TypeError:  # a list or array of weights or levels: lay it out afresh
        return _lay_out(*key)
    # The cache tells 8 from 8.0 (typed); the levels' own types take part too, so a
    # value the checks reject is never answered with the plan of an equal one.
    kinds = tuple(map(type, levels)) if isinstance(levels, tuple) else ()
    return _remembered_plan(kinds, *key)


def _farthest_in_grid(levels, step, shape) -> int | None:
    """Steps along a major axis that stay inside a grid of ``shape``, where that cuts the rays short.

    ``None`` without a shape, where the rays end inside the grid anyway, or
    where the parameters are bad (then :func:`_lay_out` reports them).
    """
    if shape is None:
        return None
    try:
        # One whole number of levels (the usual case) without resolve_levels' parsing.
        top = levels if type(levels) is int and levels >= 1 else resolve_levels(levels)[-1]
        longest = top * float(step)
        rows, cols = (int(n) for n in shape)
    except (TypeError, ValueError, OverflowError):
        return None
    farthest = max(rows, cols) - 1
    return farthest if 0 <= farthest < longest else None


def check_parameters(directions: int = 8, levels=5, weights="uniform", *, rule: str = "height",
                     step: float = 1.0, sampling: str = "auto") -> None:
    """Validate the ILM's parameters as :func:`ray_plan` does, without laying out its rays.

    As cheap for ``levels=1000000`` as for 5: what the command line runs
    before reading its input.

    Raises
    ------
    ValueError, TypeError
        As :func:`ray_plan`.
    """
    ray_plan(directions, levels, weights, rule=rule, step=step, sampling=sampling, shape=(1, 1))


def _lay_out(directions, levels, weights, rule, step, sampling, farthest=None) -> RayPlan:
    """:func:`ray_plan`, not remembered; ``farthest``: drop samples beyond it (steps, major axis)."""
    vectors = direction_vectors(directions)
    scales = resolve_levels(levels)
    if rule not in RULES:
        raise ValueError(f"rule must be one of {', '.join(RULES)}; got {rule!r}")
    if sampling not in SAMPLINGS:
        raise ValueError(f"sampling must be one of {', '.join(SAMPLINGS)}; got {sampling!r}")
    try:
        step = float(step)
    except (TypeError, ValueError):
        raise TypeError(f"step must be a number of cells; got {step!r}") from None
    if not (np.isfinite(step) and step > 0):
        raise ValueError(f"step must be a positive number of cells; got {step}")
    if step < MIN_STEP:
        raise ValueError(f"step must be at least {MIN_STEP:g} cells (a smaller step samples the "
                         f"test point's own cell); got {step:g}")
    longest = scales[-1]
    # Before any array of L weights is built: the one check that costs nothing for any L.
    if longest > MAX_REACH / step:  # compared, not multiplied: L may be any whole number
        reach = f"{longest * step:g}" if longest < 1e300 else "more than 1e300"
        raise ValueError(f"levels × step reach {reach} cells; at most {MAX_REACH:,} cells are "
                         "looked along (and never more than the raster's own size)")
    if len(scales) == 1:
        level_weights = resolve_weights(weights, longest)
    else:
        if not (isinstance(weights, str) and weights.strip().lower() in WEIGHT_PRESETS):
            raise ValueError(
                f"with several scales ({', '.join(map(str, scales))}) weights must be a preset "
                f"({', '.join(WEIGHT_PRESETS)}), applied to each scale; got {weights!r}"
            )
        level_weights = np.zeros(longest)
        for scale in scales:
            level_weights[:scale] += resolve_weights(weights, scale) / len(scales)
    if sampling == "auto":
        sampling = "every" if len(scales) == 1 else "sparse"
    distances = level_distances(longest, sampling)
    weights = _bucket_weights(distances, level_weights)
    if sampling == "sparse":
        blockers = blocker_distances(distances)
        order = np.argsort(np.concatenate([distances, blockers]), kind="stable")
        distances = np.concatenate([distances, blockers])[order]
        weights = np.concatenate([weights, np.zeros(blockers.size)])[order]
    if farthest is not None:
        # After the weights are bucketed: the samples kept weigh exactly what they weigh uncut.
        # A sample's major-axis offset is its snapped distance (the axis's unit step is ±1).
        inside = _snap(distances * step) <= farthest
        distances, weights = distances[inside], weights[inside]
    along = distances[None, :, None] * step * vectors[:, None, :]  # (D, K, 2)
    along = _snap(along)
    return RayPlan(row_off=np.ascontiguousarray(along[..., 0]),
                   col_off=np.ascontiguousarray(along[..., 1]), weights=weights, rule=rule)


@functools.lru_cache(maxsize=64, typed=True)
def _remembered_plan(kinds, *key) -> RayPlan:
    plan = _lay_out(*key)
    for array in (plan.row_off, plan.col_off, plan.weights):
        array.flags.writeable = False
    return plan
