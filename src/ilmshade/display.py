"""Any result drawn in matplotlib with a colour bar: ``ilmshade.show(x)`` for notebooks.

The functions return plain arrays (numpy, dask or DataArray, as given);
:func:`show` draws whichever of them, or a :class:`~ilmshade.terrain.Heightmap`,
on a matplotlib axes with a colour bar saying what the numbers are.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["show"]


def _values(x) -> tuple[np.ndarray, dict[str, Any]]:
    """The array to draw and what is known of it (label, extent, the colour map that fits)."""
    from .terrain import Heightmap

    known: dict[str, Any] = {}
    if isinstance(x, Heightmap):
        known.update(label="height", cmap="terrain", title=x.source)
        if x.transform is not None:
            rows, cols = x.shape
            t = x.transform
            known["extent"] = (t.c, t.c + t.a * cols, t.f + t.e * rows, t.f)
        return np.asarray(x.z), known
    name = type(x).__module__.split(".")[0]
    if name == "xarray":
        known["label"] = str(x.name) if x.name is not None else x.attrs.get("long_name")
        if x.ndim == 2 and all(d in x.coords for d in x.dims):
            ys, xs = (np.asarray(x.coords[d]) for d in x.dims)
            if len(xs) > 1 and len(ys) > 1:
                half_x, half_y = (xs[1] - xs[0]) / 2, (ys[1] - ys[0]) / 2
                known["extent"] = (xs[0] - half_x, xs[-1] + half_x, ys[-1] + half_y, ys[0] - half_y)
        x = x.data
    if type(x).__module__.split(".")[0] == "dask":
        x = x.compute()
    return np.asarray(x), known


def show(x, *, ax=None, title: str | None = None, cmap: str | None = None, label: str | None = None,
         vmin: float | None = None, vmax: float | None = None, colorbar: bool = True):
    """Draw a result (or a heightmap) with a colour bar; return the matplotlib ``Axes``.

    Parameters
    ----------
    x : ndarray, dask array, DataArray or Heightmap
        A 2-D result (the ILM, an intensity, gdaldem bytes, the sky-view
        factor, heights) or an RGB result of ``shade_color`` (rows, cols, 3),
        which is drawn as it is, without a colour bar.
    ax : matplotlib Axes, optional
        Where to draw; default a new figure.
    title, label : str, optional
        The axes' title and the colour bar's label (default: what ``x`` says of itself).
    cmap : str, optional
        Default ``gray`` for values in 0..1 or bytes, ``terrain`` for heights, else ``viridis``.
    vmin, vmax : float, optional
        The colour bar's ends (default: 0..1 for values within it, 0..255 for bytes, else the data's).
    colorbar : bool
        Draw the colour bar.

    Returns
    -------
    matplotlib.axes.Axes

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import ilmshade
    >>> from ilmshade.datasets import crater
    >>> ax = show(ilmshade.intensity_level_map(crater(32, radius=8)), title="ILM")
    >>> ax.get_title(), ax.images[0].colorbar.ax.get_ylabel()
    ('ILM', 'value')
    """
    import matplotlib.pyplot as plt

    values, known = _values(x)
    if values.ndim == 3 and values.shape[-1] in (3, 4):
        rgb = values.astype(np.float64) / (255.0 if values.dtype == np.uint8 else 1.0)
        colorbar = False
        values = np.clip(np.nan_to_num(rgb), 0.0, 1.0)
    elif values.ndim != 2:
        raise ValueError(f"show draws a 2-D result or an RGB one (rows, cols, 3); got shape {values.shape}")
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 5))
    if values.ndim == 2:
        finite = values[np.isfinite(values)] if values.dtype.kind == "f" else values.reshape(-1)
        low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        if values.dtype == np.uint8:
            default = ("gray", 0.0, 255.0)
        elif 0.0 <= low and high <= 1.0 and "cmap" not in known:
            default = ("gray", 0.0, 1.0)
        else:
            default = (known.get("cmap", "viridis"), low, high)
        image = ax.imshow(values, cmap=cmap or default[0], vmin=default[1] if vmin is None else vmin,
                          vmax=default[2] if vmax is None else vmax, extent=known.get("extent"),
                          interpolation="nearest")
        if colorbar:
            bar = ax.figure.colorbar(image, ax=ax, shrink=0.85)
            bar.set_label(label or known.get("label") or "value")
    else:
        ax.imshow(values, extent=known.get("extent"), interpolation="nearest")
    ax.set_title(title if title is not None else (known.get("title") or ""))
    return ax
