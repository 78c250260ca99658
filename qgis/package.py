"""Build ``dist/ilmshade_qgis-VERSION.zip``, the plugin as QGIS's "Install from ZIP" and plugins.qgis.org take it.

One folder, ``ilmshade_qgis/``, at the top of the archive, holding the
plugin's files and the licence; no caches. VERSION is metadata.txt's, which
must be ilmshade's own (``src/ilmshade/__init__.py``): the plugin passes the
options of that version's commands.

    python qgis/package.py [DIST]
"""

import re
import sys
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
PLUGIN = HERE / "ilmshade_qgis"
REPO = HERE.parent


def version_of(text: str, pattern: str, where: str) -> str:
    match = re.search(pattern, text, re.MULTILINE)
    if match is None:
        sys.exit(f"Error: no version in {where}")
    return match.group(1)


def main(dist: Path) -> Path:
    version = version_of((PLUGIN / "metadata.txt").read_text(encoding="utf-8"), r"^version=(\S+)$", "metadata.txt")
    package = version_of((REPO / "src" / "ilmshade" / "__init__.py").read_text(encoding="utf-8"),
                         r'^__version__ = "([^"]+)"$', "src/ilmshade/__init__.py")
    if version != package:
        sys.exit(f"Error: qgis/ilmshade_qgis/metadata.txt has version {version}, ilmshade is {package}: "
                 "make them one")
    dist.mkdir(parents=True, exist_ok=True)
    archive = dist / f"ilmshade_qgis-{version}.zip"
    files = sorted(p for p in PLUGIN.rglob("*")
                   if p.is_file() and "__pycache__" not in p.parts and p.suffix not in (".pyc", ".pyo"))
    tmp = archive.with_name(archive.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in files:
            zf.write(path, f"ilmshade_qgis/{path.relative_to(PLUGIN).as_posix()}")
        zf.write(REPO / "LICENSE", "ilmshade_qgis/LICENSE")
    tmp.replace(archive)
    return archive


if __name__ == "__main__":
    print(main(Path(sys.argv[1]) if len(sys.argv) > 1 else REPO / "dist"))
