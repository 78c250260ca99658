"""Lambert against ``gdaldem hillshade`` (SPEC §3: every cell within ±1 byte level).

The rasters are written to GeoTIFF with rasterio and shaded by the real
``gdaldem`` (GDAL's command-line tool); ours goes through
``intensity_to_byte(lambert(...))`` or ``lambert_bytes``.

Every light mode and gradient algorithm (``-multidirectional``, ``-combined``,
``-igor``, ``-alg``) is held to gdaldem with the same flags and
``-compute_edges`` on every cell — the edge ring and the neighbours of nodata
included — on seeded rough DEMs with holes, projected (square and rectangular
cells) and geographic (``-s 111120``); ``edges="nodata"`` to gdaldem without
``-compute_edges``. The largest difference of each region is recorded.
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from ilmshade.datasets import jacksboro_dem, mountains_and_valleys
from ilmshade.encoding import intensity_to_byte
from ilmshade.lighting import lambert, lambert_bytes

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
    assert_close_to_gdaldem(np.abs(ours.astype(np.int64) - ref))  # edges included
    # Without -compute_edges gdaldem drops every cell touching a hole; the
    # rest must still agree.
    plain = hillshade(gdaldem, src, tmp_path / "plain.tif", azimuth, altitude, zf)
    keep = plain > 0
    assert keep.sum() > 0.8 * z.size
    assert_close_to_gdaldem(np.abs(ours.astype(np.int64) - plain)[keep])


@pytest.mark.parametrize("which", ["geographic", "projected"])
def test_edges_match_compute_edges(gdaldem, jacksboro_tif, projected_tif, tmp_path, which, request):
    # SPEC §3: the edge ring takes gdaldem -compute_edges' rule (the missing cells
    # extrapolated, 2a − b), so the whole raster agrees, edges included.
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
    assert np.all(edges(ref) > 0)
    record(request, "max_edge_byte_difference_vs_compute_edges", int(edges(diff).max()))
    assert_close_to_gdaldem(diff)


def test_a_plane_is_exact_at_the_edges_but_for_the_corners(gdaldem, tmp_path):
    # On a tilted plane, extrapolation is exact at the edges; gdaldem's corners
    # extrapolate the missing row only and copy the edge column, which halves
    # the gradient across them: hand-checkable, and ours is the same.
    z = np.tile(np.arange(6, dtype=np.float64) * 30.0, (5, 1))  # 45° rising east, 30 m cells
    src = tmp_path / "plane.tif"
    write_geotiff(src, z, north_up(0, 150, 30, 30), "EPSG:32617")
    ref = hillshade(gdaldem, src, tmp_path / "out.tif", 270, 45, 1, "-compute_edges")
    ours = intensity_to_byte(lambert(z, 270, 45, cellsize=30.0)).astype(np.int64)
    half = np.degrees(np.arctan(0.5))                # slope tan⁻¹(½): half the gradient
    halved = np.rint(1 + 254 * np.cos(np.radians(45 - half)))
    corners = (np.array([0, 0, -1, -1]), np.array([0, -1, 0, -1]))
    expected = np.full(z.shape, 255)
    expected[corners] = halved
    assert np.array_equal(ref, expected)
    assert np.array_equal(ours, expected)


# --------------------------------------------------------------------------------------------
# Light modes and gradient algorithms (gdaldem's -multidirectional, -combined, -igor, -alg)
# --------------------------------------------------------------------------------------------

#: ilmshade's mode → gdaldem's flag.
MODE_FLAGS = {"single": (), "multidirectional": ("-multidirectional",), "combined": ("-combined",),
              "igor": ("-igor",)}
ALGORITHM_FLAGS = {"horn": ("-alg", "Horn"), "zevenbergen-thorne": ("-alg", "ZevenbergenThorne")}
GRIDS = ["projected", "rectangular", "geographic"]


def holey_dem(seed, shape=(70, 90)):
    """A rough seeded DEM with nodata: random single cells, blocks, a hole on the edge ring and
    in a corner, and a valid cell alone among nodata."""
    rng = np.random.default_rng(seed)
    z = mountains_and_valleys(shape, seed=seed).z.astype(np.float64)
    z += rng.normal(size=shape) * 15.0
    z[rng.random(shape) < 0.02] = np.nan
    z[10:14, 20:25] = np.nan
    z[0, 30:34] = np.nan            # touching the north edge
    z[-3:, -2:] = np.nan            # the south-east corner
    z[40:43, 0:2] = np.nan          # the west edge
    z[29:32, 59:62] = np.nan
    z[30, 60] = 500.0               # a valid cell alone in a hole
    return z.astype(np.float32).astype(np.float64)


@pytest.fixture(scope="module")
def holey_rasters(tmp_path_factory):
    """(z, path, cellsize for lambert, gdaldem's extra flags) of a seeded holey DEM on each grid."""
    folder = tmp_path_factory.mktemp("holey")
    out = {}
    for seed, grid in enumerate(GRIDS):
        z = holey_dem(seed)
        path = folder / f"{grid}.tif"
        if grid == "geographic":
            dy, dx = 1 / 3600, 1 / 2400
            transform, crs, extra = north_up(-98.0, 33.0, dx, dy), "EPSG:4326", ("-s", METRES_PER_DEGREE)
            cells = (dy * METRES_PER_DEGREE, dx * METRES_PER_DEGREE)
        else:
            dy, dx = (30.0, 30.0) if grid == "projected" else (30.0, 20.0)
            transform, crs, extra, cells = north_up(500000, 4000000, dx, dy), "EPSG:32617", (), (dy, dx)
        write_geotiff(path, np.where(np.isnan(z), -9999.0, z), transform, crs, nodata=-9999)
        out[grid] = (z, path, cells, extra)
    return out


def regions(z):
    """Masks of the valid cells: interior (whole window of data), edge ring, next to nodata."""
    valid = ~np.isnan(z)
    ring = np.zeros(z.shape, dtype=bool)
    ring[[0, -1], :] = ring[:, [0, -1]] = True
    padded = np.pad(~valid, 1)
    near = np.zeros(z.shape, dtype=bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            near |= padded[1 + dr:1 + dr + z.shape[0], 1 + dc:1 + dc + z.shape[1]]
    return {"interior": valid & ~ring & ~near, "edge_ring": valid & ring, "next_to_nodata": valid & near & ~ring}


def gdaldem_flags(mode, algorithm, azimuth, altitude, zf):
    """gdaldem's flags of a mode: it refuses -az with -multidirectional and -alt with -igor."""
    light = () if mode == "multidirectional" else ("-az", azimuth)
    light += () if mode == "igor" else ("-alt", altitude)
    return (*MODE_FLAGS[mode], *ALGORITHM_FLAGS[algorithm], *light, "-z", zf)


def gdaldem_hillshade(gdaldem, src, out, *flags):
    subprocess.run([gdaldem, "hillshade", str(src), str(out), "-q", *map(str, flags)], check=True,
                   capture_output=True)
    with rasterio.open(out) as ds:
        return ds.read(1).astype(np.int64)


@pytest.mark.parametrize("grid", GRIDS)
@pytest.mark.parametrize("algorithm", list(ALGORITHM_FLAGS))
@pytest.mark.parametrize("mode", list(MODE_FLAGS))
def test_every_mode_matches_gdaldem_compute_edges_on_every_cell(gdaldem, holey_rasters, tmp_path, mode,
                                                                algorithm, grid, request):
    z, src, cells, extra = holey_rasters[grid]
    for azimuth, altitude, zf in [(315, 45, 1), (100, 20, 3), (200, 70, 0.5)]:
        ref = gdaldem_hillshade(gdaldem, src, tmp_path / "out.tif", "-compute_edges", *extra,
                                *gdaldem_flags(mode, algorithm, azimuth, altitude, zf))
        ours = lambert_bytes(z, azimuth, altitude, cellsize=cells, z_factor=zf, mode=mode,
                             algorithm=algorithm).astype(np.int64)
        assert np.array_equal(ours == 0, ref == 0), "nodata cells differ"
        diff = np.abs(ours - ref)
        for name, mask in regions(z).items():
            assert mask.any()
            record(request, f"max_{name}_byte_difference_{azimuth}_{altitude}_{zf}", int(diff[mask].max()))
        assert_close_to_gdaldem(diff)


@pytest.mark.parametrize("grid", ["projected", "geographic"])
@pytest.mark.parametrize("algorithm", list(ALGORITHM_FLAGS))
@pytest.mark.parametrize("mode", list(MODE_FLAGS))
def test_edges_nodata_equals_gdaldem_without_compute_edges(gdaldem, holey_rasters, tmp_path, mode, algorithm,
                                                           grid):
    # gdaldem's default: the edge ring and every cell touching nodata are nodata (0).
    z, src, cells, extra = holey_rasters[grid]
    ref = gdaldem_hillshade(gdaldem, src, tmp_path / "out.tif", *extra,
                            *gdaldem_flags(mode, algorithm, 315, 45, 1))
    ours = lambert_bytes(z, cellsize=cells, mode=mode, algorithm=algorithm, edges="nodata").astype(np.int64)
    assert np.all(edges(ref) == 0) and np.all(edges(ours) == 0)
    assert np.array_equal(ours == 0, ref == 0), "nodata cells differ"
    assert_close_to_gdaldem(np.abs(ours - ref))


def cli(*args):
    from click.testing import CliRunner

    from ilmshade.cli import main

    result = CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return result.output


@pytest.mark.parametrize("flags", [(), ("-multidirectional",), ("-combined", "-alg", "ZevenbergenThorne"),
                                   ("-igor",), ("-alg", "ZevenbergenThorne", "-az", "100", "-alt", "30")])
def test_ilmshade_hillshade_matches_gdaldem_on_the_whole_raster(gdaldem, holey_rasters, tmp_path, flags):
    # The command line, gdaldem's own flags: `ilmshade hillshade` against
    # `gdaldem hillshade -compute_edges`, and --edges nodata against plain gdaldem.
    _, src, _, _ = holey_rasters["rectangular"]
    output = cli("hillshade", src, tmp_path / "ours.tif", *flags, "-compute_edges", "-z", "2")
    if flags and flags[0].startswith("-") and flags[0][1:] in MODE_FLAGS:
        assert flags[0][1:] in output  # the result line names the mode
    ref = gdaldem_hillshade(gdaldem, src, tmp_path / "ref.tif", *flags, "-compute_edges", "-z", "2")
    with rasterio.open(tmp_path / "ours.tif") as ds:
        ours = ds.read(1).astype(np.int64)
    assert np.array_equal(ours == 0, ref == 0)
    assert_close_to_gdaldem(np.abs(ours - ref))
    cli("hillshade", src, tmp_path / "plain.tif", *flags, "--edges", "nodata", "-z", "2")
    ref = gdaldem_hillshade(gdaldem, src, tmp_path / "plain_ref.tif", *flags, "-z", "2")
    with rasterio.open(tmp_path / "plain.tif") as ds:
        ours = ds.read(1).astype(np.int64)
    assert np.array_equal(ours == 0, ref == 0)
    assert_close_to_gdaldem(np.abs(ours - ref))
