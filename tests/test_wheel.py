"""The wheel: built from the source tree, installed into a fresh venv, run on a real DEM.

Everything here is offline. The wheel is built with ``python -m build --no-isolation`` (the
test extra installs ``build`` and a setuptools at the ``[build-system]`` floor), from a copy of
the tree so the working tree gets no ``build/`` or ``*.egg-info``; ``build`` makes the sdist and
then the wheel from the unpacked sdist, so both are checked. The fresh venv is made without
``--system-site-packages`` (which would hide a missing dependency) and gets the wheel and its core
dependencies, no extras, with ``pip install --no-index --find-links WHEELHOUSE`` and no pip
configuration: the wheelhouse holds wheels re-packed from the distributions installed in this
interpreter (their ``RECORD`` files list what to pack), the dependency closure of the wheel's own
``Requires-Dist`` lines. A dependency missing from the metadata therefore fails the install or
the run. About a minute, most of it numba compiling the kernels in the fresh venv.
"""

from __future__ import annotations

import base64
import email.parser
import hashlib
import importlib.metadata
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import rasterio
from packaging.requirements import Requirement
from packaging.tags import sys_tags
from packaging.utils import canonicalize_name

import ilmshade
from ilmshade.datasets import jacksboro_dem
from ilmshade.io import write_raster

ROOT = Path(__file__).resolve().parents[1]
# One pytest-xdist worker runs them all: the wheel and its venv (module fixtures) are built once.
pytestmark = pytest.mark.xdist_group("wheel")
# The optional extras: none of them may be needed to import the package or to shade.
EXTRA_MODULES = ["dask", "distributed", "xarray", "rioxarray", "moderngl_window", "imageio_ffmpeg"]
# moderngl is a core dependency (render, orbit) but only the 3-D commands may import it: the test
# removes it (and glcontext) from the fresh venv before running anything.
THREE_D_DISTS = ["moderngl", "glcontext"]


