"""The plain numpy reference of the ray kernels: the ILM (SPEC §2, §6) and horizon products.

Written to be obviously right rather than fast: one whole-grid array
operation per direction and sample. Every other backend is tested against it.
"""

from __future__ import annotations

import math

import numpy as np

from . import HORIZON_TOLERANCE, Mode

#: What :func:`rays_reference` computes: the ILM by the height rule (the paper)
#: or the angle (horizon) rule, the sky-view factor, or positive openness.
MODES = {Mode.HEIGHT: "ilm-height", Mode.ANGLE: "ilm-angle", Mode.SKY_VIEW: "sky-view factor",
         Mode.OPENNESS: "positive openness", Mode.HORIZONS: "sky-view factor and positive openness"}


def shifted(z: np.ndarray, drow: int, dcol: int) -> np.ndarray:
    """``out[r, c] = z[r + drow, c + dcol]``, NaN where that falls outside the grid.

    Examples
    --------
    >>> shifted(np.array([[1.0, 2.0, 3.0]]), 0, 1).tolist()
    [[2.0, 3.0, nan]]
    """
    rows, cols = z.shape
    out = np.full(z.shape, np.nan, dtype=np.float64)
    r0, r1 = max(0, -drow), min(rows, rows - drow)
    c0, c1 = max(0, -dcol), min(cols, cols - dcol)
    if r0 < r1 and c0 < c1:
        out[r0:r1, c0:c1] = z[r0 + drow:r1 + drow, c0 + dcol:c1 + dcol]
    return out


def sampled(z: np.ndarray, row_off: float, col_off: float) -> np.ndarray:
    """``out[r, c]`` = z at ``(r + row_off, c + col_off)``, interpolated bilinearly.

    NaN where that point is outside the hull of the cell centres, or where a
    cell it is interpolated from (with a weight above zero) is nodata. A whole
    offset reads the cell itself, exactly.

    Examples
    --------
    >>> z = np.array([[0.0, 10.0], [20.0, 30.0]])
    >>> float(sampled(z, 0.5, 0.25)[0, 0]), sampled(z, 0, 1).tolist()
    (12.5, [[10.0, nan], [30.0, nan]])
    """
    ir, ic = math.floor(row_off), math.floor(col_off)
    tr, tc = row_off - ir, col_off - ic
    a = shifted(z, ir, ic)
    if tc > 0:
        a = a + tc * (shifted(z, ir, ic + 1) - a)
    if tr > 0:
        b = shifted(z, ir + 1, ic)
        if tc > 0:
            b = b + tc * (shifted(z, ir + 1, ic + 1) - b)
        a = a + tr * (b - a)
    return a


