"""The paper's 2-D figures as PNGs (figures 1, 3 and 5), drawn with matplotlib.

Beside them, the figures of docs/variants.md — star artefacts and angle sectors
(:func:`figure_star_artefacts`), the height and the angle rule
(:func:`figure_rule_profile`), the multi-scale ILM (:func:`figure_multiscale`)
— and the measures they draw (:func:`ring_variation`, :func:`profile_levels`).

The paper's figures take the arrays they show and a path; the variants'
figures compute what they show from the built-in terrains. Each writes its PNG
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


# --------------------------------------------------------------------------------------------
# Beyond the paper (docs/variants.md): angle sectors, the horizon rule, the multi-scale ILM
# --------------------------------------------------------------------------------------------

#: The terrain profile of :func:`figure_rule_profile`, heights in metres: the test point
#: (index 0), a steep rise, a gentle rise with a dip that stays below the horizon of the
#: steep part, then a far hill that climbs above it.
RULE_PROFILE = np.array([0.0, 8, 18, 30, 33, 36, 39, 37, 41, 44, 60, 100, 150, 140, 120])

#: Cell size of :data:`RULE_PROFILE`, metres.
RULE_PROFILE_CELLSIZE = 10.0

#: The part of the USGS Jacksboro DEM that :func:`figure_star_artefacts` shows: where a
#: gap cuts the long ridge, with the plain below it (rows, cols).
STAR_AREA = (slice(30, 100), slice(305, 375))


def narrow_peak(size: int = 101, sigma: float = 3.0, height: float = 100.0) -> Heightmap:
    """A narrow, rotationally symmetric Gaussian peak on flat ground (1-unit cells).

    ``z = height · exp(−(r / sigma)²)``, ``r`` the distance in cells from the
    centre cell ``((size − 1) / 2, (size − 1) / 2)``. Seen from a ring around
    it, every cell should be darkened alike; a few ray directions miss a peak
    this narrow from most of the ring, so the ILM draws a star instead
    (:func:`ring_variation` measures how much).

    Parameters
    ----------
    size : int
        Cells along each side (odd puts the summit on a cell).
    sigma : float
        The peak's radius in cells: the height falls to 1/e of ``height`` at ``sigma``.
    height : float
        Height of the summit above the ground.

    Returns
    -------
    Heightmap

    Examples
    --------
    >>> hm = narrow_peak(11, sigma=2.0, height=10.0)
    >>> hm.shape, float(hm.z[5, 5]), round(float(hm.z[5, 7]), 3)
    ((11, 11), 10.0, 3.679)
    """
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
        raise ValueError(f"size must be a whole number of cells ≥ 1; got {size!r}")
    if not (np.isfinite(sigma) and sigma > 0):
        raise ValueError(f"sigma must be a positive number of cells; got {sigma!r}")
    if not np.isfinite(height):
        raise ValueError(f"height must be a finite number; got {height!r}")
    centre = (size - 1) / 2
    yy, xx = np.mgrid[0:size, 0:size]
    r2 = (yy - centre) ** 2 + (xx - centre) ** 2
    z = height * np.exp(-r2 / sigma**2)
    return Heightmap.from_array(z, 1.0, source=f"narrow Gaussian peak, {size}×{size}, "
                                f"radius {sigma:g}, height {height:g}")


def ring_variation(ilm, centre, radius: float, width: float = 0.5) -> float:
    """How unevenly the ILM darkens a ring: the coefficient of variation of 1 − ILM on it.

    The ring is the cells whose centre lies within ``width`` cells of
    ``radius`` cells from ``centre``. Around a rotationally symmetric feature
    every cell of such a ring should be darkened alike, so the result — the
    standard deviation of 1 − ILM over the ring divided by its mean — is 0 for
    a perfect ILM and grows with star artefacts. NaN cells are left out; a
    ring that nothing darkens has no variation (0).

    Parameters
    ----------
    ilm : ndarray, 2-D
        The Intensity Level Map.
    centre : (float, float)
        (row, col) of the ring's centre, in cells.
    radius, width : float
        The ring's radius and half-width, in cells.

    Returns
    -------
    float
        std / mean of 1 − ILM over the ring (population standard deviation).

    Raises
    ------
    ValueError
        No valid cell lies on the ring.

    Examples
    --------
    The four axis neighbours of the centre of a 3×3 map (the diagonals are
    √2 away, farther than 1 ± 0.25): 1 − ILM is 0.1, 0.3, 0.1, 0.3, with
    mean 0.2 and standard deviation 0.1.

    >>> ilm = np.array([[0.0, 0.9, 0.0], [0.7, 0.0, 0.7], [0.0, 0.9, 0.0]])
    >>> round(ring_variation(ilm, (1, 1), 1.0, width=0.25), 6)
    0.5
    """
    ilm = np.asarray(ilm, dtype=np.float64)
    if ilm.ndim != 2:
        raise ValueError(f"ilm must be a 2-D array; got {ilm.ndim} dimension(s)")
    if not (np.isfinite(radius) and radius >= 0):
        raise ValueError(f"radius must be a number of cells ≥ 0; got {radius!r}")
    if not (np.isfinite(width) and width > 0):
        raise ValueError(f"width must be a positive number of cells; got {width!r}")
    row, col = centre
    yy, xx = np.mgrid[0:ilm.shape[0], 0:ilm.shape[1]]
    on_ring = (np.abs(np.hypot(yy - row, xx - col) - radius) <= width) & ~np.isnan(ilm)
    if not on_ring.any():
        raise ValueError(f"no valid cell lies within {width:g} of {radius:g} cells from {centre}")
    darkening = 1.0 - ilm[on_ring]
    mean = darkening.mean()
    std = darkening.std()
    return 0.0 if std == 0 else float(std / mean)


def profile_levels(profile, cellsize: float = 1.0, weights="uniform", *, rule: str = "height"):
    """v(i), sin θ_i and I_d of one ray, straight from a terrain profile (SPEC §2).

    ``profile[0]`` is the test point, ``profile[i]`` level i of the ray, each
    ``cellsize`` farther out. This spells out the definitions for one ray —
    what :func:`ilmshade.ilm.intensity_level_map` computes for every cell and
    direction — so that a figure can mark which levels count.

    Parameters
    ----------
    profile : array_like, 1-D
        Heights of the test point and of levels 1..L; NaN is nodata.
    cellsize : float
        Horizontal distance between neighbouring levels.
    weights : str or sequence of float
        As for :func:`ilmshade.ilm.resolve_weights` (L weights).
    rule : {"height", "angle"}
        Condition (b) of v(i): a level does not count when it is lower than
        an earlier level (``"height"``, the paper) or when its elevation angle
        is lower than an earlier level's (``"angle"``, the horizon rule).

    Returns
    -------
    v : ndarray of bool, shape (L,)
        Whether each level counts.
    sin_theta : ndarray of float, shape (L,)
        sin θ_i of each level (NaN for nodata).
    intensity : float
        I_d = Σ v(i)·w_i·sin θ_i.

    Examples
    --------
    A rise to 3 at one cell, then 4 at two cells: 4 is higher than 3 (it
    counts by the height rule) but below the line of sight over the 3 (it does
    not count by the angle rule).

    >>> v, s, i_d = profile_levels([0.0, 3.0, 4.0], rule="height")
    >>> v.tolist(), round(i_d, 4), round((3 / 10**0.5 + 4 / 20**0.5) / 2, 4)
    ([True, True], 0.9216, 0.9216)
    >>> profile_levels([0.0, 3.0, 4.0], rule="angle")[0].tolist()
    [True, False]
    """
    from .ilm import RULES, resolve_weights

    z = np.asarray(profile, dtype=np.float64)
    if z.ndim != 1 or z.size < 2:
        raise ValueError("profile must be 1-D: the test point and at least one level")
    if np.isnan(z[0]):
        raise ValueError("profile[0], the test point, must not be nodata")
    if rule not in RULES:
        raise ValueError(f"rule must be one of {', '.join(RULES)}; got {rule!r}")
    w = resolve_weights(weights, z.size - 1)
    dh = z[1:] - z[0]
    dist = np.arange(1, z.size) * float(cellsize)
    sin_theta = dh / np.sqrt(dh * dh + dist * dist)
    measure = z[1:] if rule == "height" else dh / dist  # what condition (b) compares
    v = np.zeros(z.size - 1, dtype=bool)
    highest = -np.inf
    for i in range(z.size - 1):
        if np.isnan(dh[i]):
            continue  # nodata: contributes nothing, not an earlier level
        v[i] = dh[i] >= 0 and measure[i] >= highest
        highest = max(highest, measure[i])
    return v, sin_theta, float(np.sum(np.where(v, w * sin_theta, 0.0)))


def _star_row(axes, images, hm, titles, *, vmin, vmax, rings=None):
    shown = None
    for ax, image, title in zip(axes, images, titles):
        shown = _gray_panel(ax, image, hm, title, vmin=vmin, vmax=vmax)
        if rings is not None:
            from matplotlib.patches import Circle

            (row, col), radius = rings
            ax.add_patch(Circle((col, row), radius, fill=False, color="tab:red", lw=1.2,
                                ls="--"))
    return shown


def figure_star_artefacts(path, *, directions=(8, 16, 32), levels: int = 30,
                          radius: float = 20.0, dem_levels: int = 15,
                          overwrite: bool = False) -> Path:
    """Star artefacts of few directions, and how angle sectors remove them.

    Top row: the ILM around :func:`narrow_peak` for each D, with the ring of
    ``radius`` cells drawn and its :func:`ring_variation` in the title.
    Bottom row: Lambert × ILM under an overhead light on :data:`STAR_AREA` of
    the USGS Jacksboro DEM, where a gap cuts a ridge; D = 8 draws straight
    streaks out from the gap along the grid directions. The titles give the
    root-mean-square change of the ILM there against D = 64.

    Parameters
    ----------
    path : path-like
        Output PNG.
    directions : sequence of int
        The D of each column.
    levels : int
        L around the narrow peak.
    radius : float
        Radius of the measured ring, cells.
    dem_levels : int
        L on the DEM.
    overwrite : bool
        Replace an existing file.
    """
    from matplotlib.figure import Figure

    from .datasets import jacksboro_dem
    from .ilm import intensity_level_map
    from .lighting import lambert

    peak = narrow_peak()
    centre = ((peak.shape[0] - 1) / 2, (peak.shape[1] - 1) / 2)
    peak_ilms = [intensity_level_map(peak, d, levels) for d in directions]
    cvs = [ring_variation(ilm, centre, radius) for ilm in peak_ilms]

    dem = jacksboro_dem()
    light = lambert(dem, 315.0, 90.0)[STAR_AREA]
    finest = intensity_level_map(dem, 64, dem_levels)[STAR_AREA]
    dem_ilms = [intensity_level_map(dem, d, dem_levels)[STAR_AREA] for d in directions]
    shaded = [light * ilm for ilm in dem_ilms]
    changes = [float(np.sqrt(np.nanmean((ilm - finest) ** 2))) for ilm in dem_ilms]

    n = len(directions)
    fig = Figure(figsize=(3.6 * n + 1.2, 8.4), layout="constrained")
    axes = np.atleast_2d(fig.subplots(2, n))
    # One grey scale per row, shared by its panels so they compare: from the row's 1st
    # percentile to 1 (top), to its 99.5th percentile (bottom).
    low = float(np.percentile(np.concatenate([i.ravel() for i in peak_ilms]), 1))
    # Show the reach of the rays around the summit, not the flat ground beyond.
    half = int(min(levels + 4, centre[0]))
    view = slice(int(centre[0]) - half, int(centre[0]) + half + 1)
    shown = _star_row(axes[0], [ilm[view, view] for ilm in peak_ilms], peak,
                      [f"D = {d}: ring CV {cv:.3f}" for d, cv in zip(directions, cvs)],
                      vmin=low, vmax=1.0, rings=((centre[0] - view.start, centre[1] - view.start),
                                                 radius))
    fig.colorbar(shown, ax=axes[0].tolist(), shrink=0.8, label="ILM")
    low, high = np.percentile(np.concatenate([s.ravel() for s in shaded]), [1, 99.5])
    area = Heightmap(dem.z[STAR_AREA], dem.dy[STAR_AREA[0]], dem.dx[STAR_AREA[0]])
    shown = _star_row(axes[1], shaded, area,
                      [f"D = {d}: RMS ΔILM vs D = 64 {c:.4f}" for d, c in zip(directions, changes)],
                      vmin=float(low), vmax=float(high))
    fig.colorbar(shown, ax=axes[1].tolist(), shrink=0.8, label="Lambert × ILM")
    fig.suptitle(f"Star artefacts. Top: ILM around a narrow peak (L = {levels}); ring CV = "
                 f"std/mean of 1 − ILM on the dashed ring, r = {radius:g} cells (0 is even).\n"
                 f"Bottom: USGS Jacksboro DEM, a gap through a ridge, Lambert × ILM, overhead "
                 f"light, L = {dem_levels} (grey scale stretched to the panels' range)",
                 fontsize=10)
    return _save(fig, path, overwrite)


def _horizon_lines(ax, x, z, reach):
    """The angle rule's horizon: the line of sight over each level that hides the next ones."""
    best, setter, labelled = -np.inf, 0, False
    for i in range(1, z.size):
        slope = (z[i] - z[0]) / x[i]
        if slope >= best:
            best, setter = slope, i
        elif setter and not np.isnan(slope):
            ax.plot([0, reach], [z[0], z[0] + best * reach], color="tab:blue", lw=1.0, ls="--",
                    alpha=0.8, label=None if labelled else "horizon over an earlier level")
            labelled, setter = True, 0


