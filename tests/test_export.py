"""``ilmshade export`` and ``ilmshade.export_gltf``: the glTF asset against the renderer and ``shade``.

Every asset is checked by the Khronos glTF validator (the ``gltf-validator`` npm
package in ``tools/node``, run through node), and its arrays are decoded here
and compared with values computed independently: the renderer's
``terrain_mesh`` (positions, normals, triangles), ``intensity_level_map``
(``_ILM``) and ``shade_color`` (the baked colours). Under CI (``CI=true``)
a missing node or validator fails; elsewhere those checks are skipped.
"""

from __future__ import annotations

import io
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner
from PIL import Image
from rasterio.crs import CRS

import ilmshade
from conftest import require
from ilmshade.cli import main
from ilmshade.datasets import crater, jacksboro_dem, mountains_and_valleys
from ilmshade.export import asset, gltf
from ilmshade.export.asset import linear_to_srgb, srgb_to_linear
from ilmshade.export.gltf import read_glb
from ilmshade.render3d.base import open_edges
from ilmshade.render3d.mesh import terrain_mesh
from test_render_cli import assert_failed_cleanly

ROOT = Path(__file__).resolve().parents[1]
NODE_TOOLS = ROOT / "tools" / "node"


# --- helpers ----------------------------------------------------------------------------------

def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def validate(path: Path) -> dict:
    """The Khronos validator's report on a .glb or .gltf."""
    node = shutil.which("node")
    require(node is not None, "node is not installed")
    require((NODE_TOOLS / "node_modules" / "gltf-validator").is_dir(),
            "gltf-validator is not installed (npm ci in tools/node)")
    out = subprocess.run([node, str(NODE_TOOLS / "validate.mjs"), str(path)], capture_output=True, text=True,
                         timeout=120, check=True)
    return json.loads(out.stdout)


def assert_valid(path: Path, *, infos_allowed=()) -> dict:
    report = validate(path)
    issues = report["issues"]
    messages = [f"{m['code']}: {m['message']}" for m in issues["messages"]]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, messages
    assert all(m["code"] in infos_allowed for m in issues["messages"]), messages
    return report


def load(path: Path) -> tuple[dict, bytes]:
    if path.suffix == ".gltf":
        doc = json.loads(path.read_text())
        return doc, (path.parent / doc["buffers"][0]["uri"]).read_bytes()
    return read_glb(path.read_bytes())


def accessor(doc: dict, binary: bytes, index: int) -> np.ndarray:
    """An accessor's values as glTF defines them: strided, normalised integers divided out."""
    a = doc["accessors"][index]
    view = doc["bufferViews"][a["bufferView"]]
    dtype = np.dtype({5126: np.float32, 5122: np.int16, 5123: np.uint16, 5125: np.uint32}[a["componentType"]])
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[a["type"]]
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    stride = view.get("byteStride", width * dtype.itemsize)
    assert stride % 4 == 0 or view.get("target") == 34963  # vertex attributes aligned to 4 bytes
    assert (a["count"] - 1) * stride + width * dtype.itemsize <= view["byteLength"]
    rows = np.frombuffer(binary, np.uint8, count=a["count"] * stride, offset=start).reshape(a["count"], stride)
    data = np.ascontiguousarray(rows[:, :width * dtype.itemsize]).view(dtype).reshape(a["count"], width)
    if a.get("normalized"):
        data = np.maximum(data / float(np.iinfo(dtype).max), -1.0)
    return data if width > 1 else data[:, 0]