def _clean_env(**extra: str) -> dict[str, str]:
    """This environment without pip configuration, PYTHONPATH or byte-code suppression."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("PIP_") and k not in {"PYTHONPATH", "PYTHONDONTWRITEBYTECODE", "PYTHONHOME"}}
    env["PIP_CONFIG_FILE"] = os.devnull  # no index, find-links or constraints from pip.conf
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    env.update(extra)
    return env


def _run(cmd: list[str | Path], *, cwd: Path, timeout: float = 600, **env: str) -> subprocess.CompletedProcess[str]:
    result = subprocess.run([str(c) for c in cmd], cwd=cwd, env=_clean_env(**env), capture_output=True,
                            text=True, timeout=timeout)
    assert result.returncode == 0, f"{cmd} failed ({result.returncode}):\n{result.stdout}\n{result.stderr}"
    return result


def _build(tmp: Path) -> tuple[Path, str]:
    """Build sdist and wheel from a copy of the tree; the wheel's path and the build's output."""
    tree = tmp / "tree"
    tree.mkdir()
    for name in ["pyproject.toml", "README.md", "MANIFEST.in", *[p.name for p in ROOT.glob("LICEN[CS]E*")]]:
        if (ROOT / name).exists():
            shutil.copy2(ROOT / name, tree / name)
    shutil.copytree(ROOT / "src", tree / "src",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "*.nbi", "*.nbc"))
    dist = tmp / "dist"
    result = _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", dist, tree], cwd=tmp)
    wheels = list(dist.glob("ilmshade-*.whl"))
    assert len(wheels) == 1 and len(list(dist.glob("ilmshade-*.tar.gz"))) == 1, sorted(dist.iterdir())
    return wheels[0], result.stdout + result.stderr


def _requirements_closure(requires: list[str]) -> dict[str, importlib.metadata.Distribution]:
    """The installed distributions that ``requires`` (no extras) needs, transitively."""
    found: dict[str, importlib.metadata.Distribution] = {}
    extras_seen: dict[str, set[str]] = {}
    stack: list[tuple[str, frozenset[str]]] = [(r, frozenset({""})) for r in requires]
    while stack:
        line, parent_extras = stack.pop()
        req = Requirement(line)
        if req.marker is not None and not any(req.marker.evaluate({"extra": e}) for e in parent_extras):
            continue
        name = canonicalize_name(req.name)
        wanted = set(req.extras) | {""}
        if name in found and wanted <= extras_seen[name]:
            continue
        try:
            dist = importlib.metadata.distribution(req.name)
        except importlib.metadata.PackageNotFoundError:
            pytest.fail(f"{req.name}, a dependency of the wheel, is not installed here to re-pack")
        assert req.specifier.contains(dist.version, prereleases=True), f"{req} but {dist.version} installed"
        found[name] = dist
        extras_seen[name] = extras_seen.get(name, set()) | wanted
        stack.extend((r, frozenset(extras_seen[name])) for r in dist.requires or [])
    return found


def _repack(dist: importlib.metadata.Distribution, wheelhouse: Path) -> Path:
    """A wheel of an installed distribution, from the files its RECORD lists."""
    files = dist.files
    assert files, f"{dist.metadata['Name']} has no RECORD: cannot re-pack it"
    dist_info = next(f.parts[0] for f in files if f.parts[0].endswith(".dist-info"))
    wheel_text = dist.read_text("WHEEL") or ""
    tags = [line.split(":", 1)[1].strip() for line in wheel_text.splitlines() if line.startswith("Tag:")]
    supported = {str(t) for t in sys_tags()}
    # One tag this interpreter takes (a py2.py3 wheel lists py2-none-any first).
    tag = next((t for t in tags if t in supported), "py3-none-any")
    name = re.sub(r"[-_.]+", "_", dist.metadata["Name"]).lower()
    path = wheelhouse / f"{name}-{dist.version}-{tag}.whl"
    record = []
    skip = {f"{dist_info}/{n}" for n in ("RECORD", "INSTALLER", "REQUESTED", "direct_url.json")}
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as zf:
        for f in files:
            arcname = f.as_posix()
            # Scripts outside site-packages are regenerated by pip from entry_points.txt.
            if arcname.startswith("..") or arcname in skip or "__pycache__" in f.parts:
                continue
            source = Path(str(dist.locate_file(f)))
            if not source.is_file():
                continue
            data = source.read_bytes()
            digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
            zf.writestr(arcname, data)
            record.append(f"{arcname},sha256={digest},{len(data)}")
        record.append(f"{dist_info}/RECORD,,")
        zf.writestr(f"{dist_info}/RECORD", "\n".join(record) + "\n")
    return path


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    wheel, log = _build(tmp)
    return tmp, wheel, log


@pytest.fixture(scope="module")
def venv(built):
    """A fresh venv with the wheel and its core dependencies, offline, without the 3-D modules."""
    tmp, wheel, _ = built
    with zipfile.ZipFile(wheel) as zf:
        metadata = email.parser.Parser().parsestr(zf.read(f"ilmshade-{ilmshade.__version__}.dist-info/METADATA")
                                                  .decode())
    wheelhouse = tmp / "wheelhouse"
    wheelhouse.mkdir()
    for dist in _requirements_closure(metadata.get_all("Requires-Dist") or []).values():
        _repack(dist, wheelhouse)
    env = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", env], cwd=tmp)
    python = env / "bin" / "python"
    pip = [sys.executable, "-m", "pip", "--python", python]
    _run([*pip, "install", "--no-index", "--no-cache-dir", "--find-links", wheelhouse, wheel], cwd=tmp)
    _run([*pip, "uninstall", "--yes", *THREE_D_DISTS], cwd=tmp)
    return env


def test_wheel_contents_and_clean_build(built):
    """Shaders, the page's scripts and py.typed in the wheel, nothing from tests, no setuptools warning."""
    _, wheel, log = built
    names = zipfile.ZipFile(wheel).namelist()
    shaders = sorted(p.name for p in (ROOT / "src/ilmshade/render3d/shaders").glob("*.glsl"))
    assert shaders
    assert sorted(n.rsplit("/", 1)[1] for n in names if n.startswith("ilmshade/render3d/shaders/")) == shaders
    assert "ilmshade/py.typed" in names
    licence = f"ilmshade-{ilmshade.__version__}.dist-info/licenses/LICENSE"
    assert licence in names and zipfile.ZipFile(wheel).read(licence) == (ROOT / "LICENSE").read_bytes()
    # The exported web page's viewer script and the vendored three.js with its LICENSE.
    page_files = sorted(p.relative_to(ROOT / "src").as_posix()
                        for folder in ("assets", "vendor") for p in (ROOT / "src/ilmshade/export" / folder).rglob("*")
                        if p.is_file())
    assert "ilmshade/export/vendor/three/LICENSE" in page_files and "ilmshade/export/assets/viewer.js" in page_files
    assert set(page_files) <= set(names), sorted(set(page_files) - set(names))
    modules = sorted(p.relative_to(ROOT / "src").as_posix() for p in (ROOT / "src/ilmshade").rglob("*.py"))
    assert sorted(n for n in names if n.endswith(".py")) == modules
    assert {n.split("/", 1)[0] for n in names} == {"ilmshade", f"ilmshade-{ilmshade.__version__}.dist-info"}
    assert not [n for n in names if "test" in n.split("/")[-1] or "conftest" in n]
    assert "Successfully built" in log, log  # the backend's own output was captured
    warnings = [line for line in log.splitlines() if re.search(r"warning|deprecat", line, re.IGNORECASE)]
    assert not warnings, "\n".join(warnings)


