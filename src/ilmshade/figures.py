"""The paper's 2-D figures as PNGs (figures 1, 3 and 5), drawn with matplotlib.

Each function takes the arrays it shows and a path, and writes the PNG
atomically. matplotlib is imported inside the functions (object-oriented
``Figure``, no pyplot state), so importing this module is cheap.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .terrain import Heightmap

#: Figure resolution, dots per inch.
DPI = 110


def _aspect(hm: Heightmap) -> float:
    """imshow aspect that draws cells at their true ground shape."""
    return float(np.nanmean(hm.dy) / np.nanmean(hm.dx))


def _save(fig, path, overwrite: bool) -> Path:
    from .io.atomic import atomic_output

    with atomic_output(path, overwrite=overwrite) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    return Path(path)


def _gray_panel(ax, image, hm: Heightmap, title: str, *, vmin=0.0, vmax=1.0, cmap="gray"):
    shown = ax.imshow(image, cmap=cmap, vmin=vmin, vmax=vmax, aspect=_aspect(hm),
                      interpolation="nearest")
    ax.set_title(title, fontsize=10)
    ax.set_xticks([])
    ax.set_yticks([])
    return shown


def figure_lambert_vs_ilm(hm: Heightmap, lambert, shaded, path, *, light: str,
                          overwrite: bool = False) -> Path:
    """Figure 1: Lambert alone beside Lambert × ILM, on the same grey scale.

    Parameters
    ----------
    hm : Heightmap
        The terrain (for its name and cell shape).
    lambert, shaded : ndarray
        Lambertian intensity and Lambert × ILM, in [0, 1].
    path : path-like
        Output PNG.
    light : str
        Description of the light, for the caption.
    overwrite : bool
        Replace an existing file.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 5.4), layout="constrained")
    left, right = fig.subplots(1, 2)
    _gray_panel(left, lambert, hm, "Lambert (N·L)")
    _gray_panel(right, shaded, hm, "Lambert × ILM")
    fig.suptitle(f"Figure 1 — {hm.source}\n{light}: valleys and pits darker with ILM, summits unchanged",
                 fontsize=10)
    return _save(fig, path, overwrite)


def figure_heightmap_vs_ilm(hm: Heightmap, ilm, path, *, params: str,
                            overwrite: bool = False) -> Path:
    """Figure 3: the heightmap beside its Intensity Level Map.

    Parameters
    ----------
    hm : Heightmap
        The terrain.
    ilm : ndarray
        Its ILM in [0, 1].
    path : path-like
        Output PNG.
    params : str
        The ILM parameters, for the caption.
    overwrite : bool
        Replace an existing file.
    """
    from matplotlib.figure import Figure

    lo, hi = hm.height_range()
    fig = Figure(figsize=(10, 5.4), layout="constrained")
    left, right = fig.subplots(1, 2)
    shown = _gray_panel(left, hm.z, hm, "Heightmap", vmin=lo, vmax=hi)
    fig.colorbar(shown, ax=left, shrink=0.7, label="height")
    # The grey scale spans the ILM's own range (the colour bar says which) so its pattern shows.
    shown = _gray_panel(right, ilm, hm, f"Intensity Level Map ({params})",
                        vmin=float(np.nanmin(ilm)), vmax=1.0)
    fig.colorbar(shown, ax=right, shrink=0.7, label="ILM")
    fig.suptitle(f"Figure 3 — {hm.source}: darker where higher terrain encloses a cell",
                 fontsize=10)
    return _save(fig, path, overwrite)


def profile_row(ilm: np.ndarray) -> int:
    """The row the profile figure shows: the one through the darkest ILM cell.

    Examples
    --------
    >>> profile_row(np.array([[1.0, 1.0], [0.4, 1.0], [0.9, np.nan]]))
    1
    """
    filled = np.where(np.isnan(ilm), np.inf, ilm)
    return int(np.unravel_index(np.argmin(filled), ilm.shape)[0])


def figure_profile(hm: Heightmap, row: int, ilm, lambert, shaded, path, *,
                   overwrite: bool = False) -> Path:
    """Figure 5: one row's height, ILM, Lambert and Lambert × ILM against position.

    Parameters
    ----------
    hm : Heightmap
        The terrain.
    row : int
        The row to plot.
    ilm, lambert, shaded : ndarray
        The three maps, in [0, 1].
    path : path-like
        Output PNG.
    overwrite : bool
        Replace an existing file.
    """
    from matplotlib.figure import Figure

    x = np.arange(hm.shape[1]) * float(hm.dx[row])
    fig = Figure(figsize=(10, 6.4), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    series = [
        (axes[0, 0], hm.z[row], "height", "tab:brown"),
        (axes[0, 1], ilm[row], "Intensity Level Map", "tab:blue"),
        (axes[1, 0], lambert[row], "Lambert", "tab:orange"),
        (axes[1, 1], shaded[row], "Lambert × ILM", "tab:green"),
    ]
    for ax, values, title, colour in series:
        ax.plot(x, values, color=colour, lw=1.2)
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        if ax is not axes[0, 0]:
            ax.set_ylim(-0.02, 1.02)
    for ax in axes[1]:
        ax.set_xlabel("position along the row (ground units)")
    fig.suptitle(f"Figure 5 — {hm.source}, row {row}: the ILM falls in valleys and pits, "
                 "Lambert alone does not", fontsize=10)
    return _save(fig, path, overwrite)