def primitive(doc: dict, binary: bytes, number: int = 0) -> dict:
    """A primitive's arrays; POSITION (through the node's transform) and NORMAL in the mesh's (east, north, up)."""
    prim = doc["meshes"][0]["primitives"][number]
    out = {name: accessor(doc, binary, i) for name, i in prim["attributes"].items()}
    node = doc["nodes"][0]
    if "scale" in node:
        out["POSITION"] = out["POSITION"] * np.asarray(node["scale"]) + np.asarray(node["translation"])
    for name in ("POSITION", "NORMAL"):
        p = out[name]
        out[name] = np.stack([p[:, 0], -p[:, 2], p[:, 1]], axis=1) + 0.0
    out["indices"] = accessor(doc, binary, prim["indices"]).reshape(-1, 3)
    out["index_type"] = doc["accessors"][prim["indices"]]["componentType"]
    out["material"] = doc["materials"][prim["material"]]
    return out


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    """A 40 × 48 terrain (not square, so rows and columns cannot be swapped unnoticed)."""
    path = tmp_path_factory.mktemp("dem") / "terrain.npy"
    np.save(path, mountains_and_valleys((40, 48), seed=3).z)
    return path


def cli_heightmap(path):
    return ilmshade.read_heightmap(path, cellsize=(30.0, 30.0))


# --- the asset --------------------------------------------------------------------------------

def test_glb_passes_the_validator_and_equals_the_renderer_and_shade(dem, tmp_path):
    """Vertices, normals, triangles = terrain_mesh; _ILM = the ILM; COLOR_0 = shade_color (sRGB decoded)."""
    out = tmp_path / "terrain.glb"
    result = run("export", dem, out, "--float", "--cellsize", 30, 30, "-z", 2, "--color", "hypsometric",
                 "--light-azimuth", 300, "--light-altitude", 50)
    assert result.exit_code == 0, result.output
    assert f"wrote {out} (GLB" in result.output and "1,920 vertices, 3,666 triangles" in result.output
    assert_valid(out)
    doc, binary = load(out)
    assert doc["asset"]["version"] == "2.0" and doc["asset"]["generator"].startswith("ilmshade")
    assert len(doc["meshes"]) == 1 and len(doc["meshes"][0]["primitives"]) == 1
    got = primitive(doc, binary)
    assert set(got) >= {"POSITION", "NORMAL", "_ILM", "COLOR_0"} and "TEXCOORD_0" not in got
    assert got["index_type"] == 5123  # 16-bit: every vertex number fits
    assert "KHR_materials_unlit" in got["material"]["extensions"]

    hm = cli_heightmap(dem)
    ilm = ilmshade.intensity_level_map(hm, z_factor=2, levels="auto", rule="angle")
    mesh = terrain_mesh(hm, ilm, z_factor=2)
    assert len(got["POSITION"]) == mesh.vertex_count == 40 * 48
    np.testing.assert_array_equal(got["POSITION"], mesh.positions)
    np.testing.assert_array_equal(got["NORMAL"], mesh.normals)
    np.testing.assert_array_equal(got["indices"], mesh.indices)
    np.testing.assert_allclose(got["_ILM"], ilm.reshape(-1), atol=1e-6)
    position = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]
    low, high = mesh.bounds
    np.testing.assert_allclose(position["min"], [low[0], low[2], -high[1]], rtol=1e-6)
    np.testing.assert_allclose(position["max"], [high[0], high[2], -low[1]], rtol=1e-6)

    shaded = ilmshade.shade_color(hm, "hypsometric", 300, 50, z_factor=2, levels="auto", rule="angle",
                                  contrast="auto", strength=0.85).reshape(-1, 3)
    sample = np.random.default_rng(0).choice(mesh.vertex_count, 200, replace=False)
    np.testing.assert_allclose(linear_to_srgb(got["COLOR_0"][sample]), shaded[sample], atol=2e-5)
    assert np.ptp(got["COLOR_0"]) > 0.1  # shaded, not flat


def test_gray_vertex_colours_are_shade(tmp_path):
    """From Python, the paper's settings: the gray colours are ilmshade.shade's intensities."""
    hm = mountains_and_valleys(32, seed=5)
    out = ilmshade.export_gltf(hm, tmp_path / "gray.glb", z_factor=1.5, azimuth=90, altitude=30, quantize=False)
    assert out == tmp_path / "gray.glb"
    doc, binary = load(out)
    colors = linear_to_srgb(primitive(doc, binary)["COLOR_0"])
    intensity = ilmshade.shade(hm, 90, 30, z_factor=1.5).reshape(-1)
    np.testing.assert_allclose(colors, np.repeat(intensity[:, None], 3, axis=1), atol=2e-5)
    assert doc["asset"]["extras"]["ilmshade"]["ilm"] == "D=8, L=5"
    assert "export_gltf" in ilmshade.__all__


