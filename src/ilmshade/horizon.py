"""Horizon-based depth cues with the ILM's ray machinery: sky-view factor and positive openness.

Both look along D evenly spaced directions out to a radius and take, in each
direction, the horizon angle γ_d — the highest elevation angle of the terrain
seen along that ray. The sky-view factor is the share of the sky left visible,
``1 − (1/D) Σ_d sin(max(γ_d, 0))`` (1 on a plane or a summit, lower in a
valley); positive openness is ``90° − (1/D) Σ_d γ_d`` (90° on a plane, more on a
ridge, less in a valley). They are computed by the same kernel as the ILM
(:func:`ilmshade.kernels.ilm_numba.ray_rows`), along the same rays
(:func:`ilmshade.ilm.direction_vectors`), so they sit beside it in
``ilmshade compare`` measured the same way.

The ``"rvt"`` sampling reproduces the Relief Visualization Toolbox's rays: the
radii 1, 1⅓, 1⅔, … up to the radius, each point rounded to the nearest whole
cell (half to even), repeated cells dropped; its directions start at north and
turn the other way, which for D divisible by 4 is the same set of rays.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .arrays import refuse_lazy
from .kernels import Mode
from .kernels.driver import RayPlan, check_backend, run_plan
from .rays import direction_vectors
from .terrain import as_grid
from .validation import whole_number

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .terrain import Heightmap

#: Horizon products and their kernel modes.
PRODUCTS = {"svf": Mode.SKY_VIEW, "openness": Mode.OPENNESS}

#: Ray samplings: every step (bilinear, as the ILM) or RVT's rounded 1/3-cell radii.
HORIZON_SAMPLINGS = ("every", "rvt")

#: RVT's noise removal (``svf_noise`` 0..3): the share of the radius, in percent, that the
#: rays skip near the cell (RVT's ``sc_svf_r_min``), so small bumps cast no horizon.
NOISE_PERCENT = (0.0, 10.0, 20.0, 40.0)


def first_radius(radius: int, noise: int = 0) -> int:
    """Where the rays start, in cells: RVT's ``svf_r_min``, ``max(round(radius · p / 100), 1)``.

    ``p`` is :data:`NOISE_PERCENT` of ``noise`` (0 none, 1 low, 2 medium, 3
    high), rounded half to even as RVT does.

    Examples
    --------
    >>> [first_radius(10, noise) for noise in range(4)]
    [1, 1, 2, 4]
    """
    noise = whole_number("noise", noise, 0)
    if noise >= len(NOISE_PERCENT):
        raise ValueError(f"noise must be 0, 1, 2 or 3 (none, low, medium, high, as RVT's svf_noise); "
                         f"got {noise}")
    return int(max(np.round(radius * NOISE_PERCENT[noise] * 0.01, decimals=0), 1))


def horizon_plan(directions: int = 16, radius: int = 10, *, sampling: str = "every",
                 noise: int = 0, shape=None) -> RayPlan:
    """The rays of a horizon product: D directions out to ``radius`` cells.

    ``"every"`` samples steps 1..radius along :func:`ilmshade.ilm.direction_vectors`
    (bilinear between cells); ``"rvt"`` samples whole cells at radii in 1/3-cell
    steps (see the module docstring). Directions with fewer distinct cells
    repeat their last one, which changes no horizon. ``noise`` (RVT's
    ``svf_noise``, 0..3) starts the rays at :func:`first_radius` instead of 1.

    ``shape`` (rows, cols): the grid the plan is for. A sample farther out
    than the grid's longer side along either axis lies outside the grid from
    every cell and is left out, as the ILM's rays are cut
    (:func:`ilmshade.rays.ray_plan`): the result is the same bit for bit,
    while ``radius=5000`` on 200 × 200 cells walks 199 steps, not 5000, and
    ``radius=10**9`` lays out no more than the grid.

    Examples
    --------
    >>> plan = horizon_plan(4, 2, sampling="rvt")
    >>> plan.row_off[1].tolist(), plan.samples
    ([1.0, 2.0], 2)
    >>> horizon_plan(16, 10**9, shape=(50, 60)).reach  # nothing beyond the grid's 60 columns
    59
    """
    directions = whole_number("directions", directions, 1)
    radius = whole_number("radius", radius, 1)
    if sampling not in HORIZON_SAMPLINGS:
        raise ValueError(f"sampling must be one of {', '.join(HORIZON_SAMPLINGS)}; got {sampling!r}")
    start = first_radius(radius, noise)
    farthest = _farthest_in_grid(shape)
    if sampling == "every":
        # A step is one cell along the ray's major axis: steps beyond the grid's side read nothing.
        last = radius if farthest is None else max(start, min(radius, farthest))
        along = np.arange(start, last + 1)[None, :, None] * direction_vectors(directions)[:, None, :]
        rows, cols = along[..., 0], along[..., 1]
    else:
        last = radius if farthest is None else min(radius, max(start, int(np.ceil(farthest * np.sqrt(2))) + 1))
        radii = start + np.arange(3 * (last - start) + 1) / 3.0
        angle = 2.0 * np.pi * np.arange(directions) / directions
        rays = []
        for a in angle:
            cells = np.stack([np.round(np.sin(a) * radii), np.round(np.cos(a) * radii)], axis=1)
            cells = np.unique(cells, axis=0)
            cells = cells[np.argsort(np.hypot(cells[:, 0], cells[:, 1]), kind="stable")]
            if farthest is not None:  # keep the first cell, so every ray has one: outside, it reads nothing
                inside = np.abs(cells).max(axis=1) <= farthest
                inside[0] = True
                cells = cells[inside]
            rays.append(cells)
        samples = max(len(ray) for ray in rays)
        padded = np.array([np.concatenate([ray, np.repeat(ray[-1:], samples - len(ray), axis=0)])
                           for ray in rays])
        rows, cols = padded[..., 0] + 0.0, padded[..., 1] + 0.0
    samples = rows.shape[1]
    return RayPlan(row_off=np.ascontiguousarray(rows, dtype=np.float64),
                   col_off=np.ascontiguousarray(cols, dtype=np.float64),
                   weights=np.full(samples, 1.0 / samples))


def _farthest_in_grid(shape) -> int | None:
    """Cells along an axis that stay inside a grid of ``shape`` (its longer side − 1); None: any grid."""
    if shape is None:
        return None
    rows, cols = (int(n) for n in shape)
    return max(rows, cols, 1) - 1


def _checked(product: str, z, directions, radius, sampling, backend, noise) -> None:
    """Refuse what the public functions' arguments other than the grid cannot be, before the grid is made."""
    names = {"svf": "sky_view_factor", "openness": "positive_openness", "both": "sky_view_and_openness"}
    refuse_lazy(z, names[product])
    horizon_plan(directions, radius, sampling=sampling, noise=noise, shape=(1, 1))  # the checks, cheaply
    check_backend(backend)


