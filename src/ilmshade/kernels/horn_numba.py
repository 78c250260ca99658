"""Lambert with Horn's gradient as one numba parallel pass (the default path).

Same maths as :func:`ilmshade.kernels.horn.lambert_reference`, in float64 per
cell, without the numpy reference's nine shifted copies of the grid. The
interior of each row runs as a branch-free loop over slices (vectorised);
the first and last column take the edge rule.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from . import jit
from .bytes_numba import encode


@jit.serial
def _pick(v, centre):
    return centre if math.isnan(v) else v


@jit.serial
def _shade(a, b, c, d, e, f, g, h, i, inv8dx, inv8dy, lx, ly, lz):
    """max(0, N·L) of one window (a..i as in :mod:`ilmshade.kernels.horn`); NaN if e is NaN."""
    a = _pick(a, e)
    b = _pick(b, e)
    c = _pick(c, e)
    d = _pick(d, e)
    f = _pick(f, e)
    g = _pick(g, e)
    h = _pick(h, e)
    i = _pick(i, e)
    p = ((c + 2.0 * f + i) - (a + 2.0 * d + g)) * inv8dx
    q = ((a + 2.0 * b + c) - (g + 2.0 * h + i)) * inv8dy
    dot = (lz - p * lx - q * ly) / math.sqrt(1.0 + p * p + q * q)
    dot = 0.0 if dot < 0.0 else (1.0 if dot > 1.0 else dot)
    return np.nan if math.isnan(e) else dot


@jit.serial
def _lambert_row(north, row, south, inv8dx, inv8dy, lx, ly, lz, line, as_bytes):
    """One row of max(0, N·L) into ``line`` (float32, or bytes via :func:`bytes_numba.encode`)."""
    cols = row.shape[0]
    for c in (0, cols - 1):  # edge columns: the nearest in-grid cell stands in
        w = max(c - 1, 0)
        e = min(c + 1, cols - 1)
        v = _shade(north[w], north[c], north[e], row[w], row[c], row[e],
                   south[w], south[c], south[e], inv8dx, inv8dy, lx, ly, lz)
        line[c] = encode(v) if as_bytes else v
    if cols > 2:
        n = cols - 2
        nw, nc, ne = north[0:n], north[1:n + 1], north[2:n + 2]
        rw, rc, re_ = row[0:n], row[1:n + 1], row[2:n + 2]
        sw, sc, se = south[0:n], south[1:n + 1], south[2:n + 2]
        inner = line[1:n + 1]
        for j in range(n):
            v = _shade(nw[j], nc[j], ne[j], rw[j], rc[j], re_[j],
                       sw[j], sc[j], se[j], inv8dx, inv8dy, lx, ly, lz)
            inner[j] = encode(v) if as_bytes else v


@jit.parallel
def lambert_rows(z, dy, dx, lx, ly, lz, out, as_bytes):
    """``out`` = max(0, N·L) of every cell of ``z``: float32 (NaN where z is NaN), or with
    ``as_bytes`` a uint8 ``out`` as gdaldem writes it (1 + 254·I rounded, 0 = nodata)."""
    rows = z.shape[0]
    for r in prange(rows):
        _lambert_row(z[max(r - 1, 0)], z[r], z[min(r + 1, rows - 1)], 1.0 / (8.0 * dx[r]),
                     1.0 / (8.0 * dy[r]), lx, ly, lz, out[r], as_bytes)
