"""The plain numpy reference of the Intensity Level Map (SPEC §2).

Written to be obviously right rather than fast: one whole-grid array
operation per direction and level. Every other backend is tested against it.
"""

from __future__ import annotations

import numpy as np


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


def ilm_reference(z, steps, weights, dy, dx) -> np.ndarray:
    """Intensity Level Map by equations (2)–(5), whole-grid numpy operations.

    Parameters
    ----------
    z : ndarray, 2-D float
        Heights (already multiplied by z_factor); NaN is nodata.
    steps : sequence of (drow, dcol)
        One grid step per direction.
    weights : sequence of float
        w_1..w_L, positive, summing to 1.
    dy, dx : ndarray, shape (rows,)
        Cell size of every row, in the heights' units.

    Returns
    -------
    ndarray of float32
        ILM in [0, 1]; NaN where z is NaN.

    Examples
    --------
    A pit one unit deep in flat ground, one level in the four axis directions:
    every direction sees a rise of 1 over a distance of 1, sin θ = 1/√2.

    >>> z = np.array([[1.0, 1, 1], [1, 0, 1], [1, 1, 1]])
    >>> one = np.ones(3)
    >>> ilm = ilm_reference(z, [(0, 1), (1, 0), (0, -1), (-1, 0)], [1.0], one, one)
    >>> round(float(ilm[1, 1]), 6), round(1 - 2 ** -0.5, 6)
    (0.292893, 0.292893)
    """
    z = np.asarray(z, dtype=np.float64)
    dy = np.asarray(dy, dtype=np.float64)[:, None]
    dx = np.asarray(dx, dtype=np.float64)[:, None]
    total = np.zeros(z.shape, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        for drow, dcol in steps:
            unit = np.hypot(drow * dy, dcol * dx)  # distance of one step, test point's row
            highest = np.full(z.shape, -np.inf)  # highest earlier level with data
            for i, w in enumerate(weights, start=1):
                zi = shifted(z, i * drow, i * dcol)
                has_data = ~np.isnan(zi)
                dh = zi - z
                sin_theta = dh / np.sqrt(dh * dh + (i * unit) ** 2)
                # v(i) = 1 unless (a) z0 > zi or (b) zi is below an earlier level.
                visible = has_data & (zi >= z) & (zi >= highest)
                total += np.where(visible, w * sin_theta, 0.0)
                highest = np.where(has_data, np.fmax(highest, zi), highest)
    ilm = 1.0 - total / len(steps)
    ilm[np.isnan(z)] = np.nan
    return ilm.astype(np.float32)
