"""Reading any raster GDAL knows (GeoTIFF, ESRI ASCII grid, ...), whole or window by window, via rasterio.

One band (or the luminance of RGB bands) as heights: north-up, nodata as NaN
(a nodata value, an alpha band or a mask band), the band's scale and offset
applied, heights converted into the horizontal unit. GeoTIFF writing is
:mod:`.geotiff`.
"""

from __future__ import annotations

import warnings

import numpy as np
import rasterio
from rasterio.enums import ColorInterp, MaskFlags
from rasterio.errors import NotGeoreferencedWarning, RasterioError
from rasterio.windows import Window

from ..errors import RasterReadError
from ..terrain import flip_in_place, flip_transform, flip_window, nodata_values, orientation, orientation_note
from .ascii_grid import check_ascii_grid
from .content import RasterContent, warn_luminance
from .gdal_messages import GDAL_ENV, one_line

_RGB = (ColorInterp.red, ColorInterp.green, ColorInterp.blue)


def _out_dtype(dtype: str) -> np.dtype:
    """The float type heights of a band of ``dtype`` are read as (see terrain.float_heights)."""
    dt = np.dtype(dtype)
    if dt.kind not in "fiub":
        raise TypeError(dt)
    if dt == np.float32 or (dt.kind in "iub" and dt.itemsize <= 2):
        return np.dtype(np.float32)
    return np.dtype(np.float64)


def _gray_max(dtype: str) -> int | None:
    return {"uint8": 255, "uint16": 65535}.get(np.dtype(dtype).name)


def _choose_band(path, src, band):
    """(band index or None for luminance, alpha band index or None)."""
    count = src.count
    interp = tuple(src.colorinterp)
    alpha = [i + 1 for i, ci in enumerate(interp) if ci == ColorInterp.alpha]
    if band is not None:
        if isinstance(band, bool) or not isinstance(band, (int, np.integer)) or not 1 <= band <= count:
            raise RasterReadError(
                f"{path} has {count} band{'s' if count != 1 else ''}; --band {band} is out of range "
                f"(choose 1..{count})"
            )
        return int(band), None
    if count == 1:
        return 1, None
    if interp[:3] == _RGB and all(ci == ColorInterp.alpha for ci in interp[3:]):
        return None, (alpha[0] if alpha else None)
    others = [i + 1 for i in range(count) if i + 1 not in alpha]
    if len(others) == 1 and len(alpha) == 1:
        return others[0], alpha[0]
    raise RasterReadError(f"{path} has {count} bands; choose the height band with --band N (1..{count})")


def _apply_mask(z, mask):
    if mask is not None:
        z[mask == 0] = np.nan


def _rescale(z: np.ndarray, scale: float, offset: float, block: int = 1 << 16) -> None:
    """``z = z · scale + offset`` in place, each cell computed in float64 and rounded once."""
    flat = z.reshape(-1)  # z is a fresh C-contiguous array from rasterio: a view
    for start in range(0, flat.size, block):
        part = flat[start:start + block]
        part[...] = part.astype(np.float64) * scale + offset


#: Vertical units ilmshade converts, in metres (lower-case spellings GDAL files carry).
_UNITS = {}
for _names, _metres in (
        (("m", "metre", "metres", "meter", "meters", "metro", "metros"), 1.0),
        (("ft", "foot", "feet", "international foot", "international feet", "foot (international)",
          "ft (international)", "intl foot"), 0.3048),
        (("us survey foot", "us survey feet", "us-ft", "us ft", "ftus", "ft_us", "foot_us", "us_survey_foot",
          "us foot", "us feet", "survey foot", "survey feet", "u.s. survey foot", "us survey ft"),
         1200.0 / 3937.0),
        (("km", "kilometre", "kilometres", "kilometer", "kilometers"), 1000.0),
        (("cm", "centimetre", "centimetres", "centimeter", "centimeters"), 0.01),
        (("mm", "millimetre", "millimetres", "millimeter", "millimeters"), 0.001)):
    for _name in _names:
        _UNITS[_name] = _metres


