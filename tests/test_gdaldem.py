"""Lambert against ``gdaldem hillshade`` (SPEC §3: interior cells within ±1 byte level).

The rasters are written to GeoTIFF with rasterio and shaded by the real
``gdaldem`` (GDAL's command-line tool); ours goes through
``intensity_to_byte(lambert(...))``.

Edge cells differ by design: SPEC §3 gives missing window cells the nearest
in-grid cell, while ``gdaldem -compute_edges`` extrapolates linearly
(``2a − b``). Our edges are checked exactly against gdaldem run on the
edge-padded raster, and their distance from ``-compute_edges`` is recorded,
not asserted to be small.
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from ilmshade.datasets import jacksboro_dem, mountains_and_valleys
from ilmshade.encoding import intensity_to_byte
from ilmshade.lighting import lambert

rasterio = pytest.importorskip("rasterio")

#: gdaldem's ``-s`` for metres of height over degrees of latitude/longitude.
METRES_PER_DEGREE = 111120.0

LIGHTS = [  # azimuth, altitude, z-factor
    (315, 45, 1),
    (90, 30, 1),
    (200, 70, 1),
    (315, 45, 2),
    (10, 5, 3),
]



def north_up(west, north, dx, dy):
    """A north-up transform (rasterio's from_origin without its deprecation warning)."""
    from affine import Affine

    return Affine(dx, 0.0, west, 0.0, -dy, north)


def write_geotiff(path, z, transform, crs, dtype="float32", nodata=None):
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1,
                       dtype=dtype, transform=transform, crs=crs, nodata=nodata) as dst:
        dst.write(np.asarray(z).astype(dtype), 1)


def hillshade(gdaldem, src, out, azimuth, altitude, zf, *extra):
    cmd = [gdaldem, "hillshade", str(src), str(out), "-q", "-az", str(azimuth),
           "-alt", str(altitude), "-z", str(zf), *map(str, extra)]
    subprocess.run(cmd, check=True, capture_output=True)
    with rasterio.open(out) as ds:
        assert ds.dtypes[0] == "uint8"
        return ds.read(1).astype(np.int64)


def record(request, name, value):
    """Attach a measured number to the test's report (shown in junit XML)."""
    request.node.user_properties.append((name, value))


def assert_close_to_gdaldem(diff):
    """SPEC §3: within one level; and the ±1 cases are rare rounding, not a bias."""
    assert diff.max() <= 1, f"differs by up to {diff.max()} levels"
    assert (diff > 0).mean() < 0.01, f"{(diff > 0).mean():.1%} of the cells differ"


def interior(a):
    return a[1:-1, 1:-1]


def edges(a):
    mask = np.ones(a.shape, dtype=bool)
    mask[1:-1, 1:-1] = False
    return a[mask]


@pytest.fixture(scope="module")
def jacksboro_tif(tmp_path_factory):
    hm = jacksboro_dem()
    path = tmp_path_factory.mktemp("jacksboro") / "in.tif"
    write_geotiff(path, hm.z, hm.transform, "EPSG:4326")
    return hm, path


@pytest.fixture(scope="module")
def projected_tif(tmp_path_factory):
    hm = mountains_and_valleys((90, 110), seed=5)
    transform = north_up(500000.0, 4000000.0, 30.0, 30.0)
    path = tmp_path_factory.mktemp("projected") / "in.tif"
    write_geotiff(path, hm.z, transform, "EPSG:32617")
    return hm, path


