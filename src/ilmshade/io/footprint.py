"""Which files a run reads and which it writes, so that no output lands on an input or on another output.

An output is more than its name: GDAL's side files (``OUT.aux.xml``, ``.msk``,
``.ovr``) are replaced or removed with it, a world file of another image beside
it is removed, a driver writes files of its own (ENVI's and EHdr's ``.hdr``, a
``.gltf``'s ``.bin``). An input is more than its name too: an ENVI raster is its
``.bin`` and its ``.hdr``, a VRT reads the files it names. :func:`files_read` is
GDAL's own list of IN's files; :func:`files_written` is every file publishing
OUT may create, replace or remove; :func:`check_apart` refuses, before any
work, a run where the two meet (``export terrain.bin terrain.gltf`` with an
ENVI ``terrain.bin`` would have written the glTF buffer over it) or where two
outputs of one run do (``openness dem.tif o.tif.aux.xml --svf o.tif``).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import warnings
from collections.abc import Iterable
from pathlib import Path

from ..errors import OutputError
from .atomic import SIDECAR_SUFFIXES, _world_file_names

__all__ = ["files_read", "files_written", "check_apart"]

#: Files written beside OUT by ilmshade's own writers of a format (not GDAL's), by OUT's suffix.
OWN_COMPANIONS = {".gltf": (".bin",)}


def files_read(path) -> list[str]:
    """The files IN is made of, as GDAL lists them (the raster, its header, a VRT's sources, …).

    A file GDAL cannot open (``.npy``) is the one file. Names are as GDAL
    gives them; :func:`check_apart` compares them by the file they are.
    """
    name = os.fspath(path)
    files = [name]
    if _remote(name):  # nothing a run writes here can be it; and no second trip over the network
        return files
    pending = [name]
    while pending and len(files) < MAX_FILES_READ:
        listed = _gdal_file_list(pending.pop())
        # A VRT's list names its sources, but not theirs: a VRT of VRTs is followed down.
        pending += [f for f in listed if f not in files and f.lower().endswith(".vrt")]
        files += [f for f in listed if f not in files]
    return files


#: VRTs of VRTs are followed down to this many files at most.
MAX_FILES_READ = 1000

#: GDAL's virtual file systems over the network (a URL is one too).
REMOTE_PREFIXES = ("/vsicurl", "/vsis3", "/vsigs", "/vsiaz", "/vsiadls", "/vsioss", "/vsiswift",
                   "/vsiwebhdfs", "/vsihdfs")


def _remote(name: str) -> bool:
    return "://" in name or name.startswith(REMOTE_PREFIXES)


def _gdal_file_list(name: str) -> list[str]:
    """GDAL's file list of the raster ``name`` (its header, side files, a VRT's sources); [] if none."""
    try:
        import rasterio
        from rasterio.errors import NotGeoreferencedWarning, RasterioError
    except ImportError:  # pragma: no cover - rasterio is a dependency
        return []
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with rasterio.open(name) as src:
                return [os.fspath(f) for f in (src.files or [])]
    except (RasterioError, OSError, ValueError, TypeError):
        return []


def _driver_companions(driver: str, suffix: str, options=None) -> list[str]:
    """What GDAL's ``driver`` writes beside a file of ``suffix``, as suffixes of its stem (``.hdr``).

    A 1 × 1 raster written with the creation ``options`` (``TFW=YES`` adds a
    world file) in a temporary folder of the system: every file that appears
    besides ``probe{suffix}`` is named after its stem.
    """
    import numpy as np
    from affine import Affine

    from .formats import copy_from_memory, delete_memory_copy, memory_copy

    try:  # georeferenced, as outputs are: world files are written only then
        mem = memory_copy([np.zeros((1, 1), dtype=np.uint8)], dtype="uint8", nodata=None,
                          transform=Affine(1.0, 0.0, 0.0, 0.0, -1.0, 1.0), crs=None, colorinterp=None)
    except Exception:  # noqa: BLE001 - the write itself will report a driver that cannot work
        return []
    found: list[str] = []
    try:
        with tempfile.TemporaryDirectory(prefix="ilmshade-footprint-") as folder:
            probe = f"probe{suffix}"
            with contextlib.suppress(Exception):
                copy_from_memory(mem, Path(folder) / probe, driver, options, probe)
            for name in os.listdir(folder):
                if name != probe and name.startswith("probe"):
                    found.append(name[len("probe"):])
    finally:
        delete_memory_copy(mem)
    return found


def files_written(path, driver: str | None = None, *, creation_options=None, raster: bool = True) -> list[Path]:
    """Every file publishing OUT at ``path`` may create, replace or remove.

    OUT, its GDAL side files, the world files of its suffix
    (:mod:`ilmshade.io.atomic` removes an older output's), the files of
    ilmshade's own writers (:data:`OWN_COMPANIONS`) and, for a ``raster``
    written by a GDAL driver (``-of`` ``driver``, or the one OUT's extension
    names), the files that driver writes beside it with the creation options
    (also for a GeoTIFF given creation options: ``--co TFW=YES`` writes a
    world file).
    """
    out = Path(os.fspath(path))
    suffix = out.suffix.lower()
    names = [out, *(Path(str(out) + side) for side in SIDECAR_SUFFIXES)]
    names += [out.with_name(world) for world in sorted(_world_file_names(out))]  # any case, as GDAL reads them
    names += [out.with_name(out.stem + extra) for extra in OWN_COMPANIONS.get(suffix, ())]
    if raster:
        from .write import gdal_driver, output_format

        fmt = output_format(out, driver)
        gdal = "GTiff" if fmt == "GeoTIFF" and creation_options else gdal_driver(fmt, creation_options)
        if gdal is not None:
            names += [out.with_name(out.stem + extra)
                      for extra in _driver_companions(gdal, out.suffix, creation_options)]
    return list(dict.fromkeys(names))


def _identity(name: str):
    """``(device, inode)`` of an existing file (symbolic links followed), else None."""
    try:
        st = os.stat(name)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


def _where(path: Path) -> str:
    """A name for a file that may not exist yet: its folder resolved, so ``a/../b`` equals ``b``."""
    return os.path.join(os.path.realpath(os.fspath(path.parent) or "."), path.name)


def check_apart(inputs: Iterable, outputs: dict) -> None:
    """Refuse a run whose outputs would write over an input's file or over each other's.

    Parameters
    ----------
    inputs : iterable of str
        The files the run reads (:func:`files_read` of each input).
    outputs : dict
        Each output path → the files publishing it writes (:func:`files_written`).

    Raises
    ------
    OutputError
        Naming the file, the output that would write it and what it is.
    """
    read: dict[tuple[int, int], str] = {}
    for name in inputs:
        identity = _identity(name)
        if identity is not None:
            read.setdefault(identity, name)
    claimed: dict[str, Path] = {}
    for out, written in outputs.items():
        for path in written:
            identity = _identity(os.fspath(path))
            if identity in read:
                if path == out:
                    raise OutputError(f"{out} is one of the files the input is read from ({read[identity]}); "
                                      "write the result to another file")
                raise OutputError(f"{out} would also write {path}, one of the files the input is read from; "
                                  "write the result under another name")
            where = _where(Path(path))
            other = claimed.get(where)
            if other is not None and other != out:
                raise OutputError(f"{other} and {out} would both write {path}; give the outputs names apart")
            claimed[where] = out
