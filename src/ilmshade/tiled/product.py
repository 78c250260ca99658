"""What every window computes: :class:`WindowProduct`, the in-memory function of a tile.

Used alike by the lazy arrays (:mod:`ilmshade.tiled.lazy`) and by streaming
(:mod:`ilmshade.tiled.stream`), so a tile is computed by exactly the function
that computes a whole raster in memory.
"""

from __future__ import annotations

import contextlib
import dataclasses
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .. import horizon as horizon_module
from .. import ilm as ilm_module
from .. import lighting, scales
from ..color import ColorRamp
from ..contrast import check_contrast, stretch
from ..kernels.driver import check_backend
from ..light import DEFAULT_LIGHT, Light
from ..overview import check_overview
from ..params import IlmParams
from ..validation import check_strength

__all__ = ["WindowProduct", "kernel_guard", "compute_together"]

_KERNEL_LOCK = threading.Lock()


@contextlib.contextmanager
def kernel_guard():
    """Serialise kernel calls where numba's threading layer is not thread-safe.

    numba's ``workqueue`` layer (used where neither OpenMP nor TBB is
    available) aborts when two threads run parallel kernels at once; the
    ``omp`` and ``tbb`` layers are thread-safe. The layer is known only after
    the first parallel call, which is therefore serialised too.
    """
    try:
        import numba

        layer = numba.threading_layer()
    except (ImportError, ValueError):  # not chosen yet
        layer = None
    if layer in ("omp", "tbb"):
        yield
        return
    with _KERNEL_LOCK:
        yield


