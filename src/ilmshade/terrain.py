"""The :class:`Heightmap` value and everything about cell sizes (SPEC §1).

A heightmap is a 2-D grid of heights ``z[row, col]``, row 0 at the top (north
for north-up rasters), with a cell size in ground units for every row, and the
georeference it came with. Nodata is NaN inside the library.

Cell sizes are always held per row, as two float64 arrays ``dy`` and ``dx`` of
length ``rows``: projected rasters have the same value in every row, geographic
rasters (degrees) are converted to metres from each row's latitude on the WGS84
ellipsoid, so ``dx`` shrinks with ``cos(latitude)``.
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import IlmshadeError
from .validation import check_z_factor

if TYPE_CHECKING:
    from affine import Affine
    from numpy.typing import ArrayLike
    from rasterio.crs import CRS

#: WGS84 semi-major axis (metres) and flattening.
WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)


def geographic_cellsize(lat_deg: ArrayLike, dlat_deg: float, dlon_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Metres per cell at the given latitudes on the WGS84 ellipsoid.

    Parameters
    ----------
    lat_deg : array_like
        Latitude of each row's centre, degrees, within [-90, 90].
    dlat_deg, dlon_deg : float
        Cell size in degrees of latitude and longitude (positive).

    Returns
    -------
    dy, dx : ndarray of float64
        North-south and east-west size of a cell in metres, per row: the
        meridional and the parallel arc lengths spanned by one cell.

    Examples
    --------
    >>> dy, dx = geographic_cellsize([0.0, 60.0], 1 / 1200, 1 / 1200)
    >>> [round(float(v), 2) for v in dy], [round(float(v), 2) for v in dx]
    ([92.15, 92.84], [92.77, 46.5])
    """
    lat = np.radians(np.asarray(lat_deg, dtype=np.float64))
    s2 = np.sin(lat) ** 2
    w = np.sqrt(1.0 - WGS84_E2 * s2)
    meridional = WGS84_A * (1.0 - WGS84_E2) / w**3  # radius of curvature M
    prime_vertical = WGS84_A / w  # radius of curvature N
    dy = meridional * math.radians(abs(dlat_deg))
    dx = prime_vertical * np.cos(lat) * math.radians(abs(dlon_deg))
    return dy, np.maximum(dx, 0.0)


def float_heights(values: ArrayLike) -> np.ndarray:
    """Heights as a float array: float32 and float64 kept, small types to float32.

    Integers of up to 16 bits (and float16) become float32, which holds them
    exactly; wider integers become float64.

    Examples
    --------
    >>> float_heights(np.array([1, 2], dtype=np.int16)).dtype
    dtype('float32')
    """
    arr = np.asarray(values)
    if arr.dtype.kind not in "fiub":
        raise TypeError(f"heights must be numbers; got an array of dtype {arr.dtype}")
    if arr.dtype in (np.float32, np.float64):
        return arr
    return arr.astype(np.float32 if arr.dtype.itemsize <= 2 else np.float64)


