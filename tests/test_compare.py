"""The dark-means-deep comparison: the score's parts against references, the acceptance numbers
on the real DEM, and ``ilmshade compare`` through click's runner."""

import csv
import math

import numpy as np
import pytest
import scipy.stats
from click.testing import CliRunner
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from PIL import Image

from ilmshade.cli import main
from ilmshade.compare import (
    CUE_KEYS,
    CueResult,
    compare_cues,
    comparison_cues,
    contact_sheet,
    depth_score,
    relative_height,
    scores_csv,
    scores_table,
    spearman,
)
from ilmshade.datasets import jacksboro_dem
from ilmshade.io import write_raster
from ilmshade.terrain import Heightmap

OUTPUTS = [f"{key}.png" for key in CUE_KEYS] + ["contact_sheet.png", "scores.md", "scores.csv"]


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def assert_failed_cleanly(result, *paths, match):
    assert result.exit_code != 0
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines and lines[-1].startswith("Error: "), result.stderr
    assert sum(line.startswith("Error: ") for line in lines) == 1, result.stderr
    assert match in lines[-1], lines[-1]
    assert "Traceback" not in result.output
    for path in paths:
        assert not path.exists(), f"{path} was written"


# --- relative height ------------------------------------------------------------------------

def brute_force_relative_height(z, reach):
    rows, cols = z.shape
    out = np.full(z.shape, np.nan)
    for r in range(rows):
        for c in range(cols):
            if np.isnan(z[r, c]):
                continue
            window = z[max(0, r - reach):r + reach + 1, max(0, c - reach):c + reach + 1]
            out[r, c] = z[r, c] - np.nanmean(window)
    return out


heights = st.one_of(st.floats(-1000.0, 1000.0), st.just(np.nan))


@given(z=arrays(np.float64, st.tuples(st.integers(1, 9), st.integers(1, 9)), elements=heights),
       reach=st.integers(1, 4))
def test_relative_height_matches_brute_force(z, reach):
    np.testing.assert_allclose(relative_height(z, reach), brute_force_relative_height(z, reach),
                               rtol=1e-9, atol=1e-8, equal_nan=True)


def test_relative_height_hand_worked():
    # A pit 9 below a 5×5 plateau: with reach 1 its square is itself and 8 plateau cells.
    z = np.full((5, 5), 9.0)
    z[2, 2] = 0.0
    rel = relative_height(z, 1)
    assert rel[2, 2] == -8.0
    assert rel[1, 1] == pytest.approx(1.0)  # one of its 9 cells is the pit: mean 8
    assert rel[0, 0] == 0.0  # the pit is out of reach
    # A tilted plane is level with the mean of every square that is not clipped.
    plane = np.add.outer(np.arange(7.0), 2 * np.arange(6.0))
    np.testing.assert_allclose(relative_height(plane, 2)[2:-2, 2:-2], 0.0, atol=1e-12)
    # A Heightmap is taken as its heights.
    np.testing.assert_array_equal(relative_height(Heightmap.from_array(z, 30.0), 1), rel)


def test_relative_height_all_nodata_and_bad_reach():
    assert np.isnan(relative_height(np.full((2, 3), np.nan), 1)).all()
    with pytest.raises(ValueError, match="reach must be at least 1"):
        relative_height(np.zeros((3, 3)), 0)
    with pytest.raises(TypeError, match="reach must be an integer"):
        relative_height(np.zeros((3, 3)), 1.5)
    with pytest.raises(ValueError, match="2-D"):
        relative_height(np.zeros((2, 2, 2)), 1)


# --- Spearman ---------------------------------------------------------------------------------

tied = st.one_of(st.integers(-3, 3).map(float), st.just(np.nan))


@given(pair=st.integers(3, 40).flatmap(
    lambda n: st.tuples(arrays(np.float64, n, elements=tied), arrays(np.float64, n, elements=tied))))
def test_spearman_matches_scipy(pair):
    a, b = pair
    both = np.isfinite(a) & np.isfinite(b)
    assume(both.sum() >= 3 and np.ptp(a[both]) > 0 and np.ptp(b[both]) > 0)
    want = scipy.stats.spearmanr(a[both], b[both]).statistic
    assert spearman(a, b) == pytest.approx(want, abs=1e-12)


def test_spearman_hand_worked():
    x = np.arange(10.0)
    assert spearman(x, np.exp(x)) == 1.0  # any increasing function
    assert spearman(x, -x**3) == -1.0
    # Ties share their mean rank: ranks of (1, 2, 2, 3) are (1, 2.5, 2.5, 4); NaN pairs are left out.
    rx = np.array([1, 2.5, 2.5, 4]) - 2.5
    ry = np.array([1, 3, 2, 4]) - 2.5
    want = rx @ ry / math.sqrt((rx @ rx) * (ry @ ry))
    assert spearman([1, 2, 2, 3, np.nan, 7], [1, 3, 2, 4, 0, np.inf]) == pytest.approx(want)
    assert spearman(np.eye(3), np.eye(3)) == 1.0  # any shape, cell by cell


