"""What kind of array a function was given: numpy, dask or an xarray DataArray.

Imports neither dask nor xarray: an object of theirs exists only if they are
loaded, so asking costs nothing when they are not.
"""

from __future__ import annotations

import sys

__all__ = ["is_lazy", "is_dask", "is_dataarray", "refuse_lazy"]


def is_dask(z) -> bool:
    """Whether ``z`` is a dask array.

    Examples
    --------
    >>> import numpy as np
    >>> is_dask(np.zeros((2, 2)))
    False
    """
    module = sys.modules.get("dask.array")
    return module is not None and isinstance(z, module.Array)


def is_dataarray(z) -> bool:
    """Whether ``z`` is an xarray DataArray (backed by numpy or by dask)."""
    module = sys.modules.get("xarray")
    return module is not None and isinstance(z, module.DataArray)


def is_lazy(z) -> bool:
    """Whether ``z`` is a dask array or a DataArray: computed by :mod:`ilmshade.tiled`, not in memory.

    Examples
    --------
    >>> import numpy as np
    >>> is_lazy(np.zeros((2, 2))), is_lazy([[1.0]])
    (False, False)
    """
    return is_dask(z) or is_dataarray(z)


def refuse_lazy(z, public: str) -> None:
    """A TypeError for a dask array or DataArray given to an in-memory function.

    ``public`` names the function of the same name in :mod:`ilmshade` that
    takes them (and returns the same type). Without this the array would be
    turned into numpy silently, computing the whole of it in memory.
    """
    if is_lazy(z):
        raise TypeError(f"{type(z).__module__}.{type(z).__name__} given to the in-memory function; "
                        f"ilmshade.{public} takes dask arrays and DataArrays (and returns the same type)")
