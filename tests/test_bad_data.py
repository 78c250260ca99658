"""Bad data is refused with one line: malformed ESRI ASCII grids, rasters of ±inf.

Each refused input gives exactly one ``Error:`` line, a non-zero exit, and
leaves the folder as it was (checked with :mod:`faultkit`, running the real
``ilmshade`` process). Isolated ±inf cells become nodata with a warning.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import rasterio
from affine import Affine

from faultkit import assert_clean_failure, run_cli, snapshot
from ilmshade.errors import RasterReadError
from ilmshade.io import read_heightmap

HEADER = "ncols 5\nnrows 4\nxllcorner 0\nyllcorner 0\ncellsize 10\nNODATA_value -9999\n"
GOOD_ROWS = ["1 2 3 4 5", "2 3 4 5 6", "3 4 5 6 7", "4 5 6 7 8"]


def asc(path, rows, header=HEADER):
    path.write_text(header + "\n".join(rows) + "\n")
    return path


def tif(path, z):
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1,
                       dtype="float32", crs="EPSG:32633",
                       transform=Affine(10.0, 0.0, 400000.0, 0.0, -10.0, 6600000.0)) as dst:
        dst.write(z.astype(np.float32), 1)
    return path


def _rows(**changes):
    rows = list(GOOD_ROWS)
    for index, text in changes.items():
        rows[int(index[1:])] = text
    return rows


#: name → (data lines, words the error line must contain)
BAD_GRIDS = {
    "too many values": (_rows(r2="3 4 5 6 7 8"), ["row 3 has 6 values, but ncols is 5", "line 9"]),
    "too few values": (_rows(r1="2 3 4 5"), ["row 2 has 4 values, but ncols is 5", "line 8"]),
    "a word": (_rows(r3="4 5 x 7 8"), ["line 10", "row 4, column 3", "'x'"]),
    "a comma decimal": (_rows(r0="1 2,5 3 4 5"), ["line 7", "row 1, column 2", "'2,5'"]),
    "missing rows": (GOOD_ROWS[:3], ["3 rows of data", "nrows is 4"]),
    "extra rows": (GOOD_ROWS + ["5 6 7 8 9"], ["more values than nrows × ncols", "line 11"]),
    "bad wrapping": (["1 2 3", "4 5 2 3", "4 5 6", "3 4 5 6 7", "4 5 6 7 8"],
                     ["row 1", "line 8", "ncols is 5"]),
}


@pytest.mark.parametrize("name", list(BAD_GRIDS))
def test_malformed_ascii_grid_is_refused_by_the_cli(tmp_path, name):
    rows, words = BAD_GRIDS[name]
    src = asc(tmp_path / "dem.asc", rows)
    (tmp_path / "out.tif").write_bytes(b"an existing output")
    before = snapshot(tmp_path)
    res = run_cli("hillshade", src, tmp_path / "out.tif", "--overwrite")
    line = assert_clean_failure(res.returncode, res.stderr, tmp_path, before)
    assert line.startswith("Error: ") and "dem.asc" in line
    for word in words:
        assert word in line, line


@pytest.mark.parametrize("name", ["too many values", "a word", "missing rows"])
def test_malformed_ascii_grid_is_refused_by_the_library(tmp_path, name):
    rows, words = BAD_GRIDS[name]
    with pytest.raises(RasterReadError, match=words[0].replace("×", ".")):
        read_heightmap(asc(tmp_path / "dem.asc", rows))


def test_good_and_consistently_wrapped_grids_are_read(tmp_path):
    want = np.array([[float(v) for v in r.split()] for r in GOOD_ROWS], dtype=np.float32)
    hm = read_heightmap(asc(tmp_path / "a.asc", GOOD_ROWS))
    np.testing.assert_array_equal(hm.z, want)
    wrapped = []
    for r in GOOD_ROWS:  # each row over two lines, 3 + 2 values
        values = r.split()
        wrapped += [" ".join(values[:3]), " ".join(values[3:])]
    hm = read_heightmap(asc(tmp_path / "w.asc", wrapped, header=HEADER.upper()))
    np.testing.assert_array_equal(hm.z, want)
    # xllcenter / dx / dy headers, blank lines, scientific notation and nan are all fine
    header = "ncols 5\nnrows 4\nxllcenter 0\nyllcenter 0\ndx 10\ndy 10\n"
    rows = ["1e0 2 3 4 5", "", *GOOD_ROWS[1:]]
    np.testing.assert_array_equal(read_heightmap(asc(tmp_path / "c.asc", rows, header)).z, want)
    from ilmshade.io.ascii_grid import check_ascii_grid

    check_ascii_grid(tmp_path / "c.asc", rows=4, cols=5)


def test_a_raster_of_infinities_is_refused(tmp_path):
    z = np.full((20, 24), np.inf, dtype=np.float32)
    z[::2] = -np.inf
    src = tif(tmp_path / "inf.tif", z)
    for extra in ([], ["--chunks", 16]):
        before = snapshot(tmp_path)
        res = run_cli("hillshade", src, tmp_path / "out.tif", *extra)
        line = assert_clean_failure(res.returncode, res.stderr, tmp_path, before)
        assert "inf.tif holds no data: every cell is nodata" in line, line
        if not extra:  # read whole, the count is known before anything else is done
            assert "±inf: 480 infinite cells" in line, line


def test_isolated_infinities_become_nodata_with_a_warning(tmp_path):
    z = np.arange(20 * 24, dtype=np.float32).reshape(20, 24)
    z[3, 4], z[10, 11], z[15, 2] = np.inf, -np.inf, np.inf
    src = tif(tmp_path / "some.tif", z)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        hm = read_heightmap(src)
    assert np.isnan(hm.z[3, 4]) and np.isnan(hm.z[10, 11]) and np.isnan(hm.z[15, 2])
    assert int(np.isnan(hm.z).sum()) == 3
    messages = [str(w.message) for w in caught]
    assert any("3 cells" in m and "inf" in m for m in messages), messages
    res = run_cli("hillshade", src, tmp_path / "out.tif")
    assert res.returncode == 0, res.stderr
    assert any(line.startswith("Warning:") and "3 cells" in line for line in res.stderr.splitlines())
    with rasterio.open(tmp_path / "out.tif") as ds:
        out = ds.read(1)
    assert out[3, 4] == 0 and out[10, 11] == 0  # nodata, as gdaldem writes it