@pytest.mark.parametrize("a, b, match", [
    ([1, 2, 3], [1, 2], "one shape"),
    ([1, 2, np.nan], [1, 2, 3], "at least 3 cells"),
    ([1, 1, 1, 1], [1, 2, 3, 4], "first array is constant"),
    ([1, 2, 3, 4], [5, 5, 5, np.nan], "second array is constant"),
])
def test_spearman_errors(a, b, match):
    with pytest.raises(ValueError, match=match):
        spearman(a, b)


def test_depth_score_sign():
    z = np.random.default_rng(3).normal(size=(30, 30)).cumsum(axis=0).cumsum(axis=1)
    rel = relative_height(z, 3)
    assert depth_score(rel, z, 3) == 1.0
    assert depth_score(1 - rel, z, 3) == -1.0


# --- the cues and the acceptance numbers ------------------------------------------------------

@pytest.fixture(scope="module")
def jacksboro_results():
    return jacksboro_dem(), compare_cues(jacksboro_dem(), altitude=90.0, directions=8, levels=5,
                                         reach=5)


def test_dark_means_deep_on_the_jacksboro_dem(jacksboro_results):
    hm, results = jacksboro_results
    assert [r.key for r in results] == list(CUE_KEYS)
    scores = {r.key: r.score for r in results}
    assert abs(scores["lambert"]) < 0.15  # overhead light: slope only, no depth
    assert scores["ilm"] >= 0.45
    assert scores["ilm"] - scores["lambert"] >= 0.4
    for r in results:
        assert r.image.dtype == np.float32 and r.image.shape == hm.shape
        assert np.nanmin(r.image) >= 0.0 and np.nanmax(r.image) <= 1.0
        assert -1.0 <= r.score <= 1.0 and r.seconds >= 0.0


def test_panels_are_lambert_times_each_cue(jacksboro_results):
    from ilmshade.horizon import positive_openness, sky_view_factor
    from ilmshade.ilm import intensity_level_map
    from ilmshade.lighting import combine, lambert

    hm, results = jacksboro_results
    images = {r.key: r.image for r in results}
    light = lambert(hm, 315, 90)
    want = {
        "lambert": light,
        "ilm": combine(light, intensity_level_map(hm, 8, 5)),
        "sectors": combine(light, intensity_level_map(hm, 32, 5)),
        "angle": combine(light, intensity_level_map(hm, 8, 5, rule="angle")),
        "multiscale": combine(light, intensity_level_map(hm, 8, (5, 20, 80))),
        "svf": combine(light, sky_view_factor(hm, 8, 5)),
        "openness": combine(light, np.minimum(1, positive_openness(hm, 8, 5) / 90)),
    }
    for key, image in want.items():
        np.testing.assert_allclose(images[key], image, atol=1e-6, err_msg=key)
    assert results[0].score == pytest.approx(depth_score(light, hm, 5))


def test_titles_say_the_parameters():
    titles = [cue.title for cue in comparison_cues(directions=4, levels=3, sectors=16)]
    assert titles == [
        "Lambert alone",
        "Lambert × ILM (shade's default: the map look)",
        "Lambert × ILM (paper, D=4, L=3)",
        "Lambert × ILM (16 angle sectors, L=3)",
        "Lambert × ILM (horizon rule, D=4, L=3)",
        "Lambert × multi-scale ILM (D=4, L=3,12,48)",
        "Lambert × sky-view factor (D=4, radius 3)",
        "Lambert × min(1, openness/90°) (D=4, radius 3)",
    ]
    assert "L=5,40" in comparison_cues(scales=(40, 5))[5].title


@pytest.mark.parametrize("params, error, match", [
    (dict(directions=0), ValueError, "directions must be at least 1"),
    (dict(levels=0), ValueError, "levels must be at least 1"),
    (dict(levels=2.5), TypeError, "levels must be an integer"),
    (dict(sectors=0), ValueError, "sectors must be at least 1"),
    (dict(sectors=5000), ValueError, "sectors must be at most 1024"),
    (dict(scales=()), ValueError, "at least one scale"),
    (dict(scales=(5, 0)), ValueError, "scales must be at least 1"),
    (dict(scales=(5, 5)), ValueError, "names a scale twice"),
])
def test_bad_cue_parameters(params, error, match):
    with pytest.raises(error, match=match):
        comparison_cues(**params)


