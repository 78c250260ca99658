"""Reading heightmaps: GeoTIFF / GDAL rasters, PNG, .npy, and every refusal."""

from __future__ import annotations

import os
import struct
import warnings
import zlib

import numpy as np
import pytest
import rasterio
from PIL import Image
from rasterio.enums import ColorInterp
from rasterio.transform import Affine

from ilmshade.errors import IlmshadeError, RasterReadError, RasterTooLargeError
from ilmshade.io import limits, open_raster, read_heightmap
from ilmshade.terrain import geographic_cellsize

UTM = "EPSG:32633"
UTM_TRANSFORM = Affine(30.0, 0.0, 500000.0, 0.0, -30.0, 6000000.0)


def from_origin(west, north, xsize, ysize):
    """rasterio.transform.from_origin without its PendingDeprecationWarning."""
    return Affine(xsize, 0.0, west, 0.0, -ysize, north)


# --------------------------------------------------------------------------- helpers


def write_tif(path, data, *, crs=UTM, transform=UTM_TRANSFORM, nodata=None, colorinterp=None,
              **options):
    """A GeoTIFF of ``data`` (2-D, or (bands, rows, cols))."""
    data = np.asarray(data)
    bands = data[None] if data.ndim == 2 else data
    kwargs = dict(driver="GTiff", width=bands.shape[2], height=bands.shape[1], count=bands.shape[0],
                  dtype=bands.dtype.name, nodata=nodata, **options)
    if crs is not None:
        kwargs["crs"] = crs
    if transform is not None:
        kwargs["transform"] = transform
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
        with rasterio.open(path, "w", **kwargs) as dst:
            dst.write(bands)
            if colorinterp is not None:
                dst.colorinterp = colorinterp
    return path


