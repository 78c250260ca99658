"""The ray kernels' driver: a plan of rays and validated heights in, the kernel's product out.

Everything between a :class:`RayPlan` and the numba kernels of
:mod:`ilmshade.kernels.ilm_numba` (or their numpy twins, or the numpy
reference: the registry's choice, :mod:`.choice`): which kernel runs
(the paired one for opposite grid directions, or one direction at a time),
in bands of how many rows, whether cells nothing can occlude are skipped, and
how many threads. Plain arrays and numbers in and out; the plans are laid out
by :func:`ilmshade.ilm.ray_plan` and :func:`ilmshade.horizon.horizon_plan`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from . import Mode
from .choice import BACKENDS, check_backend, choose, form

__all__ = ["RayPlan", "BACKENDS", "check_backend", "run_plan", "run_rows", "kernel_call", "kernel_work",
           "grid_pairs", "unoccluded_bound", "form_for"]

#: With ``skip="auto"``, cells that nothing can occlude are skipped when at
#: least this share of the cells qualifies. Measured on islands in a flat sea
#: (1000×1000, D = 8, L = 10, the angle rule: the ray kernel either way):
#: skipping 63% of the cells saves 6%, 80% saves 41%, 92% saves 64%.
SKIP_MIN_FRACTION = 0.6

#: The same where the ILM could take the paired kernel (grid rays, the height
#: rule, one cell size): skipping needs the ray kernel, which is about half as
#: fast, so it pays later. Measured the same way: 80% costs 21% more, 86%
#: breaks even, 92% saves 18%, 96% saves 44%.
SKIP_MIN_FRACTION_PAIRED = 0.9

#: Cells sampled to estimate that share before computing the full bound.
SKIP_SAMPLES = 256

#: The sample may cost at most this share of the ILM's own steps (a sampled
#: cell costs (2·reach + 1)² comparisons, each about as dear as a step);
#: where fewer than :data:`SKIP_MIN_SAMPLES` cells are affordable, ``"auto"``
#: does not skip. Without it, sampling took a fifth of a 100×100 ILM's time.
SKIP_SAMPLE_BUDGET = 1 / 32
SKIP_MIN_SAMPLES = 64

#: Rows per kernel call when progress is reported.
PROGRESS_BLOCK_ROWS = 256


@dataclass(frozen=True)
class RayPlan:
    """Where every ray samples and what each sample weighs: what the kernels compute from.

    ``row_off[d, k]``, ``col_off[d, k]``: the k-th sample of direction d, in
    cells from the test point (fractional offsets are interpolated bilinearly);
    ``weights[k]``: its weight w_k (all directions alike; 0 for a level read
    only as an earlier level for condition (b)); ``rule``: condition (b) of
    v(i). Build one with :func:`ray_plan`.
    """

    row_off: np.ndarray
    col_off: np.ndarray
    weights: np.ndarray
    rule: str = "height"

    @property
    def directions(self) -> int:
        return self.row_off.shape[0]

    @functools.cached_property
    def reach(self) -> int:
        """Cells from the test point to the farthest cell any sample reads (the tiling halo)."""
        far = max(np.abs(self.row_off).max(initial=0.0), np.abs(self.col_off).max(initial=0.0))
        return int(np.ceil(far))

    @property
    def samples(self) -> int:
        """Samples per ray (K)."""
        return self.row_off.shape[1]

    @functools.cached_property
    def pairs(self):
        """:func:`grid_pairs` of this plan (worked out once: plans are remembered)."""
        return grid_pairs(self)


def run_plan(heights: np.ndarray, plan: RayPlan, dy, dx, mode: Mode, *, backend: str = "numba",
             skip=False, progress=None, rows=None) -> np.ndarray:
    """Validated heights and rays → the kernel's product.

    ``mode``: what the rays measure (:class:`~ilmshade.kernels.Mode`): the ILM
    by the height or the angle rule, the sky-view factor or positive openness.
    The numba kernel runs in blocks of rows when reporting progress.
    ``rows``: only these rows (:func:`run_rows`).
    """
    if rows is not None:
        return run_rows(heights, plan, dy, dx, mode, rows, backend=backend, skip=skip)
    rows = heights.shape[0]
    kind = form_for(heights, plan, mode, backend)
    if kind != "compiled":
        out = form("rays", kind)(heights, plan.row_off, plan.col_off, plan.weights, dy, dx, Mode(mode))
        if progress is not None and kind == "twin":
            progress(rows, rows)
        return out
    from .jit import threads_for

    with threads_for(kernel_work(heights, plan)):
        run, out = kernel_call(heights, plan, dy, dx, mode, skip)
        block = rows if progress is None else PROGRESS_BLOCK_ROWS
        for start in range(0, rows, block):
            stop = min(rows, start + block)
            run(start, stop)
            if progress is not None:
                progress(stop, rows)
    return out


def run_bands(heights: np.ndarray, bands, dy, dx, mode: Mode, *, backend: str = "numba", skip=False,
              progress=None, rows=None) -> np.ndarray:
    """:func:`run_plan` where bands of rows have plans of their own: ``bands`` of ``(start, stop, plan)``.

    Each band's rows are computed with its plan over the whole grid (so a ray
    reads the rows above and below the band as it would without bands) and
    copied into one result. One band is :func:`run_plan` itself. ``rows``:
    only these rows (:func:`run_rows`), each with its band's plan.
    """
    if rows is not None:
        rows = _check_rows(rows, heights.shape[0])
        out = np.empty((rows.size, heights.shape[1]), dtype=np.float32)
        for start, stop, plan in bands:
            inside = (rows >= start) & (rows < stop)
            if inside.any():
                out[inside] = run_rows(heights, plan, dy, dx, mode, rows[inside], backend=backend)
        return out
    if len(bands) == 1:
        return run_plan(heights, bands[0][2], dy, dx, mode, backend=backend, skip=skip, progress=progress)
    rows = heights.shape[0]
    out = np.empty(heights.shape, dtype=np.float32)
    for start, stop, plan in bands:
        kind = form_for(heights[start:stop], plan, mode, backend)
        if kind != "compiled":
            out[start:stop] = _rows_by(kind, heights, plan, dy, dx, mode, start, stop)
            if progress is not None and kind == "twin":
                progress(stop, rows)
            continue
        from .jit import threads_for

        with threads_for(kernel_work(heights[start:stop], plan)):
            run, whole = kernel_call(heights, plan, dy, dx, mode, skip)
            block = stop - start if progress is None else PROGRESS_BLOCK_ROWS
            for first in range(start, stop, block):
                last = min(stop, first + block)
                run(first, last)
                if progress is not None:
                    progress(last, rows)
        out[start:stop] = whole[start:stop]
    return out


def _rows_by(kind: str, heights: np.ndarray, plan: RayPlan, dy, dx, mode: Mode, start: int, stop: int) -> np.ndarray:
    """Rows ``start:stop`` of the product by the twin or the reference (``kind``), computed on them and
    the rows within the rays' reach only: rows beyond the reach are never read."""
    top, bottom = max(0, start - plan.reach), min(heights.shape[0], stop + plan.reach)
    part = form("rays", kind)(np.ascontiguousarray(heights[top:bottom]), plan.row_off, plan.col_off,
                              plan.weights, dy[top:bottom], dx[top:bottom], Mode(mode))
    return part[..., start - top:stop - top, :]  # (rows, cols), or (2, rows, cols) for Mode.HORIZONS


