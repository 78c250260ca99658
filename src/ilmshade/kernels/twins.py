"""Whole-grid numpy twins of the compiled kernels: the same numbers, bit for bit, with nothing to compile.

Loading the compiled kernels costs about half a second in every process
(importing numba, reading its disk cache) and, the first time on a machine,
seconds of compiling. Below a few tens of millions of inner-loop steps that is
more than the work itself, so small jobs run these twins instead
(:mod:`ilmshade.kernels.choice` decides).

Each twin performs the compiled kernel's arithmetic, operation for
operation, in the same order and the same float types — IEEE addition,
multiplication, division and square root round the same in numpy as in the
compiled loops (which use no fast-math) — so the result does not depend on
which of the two ran (``tests/test_twins.py`` holds them to equality):

- :func:`rays`: :func:`~ilmshade.kernels.ilm_numba.ray_rows` (and so
  :func:`~ilmshade.kernels.ilm_numba.paired_rows`) for the two ILM modes;
- :func:`lambert`: :func:`~ilmshade.kernels.horn_numba.lambert_rows`, one
  light and Horn's gradient, gdaldem's edges;
- :func:`intensity_bytes`: :func:`~ilmshade.kernels.bytes_numba.intensity_bytes`;
- :func:`far_scale`: :func:`~ilmshade.kernels.overview_numba.far_scale_rows`;
- :func:`block_mean`: :func:`~ilmshade.kernels.overview_numba.block_means` (the same sums: down, then across);
- :func:`darkening_histogram`: :func:`~ilmshade.kernels.overview_numba.histogram_rows` (the same counts);
- :func:`add_stretched` and :func:`combine_lit`: :mod:`~ilmshade.kernels.combine_numba`, a look's
  scales added up and combined with the light.

The plain reference (:mod:`ilmshade.kernels.reference`) stays what it was:
the definition, in float64, written to be read rather than to match.
"""

from __future__ import annotations

import math

import numpy as np

from . import HORIZON_TOLERANCE, Mode

__all__ = ["TWIN_MODES", "rays", "lambert", "intensity_bytes", "far_scale", "block_mean", "darkening_histogram",
           "darkening", "add_stretched", "combine_lit"]

#: The ray modes :func:`rays` computes (the horizon products need ``atan``,
#: whose float32 rounding numpy and the compiled code do not share).
TWIN_MODES = (Mode.HEIGHT, Mode.ANGLE)

#: Rows :func:`lambert` shades at once: a dozen float64 temporaries of this many rows of a few
#: thousand cells stay in a core's cache (1000² cells: 0.044 s in one block, 0.020 s in these).
BLOCK_ROWS = 16


def _sample(padded: np.ndarray, pad: int, shape, ro: float, co: float) -> np.ndarray:
    """The heights ``ro`` rows and ``co`` columns on, as :func:`~.ilm_numba._bilinear` computes them.

    ``padded`` has ``pad`` NaN cells around the grid (and a row more below),
    so samples beyond the grid are NaN, as the kernel's padding.
    """
    rows, cols = shape
    ir, ic = math.floor(ro), math.floor(co)
    tr, tc = ro - ir, co - ic
    r0, c0 = pad + ir, pad + ic

    def at(dr: int, dc: int) -> np.ndarray:
        return padded[r0 + dr:r0 + dr + rows, c0 + dc:c0 + dc + cols]

    top = at(0, 0)
    wide = np.float64
    if tc > 0:
        # ``top + tc·(next − top)``: the difference in the heights' type, the rest in float64.
        line = (top.astype(wide) + tc * (at(0, 1) - top).astype(wide)).astype(top.dtype)
    else:
        line = top
    if tr > 0:
        low = at(1, 0)
        if tc > 0:
            below = low.astype(wide) + tc * (at(1, 1) - low).astype(wide)
            line = (line.astype(wide) + tr * (below - line.astype(wide))).astype(top.dtype)
        else:
            line = (line.astype(wide) + tr * (low - line).astype(wide)).astype(top.dtype)
    return line


