"""A full disk never publishes a corrupt file (issue 11, class 1; issue 25, cause 1) and never leaves a
stale sidecar (issue 11, class 4).

Each command runs as a real process with ``RLIMIT_FSIZE`` (tests/faultkit.py):
a write past the limit fails with ``EFBIG``, as on a full disk. The limit is
half the size of the good output, found by a first run without it, so the run
really fails part-way through its output, and the first run shows that the
limit is what makes it fail. Every output kind is covered, each written into a
fresh folder and over an existing good output with ``--overwrite``.
"""

from __future__ import annotations

import numpy as np
import pytest
import rasterio

from faultkit import assert_clean_failure, rough_dem, run_cli, snapshot, temp_files

ORBIT = ("--size", "64", "48", "--frames", "2")

#: id → (command arguments after IN, output name). Outputs are written into folder ``out``.
#: The streamed shade takes the paper look: the default (map) look's 300-cell halo makes each 64-cell
#: tile shade most of the raster (23 s of CPU for 300 × 300 cells, against 1 s), and the look is
#: no part of what is tested here, the streamed writer.
CASES = {
    "geotiff-memory": (("shade",), "out.tif", ()),
    "geotiff-streamed": (("shade",), "out.tif", ("--chunks", "64", "--look", "paper")),
    "geotiff-cog": (("shade",), "out.tif", ("--cog",)),
    "hillshade-streamed": (("hillshade",), "out.tif", ("--chunks", "64")),
    "png": (("shade",), "out.png", ()),
    "npy": (("ilm",), "out.npy", ()),
    "gif": (("orbit",), "out.gif", ORBIT),
    "mp4": (("orbit",), "out.mp4", ORBIT),
    "render-png": (("render",), "out.png", ("--size", "64", "48")),
    # GDAL drivers other than GeoTIFF (issue 25, cause 1): each file read back and compared.
    "hfa": (("ilm",), "out.img", ()),
    "netcdf": (("hillshade",), "out.nc", ()),
    "envi": (("ilm",), "out.envi", ("-of", "ENVI")),
}


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    """A 300 × 300 rough DEM as a GeoTIFF: its outputs compress badly, so they are tens of kB."""
    return rough_dem(tmp_path_factory.mktemp("dem") / "dem.tif", 300, seed=11)


def _largest(folder) -> int:
    return max(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def _check_full_disk(dem, tmp_path, args, name, extra):
    good = tmp_path / "good"
    good.mkdir()
    ok = run_cli(*args, dem, good / name, *extra)
    assert ok.returncode == 0, ok.stderr  # without the limit the command succeeds ...
    assert not temp_files(good)
    limit = _largest(good) // 2

    fresh = tmp_path / "fresh"  # ... with it, nothing is written into an empty folder
    fresh.mkdir()
    before = snapshot(fresh)
    run = run_cli(*args, dem, fresh / name, *extra, fsize=limit)
    line = assert_clean_failure(run.returncode, run.stderr, fresh, before)
    assert name in line

    before = snapshot(good)  # ... and a good output is kept, byte for byte
    run = run_cli(*args, dem, good / name, *extra, "--overwrite", fsize=limit)
    assert_clean_failure(run.returncode, run.stderr, good, before)


@pytest.mark.parametrize("case", list(CASES))
def test_full_disk_fails_cleanly(dem, tmp_path, case):
    args, name, extra = CASES[case]
    _check_full_disk(dem, tmp_path, args, name, extra)


def test_full_disk_compare_writes_every_file_or_none(dem, tmp_path):
    """``compare`` writes ten files: a limit half the largest's lets the small ones be written first."""
    good = tmp_path / "good"
    ok = run_cli("compare", dem, good, "-L", "3", "--sectors", "8", "--scales", "3,6")
    assert ok.returncode == 0, ok.stderr
    limit = _largest(good) // 2
    assert min(p.stat().st_size for p in good.iterdir()) < limit  # some files fit under the limit

    fresh = tmp_path / "fresh"  # created by compare, and removed again
    before = snapshot(tmp_path)
    run = run_cli("compare", dem, fresh, "-L", "3", "--sectors", "8", "--scales", "3,6", fsize=limit)
    assert_clean_failure(run.returncode, run.stderr, tmp_path, before)
    assert not fresh.exists()

    before = snapshot(good)
    run = run_cli("compare", dem, good, "-L", "3", "--sectors", "8", "--scales", "3,6", "--overwrite",
                  fsize=limit)
    assert_clean_failure(run.returncode, run.stderr, good, before)


def test_full_disk_demo_writes_every_figure_or_none(tmp_path):
    good = tmp_path / "good"
    ok = run_cli("demo", good, "--size", "64")
    assert ok.returncode == 0, ok.stderr
    limit = _largest(good) // 2
    before = snapshot(good)
    run = run_cli("demo", good, "--size", "64", "--overwrite", fsize=limit)
    assert_clean_failure(run.returncode, run.stderr, good, before)
    assert "figure" not in run.stdout  # no "figure n: PATH" line for a figure not written


@pytest.mark.parametrize("extra", [(), ("--cog",)], ids=["memory", "cog"])
def test_overwrite_removes_the_old_sidecar(dem, tmp_path, extra):
    """A stale OUT.tif.aux.xml would give the new file the old nodata, scale and offset."""
    out = tmp_path / "out.tif"
    assert run_cli("shade", dem, out, *extra).returncode == 0
    (tmp_path / "out.tif.aux.xml").write_text(
        '<PAMDataset><PAMRasterBand band="1"><NoDataValue>200</NoDataValue><Offset>1000</Offset>'
        "<Scale>3</Scale></PAMRasterBand></PAMDataset>")
    with rasterio.open(out) as src:
        assert src.nodata == 200 and src.scales == (3.0,)  # GDAL does apply it
    for suffix in (".msk", ".ovr"):
        (tmp_path / f"out.tif{suffix}").write_bytes(b"stale")
    run = run_cli("shade", dem, out, *extra, "--overwrite", "--output-type", "float32")
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.tif"]
    with rasterio.open(out) as src:
        assert src.nodata is None or np.isnan(src.nodata)
        assert src.scales == (1.0,) and src.offsets == (0.0,)
        data = src.read(1)
    assert data.dtype == np.float32 and 0.0 <= np.nanmin(data) and np.nanmax(data) <= 1.0


def test_a_new_file_removes_an_orphan_sidecar(dem, tmp_path):
    """An OUT.tif.aux.xml without OUT.tif (its file deleted) must not be applied to a new OUT.tif."""
    (tmp_path / "out.tif.aux.xml").write_text(
        '<PAMDataset><PAMRasterBand band="1"><NoDataValue>200</NoDataValue></PAMRasterBand></PAMDataset>')
    assert run_cli("shade", dem, tmp_path / "out.tif").returncode == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.tif"]
    with rasterio.open(tmp_path / "out.tif") as src:
        assert src.nodata == 0