def figure_rule_profile(path, *, overwrite: bool = False) -> Path:
    """Which levels count under the height rule and under the angle (horizon) rule.

    One ray east from a test point over :data:`RULE_PROFILE` (10 m cells):
    a steep rise, a gentle rise beyond it — higher than the steep part, so
    the height rule counts it, but below the line of sight over it, so the
    angle rule does not — and a far hill that climbs above that line. Filled
    markers count (v = 1), hollow ones do not; the legend gives each rule's
    I_d (uniform weights), as :func:`profile_levels` computes it (the same as
    :func:`ilmshade.ilm.intensity_level_map` on the profile as a 1-row
    heightmap).

    Parameters
    ----------
    path : path-like
        Output PNG.
    overwrite : bool
        Replace an existing file.
    """
    from matplotlib.figure import Figure

    z = RULE_PROFILE
    x = np.arange(z.size) * RULE_PROFILE_CELLSIZE
    reach = x[-1] + RULE_PROFILE_CELLSIZE
    fig = Figure(figsize=(11, 5.6), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for ax, rule, name in zip(axes, ("height", "angle"),
                              ("Height rule (the paper)", "Angle rule (horizon)")):
        v, sin_theta, intensity = profile_levels(z, RULE_PROFILE_CELLSIZE, rule=rule)
        ground_x = np.concatenate([[-2 * RULE_PROFILE_CELLSIZE], x])
        ground_z = np.concatenate([[z[0]], z])
        ax.fill_between(ground_x, -10, ground_z, color="tan", alpha=0.6, lw=0)
        ax.plot(ground_x, ground_z, color="saddlebrown", lw=1.2)
        if rule == "height":
            ax.step(x[1:], np.maximum.accumulate(z[1:]), where="post", color="tab:blue", lw=0.9,
                    ls="--", alpha=0.7, label="highest earlier level")
        else:
            _horizon_lines(ax, x, z, reach)
        for i in np.flatnonzero(v) + 1:
            ax.plot([0, x[i]], [z[0], z[i]], color="tab:green", lw=0.6, alpha=0.5)
        ax.plot(x[1:][v], z[1:][v], "o", ms=8, color="tab:green", mec="black",
                label=f"counts (v = 1): {int(v.sum())} levels")
        ax.plot(x[1:][~v], z[1:][~v], "o", ms=8, mfc="white", mec="tab:red", mew=1.5,
                label=f"does not count (v = 0): {int((~v).sum())}")
        ax.plot([0], [z[0]], "k*", ms=14, label="test point")
        ax.plot([], [], " ", label=f"I_d = Σ v·w·sin θ = {intensity:.3f}")
        for level in range(1, z.size):
            ax.annotate(str(level), (x[level], z[level]), textcoords="offset points", xytext=(0, 8),
                        ha="center", fontsize=7)
        ax.set_title(name, fontsize=10)
        ax.set_aspect("equal")
        ax.set_xlim(ground_x[0], reach)
        ax.set_ylim(-10, 175)
        ax.set_xlabel("distance east of the test point (m)")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    axes[0].set_ylabel("height (m)")
    fig.suptitle(f"One ray, L = {z.size - 1} levels of {RULE_PROFILE_CELLSIZE:g} m, uniform "
                 "weights: the gentle rise counts by height (higher than every earlier level)\n"
                 "but not by angle (below the horizon of the steep part); the far hill rises "
                 "above that horizon and counts by both", fontsize=10)
    return _save(fig, path, overwrite)


def figure_multiscale(path, *, scales=(5, 20, 80), overwrite: bool = False) -> Path:
    """Lambert × ILM with one short scale against the multi-scale ILM, overhead light.

    Left: L = the smallest of ``scales``; right: the multi-scale ILM of all of
    them (the mean of the ILMs of every scale, sparse sampling); D = 16, on
    the USGS Jacksboro DEM. Top row Lambert × ILM, bottom row the ILM alone.
    With one short L every valley floor sees about as much higher ground
    within reach, narrow or wide; the longer scales add the enclosure of the
    wide valleys, so the trunk valleys read deeper than their small
    tributaries. The far levels weigh less (each scale's weights sum to 1,
    and far levels are often hidden by nearer ones), so the multi-scale ILM
    darkens less on the whole: each panel's grey scale runs from its own
    darkest 1% to 1.

    Parameters
    ----------
    path : path-like
        Output PNG.
    scales : sequence of int
        The scales of the right panels; the left panels use the smallest.
    overwrite : bool
        Replace an existing file.
    """
    from matplotlib.figure import Figure

    from .datasets import jacksboro_dem
    from .ilm import intensity_level_map, resolve_levels
    from .lighting import lambert

    scales = resolve_levels(scales)
    dem = jacksboro_dem()
    light = lambert(dem, 315.0, 90.0)
    fig = Figure(figsize=(11, 10.4), layout="constrained")
    axes = fig.subplots(2, 2)
    for column, levels, name in ((0, scales[0], f"L = {scales[0]}"),
                                 (1, scales, f"multi-scale L = {', '.join(map(str, scales))}")):
        ilm = intensity_level_map(dem, 16, levels)
        for ax, image, what in ((axes[0, column], light * ilm, "Lambert × ILM"),
                                (axes[1, column], ilm, "ILM")):
            low = float(np.nanpercentile(image, 1))
            shown = _gray_panel(ax, image, dem, f"{what}, {name}", vmin=low)
            fig.colorbar(shown, ax=ax, shrink=0.85)
    fig.suptitle(f"{dem.source}: overhead light, D = 16.\nOne short scale (left) darkens every "
                 "valley alike; the multi-scale ILM (right) adds the depth of the wide valleys",
                 fontsize=10)
    return _save(fig, path, overwrite)
