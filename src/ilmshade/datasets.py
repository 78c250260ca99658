"""Built-in terrains: a seeded procedural heightmap and the real USGS DEM matplotlib ships.

Both need no input file, so ``ilmshade demo``, the tests and the benchmarks
run anywhere.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .terrain import Heightmap

if TYPE_CHECKING:
    from numpy.lib.npyio import NpzFile

#: The default seed of the procedural terrain.
DEFAULT_SEED = 7


def mountains_and_valleys(size: int | tuple[int, int] = 200, seed: int = DEFAULT_SEED, *, relief: float = 1000.0,
                          cellsize: float = 30.0) -> Heightmap:
    """A procedural "mountains and valleys" heightmap like the paper's (200×200).

    Smooth fractal noise from a seeded spectrum for the mountains, the
    absolute value of a second field for V-shaped valleys, and a few closed
    pits; heights from 0 to ``relief`` metres on a
    square grid of ``cellsize`` metres.

    Parameters
    ----------
    size : int or (rows, cols)
        Grid size; 200 gives the paper's 40,000 points.
    seed : int
        Random seed; the same seed gives the same terrain on every machine.
    relief : float
        Height of the highest point above the lowest, metres.
    cellsize : float
        Cell size in metres.

    Returns
    -------
    Heightmap

    Examples
    --------
    >>> hm = mountains_and_valleys(64, seed=1)
    >>> hm.shape, round(hm.height_range()[1], 1)
    ((64, 64), 1000.0)
    """
    # numpy's isscalar is a TypeGuard, so mypy narrows the int to numpy's whole scalar union.
    shape: tuple[int, int] = (size, size) if np.isscalar(size) else size  # type: ignore[assignment]
    rows, cols = shape
    rng = np.random.default_rng(seed)
    fy = np.fft.fftfreq(rows)[:, None]
    fx = np.fft.rfftfreq(cols)[None, :]
    f = np.hypot(fy, fx)
    f[0, 0] = 1.0

    def fractal(beta: float, cutoff: float) -> np.ndarray:
        amplitude = f ** -beta
        amplitude[0, 0] = 0.0
        amplitude[f > cutoff] = 0.0  # no features smaller than 1/cutoff cells
        phase = rng.uniform(0.0, 2.0 * np.pi, size=amplitude.shape)
        noise = np.fft.irfft2(amplitude * np.exp(1j * phase), s=(rows, cols))
        return noise / (noise.std() or 1.0)

    # Broad mountains, plus V-shaped valleys where a second field crosses zero.
    z = fractal(2.0, 0.05) + 0.9 * np.abs(fractal(1.8, 0.08))
    # A few closed pits (sinkholes), the case Lambert shading gets wrong.
    yy, xx = np.mgrid[0:rows, 0:cols]
    for _ in range(4):
        cy, cx = rng.uniform(0.15, 0.85) * rows, rng.uniform(0.15, 0.85) * cols
        radius = rng.uniform(0.03, 0.05) * min(rows, cols)
        z -= 1.2 * np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2) / (2 * radius**2))
    z = (z - z.min()) / (np.ptp(z) or 1.0) * relief
    return Heightmap.from_array(z.astype(np.float32), cellsize=cellsize,
                                source=f"procedural mountains and valleys {rows}×{cols}, seed {seed}")


def crater(size: int = 96, *, radius: float = 14.0, depth: float = 60.0, rim: float = 8.0,
           cellsize: float = 10.0) -> Heightmap:
    """A bowl-shaped pit in a flat plain, with a low rim: the case Lambert shading gets wrong.

    The level bottom of the bowl gets the Lambert intensity of the flat plain
    around it under any light; only the ILM tells the pit is deep (the web
    page's test scene, ``tests/test_export_page.py``). Heights: ``−depth · (1 − (r/radius)²)`` inside, plus a rim of
    ``rim`` metres around ``r = radius``; 0 on the plain.

    Parameters
    ----------
    size : int
        Grid side, cells; the pit is at the centre.
    radius : float
        Radius of the bowl, cells.
    depth, rim : float
        Metres below and above the plain.
    cellsize : float
        Cell size in metres.

    Returns
    -------
    Heightmap

    Examples
    --------
    >>> hm = crater(32, radius=6)
    >>> hm.shape, float(hm.z[16, 16]) == float(hm.z.min()), float(hm.z[0, 0])
    ((32, 32), True, 0.0)
    """
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float64)
    centre = (size - 1) / 2.0
    r = np.hypot(yy - centre, xx - centre) / radius
    z = np.where(r < 1.0, -depth * (1.0 - r * r), 0.0) + rim * np.exp(-(((r - 1.0) * radius / 2.0) ** 2))
    z[r > 1.0 + 6.0 / radius] = 0.0  # the plain around the rim is flat
    return Heightmap.from_array(z.astype(np.float32), cellsize=cellsize,
                                source=f"crater {size}×{size}, {depth:g} m deep")


def jacksboro_dem() -> Heightmap:
    """The USGS 3-arc-second DEM of the Jacksboro fault that matplotlib ships.

    344 × 403 cells, int16 metres, geographic (EPSG:4326) with its transform,
    so cell sizes are metres per row on WGS84.

    Returns
    -------
    Heightmap

    Examples
    --------
    >>> hm = jacksboro_dem()
    >>> hm.shape, hm.crs.to_epsg()
    ((344, 403), 4326)
    """
    from affine import Affine
    from matplotlib import cbook

    # matplotlib's stub says ndarray | IO; an .npz file comes back as np.load's NpzFile.
    data: NpzFile = cbook.get_sample_data("jacksboro_fault_dem.npz")  # type: ignore[assignment]
    z = np.asarray(data["elevation"])
    # The file's "ymin" is the northern edge (row 0 is north).
    north = max(float(data["ymin"]), float(data["ymax"]))
    transform = Affine(float(data["dx"]), 0.0, float(data["xmin"]), 0.0, -float(data["dy"]), north)
    return _geographic(z, transform, "USGS Jacksboro fault DEM (matplotlib sample data)")


def _geographic(z: np.ndarray, transform, source: str) -> Heightmap:
    """A north-up WGS84 grid as a Heightmap: metres per row from its transform, and how they were found."""
    from rasterio.crs import CRS

    from .terrain import cellsize_from_transform

    crs = CRS.from_epsg(4326)
    dy, dx, how = cellsize_from_transform(transform, crs, z.shape[0])
    hm = Heightmap.from_array(z, (dy, dx), transform=transform, crs=crs, source=source)
    hm.cellsize_source = how
    return hm


def topobathy_dem() -> Heightmap:
    """The topography and bathymetry grid matplotlib ships: the coast of British Columbia, sea floor included.

    91 × 120 cells of 2 arc-minutes (about 3.7 km × 2.4 km), float32 metres
    from −1437 (sea floor) to 2205, geographic (EPSG:4326), north-up; cells
    below 0 are sea.

    Returns
    -------
    Heightmap

    Examples
    --------
    >>> hm = topobathy_dem()
    >>> hm.shape, hm.crs.to_epsg(), bool(np.nanmin(hm.z) < 0 < np.nanmax(hm.z))
    ((91, 120), 4326, True)
    """
    from affine import Affine
    from matplotlib import cbook

    data: NpzFile = cbook.get_sample_data("topobathy.npz")  # type: ignore[assignment]
    z = np.asarray(data["topo"], dtype=np.float32)
    latitude = np.asarray(data["latitude"], dtype=np.float64)
    longitude = np.asarray(data["longitude"], dtype=np.float64)
    if latitude[1] > latitude[0]:  # rows from the south: north-up as every Heightmap
        z, latitude = z[::-1], latitude[::-1]
    step_x = float(longitude[1] - longitude[0])
    step_y = float(latitude[0] - latitude[1])
    west = float(longitude[0]) - step_x / 2.0
    west = west - 360.0 if west > 180.0 else west
    transform = Affine(step_x, 0.0, west, 0.0, -step_y, float(latitude[0]) + step_y / 2.0)
    return _geographic(np.ascontiguousarray(z), transform, "topography and bathymetry (matplotlib sample data)")
