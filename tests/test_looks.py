"""The named looks (``--look``, ``look=``), colour by elevation, provenance metadata, ``--contrast-from``."""

from __future__ import annotations

import dask.array as da
import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner

import ilmshade
from ilmshade.cli import main
from ilmshade.color import bathymetric_ramp, check_color_range, land_ramp, resolve_color
from ilmshade.datasets import mountains_and_valleys, topobathy_dem
from ilmshade.encoding import intensity_to_byte
from ilmshade.light import Light
from ilmshade.lighting import _combine_lit, scaled_level
from ilmshade.looks import LOOKS, contrast_from_tags, get_look, look_arguments, provenance
from test_render_cli import assert_failed_cleanly


@pytest.fixture(scope="module")
def hills():
    return mountains_and_valleys(96, seed=3, relief=300.0, cellsize=10.0)


def _write(path, z, cell=10.0, x0=4e5):
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1,
                       dtype="float32", crs="EPSG:32633", nodata=-9999.0,
                       transform=Affine(cell, 0, x0, 0, -cell, 5e6)) as dst:
        dst.write(np.where(np.isnan(z), -9999.0, z).astype(np.float32), 1)
    return path


def _read(path):
    with rasterio.open(path) as src:
        return src.read(), src.tags()


# --- the looks' values ------------------------------------------------------------------------

def test_the_looks_hold_the_values_documented():
    paper, depth, chosen = LOOKS["paper"], LOOKS["depth"], LOOKS["map"]
    assert paper.ilm.describe() == "D=8, L=5" and paper.contrast == "none" and paper.strength == 1.0
    assert paper.ambient == 0.0 and paper.lit_darkening == 0.0 and paper.scale_weights is None
    assert depth.ilm.levels == "auto" and depth.ilm.rule == "angle" and depth.strength == 0.85
    assert chosen.ilm.levels == (5, 30, 100, 300) and chosen.ilm.rule == "angle"
    assert chosen.scale_weights == (0.55, 0.15, 0.15, 0.15) and abs(sum(chosen.scale_weights) - 1) < 1e-12
    assert (chosen.contrast, chosen.strength, chosen.ambient, chosen.lit_darkening) == ("auto", 0.9, 0.2, 2.0)


def test_paper_look_is_equation_6_of_the_numpy_reference(hills):
    # I = I_L × ILM with the plain numpy reference of SPEC §2 (D 8, L 5, height rule, uniform)
    reference = ilmshade.intensity_level_map(hills, directions=8, levels=5, rule="height", backend="numpy")
    want = ilmshade.lambert(hills) * reference
    np.testing.assert_allclose(ilmshade.shade(hills, look="paper"), want, atol=1e-4)


def test_a_look_is_its_values_and_explicit_keywords_override_them(hills):
    base = ilmshade.shade(hills, look="depth")
    np.testing.assert_array_equal(base, ilmshade.shade(hills, levels="auto", rule="angle", contrast="auto",
                                                       strength=0.85))
    np.testing.assert_array_equal(ilmshade.shade(hills, look="depth", strength=0.5),
                                  ilmshade.shade(hills, levels="auto", rule="angle", contrast="auto", strength=0.5))
    chosen = LOOKS["map"]
    want = ilmshade.shade(hills, params=chosen.ilm, contrast="auto", strength=0.9, scale_weights=chosen.scale_weights,
                          ambient=0.2, lit_darkening=2.0, overview=12)
    np.testing.assert_array_equal(ilmshade.shade(hills, look="map"), want)
    exact = ilmshade.shade(hills, params=chosen.ilm, contrast="auto", strength=0.9, scale_weights=chosen.scale_weights,
                           ambient=0.2, lit_darkening=2.0)  # no look: every scale on the grid
    np.testing.assert_array_equal(ilmshade.shade(hills, look="map", overview=0), exact)
    assert not np.array_equal(exact, want)
    arguments = look_arguments("map", {"levels": 7, "strength": 1.0, "params": None},
                               {"levels": 5, "strength": 1.0, "params": None})
    assert arguments["levels"] == 7 and arguments["strength"] == 0.9  # 7 was given, strength was not


def test_map_look_in_python_equals_the_commands_default_bytes(hills, tmp_path):
    dem = _write(tmp_path / "dem.tif", hills.z)
    result = CliRunner().invoke(main, ["shade", str(dem), str(tmp_path / "s.tif")])
    assert result.exit_code == 0, result.output
    assert "look map" in result.output and "contrast auto per scale" in result.output
    bands, _ = _read(tmp_path / "s.tif")
    hm = ilmshade.read_heightmap(dem)
    np.testing.assert_array_equal(bands[0], intensity_to_byte(ilmshade.shade(hm, look="map")))
    np.testing.assert_array_equal(bands[0], intensity_to_byte(ilmshade.shade(hm, look=get_look("MAP"))))