@dataclass(frozen=True)
class WindowProduct:
    """What is computed on every window: the ILM, Lambert, or Lambert × ILM (gray or in colour).

    Calling it on a window of heights runs the in-memory function of
    :mod:`ilmshade.ilm`, :mod:`ilmshade.lighting` or :mod:`ilmshade.horizon`
    on it, with the window's per-row cell sizes: no formula is written twice.
    Picklable, so it travels to dask workers.

    Parameters
    ----------
    kind : {"ilm", "lambert", "lambert_bytes", "shade", "svf", "openness"}
        What to compute: the function of the same name in memory
        (:data:`KINDS`; ``"shade"`` with a ``ramp`` is ``shade_color``).
    ilm : IlmParams
        The ILM's parameters (:class:`ilmshade.params.IlmParams`).
    light : Light
        The light (:class:`ilmshade.light.Light`): azimuth, altitude, the
        vertical exaggeration applied to the heights first (for every kind),
        Lambert's light mode, gradient and edge rule (a window's edges that are
        not the raster's lie in the halo, so tiles equal the whole).
    strength : float
        How much the ILM darkens (see :func:`ilmshade.lighting.shade`).
    backend : {"numba", "numpy"}
        The ILM backend (see :func:`ilmshade.ilm.intensity_level_map`).
    horizon : (directions, radius, sampling[, noise])
        For ``"svf"`` and ``"openness"`` (:mod:`ilmshade.horizon`); ``noise``
        (RVT's ``svf_noise``) is 0 when left out.
    ramp : ColorRamp, optional
        For ``kind="shade"``: colour by height (``shade_color``); percentage
        stops must already be resolved to heights (:meth:`with_height_range`),
        since one window does not know the whole raster's range.

    Examples
    --------
    >>> WindowProduct("ilm", IlmParams(levels=7)).halo, WindowProduct("lambert").halo
    (7, 1)
    """

    kind: str
    ilm: IlmParams = IlmParams()
    light: Light = DEFAULT_LIGHT
    strength: float = 1.0
    backend: str = "numba"
    ramp: Any = None
    horizon: tuple = (16, 10, "every")
    contrast: Any = "none"
    widest: IlmParams | None = None  # a ground reach's farthest-looking levels on the raster (for_raster)
    scale_weights: tuple | None = None  # a look's weights of every scale's stretched darkening
    ambient: float = 0.0
    lit_darkening: float = 0.0
    overview: int = 0  # a look's scales on overviews of at least this many levels (0: on the grid itself)
    scale: int | None = None  # a contrast pass of one scale of a look (its index in ilm.levels)

    #: What a window can compute: the in-memory function each kind runs.
    KINDS: ClassVar[dict[str, Callable[..., np.ndarray]]] = {
        "ilm": ilm_module.intensity_level_map, "lambert": lighting.lambert,
        "lambert_bytes": lighting.lambert_bytes, "shade": lighting.shade,
        "svf": horizon_module.sky_view_factor, "openness": horizon_module.positive_openness}

    @classmethod
    def of_look(cls, kind: str, look, light: Light = DEFAULT_LIGHT, **fields) -> WindowProduct:
        """The product of ``kind`` shading with a :class:`~ilmshade.looks.Look`: its ILM and darkening.

        The look holds what the darkening is (the contrast and how it resolves
        against the ILM, the strength, the scale weights, the ambient light and
        the lit darkening); ``light`` the light.
        """
        return cls(kind, look.ilm, light=light, strength=look.strength, contrast=look.contrast,
                   scale_weights=look.scale_weights, ambient=look.ambient, lit_darkening=look.lit_darkening,
                   overview=look.overview, **fields)

    def replace(self, **changes) -> WindowProduct:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    @property
    def halo(self) -> int:
        """Cells a window needs beyond the cells it computes: the rays' reach for the ILM, 1 for the
        3×3 gradient (Horn's or Zevenbergen–Thorne's, whatever the light mode)."""
        return self.halo_for(None)

    def halo_for(self, shape) -> int:
        """:attr:`halo` on a grid of ``shape`` (None: any grid): never more than the grid's longer side.

        Samples beyond it fall outside the grid from every cell and are left
        out of the plan (``shape`` of :func:`ilmshade.ilm.ray_plan`), so a
        halo that reaches across the whole grid holds everything the tiles
        need, and ``-L 5000`` on a small raster reads no more than the raster.

        Examples
        --------
        >>> WindowProduct("ilm", IlmParams(levels=5000)).halo_for((50, 60))
        59
        """
        if self.kind in ("svf", "openness"):
            directions, radius, options = self._horizon_arguments
            return max(1, horizon_module.horizon_plan(directions, radius, **options, shape=shape).reach)
        if self.kind in ("lambert", "lambert_bytes") or (self.kind == "shade" and self.strength == 0.0):
            return 1
        params = self.ilm
        if params.ground:  # the rows that look farthest, on the raster this product runs over
            if self.widest is None:
                raise ValueError("a reach in ground units needs the raster's cell sizes for the tiles' halo: "
                                 "use WindowProduct.for_raster(dy, dx)")
            params = self.widest
        if self.scale is not None and not self.on_overviews:  # one scale of a look, on the grid itself
            from ..rays import resolve_levels

            params = params.replace(levels=resolve_levels(params.levels)[self.scale])
        if self.on_overviews:
            halo, _ = scales.scale_reach(params, self.overview, self.scale)
            if shape is not None:  # never beyond the grid, in whole blocks
                halo = min(halo, -(-max(int(n) for n in shape) // self.alignment) * self.alignment)
            return halo
        return max(1, params.plan(shape=shape).reach)

    @property
    def on_overviews(self) -> bool:
        """Whether some scale of a look is computed on an overview (:func:`ilmshade.scales.scale_levels`)."""
        if self.kind not in ("ilm", "shade") or (self.scale_weights is None and self.scale is None) \
                or not self.overview or self.ilm.ground:
            return False
        return max(scales.scale_blocks(self.ilm, self.overview)) > 1

    @property
    def alignment(self) -> int:
        """The side a window's first row and column must be a multiple of (1: any): the largest
        overview block, so a tile's blocks are the whole raster's (:mod:`ilmshade.overview`)."""
        if not self.on_overviews:
            return 1
        return scales.scale_reach(self.ilm, self.overview, self.scale)[1]

    def for_raster(self, dy, dx) -> WindowProduct:
        """This product on a raster of these per-row cell sizes: a ground reach's widest levels, for the halo.

        Every window still turns the reach into levels row by row from its own
        rows' cell sizes (:meth:`IlmParams.row_bands`), as the whole raster in
        memory does, so tiles equal it; the halo must hold the farthest rows'.
        """
        if not self.ilm.ground:
            return self
        return dataclasses.replace(self, widest=self.ilm.widest(dy, dx))

    @property
    def _horizon_arguments(self) -> tuple[Any, Any, dict[str, Any]]:
        """``(directions, radius, {"sampling", "noise"})`` of :attr:`horizon`."""
        directions, radius, sampling, *rest = self.horizon
        return directions, radius, {"sampling": sampling, "noise": rest[0] if rest else 0}

    @property
    def bands(self) -> int:
        """1, or 3 for RGB (shade with a colour ramp)."""
        return 3 if self.ramp is not None else 1

    @property
    def dtype(self) -> np.dtype:
        """The type of a window's values: uint8 for gdaldem's bytes, else float32."""
        return np.dtype(np.uint8 if self.kind == "lambert_bytes" else np.float32)

    @property
    def needs_height_range(self) -> bool:
        """Whether the ramp has percentage stops, which need the whole raster's height range."""
        return self.ramp is not None and self.ramp.uses_percent

    def with_height_range(self, low: float, high: float) -> WindowProduct:
        """The same product with the ramp's percentage stops turned into heights of ``low..high``.

        The colours are then exactly those ``shade_color`` gives the whole raster.
        """
        if not self.needs_height_range:
            return self
        values, colors = self.ramp.resolve((low, high))
        stops = [(float(v), tuple(int(c) for c in rgba)) for v, rgba in zip(values, colors)]
        return dataclasses.replace(self, ramp=ColorRamp(stops, nodata=self.ramp.nodata,
                                                        name=self.ramp.name))

    def validate(self) -> WindowProduct:
        """Check every parameter now, before any tile is read; returns self.

        The checks the in-memory functions make, with their messages
        (:mod:`ilmshade.validation`, :meth:`IlmParams.validate`).
        """
        if self.kind not in self.KINDS:
            raise ValueError(f"kind must be one of {', '.join(self.KINDS)}; got {self.kind!r}")
        if not isinstance(self.light, Light):
            raise TypeError(f"light must be a Light (ilmshade.light.Light); got {type(self.light).__name__}")
        check_strength(self.strength)
        if self.scale_weights is None or isinstance(self.contrast, str):
            check_contrast(self.contrast)
        lighting.check_lit(self.ambient, self.lit_darkening)
        lighting.check_scale_weights(self.scale_weights, self.ilm)
        check_overview(self.overview)
        check_backend(self.backend)
        if self.kind in ("ilm", "shade"):
            self.ilm.validate()
        if self.kind in ("svf", "openness"):
            directions, radius, options = self._horizon_arguments
            horizon_module.horizon_plan(directions, radius, **options, shape=(1, 1))  # the checks, cheaply
        if self.ramp is not None and (self.kind != "shade" or not isinstance(self.ramp, ColorRamp)):
            raise ValueError(f"a colour ramp goes with kind 'shade' and must be a ColorRamp; got "
                             f"{type(self.ramp).__name__} with kind {self.kind!r}")
        return self

    def __call__(self, heights, dy, dx, level=None) -> np.ndarray:
        """The product of one window: (rows, cols) of :attr:`dtype`, or (rows, cols, 3) with a ramp.

        ``level``: for ``"ilm"`` and ``"shade"``, the window's level map already
        computed (:meth:`level_of`; a look's scales already weighted), used
        instead of computing it again: a whole raster in memory computes its
        ILM once for the contrast's percentiles and the picture.
        """
        cellsize = (dy, dx)
        light = self.light
        if self.contrast == "auto":  # a window cannot know the whole raster's percentiles
            raise ValueError("contrast 'auto' must be resolved for the whole raster before tiles are "
                             "computed (with_contrast_range)")
        if self.kind == "ilm":
            if level is None:
                level, _ = self.level_of(heights, dy, dx)
            if self.scale_weights is not None:
                return level
            stretched = check_contrast(self.contrast)
            return level if stretched == "none" else np.float32(1.0) - stretch(level, *stretched)
        if self.kind in ("svf", "openness"):
            return self.horizon_product(heights, dy, dx)
        if self.kind in ("lambert", "lambert_bytes"):
            return self.KINDS[self.kind](heights, light.azimuth, light.altitude, cellsize=cellsize,
                                         z_factor=light.z_factor, **light.shading)
        given = {} if level is None else dict(ilm=level, scale_weights=None)
        if level is not None and self.scale_weights is not None:
            given["contrast"] = "none"  # every scale was stretched apart in the level map
        arguments = dict(params=self.ilm, strength=self.strength, contrast=self.contrast, backend=self.backend,
                         cellsize=cellsize, z_factor=light.z_factor, scale_weights=self.scale_weights,
                         ambient=self.ambient, lit_darkening=self.lit_darkening, overview=self.overview,
                         **light.shading)
        arguments.update(given)
        if self.ramp is None:
            return lighting.shade(heights, light.azimuth, light.altitude, **arguments)
        return lighting.shade_color(heights, self.ramp, light.azimuth, light.altitude, **arguments)

    def horizon_product(self, heights, dy, dx, rows=None) -> np.ndarray:
        """The sky-view factor or openness of one window (``"svf"``, ``"openness"``); of ``rows`` only if
        given (:func:`ilmshade.horizon.sky_view_factor`'s ``rows=``)."""
        directions, radius, options = self._horizon_arguments
        return self.KINDS[self.kind](heights, directions, radius, **options, backend=self.backend,
                                     cellsize=(dy, dx), z_factor=self.light.z_factor, rows=rows)

    def level_of(self, heights, dy, dx, progress=None):
        """The level map ``"ilm"`` and ``"shade"`` combine with the light, and its stretch: ``(level, ranges)``.

        The ILM itself (``ranges`` None: :meth:`resolved_on` resolves an
        ``"auto"`` contrast on it), or with :attr:`scale_weights` the weighted
        map of every scale stretched apart (``ranges``: each scale's stretch as
        :func:`ilmshade.lighting.scaled_level` resolved it).
        ``progress(done, total)`` as the in-memory functions take it.
        """
        if self.scale_weights is not None:
            from ..terrain import as_grid

            grid, dy, dx = as_grid(heights, (dy, dx), self.light.z_factor)
            return lighting.scaled_level(grid, dy, dx, self.ilm, self.scale_weights, self.contrast,
                                         self.backend, progress=progress, overview=self.overview)
        if self.scale is not None:
            return next(self.pass_levels(heights, dy, dx)), None
        level = ilm_module.intensity_level_map(heights, backend=self.backend, params=self.ilm, cellsize=(dy, dx),
                                               z_factor=self.light.z_factor, progress=progress)
        return level, None

    def resolved_on(self, level, ranges=None) -> WindowProduct:
        """This product with its contrast resolved on the whole raster's ``level`` (:meth:`level_of`).

        ``ranges``: the scales' stretch :meth:`level_of` gave, for a look with scale weights.
        """
        if self.scale_weights is not None:
            return self if ranges is None else self.with_contrast_range(ranges)
        if self.contrast != "auto":
            return self
        from ..contrast import resolve_contrast

        return self.with_contrast_range(resolve_contrast(self.contrast, level))

    @property
    def needs_contrast_range(self) -> bool:
        """Whether the stretch is ``"auto"``, whose two numbers come from the whole raster's ILM."""
        return self.kind in ("ilm", "shade") and self.contrast == "auto"

    @property
    def ilm_product(self) -> WindowProduct:
        """The product of the ILM alone, with these ILM parameters (the first pass of ``"auto"``)."""
        return dataclasses.replace(self, kind="ilm", ramp=None, contrast="none", scale_weights=None)

    @property
    def contrast_passes(self) -> list[WindowProduct]:
        """The ILM products whose darkening histograms resolve ``"auto"``: the ILM's, or one per scale.

        With :attr:`scale_weights` every scale is stretched over its own range,
        so each scale's ILM is a pass of its own.
        """
        if self.scale_weights is None:
            return [self.ilm_product]
        from ..rays import resolve_levels

        return [dataclasses.replace(self.ilm_product, scale=index)
                for index in range(len(resolve_levels(self.ilm.levels)))]

    def pass_levels(self, heights, dy, dx, keep=None, rows=None):
        """The ILM of every :attr:`contrast_passes` of one window, one at a time (a generator).

        ``keep``: ``(rows, cols)`` slices of the window's cells that are
        wanted (a tile's, without its halo); each scale is then computed on
        them and its own halo only, and the arrays have their shape. The
        scales share what they can: the far scales of a look take their near
        levels from the longest scale on the grid
        (:func:`ilmshade.scales.scale_levels`). ``rows``: of the wanted
        cells, these rows only (increasing, from the first wanted row): the
        rows a streamed ``"auto"`` contrast counts (:func:`ilmshade.contrast.sample_rows`).
        """
        from ..terrain import as_grid

        if self.scale_weights is None and self.scale is None:
            if rows is None:
                level = self.ilm_product(heights, dy, dx)
                yield level if keep is None else level[keep]
                return
            wanted = keep if keep is not None else (slice(0, heights.shape[0]), slice(0, heights.shape[1]))
            first = wanted[0].start or 0
            level = ilm_module.intensity_level_map(heights, backend=self.backend, params=self.ilm,
                                                   cellsize=(dy, dx), z_factor=self.light.z_factor,
                                                   rows=first + np.asarray(rows, dtype=np.intp))
            yield level[:, wanted[1]]
            return
        grid, dy, dx = as_grid(heights, (dy, dx), self.light.z_factor)
        yield from scales.scale_levels(grid, dy, dx, self.ilm, self.overview, self.backend, keep=keep,
                                       only=self.scale, rows=rows)

    def from_levels(self, heights, dy, dx, levels) -> np.ndarray:
        """The product of one window whose ILMs are known: ``levels[k]`` is ``contrast_passes[k]`` of it.

        Equals ``self(heights, dy, dx)`` cell for cell (every step after the
        ILMs is the same function, on the same numbers); only the rays are not
        walked again. A streamed ``"auto"`` keeps its first pass's ILMs for
        this (:func:`ilmshade.tiled.stream.stream_raster`). ``levels`` has the
        window's shape (a halo cell's value is never read but by itself).
        """
        if not self._uses_level:
            return self(heights, dy, dx)
        if self.scale_weights is not None:
            level = lighting.scaled_level(heights, dy, dx, self.ilm, self.scale_weights, self.contrast,
                                          self.backend, levels=levels, overview=self.overview)[0]
        else:
            level = levels[0]
        return self.from_level(heights, dy, dx, level)

    def from_level(self, heights, dy, dx, level) -> np.ndarray:
        """The product of one window whose level map is known (a look's scales already weighted,
        :func:`ilmshade.lighting.scaled_level`; or its one ILM), of the window's shape: what
        :meth:`from_levels` does once it has it."""
        if not self._uses_level:
            return self(heights, dy, dx)
        return self(heights, dy, dx, level=np.asarray(level, dtype=np.float32))

    @property
    def _uses_level(self) -> bool:
        """Whether a window's product takes a level map (not Lambert alone, nor a shade of strength 0)."""
        return self.kind in ("ilm", "shade") and not (self.kind == "shade" and self.strength == 0.0)

    def with_contrast_range(self, contrast_range) -> WindowProduct:
        """The same product with ``"auto"`` resolved to ``(low, high)`` (None: no data, no stretch).

        With :attr:`scale_weights`: a list of one range per scale (:attr:`contrast_passes`).
        """
        if self.scale_weights is not None:
            return dataclasses.replace(self, contrast=tuple(None if r is None else tuple(r) for r in contrast_range))
        return dataclasses.replace(self, contrast="none" if contrast_range is None else tuple(contrast_range))

    @property
    def contrast_ranges(self):
        """The stretch as resolved: ``(low, high)``, one per scale with scale weights, or None for none."""
        return None if isinstance(self.contrast, str) else self.contrast

    def describe(self) -> tuple[str, str, str]:
        """``(name, long name, units)`` of what it computes, for a DataArray of the result."""
        if self.kind == "shade" and self.ramp is not None:
            return "shade_color", "shaded colour (colour × Lambert × ILM)", "1"
        return {"ilm": ("ilm", "Intensity Level Map", "1"),
                "lambert": ("lambert", "Lambertian intensity", "1"),
                "lambert_bytes": ("lambert_bytes", "Lambertian intensity as gdaldem bytes (0 = nodata)", "1"),
                "shade": ("shade", "shaded intensity (Lambert × ILM)", "1"),
                "svf": ("svf", "sky-view factor", "1"),
                "openness": ("openness", "positive openness", "degrees")}[self.kind]


def walked_together(products) -> bool:
    """Whether ``products`` are the sky-view factor and positive openness of the same rays, which
    :func:`compute_together` computes from one walk."""
    products = list(products)
    return (sorted(p.kind for p in products) == ["openness", "svf"] and products[0].horizon == products[1].horizon
            and products[0].light.z_factor == products[1].light.z_factor
            and products[0].backend == products[1].backend)


def horizons_only(products) -> bool:
    """Whether every product of ``products`` is a horizon product (the sky-view factor, openness), which
    :func:`compute_together` computes on some rows."""
    return all(p.kind in ("svf", "openness") for p in products)


def compute_together(products, heights, dy, dx, rows=None) -> list[np.ndarray]:
    """Every product of ``products`` on the same heights, sharing what they can: ``[result, ...]``.

    The sky-view factor and positive openness of the same rays come from one
    walk (:func:`ilmshade.horizon.sky_view_and_openness`; :func:`walked_together`);
    any other products are computed one by one. ``rows``: of those rows only,
    for horizon products (:func:`horizons_only`; the rays walked from them alone).
    """
    products = list(products)
    if walked_together(products):
        directions, radius, options = products[0]._horizon_arguments
        svf, openness = horizon_module.sky_view_and_openness(
            heights, directions, radius, **options, backend=products[0].backend, cellsize=(dy, dx),
            z_factor=products[0].light.z_factor, rows=rows)
        return [svf if p.kind == "svf" else openness for p in products]
    if rows is None:
        return [product(heights, dy, dx) for product in products]
    if not horizons_only(products):
        raise ValueError("only the sky-view factor and openness are computed on some rows")
    return [product.horizon_product(heights, dy, dx, rows) for product in products]
