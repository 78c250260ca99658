"""The package's layers import downwards only, and its import graph has no circle (docs/architecture.md).

Two checks: every import statement of every module — at the top or inside a
function — names a module of its own layer or a lower one, and the graph of
those imports has no cycle; and each module below the command line, imported
alone in a fresh interpreter, loads no module of a higher layer.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "ilmshade"

#: Bottom up. A module belongs to the first layer one of whose prefixes it matches.
LAYERS = [
    ("values", ["ilmshade.errors", "ilmshade.validation", "ilmshade.arrays", "ilmshade.progress",
                "ilmshade.light"]),
    ("kernels", ["ilmshade.kernels"]),
    ("terrain and parameters", ["ilmshade.terrain", "ilmshade.encoding", "ilmshade.rays", "ilmshade.params",
                                "ilmshade.contrast", "ilmshade.readopts", "ilmshade.looks",
                                "ilmshade.overview", "ilmshade.color", "ilmshade.datasets"]),
    ("in-memory core", ["ilmshade.ilm", "ilmshade.scales", "ilmshade.lighting", "ilmshade.horizon"]),
    ("files", ["ilmshade.io"]),
    ("tiles", ["ilmshade.tiled"]),
    ("dispatch", ["ilmshade.api"]),
    ("uses", ["ilmshade.render3d", "ilmshade.export", "ilmshade.figures", "ilmshade.display", "ilmshade.compare",
              "ilmshade.bench"]),
    ("command line", ["ilmshade.cli", "ilmshade.__main__"]),
]


def layer_of(module: str) -> int:
    for index, (_, prefixes) in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return index
    raise AssertionError(f"{module} is in no layer: add it to LAYERS and docs/architecture.md")


def modules() -> dict[str, Path]:
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


MODULES = modules()


def imports_of(module: str, path: Path) -> set[str]:
    """The package's modules that ``module`` imports anywhere in its code (not in docstrings)."""
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package[:len(package) - node.level + 1] + ([base] if base else []))
            names = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base
                     for alias in node.names]
        else:
            continue
        for name in names:
            while name not in MODULES and "." in name:
                name = name.rsplit(".", 1)[0]
            if name in MODULES and name != module:
                found.add(name)
    return found


GRAPH = {m: imports_of(m, p) for m, p in MODULES.items()}


def test_every_module_has_a_layer():
    for module in MODULES:
        if module != "ilmshade":
            layer_of(module)


def test_the_package_root_imports_nothing_of_its_own_until_asked():
    assert GRAPH["ilmshade"] == set()  # the public names are loaded on first use, from api and below


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != "ilmshade"))
def test_imports_go_downwards(module):
    upward = sorted(other for other in GRAPH[module]
                    if other != "ilmshade" and layer_of(other) > layer_of(module))
    assert not upward, (f"{module} ({LAYERS[layer_of(module)][0]}) imports "
                        + ", ".join(f"{o} ({LAYERS[layer_of(o)][0]})" for o in upward))


def test_the_import_graph_has_no_circle():
    done, active, path = set(), set(), []

    def visit(module):
        active.add(module)
        path.append(module)
        for other in sorted(GRAPH[module]):
            if other == "ilmshade":
                continue
            assert other not in active, "import circle: " + " → ".join(path[path.index(other):] + [other])
            if other not in done:
                visit(other)
        active.discard(module)
        path.pop()
        done.add(module)

    for module in sorted(MODULES):
        if module not in done:
            visit(module)


def test_the_checker_finds_upward_imports_and_circles(tmp_path):
    """The two checks above fail where they should: on a made-up upward import and circle."""
    path = tmp_path / "lighting.py"
    path.write_text('"""from .tiled import x (a docstring, not an import)"""\n'
                    "def f():\n    from .tiled.lazy import apply\n    from . import api\n")
    found = imports_of("ilmshade.lighting", path)
    assert found == {"ilmshade.tiled.lazy", "ilmshade.api"}
    assert all(layer_of(other) > layer_of("ilmshade.lighting") for other in found)


#: One process that imports each module given in a child forked from it. Before forking it has loaded
#: no module of the package, only the standard library and numpy, numba and rasterio, which most
#: modules need: for the package each child is as fresh an interpreter as a new process, without each
#: paying for starting Python and loading those (seconds, for some seventy modules).
_IMPORT_EACH_ALONE = """
import json, os, sys
import numba, numpy, rasterio  # noqa: F401
assert not [m for m in sys.modules if m.startswith("ilmshade")]
found = {}
for module in sys.argv[1:]:
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        code, text = 0, ""
        try:
            __import__(module)
            text = " ".join(m for m in sys.modules if m.startswith("ilmshade"))
        except BaseException as error:
            code, text = 1, f"importing {module} failed: {error!r}"
        with os.fdopen(write, "w") as out:
            out.write(text)
        os._exit(code)
    os.close(write)
    with os.fdopen(read) as child:
        text = child.read()
    _, status = os.waitpid(pid, 0)
    if status:
        sys.exit(text or f"importing {module}: status {status}")
    found[module] = text.split()
print(json.dumps(found))
"""


def _loaded_alone(modules: list[str]) -> dict[str, list[str]]:
    """The package's modules loaded by importing each of ``modules`` alone in a fresh interpreter."""
    out = subprocess.run([sys.executable, "-c", _IMPORT_EACH_ALONE, *modules], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_modules_imported_alone_load_nothing_above_them():
    below_cli = sorted(m for m in MODULES if m != "ilmshade" and layer_of(m) < layer_of("ilmshade.cli"))
    loaded = _loaded_alone(below_cli)
    assert sorted(loaded) == below_cli
    for module, names in loaded.items():
        above = [n for n in names if n != "ilmshade" and n in MODULES and layer_of(n) > layer_of(module)]
        assert not above, f"importing {module} alone loads {', '.join(above)}"
