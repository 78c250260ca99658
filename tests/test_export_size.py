"""``ilmshade export``'s defaults: a file of at most 16 MB, 16-bit attributes, and render's exaggeration.

The quantised asset is decoded here (strides, normalised integers, the node's
translation and scale: ``test_export.primitive``) and held to the float one
within each attribute's step; the default export of a 1000 × 1000 terrain must
be at most 16 MB and pass the Khronos validator; the z-factor it prints and
stores must be the one ``ilmshade render`` prints for the same input.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import ilmshade
from ilmshade.datasets import mountains_and_valleys
from ilmshade.export.quantize import dequantize, position_grid
from ilmshade.render3d.look import default_exaggeration
from test_export import assert_valid, load, primitive, run
from test_render_cli import require as require_for_render


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    path = tmp_path_factory.mktemp("size") / "terrain.npy"
    np.save(path, mountains_and_valleys((40, 48), seed=3).z)
    return path


def test_the_default_asset_is_quantised_and_within_a_step_of_the_float_one(dem, tmp_path):
    small, exact = tmp_path / "small.glb", tmp_path / "exact.glb"
    for out, more in ((small, ()), (exact, ("--float",))):
        result = run("export", dem, out, "--cellsize", 30, 30, "-z", 2, *more)
        assert result.exit_code == 0, result.output
    assert_valid(small)
    doc, binary = load(small)
    assert doc["extensionsRequired"] == ["KHR_mesh_quantization"]
    assert "KHR_mesh_quantization" in doc["extensionsUsed"]
    q, f = primitive(doc, binary), primitive(*load(exact))
    scale = doc["nodes"][0]["scale"]
    assert scale[0] == scale[1] == scale[2]  # one scale: normals keep their directions
    np.testing.assert_allclose(q["POSITION"], f["POSITION"], atol=scale[0] / 2 + 1e-4)
    np.testing.assert_allclose(q["NORMAL"], f["NORMAL"], atol=1 / 32767)
    np.testing.assert_allclose(q["_ILM"], f["_ILM"], atol=1 / 65535)
    np.testing.assert_allclose(q["COLOR_0"], f["COLOR_0"], atol=1 / 65535)
    np.testing.assert_array_equal(q["indices"], f["indices"])
    assert small.stat().st_size < 0.8 * exact.stat().st_size
    step = doc["asset"]["extras"]["ilmshade"]["quantization"]["position_step"]
    assert step == pytest.approx(scale[0])
    # The box's longest side (here the relief times 2, against 47 cells of 30 m) over 65,534 steps.
    longest = float(np.ptp(f["POSITION"], axis=0).max())
    assert longest > 47 * 30 and step == pytest.approx(longest / 65534, rel=1e-6)


def test_position_grid_by_hand():
    p = np.array([[-1.0, 0.0, 3.0], [1.0, 0.5, 2.0]])
    q, translation, scale = position_grid(p)
    assert translation == [0.0, 0.25, 2.5] and scale == pytest.approx(1 / 32767)
    assert q.values[:, :3].tolist() == [[-32767, -8192, 16384], [32767, 8192, -16384]]
    np.testing.assert_allclose(dequantize(q, translation, scale), p, atol=scale / 2)


def test_a_1000_square_terrain_is_at_most_16_mb_and_valid(tmp_path):
    dem = tmp_path / "big.npy"
    np.save(dem, mountains_and_valleys(1000, seed=1).z)
    out = tmp_path / "big.glb"
    result = run("export", dem, out, "-L", 3)
    assert result.exit_code == 0, result.output
    assert out.stat().st_size <= 16_000_000
    assert_valid(out)
    tolerance = float(re.search(r"level of detail within ([0-9.]+) ground units", result.output).group(1))
    doc, _ = load(out)
    lod = doc["asset"]["extras"]["ilmshade"]["level_of_detail"]
    assert lod["chosen_for"] == "max_bytes" and lod["max_bytes"] == 16_000_000
    assert lod["tolerance"] == pytest.approx(tolerance, rel=1e-2) and tolerance > 0
    # --tolerance: the error asked for, never more.
    finer = tmp_path / "finer.glb"
    result = run("export", dem, finer, "-L", 3, "--tolerance", tolerance / 2, "-q")
    assert result.exit_code == 0, result.output
    kept = load(finer)[0]["asset"]["extras"]["ilmshade"]["level_of_detail"]
    assert kept["tolerance"] <= tolerance / 2 and finer.stat().st_size > out.stat().st_size


def test_a_larger_size_keeps_the_whole_mesh_and_full_resolution_is_one_flag(dem, tmp_path):
    out = tmp_path / "whole.glb"
    result = run("export", dem, out, "--cellsize", 30, 30, "--max-size", 0.2)
    assert result.exit_code == 0, result.output
    assert "(full resolution" in result.output and "1,920 vertices" in result.output
    tight = tmp_path / "tight.glb"
    dem_big = tmp_path / "wide.npy"
    np.save(dem_big, mountains_and_valleys(300, seed=4).z)
    result = run("export", dem_big, tight, "--max-size", 0.5, "-L", 3)
    assert result.exit_code == 0, result.output
    assert tight.stat().st_size <= 500_000 and "level of detail within" in result.output
    assert_valid(tight)
    full = tmp_path / "full.glb"
    result = run("export", dem_big, full, "--max-size", 0.5, "--full-resolution", "-L", 3)
    assert result.exit_code == 0, result.output
    assert "90,000 vertices" in result.output and "(full resolution" in result.output


def test_the_page_fits_the_size_too(tmp_path):
    dem = tmp_path / "wide.npy"
    np.save(dem, mountains_and_valleys(300, seed=4).z)
    out = tmp_path / "wide.html"
    result = run("export", dem, out, "--max-size", 2, "-L", 3)
    assert result.exit_code == 0, result.output
    assert out.stat().st_size <= 2_000_000 and "level of detail within" in result.output


def test_export_chooses_and_stores_renders_exaggeration(tmp_path):
    """A lowland: 70 m of relief over 1 km, z 2 by render's rule; export prints and stores the same."""
    z = np.add.outer(np.linspace(0, 70, 101), np.zeros(101)) + mountains_and_valleys(101, seed=2).z * 0.001
    dem = tmp_path / "lowland.npy"
    np.save(dem, z)
    out = tmp_path / "lowland.glb"
    result = run("export", dem, out, "--cellsize", 10, 10, "-L", 3)
    assert result.exit_code == 0, result.output
    chosen, why = default_exaggeration(ilmshade.read_heightmap(dem, cellsize=(10.0, 10.0)))
    assert chosen == 2.0
    printed = re.search(r"z [0-9.]+ \(auto: [^)]*\)", result.output).group(0)
    assert printed == f"z 2 (auto: {why})"
    doc, binary = load(out)
    extras = doc["asset"]["extras"]
    assert extras["ilmshade"]["z_factor"] == 2.0 and extras["georeference"]["z_factor"] == 2.0
    assert extras["ilmshade"]["z_factor_chosen"] == printed
    heights = primitive(doc, binary)["POSITION"][:, 2]
    assert float(np.ptp(heights)) == pytest.approx(2 * float(np.ptp(z)), rel=1e-3)
    # A z given is used as given.
    given = run("export", dem, tmp_path / "one.glb", "--cellsize", 10, 10, "-L", 3, "-z", 1)
    assert given.exit_code == 0 and given.output.rstrip().endswith("; z 1")
    # ilmshade render prints the same choice for the same input.
    require_for_render("egl")
    shot = run("render", dem, tmp_path / "lowland.png", "--cellsize", 10, 10, "-L", 3, "--size", 64, 48)
    assert shot.exit_code == 0, shot.output
    assert printed in shot.output
