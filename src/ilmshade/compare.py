"""Depth cues side by side, each scored by how well "dark means deep" holds.

Every panel multiplies Lambertian light by one depth cue — the paper's ILM,
its angle-sector and horizon-rule variants, the multi-scale ILM, the sky-view
factor, positive openness — or shows Lambert alone. The *dark-means-deep
score* of a panel is the Spearman rank correlation between its brightness and
the cell's height relative to its neighbourhood (:func:`relative_height`):

``score = spearman(brightness, z − mean of z within the reach)``

+1 when every darker cell lies deeper below its surroundings than every
brighter one, 0 when brightness says nothing about depth, negative when dark
means high. With the light overhead (altitude 90°) Lambert alone depends only
on the slope, not on its aspect, so its score is close to 0 and every cue's
score measures what that cue adds.

Only numpy is imported here; matplotlib is imported by :func:`contact_sheet`.
"""

from __future__ import annotations

import csv
import io
import math
import textwrap
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .light import Light
from .terrain import Heightmap, as_grid
from .validation import whole_number

__all__ = ["Cue", "CueResult", "CUE_KEYS", "relative_height", "spearman", "depth_score",
           "comparison_cues", "check_light", "compare_cues", "contact_sheet", "scores_table",
           "scores_csv", "depth_contrast"]

#: The panels' keys, in the order they are computed and shown.
CUE_KEYS = ("lambert", "default", "ilm", "sectors", "angle", "multiscale", "svf", "openness")

#: Share of the cells at each end of the relative height that the depth contrast compares.
CONTRAST_SHARE = 0.1

#: Colour of nodata cells in the contact sheet: a blue-gray no shading produces.
NODATA_COLOUR = "#9fb3c8"

#: Side, in cells, of the patch every cue is computed on once before timing (JIT warm-up).
WARM_UP_CELLS = 16


# --------------------------------------------------------------------------------------------
# The score
# --------------------------------------------------------------------------------------------

def _box_sums(values: np.ndarray, reach: int) -> np.ndarray:
    """Sum of ``values`` over the (2·reach+1)² square around every cell, clipped at the edges."""
    rows, cols = values.shape
    table = np.zeros((rows + 1, cols + 1), dtype=np.float64)
    np.cumsum(np.cumsum(values, axis=0, dtype=np.float64), axis=1, out=table[1:, 1:])
    top = np.clip(np.arange(rows) - reach, 0, rows)
    bottom = np.clip(np.arange(rows) + reach + 1, 0, rows)
    left = np.clip(np.arange(cols) - reach, 0, cols)
    right = np.clip(np.arange(cols) + reach + 1, 0, cols)
    return (table[bottom[:, None], right[None, :]] - table[top[:, None], right[None, :]]
            - table[bottom[:, None], left[None, :]] + table[top[:, None], left[None, :]])


def relative_height(z, reach: int) -> np.ndarray:
    """Each cell's height minus the mean height of the square of cells around it.

    The square holds the (2·reach+1)² cells within ``reach`` rows and columns
    of the cell (the cell included), clipped at the grid's edge; nodata cells
    are left out of the mean. Computed from integral images (cumulative sums),
    so the cost does not depend on the reach.

    Parameters
    ----------
    z : array_like or Heightmap
        Heights, 2-D; NaN is nodata.
    reach : int
        Half the side of the square, in cells (≥ 1).

    Returns
    -------
    ndarray of float64, same shape
        Negative in valleys and pits, positive on ridges and summits, 0 on a
        plane; NaN where ``z`` is NaN.

    Raises
    ------
    ValueError, TypeError
        ``reach`` not a whole number ≥ 1, or ``z`` not a 2-D grid.

    Examples
    --------
    A 3×3 bowl whose rim stands 9 above its floor, one rim cell nodata. The
    floor's square holds the 7 rim cells left and the floor: mean 63/8, so
    the floor lies 7.875 below. A corner's square holds itself, two rim
    cells and the floor: mean 27/4, so the corner stands 2.25 above.

    >>> z = np.full((3, 3), 9.0); z[1, 1] = 0; z[0, 2] = np.nan
    >>> rel = relative_height(z, 1)
    >>> float(rel[1, 1]), float(rel[0, 0]), bool(np.isnan(rel[0, 2]))
    (-7.875, 2.25, True)
    """
    reach = whole_number("reach", reach, 1)
    heights = np.asarray(z.z if isinstance(z, Heightmap) else z, dtype=np.float64)
    if heights.ndim != 2:
        raise ValueError(f"heights must be a 2-D array; got {heights.ndim} dimension(s)")
    valid = np.isfinite(heights)
    if not valid.any():
        return np.full(heights.shape, np.nan)
    # Heights about their mean: the sums stay small, so large grids lose no precision.
    centred = np.where(valid, heights - heights[valid].mean(), 0.0)
    counts = _box_sums(valid.astype(np.float64), reach)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = _box_sums(centred, reach) / counts
    return np.where(valid, centred - mean, np.nan)


