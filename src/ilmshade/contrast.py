"""How much the ILM darkens, stretched so that depth shows on any DEM (``--contrast``).

The paper's combination (SPEC §4, eq. 6) darkens a cell by ``s·(1 − ILM)``. On
real terrain ``1 − ILM`` is small (sin θ is small on real slopes: a mean of
0.03–0.06 on a 1 m lidar tile), so the picture barely differs from plain
hillshade. A contrast stretches the darkening first, like the 8-bit stretch
the Relief Visualization Toolbox applies to its sky-view factor:

``d = 1 − ILM``, ``d' = clip((d − low) / (high − low), 0, 1)``, ``I = I_L × max(0, 1 − s·d')``

- ``"none"``: no stretch, ``d' = d`` — the paper's equation 6 exactly.
- ``(low, high)``: a fixed stretch, so that tiles of a mosaic processed apart match.
- ``"auto"``: ``low`` and ``high`` are percentiles of ``d`` over the whole raster
  (:data:`AUTO_PERCENTILES`), read from a histogram of :data:`HISTOGRAM_BINS`
  equal bins of ``d`` in [0, 1]. Histograms of tiles add up exactly (they are
  counts), so a raster streamed tile by tile or held as a dask array gets the
  same two numbers, and so the same picture, as the whole raster in memory. A
  percentile is the centre of the bin where the cumulative count reaches it:
  within half a bin (1/131,072) of the exact quantile. A raster of more than
  2·:data:`SAMPLE_CELLS` cells counts every ``s``-th row only (rows 0, s,
  2s, … of the whole raster, :func:`sample_step`), still at least
  :data:`SAMPLE_CELLS` cells: the percentiles barely move, and a streamed
  raster's first pass computes the ILM of those rows alone.

:func:`stretch` (the numpy twins' :func:`ilmshade.kernels.twins.darkening`) is the one place the
stretch is written, the compiled darkening kernels do its operations in its order, and the 3-D shader
applies the same two numbers (``render3d/shaders/terrain.glsl``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .validation import real_number

__all__ = ["AUTO_PERCENTILES", "HISTOGRAM_BINS", "SAMPLE_CELLS", "check_contrast", "darkening_histogram",
           "sample_step", "sample_rows", "sampled_histogram",
           "range_from_histogram", "auto_range", "resolve_contrast", "stretch", "describe_contrast",
           "default_strength", "STRETCHED_STRENGTH"]

#: Percentiles of the darkening ``1 − ILM`` that ``"auto"`` stretches to 0 and 1. Chosen on a
#: 1 m lidar tile and the 90 m Jacksboro DEM (docs/compare.md): with the commands' default
#: strength the deepest few percent are darkened to 15% of their light, not to black, and
#: depth reads more strongly than in RVT's sky-view factor on both.
AUTO_PERCENTILES = (1.0, 93.0)

#: The commands' strength where the darkening is stretched: the deepest cells keep 15% of
#: their light (1, the paper's, where it is not: ``--contrast none``).
STRETCHED_STRENGTH = 0.85


def default_strength(contrast) -> float:
    """The commands' ``--strength`` when not given: :data:`STRETCHED_STRENGTH`, or 1 without a stretch."""
    return 1.0 if check_contrast(contrast) == "none" else STRETCHED_STRENGTH


#: Bins of the darkening histogram over [0, 1].
HISTOGRAM_BINS = 1 << 16

#: Cells the ``"auto"`` histogram counts at least: a raster of more than twice this many
#: counts every ``s``-th row (:func:`sample_step`). 2^22 (a 2048² raster counts every row).
SAMPLE_CELLS = 1 << 22

#: Rows the ``"auto"`` histogram counts at least (a short, wide raster counts every row).
SAMPLE_ROWS = 256

#: What ``contrast`` may be besides two numbers.
CONTRAST_NAMES = ("none", "auto")


