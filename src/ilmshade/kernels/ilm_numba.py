"""The numba parallel kernel of the Intensity Level Map (SPEC §2), the default backend.

Rows run in parallel; for each row, direction and level the inner loop runs
along the row over contiguous memory with no branches (selects only), so the
compiler vectorises it. Arithmetic is in the heights' own float type.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from . import jit


@jit.parallel
def ilm_rows(z, drows, dcols, weights, dy, dx, out, row_start, row_stop):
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
    """
    rows, cols = z.shape
    ndir = drows.shape[0]
    nlev = weights.shape[0]
    ftype = z.dtype.type
    for k in prange(row_stop - row_start):
        r = row_start + k
        z0 = z[r]
        total = np.zeros(cols, dtype=z.dtype)
        highest = np.empty(cols, dtype=z.dtype)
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
                c_start = max(0, -shift)
                c_stop = min(cols, cols - shift)
                zrow = z[rr]
                for c in range(c_start, c_stop):
                    zi = zrow[c + shift]
                    h0 = z0[c]
                    top = highest[c]
                    dh = zi - h0
                    contribution = w * dh / math.sqrt(dh * dh + dist2)
                    # v(i) = 1 unless (a) z0 > zi or (b) zi below an earlier level;
                    # NaN (nodata) fails every comparison, so it neither counts nor blocks.
                    visible = (zi >= h0) & (zi >= top)
                    total[c] += contribution if visible else ftype(0.0)
                    highest[c] = zi if zi > top else top
        for c in range(cols):
            if math.isnan(z0[c]):
                out[r, c] = np.nan
            else:
                out[r, c] = 1.0 - total[c] / ndir