def rays(z: np.ndarray, row_off: np.ndarray, col_off: np.ndarray, weights, dy, dx, mode: Mode) -> np.ndarray:
    """The ILM of ``z`` along the rays, as :func:`~ilmshade.kernels.ilm_numba.ray_rows` computes it.

    The arguments are the kernel's (validated heights, C-contiguous float32
    or float64; the plan's offsets and weights; a cell size per row), the
    result the same float32 grid, NaN where ``z`` is NaN.

    Examples
    --------
    >>> z = np.array([[1.0, 1, 1], [1, 0, 1], [1, 1, 1]], dtype=np.float32)
    >>> axes = np.array([[0.0], [1.0], [0.0], [-1.0]]), np.array([[1.0], [0.0], [-1.0], [0.0]])
    >>> round(float(rays(z, *axes, [1.0], np.ones(3), np.ones(3), Mode.HEIGHT)[1, 1]), 6)
    0.292893
    """
    mode = Mode(mode)
    if mode not in TWIN_MODES:
        raise ValueError(f"the numpy twins compute the ILM modes only; got {mode!r}")
    ftype = z.dtype.type
    rows, cols = z.shape
    ndir, nsamp = row_off.shape
    zero = ftype(0.0)
    tolerance = ftype(HORIZON_TOLERANCE)
    reach = int(np.ceil(max(np.abs(row_off).max(initial=0.0), np.abs(col_off).max(initial=0.0))))
    pad = reach + 1
    padded = np.full((rows + 2 * pad + 1, cols + 2 * pad), np.nan, dtype=z.dtype)
    padded[pad:pad + rows, pad:pad + cols] = z
    dy = np.asarray(dy, dtype=np.float64)
    dx = np.asarray(dx, dtype=np.float64)
    first = np.zeros(z.shape, dtype=z.dtype)  # the first half of the directions' sums
    second = np.zeros(z.shape, dtype=z.dtype)  # and the second's, added last (as the kernels do)
    with np.errstate(invalid="ignore", divide="ignore"):
        for d in range(ndir):
            sums = second if d >= ndir // 2 else first
            highest = np.full(z.shape, -np.inf, dtype=z.dtype)
            for i in range(nsamp):
                ro, co = float(row_off[d, i]), float(col_off[d, i])
                w = ftype(weights[i])
                dist = np.hypot(ro * dy, co * dx)[:, None]  # each row's own cell size
                zi = _sample(padded, pad, z.shape, ro, co)
                if mode is Mode.HEIGHT and w == zero:
                    np.copyto(highest, zi, where=zi > highest)
                    continue
                dh = zi - z
                # The angle rule multiplies by the inverse distance, as the kernel does.
                tangent = dh * (1.0 / dist).astype(z.dtype) if mode is Mode.ANGLE else None
                if w == zero:
                    np.copyto(highest, tangent, where=tangent > highest)
                    continue
                dist2 = (dist * dist).astype(z.dtype)
                contribution = w * dh / np.sqrt(dh * dh + dist2)
                if mode is Mode.HEIGHT:
                    visible = (zi >= z) & (zi >= highest)
                    np.copyto(highest, zi, where=zi > highest)
                else:
                    visible = (zi >= z) & (tangent >= highest - tolerance * np.abs(highest))
                    np.copyto(highest, tangent, where=tangent > highest)
                sums += np.where(visible, contribution, zero)
        value = 1.0 - (first + second).astype(np.float64) / ndir
    out = value.astype(np.float32)
    out[np.isnan(z)] = np.nan
    return out


def lambert(z: np.ndarray, dy, dx, lx: float, ly: float, lz: float, as_bytes: bool) -> np.ndarray:
    """``max(0, N·L)`` by Horn's gradient with gdaldem's edges, as :func:`~.horn_numba.lambert_rows`.

    float32 (NaN where ``z`` is NaN), or with ``as_bytes`` gdaldem's bytes.

    Examples
    --------
    >>> lambert(np.zeros((2, 2), dtype=np.float32), np.ones(2), np.ones(2), 0.0, 0.0, 1.0, True).tolist()
    [[255, 255], [255, 255]]
    """
    rows, cols = z.shape
    inv8dx = 1.0 / (8.0 * np.asarray(dx, dtype=np.float64)[:, None])
    inv8dy = 1.0 / (8.0 * np.asarray(dy, dtype=np.float64)[:, None])
    light = (lx, ly, lz)
    nan = np.isnan(z)
    if rows < 3 or cols < 3:
        from .windows import window_cells

        # float64, NaN neighbours holding the centre; the small grids' edge rules in one place.
        value = _intensity(*window_cells(z, "compute"), inv8dx, inv8dy, light)
    else:
        # The first and last rows' windows: the missing row extrapolated (2·u − v), the columns
        # beyond the sides the nearest. Interior windows never reach the padding.
        wide = z.astype(np.float64)
        padded = np.empty((rows + 2, cols + 2))
        padded[1:-1, 1:-1] = wide
        padded[0, 1:-1] = 2.0 * wide[0] - wide[1]
        padded[-1, 1:-1] = 2.0 * wide[-1] - wide[-2]
        padded[:, 0] = padded[:, 1]
        padded[:, -1] = padded[:, -2]
        value = np.empty((rows, cols))
        holes = nan.any()
        for r0 in range(0, rows, BLOCK_ROWS):  # blocks of rows whose temporaries stay in the cache
            r1 = min(rows, r0 + BLOCK_ROWS)
            cells = [padded[r0 + dr:r1 + dr, dc:dc + cols] for dr in range(3) for dc in range(3)]
            if holes:
                centre = cells[4]
                cells = [np.where(np.isnan(cell), centre, cell) if k != 4 else cell
                         for k, cell in enumerate(cells)]
            value[r0:r1] = _intensity(*cells, inv8dx[r0:r1], inv8dy[r0:r1], light)
        # The other rows' edge columns: the missing column extrapolated.
        middle = slice(1, rows - 1)
        for edge, inner in ((0, 1), (cols - 1, cols - 2)):
            column = wide[:, edge]
            beyond = 2.0 * column - wide[:, inner]
            near = wide[:, inner]
            west, east = (beyond, near) if edge == 0 else (near, beyond)
            strip = [west[:-2], column[:-2], east[:-2], west[1:-1], column[1:-1], east[1:-1],
                     west[2:], column[2:], east[2:]]
            centre = strip[4]
            strip = [np.where(np.isnan(cell), centre, cell) if k != 4 else cell for k, cell in enumerate(strip)]
            value[middle, edge] = _intensity(*strip, inv8dx[middle, 0], inv8dy[middle, 0], light)
    value[nan] = np.nan
    return _bytes_in_place(value) if as_bytes else value.astype(np.float32)


