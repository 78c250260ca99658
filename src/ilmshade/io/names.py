"""File names GDAL can take: an input whose name is not UTF-8 is read through a UTF-8 alias.

Python keeps a file name that is not UTF-8 (bytes of another encoding, ``dém.tif``
written in Latin-1) as a string with surrogates; GDAL, through rasterio, takes
names as UTF-8 and refused it ("surrogates not allowed"). :func:`utf8_alias`
makes a private folder of symbolic links with ASCII names to the file and to
the files beside it that share its stem (its ``.aux.xml``, ENVI's ``.hdr``, a
world file), so GDAL reads the file and its side files as they are.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Callable

__all__ = ["is_utf8", "utf8_alias", "ALIAS_STEM"]

#: The stem of an alias: ``input.tif`` for ``dém.tif``, ``input.hdr`` for ``dém.hdr``.
ALIAS_STEM = "input"


def is_utf8(name: str) -> bool:
    """Whether ``name`` is a name GDAL can take as it is (no surrogates Python kept for raw bytes)."""
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def utf8_alias(name: str) -> tuple[str, Callable[[], None]]:
    """``(alias, remove)``: an ASCII-named link to ``name`` GDAL can open, and how to remove it.

    The links live in a new folder of the system's temporary folder (mode
    0700): ``name`` becomes ``input.SUFFIX``, and each file beside it whose
    name is its stem followed by a dot (``dém.tif.aux.xml``, ``dém.hdr``)
    becomes ``input`` followed by the same rest. ``name`` that does not
    exist gets no alias (``(name, no-op)``: the reader says it is missing).
    """
    target = os.path.abspath(name)
    if not os.path.lexists(target):
        return name, lambda: None
    folder, base = os.path.split(target)
    stem, suffix = os.path.splitext(base)
    made = tempfile.mkdtemp(prefix="ilmshade-name-")
    alias = os.path.join(made, ALIAS_STEM + (suffix if is_utf8(suffix) else ""))
    os.symlink(target, alias)
    with contextlib.suppress(OSError):
        for entry in os.listdir(folder):
            if entry == base or not entry.startswith(stem + "."):
                continue
            rest = entry[len(stem):]
            link = os.path.join(made, ALIAS_STEM + rest)
            if is_utf8(rest) and not os.path.lexists(link):
                os.symlink(os.path.join(folder, entry), link)

    def remove() -> None:
        shutil.rmtree(made, ignore_errors=True)

    return alias, remove
