"""``ilmshade shade``: the main job, Lambert × Intensity Level Map."""

from __future__ import annotations

import click

from .options import (
    alpha_option,
    contrast_option,
    format_options,
    ilm_options,
    input_argument,
    light_options,
    output_argument,
    output_options,
    output_type_option,
    quiet_option,
    shading_options,
    streaming_options,
    strength_option,
    terrain_options,
)
from .pipeline import (
    check_ilm_parameters,
    describe_ilm,
    describe_light,
    open_input,
    prepare_output,
    progress_bar,
    reports_errors,
    say,
    steps,
    stream,
)


@click.command("shade")
@input_argument
@output_argument
@light_options
@shading_options
@ilm_options
@strength_option
@contrast_option("auto")
@click.option("--color", "color", default="gray", show_default=True, metavar="gray|hypsometric|FILE",
              help="Colour multiplied by the shading: gray, the built-in hypsometric ramp, "
                   "or a gdaldem color-relief text file (elevation R G B per line).")
@terrain_options
@output_type_option("byte")
@output_options
@format_options
@alpha_option
@streaming_options
@quiet_option
@reports_errors
def shade(input, output, azimuth, altitude, shading, ilm_params, strength, contrast, color, band,
          z_factor, scale, cellsize, height_range, output_type, overwrite, creation_options, driver,
          overviews, alpha, chunks, cog, scheduler, quiet):
    """Shade IN so that depth shows: Lambert × ILM, written to OUT.

    Valleys and pits that plain hillshading lights like summits are darkened
    by how much higher terrain encloses them ("dark means deep"). By default
    the ILM looks ten cells out (held within 10 m and 1 km of ground) by the
    horizon rule, and its darkening is stretched over the raster's own range
    (--contrast auto), so depth shows on a 1 m lidar tile and a 90 m DEM
    alike; -L 5 --rule height --contrast none is the paper's. OUT keeps
    IN's georeference: a Byte GeoTIFF like gdaldem's (1..255, 0 = nodata),
    float32 with --output-type float32, an 8-bit PNG, or .npy. With --color
    the output is RGB.

    Rasters too large for memory are streamed tile by tile into a GeoTIFF
    (--chunks N to choose the tile side, --cog for a Cloud-Optimized GeoTIFF,
    --scheduler to use a dask cluster); the result is the same, cell for cell.

    \b
    Examples:
      ilmshade shade dem.tif shaded.tif
      ilmshade shade dem.tif shaded.png -alt 90 -L 10 --color hypsometric
      ilmshade shade heightmap.png shaded.png --height-range 0 1200 --cellsize 30 30
      ilmshade shade county_lidar.tif shaded.tif --chunks 2048 --scheduler local:4
    """
    from .. import lighting
    from ..color import resolve_color
    from ..contrast import default_strength, describe_contrast, resolve_contrast
    from ..ilm import intensity_level_map
    from ..io import write_raster

    prepare_output(input, output, overwrite, creation_options=creation_options, cog=cog,
                   output_type=output_type, driver=driver, bands=(1 if color == "gray" else 3) + alpha)
    if alpha and output_type != "byte":
        from ..errors import OutputError

        raise OutputError("--alpha needs Byte output (--output-type byte)")
    check_ilm_parameters(ilm_params)
    ramp = None if color == "gray" else resolve_color(color)
    strength = default_strength(contrast) if strength is None else strength
    plan, hm = open_input(
        input, output, warm_up=lambda cells: lighting.shade(cells, azimuth, altitude, params=ilm_params, **shading),
        chunks=chunks, scheduler=scheduler, cog=cog, band=band, height_range=height_range,
        cellsize=cellsize, scale=scale, quiet=quiet)
    if plan is not None:
        (rows, cols), summary = stream(
            plan, output, "shade", label="Shading tiles", output_type=output_type,
            creation_options=creation_options, cog=cog, overwrite=overwrite, scheduler=scheduler,
            quiet=quiet, ilm_params=ilm_params, driver=driver, alpha=alpha, overviews=overviews,
            azimuth=azimuth,
            altitude=altitude, strength=strength, contrast=contrast, z_factor=z_factor, ramp=ramp, **shading)
        source = plan[0]
        say(quiet, f"wrote {output}: Lambert × ILM of {rows}×{cols} cells "
                   f"({describe_ilm(ilm_params, source.dy, source.dx)}; "
                   f"{describe_contrast(summary.product.contrast, contrast, strength)}; "
                   f"{_light(shading, azimuth, altitude)}; {summary.how})")
        return
    with progress_bar("ilm", quiet) as progress:
        ilm = intensity_level_map(hm, z_factor=z_factor, progress=progress, params=ilm_params)
    with steps("histogram", contrast == "auto"):  # the percentiles of the ILM's darkening
        stretch = resolve_contrast(contrast, ilm)  # "auto": the two numbers, reported below
    with steps("shading"):
        if ramp is None:
            result = lighting.shade(hm, azimuth, altitude, z_factor=z_factor, strength=strength,
                                    contrast=stretch or "none", ilm=ilm, **shading)
            kind = "intensity"
        else:
            result = lighting.shade_color(hm, color=ramp, azimuth=azimuth, altitude=altitude,
                                          z_factor=z_factor, strength=strength, contrast=stretch or "none",
                                          ilm=ilm, **shading)
            kind = "rgb"
    write_raster(output, result, like=hm, kind=kind, output_type=output_type,
                 overwrite=overwrite, creation_options=creation_options, driver=driver, alpha=alpha,
                 overviews=overviews, world_file=True)
    say(quiet, f"wrote {output}: Lambert × ILM of {hm.shape[0]}×{hm.shape[1]} cells "
               f"({describe_ilm(ilm_params, hm.dy, hm.dx)}; {describe_contrast(stretch, contrast, strength)}; "
               f"{_light(shading, azimuth, altitude)})")


def _light(shading: dict, azimuth: float, altitude: float) -> str:
    """``light 315°/45°`` for the result line, or the light mode in full when it is not the default."""
    if shading == {"mode": "single", "algorithm": "horn", "edges": "compute"}:
        return f"light {azimuth:g}°/{altitude:g}°"
    return describe_light(shading, azimuth, altitude)