def _ranks(values: np.ndarray) -> np.ndarray:
    """Ranks 1..n, ties sharing the mean of the ranks they span."""
    order = np.argsort(values, kind="stable")
    ordered = values[order]
    first = np.concatenate(([True], ordered[1:] != ordered[:-1]))
    starts = np.flatnonzero(first)
    counts = np.diff(np.append(starts, values.size))
    mean_rank = starts + (counts + 1) / 2.0
    ranks = np.empty(values.size, dtype=np.float64)
    ranks[order] = np.repeat(mean_rank, counts)
    return ranks


def spearman(a, b) -> float:
    """Spearman's rank correlation of two arrays, over the cells where both are finite.

    Ties take the mean of the ranks they span (as :func:`scipy.stats.spearmanr`);
    the result is Pearson's correlation of the ranks.

    Parameters
    ----------
    a, b : array_like
        Two arrays of one shape.

    Returns
    -------
    float in [-1, 1]

    Raises
    ------
    ValueError
        The shapes differ, fewer than 3 cells are finite in both, or one of
        them is constant over those cells.

    Examples
    --------
    >>> spearman([1, 2, 3, 4], [10, 20, 30, 1000])
    1.0
    >>> spearman([1, 2, 3, 4], [4, 3, 2, 1])
    -1.0
    >>> round(spearman([1, 2, 2, 3, np.nan], [1, 3, 2, 4, 0]), 4)
    0.9487
    """
    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    if x.shape != y.shape:
        raise ValueError(f"spearman needs two arrays of one shape; got {x.shape} and {y.shape}")
    both = np.isfinite(x) & np.isfinite(y)
    n = int(np.count_nonzero(both))
    if n < 3:
        raise ValueError(f"spearman needs at least 3 cells finite in both arrays; got {n}")
    x, y = x[both], y[both]
    for name, values in (("first", x), ("second", y)):
        if values.min() == values.max():
            raise ValueError(f"spearman: the {name} array is constant ({values[0]:g}) where both "
                             "are finite, so no rank correlation exists")
    rx = _ranks(x)
    ry = _ranks(y)
    rx -= rx.mean()
    ry -= ry.mean()
    rho = float(np.dot(rx, ry) / math.sqrt(float(np.dot(rx, rx)) * float(np.dot(ry, ry))))
    return min(1.0, max(-1.0, rho))


def depth_score(brightness, z, reach: int) -> float:
    """The dark-means-deep score: ``spearman(brightness, relative_height(z, reach))``.

    Parameters
    ----------
    brightness : array_like
        Shaded brightness (any monotone scale); NaN cells are left out.
    z : array_like or Heightmap
        The heights it was shaded from.
    reach : int
        Half the side, in cells, of the square whose mean height a cell is
        compared with (:func:`relative_height`).

    Returns
    -------
    float in [-1, 1]
        Positive when darker cells lie deeper below their neighbourhood.

    Examples
    --------
    Brightness that falls as the relative height falls scores 1, brightness
    that rises as it falls −1; Lambert with the light overhead, which sees
    only the slope, scores near 0 on a rough surface:

    >>> from ilmshade.lighting import lambert
    >>> z = np.random.default_rng(0).normal(size=(40, 40))
    >>> rel = relative_height(z, 2)
    >>> depth_score(np.exp(rel), z, 2), depth_score(-rel, z, 2)
    (1.0, -1.0)
    >>> abs(depth_score(lambert(z, altitude=90), z, 2)) < 0.1
    True
    """
    return spearman(brightness, relative_height(z, reach))