def test_srgb_round_trip():
    v = np.linspace(0, 1, 101)
    np.testing.assert_allclose(linear_to_srgb(srgb_to_linear(v)), v, atol=1e-6)
    assert float(srgb_to_linear([0.5])[0]) == pytest.approx(0.21404, abs=1e-4)


def test_geographic_terrain_keeps_per_row_cells_and_its_georeference(tmp_path):
    hm = jacksboro_dem()
    out = ilmshade.export_gltf(hm, tmp_path / "jacksboro.gltf", quantize=False)
    assert (tmp_path / "jacksboro.bin").is_file()
    assert_valid(out)
    doc, binary = load(out)
    got = primitive(doc, binary)
    mesh = terrain_mesh(hm)
    np.testing.assert_array_equal(got["POSITION"], mesh.positions)  # dx shrinks with latitude
    assert np.ptp(mesh.positions.reshape(344, 403, 3)[[0, -1], -1, 0]) > 1.0
    geo = doc["asset"]["extras"]["georeference"]
    assert geo["epsg"] == 4326 and geo["geographic"] is True and CRS.from_wkt(geo["crs"]).to_epsg() == 4326
    assert geo["cell_size"] == [float(hm.dy[172]), float(hm.dx[172])]
    assert geo["cell_size_north_row"][1] < geo["cell_size_south_row"][1]  # northern hemisphere
    t = hm.transform
    lon, lat, _ = geo["origin"]
    assert lon == pytest.approx(t.c + t.a * 403 / 2) and lat == pytest.approx(t.f + t.e * 344 / 2)
    assert geo["transform"] == [t.c, t.a, t.b, t.f, t.d, t.e]


def test_nodata_holes_and_projected_georeference(tmp_path):
    z = mountains_and_valleys((36, 30), seed=2).z.copy()
    z[10:16, 8:13] = np.nan  # a hole
    z[:, -2:] = np.nan  # no data along the east edge
    transform = Affine(20.0, 0.0, 500000.0, 0.0, -20.0, 6000000.0)
    dem = tmp_path / "utm.tif"
    with rasterio.open(dem, "w", driver="GTiff", width=30, height=36, count=1, dtype="float32",
                       crs=CRS.from_epsg(32633), transform=transform, nodata=-9999.0) as dst:
        dst.write(np.where(np.isnan(z), -9999.0, z).astype(np.float32), 1)
    out = tmp_path / "utm.glb"
    result = run("export", dem, out, "-q", "-z", 1, "--float")
    assert result.exit_code == 0 and result.output == "", result.output
    assert_valid(out)
    doc, binary = load(out)
    got = primitive(doc, binary)
    hm = ilmshade.read_heightmap(dem)
    mesh = terrain_mesh(hm)
    used = np.unique(mesh.indices)
    assert len(got["POSITION"]) == len(used) < 36 * 30  # nodata vertices left out
    np.testing.assert_array_equal(got["POSITION"], mesh.positions[used])
    np.testing.assert_array_equal(got["POSITION"][got["indices"]], mesh.positions[mesh.indices])
    assert not np.isnan(hm.z.reshape(-1)[used]).any()
    bounds = np.stack([mesh.positions[used].min(axis=0), mesh.positions[used].max(axis=0)])
    np.testing.assert_allclose(bounds, mesh.bounds)
    geo = doc["asset"]["extras"]["georeference"]
    assert geo["epsg"] == 32633 and geo["cell_size"] == [20.0, 20.0]
    assert geo["origin"] == [500000.0 + 20.0 * 15, 6000000.0 - 20.0 * 18, 0.0]


