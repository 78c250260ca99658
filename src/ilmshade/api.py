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

import dataclasses
import functools
import inspect
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol, cast, overload

import numpy as np  # noqa: F401  (the namespace of the examples the functions carry)

from . import horizon, ilm, lighting
from .arrays import is_lazy
from .color import resolve_color
from .light import Light
from .looks import look_arguments
from .params import ILM_PARAMETERS, IlmParams, resolve_params
from .tiled import lazy
from .tiled.product import WindowProduct

if TYPE_CHECKING:
    import dask.array
    import xarray
    from numpy.typing import ArrayLike

    from .terrain import Heightmap

__all__ = ["intensity_level_map", "lambert", "lambert_bytes", "shade", "shade_color", "sky_view_factor",
           "positive_openness"]

_LAZY_NOTE = """
    Notes
    -----
    A dask array or an xarray DataArray gives the same type back, with the same
    values, computed block by block with the halo the rays need
    (:mod:`ilmshade.api`); a DataArray keeps its coordinates, CRS and attributes.
"""


class PublicFunction(Protocol):
    """A public function's type: the type given comes back (numpy for a Heightmap or array_like)."""

    @overload
    def __call__(self, z: xarray.DataArray, /, *args: Any, **kwargs: Any) -> xarray.DataArray: ...

    @overload
    def __call__(self, z: dask.array.Array, /, *args: Any, **kwargs: Any) -> dask.array.Array: ...

    @overload
    def __call__(self, z: Heightmap | np.ndarray | ArrayLike, /, *args: Any, **kwargs: Any) -> np.ndarray: ...

    def __call__(self, z: Any, /, *args: Any, **kwargs: Any) -> Any: ...


def _dispatching(in_memory: Callable, lazy_form: Callable) -> PublicFunction:
    """``in_memory`` for numpy and Heightmaps, ``lazy_form(**arguments)`` for dask and DataArrays."""
    signature = inspect.signature(in_memory)

    @functools.wraps(in_memory)
    def public(z, *args, **kwargs):
        if not is_lazy(z):
            return in_memory(z, *args, **kwargs)
        bound = signature.bind(z, *args, **kwargs)
        bound.apply_defaults()
        arguments = dict(bound.arguments)
        return lazy_form(arguments.pop("z"), **arguments)

    public.__module__ = __name__
    public.__doc__ = (in_memory.__doc__ or "").rstrip() + "\n" + _LAZY_NOTE
    return cast(PublicFunction, public)


#: The WindowProduct fields a public function's arguments fill by name (strength, contrast,
#: backend, ...): a parameter added to both is passed on with no code here. ``ilm`` is not one:
#: a function's ``ilm=`` is a precomputed ILM, the product's its parameters.
_PRODUCT_FIELDS = frozenset(f.name for f in dataclasses.fields(WindowProduct)) - {"kind", "ilm", "ramp",
                                                                                  "horizon", "light"}

#: The :class:`~ilmshade.light.Light` fields a public function's arguments fill by name.
_LIGHT_FIELDS = frozenset(f.name for f in dataclasses.fields(Light))


def _product(kind: str, arguments: dict, **fields) -> WindowProduct:
    """The WindowProduct of ``kind`` with every argument that names one of its fields, or of its light."""
    given = {name: value for name, value in arguments.items() if name in _PRODUCT_FIELDS}
    if given.get("overview", 0) is None:  # no look's overview: every scale on the grid
        given["overview"] = 0
    light = Light(**{name: value for name, value in arguments.items() if name in _LIGHT_FIELDS})
    return WindowProduct(kind, light=light, **given, **fields)


def _ilm_params(arguments: dict) -> IlmParams:
    return resolve_params(arguments["params"], **{name: arguments[name] for name in ILM_PARAMETERS})


def _lazy_ilm(z, **arguments):
    return lazy.apply(z, arguments["cellsize"], _product("ilm", arguments, ilm=_ilm_params(arguments)))


def _lazy_light(kind):
    def lazy_form(z, **arguments):
        return lazy.apply(z, arguments["cellsize"], _product(kind, arguments))

    return lazy_form


def _lazy_shade(z, **arguments):
    arguments = look_arguments(arguments.pop("look"), arguments, lighting.SHADE_DEFAULTS)
    color = arguments.get("color")
    ramp = None if color is None else resolve_color(color)
    if arguments["ilm"] is not None:
        return lazy.shade_with_ilm(z, arguments["ilm"], arguments["cellsize"], _product("shade", arguments,
                                                                                      ramp=ramp))
    return lazy.apply(z, arguments["cellsize"], _product("shade", arguments, ilm=_ilm_params(arguments),
                                                         ramp=ramp))


def _lazy_horizon(kind):
    def lazy_form(z, **arguments):
        horizon = (arguments["directions"], arguments["radius"], arguments["sampling"], arguments["noise"])
        return lazy.apply(z, arguments["cellsize"], _product(kind, arguments, horizon=horizon))

    return lazy_form


intensity_level_map = _dispatching(ilm.intensity_level_map, _lazy_ilm)
lambert = _dispatching(lighting.lambert, _lazy_light("lambert"))
lambert_bytes = _dispatching(lighting.lambert_bytes, _lazy_light("lambert_bytes"))
shade = _dispatching(lighting.shade, _lazy_shade)
shade_color = _dispatching(lighting.shade_color, _lazy_shade)
sky_view_factor = _dispatching(horizon.sky_view_factor, _lazy_horizon("svf"))
positive_openness = _dispatching(horizon.positive_openness, _lazy_horizon("openness"))