def _horizon(product: str, heights, dy, dx, directions, radius, sampling, backend, noise, rows=None):
    """``product`` of heights already exaggerated (:func:`ilmshade.terrain.as_grid`'s grid); of ``rows`` only
    if given (:func:`ilmshade.kernels.driver.run_rows`)."""
    plan = horizon_plan(directions, radius, sampling=sampling, noise=noise, shape=heights.shape)
    return run_plan(heights, plan, dy, dx, PRODUCTS.get(product, Mode.HORIZONS), backend=backend, rows=rows)


def sky_view_factor(z: ArrayLike | Heightmap, directions: int = 16, radius: int = 10,
                    cellsize: float | tuple[ArrayLike, ArrayLike] | None = None,
                    z_factor: float = 1.0, *, sampling: str = "every",
                    backend: str = "numba", noise: int = 0, rows=None) -> np.ndarray:
    """The sky-view factor: the share of the sky a cell sees, ``1 − mean_d sin(max(γ_d, 0))``.

    Parameters
    ----------
    z : ndarray or Heightmap
        Heights, 2-D; NaN is nodata (it neither blocks the sky nor is shaded).
    directions : int
        D ≥ 1 evenly spaced azimuths (default 16).
    radius : int
        How far each ray looks, in cells (default 10).
    cellsize, z_factor
        As for :func:`ilmshade.ilm.intensity_level_map`.
    sampling : {"every", "rvt"}
        Every step along the ray (bilinear), or the Relief Visualization
        Toolbox's rounded 1/3-cell radii (see :func:`horizon_plan`).
    backend : {"numba", "numpy"}
        The numba kernel or the plain numpy reference (the kernel registry's
        ``"reference"`` policy, :mod:`ilmshade.kernels.choice`).
    noise : {0, 1, 2, 3}
        RVT's ``svf_noise``: the rays start 0, 10, 20 or 40% of the radius
        out (at least one cell; :func:`first_radius`), so small bumps near a
        cell cast no horizon.
    rows : sequence of int, optional
        These rows only (increasing row indices): ``(len(rows), cols)``, those
        rows of the whole bit for bit, the rays walked from them alone (a
        streamed tile's strips).

    Returns
    -------
    ndarray of float32 in [0, 1]; 1 where nothing within reach rises above
    the horizontal, NaN where z is NaN. Near the grid's edge rays end early:
    what lies beyond is taken as open sky.

    Examples
    --------
    The floor of a pit with walls rising at 45° in every direction sees
    1 − sin 45° of the sky:

    >>> z = np.ones((3, 3)); z[1, 1] = 0
    >>> round(float(sky_view_factor(z, 4, 1)[1, 1]), 4), round(1 - 2 ** -0.5, 4)
    (0.2929, 0.2929)
    """
    _checked("svf", z, directions, radius, sampling, backend, noise)
    return _horizon("svf", *as_grid(z, cellsize, z_factor), directions, radius, sampling, backend, noise, rows)


