"""Quantised vertex attributes for a glTF asset (``KHR_mesh_quantization``) and what they cost.

Per vertex a float asset holds 40 bytes (position, normal, ILM, colour); quantised,
28 (24 with a texture), the form ``gltfpack`` and most engines' importers
read (Blender, three.js, Babylon.js, Unity's glTFast, Godot):

- ``POSITION``: signed 16-bit integers under the node's ``translation`` and one
  ``scale`` for all three axes (step: the box's longest side / 65,534);
- ``NORMAL``: signed 16-bit, normalised (``c / 32767``, step 3·10⁻⁵);
- ``_ILM``, ``COLOR_0`` (linear, where 8 bits would band the darks) and
  ``TEXCOORD_0``: unsigned 16-bit, normalised (``c / 65535``, step 1.5·10⁻⁵).

One scale for the three axes keeps the normals' directions: an engine's normal
matrix of a uniform scale only lengthens them. Every vertex attribute element
is padded to 4 bytes (glTF's alignment), hence a ``byteStride`` of 8 for the
three-component ones.

Meshopt compression (``EXT_meshopt_compression``) would halve the file again
but needs a decoder in every reader; it is left out.

Plain numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["EXTENSION", "Quantized", "position_grid", "signed_unit", "unsigned_unit", "dequantize",
           "primitive_attributes",
           "bytes_per_vertex", "triangle_bytes"]

#: The glTF extension that allows integer positions and normals.
EXTENSION = "KHR_mesh_quantization"

_SIGNED = 32767
_UNSIGNED = 65535


@dataclass(frozen=True)
class Quantized:
    """One attribute's integers and how glTF reads them back.

    Attributes
    ----------
    values : ndarray of int16 or uint16, shape (n, k)
        Padded to a multiple of 4 bytes a vertex (the padding column is 0).
    components : int
        The attribute's own components (``k`` less the padding).
    normalized : bool
        glTF's ``normalized``: ``c / 32767`` (signed) or ``c / 65535`` (unsigned).
    """

    values: np.ndarray
    components: int
    normalized: bool

    @property
    def stride(self) -> int:
        return int(self.values.shape[1] * self.values.dtype.itemsize)


def _padded(values: np.ndarray, components: int) -> np.ndarray:
    width = components + (-components * values.dtype.itemsize % 4) // values.dtype.itemsize
    out = np.zeros((values.shape[0], width), dtype=values.dtype)
    out[:, :components] = values.reshape(values.shape[0], components)
    return out


def position_grid(positions: np.ndarray, frame=None) -> tuple[Quantized, list[float], float]:
    """Positions as 16-bit integers: ``(quantized, translation, scale)``, ``p ≈ translation + scale · c``.

    One scale for all axes: the longest side of the box spans −32,767..32,767.
    ``frame``: a ``(translation, scale)`` already chosen (for several
    primitives under one node), the positions inside its box.

    Examples
    --------
    >>> q, t, s = position_grid(np.array([[0.0, 0.0, 0.0], [10.0, 2.0, -4.0]], dtype=np.float32))
    >>> t, round(s * 32767, 6), q.values.tolist(), q.stride
    ([5.0, 1.0, -2.0], 5.0, [[-32767, -6553, 13107, 0], [32767, 6553, -13107, 0]], 8)
    >>> bool(np.abs(dequantize(q, t, s) - [[0, 0, 0], [10, 2, -4]]).max() <= s / 2)
    True
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if frame is not None:
        centre, scale = np.asarray(frame[0], dtype=np.float64), float(frame[1])
    elif not len(p):
        return Quantized(np.zeros((0, 4), dtype=np.int16), 3, False), [0.0, 0.0, 0.0], 1.0
    else:
        low, high = p.min(axis=0), p.max(axis=0)
        centre = (low + high) / 2.0
        half = float((high - low).max()) / 2.0
        scale = half / _SIGNED if half > 0 else 1.0
    c = np.clip(np.rint((p - centre) / scale), -_SIGNED, _SIGNED).astype(np.int16)
    return Quantized(_padded(c, 3), 3, False), [float(v) for v in centre], float(scale)