def test_installed_wheel_shades_a_dem(venv, tmp_path):
    """The installed command shades the Jacksboro DEM into a Byte GeoTIFF with its CRS."""
    hm = jacksboro_dem()
    dem = write_raster(tmp_path / "jacksboro.tif", hm, kind="height")
    out = tmp_path / "shaded.tif"
    _run([venv / "bin" / "ilmshade", "shade", dem, out], cwd=tmp_path)
    assert out.is_file()
    with rasterio.open(dem) as src, rasterio.open(out) as dst:
        assert dst.driver == "GTiff" and dst.count == 1 and dst.dtypes == ("uint8",)
        assert dst.crs == src.crs and dst.crs.to_epsg() == 4326
        assert dst.shape == src.shape and dst.transform == src.transform
        assert dst.read(1).max() > 0


def test_installed_version_and_imports_without_extras(venv, tmp_path):
    """The installed copy, not the source tree, answers, at this version, without any extra."""
    version = _run([venv / "bin" / "ilmshade", "--version"], cwd=tmp_path).stdout
    assert version.strip() == f"ilmshade, version {ilmshade.__version__}"
    script = (
        "import importlib, importlib.util, sys\n"
        "import ilmshade, ilmshade.api, ilmshade.cli, ilmshade.io, ilmshade.tiled\n"
        "print(ilmshade.__version__, ilmshade.__file__)\n"
        f"print([m for m in {EXTRA_MODULES + ['moderngl']!r} if importlib.util.find_spec(m)])\n"
    )
    lines = _run([venv / "bin" / "python", "-c", script], cwd=tmp_path).stdout.splitlines()
    installed_version, location = lines[0].split(" ", 1)
    assert installed_version == ilmshade.__version__
    assert Path(location).is_relative_to(venv) and not Path(location).is_relative_to(ROOT / "src")
    assert lines[1] == "[]"


def test_installed_wheel_exports_a_glb_and_a_page(venv, tmp_path):
    """The installed command, without moderngl, exports a GLB and a page holding the vendored three.js."""
    import numpy as np

    from ilmshade.datasets import crater

    dem = tmp_path / "crater.npy"
    np.save(dem, crater(32, radius=6).z)
    for name in ("crater.glb", "crater.html"):
        _run([venv / "bin" / "ilmshade", "export", dem, tmp_path / name, "-q"], cwd=tmp_path)
    assert (tmp_path / "crater.glb").read_bytes()[:4] == b"glTF"
    page = (tmp_path / "crater.html").read_text()
    assert '<script type="importmap">' in page and "Copyright © 2010-2024 three.js authors" in page
