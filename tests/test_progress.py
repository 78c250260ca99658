"""What a run says about its progress: a line or JSON object per phase, reaching the end of each.

The contract of ``--progress json`` (docs/cli.md, Progress): stderr carries one
JSON object a line, ``{"phase": NAME, "done": D, "total": T}``, the last of each
phase with ``done == total``; every other stderr line is plain text. Without
a terminal, ``--progress auto`` writes ``Progress: LABEL P% (D of T)`` lines once
the run has taken ``ILMSHADE_PROGRESS_AFTER_S`` seconds (5 by default; 0 here, so
that every phase, however short, shows).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from ilmshade.cli import main
from ilmshade.cli.progress import PHASES, RunProgress, json_lines, progress_lines, resolve_mode
from ilmshade.datasets import mountains_and_valleys


@pytest.fixture
def dem(tmp_path):
    hm = mountains_and_valleys(96, seed=4)
    z = hm.z.copy()
    z[10:20, 30:45] = np.nan  # a hole of nodata
    path = tmp_path / "dem.tif"
    with rasterio.open(path, "w", driver="GTiff", width=96, height=96, count=1, dtype="float32",
                       nodata=-9999.0, crs="EPSG:32633",
                       transform=Affine(30.0, 0, 500000, 0, -30.0, 4000000)) as dst:
        dst.write(np.where(np.isnan(z), -9999.0, z).astype(np.float32), 1)
    return path


def run(*args, env=None):
    result = CliRunner().invoke(main, [str(a) for a in args], env=env)
    assert result.exit_code == 0, result.output
    return result


def json_phases(stderr: str) -> dict[str, list[dict]]:
    """Every JSON object of stderr, by phase; every other line must not look like one."""
    phases: dict[str, list[dict]] = {}
    for line in stderr.splitlines():
        if line.startswith("{"):
            obj = json.loads(line)
            assert set(obj) == {"phase", "done", "total"}, obj
            assert isinstance(obj["done"], int) and isinstance(obj["total"], int), obj
            phases.setdefault(obj["phase"], []).append(obj)
        else:
            assert "phase" not in line, line
    return phases


def assert_each_phase_ends(phases: dict[str, list[dict]]) -> None:
    for name, objs in phases.items():
        done = [o["done"] for o in objs]
        assert done == sorted(done), (name, done)  # never backwards
        assert all(0 <= o["done"] <= o["total"] for o in objs), (name, objs)
        assert objs[-1]["done"] == objs[-1]["total"], (name, objs[-1])
        assert sum(o["done"] == o["total"] for o in objs) == 1, (name, objs)  # one end


def phase_order(stderr: str) -> list[str]:
    names = []
    for line in stderr.splitlines():
        if line.startswith("{"):
            name = json.loads(line)["phase"]
            if not names or names[-1] != name:
                names.append(name)
    return names


def test_in_memory_shade_reports_every_phase_as_json_to_its_end(dem, tmp_path):
    out = tmp_path / "shaded.tif"
    result = run("shade", dem, out, "--overviews", "--progress", "json", "--look", "depth")
    phases = json_phases(result.stderr)
    assert_each_phase_ends(phases)
    # Each phase once, in the order the work does them.
    assert phase_order(result.stderr) == ["reading", "ilm", "histogram", "shading", "writing",
                                          "overviews", "verifying"]
    assert result.stdout.startswith(f"wrote {out}")  # the result line stays on stdout
    # the map look (the default): each scale's percentiles are taken as its ILM is, in the ILM's phase
    mapped = run("shade", dem, tmp_path / "map.tif", "--progress", "json")
    assert_each_phase_ends(json_phases(mapped.stderr))
    assert phase_order(mapped.stderr) == ["reading", "ilm", "shading", "writing", "verifying"]
    assert json_phases(mapped.stderr)["ilm"][-1]["total"] == 4  # one step a scale


def test_streamed_auto_contrast_reports_its_histogram_pass(dem, tmp_path):
    out = tmp_path / "shaded.tif"
    # "relative": the ramp of percentages, whose height range is a pass of its own
    result = run("shade", dem, out, "--chunks", 32, "--color", "relative", "--overviews",
                 "--progress", "json")
    phases = json_phases(result.stderr)
    assert_each_phase_ends(phases)
    assert phase_order(result.stderr) == ["statistics", "histogram", "tiles", "overviews", "verifying"]
    tiles = 3 * 3  # 96 cells in tiles of 32
    # the map look: one histogram pass over the tiles for each of its four scales, one phase
    assert phases["histogram"][-1]["total"] == 4 * tiles and phases["tiles"][-1]["total"] == tiles


def test_a_cog_reports_its_copy(dem, tmp_path):
    result = run("ilm", dem, tmp_path / "ilm.tif", "--cog", "--chunks", 48, "--progress", "json")
    assert_each_phase_ends(json_phases(result.stderr))
    assert phase_order(result.stderr) == ["tiles", "cog", "verifying"]


@pytest.mark.parametrize("command, phases", [
    (["hillshade"], ["reading", "shading", "writing", "verifying"]),
    (["ilm"], ["reading", "ilm", "writing", "verifying"]),
    (["ilm", "--contrast", "auto"], ["reading", "ilm", "histogram", "writing", "verifying"]),
    (["shade", "--contrast", "none"], ["reading", "ilm", "shading", "writing", "verifying"]),
    (["svf"], ["reading", "horizons", "writing", "verifying"]),
    (["openness"], ["reading", "horizons", "writing", "verifying"]),
    (["hillshade", "--chunks", 48], ["tiles", "verifying"]),
])
def test_every_raster_command_takes_progress_json(dem, tmp_path, command, phases):
    result = run(command[0], dem, tmp_path / "out.tif", *command[1:], "--progress", "json")
    assert_each_phase_ends(json_phases(result.stderr))
    assert phase_order(result.stderr) == phases


def test_json_survives_quiet_and_none_silences_everything(dem, tmp_path):
    quiet = run("shade", dem, tmp_path / "a.tif", "-q", "--progress", "json")
    assert quiet.stdout == ""
    assert quiet.stderr and all(line.startswith("{") for line in quiet.stderr.splitlines())
    none = run("shade", dem, tmp_path / "b.tif", "--progress", "none",
               env={"ILMSHADE_PROGRESS_AFTER_S": "0"})
    assert none.stderr == ""


def test_an_unknown_progress_mode_is_a_usage_error(dem, tmp_path):
    result = CliRunner().invoke(main, ["shade", str(dem), str(tmp_path / "a.tif"), "--progress", "bars"])
    assert result.exit_code == 2 and "--progress" in result.stderr
    assert not (tmp_path / "a.tif").exists()


def progress_labels(stderr: str) -> list[str]:
    """The phase labels of the ``Progress:`` lines, each once, in order."""
    labels = []
    for line in stderr.splitlines():
        assert line.startswith(("Progress: ", "Note: ")), line
        if line.startswith("Progress: "):
            label = line[len("Progress: "):].rsplit(" ", 4)[0]
            if not labels or labels[-1] != label:
                labels.append(label)
    return labels


def test_without_a_terminal_each_phase_of_a_long_in_memory_run_writes_lines(dem, tmp_path):
    # A run longer than the threshold (here 0 s): every phase prints lines, and its end.
    result = run("shade", dem, tmp_path / "s.tif", "--look", "depth", env={"ILMSHADE_PROGRESS_AFTER_S": "0"})
    assert progress_labels(result.stderr) == ["Reading", "ILM", "Contrast histogram", "Shading", "Writing",
                                              "Verifying"]
    ends = [line for line in result.stderr.splitlines() if " 100% (" in line]
    assert len(ends) == 6, result.stderr


def test_without_a_terminal_each_phase_of_a_streamed_auto_contrast_run_writes_lines(dem, tmp_path):
    result = run("shade", dem, tmp_path / "s.tif", "--chunks", 32, env={"ILMSHADE_PROGRESS_AFTER_S": "0"})
    assert progress_labels(result.stderr) == ["Contrast histogram", "Shading tiles", "Verifying"]
    assert "Progress: Contrast histogram 100% (36 of 36)" in result.stderr.splitlines()  # 9 tiles × 4 scales


def test_a_short_run_and_a_quiet_one_write_no_lines(dem, tmp_path):
    short = run("shade", dem, tmp_path / "a.tif", env={"ILMSHADE_PROGRESS_AFTER_S": "3600"})
    assert "Progress:" not in short.stderr
    quiet = run("shade", dem, tmp_path / "b.tif", "-q", env={"ILMSHADE_PROGRESS_AFTER_S": "0"})
    assert quiet.stderr == "" and quiet.stdout == ""


def test_json_lines_write_each_percent_once_and_the_end_once(capsys):
    update = json_lines("ilm")
    for done in (0, 1, 2, 3, 500, 999, 1000, 1000):
        update(done, 1000)
    objs = [json.loads(line) for line in capsys.readouterr().err.splitlines()]
    assert [o["done"] for o in objs] == [0, 500, 999, 1000]


def test_lines_wait_for_the_threshold_of_the_run_not_of_the_phase(monkeypatch, capsys):
    monkeypatch.setenv("ILMSHADE_PROGRESS_AFTER_S", "10")
    now = [0.0]
    run_progress = RunProgress("lines", clock=lambda: now[0])
    first = run_progress.phase("reading")
    first(0, 1)
    now[0] = 11.0
    first(1, 1)
    second = run_progress.phase("writing")  # starts after the threshold: shows from its start
    second(0, 1)
    second(1, 1)
    assert capsys.readouterr().err.splitlines() == [
        "Progress: Reading 100% (1 of 1)", "Progress: Writing 0% (0 of 1)", "Progress: Writing 100% (1 of 1)"]


def test_modes():
    assert resolve_mode("auto", False, terminal=True) == "bar"
    assert resolve_mode("auto", False, terminal=False) == "lines"
    assert resolve_mode("none", False, terminal=True) == "none"
    assert resolve_mode("json", True) == "json"
    with pytest.raises(ValueError, match="--progress"):
        resolve_mode("bars", False)
    assert set(PHASES) >= {"reading", "histogram", "ilm", "shading", "writing", "verifying", "overviews"}
    assert progress_lines("x", clock=lambda: 0.0) is not None


def test_a_slow_warm_up_that_compiles_nothing_says_nothing(monkeypatch, capsys):
    """The note is numba compiling, not time: a warm-up that takes seconds loading says nothing."""
    import time

    from ilmshade.cli import pipeline

    monkeypatch.setattr(pipeline, "_said_compiling", False)
    with pipeline.warming_up(lambda: time.sleep(1.0)):
        pass
    assert capsys.readouterr().err == ""


def test_a_warm_up_that_compiles_says_so_once(monkeypatch, capsys):
    import numba

    from ilmshade.cli import pipeline
    from ilmshade.kernels import jit

    monkeypatch.setattr(pipeline, "_said_compiling", False)
    before = jit.compiles_started()

    def compiles():
        @numba.njit(cache=False)
        def fresh(x):  # a new function: nothing cached, numba compiles it
            return x + 1

        fresh(1)

    with pipeline.warming_up(compiles):
        pass
    with pipeline.warming_up(compiles):  # a second time in the process: not again
        pass
    assert jit.compiles_started() >= before + 2
    assert capsys.readouterr().err.splitlines() == [pipeline.COMPILING_NOTE]


def test_the_progress_threshold_holds_the_note_back(monkeypatch, capsys):
    """``ILMSHADE_PROGRESS_AFTER_S`` set high (as tests comparing stderr exactly set it): no note.

    The warm-up compiles (the count grows), yet the block ends long before the threshold.
    """
    import numba

    from ilmshade.cli import pipeline
    from ilmshade.kernels import jit

    monkeypatch.setattr(pipeline, "_said_compiling", False)
    monkeypatch.setenv("ILMSHADE_PROGRESS_AFTER_S", "3600")
    before = jit.compiles_started()

    def compiles():
        numba.njit(cache=False)(lambda x: x - 1)(3)

    with pipeline.warming_up(compiles):
        pass
    assert jit.compiles_started() > before
    assert capsys.readouterr().err == "" and not pipeline._said_compiling
    monkeypatch.setenv("ILMSHADE_PROGRESS_AFTER_S", "0")  # from the start: the note, as by default
    with pipeline.warming_up(compiles):
        pass
    assert capsys.readouterr().err.splitlines() == [pipeline.COMPILING_NOTE]


def test_quiet_warm_up_says_nothing(monkeypatch, capsys):
    import numba

    from ilmshade.cli import pipeline

    monkeypatch.setattr(pipeline, "_said_compiling", False)

    def compiles():
        numba.njit(cache=False)(lambda x: x * 2)(3)

    with pipeline.warming_up(compiles, quiet=True):
        pass
    assert capsys.readouterr().err == ""


def test_a_long_step_shows_its_phase_before_it_ends(monkeypatch, capsys):
    """A phase counted in one step (a read, the shading) shows at 0% once the run has taken the threshold."""
    import threading

    from ilmshade.cli import pipeline
    from ilmshade.progress import reporting_to

    monkeypatch.setenv("ILMSHADE_PROGRESS_AFTER_S", "0.2")
    shown = threading.Event()
    run_progress = RunProgress("lines")
    seen = []
    with reporting_to(run_progress), pipeline.steps("reading"):
        # The block waits for the 0% line (at most 60 s, never in a passing run).
        for _ in range(600):
            seen = capsys.readouterr().err.splitlines()
            if seen:
                shown.set()
                break
            threading.Event().wait(0.1)
    assert shown.is_set() and seen == ["Progress: Reading 0% (0 of 1)"]
    assert capsys.readouterr().err.splitlines() == ["Progress: Reading 100% (1 of 1)"]


@pytest.mark.parametrize("problem", ["missing", "bad-option", "clobber"])
def test_a_failing_run_with_progress_json_still_says_one_plain_error(dem, tmp_path, problem):
    from faultkit import assert_clean_failure, snapshot

    out = tmp_path / "out.tif"
    args = {"missing": ["shade", tmp_path / "nope.tif", out],
            "bad-option": ["shade", dem, out, "--co", "COMPRESS=NOPE"],
            "clobber": ["shade", dem, dem.with_name("dem.tif")]}[problem]
    before = snapshot(tmp_path)
    result = CliRunner().invoke(main, [str(a) for a in args] + ["--progress", "json"])
    line = assert_clean_failure(result.exit_code, result.stderr, tmp_path, before)
    assert not line.startswith("{")


def test_render_reports_reading_and_the_ilm(dem, tmp_path):
    from test_render_cli import require

    require("egl")  # skipped without EGL, failed under CI
    result = CliRunner().invoke(main, ["render", str(dem), str(tmp_path / "r.png"), "--size", "64", "48",
                                       "--progress", "json"])
    assert result.exit_code == 0, result.output
    phases = json_phases(result.stderr)
    assert_each_phase_ends(phases)
    assert {"reading", "ilm"} <= set(phases)


@given(total=st.integers(1, 10_000), data=st.data())
@settings(max_examples=60, deadline=None)
def test_json_lines_for_any_counts_reach_the_end_once_in_at_most_102_lines(total, data):
    import contextlib
    import io

    dones = sorted(data.draw(st.lists(st.integers(0, total), max_size=300))) + [total]
    buffer = io.StringIO()
    with contextlib.redirect_stderr(buffer):
        update = json_lines("tiles")
        for done in dones:
            update(done, total)
    objs = [json.loads(line) for line in buffer.getvalue().splitlines()]
    assert_each_phase_ends({"tiles": objs})
    assert len(objs) <= 102  # each whole percent once, and the end