def depth_contrast(brightness, relative) -> float:
    """How much darker the deepest tenth of the cells is than the highest tenth, in 8-bit levels.

    The cells are ranked by their height relative to their neighbourhood
    (``relative``, from :func:`relative_height`); the result is the mean byte
    brightness (gdaldem's 1..255) of the highest :data:`CONTRAST_SHARE`
    minus that of the deepest. Large when depth shows; about 0 for Lambert
    alone under an overhead light. NaN cells are left out; NaN without enough cells.

    Examples
    --------
    Bright (byte 255) above the median height, dark (byte 1) below:

    >>> rel = np.arange(100.0).reshape(10, 10)
    >>> depth_contrast((rel >= 50).astype(float), rel), depth_contrast(np.full((10, 10), 0.5), rel)
    (254.0, 0.0)
    """
    from .encoding import intensity_to_byte

    levels = intensity_to_byte(np.asarray(brightness, dtype=np.float64)).astype(np.float64)
    relative = np.asarray(relative, dtype=np.float64)
    ok = np.isfinite(relative) & np.isfinite(np.asarray(brightness, dtype=np.float64))
    if ok.sum() < 2 / CONTRAST_SHARE:
        return math.nan
    r, b = relative[ok], levels[ok]
    low, high = np.quantile(r, [CONTRAST_SHARE, 1 - CONTRAST_SHARE])
    return float(b[r >= high].mean() - b[r <= low].mean())


# --------------------------------------------------------------------------------------------
# The cues
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Cue:
    """One panel of the comparison: its key, its title and the depth term Lambert is multiplied by.

    ``factor(z, light)`` returns the depth term in [0, 1] for heights ``z``
    (a Heightmap or array) under the :class:`~ilmshade.light.Light`'s
    z-factor; ``None`` shows Lambert alone. ``picture(z, light)``, where
    given, is the whole panel instead (a look, whose light and darkening are
    not one product).
    """

    key: str
    title: str
    factor: Callable[..., np.ndarray] | None
    picture: Callable[..., np.ndarray] | None = None


@dataclass(frozen=True)
class CueResult:
    """A computed panel: ``image`` (float32 in [0, 1], NaN = nodata), its score and its cost.

    ``seconds`` is the wall time to compute the panel from the heights,
    Lambert included; ``contrast`` its :func:`depth_contrast`.
    """

    key: str
    title: str
    image: np.ndarray
    score: float
    seconds: float
    contrast: float = math.nan


def _openness_term(directions: int, radius: int):
    def term(z, light):
        from .horizon import positive_openness

        return np.minimum(np.float32(1.0),
                          positive_openness(z, directions, radius, z_factor=light.z_factor) / np.float32(90.0))
    return term


def _default_picture(z, light):
    """The picture ``ilmshade shade`` makes by default: its default look (:data:`ilmshade.looks.DEFAULT_LOOK`)."""
    from .lighting import shade
    from .looks import DEFAULT_LOOK

    return shade(z, light.azimuth, light.altitude, z_factor=light.z_factor, look=DEFAULT_LOOK)


def _ilm_term(**params):
    def term(z, light):
        from .ilm import intensity_level_map

        return intensity_level_map(z, z_factor=light.z_factor, **params)
    return term


def _svf_term(directions: int, radius: int):
    def term(z, light):
        from .horizon import sky_view_factor

        return sky_view_factor(z, directions, radius, z_factor=light.z_factor)
    return term


