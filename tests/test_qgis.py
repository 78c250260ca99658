"""The QGIS plugin (qgis/ilmshade_qgis): a Processing provider running the ``ilmshade`` command.

Two parts. The plugin's plain-Python modules (finding the command, its
environment, its arguments, its progress, stopping it) are tested here in the
test interpreter, QGIS or not. The plugin itself runs in QGIS: headless
through ``qgis_process.bin`` (Debian's ``qgis_process`` wrapper fails every
command in 3.22), with a throwaway profile, and from PyQGIS (a script run by
the system Python) to cancel a run. Outside CI those tests are skipped where
QGIS is not installed; under ``CI=true`` they run (``.ci/run`` installs it).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
import rasterio

from conftest import require
from faultkit import snapshot, temp_files

REPO = Path(__file__).resolve().parent.parent
PLUGINS = REPO / "qgis"
#: The shared 1 m lidar DEM, where the test data sits beside the clone (as tests/test_depth_shows.py).
LIDAR = REPO.parent / "shared" / "data" / "lidar_1m_nodata.tif"
QGIS_PROCESS = Path("/usr/bin/qgis_process.bin")
SYSTEM_PYTHON = Path("/usr/bin/python3")
#: The command the plugin runs in these tests: this environment's.
ILMSHADE = Path(sys.executable).with_name("ilmshade")

sys.path.insert(0, str(PLUGINS))
from ilmshade_qgis import runner, specs  # noqa: E402  (plain Python: no qgis import)

sys.path.remove(str(PLUGINS))


# --- the plugin's plain-Python modules ----------------------------------------------------------


def _executable(folder: Path, name: str = "ilmshade") -> Path:
    path = folder / name
    path.write_text("#!/bin/sh\nexit 0\n")
    path.chmod(0o755)
    return path


def test_the_command_is_found_from_the_setting_then_the_variable_then_path(tmp_path):
    (tmp_path / "bin").mkdir()
    on_path = _executable(tmp_path / "bin")
    in_variable = _executable(tmp_path, "from-variable")
    in_setting = _executable(tmp_path, "from-setting")
    environ = {"PATH": str(on_path.parent), runner.ENVIRONMENT_VARIABLE: str(in_variable)}
    assert runner.find_executable(str(in_setting), environ) == str(in_setting)
    assert runner.find_executable("", environ) == str(in_variable)
    assert runner.find_executable(None, {"PATH": str(on_path.parent)}) == str(on_path)


@pytest.mark.parametrize("case", ["nothing", "missing", "folder", "not executable"])
def test_a_missing_or_unusable_command_is_one_message_naming_the_setting(tmp_path, case):
    not_executable = tmp_path / "plain"
    not_executable.write_text("")
    setting = {"nothing": "", "missing": str(tmp_path / "nowhere" / "ilmshade"), "folder": str(tmp_path),
               "not executable": str(not_executable)}[case]
    with pytest.raises(runner.CommandError) as caught:
        runner.find_executable(setting, {"PATH": str(tmp_path / "empty")})
    message = str(caught.value)
    assert "\n" not in message
    assert runner.SETTING_PLACE in message and runner.ENVIRONMENT_VARIABLE in message
    if case != "nothing":
        assert setting in message


def test_a_command_that_does_not_run_is_reported_naming_the_setting(tmp_path):
    broken = tmp_path / "ilmshade"
    broken.write_text("#!/bin/sh\necho 'Traceback (most recent call last):' >&2\n"
                      "echo 'ModuleNotFoundError: No module named numba' >&2\nexit 1\n")
    broken.chmod(0o755)
    outcome = runner.run_command([str(broken), "shade", "in.tif", "out.tif"], environ=os.environ)
    message = runner.failure_message(str(broken), outcome)
    assert runner.SETTING_PLACE in message and "No module named numba" in message
    with pytest.raises(runner.CommandError, match="cannot be run"):
        runner.run_command([str(tmp_path / "plain")], environ=os.environ)


def test_the_environment_drops_qgis_python_gdal_and_proj_variables():
    environ = {name: "x" for name in runner.DROPPED_VARIABLES} | {"PATH": "/bin", "HOME": "/home/u"}
    assert runner.command_environment(environ) == {"PATH": "/bin", "HOME": "/home/u"}
    assert set(runner.DROPPED_VARIABLES) == {"PYTHONHOME", "PYTHONPATH", "GDAL_DATA", "GDAL_DRIVER_PATH",
                                             "PROJ_LIB", "PROJ_DATA"}


def test_progress_is_read_from_json_lines_and_from_progress_lines():
    assert runner.parse_progress('{"phase": "ILM", "done": 160, "total": 400}') == runner.Progress("ILM", 160, 400)
    assert runner.parse_progress("Progress: Shading tiles 40% (1,600 of 4,000)") == runner.Progress(
        "Shading tiles", 1600, 4000)
    assert runner.parse_progress("Progress: ILM 100% (400 of 400)").percent == 100.0
    for other in ("Error: no", "Note: compiling the kernels", '{"phase": "ILM"}', "{not json", ""):
        assert runner.parse_progress(other) is None


def test_a_run_reports_progress_and_messages_and_cancelling_it_sends_sigterm(tmp_path):
    command = tmp_path / "ilmshade"
    command.write_text(textwrap.dedent("""\
        #!/bin/sh
        trap 'echo "Terminated: no output was written." >&2; exit 143' TERM
        echo '{"phase": "reading", "done": 1, "total": 1}' >&2
        echo 'Note: a note' >&2
        echo '{"phase": "ilm", "done": 250, "total": 500}' >&2
        i=0; while [ $i -lt 600 ]; do sleep 0.1; i=$((i + 1)); done
        echo 'finished without being stopped' >&2
        """))
    command.chmod(0o755)
    seen = []
    outcome = runner.run_command([str(command)], environ=os.environ, on_progress=seen.append,
                                 is_cancelled=lambda: len(seen) == 2, grace_s=30)
    assert seen == [runner.Progress("reading", 1, 1), runner.Progress("ilm", 250, 500)]
    assert seen[1].percent == 50.0
    assert outcome.cancelled and outcome.returncode == 143
    assert outcome.messages == ["Note: a note", "Terminated: no output was written."]


def _click_commands():
    from ilmshade.cli import main

    return {name: main.get_command(None, name) for name in specs.COMMANDS}


def test_every_parameter_is_an_option_of_its_command_with_the_same_choices():
    for name, command in _click_commands().items():
        options = {opt: param for param in command.params for opt in (*param.opts, *param.secondary_opts)}
        for spec in specs.COMMANDS[name].specs:
            if spec.kind == "mode":
                assert all("-" + choice in options for choice in spec.choices), (name, spec.name)
                continue
            assert spec.flag in options, (name, spec.name, spec.flag)
            choices = getattr(options[spec.flag].type, "choices", None)
            if spec.kind == "enum" and choices is not None:
                assert set(spec.choices) <= set(choices), (name, spec.name)


def test_parameters_left_out_pass_no_option_so_the_commands_defaults_apply():
    for name in specs.COMMANDS:
        assert specs.command_arguments(name, {}) == []
        assert specs.full_arguments("ilmshade", name, "in.tif", "out.tif", {}) == [
            "ilmshade", name, "in.tif", "out.tif", "--overwrite"]
    assert specs.given_values({"LEVELS": "", "AZIMUTH": None, "RULE": "height"}) == {"RULE": "height"}


def test_parameters_given_become_the_commands_options():
    given = {"AZIMUTH": 200.0, "LEVELS": "5,20,80", "RULE": "height", "LIGHT_MODE": "igor", "DIRECTIONS": 16.0,
             "CREATION_OPTIONS": "COMPRESS=LZW  PREDICTOR=2", "ALPHA": True, "OVERVIEWS": False, "EDGES": "1"}
    assert specs.command_arguments("shade", given) == [
        "--azimuth", "200.0", "--levels", "5,20,80", "--rule", "height", "-igor", "--directions", "16",
        "--co", "COMPRESS=LZW", "--co", "PREDICTOR=2", "--alpha", "--edges", "nodata"]
    assert specs.command_arguments("shade", {"LOOK": "paper", "COLOR_RANGE": "-100, 50"}) == [
        "--look", "paper", "--color-range", "-100", "50"]
    with pytest.raises(runner.CommandError, match="two numbers"):
        specs.command_arguments("shade", {"COLOR_RANGE": "5"})
    with pytest.raises(runner.CommandError, match="whole number"):
        specs.command_arguments("svf", {"RADIUS": 2.5})
    with pytest.raises(runner.CommandError, match="exclude each other"):
        specs.command_arguments("shade", {"COLOR": "hypsometric", "COLOR_FILE": "ramp.txt"})


def test_the_plugin_zip_has_the_layout_qgis_installs(tmp_path):
    make = shutil.which("make")
    require(make is not None, "make is not installed")
    dist = tmp_path / "dist"
    subprocess.run([make, "-s", "qgis-plugin", f"DIST={dist}", f"PYTHON={sys.executable}"], cwd=REPO,
                   check=True, capture_output=True)
    from ilmshade import __version__

    archive = dist / f"ilmshade_qgis-{__version__}.zip"
    with zipfile.ZipFile(archive) as zf:
        names = zf.namelist()
        metadata = zf.read("ilmshade_qgis/metadata.txt").decode()
    assert all(name.startswith("ilmshade_qgis/") for name in names)
    assert {"ilmshade_qgis/__init__.py", "ilmshade_qgis/metadata.txt", "ilmshade_qgis/LICENSE",
            "ilmshade_qgis/icon.png"} <= set(names)
    assert not [name for name in names if "__pycache__" in name or name.endswith(".pyc")]
    assert f"\nversion={__version__}\n" in metadata and "\nhasProcessingProvider=yes\n" in metadata


def test_the_plugin_never_imports_ilmshade():
    for path in (PLUGINS / "ilmshade_qgis").glob("*.py"):
        text = path.read_text()
        assert "import ilmshade\n" not in text and "from ilmshade" not in text, path


# --- in QGIS ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def qgis(tmp_path_factory):
    """The environment qgis_process runs in: a throwaway profile with the plugin enabled."""
    require(QGIS_PROCESS.exists(), "QGIS is not installed (apt-get install qgis python3-qgis qgis-providers)")
    root = tmp_path_factory.mktemp("qgis")
    runtime = root / "runtime"
    runtime.mkdir(mode=0o700)
    venv_bin = str(Path(sys.prefix) / "bin")
    environ = {name: value for name, value in os.environ.items()
               if name not in ("PYTHONHOME", "PYTHONPATH", "VIRTUAL_ENV")}
    # QGIS's embedded Python must not find a virtualenv's python first on PATH.
    environ["PATH"] = os.pathsep.join(p for p in environ.get("PATH", os.defpath).split(os.pathsep)
                                      if p and p != venv_bin)
    environ |= {"QT_QPA_PLATFORM": "offscreen", "QGIS_CUSTOM_CONFIG_PATH": str(root / "profile"),
                "XDG_RUNTIME_DIR": str(runtime), "QGIS_PLUGINPATH": str(PLUGINS),
                runner.ENVIRONMENT_VARIABLE: str(ILMSHADE)}
    enabled = _qgis_process(environ, "plugins", "enable", "ilmshade_qgis")
    assert enabled.returncode == 0, enabled.stdout + enabled.stderr
    return environ


def _qgis_process(environ, *args, **env):
    return subprocess.run([str(QGIS_PROCESS), *map(str, args)], env=environ | env, capture_output=True,
                          text=True, timeout=600, stdin=subprocess.DEVNULL)


def _run(environ, algorithm, **parameters):
    return _qgis_process(environ, "run", f"ilmshade:{algorithm}", "--",
                         *(f"{name}={value}" for name, value in parameters.items()))


def _command(*args):
    result = subprocess.run([str(ILMSHADE), *map(str, args)], capture_output=True, text=True, timeout=600)
    return result


def _same_raster(a: Path, b: Path) -> None:
    with rasterio.open(a) as x, rasterio.open(b) as y:
        assert x.crs == y.crs and x.crs.to_epsg() == 3794
        assert x.transform == y.transform
        assert x.nodata == y.nodata or (np.isnan(x.nodata) and np.isnan(y.nodata))
        assert x.dtypes == y.dtypes and x.count == y.count
        assert np.array_equal(x.read(), y.read(), equal_nan=True)


def test_the_five_algorithms_are_listed_with_their_help(qgis):
    listed = _qgis_process(qgis, "list")
    assert listed.returncode == 0, listed.stderr
    for name in specs.COMMANDS:
        assert f"ilmshade:{name}\t" in listed.stdout
    helped = _qgis_process(qgis, "help", "ilmshade:shade")
    assert helped.returncode == 0, helped.stderr
    assert "Lambert" in helped.stdout and "LEVELS: Levels" in helped.stdout and "Default map." in helped.stdout
    assert "LOOK: Look" in helped.stdout


@pytest.fixture(scope="module")
def lidar(tmp_path_factory):
    """The shared 1 m lidar DEM's north-east 500 × 500 cells (107 of them nodata), CRS and transform kept.

    A quarter of the raster, so that the QGIS tests (two runs per check: QGIS's and the command's)
    take a modest time on a shared machine.
    """
    from rasterio.windows import Window

    path = tmp_path_factory.mktemp("lidar") / "lidar_ne.tif"
    if not LIDAR.exists():  # elsewhere: rough terrain with nodata holes on the same grid and CRS
        return _stand_in(path)
    window = Window(500, 0, 500, 500)
    with rasterio.open(LIDAR) as src:
        profile = src.profile | {"width": 500, "height": 500, "transform": src.window_transform(window)}
        with rasterio.open(path, "w", **profile) as dst:
            dst.write(src.read(window=window))
    return path


@pytest.mark.parametrize("algorithm", list(specs.COMMANDS))
def test_input_and_output_alone_write_what_the_command_writes(qgis, lidar, tmp_path, algorithm):
    by_qgis, by_command = tmp_path / "qgis.tif", tmp_path / "command.tif"
    result = _run(qgis, algorithm, INPUT=lidar, OUTPUT=by_qgis)
    assert result.returncode == 0, result.stdout + result.stderr
    assert _command(algorithm, lidar, by_command).returncode == 0
    _same_raster(by_qgis, by_command)
    if algorithm in ("shade", "hillshade"):
        assert by_qgis.read_bytes() == by_command.read_bytes()


def test_parameters_given_are_the_commands_options(qgis, lidar, tmp_path):
    by_qgis, by_command = tmp_path / "qgis.tif", tmp_path / "command.tif"
    result = _run(qgis, "shade", INPUT=lidar, OUTPUT=by_qgis, AZIMUTH=200, LEVELS="5,20", RULE="height",
                  CONTRAST="none", OUTPUT_TYPE="float32", CREATION_OPTIONS="COMPRESS=LZW")
    assert result.returncode == 0, result.stdout + result.stderr
    assert _command("shade", lidar, by_command, "-az", 200, "-L", "5,20", "--rule", "height",
                    "--contrast", "none", "--output-type", "float32", "--co", "COMPRESS=LZW").returncode == 0
    assert by_qgis.read_bytes() == by_command.read_bytes()


def test_the_example_model_runs_the_algorithms_with_its_inputs(qgis, lidar, tmp_path):
    shaded, svf, by_command = tmp_path / "shaded.tif", tmp_path / "svf.tif", tmp_path / "command.tif"
    result = _qgis_process(qgis, "run", PLUGINS / "models" / "relief_for_a_map.model3", "--", f"DEM={lidar}",
                           "REACH=30m", f"shade:SHADED={shaded}", f"svf:SVF={svf}")
    assert result.returncode == 0, result.stdout + result.stderr
    assert _command("shade", lidar, by_command, "-L", "30m").returncode == 0
    assert shaded.read_bytes() == by_command.read_bytes()
    assert _command("svf", lidar, by_command, "--overwrite").returncode == 0
    _same_raster(svf, by_command)


@pytest.fixture(scope="module")
def two_bands(tmp_path_factory):
    from rasterio.transform import from_origin

    path = tmp_path_factory.mktemp("two") / "two_bands.tif"
    z = np.random.default_rng(1).normal(size=(2, 40, 40)).astype(np.float32)
    with rasterio.open(path, "w", driver="GTiff", width=40, height=40, count=2, dtype="float32",
                       crs="EPSG:32633", transform=from_origin(500000, 4000000, 10, 10)) as dst:
        dst.write(z)
    return path


def _old_output(folder: Path) -> tuple[Path, dict]:
    """``folder/out.tif`` holding an old output, and the folder's files as they are."""
    folder.mkdir(exist_ok=True)
    out = folder / "out.tif"
    out.write_bytes(b"the old output, which must survive")
    return out, snapshot(folder)


