"""A terrain asset (:mod:`.asset`) encoded and written: glTF 2.0's JSON and binary buffer, GLB, or a web page.

Written as ``.glb`` (binary, one file), ``.gltf`` (JSON, its binary buffer
beside it as ``NAME.bin``) or, through :mod:`.page`, a self-contained
``.html`` page, always atomically (:func:`write_asset`). Attributes are
16-bit where the asset is quantized (:mod:`.quantize`); indices are 16-bit
when every vertex number fits, 32-bit otherwise. :func:`export_gltf` is the
public function: a heightmap in, the file written.
"""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np

from ..light import Light
from ..render3d.decimate import check_max_vertices
from .asset import (
    DEFAULT_MAX_VERTICES,
    FULL_RESOLUTION_POINTS,
    GLTF_AXES,
    PAGE_POINTS,
    Primitive,
    TerrainAsset,
    check_base_depth,
    check_export_size,
    check_tolerance,
    default_max_vertices,
    linear_to_srgb,
    srgb_to_linear,
    terrain_asset,
)
from .quantize import EXTENSION as QUANTIZATION
from .quantize import Quantized, position_grid, primitive_attributes
from .size import DEFAULT_MAX_BYTES, check_max_bytes

# The asset's names stay importable from here, where they were first defined.
__all__ = ["export_gltf", "export_asset", "write_asset", "FORMATS", "check_export_path", "gltf_document",
           "glb_bytes", "read_glb", "terrain_asset", "TerrainAsset", "Primitive", "FULL_RESOLUTION_POINTS",
           "PAGE_POINTS", "DEFAULT_MAX_VERTICES", "check_export_size", "check_base_depth", "check_tolerance",
           "default_max_vertices", "srgb_to_linear", "linear_to_srgb", "GLTF_AXES"]

#: What ``export`` writes, by OUT's extension.
FORMATS = {".glb": "GLB", ".gltf": "glTF", ".html": "HTML"}

_FLOAT, _INT16, _UINT16, _UINT32 = 5126, 5122, 5123, 5125
_COMPONENTS = {np.dtype(np.float32): _FLOAT, np.dtype(np.int16): _INT16, np.dtype(np.uint16): _UINT16,
               np.dtype(np.uint32): _UINT32}
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_GLB_MAGIC, _JSON_CHUNK, _BIN_CHUNK = 0x46546C67, 0x4E4F534A, 0x004E4942


# --------------------------------------------------------------------------------------------
# Checks before any work
# --------------------------------------------------------------------------------------------

def check_export_path(path, overwrite: bool = False) -> str:
    """Check OUT before any work and return its format (a value of :data:`FORMATS`).

    A ``.gltf`` also writes ``NAME.bin`` beside it, which must not exist either
    without ``overwrite``.

    Raises
    ------
    OutputError
        An extension that cannot be written, a missing or unwritable folder,
        or an existing OUT (or its ``.bin``) without ``overwrite``.
    """
    from ..errors import OutputError, argument
    from ..io import check_output_path

    out = check_output_path(Path(os.fspath(path)), overwrite=overwrite, formats=FORMATS)
    kind = FORMATS[out.suffix.lower()]
    if kind == "glTF":
        companion = out.with_name(out.stem + ".bin")
        if not overwrite and os.path.lexists(companion):
            raise OutputError(f"{companion} exists (the buffer of {out.name}); "
                              f"pass {argument('overwrite=True', '--overwrite')} to replace it")
    return kind


# --------------------------------------------------------------------------------------------
# glTF JSON and the binary buffer
# --------------------------------------------------------------------------------------------

