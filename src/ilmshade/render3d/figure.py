"""Figure 4 of the paper: the same 3-D view without and with the ILM, side by side.

Drawn with matplotlib like the 2-D figures (:mod:`ilmshade.figures`): an
object-oriented ``Figure`` (no pyplot state), written atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["figure_render_compare"]


def figure_render_compare(lambert_view, ilm_view, path, *, title: str, caption: str = "",
                          overwrite: bool = False) -> Path:
    """Figure 4: a view lit by Lambert alone beside the same view lit by Lambert × ILM.

    Parameters
    ----------
    lambert_view, ilm_view : ndarray of uint8, shape (height, width, 3)
        The two renders (same camera and light).
    path : path-like
        Output PNG.
    title : str
        What is shown (the terrain), for the figure's title.
    caption : str
        A second title line (camera, light, ILM parameters).
    overwrite : bool
        Replace an existing file.

    Returns
    -------
    pathlib.Path
    """
    from matplotlib.figure import Figure

    from ..figures import DPI
    from ..io.atomic import atomic_output

    left = np.asarray(lambert_view)
    right = np.asarray(ilm_view)
    if left.shape != right.shape or left.ndim != 3:
        raise ValueError(f"the two views must be RGB images of one size; got {left.shape} and {right.shape}")
    height, width = left.shape[:2]
    # Panels at their own pixel size, plus room for the titles.
    fig = Figure(figsize=(2 * width / DPI + 0.4, height / DPI + 0.95), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, image, name in zip(axes, (left, right), ("Lambert (N·L)", "Lambert × ILM")):
        ax.imshow(image, interpolation="antialiased")
        ax.set_title(name, fontsize=10)
        ax.set_axis_off()
    text = f"Figure 4 — {title}"
    if caption:
        text += f"\n{caption}"
    fig.suptitle(text, fontsize=10)
    with atomic_output(path, overwrite=overwrite) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    return Path(path)
