"""ilmshade: terrain shading that shows depth.

Plain Lambertian shading gives a valley floor the brightness of a summit that
faces the same way. The Intensity Level Map (ILM) measures how much higher
terrain encloses every cell and darkens it accordingly ("dark means deep");
the shaded brightness is ``lambert × ILM``.

The public API is small::

    import ilmshade
    hm = ilmshade.read_heightmap("dem.tif")
    ilm = ilmshade.intensity_level_map(hm, directions=8, levels=5)
    img = ilmshade.shade(hm, azimuth=315, altitude=45)
    ilmshade.write_raster("shaded.tif", img, like=hm, kind="intensity")

Heavy modules (numba, rasterio, matplotlib) are imported on first use, so
``import ilmshade`` and the command line start quickly.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "Heightmap": "ilmshade.terrain",
    "resolve_cellsize": "ilmshade.terrain",
    "intensity_level_map": "ilmshade.api",
    "lambert": "ilmshade.api",
    "lambert_bytes": "ilmshade.api",
    "shade": "ilmshade.api",
    "shade_color": "ilmshade.api",
    "sky_view_factor": "ilmshade.api",
    "positive_openness": "ilmshade.api",
    "resolve_weights": "ilmshade.rays",
    "IlmParams": "ilmshade.params",
    "read_heightmap": "ilmshade.io",
    "write_raster": "ilmshade.io",
    "export_gltf": "ilmshade.export",
    "show": "ilmshade.display",
    "IlmshadeError": "ilmshade.errors",
    "RasterReadError": "ilmshade.errors",
    "RasterTooLargeError": "ilmshade.errors",
    "OutputError": "ilmshade.errors",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'ilmshade' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__
