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
    The arrays are read-only where a far scale reads them. :class:`ScaleWindow`
    gives the same numbers for any run of the wanted rows.
    """
    yield from ScaleWindow(heights, dy, dx, params, overview, backend, keep=keep, only=only, rows=rows).levels()


#: Rows of the grid's scales computed at once where some rows are wanted (:meth:`ScaleWindow._exact`).
ROWS_AT_ONCE = 256


class ScaleWindow:
    """A look's scales on one window of heights (:func:`scale_levels`), each far scale's overview walked
    once: then the scales' ILMs of all the wanted cells, or of any run of their rows.

    A streamed tile's picture is made strip by strip this way
    (:mod:`ilmshade.tiled.stream`): every scale of a few rows at a time, the
    same numbers bit for bit, so that no scale of the whole tile is held.
    ``heights``, ``dy``, ``dx``, ``keep``, ``only`` and ``rows`` as for
    :func:`scale_levels`; with ``rows``, :meth:`levels` yields those rows only.
    """

    def __init__(self, heights: np.ndarray, dy, dx, params: IlmParams, overview: int = 0,
                 backend: str = "numba", keep=None, only: int | None = None, rows=None):
        from .rays import resolve_levels

        self.heights, self.params, self.backend, self.only = heights, params, backend, only
        self.picked = None if rows is None else np.asarray(rows, dtype=np.intp)
        self.scales = resolve_levels(params.levels)
        self.blocks = scale_blocks(params, overview)
        self.near_scale = _near_scale(self.scales, self.blocks)
        height, width = heights.shape
        wanted = keep if keep is not None else (slice(0, height), slice(0, width))
        self.r_lo, self.r_hi = wanted[0].start or 0, height if wanted[0].stop is None else wanted[0].stop
        self.c_lo, self.c_hi = wanted[1].start or 0, width if wanted[1].stop is None else wanted[1].stop
        self.wanted = (slice(self.r_lo, self.r_hi), slice(self.c_lo, self.c_hi))
        self.dy, self.dx = np.broadcast_to(np.asarray(dy, dtype=np.float64), (height,)), np.broadcast_to(
            np.asarray(dx, dtype=np.float64), (height,))
        # Each far scale's overview, walked when first asked for: its far levels' sums, and the wanted
        # cells' rows and columns between the blocks' centres. Small (a block of f² cells is one value),
        # so kept for every run of rows.
        self.overviews: dict = {}

    @property
    def rows(self) -> int:
        """The wanted rows (all of them, not only those of ``rows=``)."""
        return self.r_hi - self.r_lo

    def _around(self, reach: int, first: int, stop: int):
        """The heights' window of the wanted rows ``first:stop`` (from the first wanted row) and ``reach``
        around them, and those cells in it."""
        height, width = self.heights.shape
        r_lo, r_hi = self.r_lo + first, self.r_lo + stop
        r0, r1 = max(0, r_lo - reach), min(height, r_hi + reach)
        c0, c1 = max(0, self.c_lo - reach), min(width, self.c_hi + reach)
        inside = (slice(r_lo - r0, r_hi - r0), slice(self.c_lo - c0, self.c_hi - c0))
        return (slice(r0, r1), slice(c0, c1)), inside

    def _overview(self, index: int):
        """``(far, rows_of, cols_of)`` of far scale ``index``: ``f·l·(1 − ILM')`` of its overview (NaN on
        block rows no wanted row reads), and the ``(near, far, weight)`` of every wanted row and column."""
        if index in self.overviews:
            return self.overviews[index]
        from . import overview as overviews

        params, scale, block = self.params, self.scales[index], self.blocks[index]
        far_levels = overviews.coarse_levels(scale, block)
        # The wanted cells and this scale's halo (whole blocks: the window starts where a block does).
        window, inside = self._around(overviews.halo(params.replace(levels=far_levels).plan().reach, block),
                                      0, self.rows)
        coarse = overviews.block_mean(self.heights[window], block)
        coarse_dy, coarse_dx = overviews.block_cells(self.dy[window[0]], self.dx[window[0]], block)
        sides = [(part.stop - part.start, count) for part, count in zip(window, coarse.shape)]
        rows_of = [a[inside[0]] for a in overviews.axis_weights(*sides[0], block)]
        cols_of = [a[inside[1]] for a in overviews.axis_weights(*sides[1], block)]
        read = None  # the overview's rows the wanted rows are interpolated between (None: all)
        if self.picked is not None:
            read = np.union1d(rows_of[0][self.picked], rows_of[1][self.picked])
        # The far levels' sum on the overview, l·(1 − ILM_l) less its first k levels' (the near scale's,
        # taken from the grid): one walk of l levels whose first k weigh nothing.
        level = _checked_ilm(coarse, coarse_dy, coarse_dx, params.replace(levels=far_levels), self.backend,
                             rows=read, unweighted=self.near_scale // block)
        if read is not None:
            whole = np.full(coarse.shape, np.nan, dtype=np.float32)  # rows never read stay NaN
            whole[read] = level
            level = whole
        far = np.subtract(np.float32(1.0), level, out=level)  # in place
        far *= np.float32(far_levels * block)  # NaN (blocks without data) stays NaN
        self.overviews[index] = far, rows_of, cols_of
        return self.overviews[index]

    def _exact(self, scale: int, first: int, stop: int) -> np.ndarray:
        """The ILM of ``scale`` on the grid, of the wanted rows ``first:stop`` (or of the picked rows).

        All the wanted rows: on the window of them and the scale's reach, every row of it walked. Some
        rows: a run of at most :data:`ROWS_AT_ONCE` of them at a time, on the window of the run and
        the reach, only they walked (:func:`ilmshade.kernels.driver.run_rows`), so that what is held
        is a strip's, not the whole window's.
        """
        params = self.params.replace(levels=scale)
        reach = params.plan().reach
        if self.picked is None and first == 0 and stop == self.rows:  # the window of them all
            window, inside = self._around(reach, first, stop)
            level = _checked_ilm(self.heights[window], self.dy[window[0]], self.dx[window[0]], params, self.backend)
            return level[inside]
        from .kernels import choice

        rows = np.arange(first, stop) if self.picked is None else self.picked
        count, parts = rows.size, []
        while rows.size:
            run = rows[rows < rows[0] + ROWS_AT_ONCE]
            rows = rows[run.size:]
            window, inside = self._around(reach, int(run[0]), int(run[-1]) + 1)
            with choice.part_of(count / run.size):  # the kernel all the rows would take
                level = _checked_ilm(self.heights[window], self.dy[window[0]], self.dx[window[0]], params,
                                     self.backend, rows=inside[0].start + run - run[0])
            parts.append(level[:, inside[1]])
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def levels(self, first: int = 0, stop: int | None = None):
        """Each scale's ILM (scale ``only`` alone, if given) of the wanted rows ``first:stop`` (from the
        first wanted row; default all), one at a time: arrays of those rows and the wanted columns,
        the near scale read-only. With ``rows=``, of those rows (``first`` and ``stop`` not given)."""
        from .kernels import choice

        stop = self.rows if stop is None else stop
        if self.picked is not None and (first, stop) != (0, self.rows):
            raise ValueError("a ScaleWindow of picked rows yields those rows only")
        if not 0 <= first <= stop <= self.rows:
            raise ValueError(f"rows {first}:{stop} are not among the window's {self.rows} wanted rows")
        picked = self.picked
        near_level = None
        for index, (scale, block) in enumerate(zip(self.scales, self.blocks)):
            if self.only is not None and index != self.only:
                continue
            if block == 1:
                level = self._exact(scale, first, stop)
                if scale == self.near_scale:  # the far scales' near levels: computed once, not to be changed
                    near_level = level
                    level.flags.writeable = False
                yield level
                continue
            if self.near_scale and near_level is None:  # only=: the near scale was not yielded
                near_level = self._exact(self.near_scale, first, stop)
            far, rows_of, cols_of = self._overview(index)
            rows_of = [a[first:stop] if picked is None else a[picked] for a in rows_of]
            cells = self.heights[self.wanted]
            cells = cells[first:stop] if picked is None else cells[picked]
            kernel = choice.form("overview", choice.choose("overview", cells.size, backend=self.backend))
            scaled = kernel(far, rows_of, cols_of, cells if near_level is None else near_level, cells,
                            float(self.near_scale), float(scale))
            yield scaled
            del scaled
