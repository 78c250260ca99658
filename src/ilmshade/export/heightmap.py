"""Terrain maps for a game engine: a 16-bit PNG heightmap, the shading and the ILM as textures, a JSON of scale.

``ilmshade export dem.tif terrain.png`` writes, beside each other:

- ``terrain.png``: the heights as 16-bit gray, row 0 the north edge, gray
  0 the lowest height and 65,535 the highest (``(h − min) / (max − min)``,
  rounded); nodata filled with the lowest height (gray 0). Its text chunk holds
  the height range, so ``ilmshade`` reads the heights back;
- ``terrain.raw``: the same numbers, 16-bit little-endian without a header
  (Unity's *Import Raw*, World Machine's ``.r16``);
- ``terrain.shading.png``: the shading baked, shade's bytes (Lambert × ILM ×
  colour, 8-bit sRGB, 0 at nodata), one texel a grid point;
- ``terrain.ilm.png``: the ILM as 16-bit gray (65,535 = 1: nothing higher
  within reach), for an engine's own lighting: ``max(0, N·L) × (1 − s·(1 − ILM))``;
- ``terrain.json``: the grid's size, its extent and scale in ground units, the
  height range, the georeference and the importers' settings (Unity, Unreal,
  Godot) worked out from them (``docs/export.md``).

All or none: the files are written to temporary names and renamed together.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["MAP_SUFFIXES", "map_paths", "check_map_paths", "height_levels", "terrain_maps_document",
           "write_terrain_maps"]

#: The files written beside OUT.png, by what they hold (OUT's stem + suffix).
MAP_SUFFIXES = {"heights": ".png", "raw": ".raw", "shading": ".shading.png", "ilm": ".ilm.png",
                "settings": ".json"}

#: Gray levels of a 16-bit map.
LEVELS = 65535

#: Unreal's landscape: at Z scale 100 the 16-bit range spans 512 m (−256..256 m about gray 32,768).
UNREAL_RANGE_AT_100 = 512.0


def map_paths(path) -> dict[str, Path]:
    """The files of the maps of OUT.png: ``{"heights": OUT.png, "raw": OUT.raw, ...}``."""
    out = Path(os.fspath(path))
    stem = out.name[:-len(out.suffix)] if out.suffix else out.name
    return {what: out.with_name(stem + suffix) for what, suffix in MAP_SUFFIXES.items()}


def check_map_paths(path, overwrite: bool = False) -> dict[str, Path]:
    """OUT.png's companions checked before any work: none may exist without ``overwrite``.

    Raises
    ------
    OutputError
    """
    from ..errors import OutputError, argument

    paths = map_paths(path)
    for what, side in paths.items():
        if what != "heights" and not overwrite and os.path.lexists(side):
            raise OutputError(f"{side} exists (the {what} of {paths['heights'].name}); "
                              f"pass {argument('overwrite=True', '--overwrite')} to replace it")
    return paths


def height_levels(z: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Heights as 16-bit gray levels: ``(levels, min, max)``; nodata → 0 (the lowest).

    Examples
    --------
    >>> levels, low, high = height_levels(np.array([[10.0, 20.0], [np.nan, 15.0]]))
    >>> levels.tolist(), low, high
    ([[0, 65535], [0, 32768]], 10.0, 20.0)
    """
    z = np.asarray(z, dtype=np.float64)
    finite = np.isfinite(z)
    if not finite.any():
        raise ValueError("the terrain has no height to map: every point is nodata")
    low, high = float(z[finite].min()), float(z[finite].max())
    span = high - low
    scaled = np.zeros(z.shape) if span <= 0 else (np.where(finite, z, low) - low) / span
    return np.rint(scaled * LEVELS).astype(np.uint16), low, high


