"""Lambert with Horn's gradient as one numba parallel pass (the default path).

Same maths as :func:`ilmshade.kernels.horn.lambert_reference`, in float64 per
cell, without the numpy reference's nine shifted copies of the grid. The
interior of each row runs as a branch-free loop over slices (vectorised);
the first and last rows and columns take gdaldem's ``-compute_edges`` rule
(:func:`_edge_window`). :func:`lambert_rows` is the default (one light, Horn);
:func:`shade_rows` runs every light mode and gradient algorithm
(:func:`_value`, the codes of :data:`ilmshade.kernels.horn.MODE_CODES`).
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
def _extrapolated(u, v):
    """gdaldem's INTERPOL: the cell beyond ``u`` on the line from ``v``, 2·u − v (NaN if either is)."""
    return 2.0 * np.float64(u) - np.float64(v)


@jit.serial
def _edge_window(z, r, c):
    """The window a..i of an edge cell (r, c) by gdaldem's ``-compute_edges`` rule.

    First and last rows: the missing row extrapolated, the columns beyond the
    sides the nearest; other rows: the missing column extrapolated. A grid one
    cell across takes the nearest cell that way. NaN cells are left to :func:`_pick`.
    """
    rows, cols = z.shape
    w = max(c - 1, 0)
    e = min(c + 1, cols - 1)
    if rows >= 2 and (r == 0 or r == rows - 1):
        row = z[r]
        if r == 0:
            inner = z[1]
            south = z[1]
            n0, n1, n2 = _extrapolated(row[w], inner[w]), _extrapolated(row[c], inner[c]), \
                _extrapolated(row[e], inner[e])
            s0, s1, s2 = np.float64(south[w]), np.float64(south[c]), np.float64(south[e])
        else:
            inner = z[r - 1]
            north = z[r - 1]
            n0, n1, n2 = np.float64(north[w]), np.float64(north[c]), np.float64(north[e])
            s0, s1, s2 = _extrapolated(row[w], inner[w]), _extrapolated(row[c], inner[c]), \
                _extrapolated(row[e], inner[e])
        return (n0, n1, n2, np.float64(row[w]), np.float64(row[c]), np.float64(row[e]), s0, s1, s2)
    north = z[max(r - 1, 0)]
    row = z[r]
    south = z[min(r + 1, rows - 1)]
    n0, n1, n2 = np.float64(north[w]), np.float64(north[c]), np.float64(north[e])
    m0, m1, m2 = np.float64(row[w]), np.float64(row[c]), np.float64(row[e])
    s0, s1, s2 = np.float64(south[w]), np.float64(south[c]), np.float64(south[e])
    if cols >= 2 and c == 0:
        n0, m0, s0 = _extrapolated(north[0], north[1]), _extrapolated(row[0], row[1]), \
            _extrapolated(south[0], south[1])
    elif cols >= 2 and c == cols - 1:
        n2, m2, s2 = _extrapolated(north[c], north[c - 1]), _extrapolated(row[c], row[c - 1]), \
            _extrapolated(south[c], south[c - 1])
    return (n0, n1, n2, m0, m1, m2, s0, s1, s2)


@jit.serial
def _lambert_row(z, r, inv8dx, inv8dy, lx, ly, lz, line, as_bytes):
    """Row ``r`` of max(0, N·L) into ``line`` (float32, or bytes via :func:`bytes_numba.encode`)."""
    rows, cols = z.shape
    if r == 0 or r == rows - 1:  # gdaldem's edge rule on the whole row
        for c in range(cols):
            a, b, cc, d, e, f, g, h, i = _edge_window(z, r, c)
            v = _shade(a, b, cc, d, e, f, g, h, i, inv8dx, inv8dy, lx, ly, lz)
            line[c] = encode(v) if as_bytes else v
        return
    for c in (0, cols - 1):  # and on the edge columns
        a, b, cc, d, e, f, g, h, i = _edge_window(z, r, c)
        v = _shade(a, b, cc, d, e, f, g, h, i, inv8dx, inv8dy, lx, ly, lz)
        line[c] = encode(v) if as_bytes else v
    north, row, south = z[r - 1], z[r], z[r + 1]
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


def lambert(z, dy, dx, lx, ly, lz, as_bytes):
    """:func:`lambert_rows` into a new array: the registry's compiled form of Lambert (:mod:`.choice`).

    Takes and gives what :func:`ilmshade.kernels.twins.lambert` does.
    """
    from .jit import threads_for

    out = np.empty(z.shape, dtype=np.uint8 if as_bytes else np.float32)
    with threads_for(z.size * 16):  # a window costs about as much as 16 ILM steps
        lambert_rows(z, dy, dx, lx, ly, lz, out, as_bytes)
    return out


@jit.parallel
def lambert_rows(z, dy, dx, lx, ly, lz, out, as_bytes):
    """``out`` = max(0, N·L) of every cell of ``z``: float32 (NaN where z is NaN), or with
    ``as_bytes`` a uint8 ``out`` as gdaldem writes it (1 + 254·I rounded, 0 = nodata)."""
    rows = z.shape[0]
    for r in prange(rows):
        # One type for the row index: the parallel loop's own (unsigned) index would compile
        # _lambert_row and _edge_window a second time (1.5 s of a first run).
        _lambert_row(z, np.int64(r), 1.0 / (8.0 * dx[r]), 1.0 / (8.0 * dy[r]), lx, ly, lz, out[r], as_bytes)


