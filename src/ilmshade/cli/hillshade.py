"""``ilmshade hillshade``: Lambertian shading alone, the gdaldem equivalent."""

from __future__ import annotations

import click

from .options import (input_argument, light_options, output_argument, output_options,
                      output_type_option, prepare_output, quiet_option, read_input, reports_errors,
                      say, terrain_options)


@click.command("hillshade")
@input_argument
@output_argument
@light_options
@terrain_options
@output_type_option("byte")
@output_options
@quiet_option
@reports_errors
def hillshade(input, output, azimuth, altitude, band, z_factor, scale, cellsize, height_range,
              output_type, overwrite, creation_options, quiet):
    """Shade IN with Lambert's law alone (N·L) and write OUT, as gdaldem hillshade.

    Horn's gradient, the same options and the same Byte output (1..255,
    0 = nodata) as `gdaldem hillshade`; interior cells agree with it to
    within one level. Use `ilmshade shade` for the depth-aware version.

    \b
    Example:
      ilmshade hillshade dem.tif hillshade.tif -az 315 -alt 45 -z 2
    """
    from ..io import write_raster
    from ..lighting import lambert

    prepare_output(input, output, overwrite)
    hm = read_input(input, band=band, height_range=height_range, cellsize=cellsize, scale=scale)
    result = lambert(hm, azimuth, altitude, z_factor=z_factor)
    write_raster(output, result, like=hm, kind="intensity", output_type=output_type,
                 overwrite=overwrite, creation_options=creation_options)
    say(quiet, f"wrote {output}: Lambert shading of {hm.shape[0]}×{hm.shape[1]} cells, "
               f"light azimuth {azimuth:g}°, altitude {altitude:g}°")
