"""The nine window cells of every cell by gdaldem's edge rules: the 3×3 windows the gradients read.

Shared by the plain reference (:mod:`ilmshade.kernels.horn`) and the numpy
twin of the compiled Lambert kernel (:mod:`ilmshade.kernels.twins`); the
rules are described in :mod:`ilmshade.kernels.horn`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["window_cells"]


def window_cells(z: np.ndarray, edges: str = "compute") -> list[np.ndarray]:
    """The nine window cells ``a … i`` of every cell (see :mod:`ilmshade.kernels.horn`), as nine grids.

    Parameters
    ----------
    z : ndarray, 2-D
        Heights; NaN is nodata.
    edges : {"compute", "nodata", "nearest"}
        Window cells beyond the grid: extrapolated as ``gdaldem -compute_edges``
        ("compute", and "nodata", which blanks later), or the nearest cell.

    Returns
    -------
    list of 9 float64 ndarrays, each of ``z``'s shape
        ``[a, b, c, d, e, f, g, h, i]``; NaN cells of a valid centre hold the centre's height.
        With ``"nearest"`` they may be views of one array: read them, do not write.

    Examples
    --------
    The left column of the middle row of a plane rising 1 per column: the
    missing cell west of column 0 is extrapolated, 2·0 − 1 = −1.

    >>> z = np.tile(np.arange(4.0), (3, 1))
    >>> float(window_cells(z)[3][1, 0]), float(window_cells(z, "nearest")[3][1, 0])
    (-1.0, 0.0)
    """
    z = np.asarray(z, dtype=np.float64)
    rows, cols = z.shape
    padded = np.pad(z, 1, mode="edge")
    views = [padded[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols] for dr in (-1, 0, 1) for dc in (-1, 0, 1)]
    if edges == "nearest":
        # Nothing is written into the windows: views of one padded copy (the mesh's normals of a
        # 4000² terrain: 1.2 GB of copies otherwise), a filled copy only where nodata is.
        if not np.isnan(padded).any():
            return views
        return [np.where(np.isnan(cell), z, cell) for cell in views]
    cells = [view.copy() for view in views]
    if edges != "nearest":
        with np.errstate(invalid="ignore"):
            if rows >= 2:
                # First and last rows: the missing row, 2·u − v, at the (nearest) window columns.
                north = np.pad(2.0 * z[0] - z[1], 1, mode="edge")
                south = np.pad(2.0 * z[-1] - z[-2], 1, mode="edge")
                for dc in (-1, 0, 1):
                    cells[1 + dc][0] = north[1 + dc:1 + dc + cols]
                    cells[7 + dc][-1] = south[1 + dc:1 + dc + cols]
                middle = slice(1, rows - 1)
            else:
                middle = slice(0, 1)
            if cols >= 2:
                # The other rows: the missing column, 2·u − v, at the window's rows.
                west = np.pad(2.0 * z[:, 0] - z[:, 1], 1, mode="edge")
                east = np.pad(2.0 * z[:, -1] - z[:, -2], 1, mode="edge")
                for dr in (-1, 0, 1):
                    rows_of = slice(middle.start + 1 + dr, middle.stop + 1 + dr)
                    cells[3 * (dr + 1)][middle, 0] = west[rows_of]
                    cells[3 * (dr + 1) + 2][middle, -1] = east[rows_of]
    for cell in cells:
        missing = np.isnan(cell)
        if missing.any():
            np.copyto(cell, z, where=missing)
    return cells