def test_compare_cues_checks_reach_and_light():
    z = np.zeros((4, 4))
    with pytest.raises(ValueError, match="reach must be at least 1"):
        compare_cues(z, reach=0)
    with pytest.raises(ValueError, match="altitude"):
        compare_cues(z, altitude=91)
    with pytest.raises(ValueError, match="z_factor"):
        compare_cues(z, z_factor=0)


def test_flat_terrain_scores_are_undefined():
    results = compare_cues(np.zeros((6, 6)), levels=2)
    assert all(math.isnan(r.score) for r in results)
    assert "| n/a |" in scores_table(results)


# --- reports ------------------------------------------------------------------------------

def test_scores_table_and_csv(jacksboro_results):
    _, results = jacksboro_results
    table = scores_table(results).splitlines()
    assert table[0] == "| cue | panel | dark-means-deep score | depth contrast (levels) | seconds |"
    assert len(table) == 2 + len(results)
    for line, r in zip(table[2:], results):
        assert line.startswith(f"| `{r.key}` | {r.title} | {r.score:.3f} | {r.contrast:.1f} |")
    rows = list(csv.DictReader(scores_csv(results).splitlines()))
    assert [row["key"] for row in rows] == list(CUE_KEYS)
    assert [row["title"] for row in rows] == [r.title for r in results]
    for row, r in zip(rows, results):
        assert float(row["score"]) == pytest.approx(r.score, abs=1e-6)


def test_contact_sheet(tmp_path):
    image = np.linspace(0, 1, 60).reshape(6, 10).astype(np.float32)
    image[0, 0] = np.nan
    results = [CueResult(key, key, image, 0.5, 0.0) for key in CUE_KEYS]
    out = contact_sheet(results, tmp_path / "sheet.png", title="ramp", caption="a caption",
                        aspect=1.3)
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 1000
    before = out.read_bytes()
    with pytest.raises(ValueError, match="overwrite=True"):
        contact_sheet(results, out, title="again", caption="")
    assert out.read_bytes() == before
    contact_sheet(results[:1], out, title="one", caption="", overwrite=True)
    assert out.read_bytes() != before
    assert [p.name for p in tmp_path.iterdir()] == ["sheet.png"]
    with pytest.raises(ValueError, match="at least one panel"):
        contact_sheet([], tmp_path / "none.png", title="", caption="")


# --- the command ------------------------------------------------------------------------------

@pytest.fixture
def dem(tmp_path):
    """A 90 × 110 corner of the Jacksboro DEM as a geographic GeoTIFF, with a nodata hole."""
    full = jacksboro_dem()
    z = full.z[:90, :110].astype(np.float32)
    z[40:44, 50:55] = np.nan
    hm = Heightmap(z, full.dy[:90], full.dx[:90], transform=full.transform, crs=full.crs)
    return write_raster(tmp_path / "dem.tif", hm, kind="height")