def signed_unit(values: np.ndarray, components: int) -> Quantized:
    """Values in −1..1 (unit normals) as normalised signed 16-bit integers."""
    v = np.clip(np.asarray(values, dtype=np.float64).reshape(-1, components), -1.0, 1.0)
    return Quantized(_padded(np.rint(v * _SIGNED).astype(np.int16), components), components, True)


def unsigned_unit(values: np.ndarray, components: int) -> Quantized:
    """Values in 0..1 (the ILM, linear colours, texture coordinates) as normalised unsigned 16-bit integers.

    Examples
    --------
    >>> q = unsigned_unit(np.array([0.0, 0.5, 1.0]), 1)
    >>> q.values.tolist(), q.stride, [round(float(v), 6) for v in dequantize(q).ravel()]
    ([[0, 0], [32768, 0], [65535, 0]], 4, [0.0, 0.500008, 1.0])
    """
    v = np.clip(np.asarray(values, dtype=np.float64).reshape(-1, components), 0.0, 1.0)
    return Quantized(_padded(np.rint(v * _UNSIGNED).astype(np.uint16), components), components, True)


def dequantize(q: Quantized, translation=None, scale: float = 1.0) -> np.ndarray:
    """What a glTF reader makes of an attribute (float64), the node's transform applied for positions."""
    c = q.values[:, :q.components].astype(np.float64)
    if q.normalized:
        c = np.maximum(c / (_SIGNED if q.values.dtype == np.int16 else _UNSIGNED), -1.0)
    if translation is not None:
        c = c * scale + np.asarray(translation, dtype=np.float64)
    return c


def primitive_attributes(part, frame=None) -> list[tuple[str, np.ndarray | Quantized, str, bool]]:
    """A glTF primitive's vertex attributes as written: ``(name, values, accessor type, with bounds)``.

    ``part``: an :class:`ilmshade.export.asset.Primitive`. ``frame``: the node's
    ``(translation, scale)`` to quantise under (:func:`position_grid`); None
    for 32-bit floats.
    """
    if frame is None:
        listed: list[tuple[str, np.ndarray | Quantized, str, bool]] = [
            ("POSITION", np.asarray(part.positions, dtype=np.float32), "VEC3", True),
            ("NORMAL", np.asarray(part.normals, dtype=np.float32), "VEC3", False),
            ("_ILM", np.asarray(part.ilm, dtype=np.float32), "SCALAR", True)]
        if part.colors is not None:
            listed.append(("COLOR_0", np.asarray(part.colors, dtype=np.float32), "VEC3", False))
        if part.uvs is not None:
            listed.append(("TEXCOORD_0", np.asarray(part.uvs, dtype=np.float32), "VEC2", False))
        return listed
    quantized: list[tuple[str, np.ndarray | Quantized, str, bool]] = [
        ("POSITION", position_grid(part.positions, frame)[0], "VEC3", True),
        ("NORMAL", signed_unit(part.normals, 3), "VEC3", False),
        ("_ILM", unsigned_unit(part.ilm, 1), "SCALAR", True)]
    if part.colors is not None:
        quantized.append(("COLOR_0", unsigned_unit(part.colors, 3), "VEC3", False))
    if part.uvs is not None:
        quantized.append(("TEXCOORD_0", unsigned_unit(part.uvs, 2), "VEC2", False))
    return quantized


def triangle_bytes(vertices: int) -> int:
    """Bytes of one triangle's indices: 16-bit up to 65,535 vertices, 32-bit beyond."""
    return 6 if vertices <= 65535 else 12


def bytes_per_vertex(*, quantized: bool, texture: bool) -> int:
    """Bytes of a terrain vertex's attributes: position, normal, ILM and a colour or a texture coordinate.

    Examples
    --------
    >>> bytes_per_vertex(quantized=False, texture=False), bytes_per_vertex(quantized=True, texture=False)
    (40, 28)
    >>> bytes_per_vertex(quantized=True, texture=True)
    24
    """
    if quantized:
        return 8 + 8 + 4 + (4 if texture else 8)
    return 12 + 12 + 4 + (8 if texture else 12)