def comparison_cues(*, directions: int = 8, levels: int = 5, sectors: int = 32,
                    scales: Sequence[int] | None = None) -> list[Cue]:
    """Validate the comparison's parameters and describe its seven panels (:data:`CUE_KEYS`).

    Parameters
    ----------
    directions : int
        D of the paper's ILM, the horizon-rule ILM, the multi-scale ILM, the
        sky-view factor and openness (8 or 4 are the paper's grid directions).
    levels : int
        L of the ILMs, and the radius of the sky-view factor and openness.
    sectors : int
        Directions of the angle-sector ILM (evenly spaced, sampled bilinearly).
    scales : sequence of int, optional
        Scales of the multi-scale ILM; default (L, 4L, 16L).

    Returns
    -------
    list of Cue

    Raises
    ------
    ValueError, TypeError
        Any parameter out of range, naming it (see :func:`ilmshade.ilm.ray_plan`).

    Examples
    --------
    >>> [cue.title for cue in comparison_cues(levels=3)][2]
    'Lambert × ILM (paper, D=8, L=3)'
    >>> comparison_cues(sectors=0)
    Traceback (most recent call last):
    ...
    ValueError: sectors must be at least 1; got 0
    """
    from .ilm import MAX_DIRECTIONS, check_parameters, resolve_levels

    directions = whole_number("directions", directions, 1)
    levels = whole_number("levels", levels, 1)
    sectors = whole_number("sectors", sectors, 1)
    if sectors > MAX_DIRECTIONS:
        raise ValueError(f"sectors must be at most {MAX_DIRECTIONS}; got {sectors}")
    scales = resolve_levels((levels, 4 * levels, 16 * levels) if scales is None else scales,
                            name="scales")
    check_parameters(directions, levels)
    check_parameters(sectors, levels)
    check_parameters(directions, scales)
    D, L = directions, levels
    shown = ",".join(map(str, scales))
    return [
        Cue("lambert", "Lambert alone", None),
        Cue("default", "Lambert × ILM (shade's default: the map look)", None, _default_picture),
        Cue("ilm", f"Lambert × ILM (paper, D={D}, L={L})", _ilm_term(directions=D, levels=L)),
        Cue("sectors", f"Lambert × ILM ({sectors} angle sectors, L={L})",
            _ilm_term(directions=sectors, levels=L)),
        Cue("angle", f"Lambert × ILM (horizon rule, D={D}, L={L})",
            _ilm_term(directions=D, levels=L, rule="angle")),
        Cue("multiscale", f"Lambert × multi-scale ILM (D={D}, L={shown})",
            _ilm_term(directions=D, levels=scales)),
        Cue("svf", f"Lambert × sky-view factor (D={D}, radius {L})", _svf_term(D, L)),
        Cue("openness", f"Lambert × min(1, openness/90°) (D={D}, radius {L})",
            _openness_term(D, L)),
    ]


def check_light(azimuth, altitude, z_factor) -> Light:
    """Validate the light and the vertical exaggeration: the :class:`~ilmshade.light.Light` of the panels.

    Examples
    --------
    >>> light = check_light(315, 90, 1.0)
    >>> light.azimuth, light.altitude, light.z_factor
    (315.0, 90.0, 1.0)
    >>> check_light(315, 95, 1.0)
    Traceback (most recent call last):
    ...
    ValueError: altitude must be in [0, 90] degrees above the horizon (90 = overhead); got 95
    """
    from .validation import check_z_factor

    check_z_factor(z_factor)
    return Light(azimuth=azimuth, altitude=altitude, z_factor=z_factor)


def _warm_up(hm, cues, light: Light) -> None:
    """Compute every cue on a small corner first, so compiling kernels is not timed."""
    from .lighting import lambert

    side = WARM_UP_CELLS
    if isinstance(hm, Heightmap):
        patch: Heightmap | np.ndarray = Heightmap(hm.z[:side, :side], hm.dy[:side], hm.dx[:side])
    else:
        patch = np.asarray(hm)[:side, :side]
    lambert(patch, light.azimuth, light.altitude, z_factor=light.z_factor)
    for cue in cues:
        if cue.picture is not None:
            cue.picture(patch, light)
        elif cue.factor is not None:
            cue.factor(patch, light)


