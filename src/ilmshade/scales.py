"""A look's scales, each one's ILM on the grid or on its overview (:mod:`ilmshade.overview`).

A look with scale weights (``map``) stretches each scale's darkening apart
(:func:`ilmshade.lighting.scaled_level`); this module computes those scales'
ILMs. A scale shorter than twice the look's ``overview`` levels is its ILM,
exactly; a longer one takes its near levels from the longest of those, cell
by cell, and its far levels from the ILM of block means, interpolated back
(:func:`scale_levels`). :func:`scale_reach` is the halo and alignment the
tiles need for it.
"""

from __future__ import annotations

import numpy as np

from .params import IlmParams

__all__ = ["scale_blocks", "scale_reach", "scale_levels"]


def scale_blocks(params: IlmParams, overview: int = 0) -> list[int]:
    """The block side each scale of ``params.levels`` is computed on (1: the grid itself).

    :func:`ilmshade.overview.factor` of every scale with ``overview`` levels;
    all 1 without an overview, or with weights other than ``uniform`` (the
    far part of a scale is added up from the levels of its overview, which
    holds for equal weights only).

    >>> scale_blocks(IlmParams(levels=(5, 30, 100, 300)), 12)
    [1, 2, 8, 16]
    """
    from .overview import factor
    from .rays import resolve_levels

    scales = resolve_levels(params.levels)
    uniform = isinstance(params.weights, str) and params.weights.strip().lower() == "uniform"
    return [factor(scale, overview) if uniform else 1 for scale in scales]