def _check_rows(rows, count: int) -> np.ndarray:
    """``rows`` as increasing row indices of a grid of ``count`` rows (intp), or an error naming them."""
    rows = np.asarray(rows)
    if rows.ndim != 1 or (rows.size and (rows.dtype.kind not in "iu" or rows.min() < 0 or rows.max() >= count
                                         or np.any(np.diff(rows) <= 0))):
        raise ValueError(f"rows must be increasing row indices of the grid's {count} rows; got {rows!r}")
    return rows.astype(np.intp, copy=False)


def run_rows(heights: np.ndarray, plan: RayPlan, dy, dx, mode: Mode, rows, *, backend: str = "numba",
             skip=False) -> np.ndarray:
    """:func:`run_plan` of some rows only: ``(len(rows), cols)`` (``(2, len(rows), cols)`` for
    :attr:`Mode.HORIZONS`), those rows of the whole product, bit for bit.

    The rays still read every row within reach. The compiled kernel runs each
    run of consecutive rows (every cell's sums are its own, whichever rows
    run with it); the twin and the reference run on the run and the rows
    within reach of it. A streamed ``"auto"`` contrast's first pass computes
    the rows its histogram counts this way (:func:`ilmshade.contrast.sample_step`),
    and a streamed tile's picture its strips (:class:`ilmshade.scales.ScaleWindow`; the sky-view
    factor and openness, :func:`ilmshade.horizon.sky_view_and_openness`).
    Rows that are one run are computed as :func:`run_plan` computes them,
    ``skip`` and the paired kernel included (a strip and the rows within
    reach of it are given); scattered rows walk every cell and no pairs.
    """
    mode = Mode(mode)
    rows = _check_rows(rows, heights.shape[0])
    cols = heights.shape[1]
    out = np.empty(((2,) if mode is Mode.HORIZONS else ()) + (rows.size, cols), dtype=np.float32)
    if rows.size == 0:
        return out
    breaks = np.flatnonzero(np.diff(rows) > 1) + 1
    runs = [(int(run[0]), int(run[-1]) + 1, int(k)) for run, k in
            zip(np.split(rows, breaks), np.concatenate(([0], breaks)))]
    work = rows.size * cols * plan.directions * plan.samples
    # The twin walks each run and the rows within reach of it (_rows_by): what it is weighed by.
    walked = sum(min(heights.shape[0], stop + plan.reach) - max(0, first - plan.reach) for first, stop, _ in runs)
    from .twins import TWIN_MODES

    kind = choose("rays", walked * cols * plan.directions * plan.samples, backend=backend, twin=mode in TWIN_MODES)
    if kind != "compiled":
        for first, stop, k in runs:
            out[..., k:k + stop - first, :] = _rows_by(kind, heights, plan, dy, dx, mode, first, stop)
        return out
    from .jit import threads_for

    one_run = len(runs) == 1
    with threads_for(work):
        run, whole = kernel_call(heights, plan, dy, dx, mode, skip=skip if one_run else False,
                                 paired="auto" if one_run else False)
        for first, stop, k in runs:
            run(first, stop)
            out[..., k:k + stop - first, :] = whole[..., first:stop, :]
    return out


