"""The numba parallel ray kernel: the Intensity Level Map (SPEC §2, §6), the default backend.

One kernel walks the rays of every ILM variant — the paper's grid levels,
angle sectors with bilinear samples, sparse far levels, the height and angle
rules — and of the horizon products (sky-view factor, positive openness).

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

from . import HORIZON_TOLERANCE, jit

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


@jit.serial
def _bilinear(z, rr, tr, tc, shift, c_start, c_stop, sample):
    """``sample[c]`` = z at ``(rr + tr, c + shift + tc)`` by bilinear interpolation, for c in the run.

    ``a + t·(b − a)``: exact where the cells it mixes are equal, NaN where a
    cell it mixes (with a weight above zero) is nodata.
    """
    n = c_stop - c_start
    top = z[rr, c_start + shift:c_stop + shift + 1]
    line = sample[c_start:c_stop]
    if tc > 0:
        for j in range(n):
            line[j] = top[j] + tc * (top[j + 1] - top[j])
    else:
        for j in range(n):
            line[j] = top[j]
    if tr > 0:
        low = z[rr + 1, c_start + shift:c_stop + shift + 1]
        if tc > 0:
            for j in range(n):
                below = low[j] + tc * (low[j + 1] - low[j])
                line[j] = line[j] + tr * (below - line[j])
        else:
            for j in range(n):
                line[j] = line[j] + tr * (low[j] - line[j])


@jit.parallel
def ray_rows(z, row_off, col_off, weights, dy, dx, mode, out, row_start, row_stop, bound):
    """The ILM (or a horizon product) of rows ``row_start:row_stop`` of ``z`` into ``out``.

    Parameters
    ----------
    z : 2-D float32 or float64, C-contiguous
        Heights (after z_factor); NaN is nodata.
    row_off, col_off : 2-D float64, (D, K)
        The k-th sample of direction d, in cells from the test point, in
        order of distance; fractional offsets are interpolated bilinearly,
        whole ones read the cell (the paper's grid levels).
    weights : 1-D float64, (K,)
        w_1..w_K (ILM modes).
    dy, dx : 1-D float64, one per row
        Cell size of every row.
    mode : int
        0: ILM by the height rule; 1: ILM by the angle rule; 2: sky-view
        factor; 3: positive openness, degrees (see
        :func:`ilmshade.kernels.reference.rays_reference`, which this equals).
    out : 2-D float32, same shape as z
        Receives the result; NaN where z is NaN.
    row_start, row_stop : int
        The block of rows to compute (the whole grid is read as needed).
    bound : 2-D array like z, or of shape (0, 0)
        The highest height within reach of each cell (:func:`square_max`):
        cells not lower than it get ILM = 1 without computing. Empty: compute
        every cell. Only for the ILM modes.
    """
    rows, cols = z.shape
    ndir, nsamp = row_off.shape
    ftype = z.dtype.type
    zero = ftype(0.0)
    one = ftype(1.0)
    tolerance = ftype(HORIZON_TOLERANCE)
    skipping = bound.shape[0] > 0
    whole_rows = np.empty(0, dtype=z.dtype)
    for k in prange(row_stop - row_start):
        r = row_start + k
        z0 = z[r]
        total = np.zeros(cols, dtype=z.dtype)
        highest = np.empty(cols, dtype=z.dtype)
        sample = np.empty(cols, dtype=z.dtype)
        starts = np.empty(cols + 1, dtype=np.int64)
        stops = np.empty(cols + 1, dtype=np.int64)
        nseg = _segments(z0, bound[r] if skipping else whole_rows, starts, stops)
        for d in range(ndir):
            highest[:] = -np.inf  # highest earlier sample: its height (mode 0) or tan γ
            for i in range(nsamp):
                ro = row_off[d, i]
                co = col_off[d, i]
                ir = int(math.floor(ro))
                ic = int(math.floor(co))
                tr = ro - ir
                tc = co - ic
                rr = r + ir
                if rr < 0 or rr >= rows or (tr > 0 and rr + 1 >= rows):
                    continue  # outside the grid: contributes nothing, is no earlier level
                w = ftype(weights[i])
                dist = math.hypot(ro * dy[r], co * dx[r])
                dist2 = ftype(dist * dist)
                fdist = ftype(dist)
                wide = 1 if tc > 0 else 0
                for s in range(nseg):
                    c_start = max(starts[s], -ic)
                    c_stop = min(stops[s], cols - ic - wide)
                    if c_stop <= c_start:
                        continue
                    if tr > 0 or tc > 0:
                        _bilinear(z, rr, tr, tc, ic, c_start, c_stop, sample)
                        zi_row = sample[c_start:c_stop]
                    else:
                        # Slices, so the loop index is provably in range: no wraparound branch.
                        zi_row = z[rr, c_start + ic:c_stop + ic]
                    z0_row = z0[c_start:c_stop]
                    top_row = highest[c_start:c_stop]
                    sum_row = total[c_start:c_stop]
                    n = c_stop - c_start
                    # NaN (nodata) fails every comparison: it neither counts nor blocks.
                    # A level with no weight is only an earlier level for condition (b); the
                    # horizon products only need the highest elevation angle of every level.
                    if mode == 0 and w == zero:
                        for j in range(n):
                            zi = zi_row[j]
                            top = top_row[j]
                            top_row[j] = zi if zi > top else top
                    elif mode >= 2 or w == zero:
                        for j in range(n):
                            tangent = (zi_row[j] - z0_row[j]) / fdist
                            top = top_row[j]
                            top_row[j] = tangent if tangent > top else top
                    elif mode == 0:
                        for j in range(n):
                            zi = zi_row[j]
                            h0 = z0_row[j]
                            top = top_row[j]
                            dh = zi - h0
                            contribution = w * dh / np.sqrt(dh * dh + dist2)
                            # v(i) = 1 unless (a) z0 > zi or (b) zi below an earlier level.
                            visible = (zi >= h0) & (zi >= top)
                            sum_row[j] += contribution if visible else zero
                            top_row[j] = zi if zi > top else top
                    else:
                        for j in range(n):
                            zi = zi_row[j]
                            h0 = z0_row[j]
                            top = top_row[j]
                            dh = zi - h0
                            tangent = dh / fdist
                            contribution = w * dh / np.sqrt(dh * dh + dist2)
                            # ... or (b) zi below the horizon of the earlier levels (a level
                            # within the tolerance is on it: rounding must not cut up a slope).
                            visible = (zi >= h0) & (tangent >= top - tolerance * abs(top))
                            sum_row[j] += contribution if visible else zero
                            top_row[j] = tangent if tangent > top else top
            if mode == 2:
                for c in range(cols):
                    rise = highest[c] if highest[c] > zero else zero
                    total[c] += one - rise / np.sqrt(one + rise * rise)
            elif mode == 3:
                for c in range(cols):
                    if highest[c] > -np.inf:
                        total[c] += math.atan(highest[c])
        for c in range(cols):
            if math.isnan(z0[c]):
                out[r, c] = np.nan
            elif mode <= 1:
                out[r, c] = 1.0 - total[c] / ndir
            elif mode == 2:
                out[r, c] = total[c] / ndir
            else:
                out[r, c] = math.degrees(math.pi / 2 - total[c] / ndir)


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
