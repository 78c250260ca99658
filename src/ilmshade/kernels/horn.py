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

Zevenbergen and Thorne's (gdaldem's ``-alg ZevenbergenThorne``) takes the four
direct neighbours only: ``(f - d) / (2·dx[r])`` and ``(b - h) / (2·dy[r])``.

Edges (``edges="compute"``, as ``gdaldem -compute_edges``, read from GDAL's
``apps/gdaldem_lib.cpp``, ``GDALGeneric3x3Processing`` and ``INTERPOL``): a window
cell beyond the grid is extrapolated from the two cells before it, ``2·u − v``
(``u`` the edge cell, ``v`` the one inside it). On the first and last rows the
missing row is extrapolated, and the columns beyond the side edges take the
nearest column (so the four corners extrapolate the row only); on the other
rows the missing column is extrapolated. An extrapolation from a NaN cell is
NaN, and every NaN window cell of a valid centre then takes the centre's
height. A grid one cell wide takes the nearest cell across (gdaldem writes such
a grid as nodata). ``edges="nodata"`` (gdaldem without ``-compute_edges``)
computes the same and then blanks every cell whose window is not whole: the
edge ring and the neighbours of NaN cells. The result is NaN exactly where
the centre is NaN (and, with ``"nodata"``, where it is blanked).

The light modes (``mode``), as gdaldem's ``hillshade`` (``GDALHillshadeAlg``,
``GDALHillshadeMultiDirectionalAlg``, ``GDALHillshadeCombinedAlg``,
``GDALHillshadeIgorAlg``), with ``p``, ``q`` the gradient east and north,
``s = p² + q²`` and ``n(az) = (lz − p·lx(az) − q·ly(az)) / sqrt(1 + s)``:

- ``single``: ``max(0, n(azimuth))``.
- ``multidirectional`` (USGS, Mark 1992; the azimuth is not used):
  ``Σ w_k · max(0, n(k)) / (2·s)`` over ``k`` = 225°, 270°, 315°, 360° with
  ``w_225 = s/2 + p·q``, ``w_270 = p²``, ``w_315 = s/2 − p·q``, ``w_360 = q²``;
  ``sin(altitude)`` where the ground is flat.
- ``combined``: ``max(0, 1 − acos(n(azimuth)) · atan(sqrt(s)) · 4/π²)``.
- ``igor``: gdaldem writes ``255·S`` with ``S = 1 − slope/90° · (1 − Δ/π)``,
  ``Δ`` the angle between the aspect ``atan2(−north, −east)`` of the raw
  differences and ``3π/2 − azimuth``; the intensity is ``(255·S − 1) / 254``
  clipped to [0, 1], so that the one byte mapping ``1 + 254·I`` gives
  gdaldem's bytes.

Every mode's byte is then ``1 + 254·I`` rounded, as gdaldem's (its
multidirectional ``1 + 127·Σ…`` is the same number).

