"""Writing rasters: GeoTIFF, PNG and .npy for intensity, RGB and height output."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import rasterio
from PIL import Image
from rasterio.enums import ColorInterp
from rasterio.transform import Affine

from ilmshade.encoding import intensity_to_byte
from ilmshade.errors import OutputError
from ilmshade.io import read_heightmap, write_raster
from ilmshade.io.png import HEIGHT_RANGE_KEY
from ilmshade.terrain import Heightmap

UTM = "EPSG:32633"
UTM_TRANSFORM = Affine(30.0, 0.0, 500000.0, 0.0, -30.0, 6000000.0)


@pytest.fixture
def dem(tmp_path):
    """A georeferenced int16 GeoTIFF with nodata -9999, read back as a Heightmap."""
    z = (np.arange(30, dtype=np.int16).reshape(5, 6) * 7 - 20)
    z[2, 3] = -9999
    path = tmp_path / "dem.tif"
    with rasterio.open(path, "w", driver="GTiff", width=6, height=5, count=1, dtype="int16", nodata=-9999,
                       crs=UTM, transform=UTM_TRANSFORM) as dst:
        dst.write(z, 1)
    return read_heightmap(path)


@pytest.fixture
def intensity():
    values = np.linspace(0.0, 1.0, 30).reshape(5, 6)
    values[0, 0] = np.nan
    return values


def read_raw(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
        with rasterio.open(path) as src:
            return src.read(), src.profile, src.colorinterp, src.crs, src.transform


def test_geotiff_height_round_trip_keeps_georeference_and_nodata(tmp_path, dem):
    out = write_raster(tmp_path / "copy.tif", dem.z, like=dem, kind="height")
    data, profile, _, crs, transform = read_raw(out)
    assert profile["dtype"] == "float32" and profile["nodata"] == -9999
    assert data[0, 2, 3] == -9999
    again = read_heightmap(out)
    np.testing.assert_array_equal(again.z, dem.z)
    assert again.crs == dem.crs and crs == rasterio.crs.CRS.from_string(UTM)
    assert again.transform == dem.transform == transform
    assert again.nodata == dem.nodata == -9999
    np.testing.assert_array_equal(again.dx, dem.dx)


def test_heightmap_as_array_carries_its_georeference(tmp_path, dem):
    out = write_raster(tmp_path / "copy.tif", dem, kind="height")
    again = read_heightmap(out)
    assert again.transform == dem.transform and again.nodata == -9999


def test_height_without_nodata_is_tagged_nan(tmp_path):
    hm = Heightmap.from_array(np.array([[1.0, np.nan], [2.5, 3.0]]))
    out = write_raster(tmp_path / "h.tif", hm.z, like=hm, kind="height")
    data, profile, _, _, _ = read_raw(out)
    assert math.isnan(profile["nodata"]) and np.isnan(data[0, 0, 1])
    again = read_heightmap(out)
    assert again.transform is None and again.crs is None
    np.testing.assert_array_equal(again.z, hm.z)


def test_intensity_byte_mapping_nodata_zero_and_georeference(tmp_path, dem, intensity):
    values = np.array([[0.0, 0.5, 1.0], [np.nan, 0.3, 1.5]])
    like = Heightmap.from_array(np.zeros((2, 3)), transform=UTM_TRANSFORM, crs=dem.crs)
    out = write_raster(tmp_path / "ilm.tif", values, like=like)
    data, profile, _, crs, transform = read_raw(out)
    assert profile["dtype"] == "uint8" and profile["nodata"] == 0 and profile["count"] == 1
    assert data[0].tolist() == [[1, 128, 255], [0, 77, 255]]
    np.testing.assert_array_equal(data[0], intensity_to_byte(values))
    assert crs == dem.crs and transform == UTM_TRANSFORM


def test_intensity_float32_output(tmp_path, intensity):
    out = write_raster(tmp_path / "ilm.tif", intensity, output_type="float32")
    data, profile, _, _, _ = read_raw(out)
    assert profile["dtype"] == "float32" and math.isnan(profile["nodata"])
    np.testing.assert_array_equal(data[0], intensity.astype(np.float32))


def test_rgb_geotiff_byte_and_float32(tmp_path):
    rng = np.random.default_rng(4)
    rgb = rng.random((4, 5, 3))
    rgb[1, 1, :] = np.nan
    out = write_raster(tmp_path / "rgb.tif", rgb, kind="rgb")
    data, profile, interp, _, _ = read_raw(out)
    assert profile["count"] == 3 and profile["dtype"] == "uint8" and profile["nodata"] == 0
    assert interp == (ColorInterp.red, ColorInterp.green, ColorInterp.blue)
    np.testing.assert_array_equal(np.moveaxis(data, 0, -1), intensity_to_byte(rgb))
    assert data[:, 1, 1].tolist() == [0, 0, 0]
    out = write_raster(tmp_path / "rgbf.tif", rgb, kind="rgb", output_type="float32")
    data, profile, interp, _, _ = read_raw(out)
    assert profile["count"] == 3 and profile["dtype"] == "float32"
    assert interp == (ColorInterp.red, ColorInterp.green, ColorInterp.blue)
    np.testing.assert_array_equal(np.moveaxis(data, 0, -1), rgb.astype(np.float32))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rgb.tif", "rgbf.tif"]


def test_default_and_user_creation_options(tmp_path, intensity):
    _, profile, _, _, _ = read_raw(write_raster(tmp_path / "a.tif", intensity))
    assert profile["tiled"] is True and profile["compress"] == "deflate"
    out = write_raster(tmp_path / "b.tif", intensity, creation_options={"compress": "LZW", "BLOCKXSIZE": "16",
                                                                        "BLOCKYSIZE": "16"})
    _, profile, _, _, _ = read_raw(out)
    assert profile["compress"] == "lzw" and profile["blockxsize"] == 16
    out = write_raster(tmp_path / "c.tif", intensity, creation_options={"TILED": "NO"})
    assert read_raw(out)[1]["tiled"] is False


def test_bad_creation_options(tmp_path, intensity):
    with pytest.raises(OutputError, match=r"creation_options COUNT: not a GeoTIFF creation option"):
        write_raster(tmp_path / "a.tif", intensity, creation_options={"count": "3"})
    with pytest.raises(OutputError, match=r"PNG driver does not accept the creation options"):
        write_raster(tmp_path / "a.png", intensity, creation_options={"COMPRESS": "LZW"})
    with pytest.raises(OutputError, match=r"creation_options apply to GDAL outputs only"):
        write_raster(tmp_path / "a.npy", intensity, creation_options={"COMPRESS": "LZW"})
    assert list(tmp_path.iterdir()) == []


def test_png_gray_intensity(tmp_path, intensity):
    out = write_raster(tmp_path / "ilm.png", intensity)
    with Image.open(out) as im:
        assert im.mode == "L"
        np.testing.assert_array_equal(np.asarray(im), intensity_to_byte(intensity))


def test_png_rgb(tmp_path):
    rgb = np.random.default_rng(5).random((3, 4, 3))
    out = write_raster(tmp_path / "rgb.png", rgb, kind="rgb")
    with Image.open(out) as im:
        assert im.mode == "RGB"
        np.testing.assert_array_equal(np.asarray(im), intensity_to_byte(rgb))


def test_png_float32_refused(tmp_path, intensity):
    with pytest.raises(OutputError, match=r"PNG output is 8-bit"):
        write_raster(tmp_path / "ilm.png", intensity, output_type="float32")


def test_png_16bit_height_and_read_back(tmp_path, dem):
    z = dem.z.copy()
    z[np.isnan(z)] = 0.0
    out = write_raster(tmp_path / "h.png", z, kind="height")
    lo, hi = float(z.min()), float(z.max())
    with Image.open(out) as im:
        assert im.mode == "I;16"
        gray = np.asarray(im)
        assert im.info[HEIGHT_RANGE_KEY] == f"{lo!r} {hi!r}"
    assert gray.min() == 0 and gray.max() == 65535
    np.testing.assert_array_equal(gray, np.rint((z - lo) / (hi - lo) * 65535))
    step = (hi - lo) / 65535
    # reading back restores the heights: from the stored range, or the same range given
    np.testing.assert_allclose(read_heightmap(out).z, z, atol=step)
    np.testing.assert_allclose(read_heightmap(out, height_range=(lo, hi)).z, z, atol=step)
    assert read_heightmap(out).meta["height_range_source"] == "stored in the file"


def test_png_height_nodata_warns(tmp_path, dem):
    with pytest.warns(UserWarning, match=r"PNG has no nodata; 1 nodata cell\(s\) written as gray 0"):
        out = write_raster(tmp_path / "h.png", dem.z, kind="height")
    with Image.open(out) as im:
        assert np.asarray(im)[2, 3] == 0


def test_png_constant_height(tmp_path):
    out = write_raster(tmp_path / "flat.png", np.full((2, 2), 12.5), kind="height")
    np.testing.assert_array_equal(read_heightmap(out).z, 12.5)


def test_npy_outputs(tmp_path, intensity, dem):
    out = write_raster(tmp_path / "ilm.npy", intensity)
    back = np.load(out)
    assert back.dtype == np.float32
    np.testing.assert_array_equal(back, intensity.astype(np.float32))
    rgb = np.random.default_rng(6).random((2, 3, 3))
    back = np.load(write_raster(tmp_path / "rgb.npy", rgb, kind="rgb"))
    assert back.shape == (2, 3, 3) and back.dtype == np.float32
    heights = np.arange(6, dtype=np.float64).reshape(2, 3) / 7
    back = np.load(write_raster(tmp_path / "h.npy", heights, kind="height"))
    assert back.dtype == np.float64
    np.testing.assert_array_equal(back, heights)


@pytest.mark.parametrize("kind, array, message", [
    ("rgb", np.zeros((3, 4)), r"kind='rgb' needs an array of shape \(rows, cols, 3\); got shape \(3, 4\)"),
    ("rgb", np.zeros((3, 4, 4)), r"kind='rgb' needs an array of shape"),
    ("intensity", np.zeros((3, 4, 3)), r"kind='intensity' needs a 2-D array"),
    ("height", np.zeros(5), r"kind='height' needs a 2-D array"),
    ("height", np.zeros((0, 5)), r"at least one cell"),
])
def test_invalid_array_for_kind(tmp_path, kind, array, message):
    with pytest.raises(ValueError, match=message):
        write_raster(tmp_path / "x.tif", array, kind=kind)
    assert list(tmp_path.iterdir()) == []


def test_invalid_arguments(tmp_path, intensity, dem):
    with pytest.raises(ValueError, match=r"kind must be one of intensity, rgb, height; got 'shade'"):
        write_raster(tmp_path / "x.tif", intensity, kind="shade")
    with pytest.raises(ValueError, match=r"output_type must be one of byte, float32; got 'int16'"):
        write_raster(tmp_path / "x.tif", intensity, output_type="int16")
    with pytest.raises(ValueError, match=r"does not match like's shape"):
        write_raster(tmp_path / "x.tif", np.zeros((2, 2)), like=dem)
    with pytest.raises(TypeError, match=r"like must be a Heightmap"):
        write_raster(tmp_path / "x.tif", intensity, like="dem.tif")
    with pytest.raises(TypeError, match=r"needs numbers"):
        write_raster(tmp_path / "x.tif", np.array([["a"]]))
    assert list(tmp_path.iterdir()) == [tmp_path / "dem.tif"]


def test_no_side_files(tmp_path, intensity):
    for name, kind, data in [("a.tif", "intensity", intensity), ("b.tif", "rgb", np.dstack([intensity] * 3)),
                             ("c.png", "intensity", intensity), ("d.npy", "intensity", intensity)]:
        write_raster(tmp_path / name, data, kind=kind)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.tif", "b.tif", "c.png", "d.npy"]


def test_output_matches_gdaldem_byte_convention(tmp_path):
    # 0 and 1 are the ends of gdaldem's 1..255 range; nodata 0 is never a valid value
    values = np.array([[0.0, 1.0, 0.5 / 254]])
    data, _, _, _, _ = read_raw(write_raster(tmp_path / "e.tif", values))
    assert data[0].tolist() == [[1, 255, 2]]


def test_encoded_bytes_are_written_as_they_are(tmp_path):
    import rasterio

    from ilmshade.encoding import byte_to_intensity

    data = np.array([[0, 1, 128], [200, 255, 7]], dtype=np.uint8)
    write_raster(tmp_path / "b.tif", data)
    with rasterio.open(tmp_path / "b.tif") as src:
        np.testing.assert_array_equal(src.read(1), data)
        assert src.nodata == 0
    write_raster(tmp_path / "f.tif", data, output_type="float32")
    with rasterio.open(tmp_path / "f.tif") as src:
        np.testing.assert_array_equal(src.read(1), byte_to_intensity(data))
    write_raster(tmp_path / "b.png", data)
    from PIL import Image

    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "b.png")), data)


@pytest.mark.parametrize("options", [{"COMPRESS": "NOPE"}, {"FROBNICATE": "1"}])
def test_creation_options_gdal_would_ignore_are_refused_and_nothing_is_written(tmp_path, options):
    # GDAL only warns about them and writes the file without them.
    out = tmp_path / "out.tif"
    with pytest.raises(OutputError, match="does not accept the creation options"):
        write_raster(out, np.full((20, 20), 0.5), creation_options=options)
    assert list(tmp_path.iterdir()) == []


def test_creation_options_gdal_takes_are_applied(tmp_path):
    out = write_raster(tmp_path / "out.tif", np.full((20, 20), 0.5), creation_options={"COMPRESS": "LZW"})
    with rasterio.open(out) as src:
        assert src.compression.name == "lzw"