def test_texture_holds_shades_bytes_one_texel_a_grid_point(dem, tmp_path):
    from ilmshade.encoding import intensity_to_byte

    out = tmp_path / "textured.glb"
    result = run("export", dem, out, "--cellsize", 30, 30, "--texture", "--contrast", "none", "--strength", 1,
                 "-z", 1, "--float")
    assert result.exit_code == 0, result.output
    assert_valid(out, infos_allowed=("IMAGE_NPOT_DIMENSIONS",))
    doc, binary = load(out)
    got = primitive(doc, binary)
    assert "COLOR_0" not in got and got["material"]["pbrMetallicRoughness"]["baseColorTexture"]["index"] == 0
    image = doc["images"][0]
    view = doc["bufferViews"][image["bufferView"]]
    png = binary[view["byteOffset"]:view["byteOffset"] + view["byteLength"]]
    with Image.open(io.BytesIO(png)) as im:
        texels = np.asarray(im.convert("RGB"))
    assert texels.shape == (40, 48, 3)
    hm = cli_heightmap(dem)
    shaded = ilmshade.shade_color(hm, "gray", levels="auto", rule="angle")
    np.testing.assert_array_equal(texels, intensity_to_byte(shaded))
    uv = got["TEXCOORD_0"]
    mesh = terrain_mesh(hm)
    np.testing.assert_array_equal(got["POSITION"], mesh.positions)
    r, c = np.divmod(np.arange(40 * 48), 48)
    np.testing.assert_array_equal(np.floor(uv[:, 0] * 48).astype(int), c)
    np.testing.assert_array_equal(np.floor(uv[:, 1] * 40).astype(int), r)


@pytest.fixture(scope="module")
def large(tmp_path_factory):
    path = tmp_path_factory.mktemp("large") / "large.npy"
    np.save(path, mountains_and_valleys(300, seed=4).z)
    return path


def test_32_bit_indices_beyond_65535_vertices(large, tmp_path):
    out = tmp_path / "large.glb"
    assert run("export", large, out, "-q", "-L", 3).exit_code == 0
    assert_valid(out)
    doc, binary = load(out)
    got = primitive(doc, binary)
    assert got["index_type"] == 5125 and len(got["POSITION"]) == 90000
    assert int(got["indices"].max()) == 89999 and len(got["indices"]) == 2 * 299 * 299