def terrain_maps_document(hm, low: float, high: float, paths: dict[str, Path], *, z_factor: float = 1.0,
                          describe: dict | None = None) -> dict:
    """The JSON beside the maps: size, extent, scale, heights, georeference and importer settings."""
    from ..terrain import Heightmap, as_grid

    _, dy, dx = as_grid(hm, None, 1.0)
    rows, cols = np.shape(hm.z if isinstance(hm, Heightmap) else hm)
    middle = rows // 2
    cell_x, cell_y = float(dx[middle]), float(dy[middle])
    width, length = (cols - 1) * cell_x, (rows - 1) * cell_y
    span = high - low
    doc: dict[str, Any] = {
        "format": "ilmshade terrain maps 1",
        "files": {what: p.name for what, p in paths.items() if what != "settings"},
        "size": {"columns": int(cols), "rows": int(rows)},
        "rows_from": "north (row 0 is the north edge, column 0 the west edge)",
        "extent": {"x": width, "y": span, "z": length,
                   "is": "ground units from the first to the last grid point: x east-west, y the relief, "
                         "z north-south"},
        "scale": {"x": cell_x, "y": span / LEVELS, "z": cell_y,
                  "is": "ground units per grid step east (x) and south (z), and per gray level (y)"},
        "height": {"min": low, "max": high, "range": span,
                   "gray": "height = min + gray / 65535 × range; nodata is gray 0"},
        "z_factor": float(z_factor),
    }
    geo: dict[str, Any] = {"crs": None, "epsg": None, "transform": None, "bounds": None}
    if isinstance(hm, Heightmap):
        if hm.crs is not None:
            geo["crs"] = hm.crs.to_wkt()
            epsg = hm.crs.to_epsg()
            geo["epsg"] = int(epsg) if epsg is not None else None
        if hm.transform is not None:
            t = hm.transform
            geo["transform"] = [t.c, t.a, t.b, t.f, t.d, t.e]
            xs = [t.c, t.c + t.a * cols]
            ys = [t.f, t.f + t.e * rows]
            geo["bounds"] = [min(xs), min(ys), max(xs), max(ys)]
        geo["cell_size_from"] = hm.cellsize_source
        if not bool(np.all(dx == dx[0])):
            geo["note"] = "geographic: the cell width shrinks with latitude; scale.x is the middle row's"
    doc["georeference"] = geo
    shown = span * z_factor
    doc["importers"] = {
        "unity": {"file": paths["raw"].name, "depth": "Bit 16", "byte_order": "Windows (little endian)",
                  "resolution": [int(cols), int(rows)], "flip_vertically": True,
                  "terrain_size": [width, shown, length], "position_y": low * z_factor,
                  "note": "Unity's heightmap resolution is square, 2^n + 1 points (33 .. 4097): resample first"},
        "unreal": {"file": paths["heights"].name,
                   "scale": [cell_x * 100.0, cell_y * 100.0, shown * 100.0 / UNREAL_RANGE_AT_100],
                   "location_z": (low + span / 2.0) * z_factor * 100.0,
                   "note": "centimetres; the heightmap's middle gray at location_z"},
        "godot": {"file": paths["heights"].name, "min_height": low * z_factor, "max_height": high * z_factor,
                  "cell_size": cell_x,
                  "note": "Terrain3D or HTerrain: a 16-bit PNG from min_height to max_height, one vertex a texel"},
    }
    doc.update(describe or {})
    return doc


def write_terrain_maps(hm, ilm: np.ndarray, rgb: np.ndarray, path, *, z_factor: float = 1.0,
                       overwrite: bool = False, describe: dict | None = None) -> dict:
    """Write the maps of OUT.png (heights, raw heights, shading, ILM, JSON), all or none.

    Parameters
    ----------
    hm : Heightmap or ndarray
        The true heights (before ``z_factor``).
    ilm : ndarray
        Its ILM, 0..1 (NaN at nodata).
    rgb : ndarray, shape (rows, cols, 3)
        The shading baked (:func:`ilmshade.shade_color`), 0..1.
    path : str or os.PathLike
        OUT, ending in ``.png``.
    z_factor : float
        The exaggeration the importers' settings apply.

    Returns
    -------
    dict
        The JSON written.
    """
    from ..encoding import intensity_to_byte
    from ..io import png
    from ..io.atomic import atomic_output, output_group
    from ..terrain import Heightmap

    paths = check_map_paths(path, overwrite)
    z = hm.z if isinstance(hm, Heightmap) else np.asarray(hm, dtype=np.float64)
    levels, low, high = height_levels(z)
    ilm_levels = np.rint(np.nan_to_num(np.clip(ilm, 0.0, 1.0), nan=1.0) * LEVELS).astype(np.uint16)
    doc = terrain_maps_document(hm, low, high, paths, z_factor=z_factor, describe=describe)
    with output_group():
        with atomic_output(paths["heights"], overwrite=overwrite) as tmp:
            png.write(tmp, levels, height_range=(low, high))
        with atomic_output(paths["raw"], overwrite=overwrite) as tmp:
            tmp.write_bytes(levels.astype("<u2").tobytes())
        with atomic_output(paths["shading"], overwrite=overwrite) as tmp:
            png.write(tmp, np.ascontiguousarray(intensity_to_byte(rgb)))
        with atomic_output(paths["ilm"], overwrite=overwrite) as tmp:
            png.write(tmp, ilm_levels)
        with atomic_output(paths["settings"], overwrite=overwrite) as tmp:
            tmp.write_text(json.dumps(doc, indent=1, allow_nan=False), encoding="utf-8")
    return doc