def png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def write_png_header_only(path, width, height):
    """A PNG whose IHDR claims ``width`` × ``height`` 8-bit gray pixels, with a tiny IDAT."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", ihdr)
                     + png_chunk(b"IDAT", zlib.compress(b"\0" * 16)) + png_chunk(b"IEND", b""))
    return path


@pytest.fixture
def no_memory_limit(monkeypatch):
    monkeypatch.delenv(limits.MEMORY_LIMIT_ENV, raising=False)


@pytest.fixture
def heights():
    return (np.arange(20, dtype=np.int16).reshape(4, 5) * 10 - 50)


# --------------------------------------------------------------------------- GeoTIFF


def test_geotiff_values_dtype_nodata_and_cellsize(tmp_path, heights):
    z = heights.copy()
    z[1, 2] = -9999
    path = write_tif(tmp_path / "dem.tif", z, nodata=-9999)
    hm = read_heightmap(path)
    assert hm.z.dtype == np.float32
    assert np.isnan(hm.z[1, 2])
    expected = heights.astype(np.float32)
    expected[1, 2] = np.nan
    np.testing.assert_array_equal(hm.z, expected)
    assert hm.nodata == -9999
    assert hm.crs == rasterio.crs.CRS.from_string(UTM)
    assert hm.transform == UTM_TRANSFORM
    np.testing.assert_array_equal(hm.dy, 30.0)
    np.testing.assert_array_equal(hm.dx, 30.0)
    assert hm.cellsize_source.startswith("from the transform: 30 × 30")
    assert hm.source == str(path)
    assert hm.meta["driver"] == "GTiff"
    assert hm.meta["dtype"] == "int16"
    assert hm.meta["bands"] == 1 and hm.meta["band"] == 1


@pytest.mark.parametrize("dtype, expected", [("uint8", np.float32), ("float32", np.float32),
                                             ("int32", np.float64), ("float64", np.float64)])
def test_geotiff_height_dtypes(tmp_path, dtype, expected):
    data = (np.arange(6).reshape(2, 3) + 1).astype(dtype)
    hm = read_heightmap(write_tif(tmp_path / "dem.tif", data))
    assert hm.z.dtype == expected
    np.testing.assert_array_equal(hm.z, data.astype(expected))


def test_geotiff_nan_nodata_and_untagged_nan(tmp_path):
    data = np.array([[1.0, np.nan], [3.0, 4.0]], dtype=np.float32)
    hm = read_heightmap(write_tif(tmp_path / "a.tif", data, nodata=np.nan))
    assert np.isnan(hm.z[0, 1]) and np.isnan(hm.nodata)
    hm = read_heightmap(write_tif(tmp_path / "b.tif", data))
    assert np.isnan(hm.z[0, 1]) and hm.nodata is None
    assert np.count_nonzero(np.isnan(hm.z)) == 1


def test_geotiff_float32_lowest_nodata(tmp_path):
    low = float(np.finfo(np.float32).min)
    data = np.array([[low, 2.0]], dtype=np.float32)
    hm = read_heightmap(write_tif(tmp_path / "dem.tif", data, nodata=low))
    assert np.isnan(hm.z[0, 0]) and hm.z[0, 1] == 2.0


def test_float32_max_nodata_rounded_in_text_still_matches():
    from ilmshade.terrain import nodata_values

    low = float(np.finfo(np.float32).min)
    assert nodata_values(-3.40282e38, "float32") == [-3.40282e38, low]
    assert nodata_values(low, "float32") == [low]
    assert nodata_values(-3.40282e38, "float64") == [-3.40282e38]
    assert nodata_values(-9999.0, "float32") == [-9999.0]


def test_geographic_cellsize_per_row_near_60N(tmp_path):
    rows, step = 6, 1 / 1200
    transform = from_origin(10.0, 60.0 + rows * step / 2, step, step)
    hm = read_heightmap(write_tif(tmp_path / "geo.tif", np.zeros((rows, 4), np.float32),
                                  crs="EPSG:4326", transform=transform))
    lat = 60.0 + rows * step / 2 - (np.arange(rows) + 0.5) * step
    dy, dx = geographic_cellsize(lat, step, step)
    np.testing.assert_allclose(hm.dy, dy, rtol=1e-12)
    np.testing.assert_allclose(hm.dx, dx, rtol=1e-12)
    assert np.all(np.diff(hm.dx) > 0)  # southwards the parallels grow
    np.testing.assert_allclose(hm.dx / hm.dy, 0.5, rtol=0.01)
    assert "geographic" in hm.cellsize_source and "WGS84" in hm.cellsize_source


def test_cellsize_argument_overrides_transform(tmp_path, heights):
    path = write_tif(tmp_path / "dem.tif", heights)
    hm = read_heightmap(path, cellsize=5)
    np.testing.assert_array_equal(hm.dy, 5.0)
    np.testing.assert_array_equal(hm.dx, 5.0)
    assert hm.cellsize_source == "given with --cellsize: 5 × 5"
    hm = read_heightmap(path, cellsize=(2, 3), scale=10)
    assert (hm.dy[0], hm.dx[0]) == (2.0, 3.0)
    assert hm.cellsize_source == "given with --cellsize: 2 × 3"


def test_scale_multiplies_pixel_size_without_geographic_conversion(tmp_path):
    hm = read_heightmap(write_tif(tmp_path / "dem.tif", np.zeros((2, 2), np.float32)), scale=2)
    np.testing.assert_array_equal(hm.dy, 60.0)
    assert "scale 2" in hm.cellsize_source
    step = 1 / 1200
    geo = write_tif(tmp_path / "geo.tif", np.zeros((2, 2), np.float32), crs="EPSG:4326",
                    transform=from_origin(10, 60, step, step))
    hm = read_heightmap(geo, scale=111120)
    np.testing.assert_allclose(hm.dy, step * 111120)
    np.testing.assert_allclose(hm.dx, step * 111120)


def test_not_georeferenced_geotiff(tmp_path, heights):
    path = write_tif(tmp_path / "plain.tif", heights, crs=None, transform=None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        hm = read_heightmap(path)
    assert hm.transform is None and hm.crs is None
    np.testing.assert_array_equal(hm.dx, 1.0)
    assert hm.cellsize_source == "no georeference: 1 × 1 (use --cellsize DY DX)"
    hm = read_heightmap(path, scale=3)
    np.testing.assert_array_equal(hm.dy, 3.0)
    assert "scale 3" in hm.cellsize_source


def test_transform_without_crs(tmp_path, heights):
    hm = read_heightmap(write_tif(tmp_path / "dem.tif", heights, crs=None,
                                  transform=from_origin(0, 100, 10, 20)))
    assert hm.crs is None and hm.transform is not None
    assert (hm.dy[0], hm.dx[0]) == (20.0, 10.0)


def test_band_selection(tmp_path, heights):
    stack = np.stack([heights, heights + 1000, heights + 2000])
    path = write_tif(tmp_path / "stack.tif", stack)
    hm = read_heightmap(path, band=2)
    np.testing.assert_array_equal(hm.z, (heights + 1000).astype(np.float32))
    assert hm.meta["band"] == 2 and hm.meta["bands"] == 3
    with pytest.raises(RasterReadError, match=r"stack\.tif has 3 bands; choose the height band with "
                                              r"--band N \(1\.\.3\)"):
        read_heightmap(path)
    with pytest.raises(RasterReadError, match=r"stack\.tif has 3 bands; --band 4 is out of range"):
        read_heightmap(path, band=4)
    with pytest.raises(RasterReadError, match="out of range"):
        read_heightmap(path, band=0)


def test_rgb_geotiff_becomes_luminance_with_warning(tmp_path):
    rng = np.random.default_rng(1)
    rgb = rng.integers(1, 256, size=(3, 4, 5), dtype=np.uint8)
    path = write_tif(tmp_path / "rgb.tif", rgb, photometric="RGB")
    with pytest.warns(UserWarning, match="luminance 0.299 R"):
        hm = read_heightmap(path)
    expected = 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2]
    np.testing.assert_allclose(hm.z, expected, rtol=1e-6)
    assert "luminance" in hm.meta["band"]
    # an explicit band reads that band, without conversion or warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        hm = read_heightmap(path, band=3)
    np.testing.assert_array_equal(hm.z, rgb[2])


def test_rgba_geotiff_alpha_zero_is_nodata(tmp_path):
    rgba = np.full((4, 2, 3), 100, dtype=np.uint8)
    rgba[3] = 255
    rgba[3, 1, 2] = 0
    path = write_tif(tmp_path / "rgba.tif", rgba, photometric="RGB", alpha="YES")
    with pytest.warns(UserWarning, match="luminance"):
        hm = read_heightmap(path)
    assert np.isnan(hm.z[1, 2])
    assert np.count_nonzero(np.isnan(hm.z)) == 1
    np.testing.assert_allclose(hm.z[0, 0], 100.0, rtol=1e-6)


def test_gray_plus_alpha_geotiff_needs_no_band(tmp_path):
    data = np.stack([np.arange(6, dtype=np.uint16).reshape(2, 3), np.array([[255] * 3, [255, 0, 255]], np.uint16)])
    path = write_tif(tmp_path / "ga.tif", data, alpha="YES")
    with rasterio.open(path) as src:
        assert src.colorinterp[1] == ColorInterp.alpha
    hm = read_heightmap(path)
    assert np.isnan(hm.z[1, 1]) and hm.z[1, 2] == 5
    assert hm.meta["mask"] == "alpha band 2"


def test_internal_mask_band_is_nodata(tmp_path, heights):
    path = tmp_path / "masked.tif"
    with rasterio.Env(GDAL_TIFF_INTERNAL_MASK=True):
        with rasterio.open(path, "w", driver="GTiff", width=5, height=4, count=1, dtype="int16",
                           crs=UTM, transform=UTM_TRANSFORM) as dst:
            dst.write(heights, 1)
            mask = np.full((4, 5), 255, np.uint8)
            mask[0, 0] = 0
            dst.write_mask(mask)
    hm = read_heightmap(path)
    assert np.isnan(hm.z[0, 0]) and np.count_nonzero(np.isnan(hm.z)) == 1


def test_esri_ascii_grid(tmp_path):
    path = tmp_path / "dem.asc"
    path.write_text(
        "ncols 3\nnrows 2\nxllcorner 1000.0\nyllcorner 2000.0\ncellsize 10.0\nNODATA_value -9999\n"
        "1.5 2.5 3.5\n4.5 -9999 6.5\n"
    )
    hm = read_heightmap(path)
    assert hm.shape == (2, 3)
    np.testing.assert_array_equal(hm.z, np.array([[1.5, 2.5, 3.5], [4.5, np.nan, 6.5]], np.float32))
    assert hm.nodata == -9999
    assert hm.transform == from_origin(1000.0, 2020.0, 10.0, 10.0)
    np.testing.assert_array_equal(hm.dx, 10.0)
    assert hm.meta["driver"] == "AAIGrid"


@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (7, 1)])
def test_tiny_rasters(tmp_path, shape):
    data = np.arange(np.prod(shape), dtype=np.float32).reshape(shape) + 1
    np.testing.assert_array_equal(read_heightmap(write_tif(tmp_path / "t.tif", data)).z, data)
    np.save(tmp_path / "t.npy", data)
    np.testing.assert_array_equal(read_heightmap(tmp_path / "t.npy").z, data)
    Image.fromarray(data.astype(np.uint8)).save(tmp_path / "t.png")
    np.testing.assert_array_equal(read_heightmap(tmp_path / "t.png").z, data)


def test_height_range_maps_8_and_16_bit_geotiff_but_not_float(tmp_path):
    gray = np.array([[0, 255]], np.uint8)
    hm = read_heightmap(write_tif(tmp_path / "g8.tif", gray), height_range=(-10, 500))
    np.testing.assert_allclose(hm.z, [[-10, 500]])
    heights = np.array([[0.5, 2.0]], np.float32)
    with pytest.raises(IlmshadeError, match=r"f\.tif holds float32 heights.*--height-range applies to gray"):
        read_heightmap(write_tif(tmp_path / "f.tif", heights), height_range=(0, 1))


# --------------------------------------------------------------------------- PNG


def test_png_8bit_gray_units_and_height_range(tmp_path):
    gray = np.array([[0, 51, 255], [102, 204, 153]], np.uint8)
    path = tmp_path / "g.png"
    Image.fromarray(gray).save(path)
    hm = read_heightmap(path)
    assert hm.z.dtype == np.float32
    np.testing.assert_array_equal(hm.z, gray)
    assert hm.transform is None and hm.crs is None and hm.nodata is None
    np.testing.assert_array_equal(hm.dy, 1.0)
    assert hm.cellsize_source.startswith("no georeference: 1 × 1")
    assert hm.meta["mode"] == "L" and hm.meta["height_range"] == (0.0, 255.0)
    hm = read_heightmap(path, height_range=(100, 355), cellsize=30)
    np.testing.assert_allclose(hm.z, gray.astype(np.float64) + 100, rtol=1e-6)
    np.testing.assert_array_equal(hm.dx, 30.0)
    assert hm.meta["height_range_source"] == "given with --height-range"


def test_png_16bit_gray_with_height_range(tmp_path):
    gray = np.array([[0, 65535], [32768, 1000]], np.uint16)
    path = tmp_path / "g16.png"
    Image.fromarray(gray).save(path)
    hm = read_heightmap(path)
    np.testing.assert_array_equal(hm.z, gray.astype(np.float32))
    assert hm.meta["height_range"] == (0.0, 65535.0)
    hm = read_heightmap(path, height_range=(-100.0, 8000.0))
    expected = -100.0 + gray / 65535.0 * 8100.0
    np.testing.assert_allclose(hm.z, expected, atol=1e-3)
    assert hm.z[0, 0] == pytest.approx(-100.0) and hm.z[0, 1] == pytest.approx(8000.0)


def test_png_la_alpha_zero_is_nodata(tmp_path):
    la = np.zeros((2, 3, 2), np.uint8)
    la[..., 0] = [[10, 20, 30], [40, 50, 60]]
    la[..., 1] = 255
    la[1, 0, 1] = 0
    path = tmp_path / "la.png"
    Image.fromarray(la, "LA").save(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        hm = read_heightmap(path)
    assert np.isnan(hm.z[1, 0]) and hm.z[1, 1] == 50
    assert np.count_nonzero(np.isnan(hm.z)) == 1


@pytest.mark.parametrize("mode", ["RGB", "RGBA", "P"])
def test_png_colour_becomes_luminance_with_warning(tmp_path, mode):
    rgb = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [200, 200, 200]]], np.uint8)
    im = Image.fromarray(rgb, "RGB")
    if mode == "RGBA":
        im = im.convert("RGBA")
        im.putpixel((1, 1), (200, 200, 200, 0))
    elif mode == "P":
        im = im.quantize(colors=4)
    path = tmp_path / "c.png"
    im.save(path)
    with pytest.warns(UserWarning, match=r"c\.png is an RGB image; using its luminance"):
        hm = read_heightmap(path)
    expected = 0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2]
    if mode == "RGBA":
        expected[1, 1] = np.nan
    np.testing.assert_allclose(hm.z, expected.astype(np.float32), rtol=1e-6)


def test_png_transparent_gray_is_nodata(tmp_path):
    gray = np.array([[0, 7, 9], [7, 200, 255]], np.uint8)
    Image.fromarray(gray).save(tmp_path / "t.png", transparency=7)
    hm = read_heightmap(tmp_path / "t.png")
    np.testing.assert_array_equal(hm.z, [[0, np.nan, 9], [np.nan, 200, 255]])
    assert hm.meta["mask"] == "transparent gray 7" and hm.nodata is None


def test_png_band_selection(tmp_path):
    rgb = np.zeros((2, 2, 3), np.uint8)
    rgb[..., 1] = [[1, 2], [3, 4]]
    path = tmp_path / "c.png"
    Image.fromarray(rgb, "RGB").save(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        hm = read_heightmap(path, band=2)
    np.testing.assert_array_equal(hm.z, rgb[..., 1])
    with pytest.raises(RasterReadError, match=r"c\.png has 3 bands \(RGB\); --band 5 is out of range"):
        read_heightmap(path, band=5)


def test_png_16bit_gray_alpha_keeps_16_bits(tmp_path):
    gray = np.array([[0, 5000, 65535]], np.uint16)
    alpha = np.array([[65535, 0, 65535]], np.uint16)
    path = tmp_path / "la16.png"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
        with rasterio.open(path, "w", driver="PNG", width=3, height=1, count=2, dtype="uint16") as dst:
            dst.write(np.stack([gray, alpha]))
            dst.colorinterp = [ColorInterp.gray, ColorInterp.alpha]
    assert Image.open(path).tile[0].args == "LA;16B"
    hm = read_heightmap(path)
    np.testing.assert_array_equal(hm.z, [[0, np.nan, 65535]])


# --------------------------------------------------------------------------- .npy


def test_npy_values_dtypes_and_cellsize(tmp_path):
    data = np.arange(12, dtype=np.float64).reshape(3, 4) / 3
    data[0, 0] = np.nan
    np.save(tmp_path / "z.npy", data)
    hm = read_heightmap(tmp_path / "z.npy")
    assert hm.z.dtype == np.float64
    np.testing.assert_array_equal(hm.z, data)
    assert hm.transform is None and hm.nodata is None
    np.testing.assert_array_equal(hm.dx, 1.0)
    assert hm.meta == {"driver": "NumPy .npy", "dtype": "float64", "bands": 1, "band": 1}
    np.save(tmp_path / "i.npy", np.array([[1, 2]], np.int16))
    hm = read_heightmap(tmp_path / "i.npy", cellsize=(2, 4))
    assert hm.z.dtype == np.float32 and (hm.dy[0], hm.dx[0]) == (2.0, 4.0)


def test_npy_fortran_order_and_uint8_height_range(tmp_path):
    data = np.asfortranarray(np.array([[0, 255], [51, 102]], np.uint8))
    np.save(tmp_path / "f.npy", data)
    hm = read_heightmap(tmp_path / "f.npy", height_range=(0, 10))
    np.testing.assert_allclose(hm.z, data / 25.5, rtol=1e-6)
    assert hm.z.flags.c_contiguous


def test_npy_refusals(tmp_path):
    np.save(tmp_path / "cube.npy", np.zeros((2, 3, 4)))
    with pytest.raises(RasterReadError,
                       match=r"cube\.npy holds a 3-D array of shape \(2, 3, 4\); a heightmap must be 2-D"):
        read_heightmap(tmp_path / "cube.npy")
    np.save(tmp_path / "obj.npy", np.array([[None, 1]], dtype=object), allow_pickle=True)
    with pytest.raises(RasterReadError, match=r"obj\.npy is not a numeric \.npy array"):
        read_heightmap(tmp_path / "obj.npy")
    np.save(tmp_path / "s.npy", np.array([["a", "b"]]))
    with pytest.raises(RasterReadError, match=r"s\.npy holds <U1 values; heights must be real numbers"):
        read_heightmap(tmp_path / "s.npy")
    np.savez(tmp_path / "arch.npz", z=np.zeros((2, 2)))
    os.replace(tmp_path / "arch.npz", tmp_path / "arch.npy")
    with pytest.raises(RasterReadError, match=r"arch\.npy is an \.npz archive"):
        read_heightmap(tmp_path / "arch.npy")
    (tmp_path / "text.npy").write_text("1 2 3\n")
    with pytest.raises(RasterReadError, match=r"text\.npy is not a \.npy file"):
        read_heightmap(tmp_path / "text.npy")
    full = tmp_path / "full.npy"
    np.save(full, np.zeros((100, 100)))
    (tmp_path / "cut.npy").write_bytes(full.read_bytes()[:500])
    with pytest.raises(RasterReadError, match=r"cut\.npy"):
        read_heightmap(tmp_path / "cut.npy")
    with pytest.raises(RasterReadError, match=r"--band 2 is out of range"):
        read_heightmap(full, band=2)
    np.save(tmp_path / "none.npy", np.zeros((0, 5)))
    with pytest.raises(RasterReadError, match=r"none\.npy has no cells \(0 × 5\)"):
        read_heightmap(tmp_path / "none.npy")


# --------------------------------------------------------------------------- errors


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(RasterReadError, match=r"nope\.tif does not exist; check the path"):
        read_heightmap(tmp_path / "nope.tif")
    with pytest.raises(RasterReadError, match=r"is a folder, not a raster file"):
        read_heightmap(tmp_path)
    (tmp_path / "link.tif").symlink_to(tmp_path / "gone.tif")
    with pytest.raises(RasterReadError, match="broken link"):
        read_heightmap(tmp_path / "link.tif")


def test_unreadable_file(tmp_path, heights, monkeypatch):
    path = write_tif(tmp_path / "dem.tif", heights)
    # (root reads any file, so pretend the permission is missing)
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: False)
    with pytest.raises(RasterReadError, match=r"dem\.tif cannot be read: permission denied"):
        read_heightmap(path)


def test_text_file_named_tif_or_png(tmp_path):
    (tmp_path / "notes.tif").write_text("not a raster\n")
    with pytest.raises(RasterReadError, match=r"notes\.tif is not a raster GDAL can read"):
        read_heightmap(tmp_path / "notes.tif")
    (tmp_path / "notes.png").write_text("not an image\n")
    with pytest.raises(RasterReadError, match=r"notes\.png is not a readable image"):
        read_heightmap(tmp_path / "notes.png")


def test_truncated_png(tmp_path):
    rng = np.random.default_rng(2)
    Image.fromarray(rng.integers(0, 256, (200, 300), dtype=np.uint8)).save(tmp_path / "full.png")
    data = (tmp_path / "full.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(RasterReadError, match=r"cut\.png: cannot decode the image .*truncated or corrupt"):
        read_heightmap(tmp_path / "cut.png")


def test_truncated_geotiff(tmp_path):
    rng = np.random.default_rng(3)
    path = write_tif(tmp_path / "full.tif", rng.random((300, 300)).astype(np.float32), tiled=True,
                     blockxsize=64, blockysize=64)
    data = path.read_bytes()
    (tmp_path / "cut.tif").write_bytes(data[: len(data) // 2])
    with pytest.raises(RasterReadError, match=r"cut\.tif"):
        read_heightmap(tmp_path / "cut.tif")


def test_all_nodata(tmp_path):
    path = write_tif(tmp_path / "empty.tif", np.full((3, 3), -9999, np.int16), nodata=-9999)
    with pytest.raises(RasterReadError, match=r"empty\.tif holds no data: every cell is nodata \(value -9999\)"):
        read_heightmap(path)
    np.save(tmp_path / "nan.npy", np.full((2, 2), np.nan))
    with pytest.raises(RasterReadError, match=r"holds no data: every cell is nodata \(NaN\)"):
        read_heightmap(tmp_path / "nan.npy")


def test_latitude_outside_90(tmp_path):
    path = write_tif(tmp_path / "bad.tif", np.zeros((10, 10), np.float32), crs="EPSG:4326",
                     transform=from_origin(0.0, 100.0, 1.0, 1.0))
    with pytest.raises(RasterReadError, match=r"bad\.tif: geographic raster spans latitudes 90\.\.100, outside ±90"):
        read_heightmap(path)
    # a given cell size does not need the georeference
    assert read_heightmap(path, cellsize=30).shape == (10, 10)


def test_zero_and_negative_cell_sizes(tmp_path, heights):
    path = write_tif(tmp_path / "dem.tif", heights)
    with pytest.raises(IlmshadeError, match=r"dem\.tif: unusable --cellsize -1 .*positive"):
        read_heightmap(path, cellsize=-1)
    with pytest.raises(IlmshadeError, match=r"unusable --cellsize \(0, 1\)"):
        read_heightmap(path, cellsize=(0, 1))
    with pytest.raises(IlmshadeError, match=r"scale \(-s\) must be a positive number"):
        read_heightmap(path, scale=0)
    zero = tmp_path / "zero.asc"
    zero.write_text("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 0\n1 2\n3 4\n")
    with pytest.raises(RasterReadError, match=r"zero\.asc: zero cell size in the raster's transform.*--cellsize"):
        read_heightmap(zero)
    assert read_heightmap(zero, cellsize=1).shape == (2, 2)


def test_rotated_raster(tmp_path, heights):
    path = write_tif(tmp_path / "rot.tif", heights, transform=Affine(30, 5, 0, 5, -30, 0))
    with pytest.raises(RasterReadError, match=r"rot\.tif: rotated or sheared"):
        read_heightmap(path)


@pytest.mark.parametrize("bad", [(5, 5), (5, 1), ("a", "b"), (1, 2, 3), 7])
def test_bad_height_range(tmp_path, bad):
    np.save(tmp_path / "z.npy", np.zeros((2, 2), np.uint8))
    with pytest.raises(IlmshadeError, match=r"height range must be two numbers MIN MAX with MIN < MAX"):
        read_heightmap(tmp_path / "z.npy", height_range=bad)


# --------------------------------------------------------------------------- too large


def sparse_huge_tif(path, side=300000):
    with rasterio.open(path, "w", driver="GTiff", width=side, height=side, count=1, dtype="int16",
                       crs=UTM, transform=UTM_TRANSFORM, tiled=True, blockxsize=4096, blockysize=4096,
                       compress="deflate", sparse_ok=True, bigtiff="yes"):
        pass
    return path


def test_huge_sparse_geotiff_refused_before_reading(tmp_path, monkeypatch):
    path = sparse_huge_tif(tmp_path / "dem.tif")
    assert path.stat().st_size < 1_000_000
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "16G")

    def no_read(*args, **kwargs):
        pytest.fail("pixels were read before the size check")

    monkeypatch.setattr(rasterio.io.DatasetReader, "read", no_read)
    with pytest.raises(RasterTooLargeError, match=r"dem\.tif: 300000 × 300000 cells need about 2\.0 TiB to shade "
                                                  r"in memory, but ILMSHADE_MEMORY_LIMIT allows only 16\.0 GiB"):
        read_heightmap(path)


def test_huge_message_with_system_memory(tmp_path, monkeypatch, no_memory_limit):
    path = sparse_huge_tif(tmp_path / "dem.tif")
    monkeypatch.setattr(limits, "_meminfo_available", lambda: int(20.1 * 2**30))
    monkeypatch.setattr(limits, "_cgroup_available", lambda: None)
    with pytest.raises(RasterTooLargeError) as info:
        read_heightmap(path)
    assert str(info.value) == (
        f"{path}: 300000 × 300000 cells need about 2.0 TiB to shade in memory, but only 15.8 GiB of "
        "the 20.1 GiB available can be used safely; stream it tile by tile instead "
        "(ilmshade shade --chunks 2048, or a chunked "
        "dask/xarray array in Python), crop or downsample it (gdal_translate -srcwin / -outsize), "
        "or set ILMSHADE_MEMORY_LIMIT"
    )


def test_png_header_claiming_huge_size_refused(tmp_path, monkeypatch):
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "16G")
    path = write_png_header_only(tmp_path / "bomb.png", 100000, 100000)
    assert path.stat().st_size < 200
    with pytest.raises(RasterTooLargeError, match=r"bomb\.png: 100000 × 100000 cells need about 223\.5 GiB"):
        read_heightmap(path)


def test_png_decompression_bomb_sanity_cap(tmp_path, no_memory_limit):
    path = write_png_header_only(tmp_path / "bomb.png", 2**31 - 1, 2**31 - 1)
    with pytest.raises(RasterTooLargeError, match=r"header claims 2147483647 × 2147483647 cells "
                                                  r"\(a corrupt file or a decompression bomb\)"):
        read_heightmap(path)


def test_pillow_decompression_bomb_becomes_our_error(tmp_path):
    header = struct.pack("<2sIHHI", b"BM", 54 + 1024, 0, 0, 54 + 1024)
    info = struct.pack("<IiiHHIIiiII", 40, 30000, 30000, 8, 1, 0, 0, 2835, 2835, 256, 0)
    (tmp_path / "bomb.bmp").write_bytes(header + info + bytes(1024 + 64))
    with pytest.raises(RasterTooLargeError, match=r"bomb\.bmp: header claims more than \d+ pixels.*decompression bomb"):
        read_heightmap(tmp_path / "bomb.bmp")


def test_large_genuine_png_is_not_refused_by_pillow_limit(tmp_path, monkeypatch):
    # 16 × 12e6 pixels is over Pillow's bomb limit but fits: our memory check decides
    monkeypatch.setattr("PIL.Image.MAX_IMAGE_PIXELS", 50)
    Image.fromarray(np.zeros((16, 12), np.uint8) + 7).save(tmp_path / "big.png")
    assert read_heightmap(tmp_path / "big.png").shape == (16, 12)


def test_memory_limit_env_refuses_small_raster(tmp_path, monkeypatch, heights):
    path = write_tif(tmp_path / "dem.tif", heights)
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "100")
    with pytest.raises(RasterTooLargeError, match=r"dem\.tif: 4 × 5 cells need about 480 B .*allows only 100 B"
                                                  r".*or raise ILMSHADE_MEMORY_LIMIT"):
        read_heightmap(path)
    for name in ("z.npy", "z.png"):
        (np.save(tmp_path / name, heights) if name.endswith(".npy")
         else Image.fromarray(heights.astype(np.uint8)).save(tmp_path / name))
        with pytest.raises(RasterTooLargeError, match="4 × 5 cells"):
            read_heightmap(tmp_path / name)
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "1K")
    assert read_heightmap(path).shape == (4, 5)
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "lots")
    with pytest.raises(IlmshadeError, match=r"ILMSHADE_MEMORY_LIMIT must be a positive number of bytes"):
        read_heightmap(path)


# --------------------------------------------------------------------------- limits


@pytest.mark.parametrize("text, expected", [("8G", 8 * 2**30), ("512M", 512 * 2**20), ("512m", 512 * 2**20),
                                            ("2GiB", 2 * 2**30), ("3 GB", 3 * 2**30), ("1.5T", int(1.5 * 2**40)),
                                            ("4096", 4096), ("1e6", 1_000_000)])
def test_parse_size(text, expected):
    assert limits.parse_size(text) == expected


@pytest.mark.parametrize("text", ["", "G", "-1G", "0", "eight", "8X", "8GG"])
def test_parse_size_refuses(text):
    with pytest.raises(IlmshadeError, match="ILMSHADE_MEMORY_LIMIT must be"):
        limits.parse_size(text)


def test_check_fits_in_memory(monkeypatch):
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "1M")
    assert limits.check_fits_in_memory(10, 10, what="x") == 100 * limits.BYTES_PER_CELL
    with pytest.raises(RasterTooLargeError, match=r"^x: 1000 × 1000 cells need about 22\.9 MiB"):
        limits.check_fits_in_memory(1000, 1000, what="x")
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "1P")
    with pytest.raises(RasterTooLargeError, match="decompression bomb"):
        limits.check_fits_in_memory(2**21, 2**20, what="x")
    with pytest.raises(RasterTooLargeError, match="decompression bomb"):
        limits.check_fits_in_memory(1, 2**31 + 1, what="x")


def test_available_memory_sources(monkeypatch, no_memory_limit):
    monkeypatch.setattr(limits, "_meminfo_available", lambda: None)
    monkeypatch.setattr(limits, "_sysconf_available", lambda: 1000)
    monkeypatch.setattr(limits, "_cgroup_available", lambda: 400)
    assert limits.available_memory() == (400, "system")
    monkeypatch.setattr(limits, "_cgroup_available", lambda: None)
    assert limits.available_memory() == (1000, "system")
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "2K")
    assert limits.available_memory() == (2048, "env")
    assert limits._meminfo_available() is None or limits._meminfo_available() > 0


def test_import_is_cheap():
    import subprocess
    import sys

    code = "import sys, ilmshade.io; print('rasterio' in sys.modules, 'PIL' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


# --------------------------------------------------------------------------- into an array

def _odd_rasters(folder):
    rng = np.random.default_rng(3)
    rgb = write_tif(folder / "rgb.tif", rng.integers(1, 256, size=(3, 9, 11), dtype=np.uint8), photometric="RGB")
    raw = rng.integers(-300, 300, size=(9, 11)).astype(np.int16)
    raw[2, 3] = -9999
    scaled = write_tif(folder / "scaled.tif", raw, nodata=-9999)
    with rasterio.open(scaled, "r+") as dst:  # heights = raw · 0.5 + 100
        dst.scales, dst.offsets = (0.5,), (100.0,)
    rgba = rng.integers(1, 256, size=(4, 9, 11), dtype=np.uint8)
    rgba[3, :4] = 0
    alpha = write_tif(folder / "rgba.tif", rgba, photometric="RGB", alpha="YES")
    return {"rgb": rgb, "scaled int16 with nodata": scaled, "alpha": alpha}


@pytest.mark.parametrize("kind", ["rgb", "scaled int16 with nodata", "alpha"])
def test_a_window_read_into_an_array_is_the_window_read(tmp_path, kind):
    """What a streamed tile's thread does with its one array: the same heights, NaN and all."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # RGB read as luminance
        reader = open_raster(_odd_rasters(tmp_path)[kind]).reader()
    for window in [(0, 9, 0, 11), (2, 7, 1, 5), (8, 9, 10, 11)]:
        want = reader.read(window)
        out = np.full(want.shape, 5.5, dtype=reader.dtype)
        assert reader.read(window, out=out) is out
        np.testing.assert_array_equal(out, want)
    assert np.isnan(reader.read((0, 9, 0, 11))).any() == (kind != "rgb")  # nodata and alpha 0 as NaN


def test_an_array_of_another_shape_or_type_is_not_read_into(tmp_path):
    reader = open_raster(_odd_rasters(tmp_path)["scaled int16 with nodata"]).reader()
    for out in (np.zeros((5, 4), dtype=reader.dtype), np.zeros((5, 5), dtype=np.float64),
                np.zeros((5, 10), dtype=reader.dtype)[:, ::2]):
        with pytest.raises(ValueError, match=r"out must be a C-contiguous float32 array of \(5, 5\)"):
            reader.read((0, 5, 0, 5), out=out)
