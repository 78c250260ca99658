"""A look's scales on overviews, compiled: block means, the far scale from its overview, the histogram.

The far scale (see :func:`ilmshade.scales.scale_levels`), one parallel pass:

For every wanted cell: the overview's far sum interpolated bilinearly between
the four block centres around it (blocks without data take no part), plus
the near levels' sum of the cell itself, as the scale's ILM
``clip(1 − (K·(1 − near) + far) / L, 0, 1)``; NaN where the heights are.
Its twin, :func:`ilmshade.kernels.twins.far_scale`, does the same arithmetic
in the same order; so do :func:`ilmshade.overview.block_mean`'s sums (the twin
of :func:`block_means`: column by column, down then across), and the darkening's histogram
(:func:`ilmshade.contrast.darkening_histogram`) counts the same cells.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import prange

from . import jit
from .jit import threads_for

#: Rows of a far scale's output per parallel task: each task interpolates the overview's rows
#: along the columns once for its rows (:func:`far_scale_rows`).
FAR_ROWS = 64


@jit.serial
def _along_columns(far, i, cols_near, cols_far, cols_t, sums, weights):
    """Overview row ``i`` interpolated along the columns: ``sums[c] = q·v_j0 + s·v_j1`` of the
    blocks with data, ``weights[c]`` their weights (``s`` the column's weight, ``q = 1 − s``)."""
    for c in range(cols_t.shape[0]):
        s = cols_t[c]
        q = 1.0 - s
        v0 = np.float64(far[i, cols_near[c]])
        v1 = np.float64(far[i, cols_far[c]])
        sums[c] = (q * v0 if v0 == v0 else 0.0) + (s * v1 if v1 == v1 else 0.0)
        weights[c] = (q if v0 == v0 else 0.0) + (s if v1 == v1 else 0.0)


@jit.parallel
def far_scale_rows(far, rows_near, rows_far, rows_t, cols_near, cols_far, cols_t, near, near_stride, heights,
                   heights_stride, near_levels, inv_scale, out):
    """``out[r, c]``: the far scale's ILM of cell ``(r, c)`` (see the module docstring).

    ``near`` and ``heights`` are flat (:func:`_flat_rows`: row ``r`` from ``r·stride``), so a
    window of a larger grid is read in place and its rows as whole runs.

    Bilinear in two steps: every overview row a cell row lies between,
    interpolated along the columns (:func:`_along_columns`: each column's
    sum of the blocks with data, ``a_i``, and their weight, ``b_i``), once
    for a run of :data:`FAR_ROWS` rows; then for each cell ``(u·a_i0 + t·a_i1)
    / (u·b_i0 + t·b_i1)``. A block without data (NaN) adds ``0.0``: no branch,
    and the per-cell loop reads whole rows, so it vectorises.
    """
    rows, cols = out.shape
    for task in prange((rows + FAR_ROWS - 1) // FAR_ROWS):
        sums0 = np.empty(cols, dtype=np.float64)
        weights0 = np.empty(cols, dtype=np.float64)
        sums1 = np.empty(cols, dtype=np.float64)
        weights1 = np.empty(cols, dtype=np.float64)
        at0 = -1
        at1 = -1
        for r in range(task * FAR_ROWS, min(rows, (task + 1) * FAR_ROWS)):
            i0 = rows_near[r]
            i1 = rows_far[r]
            if i0 != at0:
                if i0 == at1:  # the row below becomes the row above
                    sums0, sums1 = sums1, sums0
                    weights0, weights1 = weights1, weights0
                    at0, at1 = at1, at0
                else:
                    _along_columns(far, i0, cols_near, cols_far, cols_t, sums0, weights0)
                    at0 = i0
            if i1 != at1:
                _along_columns(far, i1, cols_near, cols_far, cols_t, sums1, weights1)
                at1 = i1
            t = rows_t[r]
            u = 1.0 - t
            line = out[r]
            near_row = near[r * near_stride:r * near_stride + cols]
            height_row = heights[r * heights_stride:r * heights_stride + cols]
            for c in range(cols):
                num = u * sums0[c] + t * sums1[c]
                den = u * weights0[c] + t * weights1[c]
                total = num / den + near_levels * (1.0 - np.float64(near_row[c]))
                level = 1.0 - total * inv_scale
                level = 0.0 if level < 0.0 else (1.0 if level > 1.0 else level)
                h = height_row[c]
                line[c] = np.float32(np.nan) if (h != h or not den > 0.0) else np.float32(level)


@jit.parallel
def block_means(flat, stride, rows, cols, block, means):
    """``means[i, j]``: the mean of block ``(i, j)``'s heights with data (float32; NaN where it has
    none), its sum in float64 divided by its count; the last blocks average what cells they have.

    The heights are ``rows × cols`` cells, cell ``(r, c)`` at ``flat[r·stride + c]``
    (a window of a larger grid, without a copy). Each block is added column
    by column: every column's cells down the block's rows, then those
    columns left to right. The first loop runs along whole rows, so it
    vectorises.
    """
    out_rows, out_cols = means.shape
    whole = cols // block
    nan = np.float32(np.nan)
    for i in prange(out_rows):
        down = np.zeros(cols, dtype=np.float64)
        have = np.zeros(cols, dtype=np.float64)
        for r in range(i * block, min(rows, (i + 1) * block)):
            line = flat[r * stride:r * stride + cols]
            for c in range(cols):
                v = np.float64(line[c])
                ok = v == v
                down[c] += v if ok else 0.0
                have[c] += 1.0 if ok else 0.0
        # Across: each whole block's columns one offset after another (so the loops over the blocks
        # vectorise), then the last block's, if it is cut short.
        sums = np.empty(out_cols, dtype=np.float64)
        counts = np.empty(out_cols, dtype=np.float64)
        for j in range(whole):
            sums[j] = 0.0 + down[j * block]  # from 0.0, as the twin adds (-0.0 comes out as 0.0)
            counts[j] = have[j * block]
        for offset in range(1, block):
            for j in range(whole):
                sums[j] += down[j * block + offset]
                counts[j] += have[j * block + offset]
        if whole < out_cols:
            add = 0.0
            count = 0.0
            for c in range(whole * block, cols):
                add += down[c]
                count += have[c]
            sums[whole] = add
            counts[whole] = count
        line_out = means[i]
        for j in range(out_cols):
            line_out[j] = np.float32(sums[j] / counts[j]) if counts[j] > 0.0 else nan


def _flat_rows(heights):
    """``(flat, stride)``: a 1-D view of a 2-D array's memory, row ``r`` at ``flat[r·stride:]``.

    No copy where each row is contiguous (a window of a C-ordered grid, as
    a tile's scales read them); otherwise of a contiguous copy.
    """
    a = np.asarray(heights)
    size = a.itemsize
    if a.ndim != 2 or a.strides[1] != size or a.strides[0] < size * a.shape[1] or a.strides[0] % size:
        a = np.ascontiguousarray(a)
    stride = a.strides[0] // size if a.shape[0] > 1 else a.shape[1]
    cells = (a.shape[0] - 1) * stride + a.shape[1] if a.size else 0
    return np.lib.stride_tricks.as_strided(a, shape=(cells,), strides=(size,), writeable=False), stride


def block_mean(heights, block: int) -> np.ndarray:
    """:func:`block_means` of ``heights``, float32, NaN where a block has no data: the registry's compiled form."""
    rows, cols = heights.shape
    means = np.empty((-(-rows // block), -(-cols // block)), dtype=np.float32)
    flat, stride = _flat_rows(heights)
    with threads_for(heights.size * 4):
        block_means(flat, int(stride), int(rows), int(cols), int(block), means)
    return means


@jit.parallel
def histogram_rows(level, bins, counts):
    """``counts[k, b]``: cells of row block ``k`` whose darkening ``1 − level`` falls in bin ``b``."""
    rows, cols = level.shape
    blocks = counts.shape[0]
    per = -(-rows // blocks)
    top = np.float32(bins - 1)
    for k in prange(blocks):
        for r in range(k * per, min(rows, (k + 1) * per)):
            for c in range(cols):
                v = np.float32(level[r, c])
                if v != v:
                    continue
                d = (np.float32(1.0) - v) * np.float32(bins)
                d = np.float32(0.0) if d < np.float32(0.0) else (top if d > top else d)
                counts[k, np.int32(d)] += 1


def darkening_histogram(level, bins: int) -> np.ndarray:
    """:func:`histogram_rows` added up: the registry's compiled form of
    :func:`ilmshade.contrast.darkening_histogram`."""
    level = np.asarray(level)
    if level.ndim != 2:
        level = level.reshape(1, -1)
    with threads_for(level.size * 4):
        # One partial histogram a thread (each 8·bins bytes: 512 KiB at 2^16 bins), not one a row block.
        blocks = max(1, min(numba.get_num_threads(), level.shape[0]))
        counts = np.zeros((blocks, bins), dtype=np.int64)
        histogram_rows(level, int(bins), counts)
    return counts.sum(axis=0) if blocks > 1 else counts[0]


def far_scale(far, rows, cols, near, heights, near_levels: float, scale: float) -> np.ndarray:
    """:func:`far_scale_rows` into a new float32 array: the registry's compiled form (:mod:`.choice`).

    ``rows``, ``cols``: ``(near, far, weight)`` of every wanted row and column
    (:func:`ilmshade.overview.axis_weights`); ``near``, ``heights``: the wanted
    cells' near ILM (any array where ``near_levels`` is 0) and heights.
    """
    out = np.empty(heights.shape, dtype=np.float32)
    near = near if near_levels > 0 else heights
    near_flat, near_stride = _flat_rows(near)
    heights_flat, heights_stride = _flat_rows(heights)
    with threads_for(out.size * 40):
        far_scale_rows(np.ascontiguousarray(far), *rows, *cols, near_flat, int(near_stride), heights_flat,
                       int(heights_stride), float(near_levels), 1.0 / float(scale), out)
    return out