def positive_openness(z: ArrayLike | Heightmap, directions: int = 16, radius: int = 10,
                      cellsize: float | tuple[ArrayLike, ArrayLike] | None = None,
                      z_factor: float = 1.0, *, sampling: str = "every",
                      backend: str = "numba", noise: int = 0, rows=None) -> np.ndarray:
    """Positive openness in degrees: ``90 − mean_d γ_d``, γ_d the horizon angle of direction d.

    90° on a plane, above 90° on ridges and summits (the horizon lies below),
    below 90° in valleys and pits. Parameters as for :func:`sky_view_factor`; a
    direction whose ray leaves the grid at once has a horizon of 0°.

    Examples
    --------
    >>> z = np.ones((3, 3)); z[1, 1] = 0
    >>> float(positive_openness(z, 4, 1)[1, 1])  # walls at 45° all round
    45.0
    >>> float(positive_openness(np.zeros((5, 5)), 8, 2)[2, 2])
    90.0
    """
    _checked("openness", z, directions, radius, sampling, backend, noise)
    return _horizon("openness", *as_grid(z, cellsize, z_factor), directions, radius, sampling, backend, noise,
                    rows)


def sky_view_and_openness(z: ArrayLike | Heightmap, directions: int = 16, radius: int = 10,
                          cellsize: float | tuple[ArrayLike, ArrayLike] | None = None,
                          z_factor: float = 1.0, *, sampling: str = "every",
                          backend: str = "numba", noise: int = 0, rows=None) -> tuple[np.ndarray, np.ndarray]:
    """``(sky-view factor, positive openness)`` from one walk of the rays.

    Both products take the same horizon angles; the kernel's
    :attr:`~ilmshade.kernels.Mode.HORIZONS` sums both from them, so each
    equals :func:`sky_view_factor` and :func:`positive_openness` bit for bit
    at about the cost of one. Parameters as for :func:`sky_view_factor`.
    ``rows`` as for :func:`sky_view_factor`, each product ``(len(rows), cols)``.
    numpy and Heightmaps only.

    Examples
    --------
    >>> z = np.ones((3, 3)); z[1, 1] = 0
    >>> svf, opn = sky_view_and_openness(z, 4, 1)
    >>> round(float(svf[1, 1]), 4), float(opn[1, 1])
    (0.2929, 45.0)
    """
    _checked("both", z, directions, radius, sampling, backend, noise)
    both = _horizon("both", *as_grid(z, cellsize, z_factor), directions, radius, sampling, backend, noise, rows)
    return both[0], both[1]
