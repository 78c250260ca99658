"""``ilmshade render``, ``orbit``, ``view`` and ``demo --3d`` through click's runner.

Each command must write a valid picture or animation, and fail with one
``Error:`` line, a non-zero exit and nothing written on bad input. Under CI
(``CI=true``) a missing EGL or moderngl-window fails these tests; elsewhere
the tests that need them are skipped with the reason.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from conftest import require as require_tool
from ilmshade.cli import main
from ilmshade.datasets import mountains_and_valleys
from ilmshade.render3d.offscreen import headless_unavailable


def require(what: str):
    """Skip (or, under CI, fail) without EGL ("egl") or an importable module."""
    if what == "egl":
        reason = headless_unavailable()
    else:
        reason = None if importlib.util.find_spec(what) else f"{what} is not installed"
    require_tool(not reason, reason)


def run(*args, env=None):
    return CliRunner().invoke(main, [str(a) for a in args], env=env)


def assert_failed_cleanly(result, *unwritten, match=None):
    assert result.exit_code != 0, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert lines and lines[-1].startswith("Error:"), result.output
    assert sum(line.startswith("Error:") for line in lines) == 1
    assert "Traceback" not in result.output
    if match:
        assert match in lines[-1], lines[-1]
    for path in unwritten:
        assert not path.exists()
        assert not list(path.parent.glob(f".{path.stem}.*"))  # no temporary left


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    path = tmp_path_factory.mktemp("dem") / "terrain.npy"
    np.save(path, mountains_and_valleys(40).z)
    return path


# --- pictures ---------------------------------------------------------------------------------

def test_render_writes_a_png_of_the_size_asked(dem, tmp_path):
    require("egl")
    out = tmp_path / "view.png"
    result = run("render", dem, out, "--size", 64, 48, "--cellsize", 30, 30, "-z", 2,
                 "--light-azimuth", 270, "--light-altitude", 60, "--elevation", 35, "--azimuth", 200)
    assert result.exit_code == 0, result.output
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size == (64, 48) and im.mode == "RGB"
        pixels = np.asarray(im)
    assert pixels.std() > 10  # not a blank picture
    assert f"wrote {out}" in result.output
    assert "Lambert × ILM (look depth; D=8, L=10 (auto: 300 m), rule angle; contrast auto" in result.output
    assert "camera 200°/35°" in result.output and "light 270°/60°" in result.output


def test_render_without_ilm_and_with_a_ramp(dem, tmp_path):
    require("egl")
    from ilmshade.render3d.scene import BACKGROUND

    plain, deep = tmp_path / "plain.png", tmp_path / "deep.png"
    sky = "#" + "".join(f"{round(255 * c):02x}" for c in BACKGROUND)
    common = ("--size", 48, 36, "--cellsize", 30, 30, "--light-altitude", 90, "--samples", 0,
              "--base", "none", "--background", sky)
    assert run("render", dem, plain, "--no-ilm", *common, "-q").exit_code == 0
    assert run("render", dem, deep, *common, "-q", "--color", "hypsometric").exit_code == 0
    a, b = np.asarray(Image.open(plain)), np.asarray(Image.open(deep))
    assert a.shape == b.shape == (36, 48, 3)
    ground = np.any(np.abs(a.astype(int) - [round(255 * c) for c in BACKGROUND]) > 1, axis=-1)
    assert ground.mean() > 0.3
    assert np.ptp(a[ground].astype(int), axis=-1).max() <= 1  # gray
    assert np.ptp(b[ground].astype(int), axis=-1).max() > 30  # coloured


def test_render_compare_is_figure_4(dem, tmp_path):
    require("egl")
    out = tmp_path / "fig4.png"
    result = run("render", dem, out, "--compare", "--size", 64, 48, "--cellsize", 30, 30)
    assert result.exit_code == 0, result.output
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 2 * 64 and im.size[0] > im.size[1]
    assert "figure 4" in result.output


def test_orbit_writes_a_looping_gif(dem, tmp_path):
    require("egl")
    out = tmp_path / "turn.gif"
    result = run("orbit", dem, out, "--frames", 4, "--size", 40, 30, "--cellsize", 30, 30, "--fps", 10)
    assert result.exit_code == 0, result.output
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == 4 and im.size == (40, 30)
        assert im.info.get("loop") == 0 and im.info.get("duration") == 100
        frames = []
        for i in range(im.n_frames):
            im.seek(i)
            frames.append(np.asarray(im.convert("RGB")))
    assert not np.array_equal(frames[0], frames[1])  # the camera turned
    assert "GIF of 4 frames" in result.output


def gif_frames(path):
    with Image.open(path) as im:
        frames = []
        for i in range(im.n_frames):
            im.seek(i)
            frames.append(np.asarray(im.convert("RGB")).astype(int))
    return frames


@pytest.mark.parametrize("shape", [(40, 40), (12, 90)], ids=["square", "long-thin"])
def test_every_frame_of_an_orbit_holds_the_whole_terrain(tmp_path, shape):
    """Issue 26: a solid background never touched by the terrain (or its base) at the border."""
    require("egl")
    dem = tmp_path / "terrain.npy"
    np.save(dem, mountains_and_valleys(max(shape)).z[:shape[0], :shape[1]])
    out = tmp_path / "turn.gif"
    result = run("orbit", dem, out, "--frames", 12, "--size", 96, 72, "--cellsize", 30, 30,
                 "--background", "#ff00ff", "--samples", 0, "-q")
    assert result.exit_code == 0, result.output
    frames = gif_frames(out)
    assert len(frames) == 12
    for i, frame in enumerate(frames):
        terrain = np.abs(frame - [255, 0, 255]).max(axis=-1) > 24
        border = np.concatenate([terrain[0], terrain[-1], terrain[:, 0], terrain[:, -1]])
        assert not border.any(), f"frame {i}: the terrain touches the border"
        rows, cols = np.nonzero(terrain)
        # ... and it is not lost in the middle: it spans most of the picture one way or the other.
        assert max(np.ptp(rows) / 72, np.ptp(cols) / 96) > 0.75, i


def test_orbit_gif_takes_one_palette_and_a_smaller_default_size(dem, tmp_path):
    """Issue 26: GIF frames share one palette (at most 255 colours in all), close to the rendering."""
    require("egl")
    out = tmp_path / "turn.gif"
    result = run("orbit", dem, out, "--frames", 3, "--cellsize", 30, 30, "--color", "hypsometric")
    assert result.exit_code == 0, result.output
    assert "480×360" in result.output
    frames = gif_frames(out)
    assert frames[0].shape == (360, 480, 3)
    colours = np.unique(np.concatenate([f.reshape(-1, 3) for f in frames]), axis=0)
    assert 32 < len(colours) <= 255


def test_gif_frames_are_mapped_to_one_palette_without_dither(tmp_path):
    from ilmshade.cli.orbit import _write_gif

    # Gray ramps turning, under a sky of one colour: what a render of the gray terrain holds.
    ramp = np.linspace(0, 255, 96)
    frames = []
    for i in range(6):
        picture = np.repeat(np.tile(np.roll(ramp, 16 * i), (64, 1))[..., None], 3, axis=-1)
        picture[:12] = (150, 180, 210)
        frames.append(picture.astype(np.uint8))
    path = tmp_path / "t.gif"
    _write_gif(path, frames, 10.0)
    back = gif_frames(path)
    assert len(back) == 6
    for given, got in zip(frames, back):  # close everywhere, no dither's noise (Pillow maps to 3 levels)
        assert np.abs(got - given.astype(int)).max() <= 3
    colours = np.unique(np.concatenate([f.reshape(-1, 3) for f in back]), axis=0)
    assert len(colours) <= 255


def test_orbit_writes_an_mp4(dem, tmp_path):
    require("egl")
    require("imageio_ffmpeg")
    import imageio.v2 as iio2

    out = tmp_path / "turn.mp4"
    result = run("orbit", dem, out, "--frames", 6, "--size", 48, 32, "--cellsize", 30, 30, "-q")
    assert result.exit_code == 0, result.output
    reader = iio2.get_reader(str(out), format="FFMPEG")
    frames = [frame for frame in reader]
    reader.close()
    assert len(frames) == 6 and frames[0].shape == (32, 48, 3)


def test_view_runs_a_few_frames_headless(dem):
    require("egl")
    require("moderngl_window")
    result = run("view", dem, "--window", "headless", "--frames", 3, "--size", 96, 64,
                 "--cellsize", 30, 30, "-L", 3)
    assert result.exit_code == 0, result.output
    assert "for 3 frames" in result.output and "D=8, L=3" in result.output


def test_demo_3d_adds_figure_4_for_the_default_terrain(tmp_path):
    require("egl")
    result = run("demo", tmp_path, "--size", 32, "--3d")
    assert result.exit_code == 0, result.output
    figure = tmp_path / "mountains_fig4_3d_lambert_vs_ilm.png"
    with Image.open(figure) as im:
        assert im.format == "PNG" and im.size[0] > 1000
    assert not (tmp_path / "jacksboro_fig4_3d_lambert_vs_ilm.png").exists()
    assert f"figure 4: {figure}" in result.output
    assert len(list(tmp_path.glob("*.png"))) == 7


# --- errors: one line, non-zero exit, nothing written -----------------------------------------

def test_render_refuses_other_formats_and_existing_files(dem, tmp_path):
    jpg = tmp_path / "view.jpg"
    assert_failed_cleanly(run("render", dem, jpg), jpg, match=".png")
    gif = tmp_path / "x.png"
    assert_failed_cleanly(run("orbit", dem, gif), gif, match=".gif (GIF) or .mp4 (MP4)")
    existing = tmp_path / "exists.png"
    existing.write_bytes(b"keep")
    assert_failed_cleanly(run("render", dem, existing), match="--overwrite")
    assert existing.read_bytes() == b"keep"
    missing = tmp_path / "nope" / "v.png"
    assert_failed_cleanly(run("render", dem, missing), missing, match="does not exist")
    out = tmp_path / "v.png"
    assert_failed_cleanly(run("render", tmp_path / "none.npy", out), out, match="none.npy")
    assert_failed_cleanly(run("render", dem, out, "--compare", "--no-ilm"), out, match="--no-ilm")
    assert_failed_cleanly(run("render", dem, out, "-L", 0), out, match="levels")
    assert_failed_cleanly(run("render", dem, out, "--light-altitude", 95), out)
    mp4 = tmp_path / "odd.mp4"
    assert_failed_cleanly(run("orbit", dem, mp4, "--size", 41, 30), mp4, match="even")


def test_render_font_of_a_non_font_one_line_nothing_written(dem, tmp_path):
    """Issue 26: ``--font`` of a file that is not a font (or of none) fails before any work."""
    notes = tmp_path / "notes.ttf"
    notes.write_text("not a font")
    out = tmp_path / "v.png"
    assert_failed_cleanly(run("render", dem, out, "--title", "Łódź", "--font", notes), out,
                          match="is not a font file")
    assert_failed_cleanly(run("render", dem, out, "--font", tmp_path / "missing.ttf"), out,
                          match="does not exist")
    out.write_bytes(b"keep")
    assert_failed_cleanly(run("render", dem, out, "--font", notes, "--overwrite"), match="is not a font file")
    assert out.read_bytes() == b"keep"


def test_render_title_in_a_font_given(dem, tmp_path):
    require("egl")
    from ilmshade.render3d.furniture import default_font_path

    serif = default_font_path().with_name("DejaVuSerif.ttf")
    pictures = []
    for name, extra in (("sans.png", ()), ("serif.png", ("--font", serif))):
        out = tmp_path / name
        result = run("render", dem, out, "--size", 200, 150, "--cellsize", 30, 30, "--title", "Zürich — Łódź",
                     "-q", *extra)
        assert result.exit_code == 0, result.output
        pictures.append(np.asarray(Image.open(out)).astype(int))
    differ = np.any(pictures[0] != pictures[1], axis=-1)
    assert differ.any() and np.nonzero(differ)[0].max() < 30  # only the title, at the top


def test_without_egl_one_clear_line_and_nothing_written(dem, tmp_path):
    require("egl")
    out = tmp_path / "v.png"
    result = run("render", dem, out, env={"GLCONTEXT_LINUX_LIBEGL": "/nonexistent/libEGL.so.1"})
    assert_failed_cleanly(result, out, match="cannot create a headless OpenGL 3.3 context with EGL")
    gif = tmp_path / "t.gif"
    result = run("orbit", dem, gif, env={"GLCONTEXT_LINUX_LIBEGL": "/nonexistent/libEGL.so.1"})
    assert_failed_cleanly(result, gif, match="apt-get install")


def test_view_without_a_display_says_so(dem, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if sys.platform.startswith("linux"):
        assert_failed_cleanly(run("view", dem), match="no display")


# --- help -------------------------------------------------------------------------------------

def test_help_has_examples_and_the_viewer_keys():
    for command in ("render", "orbit", "view"):
        result = run(command, "--help")
        assert result.exit_code == 0
        assert "Example" in result.output and f"ilmshade {command}" in result.output
    text = run("view", "--help").output
    from ilmshade.render3d.viewer import KEYS, keys_help

    for line in keys_help().splitlines():
        assert line.strip() in text  # the help lists exactly the bindings the viewer has
    assert len(KEYS) == 13 and "Esc" in text and "left drag" in text
    assert "figure 4" in run("demo", "--help").output


def test_the_command_line_starts_without_opengl():
    code = ("import sys, ilmshade.cli; print(sorted(m for m in ('moderngl', 'moderngl_window', 'glcontext', "
            "'imageio', 'ilmshade.render3d.scene') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
