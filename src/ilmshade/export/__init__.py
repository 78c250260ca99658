"""Sharing the terrain: glTF 2.0 assets and a self-contained web page.

- :mod:`.asset` — the asset in memory: the renderer's mesh with its normals, the ILM
  as the vertex attribute ``_ILM`` and the shading baked (vertex colours or a texture);
  level of detail for large terrains (:mod:`ilmshade.render3d.decimate`); a solid
  base; the georeference in ``asset.extras``.
- :mod:`.gltf` — the asset encoded and written as ``.glb``, ``.gltf`` or a page;
  :func:`export_gltf` is the public function.
- :mod:`.page` — the GLB embedded in one HTML file with three.js (``vendor/three``)
  and the viewer (``assets/viewer.js``) inlined: opens offline, relights with
  the renderer's equation.
- :mod:`.size` — the mesh kept for a file size (16 MB by default): whole, or decimated to fit.
- :mod:`.quantize` — 16-bit attributes (``KHR_mesh_quantization``) and what a vertex costs.
- :mod:`.heightmap` — a game engine's maps: a 16-bit PNG heightmap, the shading and the ILM as
  textures, a JSON of extent, scale and importer settings.

numpy only at import; Pillow when a texture or a page is made. No OpenGL.
"""

from __future__ import annotations

from .gltf import export_gltf

__all__ = ["export_gltf"]
