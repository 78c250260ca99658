"""An image draped over a terrain: an orthophoto, or any georeferenced RGB raster, on the heightmap's grid.

:func:`read_drape` resamples the image onto the grid of a :class:`~ilmshade.terrain.Heightmap`
(one colour per grid point, north-up as the heights) with rasterio's warper, the image's CRS
to the terrain's: averaging where the image's pixels are finer than the grid's cells (an
orthophoto over a DEM), bilinear where they are coarser. The renderer (``render``, ``orbit``,
``view``) and the exported assets (``export``) then light these colours with Lambert × ILM in
place of the colour ramp, as rayshader's overlays are lit.

- Bands: one (gray), two (gray, alpha), three (RGB), or more (RGB, and the band GDAL calls
  alpha, if any). Integer values are scaled by their type's largest value (255 for bytes);
  floating-point ones are taken as 0..1, or 0..255 where any exceeds 1.
- Where the image has no data (outside it, its nodata value, alpha below one half) the colour
  is NaN: the renderer shows the colour ramp there.
- An image without a CRS drapes a terrain without one (a PNG over a ``.npy``), stretched over
  the whole grid; one georeferenced and the other not is refused.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import RasterReadError

__all__ = ["read_drape"]


def _bands(src) -> tuple[list[int], int | None]:
    """(the colour bands, 1-based, three of them; the alpha band or None)."""
    from rasterio.enums import ColorInterp

    interp = list(src.colorinterp)
    alpha = next((i + 1 for i, c in enumerate(interp) if c == ColorInterp.alpha), None)
    colour = [i + 1 for i in range(src.count) if i + 1 != alpha]
    if src.count == 2 and alpha is None:  # gray and alpha without the label
        colour, alpha = [1], 2
    if not colour:
        raise RasterReadError(f"the drape {src.name} has no colour band")
    colour = (colour * 3)[:3] if len(colour) < 3 else colour[:3]
    return colour, alpha


def _scale(values: np.ndarray, dtype) -> np.ndarray:
    """Colour values as 0..1 (NaN kept)."""
    if np.issubdtype(np.dtype(dtype), np.integer):
        return values / float(np.iinfo(np.dtype(dtype)).max)
    with np.errstate(invalid="ignore"):
        top = np.nanmax(values) if np.isfinite(values).any() else 1.0
    return np.clip(values / (255.0 if top > 1.0 else 1.0), 0.0, 1.0)


def _georeferenced(hm) -> bool:
    return hm.crs is not None and hm.transform is not None


def read_drape(path: str | os.PathLike[str], hm) -> np.ndarray:
    """The colours of an image at every grid point of a heightmap.

    Parameters
    ----------
    path : str or path
        Any raster GDAL reads (GeoTIFF, JPEG or PNG with a world file, ...).
    hm : Heightmap
        The terrain; its ``transform`` and ``crs`` place the grid.

    Returns
    -------
    ndarray of float32, shape (rows, cols, 3)
        RGB in 0..1, north-up as ``hm.z``; NaN where the image has no data.

    Raises
    ------
    RasterReadError
        The file cannot be read as a raster, one of the two is georeferenced
        and the other not, or the image does not overlap the terrain.

    Examples
    --------
    >>> import numpy as np, rasterio, tempfile, os
    >>> from rasterio.transform import from_origin
    >>> from ilmshade.terrain import Heightmap
    >>> hm = Heightmap.from_array(np.zeros((4, 4)), transform=from_origin(0, 40, 10, 10), crs="EPSG:32633")
    >>> path = os.path.join(tempfile.mkdtemp(), "red.tif")
    >>> with rasterio.open(path, "w", driver="GTiff", width=8, height=8, count=3, dtype="uint8",
    ...                    crs="EPSG:32633", transform=from_origin(0, 40, 5, 5)) as dst:
    ...     dst.write(np.stack([np.full((8, 8), 255), np.zeros((8, 8)), np.zeros((8, 8))]).astype("uint8"))
    >>> read_drape(path, hm)[0, 0].tolist()
    [1.0, 0.0, 0.0]
    """
    import warnings

    import rasterio
    from rasterio.errors import NotGeoreferencedWarning, RasterioError

    name = os.fspath(path)
    rows, cols = hm.shape
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            src = rasterio.open(name)
    except (RasterioError, OSError) as exc:
        why = " ".join(str(exc).split()) or type(exc).__name__
        raise RasterReadError(f"cannot read the drape {name}: {why}") from None
    with src:
        colour, alpha = _bands(src)
        bands = colour + ([alpha] if alpha is not None else [])
        image_geo = src.crs is not None
        if image_geo != _georeferenced(hm):
            has, lacks = ("the image", "the terrain") if image_geo else ("the terrain", "the image")
            raise RasterReadError(f"cannot drape {name}: {has} has a CRS and {lacks} has none, so the "
                                  "one cannot be placed on the other")
        try:
            if image_geo:
                out = _warp(src, bands, hm, name)
            else:  # neither is placed: the image stretched over the grid
                from rasterio.enums import Resampling

                out = src.read(bands, out_shape=(len(bands), rows, cols), resampling=Resampling.average,
                               masked=True).astype(np.float64).filled(np.nan)
        except RasterioError as exc:
            raise RasterReadError(f"cannot read the drape {name}: {' '.join(str(exc).split())}") from None
        dtype = src.dtypes[colour[0] - 1]
        alpha_dtype = src.dtypes[alpha - 1] if alpha is not None else None
    rgb = _scale(out[:3], dtype)
    if alpha is not None:
        rgb[:, _scale(out[3], alpha_dtype) < 0.5] = np.nan
    missing = np.isnan(rgb).any(axis=0)
    if missing.all():
        raise RasterReadError(f"the drape {name} does not overlap the terrain (or holds no data over it)")
    rgb[:, missing] = np.nan
    return np.ascontiguousarray(np.moveaxis(rgb, 0, -1), dtype=np.float32)


def _warp(src, bands: list[int], hm, name: str) -> np.ndarray:
    """The bands resampled onto the terrain's grid (float64, NaN where nothing lands)."""
    import rasterio
    from rasterio.enums import Resampling
    from rasterio.warp import reproject, transform_bounds

    rows, cols = hm.shape
    t = hm.transform
    west, north = t.c, t.f
    east, south = west + cols * t.a, north + rows * t.e
    left, bottom, right, top = transform_bounds(src.crs, hm.crs, *src.bounds, densify_pts=21)
    if right <= min(west, east) or left >= max(west, east) or top <= min(north, south) \
            or bottom >= max(north, south):
        raise RasterReadError(
            f"the drape {name} does not overlap the terrain: the image covers x {left:,.6g}..{right:,.6g}, "
            f"y {bottom:,.6g}..{top:,.6g}, the terrain x {min(west, east):,.6g}..{max(west, east):,.6g}, "
            f"y {min(north, south):,.6g}..{max(north, south):,.6g} (in the terrain's CRS)")
    # Finer image pixels than grid cells: average them; coarser: bilinear.
    pixel = max((right - left) / max(src.width, 1), (top - bottom) / max(src.height, 1))
    resampling = Resampling.average if pixel < min(abs(t.a), abs(t.e)) else Resampling.bilinear
    out = np.full((len(bands), rows, cols), np.nan, dtype=np.float64)
    reproject(source=rasterio.band(src, bands), destination=out, dst_transform=t, dst_crs=hm.crs,
              src_nodata=src.nodata, dst_nodata=np.nan, resampling=resampling)
    return out

