"""The public functions: numpy, dask or xarray in, the same type out, one definition of the maths.

Each public function is its in-memory function (:mod:`ilmshade.ilm`,
:mod:`ilmshade.lighting`, :mod:`ilmshade.horizon`), with the same signature
and documentation, plus one mapping for lazy arrays: a dask array or an
xarray ``DataArray`` becomes the :class:`~ilmshade.tiled.product.WindowProduct`
that runs that same in-memory function on every block
(:func:`ilmshade.tiled.lazy.apply`). So

- numpy array or :class:`~ilmshade.terrain.Heightmap` → numpy array,
- dask array → dask array (lazy; blocks smaller than the halo are merged),
- DataArray → DataArray with the input's dimensions, coordinates, CRS and attributes,

with equal values (tests/test_api_parity.py). ``progress`` and ``skip`` of
the ILM apply in memory only.

This is the layer every caller above the core uses for arrays it did not
make itself; the command line, the renderer and the figures call the
in-memory functions on the arrays they read.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable

import numpy as np  # noqa: F401  (the namespace of the examples the functions carry)

from . import horizon, ilm, lighting
from .arrays import is_lazy
from .color import resolve_color
from .params import resolve_params
from .tiled import lazy
from .tiled.product import WindowProduct

__all__ = ["intensity_level_map", "lambert", "lambert_bytes", "shade", "shade_color", "sky_view_factor",
           "positive_openness"]

_LAZY_NOTE = """
    Notes
    -----
    A dask array or an xarray DataArray gives the same type back, with the same
    values, computed block by block with the halo the rays need
    (:mod:`ilmshade.api`); a DataArray keeps its coordinates, CRS and attributes.
"""


def _dispatching(in_memory: Callable, lazy_form: Callable) -> Callable:
    """``in_memory`` for numpy and Heightmaps, ``lazy_form(**arguments)`` for dask and DataArrays."""
    signature = inspect.signature(in_memory)

    @functools.wraps(in_memory)
    def public(z, *args, **kwargs):
        if not is_lazy(z):
            return in_memory(z, *args, **kwargs)
        arguments = signature.bind(z, *args, **kwargs)
        arguments.apply_defaults()
        return lazy_form(**arguments.arguments)

    public.__module__ = __name__
    public.__doc__ = (in_memory.__doc__ or "").rstrip() + "\n" + _LAZY_NOTE
    return public


def _ilm_params(directions, levels, weights, rule, step, sampling, params):
    return resolve_params(params, directions=directions, levels=levels, weights=weights, rule=rule,
                          step=step, sampling=sampling)


def _lazy_ilm(z, directions, levels, weights, cellsize, z_factor, rule, step, sampling, backend, skip,
              progress, params):
    params = _ilm_params(directions, levels, weights, rule, step, sampling, params)
    return lazy.apply(z, cellsize, WindowProduct("ilm", params, z_factor=z_factor, backend=backend))


def _lazy_light(kind):
    def lazy_form(z, azimuth, altitude, cellsize, z_factor):
        return lazy.apply(z, cellsize, WindowProduct(kind, azimuth=azimuth, altitude=altitude,
                                                     z_factor=z_factor))

    return lazy_form


def _lazy_shade(z, azimuth, altitude, cellsize, z_factor, directions, levels, weights, rule, step,
                sampling, strength, ilm, backend, params, color=None):
    params = _ilm_params(directions, levels, weights, rule, step, sampling, params)
    ramp = None if color is None else resolve_color(color)
    if ilm is not None:
        return lazy.shade_with_ilm(z, ilm, cellsize, azimuth=azimuth, altitude=altitude, z_factor=z_factor,
                                   strength=strength, ramp=ramp)
    product = WindowProduct("shade", params, azimuth=azimuth, altitude=altitude, strength=strength,
                            z_factor=z_factor, backend=backend, ramp=ramp)
    return lazy.apply(z, cellsize, product)


def _lazy_shade_color(z, color, azimuth, altitude, cellsize, z_factor, directions, levels, weights, rule,
                      step, sampling, strength, ilm, backend, params):
    return _lazy_shade(z, azimuth, altitude, cellsize, z_factor, directions, levels, weights, rule, step,
                       sampling, strength, ilm, backend, params, color=color)


def _lazy_horizon(kind):
    def lazy_form(z, directions, radius, cellsize, z_factor, sampling, backend):
        return lazy.apply(z, cellsize, WindowProduct(kind, horizon=(directions, radius, sampling),
                                                     z_factor=z_factor, backend=backend))

    return lazy_form


intensity_level_map = _dispatching(ilm.intensity_level_map, _lazy_ilm)
lambert = _dispatching(lighting.lambert, _lazy_light("lambert"))
lambert_bytes = _dispatching(lighting.lambert_bytes, _lazy_light("lambert_bytes"))
shade = _dispatching(lighting.shade, _lazy_shade)
shade_color = _dispatching(lighting.shade_color, _lazy_shade_color)
sky_view_factor = _dispatching(horizon.sky_view_factor, _lazy_horizon("svf"))
positive_openness = _dispatching(horizon.positive_openness, _lazy_horizon("openness"))