def resolve_cellsize(cellsize: Any, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """Turn any accepted form of ``cellsize`` into per-row ``(dy, dx)`` arrays.

    Parameters
    ----------
    cellsize : float, (dy, dx), or (dy_rows, dx_rows)
        One number for square cells, a pair of numbers, or a pair of arrays
        of length ``rows`` (per-row sizes, as for geographic rasters).
    rows : int
        Number of rows of the grid.

    Returns
    -------
    dy, dx : ndarray of float64, shape (rows,)

    Raises
    ------
    ValueError
        If a size is not finite and positive or an array has the wrong length.

    Examples
    --------
    >>> dy, dx = resolve_cellsize((2.0, 3.0), rows=2)
    >>> dy.tolist(), dx.tolist()
    ([2.0, 2.0], [3.0, 3.0])
    """
    if isinstance(cellsize, (int, float, np.integer, np.floating)):
        size = float(cellsize)  # one number (the usual case): checked without array work
        if not (math.isfinite(size) and size > 0):
            raise ValueError(f"cell size dy must be a positive number of ground units; got {size:g}")
        if not MIN_CELLSIZE <= size <= MAX_CELLSIZE:
            raise ValueError(_cellsize_range_message("dy", size))
        return np.full(rows, size), np.full(rows, size)
    else:
        try:
            parts = tuple(cellsize)
        except TypeError:
            raise TypeError(
                f"cellsize must be a number, a pair (dy, dx) or a pair of per-row arrays; got {cellsize!r}"
            ) from None
        if len(parts) != 2:
            raise ValueError(
                f"cellsize must be a number or a pair (dy, dx); got {len(parts)} values"
            )
    out = []
    for name, value in zip(("dy", "dx"), parts):
        arr = np.asarray(value, dtype=np.float64)
        if arr.ndim == 0:
            arr = np.full(rows, float(arr))
        elif arr.shape != (rows,):
            raise ValueError(
                f"per-row cellsize {name} must have one value per row ({rows}); got shape {arr.shape}"
            )
        # Two reductions: min and max carry NaN along, so they also find a NaN or an inf.
        low, high = float(arr.min()), float(arr.max())
        if not (math.isfinite(low) and math.isfinite(high) and low > 0):
            bad = arr[~(np.isfinite(arr) & (arr > 0))][0]
            raise ValueError(
                f"cell size {name} must be a positive number of ground units; got {bad:g}"
            )
        if not (MIN_CELLSIZE <= low and high <= MAX_CELLSIZE):
            raise ValueError(_cellsize_range_message(name, low if low < MIN_CELLSIZE else high))
        out.append(np.ascontiguousarray(arr))
    return out[0], out[1]


def _cellsize_range_message(name: str, value: float) -> str:
    return f"cell size {name} must be within {MIN_CELLSIZE:g}..{MAX_CELLSIZE:g} ground units; got {value:g}"


def cellsize_from_transform(transform: Affine, crs: CRS | None, rows: int,
                            scale: float | None = None) -> tuple[np.ndarray, np.ndarray, str]:
    """Cell size in ground units from a raster's affine transform and CRS.

    Parameters
    ----------
    transform : affine.Affine
        The raster's transform, no rotation. Sizes are the absolute pixel
        sizes; the per-row latitudes of a geographic raster follow its rows,
        so give the north-up transform of north-up heights (the readers do).
    crs : rasterio.crs.CRS or None
        The raster's CRS; geographic CRSs are converted to metres per row.
    rows : int
        Number of rows.
    scale : float, optional
        gdaldem's ``-s``: ratio of vertical units to horizontal units. When
        given, the cell size is the transform's pixel size times ``scale``
        and no geographic conversion happens (gdaldem's behaviour).

    Returns
    -------
    dy, dx : ndarray of float64, shape (rows,)
    how : str
        A sentence saying how the cell size was derived (shown by ``info``).
    """
    if transform.b != 0 or transform.d != 0:
        raise IlmshadeError(
            "rotated or sheared rasters are not supported; warp the raster to a north-up grid first "
            "(for example with gdalwarp)"
        )
    px, py = abs(transform.a), abs(transform.e)
    if px == 0 or py == 0:
        raise IlmshadeError(f"zero cell size in the raster's transform ({transform.a}, {transform.e})")
    if scale is not None:
        if not (math.isfinite(scale) and scale > 0):
            raise IlmshadeError(f"scale (-s) must be a positive number; got {scale:g}")
        dy, dx = resolve_cellsize((py * scale, px * scale), rows)
        return dy, dx, f"transform pixel size × scale {scale:g}"
    if crs is not None and crs.is_geographic:
        top = transform.f
        bottom = transform.f + rows * transform.e
        if max(abs(top), abs(bottom)) > 90.0 + 1e-9:
            raise IlmshadeError(
                f"geographic raster spans latitudes {min(top, bottom):g}..{max(top, bottom):g}, outside ±90; "
                "its transform or CRS is wrong (projected coordinates tagged as degrees?)"
            )
        lat = transform.f + (np.arange(rows) + 0.5) * transform.e
        dy, dx = geographic_cellsize(lat, py, px)
        dy, dx = resolve_cellsize((dy, dx), rows)
        return dy, dx, (
            f"geographic ({py:g}° × {px:g}°) converted to metres per row on WGS84: "
            f"dy {dy.min():.2f}..{dy.max():.2f} m, dx {dx.min():.2f}..{dx.max():.2f} m"
        )
    dy, dx = resolve_cellsize((py, px), rows)
    units = ""
    if crs is not None:
        try:
            units = f" {crs.linear_units}"
        except Exception:  # pragma: no cover - exotic CRS objects
            units = ""
    return dy, dx, f"from the transform: {py:g} × {px:g}{units}"


# --------------------------------------------------------------------------- orientation
#
# Inside the library heights are always north-up: row 0 is the northernmost row and columns run
# west → east. A file stored south-up (pixel height > 0) or mirrored (pixel width < 0) is
# flipped as it is read, and every output is flipped back onto the file's own grid, so an output
# overlays its input pixel for pixel. ``flipped`` = (rows reversed, columns reversed) relates
# the two grids; flipping is its own inverse.

NOT_FLIPPED = (False, False)


def orientation(transform: Affine | None) -> tuple[bool, bool]:
    """How a raster with ``transform`` is stored relative to north-up: (rows, cols) reversed.

    Rotated or sheared transforms (refused elsewhere) and no transform count as north-up.

    Examples
    --------
    >>> from affine import Affine
    >>> orientation(Affine(1, 0, 0, 0, -1, 10)), orientation(Affine(-1, 0, 5, 0, 1, 0))
    ((False, False), (True, True))
    """
    if transform is None or transform.b != 0 or transform.d != 0:
        return NOT_FLIPPED
    return (bool(transform.e > 0), bool(transform.a < 0))


def flip_transform(transform: Affine | None, shape: tuple[int, int], flipped: tuple[bool, bool]) -> Affine | None:
    """The transform of the same cells with the rows and/or columns of ``flipped`` reversed.

    Examples
    --------
    >>> from affine import Affine
    >>> flip_transform(Affine(2, 0, 100, 0, 3, 50), (4, 5), (True, False))[:6]
    (2.0, 0.0, 100.0, 0.0, -3.0, 62.0)
    """
    if transform is None or not any(flipped):
        return transform
    rows, cols = shape
    a, b, c, d, e, f = tuple(transform)[:6]
    if flipped[0]:
        f, e = f + rows * e, -e
    if flipped[1]:
        c, a = c + cols * a, -a
    return type(transform)(a, b, c, d, e, f)


def flip_window(window: tuple[int, int, int, int], shape: tuple[int, int],
                flipped: tuple[bool, bool]) -> tuple[int, int, int, int]:
    """The window (row0, row1, col0, col1) of the other grid holding the same cells."""
    r0, r1, c0, c1 = (int(v) for v in window)
    rows, cols = shape
    if flipped[0]:
        r0, r1 = rows - r1, rows - r0
    if flipped[1]:
        c0, c1 = cols - c1, cols - c0
    return r0, r1, c0, c1


def flip_grid(array: Any, flipped: tuple[bool, bool], axes: tuple[int, int] = (0, 1)) -> Any:
    """``array`` with the row axis and/or column axis (``axes``) reversed: a view, no copy.

    ``array`` is a numpy or a dask array; the result is of the same kind.
    """
    index = [slice(None)] * np.ndim(array)
    if flipped[0]:
        index[axes[0]] = slice(None, None, -1)
    if flipped[1]:
        index[axes[1]] = slice(None, None, -1)
    return array[tuple(index)] if any(flipped) else array


def flip_in_place(array: np.ndarray, flipped: tuple[bool, bool], block: int = 256) -> np.ndarray:
    """Reverse the rows and/or columns of a 2-D array in place, with temporaries of ``block`` rows."""
    rows = array.shape[0]
    if flipped[1]:
        for start in range(0, rows, block):
            part = array[start:start + block]
            part[...] = part[:, ::-1].copy()
    if flipped[0]:
        half = rows // 2
        for start in range(0, half, block):
            stop = min(start + block, half)
            top = array[start:stop]
            bottom = array[rows - stop:rows - start][::-1]
            saved = top.copy()
            top[...] = bottom
            bottom[...] = saved
    return array


def orientation_note(flipped: Sequence[bool]) -> str | None:
    """The sentence ``info`` shows for a raster that is not north-up, else None."""
    notes: dict[tuple[bool, ...], str] = {
        (True, False): "south-up raster", (False, True): "mirrored raster (columns east to west)",
        (True, True): "south-up, mirrored raster"}
    what = notes.get(tuple(flipped))
    return None if what is None else f"{what}: read flipped to north-up; outputs keep its grid"


@dataclass
class Heightmap:
    """A grid of heights with its cell size and georeference.

    Parameters
    ----------
    z : ndarray, 2-D
        Heights, float32 or float64, NaN where there is no data.
    dy, dx : ndarray of float64, shape (rows,)
        Cell size in ground units per row (see :func:`resolve_cellsize`).
    transform : affine.Affine, optional
        Georeference of the source raster, carried to outputs.
    crs : rasterio.crs.CRS, optional
        Coordinate reference system of the source raster.
    nodata : float, optional
        The source's nodata value (cells holding it are NaN in ``z``).
    cellsize_source : str
        How the cell size was derived, for ``ilmshade info``.
    source : str, optional
        Where the heights came from (a path, or a description).
    meta : dict
        What the reader found (driver, data type, band, mask, height scale and units, ...).
    flipped : (bool, bool)
        How the source file's grid is stored relative to these north-up
        heights: (rows reversed = south-up, columns reversed = mirrored).
        ``transform`` is always north-up; :attr:`file_transform` is the
        file's, and outputs are written back onto that grid. A transform
        that is not north-up given here is normalised: ``z`` (and per-row
        cell sizes) are taken in the transform's order and flipped.

    Examples
    --------
    >>> hm = Heightmap.from_array([[0, 1], [2, 3]], cellsize=(10, 20))
    >>> hm.shape, float(hm.dy[0]), float(hm.dx[0])
    ((2, 2), 10.0, 20.0)
    """

    z: np.ndarray
    dy: np.ndarray
    dx: np.ndarray
    transform: Any = None
    crs: Any = None
    nodata: float | None = None
    cellsize_source: str = "given"
    source: str | None = None
    meta: dict = field(default_factory=dict)
    flipped: tuple = NOT_FLIPPED

    def __post_init__(self):
        z = float_heights(self.z)
        if z.ndim != 2:
            raise ValueError(f"a heightmap must be a 2-D array; got {z.ndim} dimension(s)")
        if z.shape[0] < 1 or z.shape[1] < 1:
            raise ValueError(f"a heightmap must have at least one cell; got shape {z.shape}")
        dy, dx = resolve_cellsize((self.dy, self.dx), z.shape[0])
        self.flipped = tuple(bool(v) for v in self.flipped)
        stored = orientation(self.transform)
        if any(stored):  # a file-order grid: normalise it to north-up
            if any(self.flipped):
                raise ValueError("a heightmap with flipped set must have a north-up transform")
            z = np.ascontiguousarray(flip_grid(z, stored))
            if stored[0]:
                dy, dx = dy[::-1].copy(), dx[::-1].copy()
            self.transform = flip_transform(self.transform, z.shape, stored)
            self.flipped = stored
        self.z = z
        self.dy, self.dx = dy, dx

    @property
    def file_transform(self) -> Affine | None:
        """The transform of the source file's own grid (``transform`` unless the file is flipped)."""
        return flip_transform(self.transform, self.z.shape, self.flipped)

    @classmethod
    def from_array(cls, z: ArrayLike, cellsize: float | tuple[ArrayLike, ArrayLike] = 1.0, *,
                   transform: Affine | None = None, crs: CRS | None = None, nodata: float | None = None,
                   source: str | None = None) -> Heightmap:
        """Wrap an array of heights; ``nodata`` cells become NaN.

        Parameters
        ----------
        z : array_like, 2-D
            Heights.
        cellsize : float, (dy, dx), or per-row arrays
            Cell size in ground units (see :func:`resolve_cellsize`).
        transform, crs : optional
            Georeference to carry to outputs. ``z`` is in the transform's
            order: a south-up or mirrored transform is normalised to north-up
            (``z`` flipped, :attr:`flipped` set; outputs go back onto it).
        nodata : float, optional
            Value in ``z`` that marks missing data.
        source : str, optional
            Description of where the heights came from.
        """
        z = np.array(float_heights(z), copy=True)
        if nodata is not None and not np.isnan(nodata):
            z[z == nodata] = np.nan
        if z.ndim != 2:
            raise ValueError(f"a heightmap must be a 2-D array; got {z.ndim} dimension(s)")
        dy, dx = resolve_cellsize(cellsize, z.shape[0])
        return cls(z, dy, dx, transform=transform, crs=crs, nodata=nodata, source=source)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the grid."""
        return self.z.shape

    @property
    def cellsize(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-row ``(dy, dx)`` in ground units."""
        return self.dy, self.dx

    @property
    def valid(self) -> np.ndarray:
        """Boolean mask of cells that hold data."""
        return ~np.isnan(self.z)

    def height_range(self) -> tuple[float, float]:
        """(min, max) of the heights, ignoring nodata; NaNs if all cells are nodata."""
        if not self.valid.any():
            return (math.nan, math.nan)
        return float(np.nanmin(self.z)), float(np.nanmax(self.z))

    def __repr__(self) -> str:
        """One line: shape, cell size, heights, CRS, nodata share and source (at most 200 characters).

        Examples
        --------
        >>> Heightmap.from_array([[0, 1], [np.nan, 3]], cellsize=(10, 20), source="a test")
        Heightmap(2×2, cell 10 × 20, heights 0..3, no CRS, nodata 25%, source 'a test')
        """
        rows, cols = self.shape
        middle = rows // 2
        cell = f"{float(self.dy[middle]):.6g} × {float(self.dx[middle]):.6g}"
        if not (bool(np.all(self.dx == self.dx[0])) and bool(np.all(self.dy == self.dy[0]))):
            cell += " (middle row)"
        low, high = self.height_range()
        heights = "no data" if math.isnan(low) else f"heights {low:.6g}..{high:.6g}"
        crs = "no CRS"
        if self.crs is not None:
            epsg = self.crs.to_epsg()
            crs = f"EPSG:{epsg}" if epsg is not None else (getattr(self.crs, "name", None) or "a CRS")[:40]
        missing = float(np.isnan(self.z).mean())
        share = f"{missing:.0%}" if missing == 0 or missing >= 0.01 else "<1%"
        text = f"Heightmap({rows}×{cols}, cell {cell}, {heights}, {crs}, nodata {share}"
        if self.source:
            room = 200 - len(text) - len(", source '')")
            source = self.source if len(self.source) <= room else "…" + self.source[-(room - 1):]
            text += f", source {source!r}"
        return text[:199] + ")"

    def _repr_png_(self) -> bytes:
        """A quick look for notebooks: Lambert (light from 315°, 45° up) of the heights, at most 320 px a side."""
        import io

        from PIL import Image

        from .kernels.horn import lambert_reference
        from .light import DEFAULT_LIGHT

        rows, cols = self.shape
        step = max(1, math.ceil(max(rows, cols) / 320))
        z = np.asarray(self.z[::step, ::step], dtype=np.float64)
        dy, dx = self.dy[::step] * step, self.dx[::step] * step
        if z.shape[0] < 2 or z.shape[1] < 2:
            shaded = np.where(np.isnan(z), np.nan, 1.0)
        else:
            shaded = lambert_reference(z, dy, dx, DEFAULT_LIGHT)
        gray = np.where(np.isnan(shaded), 0, np.rint(1 + 254 * np.nan_to_num(shaded))).astype(np.uint8)
        alpha = np.where(np.isnan(shaded), 0, 255).astype(np.uint8)
        out = io.BytesIO()
        Image.fromarray(np.stack([gray, alpha], axis=-1), mode="LA").save(out, format="PNG")
        return out.getvalue()


def as_grid(z: ArrayLike | Heightmap, cellsize: float | tuple[ArrayLike, ArrayLike] | None = None,
            z_factor: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Heights, per-row cell sizes, after z_factor: the inputs every kernel takes.

    Parameters
    ----------
    z : ndarray or Heightmap
        Heights (2-D). NaN is nodata.
    cellsize : optional
        Overrides the Heightmap's cell size; default the Heightmap's, or 1
        for a plain array.
    z_factor : float
        Vertical exaggeration, applied to the heights before anything else.

    Returns
    -------
    z : ndarray, C-contiguous float32 or float64
    dy, dx : ndarray of float64, shape (rows,)
    """
    if isinstance(z, Heightmap):
        heights = z.z
        if cellsize is None:
            cellsize = (z.dy, z.dx)
    else:
        heights = float_heights(z)
        if heights.ndim != 2:
            raise ValueError(f"heights must be a 2-D array; got {heights.ndim} dimension(s)")
        if heights.shape[0] < 1 or heights.shape[1] < 1:
            raise ValueError(f"heights must have at least one cell; got shape {heights.shape}")
    if cellsize is None:
        cellsize = 1.0
    check_z_factor(z_factor)
    dy, dx = resolve_cellsize(cellsize, heights.shape[0])
    check_magnitudes(heights, z_factor)
    if z_factor != 1:
        heights = heights * heights.dtype.type(z_factor)
    return np.ascontiguousarray(heights), dy, dx


#: Largest height (after z_factor) and the range of cell sizes, in ground units, that the
#: kernels take: within them every square, slope and distance they form stays finite, in
#: float32 too (|Δh|² + distance² ≤ 4·10³⁰ + (1.5·10⁶ levels · 10¹²)² < 3.4·10³⁸; Horn's
#: slope ≤ 2·10¹⁵ / 10⁻¹² and its square in float64). Beyond them the results were NaN or
#: 100% nodata (``-z 1e308``, ``--cellsize 1e-320``), so they are refused instead: the
#: heights by :func:`check_magnitudes`, the cell sizes by :func:`resolve_cellsize`.
MAX_HEIGHT = 1e15
MIN_CELLSIZE = 1e-12
MAX_CELLSIZE = 1e12


_checked = threading.local()


@contextlib.contextmanager
def heights_checked():
    """Within it, in this thread, :func:`check_magnitudes` trusts the heights it is given.

    For a streamed tile: its own cells are checked once as it is read, and
    every cell of its halo is another tile's own, checked there (a bad cell
    anywhere fails the run, which then writes nothing), so the functions it
    runs on its window need not check the window again, scale by scale.
    """
    saved = getattr(_checked, "on", False)
    _checked.on = True
    try:
        yield
    finally:
        _checked.on = saved


def check_magnitudes(heights: np.ndarray, z_factor: float = 1.0) -> None:
    """Refuse heights (times ``z_factor``) the kernels' arithmetic would overflow.

    Heights must be finite (NaN is nodata) and, after ``z_factor``, within
    ±:data:`MAX_HEIGHT` (cell sizes are held within :data:`MIN_CELLSIZE` ..
    :data:`MAX_CELLSIZE` by :func:`resolve_cellsize`). Two reductions over the
    heights, no copy; none within :func:`heights_checked`.

    Raises
    ------
    ValueError
        Naming the z-factor (``-z``) and the largest height.

    Examples
    --------
    >>> check_magnitudes(np.array([[1.0, 250.0]]), 1e308)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: z_factor (-z) 1e+308 makes heights overflow: the largest height, 250, times 1e+308 is beyond ...
    """
    if heights.size == 0 or getattr(_checked, "on", False):
        return
    # fmin/fmax skip NaN (nodata) without a warning; NaN only where every cell is nodata.
    low, high = float(np.fmin.reduce(heights, axis=None)), float(np.fmax.reduce(heights, axis=None))
    largest = max(abs(low), abs(high))  # NaN only where every cell is nodata
    if math.isinf(largest):
        raise ValueError(f"heights must be finite numbers (NaN for nodata); found {high if high == largest else low:g}")
    if largest * float(z_factor) > MAX_HEIGHT:
        if z_factor == 1:
            raise ValueError(f"heights must be within ±{MAX_HEIGHT:g} ground units; found {largest:g}")
        raise ValueError(
            f"z_factor (-z) {z_factor:g} makes heights overflow: the largest height, {largest:g}, "
            f"times {z_factor:g} is beyond ±{MAX_HEIGHT:g}; use a z-factor of at most "
            f"{MAX_HEIGHT / largest:.3g}")


#: The largest float32: a nodata written as text near it means it.
FLOAT32_MAX = float(np.finfo(np.float32).max)


def nodata_values(nodata: float, src_dtype: str) -> list[float]:
    """The values that mean nodata in data of ``src_dtype`` whose nodata is ``nodata``.

    A float32 band's nodata written in text as, say, ``-3.40282e+38`` also
    matches the lowest float32, which is what the writer meant.
    """
    values = [float(nodata)]
    if np.dtype(src_dtype) == np.float32 and np.isfinite(nodata):
        if abs(nodata) != FLOAT32_MAX and abs(abs(nodata) - FLOAT32_MAX) < 1e-5 * FLOAT32_MAX:
            values.append(float(np.copysign(FLOAT32_MAX, nodata)))
    return values
