"""The package's layers import downwards only, and its import graph has no circle (docs/architecture.md).

Two checks: every import statement of every module — at the top or inside a
function — names a module of its own layer or a lower one, and the graph of
those imports has no cycle; and each module below the command line, imported
alone in a fresh interpreter, loads no module of a higher layer.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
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
                                "ilmshade.color", "ilmshade.datasets"]),
    ("in-memory core", ["ilmshade.ilm", "ilmshade.lighting", "ilmshade.horizon"]),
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


def _loaded_alone(module: str) -> list[str]:
    code = f"import sys, {module}; print(' '.join(m for m in sys.modules if m.startswith('ilmshade')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.split()


def test_modules_imported_alone_load_nothing_above_them():
    below_cli = sorted(m for m in MODULES if m != "ilmshade" and layer_of(m) < layer_of("ilmshade.cli"))
    with ThreadPoolExecutor(4) as pool:
        loaded = dict(zip(below_cli, pool.map(_loaded_alone, below_cli)))
    for module, names in loaded.items():
        above = [n for n in names if n != "ilmshade" and n in MODULES and layer_of(n) > layer_of(module)]
        assert not above, f"importing {module} alone loads {', '.join(above)}"