def _stand_in(path: Path) -> Path:
    """A 500 × 500 stand-in for the lidar window: rough float32 heights, NaN holes, EPSG:3794, 1 m cells."""
    from rasterio.transform import from_origin

    rng = np.random.default_rng(22)
    y, x = np.mgrid[0:500, 0:500]
    z = (300 + 30 * np.sin(x / 40.0) * np.cos(y / 55.0) + rng.normal(0, 0.3, (500, 500))).astype(np.float32)
    z[rng.integers(0, 500, 107), rng.integers(0, 500, 107)] = np.nan
    with rasterio.open(path, "w", driver="GTiff", width=500, height=500, count=1, dtype="float32", nodata=np.nan,
                       crs="EPSG:3794", transform=from_origin(459000, 101000, 1, 1)) as dst:
        dst.write(z, 1)
    return path


def _assert_failed_with(result, message, folder, before):
    output = result.stdout + result.stderr
    assert result.returncode != 0, output
    assert message in output, output
    assert snapshot(folder) == before and not temp_files(folder)  # the old output as it was


@pytest.mark.parametrize("case", ["bad input", "bad option value"])
def test_a_bad_input_or_option_fails_with_the_commands_message_and_writes_nothing(qgis, lidar, two_bands,
                                                                                 tmp_path, case):
    source, parameters, option = {"bad input": (two_bands, {}, ()),
                                  "bad option value": (lidar, {"LEVELS": "abc"}, ("-L", "abc"))}[case]
    direct = _command("shade", source, tmp_path / "direct.tif", *option)
    errors = [line for line in direct.stderr.splitlines() if line.startswith("Error:")]
    assert direct.returncode != 0 and len(errors) == 1
    out, before = _old_output(tmp_path / "out")
    result = _run(qgis, "shade", INPUT=source, OUTPUT=out, **parameters)
    _assert_failed_with(result, errors[0][len("Error: "):], out.parent, before)


