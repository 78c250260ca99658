"""Horn's 3×3 gradient and Lambertian shading on plain arrays (SPEC §3).

Arrays and scalars in, arrays out; no Heightmap, no validation (the public
layer, :mod:`ilmshade.lighting`, validates and converts units first).

The window around a cell is::

    a b c        row r-1 (north)
    d e f        row r
    g h i        row r+1 (south)

and Horn's gradient, as ``gdaldem hillshade`` computes it, is::

    dz/dx (east)  = ((c + 2f + i) - (a + 2d + g)) / (8·dx[r])
    dz/dy (north) = ((a + 2b + c) - (g + 2h + i)) / (8·dy[r])

Window cells outside the grid take the nearest in-grid cell (edge padding);
NaN window cells of a valid centre take the centre's height. The result is
NaN exactly where the centre is NaN.

:func:`horn_gradient` and :func:`lambert_from_gradient` are the plain numpy
reference; :func:`lambert_kernel` runs the numba kernel :func:`lambert_rows`,
which computes the same in one parallel pass without temporaries.
"""

from __future__ import annotations

import math

import numpy as np


def light_vector(azimuth: float, altitude: float) -> tuple[float, float, float]:
    """Unit vector towards the light, (east, north, up) components.

    Parameters
    ----------
    azimuth : float
        Degrees clockwise from north (up the raster).
    altitude : float
        Degrees above the horizon (90 = overhead).

    Returns
    -------
    (lx, ly, lz) : tuple of float

    Examples
    --------
    >>> [round(v, 6) for v in light_vector(90.0, 0.0)]
    [1.0, 0.0, 0.0]
    >>> light_vector(0.0, 90.0)[2]
    1.0
    """
    az = math.radians(azimuth)
    alt = math.radians(altitude)
    cos_alt = 0.0 if altitude == 90 else math.cos(alt)
    lz = 1.0 if altitude == 90 else math.sin(alt)
    return (math.sin(az) * cos_alt, math.cos(az) * cos_alt, lz)


def horn_gradient(z: np.ndarray, dy: np.ndarray, dx: np.ndarray):
    """Horn's gradient (dz/dx east, dz/dy north) of every cell.

    Parameters
    ----------
    z : ndarray, 2-D, float
        Heights, row 0 north; NaN is nodata.
    dy, dx : ndarray of float, shape (rows,)
        Cell size of each row in the heights' units.

    Returns
    -------
    p, q : ndarray of float64, same shape as ``z``
        dz/dx towards east and dz/dy towards north; NaN where ``z`` is NaN.

    Examples
    --------
    A plane rising 2 per cell towards the east, cells of 4:

    >>> z = np.tile(np.arange(3.0) * 2, (3, 1))
    >>> p, q = horn_gradient(z, np.full(3, 4.0), np.full(3, 4.0))
    >>> float(p[1, 1]), float(q[1, 1])
    (0.5, 0.0)
    """
    z = np.asarray(z, dtype=np.float64)
    rows, cols = z.shape
    padded = np.pad(z, 1, mode="edge")
    centre = z
    has_nan = bool(np.isnan(z).any())

    def window(dr: int, dc: int) -> np.ndarray:
        # dr, dc in {-1, 0, 1}: the neighbour at (r + dr, c + dc).
        w = padded[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols]
        if has_nan:
            w = np.where(np.isnan(w), centre, w)
        return w

    a, b, c = window(-1, -1), window(-1, 0), window(-1, 1)
    d, f = window(0, -1), window(0, 1)
    g, h, i = window(1, -1), window(1, 0), window(1, 1)
    east = (c + 2.0 * f + i) - (a + 2.0 * d + g)
    north = (a + 2.0 * b + c) - (g + 2.0 * h + i)
    dx8 = 8.0 * np.asarray(dx, dtype=np.float64)[:, None]
    dy8 = 8.0 * np.asarray(dy, dtype=np.float64)[:, None]
    p = east / dx8
    q = north / dy8
    if has_nan:
        nan = np.isnan(centre)
        p[nan] = np.nan
        q[nan] = np.nan
    return p, q


def lambert_from_gradient(p: np.ndarray, q: np.ndarray, light) -> np.ndarray:
    """``max(0, N·L)`` for surface gradients (p, q) and a unit light vector.

    The unit normal of ``z = p·x + q·y`` is ``(-p, -q, 1) / sqrt(1 + p² + q²)``.

    Parameters
    ----------
    p, q : ndarray of float
        dz/dx east and dz/dy north.
    light : (lx, ly, lz)
        Unit vector towards the light (see :func:`light_vector`).

    Returns
    -------
    ndarray of float32 in [0, 1], NaN where p or q is NaN.

    Examples
    --------
    >>> float(lambert_from_gradient(np.array(0.0), np.array(0.0), (0.0, 0.0, 1.0)))
    1.0
    """
    lx, ly, lz = light
    dot = (lz - p * lx - q * ly) / np.sqrt(1.0 + p * p + q * q)
    return np.clip(dot, 0.0, 1.0).astype(np.float32)


def lambert_kernel(z: np.ndarray, dy: np.ndarray, dx: np.ndarray,
                   azimuth: float, altitude: float, dtype=np.float32) -> np.ndarray:
    """Lambertian intensity ``max(0, N·L)`` of every cell (validated inputs).

    Parameters
    ----------
    z : ndarray, 2-D, float
        Heights (z_factor already applied); NaN is nodata.
    dy, dx : ndarray of float, shape (rows,)
        Cell size of each row.
    azimuth, altitude : float
        Light direction in degrees (see :func:`light_vector`).

    dtype : float32 or uint8
        float32 intensities, or the bytes gdaldem writes (1 + 254·I rounded,
        0 = nodata), computed in the same pass.

    Returns
    -------
    ndarray of float32 in [0, 1], NaN where ``z`` is NaN (or uint8, see ``dtype``).

    Examples
    --------
    >>> z = np.zeros((2, 2))
    >>> lambert_kernel(z, np.ones(2), np.ones(2), 315.0, 90.0, dtype=np.uint8).tolist()
    [[255, 255], [255, 255]]
    >>> lambert_kernel(z, np.ones(2), np.ones(2), 315.0, 90.0).tolist()
    [[1.0, 1.0], [1.0, 1.0]]
    """
    from .jit import threads_for

    out = np.empty(z.shape, dtype=dtype)
    lx, ly, lz = light_vector(azimuth, altitude)
    with threads_for(z.size * 16):  # a window costs about as much as 16 ILM steps
        _numba().lambert_rows(np.ascontiguousarray(z), np.ascontiguousarray(dy, dtype=np.float64),
                              np.ascontiguousarray(dx, dtype=np.float64), lx, ly, lz, out,
                              out.dtype == np.uint8)
    return out


def lambert_reference(z: np.ndarray, dy: np.ndarray, dx: np.ndarray,
                      azimuth: float, altitude: float) -> np.ndarray:
    """:func:`lambert_kernel` by the plain numpy reference (the tests' oracle).

    Examples
    --------
    >>> z = np.tile(np.arange(4.0), (3, 1))
    >>> k = lambert_kernel(z, np.ones(3), np.ones(3), 200.0, 30.0)
    >>> bool(np.allclose(k, lambert_reference(z, np.ones(3), np.ones(3), 200.0, 30.0), atol=1e-6))
    True
    """
    p, q = horn_gradient(z, dy, dx)
    return lambert_from_gradient(p, q, light_vector(azimuth, altitude))


def _numba():
    from . import horn_numba

    return horn_numba