def _unit_metres(unit: str) -> float | None:
    """Metres per ``unit`` (as a band or CRS names it), or None for a unit ilmshade does not know."""
    return _UNITS.get(" ".join(unit.replace("_", " ").split()).lower(), _UNITS.get(unit.strip().lower()))


def _horizontal_units(crs, transform):
    """(name, metres per unit) of the cell size ilmshade derives, or None when not known."""
    if transform is None or crs is None:
        return None  # cell size in pixels or in the transform's unnamed units
    if crs.is_geographic:
        return ("metre", 1.0)  # degrees converted to metres per row
    try:
        name, factor = crs.linear_units_factor
    except Exception:  # CRSError and exotic CRSs: unknown
        return None
    return (str(name), float(factor)) if factor and np.isfinite(factor) and factor > 0 else None


def vertical_units(name: str, unit: str, crs, transform, convert: bool):
    """The factor heights in ``unit`` are multiplied by, a warning to show, and the note for ``info``.

    Heights in a unit other than the horizontal cell size's are converted into
    it when both are known (``convert``: no ``--cellsize`` or ``-s``, which
    state the units themselves); a unit that is not known is warned about.

    Examples
    --------
    >>> from rasterio.crs import CRS
    >>> from affine import Affine
    >>> factor, warning, note = vertical_units("dem.tif", "ft", CRS.from_epsg(32633), Affine.identity(), True)
    >>> factor, note
    (0.3048, 'ft converted to metre (heights × 0.3048)')
    """
    unit = (unit or "").strip()
    if not unit:
        return 1.0, None, None
    if not convert:
        return 1.0, None, f"{unit} (not converted: the cell size was given with --cellsize or -s)"
    metres = _unit_metres(unit)
    if metres is None:
        return 1.0, (f"{name}: the band's vertical unit {unit!r} is not one ilmshade knows, so the heights "
                     "cannot be converted to the horizontal unit; they are used as they are (state the "
                     "units with -s or --cellsize)"), f"{unit} (unknown: not converted)"
    horizontal = _horizontal_units(crs, transform)
    if horizontal is None:
        return 1.0, None, f"{unit} (horizontal unit unknown: not converted)"
    h_name, h_metres = horizontal
    factor = metres / h_metres
    if abs(factor - 1.0) < 1e-12:
        return 1.0, None, f"{unit}, as the cell size"
    text = f"{factor:.10g}"
    return factor, (f"{name}: heights are in {unit} but the cell size is in {h_name}; converting the "
                    f"heights to {h_name} (× {text})"), f"{unit} converted to {h_name} (heights × {text})"