def test_level_of_detail_keeps_mesh_vertices_without_cracks(large, tmp_path):
    out = tmp_path / "decimated.glb"
    result = run("export", large, out, "--max-vertices", 20000, "-L", 3, "-z", 1, "--float")
    assert result.exit_code == 0, result.output
    assert "level of detail within" in result.output
    assert_valid(out)
    doc, binary = load(out)
    got = primitive(doc, binary)
    hm = ilmshade.read_heightmap(large)
    mesh = terrain_mesh(hm, ilmshade.intensity_level_map(hm, levels=3, rule="angle"))
    p = got["POSITION"]
    assert 5000 < len(p) <= 20000
    # Every vertex is one of the full mesh's, with its normal and ILM.
    c = np.rint(p[:, 0] + 149.5).astype(int)
    r = np.rint(149.5 - p[:, 1]).astype(int)
    grid = r * 300 + c
    np.testing.assert_array_equal(p, mesh.positions[grid])
    np.testing.assert_array_equal(got["NORMAL"], mesh.normals[grid])
    np.testing.assert_array_equal(got["_ILM"], mesh.ilm[grid])
    np.testing.assert_allclose(np.stack([p.min(0), p.max(0)])[:, :2], mesh.bounds[:, :2])  # corners kept
    # Counter-clockwise from above, no degenerate triangles, and no cracks: open edges only on the border.
    a, b, cc = (p[got["indices"][:, i], :2] for i in range(3))
    area = (b[:, 0] - a[:, 0]) * (cc[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (cc[:, 0] - a[:, 0])
    assert (area > 0).all()
    edges = open_edges(got["indices"])
    ends = p[edges.reshape(-1), :2]
    on_border = (np.isclose(np.abs(ends[:, 0]), 149.5)) | (np.isclose(np.abs(ends[:, 1]), 149.5))
    assert on_border.all()
    tolerance = doc["asset"]["extras"]["ilmshade"]["level_of_detail"]["tolerance"]
    assert tolerance > 0

    # --lod alone: the default budget (1,000,000) keeps this terrain whole.
    whole = tmp_path / "whole.glb"
    assert run("export", large, whole, "--lod", "-q", "-L", 3).exit_code == 0
    assert doc_vertices(whole) == 90000


def doc_vertices(path):
    doc, _ = load(path)
    return doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]["count"]


def test_base_walls_every_open_edge_down_to_a_floor(dem, tmp_path):
    out = tmp_path / "solid.glb"
    result = run("export", dem, out, "--cellsize", 30, 30, "--base", "--base-depth", 50)
    assert result.exit_code == 0, result.output
    assert_valid(out)
    doc, binary = load(out)
    terrain, base = primitive(doc, binary, 0), primitive(doc, binary, 1)
    assert base["material"]["name"] == "base"
    p, n = base["POSITION"], base["NORMAL"]
    floor = float(terrain["POSITION"][:, 2].min()) - 50
    step = doc["nodes"][0]["scale"][0]  # 16-bit positions, one grid for terrain and base
    assert float(p[:, 2].min()) == pytest.approx(floor, abs=1e-3 + step)
    walls = np.isclose(n[:, 2], 0.0)
    edges = 2 * (40 - 1) + 2 * (48 - 1)
    assert walls.sum() == 4 * edges
    centre = terrain["POSITION"][:, :2].mean(axis=0)
    assert ((n[walls, :2] * (p[walls, :2] - centre)).sum(axis=1) > 0).all()  # facing out
    assert np.allclose(n[~walls], [0, 0, -1])
    # The tops of the walls are the terrain's border vertices.
    tops = {tuple(v) for v in p[walls & (p[:, 2] > floor + 1e-3)].round(3)}
    border = terrain["POSITION"][np.unique(open_edges(terrain["indices"]))]
    assert tops == {tuple(v) for v in border.round(3)}
    assert np.allclose(base["_ILM"], 1.0)


# --- bad input: one line, nothing written ------------------------------------------------------

def test_an_output_it_cannot_write(dem, tmp_path):
    out = tmp_path / "terrain.obj"
    assert_failed_cleanly(run("export", dem, out), out, match="must end in .glb (GLB) or .gltf (glTF) or .html")


def test_too_large_at_full_resolution(dem, tmp_path, monkeypatch):
    monkeypatch.setattr(asset, "FULL_RESOLUTION_POINTS", 1000)
    out = tmp_path / "big.glb"
    assert_failed_cleanly(run("export", dem, out, "--cellsize", 30, 30, "--full-resolution"), out,
                          match="40 × 48 = 1,920 points, more than the 1,000 exported at full resolution to GLB; "
                                "decimate it with --max-size, --tolerance or --max-vertices "
                                "(leave out --full-resolution)")
    # By default the size decides, within the format's most vertices.
    result = run("export", dem, out, "--cellsize", 30, 30)
    assert result.exit_code == 0, result.output
    assert doc_vertices(out) <= 1000 and "level of detail within" in result.output
    assert_failed_cleanly(run("export", dem, tmp_path / "b.glb", "--max-vertices", 5000), tmp_path / "b.glb",
                          match="max_vertices 5,000 is more than the 1,000")
    assert_failed_cleanly(run("export", dem, tmp_path / "c.glb", "--max-vertices", 3), tmp_path / "c.glb",
                          match="fewer than the coarsest level of detail keeps")
    with pytest.raises(ilmshade.RasterTooLargeError, match=r"leave out full_resolution=True\)"):
        ilmshade.export_gltf(np.zeros((40, 48)), tmp_path / "d.glb", full_resolution=True)
    assert not (tmp_path / "d.glb").exists()


def test_resolution_options_that_contradict_each_other(dem, tmp_path):
    out = tmp_path / "a.glb"
    assert_failed_cleanly(run("export", dem, out, "--full-resolution", "--max-vertices", 100), out,
                          match="--full-resolution keeps every grid point")
    assert_failed_cleanly(run("export", dem, out, "--tolerance", 1, "--max-vertices", 100), out,
                          match="give --max-vertices or --tolerance, not both")
    assert_failed_cleanly(run("export", dem, out, "--max-size", 0.01), out, match="--max-size")
    assert_failed_cleanly(run("export", dem, out, "--tolerance", -1), out, match="--tolerance")
    with pytest.raises(ValueError, match="full_resolution=True keeps every grid point"):
        ilmshade.export_gltf(np.zeros((40, 48)), out, full_resolution=True, tolerance=1.0)
    with pytest.raises(ValueError, match="tolerance must be a number of ground units"):
        ilmshade.export_gltf(np.zeros((40, 48)), out, tolerance=float("nan"))
    with pytest.raises(ValueError, match="max_bytes must be a number of bytes"):
        ilmshade.export_gltf(np.zeros((40, 48)), out, max_bytes=10)
    assert not out.exists()


def test_an_existing_output_is_kept_without_overwrite(dem, tmp_path):
    out = tmp_path / "kept.glb"
    out.write_bytes(b"a good file")
    assert_failed_cleanly(run("export", dem, out), match="exists; pass --overwrite to replace it")
    assert out.read_bytes() == b"a good file" and not list(tmp_path.glob(".kept.*"))
    gltf_out = tmp_path / "pair.gltf"
    (tmp_path / "pair.bin").write_bytes(b"another file's buffer")
    assert_failed_cleanly(run("export", dem, gltf_out), gltf_out, match="pair.bin exists")
    assert (tmp_path / "pair.bin").read_bytes() == b"another file's buffer"
    assert run("export", dem, out, "--overwrite", "-q").exit_code == 0
    assert read_glb(out.read_bytes())[0]["asset"]["version"] == "2.0"


def test_a_failed_write_leaves_the_old_file(dem, tmp_path, monkeypatch):
    out = tmp_path / "old.glb"
    out.write_bytes(b"the old asset")

    def broken(fh, doc, chunks, length):
        fh.write(b"glTF half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(gltf, "_write_glb", broken)
    assert_failed_cleanly(run("export", dem, out, "--overwrite"), match="cannot write")
    assert out.read_bytes() == b"the old asset" and not list(tmp_path.glob(".old.*"))


def test_python_errors_before_any_work(tmp_path):
    hm = crater(16, radius=4)
    with pytest.raises(ilmshade.OutputError, match="cannot write '.stl'"):
        ilmshade.export_gltf(hm, tmp_path / "a.stl")
    with pytest.raises(ValueError, match="base depth must be a positive number"):
        ilmshade.export_gltf(hm, tmp_path / "a.glb", base=True, base_depth=-1)
    with pytest.raises(ValueError, match="max_vertices must be a whole number"):
        ilmshade.export_gltf(hm, tmp_path / "a.glb", max_vertices=2.5)
    assert list(tmp_path.iterdir()) == []


# --- the vendored viewer library ---------------------------------------------------------------

def test_three_js_is_vendored_at_the_pinned_version_with_its_licence():
    from ilmshade.export.page import THREE_VERSION, vendored_files

    files = vendored_files()
    assert files["VERSION"].strip() == THREE_VERSION
    assert f'="{THREE_VERSION.split(".")[1]}"' in files["three.module.min.js"][:400]  # REVISION
    assert files["LICENSE"].startswith("The MIT License") and "three.js authors" in files["LICENSE"]
    assert "three@$VERSION" in (ROOT / "tools" / "vendor-three.sh").read_text()
    assert f"VERSION={THREE_VERSION}" in (ROOT / "tools" / "vendor-three.sh").read_text()