@pytest.mark.parametrize("azimuth, altitude, zf", LIGHTS)
def test_geographic_dem_matches_gdaldem(gdaldem, jacksboro_tif, tmp_path, azimuth, altitude, zf,
                                        request):
    hm, src = jacksboro_tif
    ref = hillshade(gdaldem, src, tmp_path / "out.tif", azimuth, altitude, zf,
                    "-s", METRES_PER_DEGREE)
    # gdaldem's -s: the transform's pixel size times the scale, no per-row conversion.
    cells = (abs(hm.transform.e) * METRES_PER_DEGREE, hm.transform.a * METRES_PER_DEGREE)
    ours = intensity_to_byte(lambert(hm, azimuth, altitude, cellsize=cells, z_factor=zf))
    diff = np.abs(ours.astype(np.int64) - ref)
    record(request, "max_interior_byte_difference", int(interior(diff).max()))
    assert_close_to_gdaldem(interior(diff))
    # gdaldem leaves the border as nodata (0) without -compute_edges.
    assert np.all(edges(ref) == 0)
    assert np.all(ours >= 1)


@pytest.mark.parametrize("azimuth, altitude, zf", LIGHTS)
def test_projected_dem_matches_gdaldem(gdaldem, projected_tif, tmp_path, azimuth, altitude, zf,
                                       request):
    hm, src = projected_tif
    ref = hillshade(gdaldem, src, tmp_path / "out.tif", azimuth, altitude, zf)
    ours = intensity_to_byte(lambert(hm, azimuth, altitude, z_factor=zf))
    diff = np.abs(ours.astype(np.int64) - ref)
    record(request, "max_interior_byte_difference", int(interior(diff).max()))
    assert_close_to_gdaldem(interior(diff))


def test_int16_input_takes_gdals_integer_path_and_still_matches(gdaldem, tmp_path):
    hm = jacksboro_dem()
    src = tmp_path / "int16.tif"
    write_geotiff(src, hm.z, hm.transform, "EPSG:4326", dtype="int16")
    ref = hillshade(gdaldem, src, tmp_path / "out.tif", 315, 45, 1, "-s", METRES_PER_DEGREE)
    cells = (abs(hm.transform.e) * METRES_PER_DEGREE, hm.transform.a * METRES_PER_DEGREE)
    ours = intensity_to_byte(lambert(hm, cellsize=cells))
    assert_close_to_gdaldem(interior(np.abs(ours.astype(np.int64) - ref)))


@pytest.mark.parametrize("azimuth, altitude, zf", [(315, 45, 1), (90, 30, 1), (200, 70, 2)])
def test_rectangular_cells_and_nodata_holes(gdaldem, tmp_path, azimuth, altitude, zf):
    # dx ≠ dy takes gdaldem's general (not same-resolution) path; holes test
    # the nodata rule: with -compute_edges gdaldem, like us, replaces a
    # nodata neighbour by the centre cell's height.
    z = mountains_and_valleys((90, 110), seed=5).z.astype(np.float64)
    z[20:25, 30:33] = np.nan
    z[50, 60] = np.nan
    z[40:42, 1:3] = np.nan
    z[:, 100] = np.nan
    src = tmp_path / "holes.tif"
    write_geotiff(src, np.where(np.isnan(z), -9999.0, z), north_up(500000, 4000000, 20, 30),
                  "EPSG:32617", nodata=-9999)
    ours = intensity_to_byte(lambert(z, azimuth, altitude, cellsize=(30.0, 20.0), z_factor=zf))
    ref = hillshade(gdaldem, src, tmp_path / "out.tif", azimuth, altitude, zf, "-compute_edges")
    assert np.array_equal(ours == 0, ref == 0), "nodata cells differ"
    assert_close_to_gdaldem(interior(np.abs(ours.astype(np.int64) - ref)))
    # Without -compute_edges gdaldem drops every cell touching a hole; the
    # rest must still agree.
    plain = hillshade(gdaldem, src, tmp_path / "plain.tif", azimuth, altitude, zf)
    keep = plain > 0
    assert keep.sum() > 0.8 * z.size
    assert_close_to_gdaldem(np.abs(ours.astype(np.int64) - plain)[keep])