#: gdaldem's cos(225°), the diagonal lights' share of cos(altitude) in multidirectional shading.
_DIAGONAL = -math.cos(math.radians(225.0))
#: 4/π², combined shading's normalisation of acos(N·L) · slope.
_COMBINED = 4.0 / (math.pi * math.pi)


@jit.serial
def _value(mode, algorithm, a, b, c, d, e, f, g, h, i, invx, invy, lx, ly, lz, cos_alt, igor_angle):
    """The intensity of one window in a light ``mode`` (0 single, 1 multidirectional, 2 combined,
    3 igor) by a gradient ``algorithm`` (0 Horn, 1 Zevenbergen–Thorne); NaN if e is NaN.

    ``invx``, ``invy``: 1 / (8·dx) for Horn, 1 / (2·dx) for Zevenbergen–Thorne.
    """
    a = _pick(a, e)
    b = _pick(b, e)
    c = _pick(c, e)
    d = _pick(d, e)
    f = _pick(f, e)
    g = _pick(g, e)
    h = _pick(h, e)
    i = _pick(i, e)
    if algorithm == 0:
        east = (c + 2.0 * f + i) - (a + 2.0 * d + g)
        north = (a + 2.0 * b + c) - (g + 2.0 * h + i)
    else:
        east = np.float64(f) - d
        north = np.float64(b) - h
    p = east * invx
    q = north * invy
    s = p * p + q * q
    root = math.sqrt(1.0 + s)
    if mode == 0:
        v = (lz - p * lx - q * ly) / root
    elif mode == 1:
        if s == 0.0:
            v = lz
        else:
            total = (0.5 * s + p * q) * max(0.0, lz + (p + q) * _DIAGONAL * cos_alt)
            total += p * p * max(0.0, lz + p * cos_alt)
            total += (0.5 * s - p * q) * max(0.0, lz + (p - q) * _DIAGONAL * cos_alt)
            total += q * q * max(0.0, lz - q * cos_alt)
            v = total / (2.0 * s * root)
    elif mode == 2:
        cosine = (lz - p * lx - q * ly) / root
        cosine = -1.0 if cosine < -1.0 else (1.0 if cosine > 1.0 else cosine)
        v = 1.0 - math.acos(cosine) * math.atan(math.sqrt(s)) * _COMBINED
    else:
        slope = math.degrees(math.atan(math.sqrt(s)))
        aspect = math.atan2(-north, -east)  # in (−π, π]: gdaldem's fmod by 2π leaves it
        if aspect < 0.0:
            aspect += 2.0 * math.pi
        diff = abs(aspect - igor_angle)
        if diff > math.pi:
            diff = 2.0 * math.pi - diff
        v = (255.0 * (1.0 - slope / 90.0 * (1.0 - diff / math.pi)) - 1.0) / 254.0
    v = 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)
    return np.nan if math.isnan(e) else v


@jit.serial
def _edge_value(z, r, c, mode, algorithm, invx, invy, lx, ly, lz, cos_alt, igor_angle, line, as_bytes):
    """``line[c]`` = :func:`_value` of the edge cell (r, c), its window by :func:`_edge_window`."""
    a, b, cc, d, e, f, g, h, i = _edge_window(z, r, c)
    v = _value(mode, algorithm, a, b, cc, d, e, f, g, h, i, invx, invy, lx, ly, lz, cos_alt, igor_angle)
    line[c] = encode(v) if as_bytes else v


@jit.parallel
def shade_rows(z, dy, dx, mode, algorithm, lx, ly, lz, cos_alt, igor_angle, out, as_bytes):
    """``out`` = the intensity of every cell of ``z`` in a light mode by a gradient algorithm
    (:func:`_value`), float32 (NaN where z is NaN) or, with ``as_bytes``, gdaldem's bytes."""
    rows, cols = z.shape
    k = 8.0 if algorithm == 0 else 2.0
    for i in prange(rows):
        r = np.int64(i)  # one type for the row index (see lambert_rows)
        invx = 1.0 / (k * dx[r])
        invy = 1.0 / (k * dy[r])
        line = out[r]
        if r == 0 or r == rows - 1:
            for c in range(cols):
                _edge_value(z, r, c, mode, algorithm, invx, invy, lx, ly, lz, cos_alt, igor_angle, line,
                            as_bytes)
            continue
        for c in (0, cols - 1):
            _edge_value(z, r, c, mode, algorithm, invx, invy, lx, ly, lz, cos_alt, igor_angle, line, as_bytes)
        north, row, south = z[r - 1], z[r], z[r + 1]
        for c in range(1, cols - 1):
            v = _value(mode, algorithm, north[c - 1], north[c], north[c + 1], row[c - 1], row[c],
                       row[c + 1], south[c - 1], south[c], south[c + 1], invx, invy, lx, ly, lz,
                       cos_alt, igor_angle)
            line[c] = encode(v) if as_bytes else v