def kernel_work(heights: np.ndarray, plan: RayPlan) -> int:
    """Inner-loop steps of the kernel: cells × directions × samples."""
    return heights.size * plan.directions * plan.samples


def form_for(heights: np.ndarray, plan: RayPlan, mode: Mode, backend: str = "numba") -> str:
    """Which form of the ray kernels computes this: ``"compiled"``, ``"twin"`` or ``"reference"`` (:mod:`.choice`).

    The twin computes the ILM's modes only.
    """
    from .twins import TWIN_MODES

    return choose("rays", kernel_work(heights, plan), backend=backend, twin=Mode(mode) in TWIN_MODES)


def kernel_call(heights: np.ndarray, plan: RayPlan, dy, dx, mode: Mode, skip=False, paired="auto"):
    """The numba kernel with its inputs laid out: ``(run, out)``.

    ``run(start, stop)`` computes those rows into ``out`` (float32, the
    heights' shape, or ``(2, rows, cols)`` for :attr:`Mode.HORIZONS`: the
    sky-view factor and openness; complete once every row has been run). Everything but the
    kernel itself — the skip bound, the band height, the kernel — is settled
    here, once; call it (and ``run``) inside
    ``threads_for(kernel_work(heights, plan))``.

    ``paired``: whether the height-rule ILM of grid rays walks opposite
    directions together (:func:`~ilmshade.kernels.ilm_numba.paired_rows`,
    the same numbers bit for bit); ``"auto"`` where it can and pays.
    """
    import numba

    from .ilm_numba import paired_rows, ray_rows

    mode = Mode(mode)
    rows, cols = heights.shape
    weights = np.ascontiguousarray(plan.weights, dtype=np.float64)
    pad = plan.reach + 1
    threads = numba.get_num_threads()
    pairs = None
    if paired and mode is Mode.HEIGHT and dy.min() == dy.max() and dx.min() == dx.max():
        pairs = plan.pairs
    if pairs is not None:
        paired_height = paired_band(rows, cols + 2 * pad, plan.reach, threads)
        if paired == "auto" and paired_height < plan.reach:
            pairs = None  # the rows above each band would cost more than the pairing saves
    bound = unoccluded_bound(heights, plan.reach, skip if mode.is_ilm else False, kernel_work(heights, plan),
                             SKIP_MIN_FRACTION if pairs is None else SKIP_MIN_FRACTION_PAIRED)
    if bound.size:
        pairs = None  # skipping needs the ray kernel
    stacked = 2 if mode is Mode.HORIZONS else 1  # mode 4: two results, one above the other
    buffer = np.empty((stacked * rows, cols), dtype=np.float32)
    out = buffer if stacked == 1 else buffer.reshape(2, rows, cols)
    band = band_rows(rows, cols + 2 * pad, threads) if pairs is None else paired_height
    if pairs is not None:
        step_r, step_c = pairs
        cell_y, cell_x = float(dy[0]), float(dx[0])

        def run(start: int = 0, stop: int = rows) -> None:
            paired_rows(heights, pad, step_r, step_c, plan.samples, weights, cell_y, cell_x,
                        plan.directions, out, start, stop, band)
    else:
        def run(start: int = 0, stop: int = rows) -> None:
            ray_rows(heights, pad, plan.row_off, plan.col_off, weights, dy, dx, int(mode), buffer, start,
                     stop, band, bound)

    return run, out