:func:`lambert_reference` (with :func:`window_cells`, :func:`gradient` and
:func:`intensity_from_gradient`) is the plain numpy reference;
:func:`lambert_kernel` runs the numba kernels of :mod:`.horn_numba`, which
compute the same in one parallel pass without temporaries.
:func:`horn_gradient` keeps the nearest-cell edges the 3-D mesh's normals use.
"""

from __future__ import annotations

import math

import numpy as np

from ..light import Light
from .windows import window_cells  # noqa: F401  (re-exported: part of the reference)


def light_vector(light: Light) -> tuple[float, float, float]:
    """Unit vector towards the light, (east, north, up) components.

    Parameters
    ----------
    light : Light
        Its azimuth (degrees clockwise from north, up the raster) and altitude
        (degrees above the horizon, 90 = overhead).

    Returns
    -------
    (lx, ly, lz) : tuple of float

    Examples
    --------
    >>> [round(v, 6) for v in light_vector(Light(90.0, 0.0))]
    [1.0, 0.0, 0.0]
    >>> light_vector(Light(0.0, 90.0))[2]
    1.0
    """
    az = math.radians(light.azimuth)
    alt = math.radians(light.altitude)
    cos_alt = 0.0 if light.altitude == 90 else math.cos(alt)
    lz = 1.0 if light.altitude == 90 else math.sin(alt)
    return (math.sin(az) * cos_alt, math.cos(az) * cos_alt, lz)


def horn_gradient(z: np.ndarray, dy: np.ndarray, dx: np.ndarray):
    """Horn's gradient (dz/dx east, dz/dy north) of every cell, edges by the nearest cell.

    Window cells outside the grid take the nearest in-grid cell (the 3-D
    mesh's normals, :mod:`ilmshade.render3d.mesh`); the shading's edges are
    gdaldem's, :func:`gradient`.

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
    return gradient(z, dy, dx, "horn", "nearest")


def incomplete_windows(z: np.ndarray) -> np.ndarray:
    """Where a cell's 3×3 window is not whole: the edge ring, NaN cells and their neighbours.

    The cells ``gdaldem hillshade`` writes as nodata without ``-compute_edges``.

    Examples
    --------
    >>> z = np.zeros((4, 5)); z[2, 2] = np.nan
    >>> incomplete_windows(z).astype(int).tolist()
    [[1, 1, 1, 1, 1], [1, 1, 1, 1, 1], [1, 1, 1, 1, 1], [1, 1, 1, 1, 1]]
    >>> incomplete_windows(np.zeros((3, 4))).astype(int).tolist()
    [[1, 1, 1, 1], [1, 0, 0, 1], [1, 1, 1, 1]]
    """
    nan = np.isnan(np.asarray(z))
    rows, cols = nan.shape
    out = np.ones(nan.shape, dtype=bool)
    if rows > 2 and cols > 2:
        out[1:-1, 1:-1] = False
        if nan.any():
            padded = np.pad(nan, 1)
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    out |= padded[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols]
    return out


def _differences(cells, algorithm: str):
    """The raw differences (east, north) of the window cells and their divisor (8 or 2)."""
    a, b, c, d, _, f, g, h, i = cells
    if algorithm == "zevenbergen-thorne":
        return f - d, b - h, 2.0
    return (c + 2.0 * f + i) - (a + 2.0 * d + g), (a + 2.0 * b + c) - (g + 2.0 * h + i), 8.0


def gradient(z: np.ndarray, dy: np.ndarray, dx: np.ndarray, algorithm: str = "horn",
             edges: str = "compute"):
    """The gradient (dz/dx east, dz/dy north) of every cell by Horn's or Zevenbergen–Thorne's window.

    Parameters
    ----------
    z : ndarray, 2-D, float
        Heights, row 0 north; NaN is nodata.
    dy, dx : ndarray of float, shape (rows,)
        Cell size of each row in the heights' units.
    algorithm : {"horn", "zevenbergen-thorne"}
    edges : {"compute", "nodata", "nearest"}
        See :func:`window_cells` (``"nodata"`` gives the same gradients as ``"compute"``).

    Returns
    -------
    p, q : ndarray of float64, same shape as ``z``; NaN where ``z`` is NaN.

    Examples
    --------
    >>> z = np.tile(np.arange(3.0) * 2, (3, 1))
    >>> p, q = gradient(z, np.full(3, 4.0), np.full(3, 4.0), "zevenbergen-thorne")
    >>> p.tolist()[1], float(q[1, 1])
    ([0.5, 0.5, 0.5], 0.0)
    """
    east, north, k = _differences(window_cells(z, edges), algorithm)
    p = east / (k * np.asarray(dx, dtype=np.float64)[:, None])
    q = north / (k * np.asarray(dy, dtype=np.float64)[:, None])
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


def _normalized_angle(angle):
    """gdaldem's ``NormalizeAngle``: ``angle`` mod 2π, in [0, 2π)."""
    angle = np.fmod(angle, 2.0 * math.pi)
    return np.where(angle < 0, angle + 2.0 * math.pi, angle)


def igor_reference_angle(light: Light) -> float:
    """The angle gdaldem's igor shading compares aspects with: ``3π/2 − azimuth``, in [0, 2π).

    Examples
    --------
    >>> round(igor_reference_angle(Light(azimuth=315.0)), 6) == round(math.radians(315.0), 6)
    True
    """
    return float(_normalized_angle(1.5 * math.pi - math.radians(light.azimuth)))


def intensity_from_gradient(p: np.ndarray, q: np.ndarray, light: Light,
                            aspect: np.ndarray | None = None) -> np.ndarray:
    """The intensity of the light's mode from the gradient (the module docstring's formulas).

    Parameters
    ----------
    p, q : ndarray of float
        dz/dx east and dz/dy north.
    light : Light
        Its mode (``"single"``, ``"multidirectional"``, ``"combined"``, ``"igor"``) and
        direction in degrees (multidirectional takes the altitude only; igor the azimuth
        only); its z-factor is not used (``p`` and ``q`` carry it).
    aspect : ndarray of float, optional
        For ``"igor"``: ``atan2(−north, −east)`` of the raw differences (gdaldem's aspect).

    Returns
    -------
    ndarray of float32 in [0, 1], NaN where p or q is NaN.

    Examples
    --------
    Flat ground: every mode but igor gives sin(altitude); igor gives 1.

    >>> zero = np.zeros(1)
    >>> [round(float(intensity_from_gradient(zero, zero, Light(315, 30, mode=m), zero)[0]), 6)
    ...  for m in ("single", "multidirectional", "combined", "igor")]
    [0.5, 0.5, 1.0, 1.0]
    """
    mode, altitude = light.mode, light.altitude
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if mode == "single":
        return lambert_from_gradient(p, q, light_vector(light))
    s = p * p + q * q
    root = np.sqrt(1.0 + s)
    with np.errstate(invalid="ignore", divide="ignore"):
        if mode == "multidirectional":
            _, _, lz = light_vector(light)  # the up component: the altitude's alone
            cos_alt = 0.0 if altitude == 90 else math.cos(math.radians(altitude))
            diagonal = -math.cos(math.radians(225.0)) * cos_alt
            lit = [np.maximum(0.0, lz + (p + q) * diagonal), np.maximum(0.0, lz + p * cos_alt),
                   np.maximum(0.0, lz + (p - q) * diagonal), np.maximum(0.0, lz - q * cos_alt)]
            weights = [0.5 * s + p * q, p * p, 0.5 * s - p * q, q * q]
            total = sum(w * v for w, v in zip(weights, lit))
            value = np.where(s == 0.0, lz, total / (2.0 * s * root))
        elif mode == "combined":
            lx, ly, lz = light_vector(light)
            cosine = np.clip((lz - p * lx - q * ly) / root, -1.0, 1.0)
            value = 1.0 - np.arccos(cosine) * np.arctan(np.sqrt(s)) * (4.0 / (math.pi * math.pi))
        elif mode == "igor":
            slope = np.degrees(np.arctan(np.sqrt(s)))
            difference = np.abs(_normalized_angle(aspect) - igor_reference_angle(light))
            difference = np.where(difference > math.pi, 2.0 * math.pi - difference, difference)
            shadowness = 1.0 - slope / 90.0 * (1.0 - difference / math.pi)
            value = (255.0 * shadowness - 1.0) / 254.0
        else:
            raise ValueError(f"unknown mode {mode!r}")
    return np.clip(value, 0.0, 1.0).astype(np.float32)


#: The kernels' numbers for the light modes and gradient algorithms.
MODE_CODES = {"single": 0, "multidirectional": 1, "combined": 2, "igor": 3}
ALGORITHM_CODES = {"horn": 0, "zevenbergen-thorne": 1}


def lambert_kernel(z: np.ndarray, dy: np.ndarray, dx: np.ndarray, light: Light,
                   dtype=np.float32) -> np.ndarray:
    """Lambertian intensity ``max(0, N·L)`` of every cell, or another light mode (validated inputs).

    Parameters
    ----------
    z : ndarray, 2-D, float
        Heights (z_factor already applied); NaN is nodata.
    dy, dx : ndarray of float, shape (rows,)
        Cell size of each row.
    light : Light
        The light's direction in degrees (see :func:`light_vector`), mode, gradient and
        edge rule; its z-factor is not applied (``z`` carries it).
    dtype : float32 or uint8
        float32 intensities, or the bytes gdaldem writes (1 + 254·I rounded,
        0 = nodata), computed in the same pass.
        Its mode (module docstring): "single" with Horn is the default numba pass
        :func:`~.horn_numba.lambert_rows` (or its numpy twin where the grid is small,
        :mod:`.choice`), the others :func:`~.horn_numba.shade_rows`. Its ``algorithm``
        is the gradient's window; its ``edges`` gdaldem's ``-compute_edges`` rule
        (``"compute"``) or its default (``"nodata"``: incomplete windows blanked).

    Returns
    -------
    ndarray of float32 in [0, 1], NaN where ``z`` is NaN (or uint8, see ``dtype``).

    Examples
    --------
    >>> z = np.zeros((2, 2))
    >>> lambert_kernel(z, np.ones(2), np.ones(2), Light(315.0, 90.0), dtype=np.uint8).tolist()
    [[255, 255], [255, 255]]
    >>> lambert_kernel(z, np.ones(2), np.ones(2), Light(315.0, 90.0)).tolist()
    [[1.0, 1.0], [1.0, 1.0]]
    >>> lambert_kernel(np.zeros((3, 3)), np.ones(3), np.ones(3), Light(315.0, 90.0, edges="nodata"), np.uint8).tolist()
    [[0, 0, 0], [0, 255, 0], [0, 0, 0]]
    """
    from . import choice

    as_bytes = np.dtype(dtype) == np.uint8
    z = np.ascontiguousarray(z)
    dy = np.ascontiguousarray(dy, dtype=np.float64)
    dx = np.ascontiguousarray(dx, dtype=np.float64)
    single = light.mode == "single" and light.algorithm == "horn"
    kind = choice.choose("lambert", z.size, twin=single)
    if kind == "reference":
        value = lambert_reference(z, dy, dx, light.replace(edges="compute"))
        from .twins import intensity_bytes

        out = intensity_bytes(value) if as_bytes else value.astype(np.float32)
    elif single:
        lx, ly, lz = light_vector(light)
        out = choice.form("lambert", kind)(z, dy, dx, lx, ly, lz, as_bytes)  # twin: the same numbers
    else:
        out = _compiled(z, dy, dx, light, as_bytes)
    if light.edges == "nodata":
        out[incomplete_windows(z)] = 0 if as_bytes else np.nan
    return out


def _compiled(z, dy, dx, light: Light, as_bytes: bool):
    """:func:`lambert_kernel` of gdaldem's other light modes and gradients by the numba kernel."""
    from .jit import threads_for

    altitude = light.altitude
    lx, ly, lz = light_vector(light)
    out = np.empty(z.shape, dtype=np.uint8 if as_bytes else np.float32)
    kernels = _numba()
    with threads_for(z.size * 16):  # a window costs about as much as 16 ILM steps
        cos_alt = 0.0 if altitude == 90 else math.cos(math.radians(altitude))
        kernels.shade_rows(z, dy, dx, MODE_CODES[light.mode], ALGORITHM_CODES[light.algorithm], lx, ly, lz,
                           cos_alt, igor_reference_angle(light), out, as_bytes)
    return out


def lambert_reference(z: np.ndarray, dy: np.ndarray, dx: np.ndarray, light: Light) -> np.ndarray:
    """:func:`lambert_kernel` by the plain numpy reference (the tests' oracle).

    Examples
    --------
    >>> z = np.tile(np.arange(4.0), (3, 1))
    >>> k = lambert_kernel(z, np.ones(3), np.ones(3), Light(200.0, 30.0))
    >>> bool(np.allclose(k, lambert_reference(z, np.ones(3), np.ones(3), Light(200.0, 30.0)), atol=1e-6))
    True
    """
    mode, edges = light.mode, light.edges
    cells = window_cells(z, edges)
    east, north, k = _differences(cells, light.algorithm)
    p = east / (k * np.asarray(dx, dtype=np.float64)[:, None])
    q = north / (k * np.asarray(dy, dtype=np.float64)[:, None])
    aspect = np.arctan2(-north, -east) if mode == "igor" else None
    out = intensity_from_gradient(p, q, light, aspect)
    out[np.isnan(np.asarray(z, dtype=np.float64))] = np.nan
    if edges == "nodata":
        out[incomplete_windows(z)] = np.nan
    return out


def _numba():
    from . import horn_numba

    return horn_numba
