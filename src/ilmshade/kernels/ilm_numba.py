"""The numba parallel kernel of the Intensity Level Map (SPEC §2), the default backend.

Rows run in parallel. For each row, direction and level the inner loop runs
along the row over contiguous slices with no branches (selects only) and no
Python error checks, so the compiler vectorises it (AVX-512: 16 cells per
instruction). Arithmetic is in the heights' own float type.

Cells that nothing within reach can occlude are skipped when that pays (the
paper's "reduce the test points", SPEC §6): a cell not lower than the highest
cell of the square of radius L around it has ILM = 1. :func:`square_max`
gives that bound, and the kernel leaves out runs of such cells.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from . import jit

#: Skipped runs shorter than this many cells are computed anyway: short gaps
#: would cost more in broken vector loops than they save.
MIN_SKIP_RUN = 16


@jit.serial
def _segments(z0, bound, starts, stops):
    """Runs ``starts[k]:stops[k]`` of one row's cells that need computing; returns how many.

    A cell needs computing unless it is nodata or not lower than ``bound``;
    with an empty ``bound`` the whole row is one run. Gaps shorter than
    :data:`MIN_SKIP_RUN` are bridged.
    """
    cols = z0.shape[0]
    if bound.shape[0] == 0:
        starts[0] = 0
        stops[0] = cols
        return 1
    count = 0
    c = 0
    while True:
        while c < cols and not (z0[c] < bound[c]):
            c += 1
        if c == cols:
            return count
        starts[count] = c
        while c < cols:
            if z0[c] < bound[c]:
                c += 1
                stops[count] = c
                continue
            gap_end = c
            while gap_end < cols and not (z0[gap_end] < bound[gap_end]):
                gap_end += 1
            c = gap_end
            if gap_end == cols or gap_end - stops[count] >= MIN_SKIP_RUN:
                break
        count += 1


@jit.parallel
def ilm_rows(z, drows, dcols, weights, dy, dx, out, row_start, row_stop, bound):
    """ILM of rows ``row_start:row_stop`` of ``z`` into the same rows of ``out``.

    Parameters
    ----------
    z : 2-D float32 or float64, C-contiguous
        Heights (after z_factor); NaN is nodata.
    drows, dcols : 1-D int64
        The grid step of every direction.
    weights : 1-D float64
        w_1..w_L.
    dy, dx : 1-D float64, one per row
        Cell size of every row.
    out : 2-D float32, same shape as z
        Receives the ILM; NaN where z is NaN.
    row_start, row_stop : int
        The block of rows to compute (the whole grid is read as needed).
    bound : 2-D array like z, or of shape (0, 0)
        The highest height within reach of each cell (:func:`square_max`):
        cells not lower than it get ILM = 1 without computing. Empty: compute
        every cell.
    """
    rows, cols = z.shape
    ndir = drows.shape[0]
    nlev = weights.shape[0]
    ftype = z.dtype.type
    zero = ftype(0.0)
    skipping = bound.shape[0] > 0
    whole_rows = np.empty(0, dtype=z.dtype)
    for k in prange(row_stop - row_start):
        r = row_start + k
        z0 = z[r]
        total = np.zeros(cols, dtype=z.dtype)
        highest = np.empty(cols, dtype=z.dtype)
        starts = np.empty(cols + 1, dtype=np.int64)
        stops = np.empty(cols + 1, dtype=np.int64)
        nseg = _segments(z0, bound[r] if skipping else whole_rows, starts, stops)
        for d in range(ndir):
            drow = drows[d]
            dcol = dcols[d]
            unit = math.hypot(drow * dy[r], dcol * dx[r])
            highest[:] = -np.inf
            for i in range(1, nlev + 1):
                rr = r + i * drow
                if rr < 0 or rr >= rows:
                    break  # the ray has left the grid: no later level is inside either
                w = ftype(weights[i - 1])
                dist2 = ftype((i * unit) * (i * unit))
                shift = i * dcol
                for s in range(nseg):
                    c_start = max(starts[s], -shift)
                    c_stop = min(stops[s], cols - shift)
                    if c_stop <= c_start:
                        continue
                    # Slices, so the loop index is provably in range: no wraparound branch.
                    zi_row = z[rr, c_start + shift:c_stop + shift]
                    z0_row = z0[c_start:c_stop]
                    top_row = highest[c_start:c_stop]
                    sum_row = total[c_start:c_stop]
                    for j in range(c_stop - c_start):
                        zi = zi_row[j]
                        h0 = z0_row[j]
                        top = top_row[j]
                        dh = zi - h0
                        contribution = w * dh / np.sqrt(dh * dh + dist2)
                        # v(i) = 1 unless (a) z0 > zi or (b) zi below an earlier level;
                        # NaN (nodata) fails every comparison: it neither counts nor blocks.
                        visible = (zi >= h0) & (zi >= top)
                        sum_row[j] += contribution if visible else zero
                        top_row[j] = zi if zi > top else top
        for c in range(cols):
            if math.isnan(z0[c]):
                out[r, c] = np.nan
            else:
                out[r, c] = 1.0 - total[c] / ndir


@jit.parallel
def square_max(z, radius, out):
    """``out[r, c]`` = the highest height in the square of ``radius`` cells around (r, c).

    NaN (nodata) counts as −inf; cells outside the grid are left out. The
    square holds every cell any ray of the ILM reaches, so a cell at least as
    high as ``out`` has nothing higher within reach.
    """
    rows, cols = z.shape
    rowmax = np.empty_like(z)
    for r in prange(rows):
        line = rowmax[r]
        src = z[r]
        line[:] = -np.inf
        for s in range(-radius, radius + 1):
            c_start = max(0, -s)
            c_stop = min(cols, cols - s)
            if c_stop <= c_start:
                continue
            a = line[c_start:c_stop]
            b = src[c_start + s:c_stop + s]
            for j in range(c_stop - c_start):
                a[j] = b[j] if b[j] > a[j] else a[j]  # NaN > x is False: NaN never wins
    for r in prange(rows):
        line = out[r]
        line[:] = -np.inf
        for s in range(max(0, r - radius), min(rows, r + radius + 1)):
            b = rowmax[s]
            for j in range(cols):
                line[j] = b[j] if b[j] > line[j] else line[j]


@jit.serial
def sampled_unoccluded_share(z, radius, samples):
    """Estimated share of cells that :func:`square_max` would let the kernel skip.

    Looks at ``samples`` cells spread over the grid by a fixed multiplicative
    hash (the same cells every run): a cell counts when it is nodata or not
    lower than any cell in its square of ``radius``. Costs
    ``samples·(2·radius + 1)²`` comparisons, whatever the grid's size.
    """
    rows, cols = z.shape
    n = rows * cols
    count = min(samples, n)
    hits = 0
    for k in range(count):
        idx = (k * 2654435761 + 12345) % n
        r = idx // cols
        c = idx % cols
        h0 = z[r, c]
        if math.isnan(h0):
            hits += 1
            continue
        higher = 0
        c_start = max(0, c - radius)
        c_stop = min(cols, c + radius + 1)
        for rr in range(max(0, r - radius), min(rows, r + radius + 1)):
            segment = z[rr, c_start:c_stop]
            for j in range(c_stop - c_start):
                higher |= segment[j] > h0  # an integer reduction: vectorises
        if higher == 0:
            hits += 1
    return hits / max(count, 1)