def scale_reach(params: IlmParams, overview: int = 0, only: int | None = None) -> tuple[int, int]:
    """``(halo, alignment)`` of a look's scales (or of scale ``only`` alone) on their overviews.

    ``halo``: cells a window needs around the cells it keeps (a multiple of
    ``alignment``); ``alignment``: the block side a window's first row and
    column must be a multiple of, so that its blocks are the whole raster's
    (:mod:`ilmshade.overview`). ``(L, 1)`` for scales on the grid itself.
    """
    from . import overview as overviews
    from .rays import resolve_levels

    scales = resolve_levels(params.levels)
    blocks = scale_blocks(params, overview)
    align = overviews.alignment(blocks)
    near = _near_scale(scales, blocks)
    reach = 0
    for index, (scale, block) in enumerate(zip(scales, blocks)):
        if only is not None and index != only:
            continue
        if block == 1:
            reach = max(reach, params.replace(levels=scale).plan().reach)
        else:
            far = params.replace(levels=overviews.coarse_levels(scale, block)).plan().reach
            reach = max(reach, overviews.halo(far, block), near)
    return -(-reach // align) * align, align


def _near_scale(scales, blocks) -> int:
    """The longest scale computed on the grid itself, whose levels the far scales take as their near ones (0: none)."""
    return max((scale for scale, block in zip(scales, blocks) if block == 1), default=0)


def _checked_ilm(heights: np.ndarray, dy, dx, params: IlmParams, backend: str, rows=None,
                 unweighted: int = 0) -> np.ndarray:
    """:func:`ilmshade.ilm.intensity_level_map` of heights already checked and scaled (by
    :func:`ilmshade.terrain.as_grid`, on the whole window) or averaged from them, levels in cells:
    the kernels' driver directly, without checking them again for every scale.

    ``unweighted``: the first levels weigh nothing (they only hide later ones), so that
    ``L·(1 − ILM)`` is the sum of the levels beyond them, from the same walk.
    """
    from .ilm import RULE_MODES
    from .kernels.driver import RayPlan, run_plan
    from .rays import SPARSE_DENSE

    grid = np.ascontiguousarray(heights)
    dy, dx = np.ascontiguousarray(dy, dtype=np.float64), np.ascontiguousarray(dx, dtype=np.float64)
    plan = params.plan(shape=grid.shape)
    if unweighted:
        # The first SPARSE_DENSE samples of a ray are its first levels, one each, in order.
        assert 0 < unweighted <= SPARSE_DENSE, unweighted
        weights = plan.weights.copy()
        weights[:unweighted] = 0.0
        weights.flags.writeable = False  # as every plan's (one compiled kernel for both)
        plan = RayPlan(plan.row_off, plan.col_off, weights, plan.rule)
    return run_plan(grid, plan, dy, dx, RULE_MODES[plan.rule], backend=backend, skip="auto", rows=rows)


def scale_levels(heights: np.ndarray, dy, dx, params: IlmParams, overview: int = 0, backend: str = "numba",
                 keep=None, only: int | None = None, rows=None):
    """Each scale's ILM of a look's levels, one at a time (a generator), on its overview.

    A scale on the grid itself (:func:`scale_blocks` 1) is its ILM, exactly.
    A scale of ``L`` levels on an overview of blocks of ``f`` cells is
    ``1 − (K·(1 − ILM_K) + F) / L``: ``ILM_K`` the exact ILM of the longest
    scale on the grid (its ``K`` levels: the near ones, cell by cell), ``F``
    the far levels' sum ``f·l·(1 − ILM')`` of the overview
    (:func:`ilmshade.overview.block_mean`): ``ILM'`` walks its
    ``l = ceil(L / f)`` levels, the first ``k = K // f`` of them weighing
    nothing (they only hide later ones), so ``l·(1 − ILM')`` is the sum of
    the levels beyond them; interpolated back to every cell
    bilinearly between the blocks' centres (:func:`ilmshade.overview.axis_weights`;
    blocks without data take no part). With uniform weights (the only
    ones overviews take), ``L·(1 − ILM_L)`` is the levels' sum, so this is
    the ILM with the far levels read from the overview; NaN where the heights
    are, clipped to [0, 1]. Heights already carry the z-factor and have been
    checked (:func:`ilmshade.terrain.as_grid`).

    ``keep``: ``(rows, cols)`` slices of the cells wanted (default every
    cell); each scale is then computed on those cells and its own halo only
    (a streamed tile's first pass), and the arrays yielded have their shape.
    ``only``: yield scale ``only`` alone. ``rows``: of the wanted cells,
    these rows only (increasing indices from the first wanted row), each
    yielded array ``(len(rows), wanted columns)``, those rows of the whole
    scale bit for bit: the rays walk from those rows alone, and each overview
    from the block rows they are interpolated between (a streamed
    ``"auto"`` contrast's first pass, :func:`ilmshade.contrast.sample_step`).
    The arrays are read-only where a far scale reads them.
    """
    from . import overview as overviews
    from .kernels import choice
    from .rays import resolve_levels

    picked = None if rows is None else np.asarray(rows, dtype=np.intp)
    scales = resolve_levels(params.levels)
    blocks = scale_blocks(params, overview)
    near_scale = _near_scale(scales, blocks)
    height, width = heights.shape
    wanted = keep if keep is not None else (slice(0, height), slice(0, width))
    r_lo, r_hi = wanted[0].start or 0, height if wanted[0].stop is None else wanted[0].stop
    c_lo, c_hi = wanted[1].start or 0, width if wanted[1].stop is None else wanted[1].stop
    dy, dx = np.broadcast_to(np.asarray(dy, dtype=np.float64), (height,)), np.broadcast_to(
        np.asarray(dx, dtype=np.float64), (height,))

    def around(reach: int):
        """The heights' window of the wanted cells and ``reach`` around them, and the wanted cells in it."""
        r0, r1 = max(0, r_lo - reach), min(height, r_hi + reach)
        c0, c1 = max(0, c_lo - reach), min(width, c_hi + reach)
        inside = (slice(r_lo - r0, r_hi - r0), slice(c_lo - c0, c_hi - c0))
        return (slice(r0, r1), slice(c0, c1)), inside

    def exact(scale: int) -> np.ndarray:
        window, inside = around(params.replace(levels=scale).plan().reach)
        level = _checked_ilm(heights[window], dy[window[0]], dx[window[0]], params.replace(levels=scale), backend,
                             rows=None if picked is None else inside[0].start + picked)
        return level[inside] if picked is None else level[:, inside[1]]

    near_level = None
    for index, (scale, block) in enumerate(zip(scales, blocks)):
        if only is not None and index != only:
            continue
        if block == 1:
            level = exact(scale)
            if scale == near_scale:  # the far scales' near levels: computed once, not to be changed
                near_level = level
                level.flags.writeable = False
            yield level
            continue
        if near_scale and near_level is None:  # only=: the near scale was not yielded
            near_level = exact(near_scale)
        far_levels = overviews.coarse_levels(scale, block)
        first_levels = near_scale // block
        # The wanted cells and this scale's halo (whole blocks: the window starts where a block does).
        window, inside = around(overviews.halo(params.replace(levels=far_levels).plan().reach, block))
        coarse = overviews.block_mean(heights[window], block)
        coarse_dy, coarse_dx = overviews.block_cells(dy[window[0]], dx[window[0]], block)
        # The wanted cells' rows and columns of the window, between the blocks' centres.
        sides = [(part.stop - part.start, count) for part, count in zip(window, coarse.shape)]
        rows_of = [a[inside[0]] for a in overviews.axis_weights(*sides[0], block)]
        cols_of = [a[inside[1]] for a in overviews.axis_weights(*sides[1], block)]
        read = None  # the overview's rows the wanted rows are interpolated between (None: all)
        if picked is not None:
            rows_of = [a[picked] for a in rows_of]
            read = np.union1d(rows_of[0], rows_of[1])

        # The far levels' sum on the overview, l·(1 − ILM_l) less its first k levels' (the near scale's,
        # taken from the grid): one walk of l levels whose first k weigh nothing.
        level = _checked_ilm(coarse, coarse_dy, coarse_dx, params.replace(levels=far_levels), backend, rows=read,
                             unweighted=first_levels)
        if read is not None:
            whole = np.full(coarse.shape, np.nan, dtype=np.float32)  # rows never read stay NaN
            whole[read] = level
            level = whole
        far = np.subtract(np.float32(1.0), level, out=level)  # in place
        far *= np.float32(far_levels * block)  # NaN (blocks without data) stays NaN
        del coarse, level
        cells = heights[wanted] if picked is None else heights[wanted][picked]
        kernel = choice.form("overview", choice.choose("overview", cells.size, backend=backend))
        scaled = kernel(far, rows_of, cols_of, cells if near_level is None else near_level, cells, float(near_scale),
                        float(scale))
        del far  # none of the overview held while the caller uses the scale, nor while the next one is computed
        yield scaled
        del scaled