def test_command_options_override_the_look(hills, tmp_path):
    dem = _write(tmp_path / "dem.tif", hills.z)
    result = CliRunner().invoke(main, ["shade", str(dem), str(tmp_path / "s.tif"), "--look", "paper",
                                       "--strength", "0.5", "--output-type", "float32"])
    assert result.exit_code == 0, result.output
    bands, tags = _read(tmp_path / "s.tif")
    np.testing.assert_array_equal(bands[0], ilmshade.shade(ilmshade.read_heightmap(dem), strength=0.5))
    assert tags["ILMSHADE_LOOK"] == "paper" and tags["ILMSHADE_STRENGTH"] == "0.5"
    # an explicit -L replaces the map look's scales and with them its scale weights
    result = CliRunner().invoke(main, ["shade", str(dem), str(tmp_path / "l.tif"), "-L", "7",
                                       "--output-type", "float32"])
    assert result.exit_code == 0, result.output
    bands, tags = _read(tmp_path / "l.tif")
    want = ilmshade.shade(ilmshade.read_heightmap(dem), levels=7, rule="angle", sampling="sparse", contrast="auto",
                          strength=0.9, ambient=0.2, lit_darkening=2.0)
    np.testing.assert_array_equal(bands[0], want)
    assert tags["ILMSHADE_LEVELS"] == "7" and tags["ILMSHADE_SCALE_WEIGHTS"] == "none"


def test_map_look_streams_and_runs_lazily_to_the_same_bytes(hills, tmp_path):
    dem = _write(tmp_path / "dem.tif", hills.z)
    runner = CliRunner()
    whole = runner.invoke(main, ["shade", str(dem), str(tmp_path / "whole.tif")])
    tiled = runner.invoke(main, ["shade", str(dem), str(tmp_path / "tiled.tif"), "--chunks", "32"])
    assert whole.exit_code == 0 and tiled.exit_code == 0, whole.output + tiled.output
    a, tags_a = _read(tmp_path / "whole.tif")
    b, tags_b = _read(tmp_path / "tiled.tif")
    np.testing.assert_array_equal(a, b)
    assert tags_a["ILMSHADE_CONTRAST"] == tags_b["ILMSHADE_CONTRAST"]
    lazy = ilmshade.shade(da.from_array(hills.z, chunks=(31, 29)), cellsize=(hills.dy, hills.dx), look="map")
    np.testing.assert_array_equal(lazy.compute(), ilmshade.shade(hills, look="map"))


# --- the map look's darkening, by hand ----------------------------------------------------------

def test_scaled_level_is_one_minus_the_weighted_darkening_of_every_scale(hills):
    params = LOOKS["map"].ilm.replace(levels=(3, 9))
    level, ranges = scaled_level(hills.z, hills.dy, hills.dx, params, (0.7, 0.3), "none")
    d3 = 1 - ilmshade.intensity_level_map(hills, params=params.replace(levels=3))
    d9 = 1 - ilmshade.intensity_level_map(hills, params=params.replace(levels=9))
    np.testing.assert_allclose(level, 1 - (0.7 * d3 + 0.3 * d9), atol=1e-6)
    assert ranges is None
    stretched, ranges = scaled_level(hills.z, hills.dy, hills.dx, params, (0.7, 0.3), [(0.0, 0.1), (0.0, 0.05)])
    want = 1 - (0.7 * np.clip(d3 / 0.1, 0, 1) + 0.3 * np.clip(d9 / 0.05, 0, 1))
    np.testing.assert_allclose(stretched, want, atol=1e-5)
    assert ranges == [(0.0, 0.1), (0.0, 0.05)]


def test_the_combination_by_hand():
    # I = (a + (1 − a)·L) × max(0, 1 − s·d·L^γ): L = 0.5, ILM = 0.6 (d = 0.4), a = 0.2, s = 0.9, γ = 2
    light, level = np.array([0.5, 1.0, 0.0], np.float32), np.array([0.6, 0.6, 0.6], np.float32)
    got = _combine_lit(light.copy(), level, 0.9, None, 0.2, 2.0)
    want = [(0.2 + 0.8 * 0.5) * (1 - 0.9 * 0.4 * 0.25), (0.2 + 0.8) * (1 - 0.9 * 0.4), 0.2 * 1.0]
    np.testing.assert_allclose(got, want, rtol=1e-6)
    # a = γ = 0 is the paper's I_L × (1 − s·d)
    np.testing.assert_allclose(_combine_lit(light.copy(), level, 1.0, None, 0.0, 0.0), light * level)