def test_a_missing_command_fails_naming_the_setting_and_writes_nothing(qgis, two_bands, tmp_path):
    out, before = _old_output(tmp_path / "out")
    result = _qgis_process(qgis, "run", "ilmshade:hillshade", "--", f"INPUT={two_bands}", f"OUTPUT={out}",
                           **{runner.ENVIRONMENT_VARIABLE: str(tmp_path / "nowhere" / "ilmshade")})
    _assert_failed_with(result, runner.SETTING_PLACE, out.parent, before)


_PYQGIS = """
import json, os, sys, threading, time
from pathlib import Path
sys.path.insert(0, "/usr/share/qgis/python/plugins")
from qgis.core import QgsApplication, QgsProcessingContext, QgsProcessingFeedback
app = QgsApplication([], False)
app.initQgis()
from processing.core.Processing import Processing
Processing.initialize()
from processing.core.ProcessingConfig import ProcessingConfig
import ilmshade_qgis
from ilmshade_qgis import runner
plugin = ilmshade_qgis.classFactory(None)
plugin.initProcessing()
registry = QgsApplication.processingRegistry()
report = {"listed": sorted(a.id() for a in registry.providerById("ilmshade").algorithms())}
dem, folder, real = sys.argv[1], Path(sys.argv[2]), sys.argv[3]

def run(name, feedback, **parameters):
    algorithm = registry.createAlgorithmById(name)
    results, ok = algorithm.run(parameters, QgsProcessingContext(), feedback)
    return results, ok

# The setting wins over ILMSHADE_EXECUTABLE (set to a missing path by the test).
ProcessingConfig.setSettingValue(runner.SETTING, real)
out = folder / "setting" / "out.tif"
out.parent.mkdir()


class Recording(QgsProcessingFeedback):
    def __init__(self):
        super().__init__()
        self.texts, self.values = [], []
        self.progressChanged.connect(self.values.append)

    def setProgressText(self, text):
        self.texts.append(text)
        super().setProgressText(text)


recording = Recording()
results, ok = run("ilmshade:shade", recording, INPUT=dem, OUTPUT=str(out))
report["setting"] = {"ok": ok, "written": out.exists(), "results": {k: str(v) for k, v in results.items()}}
report["progress"] = {"texts": sorted(set(recording.texts)), "last": recording.values[-1:]}

# Run as the dialog runs it (the output opened once it is written): loaded into the project.
import processing
from qgis.core import QgsProject
loaded = folder / "loaded" / "out.tif"
loaded.parent.mkdir()
processing.runAndLoadResults("ilmshade:hillshade", {"INPUT": dem, "OUTPUT": str(loaded)})
report["loaded"] = [layer.source() for layer in QgsProject.instance().mapLayers().values()]

# Cancelled once the command is writing its (temporary) output.
cancelled = folder / "cancelled"
cancelled.mkdir()
feedback = QgsProcessingFeedback()
progress = []
feedback.progressChanged.connect(progress.append)
seen = {}

def cancel_when_writing():
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not any(cancelled.iterdir()):
        time.sleep(0.02)
    seen["while_running"] = sorted(p.name for p in cancelled.iterdir())
    feedback.cancel()

threading.Thread(target=cancel_when_writing, daemon=True).start()
started = time.monotonic()
results, ok = run("ilmshade:shade", feedback, INPUT=dem, OUTPUT=str(cancelled / "out.tif"),
                  LEVELS="100", DIRECTIONS=16, CONTRAST="none", CHUNKS=256)
report["cancel"] = {"ok": ok, "results": {k: str(v) for k, v in results.items()}, "seen": seen,
                    "left": sorted(p.name for p in cancelled.iterdir()), "seconds": time.monotonic() - started,
                    "progress": progress[-3:]}
ProcessingConfig.setSettingValue(runner.SETTING, "")  # the profile is the other tests' too
print("REPORT " + json.dumps(report))
app.exitQgis()
"""