def compare_cues(hm, *, azimuth: float = 315.0, altitude: float = 90.0, z_factor: float = 1.0,
                 directions: int = 8, levels: int = 5, sectors: int = 32,
                 scales: Sequence[int] | None = None, reach: int | None = None,
                 progress: Callable[[int, int], None] | None = None) -> list[CueResult]:
    """Shade ``hm`` with every depth cue and score each panel's dark-means-deep.

    Parameters
    ----------
    hm : Heightmap or ndarray
        The terrain (an array has cell size 1).
    azimuth, altitude : float
        The light; the default altitude 90° (overhead) makes Lambert depend
        on the slope alone, so the score measures the depth cue, not the aspect.
    z_factor : float
        Vertical exaggeration (default 1).
    directions, levels, sectors, scales
        As for :func:`comparison_cues`.
    reach : int, optional
        Half the side of the square of the score's relative height
        (:func:`depth_score`); default L.
    progress : callable(done, total), optional
        Called after each panel.

    Returns
    -------
    list of CueResult
        One per panel, in the order of :data:`CUE_KEYS`; a panel's score is
        NaN where it is undefined (a flat panel or terrain, under 3 cells).

    Examples
    --------
    >>> from ilmshade.datasets import mountains_and_valleys
    >>> results = compare_cues(mountains_and_valleys(48, seed=2), levels=3)
    >>> [r.key for r in results] == list(CUE_KEYS)
    True
    >>> results[1].score > results[0].score
    True
    """
    from .lighting import combine, lambert

    cues = comparison_cues(directions=directions, levels=levels, sectors=sectors, scales=scales)
    reach = whole_number("reach", levels if reach is None else reach, 1)
    light = check_light(azimuth, altitude, z_factor)
    heights = as_grid(hm)[0]
    relative = relative_height(heights, reach)
    _warm_up(hm, cues, light)

    start = time.perf_counter()
    lit = lambert(hm, light.azimuth, light.altitude, z_factor=light.z_factor)
    light_seconds = time.perf_counter() - start
    results = []
    for done, cue in enumerate(cues, 1):
        start = time.perf_counter()
        if cue.picture is not None:
            image = cue.picture(hm, light)
        else:
            image = lit if cue.factor is None else combine(lit, cue.factor(hm, light))
        seconds = light_seconds + time.perf_counter() - start
        image = np.asarray(image, dtype=np.float32)
        try:
            score = spearman(image, relative)
        except ValueError:  # a flat terrain or panel, or under 3 cells: no ranks to correlate
            score = math.nan
        results.append(CueResult(cue.key, cue.title, image, score, seconds, depth_contrast(image, relative)))
        if progress is not None:
            progress(done, len(cues))
    return results


# --------------------------------------------------------------------------------------------
# Reports
# --------------------------------------------------------------------------------------------

def _score_text(score: float, decimals: int) -> str:
    return "n/a" if math.isnan(score) else f"{score:.{decimals}f}"


def scores_table(results: Sequence[CueResult]) -> str:
    """The scores as a Markdown table: cue, panel, dark-means-deep score, depth contrast, seconds.

    Examples
    --------
    >>> row = CueResult("ilm", "Lambert × ILM", np.zeros((1, 1)), 0.49512, 0.0123, 41.27)
    >>> print(scores_table([row]))
    | cue | panel | dark-means-deep score | depth contrast (levels) | seconds |
    |---|---|---:|---:|---:|
    | `ilm` | Lambert × ILM | 0.495 | 41.3 | 0.012 |
    """
    lines = ["| cue | panel | dark-means-deep score | depth contrast (levels) | seconds |",
             "|---|---|---:|---:|---:|"]
    for r in results:
        contrast = "n/a" if math.isnan(r.contrast) else f"{r.contrast:.1f}"
        lines.append(f"| `{r.key}` | {r.title} | {_score_text(r.score, 3)} | {contrast} | {r.seconds:.3f} |")
    return "\n".join(lines)