@pytest.mark.parametrize("bad, match", [(dict(ambient=1.0), "ambient"), (dict(lit_darkening=-1), "lit_darkening"),
                                        (dict(scale_weights=(0.5, 0.5)), "one weight per scale"),
                                        (dict(look="nope"), "look must be one of map, paper, depth")])
def test_bad_look_values_are_refused_by_name(hills, bad, match):
    with pytest.raises(ValueError, match=match):
        ilmshade.shade(hills, **bad)


# --- colour by elevation ------------------------------------------------------------------------

def test_ramps_are_in_metres_with_a_sea_level_break():
    sea = bathymetric_ramp().to_bytes([[-8000.0, -200.0, -1e-3, 0.0, 5000.0]])[0, :, :3].tolist()
    assert sea == [[8, 29, 88], [110, 160, 220], [172, 212, 240], [62, 112, 64], [255, 255, 255]]
    # a 300 m hill is lowland green, not snow: the land ramp does not stretch over the raster
    land = land_ramp().to_bytes([[0.0, 300.0]])[0, :, :3].tolist()
    assert land[0] == [62, 112, 64] and land[1][1] > land[1][2]  # green over blue, far from white
    # --color-range: the sea onto MIN..0, the land onto 0..MAX
    ramp = resolve_color("bathymetric", (-100.0, 50.0))
    assert ramp.to_bytes([[-100.0, 0.0, 50.0]])[0, :, :3].tolist() == [[8, 29, 88], [62, 112, 64], [255, 255, 255]]
    # the old behaviour, by name: the tints over the raster's own range
    assert resolve_color("relative").uses_percent and not resolve_color("hypsometric").uses_percent


def test_shade_color_multiplies_the_ramp_at_each_height_by_the_shading():
    hm = topobathy_dem()
    rgb = ilmshade.shade_color(hm, "bathymetric", look="map")
    intensity = ilmshade.shade(hm, look="map")
    want = bathymetric_ramp()(hm.z)[..., :3] * intensity[..., None]
    np.testing.assert_allclose(rgb, want, rtol=1e-6, atol=1e-7)
    sea = hm.z < 0
    assert np.all(rgb[sea][:, 2] >= rgb[sea][:, 0])  # the sea is blue, never olive


def test_color_range_must_be_increasing():
    with pytest.raises(ValueError, match="MIN < MAX"):
        check_color_range((5, 1))


# --- provenance and matching tiles --------------------------------------------------------------

def test_outputs_record_the_parameters(hills, tmp_path):
    dem = _write(tmp_path / "dem.tif", hills.z)
    result = CliRunner().invoke(main, ["shade", str(dem), str(tmp_path / "s.tif"), "-alt", "60", "-z", "2"])
    assert result.exit_code == 0, result.output
    _, tags = _read(tmp_path / "s.tif")
    assert tags["ILMSHADE_LOOK"] == "map" and tags["ILMSHADE_LEVELS"] == "5,30,100,300"
    assert tags["ILMSHADE_RULE"] == "angle" and tags["ILMSHADE_WEIGHTS"] == "uniform"
    assert tags["ILMSHADE_STRENGTH"] == "0.9" and tags["ILMSHADE_SCALE_WEIGHTS"] == "0.55,0.15,0.15,0.15"
    assert tags["ILMSHADE_ALTITUDE"] == "60" and tags["ILMSHADE_AZIMUTH"] == "315" and tags["ILMSHADE_Z_FACTOR"] == "2"
    assert tags["ILMSHADE_OVERVIEW"] == "12"
    ranges = contrast_from_tags(tags, "s.tif", 4)
    hm = ilmshade.read_heightmap(dem)
    heights = hm.z * 2
    _, want = scaled_level(heights, hm.dy, hm.dx, LOOKS["map"].ilm, LOOKS["map"].scale_weights, "auto",
                           overview=12)
    assert len(ranges) == 4
    for got, expected in zip(ranges, want):
        assert got == pytest.approx(expected, abs=1e-12)


