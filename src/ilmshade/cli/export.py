"""``ilmshade export``: the terrain as a glTF asset (.glb, .gltf), a self-contained web page (.html),
or a game engine's terrain maps (.png: a 16-bit heightmap, the shading and the ILM, a JSON of scale)."""

from __future__ import annotations

import click

from .options import FiniteFloat, ilm_options, input_argument, look_option_for, output_argument, quiet_option
from .pipeline import (
    check_ilm_parameters,
    describe_ilm,
    prepare_output,
    read_input,
    reports_errors,
    say,
)
from .scene_options import (
    drape_option,
    lit_by,
    lit_text,
    look_ilm,
    read_drape_colors,
    scene_light_options,
    scene_terrain_options,
)

#: OUT's extensions (as :data:`ilmshade.export.gltf.FORMATS`; here so ``--help`` needs no numpy).
EXPORT_FORMATS = {".glb": "GLB", ".gltf": "glTF", ".html": "HTML", ".png": "terrain maps"}

#: The options of a mesh, which OUT.png's maps do not take.
MESH_ONLY = ("texture", "tolerance", "max_vertices", "full_resolution", "floats", "base", "base_depth", "drape")


def _size_text(n: int) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n} bytes"


@click.command("export")
@input_argument
@output_argument
@scene_light_options
@click.option("--texture", is_flag=True,
              help="Bake the shading as a PNG texture (one texel a grid point) instead of vertex colours: "
                   "full detail on a decimated mesh.")
@click.option("--max-size", type=FiniteFloat(min=0.1), default=16.0, show_default=True, metavar="MB",
              help="The largest file written, MB (10^6 bytes): the full mesh where it fits, else the "
                   "renderer's level of detail with the smallest error that fits (printed, ground units).")
@click.option("--tolerance", type=FiniteFloat(min=0.0), default=None, metavar="E",
              help="Decimate to the coarsest levels within E ground units of the full mesh, whatever the size.")
@click.option("--max-vertices", type=click.IntRange(min=3), default=None, metavar="N",
              help="Decimate to at most N terrain vertices, whatever the size.")
@click.option("--full-resolution", is_flag=True,
              help="Every grid point a vertex, whatever the size (at most 4096×4096 points, 2,097,152 for a page).")
@click.option("--float", "floats", is_flag=True,
              help="32-bit float attributes (40 bytes a vertex) instead of KHR_mesh_quantization's 16-bit "
                   "(28), for readers without that extension.")
@click.option("--lod", is_flag=True, hidden=True, help="Decimated to fit --max-size: the default.")
@click.option("--base", is_flag=True, help="Add a solid base: walls down from the terrain's edges to a floor.")
@click.option("--base-depth", type=FiniteFloat(min=0.0, min_open=True), default=None, metavar="D",
              help="The floor's depth below the lowest point, ground units (heights × z-factor); "
                   "default a tenth of the relief, at least 1/50 of the width.")
@drape_option
@ilm_options
@look_option_for("depth")
@scene_terrain_options
@click.option("--overwrite", is_flag=True,
              help="Replace OUT (and a .gltf's NAME.bin, OUT.png's maps) if it exists.")