def check_contrast(contrast):
    """``"none"``, ``"auto"`` or ``(low, high)`` with 0 ≤ low < high ≤ 1; an error naming it otherwise.

    Text ``"LOW,HIGH"`` (the command line's spelling) is read as two numbers.

    Examples
    --------
    >>> check_contrast("auto"), check_contrast("0.02,0.3"), check_contrast((0, 0.5))
    ('auto', (0.02, 0.3), (0.0, 0.5))
    >>> check_contrast("0.9,0.1")
    Traceback (most recent call last):
    ...
    ValueError: contrast LOW,HIGH must have 0 ≤ LOW < HIGH ≤ 1 (darkening 1 − ILM); got 0.9,0.1
    """
    if isinstance(contrast, str):
        text = contrast.strip().lower()
        if text in CONTRAST_NAMES:
            return text
        parts = text.split(",")
        if len(parts) != 2:
            raise ValueError(f"contrast must be auto, none or LOW,HIGH (two numbers in [0, 1]); got {contrast!r}")
        try:
            contrast = tuple(float(p) for p in parts)
        except ValueError:
            raise ValueError(f"contrast must be auto, none or LOW,HIGH (two numbers in [0, 1]); "
                             f"got {contrast!r}") from None
    if not isinstance(contrast, Sequence) or len(contrast) != 2:
        raise ValueError(f"contrast must be 'auto', 'none' or (low, high); got {contrast!r}")
    low, high = (real_number("contrast", v) for v in contrast)
    if not 0.0 <= low < high <= 1.0:
        raise ValueError(f"contrast LOW,HIGH must have 0 ≤ LOW < HIGH ≤ 1 (darkening 1 − ILM); "
                         f"got {low:g},{high:g}")
    return (low, high)


def darkening_histogram(ilm) -> np.ndarray:
    """Counts of ``1 − ILM`` in :data:`HISTOGRAM_BINS` equal bins of [0, 1] (NaN left out); int64.

    Examples
    --------
    >>> counts = darkening_histogram(np.array([1.0, 0.5, np.nan, 0.0], dtype=np.float32))
    >>> int(counts.sum()), int(counts[0]), int(counts[HISTOGRAM_BINS // 2]), int(counts[-1])
    (3, 1, 1, 1)
    """
    from .kernels import choice

    level = np.asarray(ilm)
    return choice.form("histogram", choice.choose("histogram", level.size))(level, HISTOGRAM_BINS)


def sample_step(shape) -> int:
    """``s``: the ``"auto"`` histogram of a raster of ``shape`` counts its rows ``0, s, 2s, …``.

    The largest power of two that leaves at least :data:`SAMPLE_CELLS` cells
    and :data:`SAMPLE_ROWS` rows counted; 1 (every row) for a raster of up
    to ``2·SAMPLE_CELLS`` cells, and for anything but a 2-D grid. It depends
    on the whole raster's shape only, so the raster in memory, streamed or
    as a dask array counts the same rows.

    Examples
    --------
    >>> [sample_step((n, n)) for n in (2048, 4000, 8000, 12000, 20000)]
    [1, 2, 8, 32, 64]
    >>> sample_step((300, 100_000)), sample_step((10**8,))
    (1, 1)
    """
    if len(shape) != 2:
        return 1
    rows, cols = (int(n) for n in shape)
    step = 1
    while rows * cols // (2 * step) >= SAMPLE_CELLS and rows // (2 * step) >= SAMPLE_ROWS:
        step *= 2
    return step


def sample_rows(first: int, count: int, step: int) -> np.ndarray:
    """Which of ``count`` rows from the raster's row ``first`` the ``"auto"`` histogram counts
    (raster rows that are multiples of ``step``), as indices from ``first``.

    >>> sample_rows(0, 10, 4).tolist(), sample_rows(5, 10, 4).tolist(), sample_rows(5, 10, 1).size
    ([0, 4, 8], [3, 7], 10)
    """
    return np.arange((-int(first)) % int(step), int(count), int(step), dtype=np.intp)