def test_from_pyqgis_the_setting_wins_and_a_cancelled_run_leaves_nothing_behind(qgis, lidar, tmp_path):
    require(SYSTEM_PYTHON.exists(), "the system Python (QGIS's) is not there")
    script = tmp_path / "drive.py"
    script.write_text(textwrap.dedent(_PYQGIS))
    environ = qgis | {"PYTHONPATH": str(PLUGINS), runner.ENVIRONMENT_VARIABLE: str(tmp_path / "nowhere")}
    result = subprocess.run([str(SYSTEM_PYTHON), str(script), str(lidar), str(tmp_path), str(ILMSHADE)],
                            env=environ, capture_output=True, text=True, timeout=600, stdin=subprocess.DEVNULL)
    lines = [line for line in result.stdout.splitlines() if line.startswith("REPORT ")]
    assert result.returncode == 0 and lines, result.stdout + result.stderr
    report = json.loads(lines[-1][len("REPORT "):])
    assert report["listed"] == sorted(f"ilmshade:{name}" for name in specs.COMMANDS)
    assert report["setting"]["ok"] and report["setting"]["written"], report
    # The command's progress (--progress json), phase by phase, drives QGIS's.
    assert {"reading", "ilm", "shading", "writing"} <= set(report["progress"]["texts"]), report
    assert report["progress"]["last"] == [100.0], report
    assert report["loaded"] == [str(tmp_path / "loaded" / "out.tif")], report
    cancel = report["cancel"]
    assert cancel["seen"]["while_running"], cancel  # the command had started writing when cancelled
    assert cancel["left"] == [], cancel
    assert not cancel["ok"] and "OUTPUT" not in cancel["results"], cancel  # so nothing is loaded