@quiet_option
@reports_errors
def export(input, output, light, color, texture, max_size,
           tolerance, max_vertices, full_resolution, floats, lod, base, base_depth, drape, look, read,
           overwrite, quiet):
    """Export IN as a 3-D asset with the ILM: OUT.glb, OUT.gltf (+ OUT.bin), OUT.html, or maps (OUT.png).

    The renderer's mesh (the same cell sizes, z-factor and nodata holes as
    `ilmshade render`, and the same -z chosen from the relief when not
    given) with its normals, the ILM as the vertex attribute _ILM, and the
    shading baked — Lambert × ILM × colour, the numbers of `ilmshade shade`
    — as vertex colours or, with --texture, a PNG texture. At most
    --max-size MB (16): decimated with the renderer's level of detail where
    the full mesh does not fit, 16-bit attributes (KHR_mesh_quantization).
    The georeference (CRS, origin, cell size) and -z are in the asset's extras.
    OUT.html is one self-contained page that opens offline: orbit and zoom
    with the mouse, the ILM on/off and the light's direction, relit with the
    renderer's equation. OUT.png writes a game engine's terrain maps: the
    heights as a 16-bit PNG (and OUT.raw), the shading (OUT.shading.png) and
    the ILM (OUT.ilm.png) as textures, and OUT.json with the extent, the
    scale and Unity's, Unreal's and Godot's import settings.

    \b
    Examples:
      ilmshade export dem.tif terrain.glb
      ilmshade export dem.tif terrain.glb --color hypsometric --texture --base
      ilmshade export big.tif terrain.glb --max-size 50
      ilmshade export dem.tif terrain.glb --full-resolution
      ilmshade export dem.tif terrain.html -z 2
      ilmshade export dem.tif terrain.png --color hypsometric
    """
    from pathlib import Path

    from ..color import resolve_color
    from ..export.gltf import check_export_path, check_export_size, export_asset
    from ..terrain import check_magnitudes

    prepare_output(input, output, overwrite, formats=EXPORT_FORMATS)
    maps = output.suffix.lower() == ".png"
    if maps:
        from ..export.heightmap import check_map_paths

        given = click.get_current_context().params
        asked = [name for name in MESH_ONLY if given[name] not in (None, False)]
        if asked:
            raise click.UsageError(f"--{asked[0].replace('_', '-').replace('floats', 'float')} is for a mesh "
                                   "(.glb, .gltf, .html); OUT.png writes maps")
        check_map_paths(output, overwrite)
        kind = "terrain maps"
    else:
        kind = check_export_path(output, overwrite)
    if full_resolution and (max_vertices is not None or tolerance is not None):
        raise click.UsageError("--full-resolution keeps every grid point: leave out --max-vertices and --tolerance")
    if max_vertices is not None and tolerance is not None:
        raise click.UsageError("give --max-vertices or --tolerance, not both")
    ilm_params = look.ilm
    check_ilm_parameters(ilm_params)
    ramp = resolve_color(color)
    hm = read_input(input, read)
    light, z_text = light.for_terrain(hm)  # the terrain's: the mesh's, the ILM's, the baked light's
    colors = read_drape_colors(drape, hm)
    check_magnitudes(hm.z, light.z_factor)
    if not maps:
        check_export_size(hm.shape, kind, not full_resolution, max_vertices,
                          how="--max-size, --tolerance or --max-vertices (leave out --full-resolution)")
    ilm = look_ilm(hm, look, light, quiet)
    from ..render3d.scene import Shading

    shading = lit_by(Shading(light, ilm=True), ilm, look)
    strength, stretch = shading.strength, shading.contrast
    ilm_text = lit_text(hm, look, shading)
    if maps:
        _write_maps(hm, ilm, output, ramp, shading, overwrite, quiet,
                    describe={"ilm": describe_ilm(ilm_params, hm.dy, hm.dx), "source": hm.source,
                              "z_factor_chosen": z_text},
                    text=f"{ilm_text}, light {light.azimuth:g}°/{light.altitude:g}°; {z_text}")
        return
    asset = export_asset(hm, output, light, ilm=ilm, params=ilm_params,
                         strength=strength, contrast="none" if stretch is None else stretch, color=ramp,
                         texture=texture, max_vertices=max_vertices, base=base, base_depth=base_depth,
                         tolerance=tolerance, max_bytes=round(max_size * 1e6), full_resolution=full_resolution,
                         quantize=not floats, drape=colors,
                         overwrite=overwrite, title=hm.source or Path(input).name,
                         describe={"ilm": describe_ilm(ilm_params, hm.dy, hm.dx), "z_factor_chosen": z_text,
                                   **({"drape": str(drape)} if drape else {})})
    rows, cols = hm.shape
    terrain = asset.terrain
    made = asset.extras["ilmshade"]
    detail = ("full resolution" if made["level_of_detail"] is None
              else f"level of detail within {made['level_of_detail']['tolerance']:.3g} ground units")
    if "quantization" in made:
        detail += f", 16-bit (positions to {made['quantization']['position_step']:.2g})"
    baked = "texture" if texture else "vertex colours"
    solid = f", base {asset.base.triangle_count:,} triangles" if asset.base is not None else ""
    size = _size_text(output.stat().st_size)
    say(quiet, f"wrote {output} ({kind}, {size}): {rows}×{cols} points → {terrain.vertex_count:,} vertices, "
               f"{terrain.triangle_count:,} triangles ({detail}){solid}; {baked}: {ilm_text}, "
               f"light {light.azimuth:g}°/{light.altitude:g}°; {z_text}")


def _write_maps(hm, ilm, output, ramp, shading, overwrite, quiet, *, describe, text):
    """OUT.png's maps (:mod:`ilmshade.export.heightmap`), shaded as a mesh's colours are, in ``shading``'s
    light (its z-factor the terrain's)."""
    from ..export.heightmap import write_terrain_maps
    from ..lighting import shade_color

    z_factor = shading.light.z_factor
    rgb = shade_color(hm, ramp, shading.light.azimuth, shading.light.altitude, None, z_factor, ilm=ilm,
                      strength=shading.strength, contrast="none" if shading.contrast is None else shading.contrast)
    doc = write_terrain_maps(hm, ilm, rgb, output, z_factor=z_factor, overwrite=overwrite, describe=describe)
    height = doc["height"]
    say(quiet, f"wrote {output} (+ .raw, .shading.png, .ilm.png, .json): {hm.shape[0]}×{hm.shape[1]} points, "
               f"heights {height['min']:.6g}..{height['max']:.6g} in 16 bits ({doc['scale']['y']:.3g} a level), "
               f"cells {doc['scale']['x']:.6g} × {doc['scale']['z']:.6g}; shading: {text}")