class WindowedRaster:
    """One band of a GDAL raster (or the luminance of its RGB bands), read window by window.

    Opening reads the header only: size, georeference, which band holds the
    heights and how its nodata is marked. :meth:`read` then reads any window
    with the same rules as :func:`read` (nodata value, alpha band, mask band,
    RGB luminance), so a raster read in windows is, cell for cell, the raster
    read whole. The object holds no open file (each read opens the file), so
    it can be sent to other threads, processes or dask workers that see the
    same path.

    What is read is what the file means: windows and heights are north-up
    whatever the file's order (``transform`` is the north-up transform,
    ``file_transform`` the file's, ``flipped`` = (rows, cols) reversed in
    the file); heights are ``raw · scale + offset`` of the band's metadata
    (``height_scale``), times ``unit_factor`` when the band's unit differs
    from the horizontal one (:func:`vertical_units`); an ESRI ASCII grid's
    text is checked first (:func:`ilmshade.io.ascii_grid.check_ascii_grid`).

    Parameters
    ----------
    path : str or os.PathLike
        Any raster GDAL reads.
    band : int, optional
        1-based band; see :func:`ilmshade.io.read_heightmap`.
    convert_units : bool
        Convert heights into the horizontal unit (False when the user gives
        the cell size: ``--cellsize``, ``-s``). :meth:`warn` says so.

    Raises
    ------
    RasterReadError
        Not a raster GDAL can read, a band to choose, a band that is not
        numbers, an ESRI ASCII grid whose rows do not hold ncols numbers.
    """

    def __init__(self, path, *, band=None, convert_units=True):
        self.path = str(path)
        name = self.path
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            try:
                src = rasterio.open(path)
            except RasterioError as err:
                raise RasterReadError(f"{name} is not a raster GDAL can read ({one_line(err)})") from None
            with src:
                self.rows, self.cols = src.height, src.width
                self.crs = src.crs
                transform = src.transform
                if transform.is_identity:
                    # GDAL's stand-in when there is no geotransform (a real one is never
                    # south-up with unit pixels at 0, 0).
                    transform = None
                # Heights are handed out north-up whatever the file's order (terrain.flip_*).
                self.file_transform = transform
                self.flipped = orientation(transform)
                self.transform = flip_transform(transform, (self.rows, self.cols), self.flipped)
                if src.driver == "AAIGrid" and not name.startswith("/vsi") and "://" not in name:
                    check_ascii_grid(name, rows=self.rows, cols=self.cols)
                b, alpha = _choose_band(name, src, band)
                self.band, self.alpha = b, alpha
                self.bands = [b] if b is not None else [1, 2, 3]
                dtype = src.dtypes[self.bands[0] - 1]
                self.dtype = dtype
                try:
                    self.out_dtype = _out_dtype(dtype)
                except TypeError:
                    raise RasterReadError(
                        f"{name}: band {self.bands[0]} holds {dtype} values; heights must be real numbers "
                        "(convert it with gdal_translate -ot Float32)"
                    ) from None
                self.meta = {
                    "driver": src.driver,
                    "dtype": dtype,
                    "bands": src.count,
                    "band": b if b is not None else "1-3 (luminance of RGB)",
                }
                note = orientation_note(self.flipped)
                if note is not None:
                    self.meta["orientation"] = note
                # Heights = raw · scale + offset (the band's metadata), then × the unit factor.
                scale, offset = (src.scales[b - 1], src.offsets[b - 1]) if b is not None else (1.0, 0.0)
                scale = 1.0 if scale is None else float(scale)
                offset = 0.0 if offset is None else float(offset)
                self.height_scale = None if (scale, offset) == (1.0, 0.0) else (scale, offset)
                if self.height_scale is not None:
                    self.meta["height_scale"] = (f"raw × {scale:.10g} + {offset:.10g} "
                                                 "(the band's scale and offset)")
                unit = (src.units[b - 1] or "") if b is not None else ""
                self.unit_factor, self.units_warning, units_note = vertical_units(
                    name, unit, self.crs, self.transform, convert_units)
                if units_note:
                    self.meta["vertical_units"] = units_note
                # How nodata is marked: "alpha", "nodata" (a value), "mask" (a mask band) or None.
                self.nodata = None
                self.masking = None
                if alpha is not None:
                    self.masking = "alpha"
                    self.meta["mask"] = f"alpha band {alpha}"
                elif b is not None:
                    flags = src.mask_flag_enums[b - 1]
                    if MaskFlags.nodata in flags:
                        self.masking = "nodata"
                        self.nodata = float(src.nodatavals[b - 1])
                    elif MaskFlags.all_valid not in flags:
                        self.masking = "mask"
                        self.meta["mask"] = "mask band"
                elif any(MaskFlags.all_valid not in src.mask_flag_enums[i - 1] for i in self.bands):
                    self.masking = "mask"
                    self.nodata = None if src.nodata is None else float(src.nodata)
                    self.meta["mask"] = "nodata in every band" if self.nodata is not None else "mask band"

    @property
    def luminance(self) -> bool:
        """Whether the heights are the luminance of RGB bands."""
        return self.band is None

    @property
    def gray_max(self) -> int | None:
        """255 or 65535 for 8- and 16-bit bands (gray levels a height range can map), else None.

        None too for bands whose scale, offset or unit make their values heights.
        """
        if self.height_scale is not None or self.unit_factor != 1.0:
            return None
        return _gray_max(self.dtype)

    def warn(self, name=None) -> None:
        """Warn about what the reading changes: RGB to luminance, heights converted between units."""
        if self.luminance:
            warn_luminance(name or self.path)
        if self.units_warning:
            warnings.warn(self.units_warning, UserWarning, stacklevel=3)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        return self.rows, self.cols

    def read(self, window=None, out=None) -> np.ndarray:
        """The heights of a window as floats, nodata as NaN.

        Parameters
        ----------
        window : (row_start, row_stop, col_start, col_stop), optional
            The cells to read; default the whole raster.
        out : ndarray, optional
            A C-contiguous array of the window's shape and :attr:`out_dtype`
            to read into and return (a tile thread's, reused tile after tile).

        The window is of the north-up grid: in a south-up or mirrored file it
        is the mirrored window, read and flipped (:attr:`flipped`). Heights
        are ``raw · scale + offset`` of the band (nodata matched on the raw
        values), times :attr:`unit_factor`.

        Returns
        -------
        ndarray, float32 or float64 (see :func:`ilmshade.terrain.float_heights`), C-contiguous
        """
        name = self.path
        if window is None:
            win = None
            shape = (self.rows, self.cols)
        else:
            r0, r1, c0, c1 = flip_window(window, self.shape, self.flipped)
            win = Window(c0, r0, c1 - c0, r1 - r0)
            shape = (r1 - r0, c1 - c0)
        if out is not None and (out.shape != shape or out.dtype != self.out_dtype or not out.flags.c_contiguous):
            raise ValueError(f"out must be a C-contiguous {self.out_dtype} array of {shape}; got {out.dtype} "
                             f"{out.shape}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            try:
                with rasterio.Env(**GDAL_ENV), rasterio.open(self.path) as src:
                    if not self.luminance:
                        if out is None:
                            z = src.read(self.band, out_dtype=self.out_dtype, window=win)
                        else:
                            z = src.read(self.band, out=out, window=win)
                        if self.masking == "alpha":
                            _apply_mask(z, src.read(self.alpha, window=win))
                        elif self.masking == "nodata":
                            if not np.isnan(self.nodata):
                                for value in nodata_values(self.nodata, self.dtype):
                                    z[z == value] = np.nan
                        elif self.masking == "mask":
                            _apply_mask(z, src.read_masks(self.band, window=win))
                    else:
                        z = np.zeros(shape, dtype=np.float64)
                        for weight, i in zip((0.299, 0.587, 0.114), self.bands):
                            z += weight * src.read(i, out_dtype=np.float64, window=win)
                        if out is None:
                            z = z.astype(self.out_dtype)
                        else:
                            out[...] = z
                            z = out
                        if self.masking == "alpha":
                            _apply_mask(z, src.read(self.alpha, window=win))
                        elif self.masking == "mask":
                            _apply_mask(z, src.dataset_mask(window=win))
            except RasterioError as err:
                raise RasterReadError(
                    f"{name}: cannot read the pixels ({one_line(err)}); the file may be truncated or corrupt"
                ) from None
        scale, offset = self.height_scale or (1.0, 0.0)
        if (scale, offset, self.unit_factor) != (1.0, 0.0, 1.0):
            _rescale(z, scale * self.unit_factor, offset * self.unit_factor)
        return flip_in_place(z, self.flipped)


def read(path, *, band=None, check_header=None, convert_units=True) -> RasterContent:
    """Read one band (or the luminance of RGB bands) of a GDAL raster, north-up.

    ``check_header(rows, cols, transform, crs)`` is called after the header
    is read and before any pixel is, so it can refuse the raster; it gets the
    north-up transform. ``convert_units``: convert heights into the
    horizontal unit (see :func:`vertical_units`).
    """
    raster = WindowedRaster(path, band=band, convert_units=convert_units)
    if check_header is not None:
        check_header(raster.rows, raster.cols, raster.transform, raster.crs)
    raster.warn()
    z = raster.read()
    return RasterContent(z=z, nodata=raster.nodata, transform=raster.transform, crs=raster.crs,
                         meta=dict(raster.meta), gray_max=raster.gray_max, flipped=raster.flipped)