def scores_csv(results: Sequence[CueResult]) -> str:
    """The scores as CSV text with the header ``key,title,score,depth_contrast,seconds``.

    Examples
    --------
    >>> row = CueResult("svf", "Lambert × sky-view factor (D=8, radius 5)", np.zeros((1, 1)), 0.5, 0.25, 12.5)
    >>> print(scores_csv([row]), end="")
    key,title,score,depth_contrast,seconds
    svf,"Lambert × sky-view factor (D=8, radius 5)",0.500000,12.50,0.2500
    """
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["key", "title", "score", "depth_contrast", "seconds"])
    for r in results:
        writer.writerow([r.key, r.title, f"{r.score:.6f}", f"{r.contrast:.2f}", f"{r.seconds:.4f}"])
    return buffer.getvalue()


def _two_lines(title: str) -> str:
    """A panel title with its parameters on a line of their own.

    Examples
    --------
    >>> print(_two_lines("Lambert × min(1, openness/90°) (D=8, radius 5)"))
    Lambert × min(1, openness/90°)
    (D=8, radius 5)
    """
    name, sep, params = title.partition(" (")
    return textwrap.fill(name, 40) + (f"\n({params}" if sep else "")


def contact_sheet(results: Sequence[CueResult], path, *, title: str, caption: str,
                  aspect: float = 1.0, overwrite: bool = False) -> Path:
    """Every panel on one gray scale in one PNG, each titled with its score.

    Parameters
    ----------
    results : sequence of CueResult
        The panels (from :func:`compare_cues`), shown four to a row.
    path : path-like
        Output PNG, written atomically.
    title : str
        What is shown (the terrain), for the figure's title.
    caption : str
        A line under the panels: the light, the reach and what the score means.
    aspect : float
        Height over width of a cell on the ground (``dy / dx``), so cells
        are drawn at their true shape.
    overwrite : bool
        Replace an existing file.

    Returns
    -------
    pathlib.Path

    Examples
    --------
    >>> import tempfile, pathlib
    >>> row = CueResult("lambert", "Lambert alone", np.linspace(0, 1, 12).reshape(3, 4), 0.0, 0.0)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     out = contact_sheet([row], pathlib.Path(d) / "sheet.png", title="ramp", caption="")
    ...     out.read_bytes()[:4]
    b'\\x89PNG'
    """
    import matplotlib
    from matplotlib.figure import Figure

    from .figures import DPI
    from .io.atomic import atomic_output

    if not results:
        raise ValueError("contact_sheet needs at least one panel")
    aspect = float(aspect)
    if not (math.isfinite(aspect) and aspect > 0):
        raise ValueError(f"aspect must be a positive number; got {aspect!r}")
    rows, cols = results[0].image.shape
    columns = min(4, len(results))
    lines = math.ceil(len(results) / columns)
    panel_width = 3.4
    panel_height = min(2.0 * panel_width, max(0.5, panel_width * rows * aspect / cols))
    fig = Figure(figsize=(columns * panel_width + 0.9, lines * (panel_height + 0.75) + 0.9),
                 layout="constrained")
    axes = np.atleast_1d(fig.subplots(lines, columns, squeeze=False)).ravel()
    cmap = matplotlib.colormaps["gray"].with_extremes(bad=NODATA_COLOUR)
    shown = None
    for ax in axes:
        ax.set_axis_off()
    for ax, r in zip(axes, results):
        shown = ax.imshow(np.ma.masked_invalid(r.image), cmap=cmap, vmin=0.0, vmax=1.0,
                          aspect=aspect, interpolation="antialiased")
        contrast = "" if math.isnan(r.contrast) else f", depth contrast {r.contrast:.0f}"
        ax.set_title(f"{_two_lines(r.title)}\nscore {_score_text(r.score, 2)}{contrast}", fontsize=9)
    assert shown is not None  # results is not empty
    fig.colorbar(shown, ax=list(axes), shrink=0.5, pad=0.01, label="brightness")
    fig.suptitle(title, fontsize=11)
    if caption:
        fig.supxlabel(textwrap.fill(caption, 46 * columns), fontsize=9)
    with atomic_output(path, overwrite=overwrite) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    return Path(path)
