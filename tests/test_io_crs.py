"""An output's CRS: never downgraded without a word where PROJ cannot read its database.

QGIS sets ``PROJ_DATA=/usr/share/proj``, the system PROJ's database, which
rasterio's own PROJ refuses; GDAL then reads a GeoTIFF's EPSG code as a bare
local CRS (a name and a unit, no projection). The commands write it, and
say so: one ``Warning:`` line on stderr. PROJ reads its environment once, so
each case runs the command as a process.
"""

import pytest
import rasterio

from faultkit import rough_dem, run_cli


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    return rough_dem(tmp_path_factory.mktemp("dem") / "dem.tif", 64, seed=3)


def _warnings(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("Warning:")]


@pytest.mark.parametrize("streamed", [(), ("--chunks", "32")], ids=["in-memory", "streamed"])
def test_an_unreadable_proj_database_is_a_warning_not_a_silent_downgrade(dem, tmp_path, streamed):
    no_database = tmp_path / "proj"  # PROJ_DATA naming a folder without a proj.db PROJ can read
    no_database.mkdir()
    (no_database / "proj.db").write_bytes(b"")
    out = tmp_path / "out.tif"
    result = run_cli("hillshade", dem, out, *streamed, env={"PROJ_DATA": str(no_database), "PROJ_LIB": ""})
    assert result.returncode == 0, result.stderr
    warnings = _warnings(result.stderr)
    assert len(warnings) == 1, result.stderr
    assert "written without its definition or EPSG code" in warnings[0]
    assert f"unset PROJ_DATA={no_database}" in warnings[0]
    assert str(out) in warnings[0]
    assert "ERROR" not in result.stderr  # GDAL's own messages are not printed as well


def test_a_readable_proj_database_keeps_the_epsg_code_without_a_warning(dem, tmp_path):
    out = tmp_path / "out.tif"
    result = run_cli("hillshade", dem, out)
    assert result.returncode == 0, result.stderr
    assert _warnings(result.stderr) == []
    with rasterio.open(out) as written:
        assert written.crs.to_epsg() == 32633
