"""``ilmshade shade``: the main job, Lambert × Intensity Level Map."""

from __future__ import annotations

import click

from .options import (
    ilm_options,
    input_argument,
    light_options,
    output_argument,
    output_options,
    output_type_option,
    quiet_option,
    streaming_options,
    terrain_options,
)
from .pipeline import check_ilm_parameters, open_input, prepare_output, progress_bar, reports_errors, say, stream


@click.command("shade")
@input_argument
@output_argument
@light_options
@ilm_options
@click.option("--strength", type=click.FloatRange(0.0, 1.0), default=1.0, show_default=True,
              help="How much the ILM darkens: Lambert × (1 − s·(1 − ILM)); 1 is the paper's.")
@click.option("--color", "color", default="gray", show_default=True, metavar="gray|hypsometric|FILE",
              help="Colour multiplied by the shading: gray, the built-in hypsometric ramp, "
                   "or a gdaldem color-relief text file (elevation R G B per line).")
@terrain_options
@output_type_option("byte")
@output_options
@streaming_options
@quiet_option
@reports_errors
def shade(input, output, azimuth, altitude, ilm_params, strength, color, band,
          z_factor, scale, cellsize, height_range, output_type, overwrite, creation_options, chunks,
          cog, scheduler, quiet):
    """Shade IN so that depth shows: Lambert × ILM, written to OUT.

    Valleys and pits that plain hillshading lights like summits are darkened
    by how much higher terrain encloses them ("dark means deep"). OUT keeps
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
    from ..ilm import intensity_level_map
    from ..io import write_raster

    prepare_output(input, output, overwrite, creation_options=creation_options, cog=cog,
                   output_type=output_type)
    check_ilm_parameters(ilm_params)
    ramp = None if color == "gray" else resolve_color(color)
    plan, hm = open_input(
        input, output, warm_up=lambda cells: lighting.shade(cells, azimuth, altitude, params=ilm_params),
        chunks=chunks, scheduler=scheduler, cog=cog, band=band, height_range=height_range,
        cellsize=cellsize, scale=scale, quiet=quiet)
    if plan is not None:
        (rows, cols), summary = stream(
            plan, output, "shade", label="Shading tiles", output_type=output_type,
            creation_options=creation_options, cog=cog, overwrite=overwrite, scheduler=scheduler,
            quiet=quiet, ilm_params=ilm_params, azimuth=azimuth,
            altitude=altitude, strength=strength, z_factor=z_factor, ramp=ramp)
        say(quiet, f"wrote {output}: Lambert × ILM of {rows}×{cols} cells "
                   f"({ilm_params.describe()}, light {azimuth:g}°/{altitude:g}°; {summary.how})")
        return
    with progress_bar("ILM", quiet) as progress:
        ilm = intensity_level_map(hm, z_factor=z_factor, progress=progress, params=ilm_params)
    if ramp is None:
        result = lighting.shade(hm, azimuth, altitude, z_factor=z_factor, strength=strength, ilm=ilm)
        kind = "intensity"
    else:
        result = lighting.shade_color(hm, color=ramp, azimuth=azimuth, altitude=altitude, z_factor=z_factor,
                             strength=strength, ilm=ilm)
        kind = "rgb"
    write_raster(output, result, like=hm, kind=kind, output_type=output_type,
                 overwrite=overwrite, creation_options=creation_options)
    say(quiet, f"wrote {output}: Lambert × ILM of {hm.shape[0]}×{hm.shape[1]} cells "
               f"({ilm_params.describe()}, light {azimuth:g}°/{altitude:g}°)")
