"""The Intensity Level Map: parameters, validation and dispatch (SPEC §2).

The ILM looks from every cell along D directions out to L steps and measures
how much higher terrain encloses it: ``ILM = 1 − (1/D) Σ_d Σ_i v(i)·w_i·sin θ_i``.
It depends only on the heights, so it is computed once and stored with the
terrain.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .kernels import STEPS_4, STEPS_8
from .terrain import as_grid

#: Weight presets: name → function of L giving unnormalised w_1..w_L.
WEIGHT_PRESETS: dict[str, Callable[[int], np.ndarray]] = {
    "uniform": lambda L: np.ones(L),
    "linear": lambda L: np.arange(L, 0, -1, dtype=np.float64),
    "inverse": lambda L: 1.0 / np.arange(1, L + 1, dtype=np.float64),
}

#: The directions the grid-exact ILM supports, and their grid steps.
DIRECTION_STEPS = {8: STEPS_8, 4: STEPS_4}

#: Backends of :func:`intensity_level_map`.
BACKENDS = ("numba", "numpy")

#: Sum-of-weights tolerance (SPEC §2).
WEIGHT_SUM_TOLERANCE = 1e-6

#: With ``skip="auto"``, cells that nothing can occlude are skipped when at
#: least this share of the cells qualifies. Measured (docs/benchmarks.md, 1000×1000,
#: D = 8, L = 10): skipping 42% of the cells costs 4% more than not skipping,
#: 63% saves 6%, 85% saves 42% — computing the bound and breaking rows into
#: runs eat most of the gain below about 60%.
SKIP_MIN_FRACTION = 0.6

#: Cells sampled to estimate that share before computing the full bound.
SKIP_SAMPLES = 256

#: Rows per kernel call when progress is reported.
PROGRESS_BLOCK_ROWS = 256


def _check_int(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer; got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be at least {minimum}; got {value}")
    return int(value)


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
    levels = _check_int("levels", levels, 1)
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
    """Grid steps (drow, dcol) of the D directions, in SPEC §2 order.

    Examples
    --------
    >>> direction_steps(4)
    ((0, 1), (1, 0), (0, -1), (-1, 0))
    """
    directions = _check_int("directions", directions, 1)
    if directions not in DIRECTION_STEPS:
        raise ValueError(
            f"directions must be 4 or 8 (the grid directions of the paper); got {directions}"
        )
    return DIRECTION_STEPS[directions]


def intensity_level_map(z, directions: int = 8, levels: int = 5, weights="uniform",
                        cellsize=None, z_factor: float = 1.0, *, backend: str = "numba",
                        skip="auto",
                        progress: Callable[[int, int], None] | None = None) -> np.ndarray:
    """The Intensity Level Map of a heightmap (SPEC §2, equations 2–5).

    Parameters
    ----------
    z : ndarray or Heightmap
        Heights, 2-D; NaN is nodata.
    directions : int
        D, 8 (E, SE, S, SW, W, NW, N, NE; the default) or 4 (E, S, W, N).
    levels : int
        L ≥ 1, how many steps each direction looks out (default 5).
    weights : str or sequence of float
        ``"uniform"`` (default, the paper's), ``"linear"``, ``"inverse"``, or
        L positive numbers summing to 1 (see :func:`resolve_weights`).
    cellsize : float, (dy, dx) or per-row arrays, optional
        Cell size in height units; default the Heightmap's, or 1.
    z_factor : float
        Vertical exaggeration applied to the heights first (default 1).
    backend : {"numba", "numpy"}
        The parallel numba kernel (default) or the plain numpy reference.
    skip : {"auto", True, False}
        Skip cells that nothing within reach can occlude — a cell not lower
        than any cell in the square of radius L around it has ILM = 1 (the
        paper's "reduce the test points"). ``"auto"`` skips when at least 60%
        of the cells qualify (below that it does not pay). The result is the same either way (numba backend).
    progress : callable(done_rows, total_rows), optional
        Called as blocks of rows finish (numba backend).

    Returns
    -------
    ndarray of float32
        ILM in [0, 1], 1 where nothing within reach is higher; NaN where z is NaN.

    Examples
    --------
    A cell one metre below its eight neighbours, one level (L = 1), 1 m cells:
    the four axis neighbours rise at sin θ = 1/√2, the diagonals at 1/√3.

    >>> import numpy as np
    >>> z = np.ones((3, 3)); z[1, 1] = 0
    >>> ilm = intensity_level_map(z, directions=8, levels=1)
    >>> round(float(ilm[1, 1]), 5), round(1 - (4 / 2 ** 0.5 + 4 / 3 ** 0.5) / 8, 5)
    (0.35777, 0.35777)
    >>> float(ilm[0, 0])  # a corner sees nothing higher
    1.0

    A dask array or xarray DataArray gives a lazy result of the same values,
    computed tile by tile with a halo of L cells (:mod:`ilmshade.tiled`);
    ``progress`` does not apply there (use dask's progress bars).
    """
    from .tiled import is_lazy

    if is_lazy(z):
        from . import tiled

        return tiled.intensity_level_map(z, directions, levels, weights, cellsize, z_factor,
                                         backend=backend)
    steps = direction_steps(directions)
    levels = _check_int("levels", levels, 1)
    w = resolve_weights(weights, levels)
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}; got {backend!r}")
    if skip not in ("auto", True, False):
        raise ValueError(f"skip must be 'auto', True or False; got {skip!r}")
    heights, dy, dx = as_grid(z, cellsize, z_factor)
    if backend == "numpy":
        return ilm_numpy(heights, steps, w, dy, dx)
    return ilm_numba(heights, steps, w, dy, dx, skip=skip, progress=progress)


def ilm_numpy(heights, steps, weights, dy, dx) -> np.ndarray:
    """Validated inputs → ILM by the numpy reference kernel."""
    from .kernels.reference import ilm_reference

    return ilm_reference(heights, steps, weights, dy, dx)


def ilm_numba(heights, steps: Sequence[tuple[int, int]], weights, dy, dx, *,
              skip="auto", progress=None) -> np.ndarray:
    """Validated inputs → ILM by the numba kernel, in blocks of rows when reporting progress."""
    from .kernels.ilm_numba import ilm_rows
    from .kernels.jit import threads_for

    rows = heights.shape[0]
    drows = np.array([s[0] for s in steps], dtype=np.int64)
    dcols = np.array([s[1] for s in steps], dtype=np.int64)
    weights = np.ascontiguousarray(weights, dtype=np.float64)
    with threads_for(heights.size * len(steps) * len(weights)):
        bound = unoccluded_bound(heights, len(weights), skip)
        out = np.empty(heights.shape, dtype=np.float32)
        block = rows if progress is None else PROGRESS_BLOCK_ROWS
        for start in range(0, rows, block):
            stop = min(rows, start + block)
            ilm_rows(heights, drows, dcols, weights, dy, dx, out, start, stop, bound)
            if progress is not None:
                progress(stop, rows)
    return out


def unoccluded_bound(heights: np.ndarray, levels: int, skip) -> np.ndarray:
    """The kernel's ``bound``: the highest height within reach, or empty for no skipping.

    With ``skip="auto"`` the bound is kept only if at least
    :data:`SKIP_MIN_FRACTION` of the cells are not lower than it; a sample of
    :data:`SKIP_SAMPLES` cells decides first whether computing it is worth it.
    """
    from .kernels.ilm_numba import sampled_unoccluded_share, square_max

    empty = np.empty((0, 0), dtype=heights.dtype)
    if skip is False:
        return empty
    if (skip == "auto" and heights.size > 4 * SKIP_SAMPLES
            and sampled_unoccluded_share(heights, levels, SKIP_SAMPLES) < SKIP_MIN_FRACTION):
        return empty
    bound = np.empty_like(heights)
    square_max(heights, levels, bound)
    if skip == "auto" and np.count_nonzero(heights >= bound) < SKIP_MIN_FRACTION * heights.size:
        return empty
    return bound
