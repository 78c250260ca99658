"""The numba parallel ray kernels: the Intensity Level Map (SPEC §2, §6), the default backend.

One kernel, :func:`ray_rows`, walks the rays of every ILM variant — the
paper's grid levels, angle sectors with bilinear samples, sparse far levels,
the height and angle rules — and of the horizon products (sky-view factor,
positive openness).

Bands of rows run in parallel. Each band copies the rows it reads into a
buffer of its own (:func:`_band_buffer`), padded with NaN columns and laid out
flat, so the band's rows are one contiguous run of cells (and no copy of the
whole raster is made): for each band, direction and level the inner loop
runs over the whole band with no branches (selects only) and no Python error
checks, and the compiler vectorises it (AVX-512: 16 cells per instruction).
A sample that falls off the side of the grid reads the NaN padding, which
neither counts nor blocks — exactly like a sample outside the grid. The
loop's set-up is paid once per band rather than once per row, which is what
keeps small rasters as cheap per cell as large ones. Arithmetic is in the
heights' own float type.

The paper's grid rays on a raster with one cell size take :func:`paired_rows`
instead: opposite directions share their square roots and running maxima,
half the arithmetic, the same numbers bit for bit.

Cells that nothing within reach can occlude are skipped when that pays (the
paper's "reduce the test points", SPEC §6): a cell not lower than the highest
cell of the square of radius L around it has ILM = 1. :func:`square_max`
gives that bound, and the kernel leaves out runs of such cells.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from . import HORIZON_TOLERANCE, Mode, jit

#: Skipped runs shorter than this many cells are computed anyway: short gaps
#: would cost more in broken vector loops than they save.
MIN_SKIP_RUN = 16


@jit.serial
def _segments(z0, W, pad, cols, bound, r0, nrows, starts, stops):
    """Runs ``starts[k]:stops[k]`` of a run of rows' flat cells that need computing; returns how many.

    The run is ``nrows`` rows of ``W`` cells from row ``r0``: ``pad``
    padding cells either side of the row's ``cols`` cells, at ``z0[j]``,
    ``j = row·W + pad + col``. A cell needs computing unless it is padding,
    nodata or not lower than ``bound``; with an empty ``bound`` all its cells
    are one run. Gaps shorter than :data:`MIN_SKIP_RUN` are bridged.
    """
    if bound.shape[0] == 0:
        starts[0] = 0
        stops[0] = nrows * W
        return 1
    count = 0
    inside = False
    gap = 0
    for rr in range(nrows):
        heights = z0[rr * W + pad:rr * W + pad + cols]
        line = bound[r0 + rr]
        gap += pad
        for c in range(cols):
            if heights[c] < line[c]:  # NaN (nodata) is never lower
                j = rr * W + pad + c
                if not inside:
                    if count > 0 and gap < MIN_SKIP_RUN:
                        count -= 1  # bridge the short gap: the previous run goes on
                    else:
                        starts[count] = j
                    inside = True
                stops[count] = j + 1
            else:
                if inside:
                    count += 1
                    inside = False
                    gap = 0
                gap += 1
        if inside:
            count += 1
            inside = False
            gap = 0
        gap += pad
    return count


#: ``atan(u) ≈ u·Σ_k c_k·u^(2k)`` on [0, 1]: a least-squares fit at Chebyshev nodes with
#: Σ c_k = π/4 (so a 45° horizon is π/4 exactly, as ``math.atan(1)``), within 4.3e-8 rad of
#: the arctangent (2.4e-6°); :func:`_atan` reduces every argument to [0, 1].
ATAN_COEFFICIENTS = (0.9999994123916602, -0.33329990339033405, 0.19947023371300526, -0.13907714342117983,
                     0.096341055317198, -0.05574278659150064, 0.021713062322070396, -0.004005766943471087)


@jit.serial
def _atan(t):
    """The arctangent of ``t`` within 4.3e-8 rad (float64), without branches: the openness kernels' one.

    ``math.atan`` is a library call the compiler cannot vectorise, and it was
    nine tenths of positive openness's time; this vectorises. ``|t| > 1``
    takes ``π/2 − atan(1/|t|)``, then the sign; ±inf gives ±π/2.
    """
    a = abs(float(t))
    big = a > 1.0
    u = 1.0 / a if big else a
    u2 = u * u
    c = ATAN_COEFFICIENTS
    p = c[7]
    p = p * u2 + c[6]
    p = p * u2 + c[5]
    p = p * u2 + c[4]
    p = p * u2 + c[3]
    p = p * u2 + c[2]
    p = p * u2 + c[1]
    p = (p * u2 + c[0]) * u
    r = math.pi / 2 - p if big else p
    return -r if t < 0 else r


@jit.serial
def _bilinear(flat, at, W, tr, tc, n, line):
    """``line[j]`` = the heights at ``flat[at + j]`` moved ``tr`` rows and ``tc`` columns on.

    Bilinear interpolation, ``a + t·(b − a)``: exact where the cells it mixes
    are equal, NaN where a cell it mixes (with a weight above zero) is nodata
    or padding.
    """
    top = flat[at:at + n + 1]
    if tc > 0:
        for j in range(n):
            line[j] = top[j] + tc * (top[j + 1] - top[j])
    else:
        for j in range(n):
            line[j] = top[j]
    if tr > 0:
        low = flat[at + W:at + W + n + 1]
        if tc > 0:
            for j in range(n):
                below = low[j] + tc * (low[j + 1] - low[j])
                line[j] = line[j] + tr * (below - line[j])
        else:
            for j in range(n):
                line[j] = line[j] + tr * (low[j] - line[j])


@jit.serial
def _ilm_row(heights, first, second, ndir, line):
    """``line`` = the ILM of one row: 1 − (first + second) / D, NaN where the height is.

    ``first`` and ``second`` hold the sums over the first and the second half
    of the directions; both kernels finish their rows here, so they add them
    in the same order and agree bit for bit.
    """
    for c in range(line.shape[0]):
        value = 1.0 - (first[c] + second[c]) / ndir
        line[c] = np.nan if math.isnan(heights[c]) else value


def ray_rows(z, pad, row_off, col_off, weights, dy, dx, mode, out, row_start, row_stop, band,
             bound):
    """The ILM (or a horizon product) of rows ``row_start:row_stop`` into ``out``.

    Parameters
    ----------
    z : 2-D float32 or float64, C-contiguous
        Heights (after z_factor); NaN is nodata.
    pad : int
        At least the plan's reach + 1, so no sample leaves its row's padding
        (:func:`_band_buffer`).
    row_off, col_off : 2-D float64, (D, K)
        The k-th sample of direction d, in cells from the test point, in
        order of distance; fractional offsets are interpolated bilinearly,
        whole ones read the cell (the paper's grid levels).
    weights : 1-D float64, (K,)
        w_1..w_K (ILM modes).
    dy, dx : 1-D float64, one per row
        Cell size of every row.
    mode : int
        ``int(Mode)`` (:class:`ilmshade.kernels.Mode`; ``mode <= 1`` are the
        ILM modes; each mode runs a kernel of its own, :data:`RAY_ROWS`,
        compiled without the other modes' branches): 0 ILM by the height
        rule; 1 ILM by the angle rule; 2 sky-view factor; 3 positive openness,
        degrees; 4 both from one walk of the rays (see
        :func:`ilmshade.kernels.reference.rays_reference`, which this equals).
    out : 2-D float32, (rows, cols), or (2·rows, cols) for mode 4
        Receives the result; NaN where the height is NaN. Mode 4 writes the
        sky-view factor into rows ``0:rows`` and openness into
        ``rows:2·rows``, the very numbers of modes 2 and 3, bit for bit.
    row_start, row_stop : int
        The block of rows to compute (the whole grid is read as needed).
    band : int
        Rows per parallel task. The inner loops run over a band's rows as one
        flat run of cells, padding included, so their set-up is paid per band
        rather than per row; rows whose cell size differs from the row before
        start a run of their own.
    bound : 2-D array (rows, cols), or of shape (0, 0)
        The highest height within reach of each cell (:func:`square_max`):
        cells not lower than it get ILM = 1 without computing. Empty: compute
        every cell. Only for the ILM modes.
    """
    RAY_ROWS[mode](z, pad, row_off, col_off, weights, dy, dx, out, row_start, row_stop, band, bound)


def _ray_rows_for(mode: int):
    """The compiled :func:`ray_rows` of one ``mode``: its other modes' branches pruned at compile time.

    ``mode`` is a constant of the closure, so numba drops the branches of the
    other modes before LLVM sees them: the angle rule's kernel compiles in
    about half the time of one kernel for every mode (4.4 against 9.1 s here).
    Each has a name of its own, so each has its own entry in the disk cache.
    """

    def kernel(z, pad, row_off, col_off, weights, dy, dx, out, row_start, row_stop, band, bound):
        rows, cols = z.shape
        W = cols + 2 * pad
        ndir, nsamp = row_off.shape
        ftype = z.dtype.type
        zero = ftype(0.0)
        one = ftype(1.0)
        tolerance = ftype(HORIZON_TOLERANCE)
        nband = (row_stop - row_start + band - 1) // band
        for b in prange(nband):
            b0 = row_start + b * band
            b1 = min(row_stop, b0 + band)
            flat = _band_buffer(z, pad, b0, b1)
            size = (b1 - b0) * W
            total = np.zeros(size, dtype=z.dtype)
            # The ILM sums the first half of the directions here, the second in ``later``: the
            # order in which :func:`paired_rows` sums them, so the two agree bit for bit.
            # Mode 4 sums openness's angles there, beside the sky-view factor's terms in ``total``.
            later = np.zeros(size if mode <= 1 or mode == 4 else 0, dtype=z.dtype)
            highest = np.empty(size, dtype=z.dtype)
            sample = np.empty(size, dtype=z.dtype)
            starts = np.empty(size + 1, dtype=np.int64)
            stops = np.empty(size + 1, dtype=np.int64)
            r0 = b0
            while r0 < b1:
                # A run of rows with one cell size: its samples are at one distance.
                r1 = r0 + 1
                while r1 < b1 and dy[r1] == dy[r0] and dx[r1] == dx[r0]:
                    r1 += 1
                home = (r0 - b0 + pad) * W  # buffer index of the run's first cell (its row's padding)
                slot = (r0 - b0) * W  # the run's place in the band's scratch rows
                z0 = flat[home:home + (r1 - r0) * W]
                nseg = _segments(z0, W, pad, cols, bound, r0, r1 - r0, starts, stops)
                for d in range(ndir):
                    # The highest earlier sample: its height (mode 0) or its tan γ.
                    highest[slot:slot + (r1 - r0) * W] = -np.inf
                    for i in range(nsamp):
                        ro = row_off[d, i]
                        co = col_off[d, i]
                        ir = int(math.floor(ro))
                        ic = int(math.floor(co))
                        tr = ro - ir
                        tc = co - ic
                        # The rows whose sample is inside the grid; outside it a sample
                        # contributes nothing and is no earlier level. Columns outside
                        # read the NaN padding, which does neither.
                        ra = max(r0, -ir)
                        rb = min(r1, rows - ir - (1 if tr > 0 else 0))
                        if rb <= ra:
                            continue
                        lo = (ra - r0) * W
                        hi = (rb - r0) * W
                        w = ftype(weights[i])
                        dist = math.hypot(ro * dy[r0], co * dx[r0])
                        dist2 = ftype(dist * dist)
                        fdist = ftype(dist)
                        # The ILM's angle rule multiplies by the inverse distance (a division a
                        # step is a quarter of its time); the horizon products divide, as RVT does.
                        finv = ftype(1.0 / dist)
                        shift = ir * W + ic
                        for s in range(nseg):
                            j0 = max(starts[s], lo)
                            j1 = min(stops[s], hi)
                            if j1 <= j0:
                                continue
                            n = j1 - j0
                            if tr > 0 or tc > 0:
                                _bilinear(flat, home + j0 + shift, W, tr, tc, n, sample)
                                zi_row = sample[:n]
                            else:
                                # Slices, so the loop index is provably in range: no wraparound branch.
                                zi_row = flat[home + j0 + shift:home + j1 + shift]
                            z0_row = z0[j0:j1]
                            top_row = highest[slot + j0:slot + j1]
                            if mode <= 1 and d >= ndir // 2:
                                sum_row = later[slot + j0:slot + j1]
                            else:
                                sum_row = total[slot + j0:slot + j1]
                            # NaN (nodata, padding) fails every comparison: it neither counts nor
                            # blocks. A level with no weight is only an earlier level for condition
                            # (b); the horizon products only need the highest elevation angle.
                            if mode == 0 and w == zero:
                                for j in range(n):
                                    zi = zi_row[j]
                                    top = top_row[j]
                                    top_row[j] = zi if zi > top else top
                            elif mode >= 2:
                                for j in range(n):
                                    tangent = (zi_row[j] - z0_row[j]) / fdist
                                    top = top_row[j]
                                    top_row[j] = tangent if tangent > top else top
                            elif w == zero:
                                for j in range(n):
                                    tangent = (zi_row[j] - z0_row[j]) * finv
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
                                    tangent = dh * finv
                                    contribution = w * dh / np.sqrt(dh * dh + dist2)
                                    # ... or (b) zi below the horizon of the earlier levels (a level
                                    # within the tolerance is on it: rounding must not cut up a slope).
                                    visible = (zi >= h0) & (tangent >= top - tolerance * abs(top))
                                    sum_row[j] += contribution if visible else zero
                                    top_row[j] = tangent if tangent > top else top
                    # Over slices from 0, so the index needs no wraparound check and the loop vectorises.
                    tops = highest[slot:slot + (r1 - r0) * W]
                    acc = total[slot:slot + (r1 - r0) * W]
                    if mode == 2:
                        for j in range(tops.shape[0]):
                            rise = tops[j] if tops[j] > zero else zero
                            acc[j] += one - rise / np.sqrt(one + rise * rise)
                    elif mode == 3:
                        for j in range(tops.shape[0]):
                            # No sample (−inf): nothing added; selects only, so the loop vectorises.
                            acc[j] += ftype(_atan(tops[j])) if tops[j] > -np.inf else zero
                    elif mode == 4:
                        angles = later[slot:slot + (r1 - r0) * W]
                        for j in range(tops.shape[0]):
                            rise = tops[j] if tops[j] > zero else zero
                            acc[j] += one - rise / np.sqrt(one + rise * rise)
                        for j in range(tops.shape[0]):
                            angles[j] += ftype(_atan(tops[j])) if tops[j] > -np.inf else zero
                r0 = r1
            for r in range(b0, b1):
                heights = z[r]
                sums = total[(r - b0) * W + pad:(r - b0) * W + pad + cols]
                line = out[r]
                # One loop per mode, selects only: these vectorise too.
                if mode <= 1:
                    rest = later[(r - b0) * W + pad:(r - b0) * W + pad + cols]
                    _ilm_row(heights, sums, rest, ndir, line)
                elif mode == 2 or mode == 4:
                    for c in range(cols):
                        value = sums[c] / ndir
                        line[c] = np.nan if math.isnan(heights[c]) else value
                    if mode == 4:
                        angles = later[(r - b0) * W + pad:(r - b0) * W + pad + cols]
                        line = out[rows + r]
                        for c in range(cols):
                            value = math.degrees(math.pi / 2 - angles[c] / ndir)
                            line[c] = np.nan if math.isnan(heights[c]) else value
                else:
                    for c in range(cols):
                        value = math.degrees(math.pi / 2 - sums[c] / ndir)
                        line[c] = np.nan if math.isnan(heights[c]) else value

    kernel.__name__ = kernel.__qualname__ = f"ray_rows_{Mode(mode).name.lower()}"
    return jit.parallel(kernel)


# One compiled kernel per mode (each compiles on its first call, as every kernel here does).
ray_rows_height = _ray_rows_for(Mode.HEIGHT)
ray_rows_angle = _ray_rows_for(Mode.ANGLE)
ray_rows_sky_view = _ray_rows_for(Mode.SKY_VIEW)
ray_rows_openness = _ray_rows_for(Mode.OPENNESS)
ray_rows_horizons = _ray_rows_for(Mode.HORIZONS)

#: :func:`ray_rows`'s kernel of each mode, by ``int(Mode)``.
RAY_ROWS = {int(Mode.HEIGHT): ray_rows_height, int(Mode.ANGLE): ray_rows_angle,
            int(Mode.SKY_VIEW): ray_rows_sky_view, int(Mode.OPENNESS): ray_rows_openness,
            int(Mode.HORIZONS): ray_rows_horizons}


@jit.parallel
def paired_rows(z, pad, step_r, step_c, levels, weights, dy, dx, ndir, out, row_start, row_stop,
                band):
    """The height-rule ILM of rows ``row_start:row_stop``, two opposite directions per pass.

    For grid rays (whole steps, level k at k·step) with one cell size, the
    k-th level of cell A looking along ``step`` is B = A + k·step, and B's k-th
    level looking back is A. Both see the same |Δh| over the same distance,
    and both have the same earlier levels (the cells strictly between A and
    B), so one square root and one running maximum serve the two directions
    (SPEC §2's v(i) checked for each side):

    - A counts B if z_B ≥ z_A and z_B ≥ max(between);
    - B counts A if z_A ≥ z_B and z_A ≥ max(between).

    B-side terms of a band's cells come from cells A up to ``levels``
    steps before the band, so each band also walks that many rows above it:
    this pays where bands are tall next to the reach. Equal to
    :func:`ray_rows` (mode 0, no skipping) on every input it takes.

    Parameters
    ----------
    z, pad, out, row_start, row_stop, band
        As for :func:`ray_rows`.
    step_r, step_c : 1-D int64, one per pair
        The forward direction's step (row, column): a later cell in the
        band's flat buffer (step_r > 0, or step_r = 0 and step_c > 0).
    levels : int
        K: level k (1..K) is k steps out.
    weights : 1-D float64, (K,)
        w_k, the same along both directions.
    dy, dx : float
        The one cell size of every row.
    ndir : int
        D, twice the number of pairs.

    The terms are the very numbers :func:`ray_rows` computes (``|Δh|`` is
    its ``Δh`` on the side that counts) and are summed in its order —
    the first half of the directions, then the second — so the two kernels
    agree bit for bit.
    """
    rows, cols = z.shape
    W = cols + 2 * pad
    npair = step_r.shape[0]
    ftype = z.dtype.type
    zero = ftype(0.0)
    reach = 0
    for p in range(npair):
        reach = max(reach, step_r[p] * levels)
    nband = (row_stop - row_start + band - 1) // band
    for b in prange(nband):
        b0 = row_start + b * band
        b1 = min(row_stop, b0 + band)
        e0 = max(0, b0 - reach)  # scratch rows: the band, the rows above its B-sides, below its A-sides
        e1 = min(rows, b1 + reach)
        flat = _band_buffer(z, pad, b0, b1)
        size = (e1 - e0 + 1) * W  # + a row of slack: B of a row's last cells wraps into the next
        ahead = np.zeros(size, dtype=z.dtype)  # A-side sums: A looking along the step
        behind = np.zeros(size, dtype=z.dtype)  # B-side sums: B looking back
        between = np.empty(size, dtype=z.dtype)  # per A: the highest cell after A so far
        for p in range(npair):
            sr = step_r[p]
            shift = sr * W + step_c[p]
            a0 = max(0, b0 - sr * levels)  # the first row whose A reaches the band
            between[(a0 - e0) * W:(b1 - e0) * W] = -np.inf
            home = (e0 - b0 + pad) * W  # buffer index of scratch cell 0
            for k in range(1, levels + 1):
                # A's rows: B = A + k·step inside the grid (row-wise; columns read the NaN
                # padding); B-sides only matter from b0 - k·sr, A-sides from b0.
                hi = min(b1, rows - k * sr)
                mid = min(max(a0, b0 - k * sr), hi)
                if hi <= a0:
                    continue
                w = ftype(weights[k - 1])
                dist = math.hypot(float(k * sr) * dy, float(k * step_c[p]) * dx)
                dist2 = ftype(dist * dist)
                # Rows whose B is above the band: only the running maximum.
                lo_j = (a0 - e0) * W
                mid_j = (mid - e0) * W
                far = flat[home + lo_j + k * shift:home + mid_j + k * shift]
                top_row = between[lo_j:mid_j]
                for j in range(mid_j - lo_j):
                    zb = far[j]
                    top = top_row[j]
                    top_row[j] = zb if zb > top else top
                hi_j = (hi - e0) * W
                n = hi_j - mid_j
                near = flat[home + mid_j:home + hi_j]
                far = flat[home + mid_j + k * shift:home + hi_j + k * shift]
                top_row = between[mid_j:hi_j]
                sum_a = ahead[mid_j:hi_j]
                sum_b = behind[mid_j + k * shift:hi_j + k * shift]
                for j in range(n):
                    za = near[j]
                    zb = far[j]
                    top = top_row[j]
                    dh = zb - za
                    rise = w * abs(dh) / np.sqrt(dh * dh + dist2)
                    # NaN (nodata, padding) fails every comparison: it neither counts nor blocks.
                    sum_a[j] += rise if (zb >= za) & (zb >= top) else zero
                    sum_b[j] += rise if (za >= zb) & (za >= top) else zero
                    top_row[j] = zb if zb > top else top
        for r in range(b0, b1):
            at = (r - e0) * W + pad
            _ilm_row(z[r], ahead[at:at + cols], behind[at:at + cols], ndir, out[r])


@jit.serial
def _band_buffer(z, pad, b0, b1):
    """Rows ``b0 - pad`` to ``b1 + pad`` of ``z``, flat, with ``pad`` NaN cells either side of each.

    What the kernels read for the band of rows ``b0:b1``: every sample within
    ``pad - 1`` cells of the band, padding included, plus a row of slack for
    the samples of a row's last cells, which run on into the next row. Rows
    outside the grid are NaN. Grid row r is buffer row ``r - b0 + pad``.
    """
    rows, cols = z.shape
    W = cols + 2 * pad
    first = b0 - pad
    count = b1 - b0 + 2 * pad + 1
    buf = np.empty(count * W, dtype=z.dtype)
    # Plain loops: slice assignment compiles to numpy's broadcasting machinery, ten times the compile time.
    for i in range(count):
        line = buf[i * W:(i + 1) * W]
        r = first + i
        if 0 <= r < rows:
            heights = z[r]
            for j in range(pad):
                line[j] = np.nan
                line[pad + cols + j] = np.nan
            for c in range(cols):
                line[pad + c] = heights[c]
        else:
            for j in range(W):
                line[j] = np.nan
    return buf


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
