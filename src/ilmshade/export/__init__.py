"""Sharing the terrain: glTF 2.0 assets and a self-contained web page.

- :mod:`.gltf` — the renderer's mesh with its normals, the ILM as the vertex
  attribute ``_ILM`` and the shading baked (vertex colours or a texture), as
  ``.glb`` or ``.gltf``; level of detail for large terrains; a solid base;
  the georeference in ``asset.extras``. :func:`export_gltf` is the public function.
- :mod:`.page` — the GLB embedded in one HTML file with three.js (``vendor/three``)
  and the viewer (``assets/viewer.js``) inlined: opens offline, relights with
  the renderer's equation.

numpy only at import; Pillow when a texture or a page is made. No OpenGL.
"""

from __future__ import annotations

from .gltf import export_gltf

__all__ = ["export_gltf"]
