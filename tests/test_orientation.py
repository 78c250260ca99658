"""Rasters that are not north-up: south-up (pixel height > 0), mirrored (pixel width < 0), both.

Inside the library heights are always north-up; the reader flips such files
as it reads, and every output is written back on the input's own grid, so an
output overlays its input pixel for pixel (as gdaldem's does). Checked against
``gdaldem hillshade`` on the four orientations of one DEM, in memory and
streamed, and the ILM of a flipped file against the north-up file's ILM mapped
back onto the flipped grid, exactly.
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner

from ilmshade.cli import main
from ilmshade.datasets import mountains_and_valleys
from ilmshade.io import open_raster, read_heightmap, write_raster
from ilmshade.terrain import Heightmap

ROWS, COLS = 48, 56
WEST, NORTH, DX, DY = 500000.0, 4000000.0, 30.0, 20.0
NODATA = -9999.0

#: name → (rows flipped, cols flipped)
ORIENTATIONS = {"north-up": (False, False), "south-up": (True, False), "mirrored": (False, True),
                "both": (True, True)}


def flip(a, rows, cols):
    if rows:
        a = a[::-1]
    if cols:
        a = a[:, ::-1]
    return np.ascontiguousarray(a)


def transform_of(rows, cols, *, west=WEST, north=NORTH, dx=DX, dy=DY, shape=(ROWS, COLS)):
    """The transform of the north-up grid flipped by (rows, cols): the same cells, other order."""
    a, c = (-dx, west + shape[1] * dx) if cols else (dx, west)
    e, f = (dy, north - shape[0] * dy) if rows else (-dy, north)
    return Affine(a, 0.0, c, 0.0, e, f)


def write(path, z, transform, crs="EPSG:32617", nodata=NODATA):
    data = np.where(np.isnan(z), nodata, z).astype("float32")
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1,
                       dtype="float32", crs=crs, transform=transform, nodata=nodata) as dst:
        dst.write(data, 1)
    return path


def run(*args):
    result = CliRunner().invoke(main, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return result


def read(path):
    with rasterio.open(path) as ds:
        return ds.read(1), ds.transform


@pytest.fixture(scope="module")
def north_z():
    z = mountains_and_valleys((ROWS, COLS), seed=7).z.astype(np.float32) * 3
    z[30:33, 10:14] = np.nan  # an off-centre hole: flips show up in the nodata too
    return z


@pytest.fixture(scope="module")
def dems(tmp_path_factory, north_z):
    """orientation → path of the same DEM stored in that orientation."""
    folder = tmp_path_factory.mktemp("orient")
    return {name: write(folder / f"{name}.tif", flip(north_z, *f), transform_of(*f))
            for name, f in ORIENTATIONS.items()}


def gdaldem_hillshade(gdaldem, src, out, az, alt):
    subprocess.run([gdaldem, "hillshade", str(src), str(out), "-q", "-az", str(az), "-alt", str(alt),
                    "-compute_edges"], check=True, capture_output=True)
    return read(out)[0].astype(np.int64)


@pytest.mark.parametrize("name", list(ORIENTATIONS))
def test_reader_gives_north_up_heights_and_transform(dems, north_z, name):
    hm = read_heightmap(dems[name])
    np.testing.assert_array_equal(hm.z, north_z)
    assert hm.transform == transform_of(False, False)
    assert hm.flipped == ORIENTATIONS[name]
    assert hm.file_transform == transform_of(*ORIENTATIONS[name])
    source = open_raster(dems[name], warn=False)
    assert source.transform == transform_of(False, False)
    assert source.file_transform == transform_of(*ORIENTATIONS[name])
    # any window, read streamed, is that window of the north-up heights
    for window in [(0, ROWS, 0, COLS), (5, 18, 3, 41), (40, 48, 49, 56), (0, 1, 0, 1)]:
        r0, r1, c0, c1 = window
        np.testing.assert_array_equal(source.read(window), north_z[r0:r1, c0:c1])
        out = np.full((r1 - r0, c1 - c0), -7.0, dtype=source.reader().dtype)  # a tile thread's array
        assert source.reader().read(window, out=out) is out
        np.testing.assert_array_equal(out, north_z[r0:r1, c0:c1])


@pytest.mark.parametrize("name", ["south-up", "mirrored", "both"])
@pytest.mark.parametrize("az, alt", [(315, 45), (90, 30), (200, 60)])
@pytest.mark.parametrize("streamed", [False, True], ids=["memory", "chunks"])
def test_hillshade_matches_gdaldem(gdaldem, dems, tmp_path, name, az, alt, streamed):
    src = dems[name]
    ref = gdaldem_hillshade(gdaldem, src, tmp_path / "ref.tif", az, alt)
    out = tmp_path / "ours.tif"
    run("hillshade", src, out, "-az", az, "-alt", alt, "-q", *(["--chunks", 16] if streamed else []))
    ours, transform = read(out)
    assert transform == transform_of(*ORIENTATIONS[name])  # the input's own grid
    ours = ours.astype(np.int64)
    assert np.array_equal(ours == 0, ref == 0), "nodata cells differ"
    diff = np.abs(ours - ref)[1:-1, 1:-1]
    assert diff.max() <= 1, f"{name}: differs from gdaldem by up to {diff.max()} levels"
    assert (diff > 0).mean() < 0.01


@pytest.mark.parametrize("name", ["south-up", "mirrored", "both"])
@pytest.mark.parametrize("streamed", [False, True], ids=["memory", "chunks"])
def test_ilm_of_a_flipped_file_is_the_north_up_ilm_on_its_grid(dems, tmp_path, name, streamed):
    extra = ["--chunks", 16] if streamed else []
    run("ilm", dems["north-up"], tmp_path / "north.tif", "-L", 6, "-q", *extra)
    run("ilm", dems[name], tmp_path / "flipped.tif", "-L", 6, "-q", *extra)
    north, _ = read(tmp_path / "north.tif")
    ours, transform = read(tmp_path / "flipped.tif")
    assert transform == transform_of(*ORIENTATIONS[name])
    np.testing.assert_array_equal(ours, flip(north, *ORIENTATIONS[name]))


def test_shade_png_and_npy_outputs_keep_the_file_grid(dems, tmp_path):
    run("shade", dems["north-up"], tmp_path / "north.npy", "-q")
    run("shade", dems["both"], tmp_path / "both.npy", "-q")
    np.testing.assert_array_equal(np.load(tmp_path / "both.npy"),
                                  flip(np.load(tmp_path / "north.npy"), True, True))


def test_height_output_round_trips_onto_the_input_grid(dems, tmp_path):
    hm = read_heightmap(dems["south-up"])
    out = write_raster(tmp_path / "z.tif", hm, kind="height")
    z, transform = read(out)
    src, src_transform = read(dems["south-up"])
    assert transform == src_transform
    np.testing.assert_array_equal(z, src)


def test_geographic_latitudes_follow_the_north_up_rows(tmp_path, north_z):
    kw = dict(west=15.0, north=68.0, dx=0.01, dy=0.02)
    north = write(tmp_path / "n.tif", north_z, transform_of(False, False, **kw), crs="EPSG:4326")
    south = write(tmp_path / "s.tif", north_z[::-1], transform_of(True, False, **kw), crs="EPSG:4326")
    a, b = read_heightmap(north), read_heightmap(south)
    assert a.dx[0] < a.dx[-1]  # row 0 is the northernmost, narrowest row
    np.testing.assert_array_equal(a.dx, b.dx)
    np.testing.assert_array_equal(a.dy, b.dy)
    np.testing.assert_array_equal(a.z, b.z)


def test_from_array_normalises_a_flipped_transform(north_z):
    hm = Heightmap.from_array(flip(north_z, True, True), (DY, DX), transform=transform_of(True, True))
    np.testing.assert_array_equal(hm.z, north_z)
    assert hm.transform == transform_of(False, False)
    assert hm.flipped == (True, True)
    assert hm.file_transform == transform_of(True, True)


def test_info_says_how_a_flipped_raster_is_read(dems):
    out = run("info", dems["south-up"]).output
    assert "south-up raster: read flipped to north-up; outputs keep its grid" in out
    assert "read flipped" not in run("info", dems["north-up"]).output
    assert "mirrored" in run("info", dems["mirrored"]).output
