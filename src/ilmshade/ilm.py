"""The Intensity Level Map of an in-memory heightmap (SPEC §2).

The ILM looks from every cell along D directions out to L steps and measures
how much higher terrain encloses it: ``ILM = 1 − (1/D) Σ_d Σ_i v(i)·w_i·sin θ_i``.
It depends only on the heights, so it is computed once and stored with the
terrain.

The rays are laid out by :mod:`ilmshade.rays` (re-exported here) and run by
:mod:`ilmshade.kernels.driver`. This function works on numpy arrays and
:class:`~ilmshade.terrain.Heightmap`; :func:`ilmshade.intensity_level_map` takes dask
arrays and xarray DataArrays as well (:mod:`ilmshade.api`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .arrays import refuse_lazy
from .kernels import Mode
from .kernels.driver import BACKENDS, RayPlan, check_backend, run_bands, run_plan  # noqa: F401  (re-exported)
from .params import ILM_PARAMETERS, IlmParams, resolve_params  # noqa: F401  (re-exported)
from .rays import (  # noqa: F401  (re-exported: the ILM's parameters and their checks)
    DIRECTION_STEPS,
    MAX_DIRECTIONS,
    MAX_REACH,
    MIN_STEP,
    RULES,
    SAMPLINGS,
    WEIGHT_PRESETS,
    WEIGHT_SUM_TOLERANCE,
    blocker_distances,
    check_parameters,
    direction_steps,
    direction_vectors,
    level_distances,
    ray_plan,
    resolve_levels,
    resolve_weights,
)
from .terrain import Heightmap, as_grid

__all__ = ["intensity_level_map", "ray_plan", "resolve_weights", "check_parameters", "RULE_MODES"]


def intensity_level_map(z, directions: int = 8, levels=5, weights="uniform",
                        cellsize=None, z_factor: float = 1.0, *, rule: str = "height",
                        step: float = 1.0, sampling: str = "auto", backend: str = "numba",
                        skip="auto",
                        progress: Callable[[int, int], None] | None = None,
                        params: IlmParams | None = None, rows=None) -> np.ndarray:
    """The Intensity Level Map of a heightmap (SPEC §2, equations 2–5, and §6).

    Parameters
    ----------
    z : ndarray or Heightmap
        Heights, 2-D; NaN is nodata.
    directions : int
        D: 8 (E, SE, S, SW, W, NW, N, NE; the default) or 4 (E, S, W, N) are
        the paper's grid directions; any other D ≥ 1 gives evenly spaced
        azimuths ("angle sectors") sampled by bilinear interpolation.
    levels : int, sequence of int or str
        L ≥ 1, how many steps each direction looks out (default 5); several
        scales (e.g. ``(5, 20, 80)``) give the multi-scale ILM, the mean of the
        ILMs of every scale (see :func:`ray_plan`). A reach in ground units
        (``"30m"``, ``"2km"``, ``"10m,40m,160m"``, or ``"auto"``) becomes
        levels from each row's cell size (:meth:`IlmParams.row_bands`).
    weights : str or sequence of float
        ``"uniform"`` (default, the paper's), ``"linear"``, ``"inverse"``, or
        L positive numbers summing to 1 (see :func:`resolve_weights`).
    cellsize : float, (dy, dx) or per-row arrays, optional
        Cell size in height units; default the Heightmap's, or 1.
    z_factor : float
        Vertical exaggeration applied to the heights first (default 1).
    rule : {"height", "angle"}
        Condition (b) of v(i): the paper's height rule (default) or the
        horizon rule, where a level counts only above the horizon seen so far.
    step : float
        Level i is i·step cells out along the ray's major axis (default 1).
    sampling : {"auto", "every", "sparse"}
        Every level, or sparse far levels (O(log L) samples per ray); ``"auto"``
        is every level for one L and sparse for several scales.
    backend : {"numba", "numpy"}
        The kernel registry's choice (default: the parallel numba kernel, or
        its numpy twin where loading numba would cost more than the work —
        the same numbers; :mod:`ilmshade.kernels.choice`) or the plain numpy
        reference.
    skip : {"auto", True, False}
        Skip cells that nothing within reach can occlude — a cell not lower
        than any cell in the square of radius L around it has ILM = 1 (the
        paper's "reduce the test points"). ``"auto"`` skips when at least 60%
        of the cells qualify (90% where the paired kernel applies: the paper's
        D = 4 or 8 with one cell size), below which it does not pay. The
        result is the same either way (numba backend).
    progress : callable(done_rows, total_rows), optional
        Called as blocks of rows finish (numba backend).
    params : IlmParams, optional
        All six ILM parameters as one value (:class:`ilmshade.params.IlmParams`),
        instead of ``directions`` … ``sampling``; giving both is an error.
    rows : sequence of int, optional
        Compute these rows only (increasing indices): the result has
        ``len(rows)`` rows, those of the whole map, bit for bit; the rays
        still read the rows around them (:func:`ilmshade.kernels.driver.run_rows`).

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
    """
    refuse_lazy(z, "intensity_level_map")
    params = resolve_params(params, directions=directions, levels=levels, weights=weights, rule=rule,
                            step=step, sampling=sampling)
    # The plan first (it validates every parameter, cheaply for any L), cut to the grid's shape; a
    # reach in ground units is validated now and laid out below, from each row's cell size.
    plan = None if params.ground else params.plan(shape=np.shape(z.z if isinstance(z, Heightmap) else z))
    if plan is None:
        params.validate()
    check_backend(backend)
    if skip not in ("auto", True, False):
        raise ValueError(f"skip must be 'auto', True or False; got {skip!r}")
    heights, dy, dx = as_grid(z, cellsize, z_factor)
    if plan is None:
        bands = [(a, b, p.plan(shape=heights.shape)) for a, b, p in params.row_bands(dy, dx)]
        return run_bands(heights, bands, dy, dx, RULE_MODES[params.rule], backend=backend, skip=skip,
                         progress=progress, rows=rows)
    return run_plan(heights, plan, dy, dx, RULE_MODES[plan.rule], backend=backend, skip=skip,
                    progress=progress, rows=rows)


#: Kernel modes (:class:`ilmshade.kernels.Mode`) of the two rules.
RULE_MODES = {"height": Mode.HEIGHT, "angle": Mode.ANGLE}
