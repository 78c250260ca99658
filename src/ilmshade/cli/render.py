"""``ilmshade render``: one picture of the terrain in 3-D, lit with Lambert × ILM (or figure 4).

The options the 3-D commands share are in :mod:`.scene_options`; moderngl and
numpy are imported only when the command runs.
"""

from __future__ import annotations

from dataclasses import replace

import click

from .options import (
    ilm_options,
    input_argument,
    look_option_for,
    output_argument,
    quiet_option,
)
from .pipeline import (
    check_ilm_parameters,
    read_input,
    reports_errors,
    say,
)
from .scene_options import (
    LOD_CHOICE,
    _check_font,
    add_base,
    camera_options,
    check_camera,
    check_media_output,
    drape_option,
    ground_units,
    lit_by,
    lit_text,
    look_ilm,
    look_options,
    look_text,
    picture_options,
    read_drape_colors,
    scene_light_options,
    scene_terrain_options,
    view_caption,
    write_png,
)


@click.command("render")
@input_argument
@output_argument
@camera_options
@scene_light_options
@click.option("--no-ilm", is_flag=True, help="Lambert alone (no ILM).")
@click.option("--compare", is_flag=True,
              help="The paper's figure 4: the same view without and with the ILM, side by side.")
@ilm_options
@look_option_for("depth")
@scene_terrain_options
@picture_options
@look_options
@click.option("--scalebar", is_flag=True, help="A scale bar (bottom left), true at the terrain's centre.")
@click.option("--compass", is_flag=True, help="A north arrow (top right).")
@click.option("--title", default=None, metavar="TEXT", help="A title (top left).")
@drape_option
@click.option("--font", default=None, metavar="FILE", callback=_check_font,
              help="A TrueType or OpenType file for the title and labels (default DejaVu Sans, as "
                   "matplotlib ships it: Latin, Greek, Cyrillic; give one with CJK for CJK).")
@click.option("--overwrite", is_flag=True, help="Replace OUT if it exists.")
@quiet_option
@reports_errors
def render(input, output, camera_azimuth, elevation, distance, fov, light,
           color, no_ilm, compare, look, read,
           size, samples, lod, shadows, ambient, base, background, scalebar, compass, title,
           drape, font, overwrite, quiet):
    """Render IN in 3-D as a PNG: a perspective view lit with Lambert × ILM.

    The heightmap becomes a triangle mesh (two triangles per grid square)
    with the ILM as a per-vertex attribute; the light is Lambert per pixel
    times the ILM, so valleys and pits read as deep, with cast shadows and an
    ambient term darkened by the ILM, on a solid base before a sky. Rendering
    is headless (EGL; Mesa's llvmpipe on machines without a GPU). By default
    the camera looks from the south, 40° up, from just far enough to see the
    whole terrain; north is at the top; the vertical exaggeration is chosen
    from the relief.

    \b
    Examples:
      ilmshade render dem.tif view.png
      ilmshade render dem.tif view.png -z 3 --elevation 30 --light-altitude 60 --color hypsometric
      ilmshade render dem.tif map.png --scalebar --compass --title "Upper valley"
      ilmshade render dem.tif fig4.png --compare      # without and with ILM, side by side
    """
    from ..render3d.figure import figure_render_compare
    from ..render3d.lod import terrain_geometry
    from ..render3d.offscreen import OffscreenRenderer, create_context
    from ..render3d.scene import Shading

    if compare and no_ilm:
        raise click.UsageError("--compare shows the view both without and with the ILM; leave out --no-ilm")
    check_media_output(input, output, {".png": "PNG"}, overwrite)
    ilm_params = look.ilm
    check_ilm_parameters(ilm_params)
    shading = Shading(light.angles, ilm=not no_ilm, shadows=shadows, ambient=ambient)
    from ..color import resolve_color

    ramp = resolve_color(color)
    hm = read_input(input, read)
    colors = read_drape_colors(drape, hm)
    light, z_text = light.for_terrain(hm)  # the terrain's, as the ILM's
    check_camera(hm, light, distance, camera_azimuth, elevation, fov)
    ctx = create_context()  # fail early, before the ILM, if there is no EGL
    try:
        ilm = look_ilm(hm, look, light, quiet, needed=compare or not no_ilm)
        shading = lit_by(shading, ilm, look)
        geometry = terrain_geometry(hm, ilm, light.z_factor, lod=LOD_CHOICE[lod], viewport=size)
        with OffscreenRenderer(geometry, size, color=ramp, samples=samples, ctx=ctx,
                               background=background) as renderer:
            add_base(renderer, hm, light, base)
            renderer.scene.set_drape(colors)
            camera = renderer.default_camera(camera_azimuth, elevation, distance, fov)
            ilm_text = lit_text(hm, look, replace(shading, ilm=True))
            if compare:
                plain = renderer.render(camera, replace(shading, ilm=False))
                deep = renderer.render(camera, shading)
                caption = view_caption(camera, shading, f"{ilm_text}, {ilm_params.weights}")
                figure_render_compare(plain, deep, output, title=hm.source or str(input),
                                      caption=caption, overwrite=overwrite)
                what = "figure 4 (without and with ILM)"
            else:
                picture = renderer.render(camera, shading)
                if scalebar or compass or title:
                    from ..render3d.furniture import add_furniture

                    picture = add_furniture(picture, camera, renderer.scene.bounds, scalebar=scalebar,
                                            compass=compass, title=title, units=ground_units(hm), font=font)
                write_png(output, picture, overwrite)
                what = f"{size[0]}×{size[1]} view"
            drawn = renderer.scene.stats.triangles
    finally:
        ctx.release()
    lit = "Lambert" if no_ilm else ilm_text
    say(quiet, f"wrote {output}: {what} of {hm.shape[0]}×{hm.shape[1]} points ({drawn:,} triangles), "
               f"{view_caption(camera, shading, lit)}; {z_text}{look_text(shading, base)}")