#: Cells of a band of :func:`~ilmshade.kernels.ilm_numba.paired_rows`, at most
#: (three scratch arrays of this many cells per thread).
PAIRED_BAND_CELLS = 1 << 19


def paired_band(rows: int, width: int, reach: int, threads: int) -> int:
    """Rows per band of :func:`~ilmshade.kernels.ilm_numba.paired_rows`.

    Each band also walks ``reach`` rows above it, so bands are tall: about
    max(64, 3·reach) rows (measured best from 400×400 to 4000×4000 at
    L = 10 and 40), at most :data:`PAIRED_BAND_CELLS` cells, and cut so that
    every thread gets the same number of bands. A tuning choice only: the
    kernel's result is the same bit for bit whatever the band
    (tests/test_rays.py).
    """
    target = min(max(64, 3 * reach), max(1, PAIRED_BAND_CELLS // width))
    per_thread = max(1, round(rows / (threads * target)))
    return max(1, -(-rows // (threads * per_thread)))


def grid_pairs(plan: RayPlan):
    """``(step_r, step_c)`` of the forward direction of each opposite pair, or None.

    A plan qualifies when its D is even, direction ``d + D/2`` is the opposite
    of direction ``d``, every level k is k whole steps out (every level,
    whole step) and the first half's directions point forward in the flat
    layout (a later row, or a later column of the same row) — the paper's
    D = 4 and 8 with a whole ``step``.

    Examples
    --------
    >>> from ilmshade.ilm import ray_plan
    >>> grid_pairs(ray_plan(8, 3))
    (array([0, 1, 1, 1]), array([ 1,  1,  0, -1]))
    >>> grid_pairs(ray_plan(16, 3)) is None  # bilinear samples
    True
    """
    d, k = plan.row_off.shape
    if d % 2 or k == 0:
        return None
    rows, cols = plan.row_off, plan.col_off
    half = d // 2
    step_r, step_c = rows[:half, 0], cols[:half, 0]
    levels = np.arange(1, k + 1)
    if not (np.all(step_r == np.round(step_r)) and np.all(step_c == np.round(step_c))):
        return None
    step_r, step_c = step_r.astype(np.int64), step_c.astype(np.int64)
    ahead = (step_r > 0) | ((step_r == 0) & (step_c > 0))
    if not (ahead.all()
            and np.array_equal(rows[:half], step_r[:, None] * levels)
            and np.array_equal(cols[:half], step_c[:, None] * levels)
            and np.array_equal(rows[half:], -rows[:half])
            and np.array_equal(cols[half:], -cols[:half])):
        return None
    return step_r, step_c


#: Cells (padding included) the kernel's inner loops run over at once, at most:
#: a band of rows this size keeps its scratch rows in the core's cache.
BAND_CELLS = 1 << 15


def band_rows(rows: int, width: int, threads: int) -> int:
    """Rows per band of :func:`~ilmshade.kernels.ilm_numba.ray_rows`.

    At most :data:`BAND_CELLS` cells of ``width``, and small enough that every
    one of ``threads`` threads gets four bands or more. A tuning choice only,
    like :func:`paired_band`.
    """
    return max(1, min(BAND_CELLS // width, -(-rows // (4 * threads))))


def unoccluded_bound(heights: np.ndarray, reach: int, skip, work: int | None = None,
                     min_fraction: float = SKIP_MIN_FRACTION) -> np.ndarray:
    """The kernel's ``bound``: the highest height within ``reach`` cells, or empty for no skipping.

    With ``skip="auto"`` the bound is kept only if at least ``min_fraction``
    of the cells are not lower than it; a sample of up to
    :data:`SKIP_SAMPLES` cells decides first whether computing it is worth
    it, within :data:`SKIP_SAMPLE_BUDGET` of the kernel's ``work``
    (inner-loop steps, if given).
    """
    from .ilm_numba import sampled_unoccluded_share, square_max

    empty = np.empty((0, 0), dtype=heights.dtype)
    if skip is False:
        return empty
    if skip == "auto" and heights.size > 4 * SKIP_SAMPLES:
        samples = SKIP_SAMPLES
        if work is not None:
            samples = min(samples, int(work * SKIP_SAMPLE_BUDGET) // (2 * reach + 1) ** 2)
        if samples < SKIP_MIN_SAMPLES or sampled_unoccluded_share(heights, reach, samples) < min_fraction:
            return empty
    bound = np.empty_like(heights)
    square_max(heights, reach, bound)
    if skip == "auto" and np.count_nonzero(heights >= bound) < min_fraction * heights.size:
        return empty
    return bound