def _intensity(a, b, c, d, e, f, g, h, i, inv8dx, inv8dy, light) -> np.ndarray:
    """:func:`~.horn_numba._shade` of whole grids of windows (float64), in its order of operations.

    (Sums are regrouped only where IEEE addition commutes: ``c + 2f`` is ``2f + c``.)
    """
    lx, ly, lz = light
    with np.errstate(invalid="ignore", divide="ignore"):
        p = 2.0 * f
        p += c
        p += i
        west = 2.0 * d
        west += a
        west += g
        p -= west
        p *= inv8dx
        q = 2.0 * b
        q += a
        q += c
        south = 2.0 * h
        south += g
        south += i
        q -= south
        q *= inv8dy
        dot = p * lx
        np.subtract(lz, dot, out=dot)
        dot -= q * ly
        norm = p * p
        norm += 1.0
        q *= q
        norm += q
        np.sqrt(norm, out=norm)
        dot /= norm
    return np.clip(dot, 0.0, 1.0, out=dot)


def _bytes_in_place(v: np.ndarray) -> np.ndarray:
    """:func:`intensity_bytes` of float64 intensities already in [0, 1] or NaN, overwriting them."""
    nan = np.isnan(v)
    v *= 254.0
    v += 1.0
    np.rint(v, out=v)
    v[nan] = 0.0
    return v.astype(np.uint8)


def intensity_bytes(values: np.ndarray) -> np.ndarray:
    """``round(1 + 254·clip(v, 0, 1))``, 0 for NaN, as :func:`~.bytes_numba.encode` (any shape).

    Examples
    --------
    >>> intensity_bytes(np.array([0.0, 0.5, 1.0, np.nan])).tolist()
    [1, 128, 255, 0]
    """
    v = np.asarray(values).astype(np.float64)
    v = np.where(v < 0.0, 0.0, np.where(v > 1.0, 1.0, v))
    with np.errstate(invalid="ignore"):
        out = np.rint(1.0 + 254.0 * v)
    out[np.isnan(v)] = 0
    return out.astype(np.uint8)


def far_scale(far, rows, cols, near, heights, near_levels: float, scale: float) -> np.ndarray:
    """Twin of :func:`~ilmshade.kernels.overview_numba.far_scale`: the same arguments, the same numbers
    (the overview's rows interpolated along the columns first, then between the rows)."""
    rows_near, rows_far, rows_t = rows
    cols_near, cols_far, cols_t = cols
    used = np.union1d(rows_near, rows_far)  # the overview rows the cells lie between
    s = cols_t[None, :]
    q = 1.0 - s
    v0 = far[used][:, cols_near].astype(np.float64)
    v1 = far[used][:, cols_far].astype(np.float64)
    ok0, ok1 = v0 == v0, v1 == v1
    sums = np.where(ok0, q * v0, 0.0) + np.where(ok1, s * v1, 0.0)  # (used rows, cols)
    weights = np.where(ok0, q, 0.0) + np.where(ok1, s, 0.0)
    above, below = np.searchsorted(used, rows_near), np.searchsorted(used, rows_far)
    t = rows_t[:, None]
    u = 1.0 - t
    num = u * sums[above] + t * sums[below]
    den = u * weights[above] + t * weights[below]
    with np.errstate(invalid="ignore", divide="ignore"):
        total = num / den + float(near_levels) * (1.0 - near.astype(np.float64))
    level = 1.0 - total * (1.0 / float(scale))
    level = np.where(level < 0.0, 0.0, np.where(level > 1.0, 1.0, level))
    out = level.astype(np.float32)
    out[np.isnan(heights) | ~(den > 0.0)] = np.nan
    return out