def rays_reference(z, row_off, col_off, weights, dy, dx, mode: int = Mode.HEIGHT) -> np.ndarray:
    """The ILM or a horizon product along the given rays, whole-grid numpy operations.

    Parameters
    ----------
    z : ndarray, 2-D float
        Heights (already multiplied by z_factor); NaN is nodata.
    row_off, col_off : ndarray, shape (D, K)
        The k-th sample of direction d, in cells from the test point, in
        order of distance along the ray.
    weights : sequence of float, length K
        w_1..w_K, positive, summing to 1 (ILM modes).
    dy, dx : ndarray, shape (rows,)
        Cell size of every row, in the heights' units; a sample's distance is
        ``hypot(row_off·dy, col_off·dx)`` with the test point's row's sizes.
    mode : Mode or int
        :class:`~ilmshade.kernels.Mode`. 0 (``HEIGHT``): ILM, v(i) by the
        height rule (SPEC §2); 1 (``ANGLE``): ILM by the angle rule (a
        sample counts when not below the highest elevation angle of the earlier samples, within a relative tolerance of
        :data:`HORIZON_TOLERANCE` on its tangent); 2: sky-view factor, ``1 − mean_d sin(max(γ_d, 0))``
        with γ_d the horizon angle (the highest elevation angle of the
        samples); 3: positive openness in degrees, ``90 − mean_d γ_d``; 4: both,
        stacked (``[0]`` the sky-view factor, ``[1]`` openness). A
        direction with no sample in the grid has γ_d = 0.

    Returns
    -------
    ndarray of float32, z's shape ((2, rows, cols) for mode 4); NaN where z is NaN.

    Examples
    --------
    A pit one unit deep in flat ground, one level in the four axis directions:
    every direction sees a rise of 1 over a distance of 1, sin θ = 1/√2.

    >>> z = np.array([[1.0, 1, 1], [1, 0, 1], [1, 1, 1]])
    >>> one = np.ones(3)
    >>> axes = np.array([[0.0], [1.0], [0.0], [-1.0]]), np.array([[1.0], [0.0], [-1.0], [0.0]])
    >>> ilm = rays_reference(z, *axes, [1.0], one, one)
    >>> round(float(ilm[1, 1]), 6), round(1 - 2 ** -0.5, 6)
    (0.292893, 0.292893)
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {[int(m) for m in MODES]}; got {mode!r}")
    mode = Mode(mode)
    z = np.asarray(z, dtype=np.float64)
    row_off = np.asarray(row_off, dtype=np.float64)
    col_off = np.asarray(col_off, dtype=np.float64)
    dy = np.asarray(dy, dtype=np.float64)[:, None]
    dx = np.asarray(dx, dtype=np.float64)[:, None]
    directions, samples = row_off.shape
    total = np.zeros(z.shape, dtype=np.float64)
    angles = np.zeros(z.shape, dtype=np.float64)  # mode 4: openness's sum beside the sky-view factor's
    with np.errstate(invalid="ignore", divide="ignore"):
        for d in range(directions):
            highest = np.full(z.shape, -np.inf)  # highest earlier sample: height, or tan γ
            for k in range(samples):
                zi = sampled(z, row_off[d, k], col_off[d, k])
                has_data = ~np.isnan(zi)
                dh = zi - z
                dist = np.hypot(row_off[d, k] * dy, col_off[d, k] * dx)  # test point's row
                tangent = dh / dist
                if mode is Mode.HEIGHT:
                    # v(i) = 1 unless (a) z0 > zi or (b) zi is below an earlier level.
                    visible = has_data & (zi >= z) & (zi >= highest)
                    highest = np.where(has_data, np.fmax(highest, zi), highest)
                elif mode is Mode.ANGLE:
                    # ... or (b) zi is below the horizon of the earlier levels (within a
                    # tolerance: the levels of a uniform slope are tied).
                    visible = (has_data & (zi >= z)
                               & (tangent >= highest - HORIZON_TOLERANCE * np.abs(highest)))
                if mode.is_ilm:
                    sin_theta = dh / np.sqrt(dh * dh + dist * dist)
                    total += np.where(visible, weights[k] * sin_theta, 0.0)
                if mode is not Mode.HEIGHT:
                    highest = np.where(has_data, np.fmax(highest, tangent), highest)
            if mode in (Mode.SKY_VIEW, Mode.HORIZONS):
                rise = np.maximum(highest, 0.0)
                total += 1.0 - rise / np.sqrt(1.0 + rise * rise)  # 1 − sin(max(γ, 0))
            if mode in (Mode.OPENNESS, Mode.HORIZONS):
                angles += np.where(np.isneginf(highest), 0.0, np.arctan(highest))
    if mode is Mode.HORIZONS:
        svf, opn = total / directions, np.degrees(np.pi / 2 - angles / directions)
        svf[np.isnan(z)] = opn[np.isnan(z)] = np.nan
        return np.stack([svf, opn]).astype(np.float32)
    if mode.is_ilm:
        result = 1.0 - total / directions
    elif mode is Mode.SKY_VIEW:
        result = total / directions
    else:
        result = np.degrees(np.pi / 2 - angles / directions)
    result[np.isnan(z)] = np.nan
    return result.astype(np.float32)