def sampled_histogram(ilm, first: int = 0, step: int = 1) -> np.ndarray:
    """:func:`darkening_histogram` of the rows of ``ilm`` the ``"auto"`` stretch counts
    (:func:`sample_rows`; ``ilm``'s first row is the raster's row ``first``).

    >>> level = np.tile(np.float32([[1.0], [0.0]]), (3, 1))  # rows alternate 1 and 0
    >>> [int(sampled_histogram(level, 0, 2).sum()), int(sampled_histogram(level, 0, 2)[0])]
    [3, 3]
    """
    level = np.asarray(ilm)
    if step == 1 or level.ndim != 2:
        return darkening_histogram(level)
    return darkening_histogram(level[sample_rows(first, level.shape[0], step)])


def range_from_histogram(counts, percentiles=AUTO_PERCENTILES) -> tuple[float, float] | None:
    """``(low, high)`` at ``percentiles`` of a darkening histogram, or None without data.

    Each is the centre of the bin where the cumulative count first reaches
    that share of the cells. Where both fall in one bin (a flat raster, say)
    ``high`` is put a bin above ``low``, so the stretch is defined.

    Examples
    --------
    >>> counts = np.zeros(HISTOGRAM_BINS, dtype=np.int64); counts[[0, HISTOGRAM_BINS // 2]] = 50
    >>> range_from_histogram(counts, (1, 93))
    (7.62939453125e-06, 0.5000076293945312)
    """
    counts = np.asarray(counts, dtype=np.int64)
    total = int(counts.sum())
    if total == 0:
        return None
    cumulative = np.cumsum(counts)
    bins = []
    for percentile in percentiles:
        target = max(1, math.ceil(total * float(percentile) / 100.0))
        bins.append(int(np.searchsorted(cumulative, target)))
    low_bin, high_bin = bins
    high_bin = max(high_bin, low_bin + 1)
    return ((low_bin + 0.5) / HISTOGRAM_BINS, min(1.0, (high_bin + 0.5) / HISTOGRAM_BINS))


def auto_range(ilm) -> tuple[float, float] | None:
    """The ``"auto"`` stretch of a whole raster's ILM held in memory: :func:`range_from_histogram`
    of the histogram of its rows :func:`sample_step` apart (every row up to ``2·SAMPLE_CELLS`` cells)."""
    level = np.asarray(ilm)
    return range_from_histogram(sampled_histogram(level, 0, sample_step(level.shape)))


def resolve_contrast(contrast, ilm=None) -> tuple[float, float] | None:
    """``contrast`` as the two numbers of the stretch, or None for the paper's equation (``"none"``).

    ``"auto"`` needs the ILM of the whole raster (``ilm``); None where it has no data.
    """
    contrast = check_contrast(contrast)
    if contrast == "none":
        return None
    if contrast == "auto":
        if ilm is None:
            raise ValueError("contrast 'auto' needs the ILM of the whole raster")
        return auto_range(ilm)
    return contrast


def stretch(ilm, low: float, high: float) -> np.ndarray:
    """The stretched darkening ``clip((1 − ILM − low) / (high − low), 0, 1)``, float32; NaN stays NaN.

    Examples
    --------
    >>> stretch(np.array([1.0, 0.9, 0.8, 0.5, np.nan]), 0.1, 0.3).round(6).tolist()
    [0.0, 0.0, 0.5, 1.0, nan]
    """
    from .kernels.twins import darkening

    return darkening(ilm, (low, high))


def describe_contrast(contrast_range, asked="none", strength: float | None = None) -> str:
    """A phrase for result lines: ``contrast auto 0.0123..0.201, strength 0.85`` or ``no contrast stretch``.

    ``contrast_range``: the stretch's two numbers, or None (or ``"none"``) for
    no stretch; ``asked``: the contrast as given; ``strength``, if given, is
    added.

    Examples
    --------
    >>> describe_contrast((0.0123, 0.201), "auto", 0.85), describe_contrast("none")
    ('contrast auto 0.0123..0.201, strength 0.85', 'no contrast stretch')
    """
    if contrast_range is None or isinstance(contrast_range, str):
        text = "no contrast stretch" if asked == "none" else "contrast auto (no data)"
    else:
        low, high = contrast_range
        text = f"contrast {'auto ' if asked == 'auto' else ''}{low:.3g}..{high:.3g}"
    return text if strength is None else f"{text}, strength {strength:g}"