class _Buffer:
    """The one binary buffer: bufferViews and accessors appended, each aligned to 4 bytes."""

    def __init__(self) -> None:
        self.chunks: list = []
        self.length = 0
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def view(self, data, target: int | None = None, stride: int | None = None) -> int:
        raw = memoryview(data).cast("B")
        view = {"buffer": 0, "byteOffset": self.length, "byteLength": raw.nbytes}
        if target is not None:
            view["target"] = target
        if stride is not None:
            view["byteStride"] = stride
        self.chunks.append(raw)
        self.length += raw.nbytes
        pad = -self.length % 4
        if pad:
            self.chunks.append(b"\0" * pad)
            self.length += pad
        self.views.append(view)
        return len(self.views) - 1

    def accessor(self, array, kind: str, *, target: int, bounds: bool = False) -> int:
        """An accessor of a float or index array, or of a :class:`~.quantize.Quantized` attribute."""
        stride = normalized = None
        if isinstance(array, Quantized):
            values, stride, normalized = np.ascontiguousarray(array.values), array.stride, array.normalized
            flat = values[:, :array.components]
        else:
            values = np.ascontiguousarray(array)
            flat = values.reshape(values.shape[0], -1)
        component = _COMPONENTS[values.dtype]
        accessor: dict[str, Any] = {"bufferView": self.view(values, target, stride), "componentType": component,
                                    "count": int(values.shape[0]), "type": kind}
        if normalized:
            accessor["normalized"] = True
        if bounds:
            number = float if component == _FLOAT else int
            accessor["min"] = [number(v) for v in flat.min(axis=0)]
            accessor["max"] = [number(v) for v in flat.max(axis=0)]
        self.accessors.append(accessor)
        return len(self.accessors) - 1


