"""The terrain as one self-contained web page: the GLB embedded, three.js and the viewer inlined.

The page opens offline, from a file, in any browser with WebGL 2: the GLB of
:mod:`.gltf` is embedded as base64, and the scripts come through an import map
of ``data:`` URLs — three.js (``vendor/three``, the pinned release vendored from
the npm registry with its MIT licence) and the viewer (``assets/viewer.js``).
Nothing is fetched from the network.

The viewer relights the terrain per pixel with the renderer's equation
(``render3d/shaders/terrain.glsl``), from the vertex normals, the ``_ILM``
attribute and the same colour ramp; the baked colours (or texture) are one
key away. Mouse: drag to orbit, right-drag to pan, wheel to zoom; the
controls: ILM on/off, the light's azimuth and altitude, relit or baked colours.
URL parameters: ``ilm=off``, ``azimuth=DEG``, ``altitude=DEG``, ``colors=baked``,
``panel=off`` (no controls) or ``panel=open`` (the controls unfolded; they start folded to one
line, the title, above the terrain's corner).
"""

from __future__ import annotations

import base64
import html
import json
from importlib import resources

import numpy as np

__all__ = ["terrain_page", "page_config", "page_overhead", "vendored_files", "THREE_VERSION", "PAGE_CAMERA"]

#: The three.js release vendored (``vendor/three/VERSION``; ``tools/vendor-three.sh`` refreshes it).
THREE_VERSION = "0.170.0"

#: The page's first view: the renderer's default (from the south, 40° up, 35° field of view, 4:3).
PAGE_CAMERA = {"azimuth": 180.0, "elevation": 40.0, "fov": 35.0, "aspect": 4.0 / 3.0}

#: Import-map names → vendored files. GLTFLoader's relative import is renamed to these names.
_MODULES = {
    "three": "three.module.min.js",
    "three/addons/controls/OrbitControls.js": "OrbitControls.js",
    "three/addons/loaders/GLTFLoader.js": "GLTFLoader.js",
    "three/addons/utils/BufferGeometryUtils.js": "BufferGeometryUtils.js",
}
_RELATIVE = {"'../utils/BufferGeometryUtils.js'": "'three/addons/utils/BufferGeometryUtils.js'"}


def _package_text(*parts: str) -> str:
    return resources.files("ilmshade.export").joinpath(*parts).read_text(encoding="utf-8")


def vendored_files() -> dict[str, str]:
    """The vendored three.js files' text, by file name (LICENSE and VERSION included)."""
    names = [*_MODULES.values(), "LICENSE", "VERSION"]
    return {name: _package_text("vendor", "three", name) for name in names}


def _module_url(text: str) -> str:
    return "data:text/javascript;base64," + base64.b64encode(text.encode("utf-8")).decode("ascii")


def _import_map(files: dict[str, str]) -> dict:
    imports = {}
    for name, file in _MODULES.items():
        text = files[file]
        if file == "GLTFLoader.js":
            for old, new in _RELATIVE.items():
                if old not in text:
                    raise RuntimeError(f"vendored GLTFLoader.js no longer imports {old}: update page.py")
                text = text.replace(old, new)
        imports[name] = _module_url(text)
    return {"imports": imports}


def page_config(asset, title: str) -> dict:
    """What the viewer script is told: the light, the ILM's strength and stretch, the ramp, the camera."""
    from ..render3d.base import BASE_AMBIENT, BASE_GRAY
    from ..render3d.camera import OrbitCamera
    from ..render3d.scene import BACKGROUND, RAMP_SIZE, ramp_colors

    page = asset.page
    low, high = page["height_range"]
    z_factor = float(asset.extras["ilmshade"]["z_factor"])
    colors = ramp_colors(page["ramp"], (low, high))
    rgba = np.empty((RAMP_SIZE, 4), dtype=np.uint8)
    rgba[:, :3] = np.rint(np.clip(colors, 0.0, 1.0) * 255.0)
    rgba[:, 3] = 255
    points = [np.asarray(page["framing"], dtype=np.float64)]
    if asset.base is not None:  # glTF (east, up, south) back to (east, north, up)
        p = asset.base.positions.astype(np.float64)
        points.append(np.stack([p[:, 0], -p[:, 2], p[:, 1]], axis=1))
    every = np.concatenate(points)
    bounds = np.stack([every.min(axis=0), every.max(axis=0)])
    camera = OrbitCamera.framing(bounds, PAGE_CAMERA["aspect"], azimuth=PAGE_CAMERA["azimuth"],
                                 elevation=PAGE_CAMERA["elevation"], fov_y=PAGE_CAMERA["fov"], points=every)

    def gltf(v):
        return [float(v[0]), float(v[2]), float(-v[1]) + 0.0]

    stretch = page["contrast"]
    return {
        "title": title,
        "light": list(page["light"]),
        "strength": page["strength"],
        "stretch": None if stretch is None else [float(stretch[0]), float(stretch[1])],
        "heightRange": [low * z_factor, high * z_factor],
        "ramp": base64.b64encode(rgba.tobytes()).decode("ascii"),
        "rampSize": RAMP_SIZE,
        "baseColor": [BASE_GRAY] * 3,
        "baseAmbient": BASE_AMBIENT,
        "background": list(BACKGROUND),
        "camera": {"eye": gltf(camera.eye), "target": gltf(camera.target), "fov": camera.fov_y,
                   "radius": camera.scene_radius, "aspect": PAGE_CAMERA["aspect"]},
        "texture": asset.texture is not None,
    }


_TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="{generator}">
<title>{title}</title>
<!--
{licence}
-->
<style>
html, body {{ margin: 0; height: 100%; overflow: hidden; background: rgb({background}); }}
canvas {{ display: block; }}
#panel {{ position: absolute; top: 6px; left: 6px; padding: 2px 8px; background: rgba(255, 255, 255, 0.85);
  font: 13px/1.5 system-ui, sans-serif; border-radius: 4px; max-width: 40%; }}
#panel[open] {{ padding: 4px 10px 8px; min-width: 220px; max-width: none; }}
#panel summary {{ cursor: pointer; font-weight: bold; white-space: nowrap; overflow: hidden;
  text-overflow: ellipsis; }}
#panel label {{ display: block; }}
#panel input[type=range] {{ width: 140px; vertical-align: middle; }}
#panel small {{ color: #444; display: block; margin-top: 4px; }}
#message {{ position: absolute; top: 40%; width: 100%; text-align: center; font: 16px system-ui, sans-serif; }}
</style>
<script type="importmap">
{import_map}
</script>
<script type="application/json" id="ilmshade-config">
{config}
</script>
<script type="application/octet-stream" id="ilmshade-glb">
{glb}
</script>
</head>
<body>
<details id="panel">
<summary title="the controls: click, or C">{title}</summary>
<label><input type="checkbox" id="ilm"> ILM (I)</label>
<label>light azimuth <input type="range" id="azimuth" min="0" max="360" step="1">
<span id="azimuth-value"></span></label>
<label>light altitude <input type="range" id="altitude" min="0" max="90" step="1">
<span id="altitude-value"></span></label>
<label>colours <select id="colors"><option value="relit">relit (Lambert × ILM)</option>
<option value="baked">baked</option></select></label>
<small>drag: orbit · right drag: pan · wheel: zoom · ← → ↑ ↓: light · B: baked · R: reset view ·
C: controls</small>
</details>
<div id="message" hidden></div>
<script type="module">
{viewer}
</script>
</body>
</html>
"""


def page_overhead() -> int:
    """The page's bytes besides its GLB (three.js and the viewer inlined, the template, room for the settings)."""
    files = vendored_files()
    return (len(_script_json(_import_map(files))) + len(_package_text("assets", "viewer.js").encode("utf-8"))
            + len(_TEMPLATE) + len(files["LICENSE"]) + 16384)


def _script_json(value) -> str:
    """JSON safe inside a <script> element."""
    return json.dumps(value, allow_nan=False).replace("</", "<\\/")


def terrain_page(asset, glb: bytes, *, title: str) -> str:
    """The page's HTML: the GLB (bytes of :func:`ilmshade.export.gltf.glb_bytes`) with its viewer.

    Examples
    --------
    >>> from ilmshade.datasets import crater
    >>> from ilmshade.export.asset import terrain_asset
    >>> from ilmshade.export.gltf import glb_bytes
    >>> asset = terrain_asset(crater(16, radius=4), np.ones((16, 16)))
    >>> text = terrain_page(asset, glb_bytes(asset), title="crater")
    >>> text.startswith("<!DOCTYPE html>"), text.count('<script type="module">')
    (True, 1)
    """
    from .. import __version__
    from ..render3d.scene import BACKGROUND

    files = vendored_files()
    if files["VERSION"].strip() != THREE_VERSION:
        raise RuntimeError(f"vendored three.js is {files['VERSION'].strip()}, page.py expects {THREE_VERSION}")
    licence = ("three.js " + THREE_VERSION + " (https://threejs.org), inlined below:\n\n"
               + files["LICENSE"].strip()).replace("--", "- -")
    background = ", ".join(str(round(255 * c)) for c in BACKGROUND)
    viewer = _package_text("assets", "viewer.js")
    if "</script" in viewer:
        raise RuntimeError("viewer.js must not contain '</script'")
    return _TEMPLATE.format(
        generator=f"ilmshade {__version__}",
        title=html.escape(title),
        licence=licence,
        background=background,
        import_map=_script_json(_import_map(files)),
        config=_script_json(page_config(asset, title)),
        glb=base64.b64encode(glb).decode("ascii"),
        viewer=viewer,
    )
