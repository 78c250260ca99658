"""``ilmshade export``: the terrain as a glTF asset (.glb, .gltf) or a self-contained web page (.html)."""

from __future__ import annotations

import click

from .options import ilm_options, input_argument, output_argument, quiet_option, terrain_options
from .pipeline import (
    check_ilm_parameters,
    describe_ilm,
    prepare_output,
    read_input,
    reports_errors,
    say,
)
from .render import drape_option, lit_text, read_drape_colors, shading_options, terrain_ilm

#: OUT's extensions (as :data:`ilmshade.export.gltf.FORMATS`; here so ``--help`` needs no numpy).
EXPORT_FORMATS = {".glb": "GLB", ".gltf": "glTF", ".html": "HTML"}


def _size_text(n: int) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n} bytes"


@click.command("export")
@input_argument
@output_argument
@shading_options
@click.option("--texture", is_flag=True,
              help="Bake the shading as a PNG texture (one texel a grid point) instead of vertex colours: "
                   "full detail on a decimated mesh.")
@click.option("--lod", is_flag=True,
              help="Decimate with the renderer's level of detail to at most --max-vertices vertices "
                   "(default 1,000,000): needed beyond 4096×4096 points (2,097,152 for a page).")
@click.option("--max-vertices", type=click.IntRange(min=3), default=None, metavar="N",
              help="Decimate to at most N terrain vertices (implies --lod).")
@click.option("--base", is_flag=True, help="Add a solid base: walls down from the terrain's edges to a floor.")
@click.option("--base-depth", type=click.FloatRange(min=0.0, min_open=True), default=None, metavar="D",
              help="The floor's depth below the lowest point, ground units (heights × z-factor); "
                   "default a tenth of the relief, at least 1/50 of the width.")
@drape_option
@ilm_options
@terrain_options
@click.option("--overwrite", is_flag=True, help="Replace OUT (and a .gltf's NAME.bin) if it exists.")
@quiet_option
@reports_errors
def export(input, output, light_azimuth, light_altitude, strength, contrast, color, texture, lod,
           max_vertices, base, base_depth, drape, ilm_params, band, z_factor, scale, cellsize, height_range,
           overwrite, quiet):
    """Export IN as a 3-D asset with the ILM: OUT.glb, OUT.gltf (+ OUT.bin) or OUT.html.

    The renderer's mesh (the same cell sizes, z-factor and nodata holes as
    `ilmshade render`) with its normals, the ILM as the vertex attribute
    _ILM, and the shading baked — Lambert × ILM × colour, the numbers of
    `ilmshade shade` — as vertex colours or, with --texture, a PNG texture.
    The georeference (CRS, origin, cell size) is in the asset's extras.
    OUT.html is one self-contained page that opens offline: orbit and zoom
    with the mouse, the ILM on/off and the light's direction, relit with the
    renderer's equation.

    \b
    Examples:
      ilmshade export dem.tif terrain.glb
      ilmshade export dem.tif terrain.glb --color hypsometric --texture --base
      ilmshade export big.tif terrain.glb --max-vertices 1000000
      ilmshade export dem.tif terrain.html -z 2
    """
    from pathlib import Path

    from ..color import resolve_color
    from ..contrast import default_strength, resolve_contrast
    from ..export.gltf import (
        check_export_path,
        check_export_size,
        default_max_vertices,
        terrain_asset,
        write_asset,
    )
    from ..terrain import check_magnitudes

    prepare_output(input, output, overwrite, formats=EXPORT_FORMATS)
    kind = check_export_path(output, overwrite)
    check_ilm_parameters(ilm_params)
    ramp = resolve_color(color)
    hm = read_input(input, band=band, height_range=height_range, cellsize=cellsize, scale=scale)
    colors = read_drape_colors(drape, hm)
    check_magnitudes(hm.z, z_factor)
    if max_vertices is None and lod:
        max_vertices = default_max_vertices(kind)
    check_export_size(hm.shape, kind, max_vertices is not None, max_vertices, how="--lod (or --max-vertices N)")
    ilm = terrain_ilm(hm, ilm_params, z_factor, quiet)
    strength = default_strength(contrast) if strength is None else strength
    stretch = resolve_contrast(contrast, ilm)
    from ..render3d.scene import Shading

    shading = Shading(light_azimuth, light_altitude, ilm=True, strength=strength, contrast=stretch)
    ilm_text = lit_text(hm, ilm_params, shading, contrast)
    asset = terrain_asset(hm, ilm, z_factor=z_factor, azimuth=light_azimuth, altitude=light_altitude,
                          strength=strength, contrast=stretch, color=ramp, texture=texture,
                          max_vertices=max_vertices, base=base, base_depth=base_depth, drape=colors,
                          describe={"ilm": describe_ilm(ilm_params, hm.dy, hm.dx), "source": hm.source,
                                    **({"drape": str(drape)} if drape else {})})
    write_asset(asset, output, overwrite=overwrite, title=hm.source or Path(input).name)
    rows, cols = hm.shape
    terrain = asset.terrain
    detail = ("full resolution" if max_vertices is None
              else f"level of detail within {asset.extras['ilmshade']['level_of_detail']['tolerance']:.3g} "
                   f"ground units")
    baked = "texture" if texture else "vertex colours"
    solid = f", base {asset.base.triangle_count:,} triangles" if asset.base is not None else ""
    size = _size_text(output.stat().st_size)
    say(quiet, f"wrote {output} ({kind}, {size}): {rows}×{cols} points → {terrain.vertex_count:,} vertices, "
               f"{terrain.triangle_count:,} triangles ({detail}){solid}; {baked}: {ilm_text}, "
               f"light {light_azimuth:g}°/{light_altitude:g}°")