def gltf_document(asset: TerrainAsset, *, buffer_uri: str | None = None) -> tuple[dict, list, int]:
    """The glTF JSON of an asset, the binary buffer's pieces and its length.

    ``buffer_uri``: the ``.bin`` a ``.gltf`` refers to (none in a GLB).
    """
    from .. import __version__

    buf = _Buffer()
    materials: list[dict] = []
    primitives = []
    node: dict[str, Any] = {"name": "terrain", "mesh": 0}
    if asset.quantized:
        everything = np.concatenate([part.positions for part in asset.primitives])
        _, translation, scale = position_grid(everything)
        node.update(translation=translation, scale=[scale] * 3)
    for part in asset.primitives:
        frame = (translation, scale) if asset.quantized else None
        attributes = {name: buf.accessor(values, kind, target=_ARRAY_BUFFER, bounds=bounds)
                      for name, values, kind, bounds in primitive_attributes(part, frame)}
        # 16-bit indices where every vertex number fits (65,535 itself is not allowed), else 32-bit.
        width = np.uint16 if part.vertex_count <= 65535 else np.uint32
        indices = buf.accessor(part.indices.reshape(-1).astype(width, copy=False), "SCALAR",
                               target=_ELEMENT_ARRAY_BUFFER)
        material: dict[str, Any] = {"name": part.name, "doubleSided": False,
                                    "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0],
                                                             "metallicFactor": 0.0, "roughnessFactor": 1.0},
                                    "extensions": {"KHR_materials_unlit": {}}}
        if part.uvs is not None:
            material["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0, "texCoord": 0}
        materials.append(material)
        primitives.append({"attributes": attributes, "indices": indices, "mode": 4,
                           "material": len(materials) - 1})
    doc: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": f"ilmshade {__version__}", "extras": asset.extras},
        "extensionsUsed": ["KHR_materials_unlit"] + ([QUANTIZATION] if asset.quantized else []),
        "scene": 0,
        "scenes": [{"name": "terrain", "nodes": [0]}],
        "nodes": [node],
        "meshes": [{"name": "terrain", "primitives": primitives}],
        "materials": materials,
    }
    if asset.quantized:
        doc["extensionsRequired"] = [QUANTIZATION]
    if asset.texture is not None:
        doc["images"] = [{"name": "shading", "mimeType": "image/png", "bufferView": buf.view(asset.texture)}]
        doc["samplers"] = [{"magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071}]
        doc["textures"] = [{"source": 0, "sampler": 0}]
    doc["accessors"] = buf.accessors
    doc["bufferViews"] = buf.views
    doc["buffers"] = [{"byteLength": buf.length}]
    if buffer_uri is not None:
        doc["buffers"][0]["uri"] = buffer_uri
    return doc, buf.chunks, buf.length


def _json_bytes(doc: dict) -> bytes:
    return json.dumps(doc, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode("utf-8")


def _write_glb(fh, doc: dict, chunks: list, length: int) -> None:
    text = _json_bytes(doc)
    text += b" " * (-len(text) % 4)
    total = 12 + 8 + len(text) + 8 + length
    if total >= 1 << 32:
        raise ValueError(f"the asset would be {total:,} bytes, more than a GLB holds (4 GiB); "
                         "decimate it further (a smaller max_vertices)")
    fh.write(struct.pack("<III", _GLB_MAGIC, 2, total))
    fh.write(struct.pack("<II", len(text), _JSON_CHUNK))
    fh.write(text)
    fh.write(struct.pack("<II", length, _BIN_CHUNK))
    for chunk in chunks:
        fh.write(chunk)


def glb_bytes(asset: TerrainAsset) -> bytes:
    """The asset as one GLB, in memory."""
    import io

    doc, chunks, length = gltf_document(asset)
    out = io.BytesIO()
    _write_glb(out, doc, chunks, length)
    return out.getvalue()


def read_glb(data: bytes) -> tuple[dict, bytes]:
    """The JSON and binary chunks of a GLB (for checks and tests).

    Raises
    ------
    ValueError
        Not a complete GLB 2.0.
    """
    if len(data) < 20:
        raise ValueError("not a GLB: shorter than its header")
    magic, version, total = struct.unpack_from("<III", data, 0)
    if magic != _GLB_MAGIC or version != 2 or total != len(data):
        raise ValueError(f"not a complete GLB 2.0 (magic {magic:#x}, version {version}, "
                         f"length {total:,} of {len(data):,} bytes)")
    json_length, kind = struct.unpack_from("<II", data, 12)
    if kind != _JSON_CHUNK:
        raise ValueError("a GLB's first chunk must be its JSON")
    doc = json.loads(data[20:20 + json_length])
    binary = b""
    offset = 20 + json_length
    if offset + 8 <= len(data):
        bin_length, kind = struct.unpack_from("<II", data, offset)
        if kind != _BIN_CHUNK or offset + 8 + bin_length > len(data):
            raise ValueError("a GLB's second chunk must be its binary buffer, whole")
        binary = data[offset + 8:offset + 8 + bin_length]
    return doc, binary


def _verify_glb(path: Path) -> None:
    from ..errors import OutputError

    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(20)
        try:
            magic, version, total = struct.unpack_from("<III", head, 0)
            json_length, _ = struct.unpack_from("<II", head, 12)
            json.loads(fh.read(json_length))
        except (struct.error, ValueError) as err:
            raise OutputError(f"{path}: the GLB written is not readable ({err})") from None
    if magic != _GLB_MAGIC or total != size:
        raise OutputError(f"{path}: the GLB written is incomplete ({size:,} of {total:,} bytes)")


# --------------------------------------------------------------------------------------------
# The public function
# --------------------------------------------------------------------------------------------

def export_gltf(heightmap, path, *, ilm=None, z_factor: float = 1.0, cellsize=None,
                azimuth: float = 315.0, altitude: float = 45.0, strength: float = 1.0,
                contrast="none", color="gray", params=None, texture: bool = False, lod: bool = False,
                max_vertices: int | None = None, base: bool = False, base_depth: float | None = None,
                overwrite: bool = False, title: str | None = None, max_bytes: int | None = DEFAULT_MAX_BYTES,
                tolerance: float | None = None, full_resolution: bool = False, quantize: bool = True) -> Path:
    """Write a heightmap as a glTF 2.0 asset (``.glb``, ``.gltf``) or a self-contained web page (``.html``).

    The mesh is the renderer's (``ilmshade render``): the same cell sizes,
    z_factor and nodata holes; with Horn's normals, the ILM as the vertex
    attribute ``_ILM`` and the shading — Lambert × ILM × colour, the numbers of
    :func:`ilmshade.shade_color` — baked as vertex colours or, with
    ``texture``, a PNG texture. ``asset.extras`` holds the georeference.
    A ``.html`` embeds the GLB in a page that opens offline in a browser and
    relights it with the renderer's equation (:mod:`ilmshade.export.page`).

    Parameters
    ----------
    heightmap : Heightmap or ndarray
        The terrain (a plain array has cells of ``cellsize``, default 1).
    path : str or os.PathLike
        ``.glb``, ``.gltf`` (with ``NAME.bin`` beside it) or ``.html``.
    ilm : ndarray, optional
        A precomputed ILM (same shape, same ``z_factor``); default computed with ``params``.
    z_factor : float
        Vertical exaggeration of the mesh, the light and the ILM.
    cellsize : optional
        Overrides the Heightmap's cell size.
    azimuth, altitude : float
        The light baked, degrees (as :func:`ilmshade.shade`).
    strength : float
        How much the ILM darkens (1: the paper's Lambert × ILM).
    contrast : "none", "auto" or (low, high)
        The darkening's stretch (:mod:`ilmshade.contrast`).
    color : str, path or ColorRamp
        ``"gray"``, ``"hypsometric"``, a gdaldem color-relief file or a ramp.
    params : IlmParams, optional
        The ILM's parameters (default the paper's: D = 8, L = 5).
    texture : bool
        Bake the shading as a texture (``TEXCOORD_0``) instead of ``COLOR_0``.
    lod : bool
        Decimate with the renderer's level of detail to at most ``max_vertices``
        (default :data:`DEFAULT_MAX_VERTICES`) vertices instead of ``max_bytes``.
    max_vertices : int, optional
        Decimate to at most this many terrain vertices (implies ``lod``) instead of ``max_bytes``.
    base : bool
        Add a solid base: walls down from the edges to a floor, and the floor.
    base_depth : float, optional
        The floor's depth below the lowest point, ground units (heights × z_factor).
    overwrite : bool
        Replace an existing file.
    title : str, optional
        The web page's title (default: the heightmap's source).
    max_bytes : int or None
        The largest file written (default :data:`~ilmshade.export.size.DEFAULT_MAX_BYTES`,
        16 MB): the full mesh where it fits, else the renderer's level of detail with
        the smallest geometric error that fits (:mod:`ilmshade.export.size`).
    tolerance : float, optional
        Decimate to the coarsest levels within this geometric error (ground
        units) instead of ``max_bytes``.
    full_resolution : bool
        Every grid point, whatever the size.
    quantize : bool
        16-bit attributes (``KHR_mesh_quantization``, :mod:`ilmshade.export.quantize`):
        28 bytes a vertex instead of 40. False: 32-bit floats, for readers without it.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    OutputError
        An extension that cannot be written, an existing file without ``overwrite``.
    RasterTooLargeError
        More than :data:`FULL_RESOLUTION_POINTS` points (:data:`PAGE_POINTS` for a
        page) without ``lod`` or ``max_vertices``.
    ValueError
        Bad parameters.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from ilmshade.datasets import crater
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     out = export_gltf(crater(32, radius=6), pathlib.Path(folder) / "crater.glb")
    ...     doc, _ = read_glb(out.read_bytes())
    >>> doc["meshes"][0]["primitives"][0]["attributes"]["_ILM"], doc["accessors"][0]["count"]
    (2, 1024)
    """
    from ..arrays import refuse_lazy

    refuse_lazy(heightmap, "export_gltf")
    path = Path(os.fspath(path))
    check_export_path(path, overwrite)
    light = Light(azimuth=azimuth, altitude=altitude, z_factor=z_factor)
    export_asset(heightmap, path, light, ilm=ilm, cellsize=cellsize, strength=strength, contrast=contrast,
                 color=color, params=params, texture=texture, lod=lod, max_vertices=max_vertices, base=base,
                 base_depth=base_depth, overwrite=overwrite, title=title, max_bytes=max_bytes,
                 tolerance=tolerance, full_resolution=full_resolution, quantize=quantize)
    return path


def export_asset(heightmap, path, light: Light, *, ilm=None, cellsize=None, strength: float = 1.0,
                 contrast="none", color="gray", params=None, texture: bool = False, lod: bool = False,
                 max_vertices: int | None = None, base: bool = False, base_depth: float | None = None,
                 overwrite: bool = False, title: str | None = None, max_bytes: int | None = DEFAULT_MAX_BYTES,
                 tolerance: float | None = None, full_resolution: bool = False, quantize: bool = True,
                 drape: np.ndarray | None = None, describe: dict | None = None) -> TerrainAsset:
    """:func:`export_gltf` with the light as one value: check, build, write, and return the asset written.

    ``ilmshade export`` calls it, and reads its result line off the asset.
    The light's azimuth and altitude are the light baked, its z-factor the
    mesh's, the light's and the ILM's exaggeration. Beyond :func:`export_gltf`'s
    keywords: ``drape``, colours on the grid baked in place of the ramp's
    (:func:`~ilmshade.export.asset.terrain_asset`), and ``describe``, more to
    record in ``asset.extras["ilmshade"]`` (its keys replace the ILM's
    parameters and the source recorded by default).

    Returns
    -------
    TerrainAsset
        The asset written to ``path``.
    """
    from ..arrays import refuse_lazy
    from ..contrast import check_contrast, resolve_contrast
    from ..params import resolve_params
    from ..terrain import Heightmap, as_grid
    from ..validation import check_strength

    refuse_lazy(heightmap, "export_gltf")
    path = Path(os.fspath(path))
    kind = check_export_path(path, overwrite)
    strength = check_strength(strength)
    contrast = check_contrast(contrast)
    params = resolve_params(params)
    if max_vertices is not None:
        max_vertices = check_max_vertices(max_vertices)
    elif lod:
        max_vertices = default_max_vertices(kind)
    if full_resolution and (max_vertices is not None or tolerance is not None):
        raise ValueError("full_resolution=True keeps every grid point: leave out max_vertices, lod and tolerance")
    if tolerance is not None:
        tolerance = check_tolerance(tolerance)
    if full_resolution or max_vertices is not None or tolerance is not None:
        max_bytes = None
    elif max_bytes is not None:
        max_bytes = check_max_bytes(max_bytes)
    base_depth = check_base_depth(base_depth)
    heights, _, _ = as_grid(heightmap, cellsize, light.z_factor)
    check_export_size(heights.shape, kind, max_bytes is not None or max_vertices is not None or tolerance is not None,
                      max_vertices)
    if ilm is None:
        from ..ilm import intensity_level_map

        params.validate()
        ilm = intensity_level_map(heightmap, cellsize=cellsize, z_factor=light.z_factor, params=params)
    else:
        ilm = np.asarray(ilm, dtype=np.float32)
        if ilm.shape != heights.shape:
            raise ValueError(f"ilm must have the heightmap's shape {heights.shape}; got {ilm.shape}")
    stretch = resolve_contrast(contrast, ilm)
    made = {"ilm": params.describe(), "source": heightmap.source if isinstance(heightmap, Heightmap) else None}
    made.update(describe or {})
    asset = terrain_asset(heightmap, ilm, light=light, cellsize=cellsize, strength=strength, contrast=stretch,
                          color=color, texture=texture, max_vertices=max_vertices, base=base,
                          base_depth=base_depth, tolerance=tolerance, max_bytes=max_bytes,
                          quantize=bool(quantize), kind=kind, drape=drape, describe=made)
    name = title or (heightmap.source if isinstance(heightmap, Heightmap) and heightmap.source else path.stem)
    write_asset(asset, path, overwrite=overwrite, title=str(name))
    return asset


def write_asset(asset: TerrainAsset, path, *, overwrite: bool = False, title: str | None = None) -> Path:
    """Write an asset atomically as OUT's extension says: ``.glb``, ``.gltf`` (+ ``NAME.bin``) or ``.html``.

    Nothing is left behind on failure, and an existing file is replaced only
    with ``overwrite``, once the new one is complete.

    Returns
    -------
    pathlib.Path
    """
    from ..io.atomic import atomic_output

    path = Path(os.fspath(path))
    kind = check_export_path(path, overwrite)
    if kind == "GLB":
        doc, chunks, length = gltf_document(asset)
        with atomic_output(path, overwrite=overwrite, verify=_verify_glb) as tmp, open(tmp, "wb") as fh:
            _write_glb(fh, doc, chunks, length)
    elif kind == "glTF":
        doc, chunks, length = gltf_document(asset, buffer_uri=quote(path.stem + ".bin"))
        with atomic_output(path, overwrite=overwrite, together=True) as tmp:
            with open(tmp.with_suffix(".bin"), "wb") as fh:  # published beside OUT as NAME.bin
                for chunk in chunks:
                    fh.write(chunk)
            tmp.write_text(json.dumps(doc, indent=1, allow_nan=False), encoding="utf-8")
    else:
        from .page import terrain_page

        html = terrain_page(asset, glb_bytes(asset), title=title or path.stem)
        with atomic_output(path, overwrite=overwrite) as tmp:
            tmp.write_text(html, encoding="utf-8")
    return path