def test_compare_writes_every_output(dem, tmp_path):
    outdir = tmp_path / "cmp"
    result = run("compare", dem, outdir)
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in outdir.iterdir()) == sorted(OUTPUTS)
    for key in CUE_KEYS:
        with Image.open(outdir / f"{key}.png") as im:
            assert im.mode == "L" and im.size == (110, 90)
            gray = np.asarray(im)
        assert (gray[40:44, 50:55] == 0).all() and (gray[:40] > 0).all()  # 0 = nodata
    with Image.open(outdir / "contact_sheet.png") as im:
        assert im.format == "PNG"
    with open(outdir / "scores.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [row["key"] for row in rows] == list(CUE_KEYS)
    table = (outdir / "scores.md").read_text(encoding="utf-8")
    for row in rows:
        score = f"{float(row['score']):.3f}"
        assert f"| `{row['key']}` | {row['title']} | {score} |" in result.stdout
        assert f"| `{row['key']}` | {row['title']} | {score} |" in table
    assert "altitude 90°" in table and "reach 5 cells" in table


def test_compare_parameters_reach_the_panels(dem, tmp_path):
    outdir = tmp_path / "cmp"
    result = run("compare", dem, outdir, "-D", "4", "-L", "3", "--sectors", "12", "--scales", "3,9",
                 "--reach", "4", "-alt", "60", "-q")
    assert result.exit_code == 0 and result.output == ""
    with open(outdir / "scores.csv", newline="", encoding="utf-8") as fh:
        titles = [row["title"] for row in csv.DictReader(fh)]
    assert titles[2] == "Lambert × ILM (paper, D=4, L=3)"
    assert titles[3] == "Lambert × ILM (12 angle sectors, L=3)"
    assert titles[5] == "Lambert × multi-scale ILM (D=4, L=3,9)"
    text = (outdir / "scores.md").read_text(encoding="utf-8")
    assert "altitude 60°" in text and "reach 4 cells" in text


def test_existing_outputs_are_kept_without_overwrite(dem, tmp_path):
    outdir = tmp_path / "cmp"
    outdir.mkdir()
    (outdir / "notes.txt").write_text("mine")
    (outdir / "scores.csv").write_text("precious")
    result = run("compare", dem, outdir)
    assert_failed_cleanly(result, *(outdir / name for name in OUTPUTS if name != "scores.csv"),
                          match="scores.csv exists; pass --overwrite")
    assert (outdir / "scores.csv").read_text() == "precious"
    assert sorted(p.name for p in outdir.iterdir()) == ["notes.txt", "scores.csv"]
    result = run("compare", dem, outdir, "--overwrite")
    assert result.exit_code == 0, result.output
    assert (outdir / "scores.csv").read_text(encoding="utf-8").startswith("key,title,score,depth_contrast,seconds")
    assert (outdir / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in outdir.iterdir()) == sorted(OUTPUTS + ["notes.txt"])


def test_output_may_not_replace_input(tmp_path):
    outdir = tmp_path / "cmp"
    outdir.mkdir()
    png = outdir / "ilm.png"
    Image.fromarray((np.arange(400).reshape(20, 20) % 251).astype(np.uint8)).save(png)
    before = png.read_bytes()
    assert_failed_cleanly(run("compare", png, outdir, "--overwrite"), match="also the input")
    assert png.read_bytes() == before
    assert [p.name for p in outdir.iterdir()] == ["ilm.png"]


def test_missing_input(tmp_path):
    outdir = tmp_path / "cmp"
    assert_failed_cleanly(run("compare", tmp_path / "nope.tif", outdir), outdir, match="nope.tif")


def test_input_that_is_not_a_raster(tmp_path):
    bad = tmp_path / "text.tif"
    bad.write_text("this is not a GeoTIFF\n")
    outdir = tmp_path / "cmp"
    assert_failed_cleanly(run("compare", bad, outdir), outdir, match="text.tif")


def test_outdir_that_is_a_file(dem, tmp_path):
    outdir = tmp_path / "cmp"
    outdir.write_text("a file")
    assert_failed_cleanly(run("compare", dem, outdir), match="is a file, not a folder")
    assert outdir.read_text() == "a file"


def test_outdir_parent_missing(dem, tmp_path):
    outdir = tmp_path / "no" / "cmp"
    assert_failed_cleanly(run("compare", dem, outdir), outdir.parent, match="does not exist")


@pytest.mark.parametrize("args, match", [
    (["-L", "0"], "levels must be at least 1"),
    (["-D", "0"], "directions must be at least 1"),
    (["-D", "2000"], "directions must be at most 1024"),
    (["--sectors", "0"], "sectors must be at least 1"),
    (["--reach", "0"], "reach must be at least 1"),
    (["--scales", "5,x"], "whole numbers separated by commas"),
    (["--scales", "5,5"], "names a scale twice"),
    (["--scales", "0,5"], "scales must be at least 1"),
    (["-alt", "120"], "altitude"),
    (["-z", "0"], "z_factor"),
])
def test_bad_parameters_are_refused_before_reading(tmp_path, args, match):
    outdir = tmp_path / "cmp"
    # IN does not exist: a parameter error must come first, before IN is read.
    assert_failed_cleanly(run("compare", tmp_path / "nope.tif", outdir, *args), outdir, match=match)


def test_help_has_an_example():
    result = run("compare", "--help")
    assert result.exit_code == 0
    assert "Example" in result.output and "ilmshade compare" in result.output
    assert "overhead" in result.output


def test_depth_contrast_is_worked_out_from_the_tenths(jacksboro_results):
    from ilmshade.compare import depth_contrast, relative_height
    from ilmshade.encoding import intensity_to_byte

    hm, results = jacksboro_results
    rel = relative_height(hm, 5)
    ok = np.isfinite(rel)
    for r in results:
        levels = intensity_to_byte(r.image).astype(float)[ok]
        low, high = np.quantile(rel[ok], [0.1, 0.9])
        want = levels[rel[ok] >= high].mean() - levels[rel[ok] <= low].mean()
        assert r.contrast == pytest.approx(want) == pytest.approx(depth_contrast(r.image, rel))
    by_key = {r.key: r for r in results}
    assert abs(by_key["lambert"].contrast) < 10  # overhead light: Lambert alone shows no depth
    assert by_key["default"].contrast > 3 * by_key["ilm"].contrast  # the stretch makes depth show
