"""What each output carries for nodata (issue 27): one way of marking it per output, and JPEG keeps it.

docs/cli.md, "Nodata in each output": Byte GeoTIFF NoData 0; float32 NaN; with
--alpha an alpha band and no NoData; JPEG an internal mask (its lossy values
cannot hold a nodata value: a void 0 comes back as 1..3); PNG gray 0 (or an
alpha band with --alpha).
"""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner
from rasterio.enums import ColorInterp, MaskFlags

from ilmshade.cli import main

NODATA = -9999.0


@pytest.fixture
def dem(tmp_path):
    """Rough terrain with nodata: a block, scattered cells and a border strip."""
    rng = np.random.default_rng(7)
    z = (np.add.outer(np.arange(64.0), np.arange(80.0)) * 3 + rng.random((64, 80)) * 40).astype(np.float32)
    void = np.zeros(z.shape, bool)
    void[10:30, 20:45] = True
    void[rng.random(z.shape) < 0.03] = True
    void[:, -3:] = True
    z[void] = NODATA
    path = tmp_path / "dem.tif"
    with rasterio.open(path, "w", driver="GTiff", width=80, height=64, count=1, dtype="float32",
                       crs="EPSG:32633", transform=Affine(10.0, 0, 500000, 0, -10.0, 5000000),
                       nodata=NODATA) as dst:
        dst.write(z, 1)
    return path, void


def run(*args):
    result = CliRunner().invoke(main, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return result


@pytest.mark.parametrize("name, args", [
    ("gray.jpg", []),
    ("rgb.jpg", ["--color", "hypsometric"]),
    ("of.img", ["-of", "JPEG"]),
    ("hill.jpg", None),
])
def test_jpeg_reads_back_with_every_void_cell_masked(tmp_path, dem, name, args):
    path, void = dem
    out = tmp_path / name
    if args is None:
        run("hillshade", path, out, "-q")
    else:
        run("shade", path, out, *args, "-q")
    with rasterio.open(out) as src:
        assert src.driver == "JPEG"
        assert src.nodata is None  # one marking: the mask (a NoData 0 would be wrong after compression)
        assert all(flags == [MaskFlags.per_dataset] for flags in src.mask_flag_enums)
        mask = src.dataset_mask()
        masked = src.read(masked=True)
    np.testing.assert_array_equal(mask == 0, void)  # every void cell masked, no data cell
    assert masked.mask.all(axis=0)[void].all() and not masked.mask.any(axis=0)[~void].any()


def test_a_jpeg_without_nodata_has_no_mask(tmp_path):
    z = np.add.outer(np.arange(32.0), np.arange(40.0)).astype(np.float32)
    path = tmp_path / "full.tif"
    with rasterio.open(path, "w", driver="GTiff", width=40, height=32, count=1, dtype="float32",
                       crs="EPSG:32633", transform=Affine(10.0, 0, 0, 0, -10.0, 0)) as dst:
        dst.write(z, 1)
    run("shade", path, tmp_path / "full.jpg", "-q")
    with rasterio.open(tmp_path / "full.jpg") as src:
        assert src.mask_flag_enums[0] == [MaskFlags.all_valid] and src.nodata is None


@pytest.mark.parametrize("args, interp", [
    (["--color", "hypsometric"], (ColorInterp.red, ColorInterp.green, ColorInterp.blue, ColorInterp.alpha)),
    ([], (ColorInterp.gray, ColorInterp.alpha)),
])
def test_alpha_geotiff_marks_nodata_by_its_alpha_band_only(tmp_path, dem, args, interp):
    path, void = dem
    out = tmp_path / "a.tif"
    run("shade", path, out, "--alpha", *args, "-q")
    with rasterio.open(out) as src:
        assert tuple(src.colorinterp) == interp
        assert src.nodata is None and src.nodatavals == (None,) * src.count
        alpha = src.read(src.count)
        np.testing.assert_array_equal(src.dataset_mask() == 0, void)  # GDAL's mask: the alpha band
    np.testing.assert_array_equal(alpha, np.where(void, 0, 255))


def test_byte_and_float_geotiffs_keep_their_nodata_value(tmp_path, dem):
    path, void = dem
    run("shade", path, tmp_path / "b.tif", "-q")
    run("shade", path, tmp_path / "f.tif", "--output-type", "float32", "-q")
    with rasterio.open(tmp_path / "b.tif") as src:
        assert src.nodata == 0
        np.testing.assert_array_equal(src.read(1) == 0, void)
    with rasterio.open(tmp_path / "f.tif") as src:
        assert np.isnan(src.nodata)
        np.testing.assert_array_equal(np.isnan(src.read(1)), void)
