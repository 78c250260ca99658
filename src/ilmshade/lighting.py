"""Lambertian light and its combination with the ILM (SPEC §3, §4).

- :func:`lambert` — ``I_L = max(0, N·L̂)`` with Horn's normals, as ``gdaldem hillshade``.
- :func:`combine` — ``I = I_L × (1 − s·(1 − ILM))``; ``s = 1`` is the paper's ``I_L × ILM``.
- :func:`shade` — Lambert × ILM of a heightmap in one call.
- :func:`shade_color` — a colour per cell (flat, or a ramp by height, :mod:`ilmshade.color`)
  times :func:`shade`.
- :func:`scaled_level` — the darkening of a look with scale weights (:mod:`ilmshade.looks`):
  every scale's ILM stretched over its own range, weighted.

The maths on plain arrays lives in :mod:`ilmshade.kernels.horn`; this module
validates and reads cell sizes (:func:`ilmshade.terrain.as_grid`), on numpy
arrays and Heightmaps. The functions of the same names in :mod:`ilmshade`
(:mod:`ilmshade.api`) take dask arrays and xarray DataArrays too.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .arrays import refuse_lazy
from .color import ColorRamp, resolve_color
from .contrast import auto_range, check_contrast, resolve_contrast, stretch
from .light import Light
from .looks import look_arguments
from .overview import check_overview
from .params import IlmParams, resolve_params
from .terrain import Heightmap, as_grid, float_heights
from .validation import check_altitude, check_azimuth, check_strength

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "lambert",
    "lambert_bytes",
    "combine",
    "shade",
    "shade_color",
    "colored",
    "scaled_level",
    "check_scale_weights",
]


# --------------------------------------------------------------------------------------------
# Lambert, combination, shading
# --------------------------------------------------------------------------------------------

def lambert(z: ArrayLike | Heightmap, azimuth: float = 315.0, altitude: float = 45.0,
            cellsize: float | tuple[ArrayLike, ArrayLike] | None = None, z_factor: float = 1.0, *,
            mode: str = "single", algorithm: str = "horn", edges: str = "compute") -> np.ndarray:
    """Lambertian intensity ``I_L = max(0, N·L̂)`` of every cell (SPEC §3, equation 1).

    N is the unit surface normal from Horn's 3×3 gradient, exactly as
    ``gdaldem hillshade`` computes it; row ``r`` uses its own cell size
    ``dy[r]``, ``dx[r]`` (geographic rasters have one per row). The byte
    image ``intensity_to_byte(lambert(...))`` matches ``gdaldem hillshade
    -compute_edges`` with the same mode and algorithm to within one level on
    every cell, edges and neighbours of nodata included.

    Edge cells (``edges="compute"``, gdaldem's ``-compute_edges``): a window
    cell beyond the grid is extrapolated linearly (``2·u − v``) from the two
    cells before it. Nodata: a NaN window cell of a valid cell, or an
    extrapolation from one, is replaced by that cell's own height, so cells
    next to holes are still shaded; NaN cells stay NaN. ``edges="nodata"``
    is gdaldem's default: the edge ring and every neighbour of a NaN cell are
    NaN. (The rule in full: :mod:`ilmshade.kernels.horn`.)

    Parameters
    ----------
    z : ndarray or Heightmap
        Heights, 2-D, row 0 north; NaN is nodata.
    azimuth : float
        Direction the light comes from, degrees clockwise from north (up the
        raster); default 315 (north-west). Any finite number.
    altitude : float
        Light elevation in degrees above the horizon, in [0, 90]; 90 is
        overhead (the paper's "light from above"); default 45.
    cellsize : float, (dy, dx) or per-row arrays, optional
        Cell size in height units; default the Heightmap's, or 1.
    z_factor : float
        Vertical exaggeration applied to the heights first (default 1).
    mode : {"single", "multidirectional", "combined", "igor"}
        The light, as gdaldem hillshade's: one light (default); four lights
        from 225°, 270°, 315° and 360° weighted by the aspect
        (``-multidirectional``, the azimuth is not used); the light times the
        slope's darkening (``-combined``); igor's slope-and-aspect shading
        (``-igor``, the altitude is not used). The formulas:
        :mod:`ilmshade.kernels.horn`.
    algorithm : {"horn", "zevenbergen-thorne"}
        The gradient: Horn's 3×3 window (default) or Zevenbergen and Thorne's
        four neighbours (gdaldem's ``-alg``).
    edges : {"compute", "nodata"}
        Edge cells and neighbours of nodata computed as ``gdaldem
        -compute_edges`` (default), or NaN as gdaldem's default.

    Returns
    -------
    ndarray of float32, same shape as ``z``
        Intensity in [0, 1]; NaN where ``z`` is NaN.

    Raises
    ------
    ValueError
        Azimuth not finite, altitude outside [0, 90], bad cell size or z_factor, unknown mode,
        algorithm or edges.

    Examples
    --------
    A plane rising 1 m per 1 m cell towards the east (a 45° slope facing
    west), lit from the west 45° up: the light hits it square on.

    >>> import numpy as np
    >>> z = np.tile(np.arange(4.0), (3, 1))
    >>> round(float(lambert(z, azimuth=270, altitude=45)[1, 1]), 6)
    1.0
    >>> float(lambert(z, azimuth=90, altitude=45)[1, 1])   # lit from behind
    0.0
    >>> lambert(np.zeros((2, 2)), altitude=90).tolist()
    [[1.0, 1.0], [1.0, 1.0]]
    >>> round(float(lambert(z, altitude=45, mode="multidirectional")[1, 1]), 4)   # four lights
    0.9268
    >>> lambert(z, altitude=90, edges="nodata")[:, 0].tolist()
    [nan, nan, nan]

    """
    refuse_lazy(z, "lambert")
    light = Light(azimuth, altitude, mode=mode, algorithm=algorithm, edges=edges)  # z: in the heights
    heights, dy, dx = as_grid(z, cellsize, z_factor)
    from .kernels.horn import lambert_kernel

    return lambert_kernel(heights, dy, dx, light)


def lambert_bytes(z: ArrayLike | Heightmap, azimuth: float = 315.0, altitude: float = 45.0,
                  cellsize: float | tuple[ArrayLike, ArrayLike] | None = None,
                  z_factor: float = 1.0, *, mode: str = "single", algorithm: str = "horn",
                  edges: str = "compute") -> np.ndarray:
    """:func:`lambert` encoded as ``gdaldem hillshade`` writes it, in one pass.

    Equal to ``intensity_to_byte(lambert(...))`` (1 + 254·I rounded, 0 =
    nodata) without the float intermediate: a quarter of the memory.

    Parameters
    ----------
    z, azimuth, altitude, cellsize, z_factor, mode, algorithm, edges
        As :func:`lambert`.

    Returns
    -------
    ndarray of uint8

    Examples
    --------
    >>> import numpy as np
    >>> lambert_bytes(np.zeros((1, 2)), altitude=90).tolist()
    [[255, 255]]
    """
    refuse_lazy(z, "lambert_bytes")
    light = Light(azimuth, altitude, mode=mode, algorithm=algorithm, edges=edges)  # z: in the heights
    heights, dy, dx = as_grid(z, cellsize, z_factor)
    from .kernels.horn import lambert_kernel

    return lambert_kernel(heights, dy, dx, light, dtype=np.uint8)


def combine(lambert: ArrayLike, ilm: ArrayLike, strength: float = 1.0,
            contrast: str | Sequence[float] = "none") -> np.ndarray:
    """Lambertian light times the ILM: ``I = I_L × max(0, 1 − s·d)`` (SPEC §4, equation 6).

    ``d`` is the darkening ``1 − ILM``, or with a contrast stretch
    ``clip((1 − ILM − low) / (high − low), 0, 1)`` (:mod:`ilmshade.contrast`).

    Parameters
    ----------
    lambert : array_like of float
        Lambertian intensity ``I_L`` in [0, 1] (from :func:`lambert`).
    ilm : array_like of float
        Intensity Level Map in [0, 1], same shape.
    strength : float
        ``s`` ≥ 0: 0 gives ``I_L`` unchanged, 1 (default) the paper's
        ``I_L × ILM``; above 1 the darkest cells go black.
    contrast : "none", "auto" or (low, high)
        ``"none"`` (default): the paper's equation exactly; ``"auto"``: the
        darkening stretched between percentiles of this ILM; two numbers: a
        fixed stretch (see :func:`ilmshade.contrast.check_contrast`).

    Returns
    -------
    ndarray of float32, same shape; NaN where either input is NaN.

    Raises
    ------
    ValueError
        Shapes differ, strength is negative, or a bad contrast.

    Examples
    --------
    >>> combine([0.8, 0.8], [1.0, 0.5]).tolist()
    [0.800000011920929, 0.4000000059604645]
    >>> [round(v, 6) for v in combine([0.8], [0.5], strength=0.5).tolist()]
    [0.6]
    >>> [round(v, 6) for v in combine([0.8, 0.8], [0.9, 0.7], contrast=(0.1, 0.3)).tolist()]
    [0.8, 0.0]
    """
    strength = check_strength(strength)
    light = np.array(lambert, dtype=np.float32)  # a copy: the result
    level = np.asarray(ilm, dtype=np.float32)
    if light.shape != level.shape:
        raise ValueError(
            f"ilm must have the shape of the Lambert intensity {light.shape}; got {level.shape}"
        )
    return _combine_into(light, level, strength, resolve_contrast(contrast, level))


def _combine_into(light: np.ndarray, level: np.ndarray, strength: float,
                  stretched: tuple[float, float] | None = None) -> np.ndarray:
    """``light ×= max(0, 1 − s·d)`` in place, in float32 (no full-size temporaries for s = 1).

    ``d = 1 − level``, or :func:`ilmshade.contrast.stretch` of it between the
    two numbers of ``stretched``.
    """
    if stretched is not None:
        factor = stretch(level, *stretched)
        factor *= np.float32(-strength)
        factor += np.float32(1.0)
    elif strength == 1.0:
        light *= level
        return light
    else:
        factor = level - np.float32(1.0)
        factor *= np.float32(strength)
        factor += np.float32(1.0)
    if strength > 1.0:
        np.maximum(factor, np.float32(0.0), out=factor)
    light *= factor
    return light


def _combine_lit(light: np.ndarray, level: np.ndarray, strength: float,
                 stretched: tuple[float, float] | None, ambient: float, lit_darkening: float) -> np.ndarray:
    """``I = (a + (1 − a)·I_L) × max(0, 1 − s·d·I_L^γ)`` in float32; the paper's combination when a = γ = 0.

    ``d`` as in :func:`_combine_into`. With ``γ > 0`` a cell is darkened by the
    light it has: a slope facing away from the sun keeps its tone, a lit
    valley floor darkens fully. ``a`` lifts every cell's light, as the 3-D
    renderer's ambient term does.
    """
    if ambient == 0.0 and lit_darkening == 0.0:
        return _combine_into(light, level, strength, stretched)
    from .kernels import choice

    # One pass over the cells where compiled (kernels.combine_numba), the same numbers as the twin's
    # array operations (kernels.twins.combine_lit).
    return choice.run("lit", light.size, light, level, strength, stretched, ambient, lit_darkening)


def check_scale_weights(scale_weights, params: IlmParams):
    """One positive weight per scale of ``params.levels``, summing to 1; None stays None.

    Examples
    --------
    >>> check_scale_weights((0.5, 0.5), IlmParams(levels=(5, 20)))
    (0.5, 0.5)
    >>> check_scale_weights((1.0,), IlmParams(levels=(5, 20)))
    Traceback (most recent call last):
    ...
    ValueError: scale_weights needs one weight per scale of levels (2: 5, 20); got 1
    """
    if scale_weights is None:
        return None
    from .rays import resolve_levels
    from .validation import real_number

    if params.ground:
        raise ValueError("scale_weights needs levels in cells (e.g. 5,30,100,300), not a ground reach")
    scales = resolve_levels(params.levels)
    weights = tuple(real_number("scale_weights", w) for w in scale_weights)
    if len(weights) != len(scales):
        raise ValueError(f"scale_weights needs one weight per scale of levels ({len(scales)}: "
                         f"{', '.join(map(str, scales))}); got {len(weights)}")
    if any(w <= 0 for w in weights) or abs(sum(weights) - 1.0) > 1e-6:
        raise ValueError(f"scale_weights must be positive and sum to 1; got {', '.join(f'{w:g}' for w in weights)}")
    return weights


def _scale_ranges(contrast, count: int):
    """``contrast`` as one stretch per scale: "auto" and "none" stay, a pair is every scale's."""
    if isinstance(contrast, str):
        return contrast
    items = list(contrast)
    if len(items) == 2 and not isinstance(items[0], (list, tuple)):
        return [check_contrast(items)] * count
    if len(items) != count:
        raise ValueError(f"contrast needs one LOW,HIGH per scale ({count}); got {len(items)}")
    return [None if item is None else check_contrast(tuple(item)) for item in items]


def scaled_level(heights: np.ndarray, dy, dx, params: IlmParams, scale_weights, contrast="auto",
                 backend: str = "numba", progress=None, levels=None, overview: int = 0
                 ) -> tuple[np.ndarray, list[tuple[float, float] | None] | None]:
    """The level map of a look with scale weights, ``1 − Σ_k w_k · d_k``, and each scale's stretch.

    ``d_k`` is the darkening ``1 − ILM_k`` of scale ``k`` alone (the ILM with
    ``levels = L_k``), stretched over its own range: ``contrast`` ``"auto"``
    (each scale's percentiles, :func:`ilmshade.contrast.auto_range`), one
    ``(low, high)`` for every scale, one per scale, or ``"none"``. Heights
    already carry the z-factor. ``progress(done, total)``, if given, is
    called after each scale. ``levels``, if given, holds every scale's ILM
    of these heights already computed (one per scale, in order), as a
    streamed run keeps them from its first pass; they are not computed again.
    ``overview``: each scale's ILM on an overview of at least that many
    levels (:func:`ilmshade.scales.scale_levels`; 0, the default: every scale on the grid).

    Returns
    -------
    (level, ranges)
        float32 in [0, 1] (NaN where the heights are); the stretch of each
        scale (None for ``"none"``), to shade another tile the same way.
    """
    from .rays import resolve_levels

    scales = resolve_levels(params.levels)
    weights = check_scale_weights(scale_weights, params)
    stretches = _scale_ranges(contrast, len(scales))
    darkening = np.zeros(heights.shape, dtype=np.float32)
    ranges: list[tuple[float, float] | None] = []
    from .kernels import choice
    from .scales import scale_levels

    add = choice.form("darkening", choice.choose("darkening", darkening.size, backend=backend))
    computed = None if levels is not None else scale_levels(heights, dy, dx, params, overview, backend)
    for index, weight in enumerate(weights):
        if computed is None:
            level = np.asarray(levels[index], dtype=np.float32)
        else:
            level = next(computed)
        if stretches == "none":
            chosen = None
        else:
            chosen = auto_range(level) if stretches == "auto" else stretches[index]
        ranges.append(chosen)
        # darkening += weight · (1 − level), stretched by chosen: one pass where compiled.
        add(darkening, level, chosen, weight)
        del level  # not held while the next scale is computed
        if progress is not None:
            progress(index + 1, len(scales))
    level = np.subtract(np.float32(1.0), darkening, out=darkening)  # in place: one tile-sized array fewer
    return level, (None if stretches == "none" else ranges)


def shade(z: ArrayLike | Heightmap, azimuth: float = 315.0, altitude: float = 45.0,
          cellsize: float | tuple[ArrayLike, ArrayLike] | None = None, z_factor: float = 1.0, *,
          directions: int = 8, levels: int | Sequence[int] | str = 5,
          weights: str | Sequence[float] = "uniform", rule: str = "height", step: float = 1.0,
          sampling: str = "auto", strength: float = 1.0, contrast: str | Sequence[float] = "none",
          ilm: ArrayLike | None = None, backend: str = "numba",
          params: IlmParams | None = None, mode: str = "single", algorithm: str = "horn",
          edges: str = "compute", look: str | None = None, scale_weights: Sequence[float] | None = None,
          ambient: float = 0.0, lit_darkening: float = 0.0, overview: int | None = None) -> np.ndarray:
    """Shaded intensity with depth: Lambert × ILM (SPEC §3, §4).

    Parameters
    ----------
    z : ndarray or Heightmap
        Heights, 2-D; NaN is nodata.
    azimuth, altitude : float
        Light direction in degrees (see :func:`lambert`).
    cellsize : float, (dy, dx) or per-row arrays, optional
        Cell size in height units; default the Heightmap's, or 1.
    z_factor : float
        Vertical exaggeration applied to the heights first (default 1); used
        by both the light and the ILM.
    directions, levels, weights, rule, step, sampling
        ILM parameters (see :func:`ilmshade.ilm.intensity_level_map`);
        ignored when ``ilm`` is given.
    strength : float
        How much the ILM darkens, ≥ 0 (see :func:`combine`); default 1.
    contrast : "none", "auto" or (low, high)
        The darkening as the paper has it (``"none"``, default), stretched
        between percentiles of the whole ILM (``"auto"``), or between two
        fixed numbers (see :mod:`ilmshade.contrast`).
    ilm : ndarray, optional
        A precomputed ILM of this heightmap (same shape), used instead of
        computing one.
    backend : {"numba", "numpy"}
        The ILM backend (when ``ilm`` is not given).
    params : IlmParams, optional
        The ILM parameters as one value, instead of ``directions`` … ``sampling``.
    mode, algorithm, edges
        Lambert's light mode, gradient and edge rule (see :func:`lambert`).
    look : {"map", "paper", "depth"}, optional
        A named look (:mod:`ilmshade.looks`): its ILM parameters, contrast,
        strength, scale weights, ambient and lit darkening, for every one of
        those keywords left at its default. ``look="map"`` gives the picture
        ``ilmshade shade`` makes by default; without a look, the paper's.
    scale_weights : sequence of float, optional
        One weight per scale of ``levels``: the darkening is
        ``Σ w_k · stretch(1 − ILM_k)``, every scale's ILM stretched over its
        own range (:func:`scaled_level`); ``contrast`` applies to each scale.
    ambient : float
        ``a`` in ``I = (a + (1 − a)·I_L) × max(0, 1 − s·d·I_L^γ)``, in [0, 1) (default 0).
    lit_darkening : float
        ``γ`` ≥ 0 in the same equation (default 0: the paper's ``I_L × (1 − s·d)``).
    overview : int, optional
        With ``scale_weights``: compute each scale whose levels are at least
        twice this on an overview of the heights (:func:`ilmshade.scales.scale_levels`), its
        far levels from block means; 0 computes every scale on the grid
        itself. Default: the look's (12 for ``map``), else 0.

    Returns
    -------
    ndarray of float32 in [0, 1], NaN where ``z`` is NaN.

    Examples
    --------
    A pit one metre deep on flat ground under an overhead light: Lambert alone
    is 1 everywhere, the ILM darkens the floor of the pit.

    >>> import numpy as np
    >>> z = np.ones((3, 3)); z[1, 1] = 0
    >>> img = shade(z, altitude=90, levels=1)
    >>> bool(img[1, 1] < img[0, 0])
    True
    >>> float(shade(np.zeros((3, 3)), altitude=90, ilm=np.full((3, 3), 0.5))[0, 0])
    0.5
    """
    refuse_lazy(z, "shade")
    if look is not None:
        arguments = look_arguments(look, dict(
            directions=directions, levels=levels, weights=weights, rule=rule, step=step, sampling=sampling,
            strength=strength, contrast=contrast, params=params, scale_weights=scale_weights, ambient=ambient,
            lit_darkening=lit_darkening, overview=overview), SHADE_DEFAULTS)
        return shade(z, azimuth, altitude, cellsize, z_factor, ilm=ilm, backend=backend, mode=mode,
                     algorithm=algorithm, edges=edges, **arguments)
    params = resolve_params(params, directions=directions, levels=levels, weights=weights, rule=rule,
                            step=step, sampling=sampling)
    azimuth = check_azimuth(azimuth)
    altitude = check_altitude(altitude)
    strength = check_strength(strength)
    ambient, lit_darkening = check_lit(ambient, lit_darkening)
    direction = Light(azimuth, altitude, mode=mode, algorithm=algorithm, edges=edges)  # z: in the heights
    overview = check_overview(0 if overview is None else overview)
    heights, dy, dx = as_grid(z, cellsize, z_factor)
    if scale_weights is not None and ilm is None:
        params.validate()
        level, _ = scaled_level(heights, dy, dx, params, scale_weights, contrast, backend, overview=overview)
        from .kernels.horn import lambert_kernel

        light = lambert_kernel(heights, dy, dx, direction)
        return _combine_lit(light, level, strength, None, ambient, lit_darkening)
    contrast = check_contrast(contrast)
    if ilm is not None:
        level = np.asarray(ilm)
        if level.shape != heights.shape:
            raise ValueError(
                f"ilm must have the heightmap's shape {heights.shape}; got {level.shape}"
            )
    else:
        from .ilm import check_backend, intensity_level_map

        params.validate()
        check_backend(backend)
    if ilm is None and strength == 0.0:
        # Lambert alone: the ILM would be multiplied by zero.
        level = np.ones(heights.shape, dtype=np.float32)
    elif ilm is None:

        # Heights already carry z_factor; pass the per-row cell sizes as they are.
        level = intensity_level_map(heights, cellsize=(dy, dx), z_factor=1.0, backend=backend,
                                    params=params)
    from .kernels.horn import lambert_kernel

    light = lambert_kernel(heights, dy, dx, direction)
    level = np.asarray(level, dtype=np.float32)
    return _combine_lit(light, level, strength, resolve_contrast(contrast, level), ambient, lit_darkening)


def check_lit(ambient, lit_darkening) -> tuple[float, float]:
    """The combination's ambient ``a`` in [0, 1) and lit-darkening exponent ``γ`` ≥ 0, as floats."""
    from .validation import real_number

    ambient = real_number("ambient", ambient)
    lit_darkening = real_number("lit_darkening", lit_darkening)
    if not 0.0 <= ambient < 1.0:
        raise ValueError(f"ambient must be in [0, 1) (0 = no ambient light); got {ambient:g}")
    if lit_darkening < 0.0:
        raise ValueError(f"lit_darkening must be at least 0 (0 = the paper's combination); got {lit_darkening:g}")
    return ambient, lit_darkening


def shade_color(z: ArrayLike | Heightmap, color: str | os.PathLike[str] | ColorRamp = "gray",
                azimuth: float = 315.0, altitude: float = 45.0,
                cellsize: float | tuple[ArrayLike, ArrayLike] | None = None, z_factor: float = 1.0, *,
                directions: int = 8, levels: int | Sequence[int] | str = 5,
                weights: str | Sequence[float] = "uniform", rule: str = "height", step: float = 1.0,
                sampling: str = "auto", strength: float = 1.0, contrast: str | Sequence[float] = "none",
                ilm: ArrayLike | None = None, backend: str = "numba",
                params: IlmParams | None = None, mode: str = "single", algorithm: str = "horn",
                edges: str = "compute", look: str | None = None, scale_weights: Sequence[float] | None = None,
                ambient: float = 0.0, lit_darkening: float = 0.0, overview: int | None = None) -> np.ndarray:
    """A colour per cell, by height, times the shaded intensity (SPEC §4).

    The ramp is evaluated at the true heights (before ``z_factor``);
    percentage stops are relative to the heights' min..max. The ramp's alpha
    is not used.

    Parameters
    ----------
    z : ndarray or Heightmap
        Heights, 2-D; NaN is nodata.
    color : str, path or ColorRamp
        ``"gray"`` (white times the intensity: :func:`shade` in three
        channels), ``"hypsometric"`` (:func:`hypsometric_ramp`), the path of a
        GDAL color-relief text file, or a :class:`ColorRamp`
        (see :func:`resolve_color`).
    azimuth, altitude, cellsize, z_factor, directions, levels, weights, rule, step, sampling, strength
        As for :func:`shade`.
    contrast, ilm
        As for :func:`shade`.
    backend, params, mode, algorithm, edges
        As for :func:`shade`.
    look, scale_weights, ambient, lit_darkening, overview
        As for :func:`shade`.

    Returns
    -------
    ndarray of float32, shape (rows, cols, 3)
        RGB in [0, 1]; NaN where ``z`` is NaN.

    Examples
    --------
    Heights 10 (north row) and 0 on 10 m cells, red at 0 and blue at 10,
    overhead light: every cell sees the same slope (dz/dy = 1, the missing rows
    extrapolated as gdaldem -compute_edges does), so each colour is scaled by 1/√2.

    >>> import numpy as np

    >>> z = np.array([[10.0, 10.0], [0.0, 0.0]])
    >>> from ilmshade.color import ColorRamp
    >>> ramp = ColorRamp([(0, (255, 0, 0)), (10, (0, 0, 255))])
    >>> rgb = shade_color(z, ramp, altitude=90, cellsize=10, ilm=np.ones((2, 2)))
    >>> rgb.shape
    (2, 2, 3)
    >>> [round(v, 4) for v in rgb[0, 0].tolist()], [round(v, 4) for v in rgb[1, 0].tolist()]
    ([0.0, 0.0, 0.7071], [0.7071, 0.0, 0.0])
    """
    refuse_lazy(z, "shade_color")
    if look is not None:
        arguments = look_arguments(look, dict(
            directions=directions, levels=levels, weights=weights, rule=rule, step=step, sampling=sampling,
            strength=strength, contrast=contrast, params=params, scale_weights=scale_weights, ambient=ambient,
            lit_darkening=lit_darkening, overview=overview), SHADE_DEFAULTS)
        return shade_color(z, color, azimuth, altitude, cellsize, z_factor, ilm=ilm, backend=backend, mode=mode,
                           algorithm=algorithm, edges=edges, **arguments)
    ramp = resolve_color(color)
    heights = z.z if isinstance(z, Heightmap) else float_heights(z)
    params = resolve_params(params, directions=directions, levels=levels, weights=weights, rule=rule,
                            step=step, sampling=sampling)
    intensity = shade(z, azimuth, altitude, cellsize, z_factor, strength=strength, contrast=contrast,
                      ilm=ilm, backend=backend, params=params, mode=mode, algorithm=algorithm, edges=edges,
                      scale_weights=scale_weights, ambient=ambient, lit_darkening=lit_darkening,
                      overview=overview)
    # Percentages refer to the heights' min..max over the whole grid, as the ramp finds them
    # for the whole.
    finite = np.fmax.reduce(heights, axis=None)
    height_range = None if np.isnan(finite) else (float(np.fmin.reduce(heights, axis=None)), float(finite))
    return colored(heights, intensity, ramp, height_range)


def colored(heights: np.ndarray, intensity: np.ndarray, ramp: ColorRamp,
            height_range: tuple[float, float] | None) -> np.ndarray:
    """``ramp``'s colour of every height times ``intensity``: RGB float32, (rows, cols, 3).

    NaN cells have a NaN intensity, so all three channels are NaN. The ramp
    runs a block of rows at a time: evaluated whole, its float64 temporaries
    took about 200 bytes per cell (3.3 GB for 4000 × 4000).
    """
    out = np.empty(heights.shape + (3,), dtype=np.float32)
    band = max(1, COLOR_BLOCK_CELLS // max(1, heights.shape[1]))
    for start in range(0, heights.shape[0], band):
        rows = slice(start, start + band)
        np.multiply(ramp(heights[rows], height_range)[..., :3], intensity[rows, :, None], out=out[rows])
    return out


#: Cells coloured at a time by :func:`shade_color` (its temporaries: about 200 bytes a cell).
COLOR_BLOCK_CELLS = 1 << 16

#: :func:`shade`'s defaults by keyword: a keyword a look fills takes the look's value while still at its default.
SHADE_DEFAULTS = {name: parameter.default for name, parameter in inspect.signature(shade).parameters.items()}