@pytest.mark.parametrize("azimuth, altitude, zf", [(315, 45, 1), (90, 30, 2)])
def test_edges_equal_gdaldem_on_the_edge_padded_raster(gdaldem, projected_tif, tmp_path,
                                                       azimuth, altitude, zf):
    # Our edge rule (nearest in-grid cell) made explicit: pad by one cell with
    # np.pad(mode="edge") and let gdaldem shade the padded raster; its
    # interior is then our whole raster, edges included.
    hm, _ = projected_tif
    padded = np.pad(hm.z, 1, mode="edge")
    src = tmp_path / "padded.tif"
    write_geotiff(src, padded, north_up(500000.0 - 30, 4000000.0 + 30, 30.0, 30.0), "EPSG:32617")
    ref = hillshade(gdaldem, src, tmp_path / "out.tif", azimuth, altitude, zf)
    ours = intensity_to_byte(lambert(hm, azimuth, altitude, z_factor=zf)).astype(np.int64)
    assert_close_to_gdaldem(np.abs(ours - interior(ref)))


@pytest.mark.parametrize("which", ["geographic", "projected"])
def test_edges_against_compute_edges_are_recorded(gdaldem, jacksboro_tif, projected_tif, tmp_path,
                                                  which, request):
    # Informative: gdaldem -compute_edges extrapolates (2a − b) where we copy the
    # edge cell (SPEC §3), so edge cells differ where the terrain is steep at the
    # border. Interior cells are unaffected by -compute_edges and must still agree.
    if which == "geographic":
        hm, src = jacksboro_tif
        extra = ("-s", METRES_PER_DEGREE)
        cells = (abs(hm.transform.e) * METRES_PER_DEGREE, hm.transform.a * METRES_PER_DEGREE)
    else:
        hm, src = projected_tif
        extra = ()
        cells = None
    ref = hillshade(gdaldem, src, tmp_path / "out.tif", 315, 45, 1, "-compute_edges", *extra)
    ours = intensity_to_byte(lambert(hm, cellsize=cells)).astype(np.int64)
    diff = np.abs(ours - ref)
    assert_close_to_gdaldem(interior(diff))
    assert np.all(edges(ref) > 0)
    record(request, "max_edge_byte_difference_vs_compute_edges", int(edges(diff).max()))
    record(request, "mean_edge_byte_difference_vs_compute_edges", float(edges(diff).mean()))
    # Loose: the two edge rules estimate the same slope from the same cells,
    # so they agree on most edge cells; a sign or orientation bug would not.
    assert np.median(edges(diff)) <= 10
    corr = np.corrcoef(edges(ours).astype(float), edges(ref).astype(float))[0, 1]
    assert corr > 0.8


def test_a_plane_shows_why_the_edge_rules_differ(gdaldem, tmp_path):
    # On a tilted plane, extrapolation is exact at the edges and edge copying
    # halves the gradient across the edge: hand-checkable.
    z = np.tile(np.arange(6, dtype=np.float64) * 30.0, (5, 1))  # 45° rising east, 30 m cells
    src = tmp_path / "plane.tif"
    write_geotiff(src, z, north_up(0, 150, 30, 30), "EPSG:32617")
    ref = hillshade(gdaldem, src, tmp_path / "out.tif", 270, 45, 1, "-compute_edges")
    ours = intensity_to_byte(lambert(z, 270, 45, cellsize=30.0)).astype(np.int64)
    half = np.degrees(np.arctan(0.5))                # slope tan⁻¹(½): half the gradient
    halved = np.rint(1 + 254 * np.cos(np.radians(45 - half)))
    # gdaldem: every cell faces the light square on (255), except the four
    # corners, where it copies along the edge row instead of extrapolating.
    corners = (np.array([0, 0, -1, -1]), np.array([0, -1, 0, -1]))
    expected_ref = np.full(z.shape, 255)
    expected_ref[corners] = halved
    assert np.array_equal(ref, expected_ref)
    # Ours: the interior columns are exact, both edge columns see half the gradient.
    assert np.all(ours[:, 1:-1] == 255)
    assert np.all(ours[:, [0, -1]] == halved)