def block_mean(heights, block: int) -> np.ndarray:
    """Twin of :func:`~ilmshade.kernels.overview_numba.block_mean`: each block's cells added column
    by column, down the block's rows, then those columns left to right."""
    heights = np.asarray(heights)
    rows, cols = heights.shape
    down = np.zeros((-(-rows // block), cols), dtype=np.float64)
    have = np.zeros(down.shape, dtype=np.float64)
    for a in range(block):
        part = heights[a::block].astype(np.float64)
        ok = part == part
        down[:part.shape[0]] += np.where(ok, part, 0.0)
        have[:part.shape[0]] += ok
    sums = np.zeros((down.shape[0], -(-cols // block)), dtype=np.float64)
    counts = np.zeros(sums.shape, dtype=np.float64)
    for b in range(block):
        sums[:, :-(-(cols - b) // block)] += down[:, b::block]
        counts[:, :-(-(cols - b) // block)] += have[:, b::block]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = sums / counts
    return np.where(counts > 0, mean, np.nan).astype(np.float32)


#: Cells of a level counted at a time by :func:`darkening_histogram` (small temporaries).
_HISTOGRAM_BLOCK = 1 << 18


def darkening_histogram(level, bins: int) -> np.ndarray:
    """Twin of :func:`~ilmshade.kernels.overview_numba.darkening_histogram`: counts of ``1 − level`` in
    ``bins`` equal bins of [0, 1], NaN left out (float32, exact: ``bins`` a power of two)."""
    flat = np.asarray(level).reshape(-1)
    counts = np.zeros(bins, dtype=np.int64)
    for start in range(0, flat.size, _HISTOGRAM_BLOCK):
        part = flat[start:start + _HISTOGRAM_BLOCK].astype(np.float32)
        part = part[~np.isnan(part)]
        part = np.float32(1.0) - part
        part *= np.float32(bins)
        index = np.clip(part, np.float32(0.0), np.float32(bins - 1)).astype(np.int32)
        counts += np.bincount(index, minlength=bins)
    return counts


def darkening(level: np.ndarray, stretched) -> np.ndarray:
    """``1 − level``, or stretched between ``stretched = (low, high)``: ``clip((1 − level − low) /
    (high − low), 0, 1)`` (float32, a new array; NaN stays NaN). The one place the stretch is
    written in numpy: :func:`ilmshade.contrast.stretch` is this, and the compiled darkening kernels
    do its operations in its order (:mod:`~ilmshade.kernels.combine_numba`)."""
    out = np.float32(1.0) - np.asarray(level, dtype=np.float32)
    if stretched is None:
        return out
    low, high = stretched
    out -= np.float32(low)
    out *= np.float32(1.0 / (high - low))
    return np.clip(out, np.float32(0.0), np.float32(1.0), out=out)


def add_stretched(total: np.ndarray, level: np.ndarray, stretched, weight: float) -> np.ndarray:
    """``total += weight · d`` in place (float32), ``d`` a scale's :func:`darkening`: the twin of
    :func:`~ilmshade.kernels.combine_numba.add_stretched` (a look's scales, added up)."""
    part = darkening(level, stretched)
    part *= np.float32(weight)
    total += part
    return total


def combine_lit(light: np.ndarray, level: np.ndarray, strength: float, stretched, ambient: float,
                lit_darkening: float) -> np.ndarray:
    """``I = (a + (1 − a)·I_L) × max(0, 1 − s·d·I_L^γ)`` in place on ``light`` (float32): the twin of
    :func:`~ilmshade.kernels.combine_numba.combine_lit`; ``d`` the :func:`darkening`."""
    dark = darkening(level, stretched)
    dark *= np.float32(strength)
    if lit_darkening != 0.0:
        dark *= np.power(light, np.float32(lit_darkening), dtype=np.float32)
    factor = np.float32(1.0) - dark
    np.maximum(factor, np.float32(0.0), out=factor)
    light *= np.float32(1.0 - ambient)
    light += np.float32(ambient)
    light *= factor
    return light