def test_contrast_from_matches_neighbouring_tiles_at_the_seam(tmp_path):
    hm = mountains_and_valleys((80, 160), seed=5, relief=400.0, cellsize=10.0)
    whole = _write(tmp_path / "whole.tif", hm.z)
    west = _write(tmp_path / "west.tif", hm.z[:, :80])
    east = _write(tmp_path / "east.tif", hm.z[:, 80:], x0=4e5 + 800.0)
    runner = CliRunner()
    common = ["--look", "depth", "--output-type", "float32"]
    assert runner.invoke(main, ["shade", str(west), str(tmp_path / "w.tif"), *common]).exit_code == 0
    matched = runner.invoke(main, ["shade", str(east), str(tmp_path / "e.tif"), *common,
                                   "--contrast-from", str(tmp_path / "w.tif")])
    apart = runner.invoke(main, ["shade", str(east), str(tmp_path / "e_auto.tif"), *common])
    ref = runner.invoke(main, ["shade", str(whole), str(tmp_path / "all.tif"), *common,
                               "--contrast-from", str(tmp_path / "w.tif")])
    assert matched.exit_code == 0 and apart.exit_code == 0 and ref.exit_code == 0, matched.output + ref.output
    e, _ = _read(tmp_path / "e.tif")
    e_auto, _ = _read(tmp_path / "e_auto.tif")
    full, _ = _read(tmp_path / "all.tif")
    reach = 10
    inner = slice(reach + 1, None)  # east cells whose rays never crossed the cut
    # with the west tile's stretch, the east tile is the whole raster's picture, within one level
    np.testing.assert_allclose(e[0][:, inner] * 255, full[0][:, 80:][:, inner] * 255, atol=1.0)
    assert np.nanmax(np.abs(e_auto[0][:, inner] - full[0][:, 80:][:, inner])) * 255 > 1.0  # apart they differ


def test_provenance_of_the_paper_look_has_no_stretch():
    tags = provenance(LOOKS["paper"], contrast_ranges=None, light=Light(azimuth=315, altitude=45))
    assert tags["ILMSHADE_CONTRAST"] == "none" and contrast_from_tags(tags, "p.tif", None) == "none"


# --- bad values: one line, nothing written --------------------------------------------------------

@pytest.mark.parametrize("extra, match", [
    (["--look", "nope"], "look must be one of map, paper, depth"),
    (["--color-range", "5", "1"], "MIN < MAX"),
    (["--color-range", "0", "nan"], "finite"),
])
def test_bad_values_fail_cleanly(hills, tmp_path, extra, match):
    dem = _write(tmp_path / "dem.tif", hills.z)
    out = tmp_path / "out.tif"
    result = CliRunner().invoke(main, ["shade", str(dem), str(out), "--color", "hypsometric", *extra])
    assert_failed_cleanly(result, out, match=match)


def test_contrast_from_a_file_without_the_metadata_fails_cleanly(hills, tmp_path):
    dem = _write(tmp_path / "dem.tif", hills.z)
    out = tmp_path / "out.tif"
    result = CliRunner().invoke(main, ["shade", str(dem), str(out), "--contrast-from", str(dem)])
    assert_failed_cleanly(result, out, match="records no contrast")
    # a tile shaded with one ILM cannot give the map look's four stretches
    one = tmp_path / "one.tif"
    assert CliRunner().invoke(main, ["shade", str(dem), str(one), "--look", "depth"]).exit_code == 0
    result = CliRunner().invoke(main, ["shade", str(dem), str(out), "--contrast-from", str(one)])
    assert_failed_cleanly(result, out, match="this run stretches 4 scales apart")


# --- the looks in 3-D ---------------------------------------------------------------------------

def test_the_3d_commands_take_a_look(hills, tmp_path):
    from test_render_cli import require

    require("egl")
    dem = _write(tmp_path / "dem.tif", hills.z)
    runner = CliRunner()
    pictures = {}
    for look in ("depth", "map", "paper"):
        out = tmp_path / f"{look}.png"
        result = runner.invoke(main, ["render", str(dem), str(out), "--size", "96", "72", "--look", look])
        assert result.exit_code == 0, result.output
        assert f"look {look}" in result.output
        with rasterio.open(out) as src:
            pictures[look] = src.read()
    assert "every scale stretched apart" in runner.invoke(
        main, ["render", str(dem), str(tmp_path / "again.png"), "--size", "96", "72", "--look", "map"]).output
    # the default of the 3-D commands is the depth look, as before the looks
    default = runner.invoke(main, ["render", str(dem), str(tmp_path / "default.png"), "--size", "96", "72"])
    assert default.exit_code == 0 and "look depth" in default.output
    assert not np.array_equal(pictures["map"], pictures["depth"])
    assert not np.array_equal(pictures["paper"], pictures["depth"])


def test_view_refuses_the_map_look_before_any_work(hills, tmp_path):
    dem = _write(tmp_path / "dem.tif", hills.z)
    result = CliRunner().invoke(main, ["view", str(dem), "--look", "map"])
    assert result.exit_code == 2
    assert "give --look depth or paper" in result.output and result.output.count("Error:") == 1
