"""A look's far scales computed on overviews of the heights: block means, and back by bilinear interpolation.

A scale that looks ``L`` cells out walks ``L`` levels from every cell (sparse
far levels make it O(log L) samples, still the most of a picture's time), yet
its darkening changes slowly from cell to cell. With an overview of ``N``
levels a scale is computed on the heights averaged over blocks of ``f × f``
cells, ``f`` the largest power of two with ``L / f ≥ N``, looking
``ceil(L / f)`` levels out there, and interpolated back bilinearly to every
cell: the 300-cell scale of the map look costs a 256th of its walk. Scales
shorter than ``2·N`` are computed on the grid itself (``f = 1``), exactly.

Blocks start at the grid's first row and column, so a window whose first row
and column are multiples of ``f`` (a tile whose side and halo are) has the
blocks of the whole raster: tiles equal the whole (:func:`alignment`,
:func:`halo`). The last blocks of a grid whose sides are not multiples of
``f`` average the cells they have.

Only numpy is imported here, and the kernel registry (:mod:`ilmshade.kernels.choice`)
when blocks are averaged.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["check_overview", "factor", "coarse_levels", "halo", "alignment", "block_mean", "block_cells",
           "axis_weights", "MAX_OVERVIEW_LEVELS"]

#: Most levels an overview may ask for (beyond it every scale of any look is on the grid itself).
MAX_OVERVIEW_LEVELS = 1_000_000


def check_overview(overview) -> int:
    """``overview`` as a whole number of levels ≥ 0 (0: every scale on the grid itself).

    Examples
    --------
    >>> check_overview(12), check_overview(0)
    (12, 0)
    >>> check_overview(-1)
    Traceback (most recent call last):
    ...
    ValueError: overview must be a whole number of levels, 0 (every scale on the full grid) or more; got -1
    """
    if isinstance(overview, bool) or not isinstance(overview, (int, np.integer)) \
            or not 0 <= int(overview) <= MAX_OVERVIEW_LEVELS:
        raise ValueError("overview must be a whole number of levels, 0 (every scale on the full grid) or "
                         f"more; got {overview!r}")
    return int(overview)


def factor(scale: int, overview: int) -> int:
    """The block side ``f`` of the overview a scale of ``scale`` levels is computed on (1: the grid itself).

    The largest power of two with ``scale / f ≥ overview``; 1 without an overview (0).

    Examples
    --------
    >>> [factor(scale, 12) for scale in (5, 30, 100, 300)]
    [1, 2, 8, 16]
    >>> factor(300, 0)
    1
    """
    if overview <= 0 or scale < 2 * overview:
        return 1
    return 1 << int(math.floor(math.log2(scale / overview)))


def coarse_levels(scale: int, block: int) -> int:
    """Levels a scale walks on its overview of blocks of ``block`` cells: ``ceil(scale / block)``.

    >>> coarse_levels(300, 16), coarse_levels(100, 8), coarse_levels(5, 1)
    (19, 13, 5)
    """
    return -(-int(scale) // int(block))


def halo(reach: int, block: int) -> int:
    """Cells of the grid a window needs around the cells it keeps, for a scale whose overview reaches
    ``reach`` of its cells (blocks of ``block``): a multiple of ``block``.

    The overview's rays reach ``reach`` blocks from a block; the interpolation
    back reads the blocks beside a cell's own; one block more holds the
    block a cell lies in.

    >>> halo(19, 16), halo(5, 1)
    (336, 5)
    """
    if block == 1:
        return int(reach)
    return int(block) * (int(reach) + 2)


def alignment(blocks) -> int:
    """The side every tile's first row and column (and so its side and halo) must be a multiple of.

    The largest of the blocks (powers of two each, so every other divides it).

    >>> alignment([1, 2, 8, 16])
    16
    """
    return max([1, *(int(b) for b in blocks)])


def block_mean(heights: np.ndarray, block: int) -> np.ndarray:
    """The mean height of every ``block × block`` block, from the first row and column; NaN where none has data.

    The last blocks of a side that is not a multiple of ``block`` average the
    cells they hold. Each block's cells are added in float64, column by column
    (down the block's rows, then across), in
    an order that does not depend on the grid's size: a block's mean is the
    same in a tile as in the whole raster, bit for bit (by the compiled
    kernel or its twin, :mod:`ilmshade.kernels.choice`). float32.

    Examples
    --------
    >>> z = np.arange(20, dtype=np.float32).reshape(4, 5)
    >>> z[0, 0] = np.nan
    >>> block_mean(z, 2).tolist()  # (1 + 5 + 6) / 3, (2 + 3 + 7 + 8) / 4, (4 + 9) / 2, …
    [[4.0, 5.0, 6.5], [13.0, 15.0, 16.5]]
    """
    from .kernels import choice

    heights = np.asarray(heights)
    if isinstance(block, bool) or int(block) != block or block < 1:
        raise ValueError(f"block must be a whole number of cells ≥ 1; got {block!r}")
    return choice.form("blocks", choice.choose("blocks", heights.size))(heights, int(block))


def block_cells(dy, dx, block: int) -> tuple[np.ndarray, np.ndarray]:
    """The overview's cell sizes, one per block row: ``block`` × the mean of its rows' ``dy`` and ``dx``.

    >>> [a.tolist() for a in block_cells(np.array([1.0, 3.0, 5.0]), np.array([2.0, 2.0, 4.0]), 2)]
    [[4.0, 10.0], [4.0, 8.0]]
    """
    dy, dx = np.asarray(dy, dtype=np.float64), np.asarray(dx, dtype=np.float64)
    starts = np.arange(0, dy.size, block)
    counts = np.diff(np.append(starts, dy.size))
    return (block * np.add.reduceat(dy, starts) / counts, block * np.add.reduceat(dx, starts) / counts)


def axis_weights(size: int, coarse: int, block: int):
    """For each of ``size`` cells along an axis: the two blocks it lies between and the far one's weight.

    A block's value stands at its centre, ``k·block + (block − 1)/2``; cells
    before the first centre or past the last take that block's value.
    ``(near, far, weight)``: intp, intp, float64.

    >>> [a.tolist() for a in axis_weights(4, 2, 2)]
    [[0, 0, 0, 1], [1, 1, 1, 1], [0.0, 0.25, 0.75, 0.0]]
    """
    where = (np.arange(size, dtype=np.float64) - (block - 1) / 2.0) / block
    near = np.clip(np.floor(where), 0, coarse - 1).astype(np.intp)
    far = np.minimum(near + 1, coarse - 1)
    weight = np.where(far > near, np.clip(where - near, 0.0, 1.0), 0.0)  # past the last centre: that block alone
    return near, far, weight
