"""``ilmshade hillshade``: Lambertian shading alone, the gdaldem equivalent."""

from __future__ import annotations

import click

from .options import (
    format_options,
    input_argument,
    light_options,
    output_argument,
    output_options,
    output_type_option,
    quiet_option,
    shading_options,
    streaming_options,
    terrain_options,
)
from .pipeline import describe_light, open_input, prepare_output, reports_errors, say, steps, stream


@click.command("hillshade")
@input_argument
@output_argument
@light_options
@shading_options
@terrain_options
@output_type_option("byte")
@output_options
@format_options
@streaming_options
@quiet_option
@reports_errors
def hillshade(input, output, azimuth, altitude, shading, band, z_factor, scale, cellsize, height_range,
              output_type, overwrite, creation_options, driver, overviews, chunks, cog, scheduler, quiet):
    """Shade IN with Lambert's law alone (N·L) and write OUT, as gdaldem hillshade.

    Horn's gradient (or -alg ZevenbergenThorne), the light modes
    (-multidirectional, -combined, -igor), the same options and the same Byte
    output (1..255, 0 = nodata) as `gdaldem hillshade -compute_edges`, which
    it matches to within one level on every cell, edges included (--edges
    nodata: gdaldem's default, edge ring and neighbours of nodata as nodata).
    Use `ilmshade shade` for the depth-aware version.

    Rasters too large for memory are streamed tile by tile (--chunks N,
    --cog, --scheduler as for `ilmshade shade`).

    \b
    Examples:
      ilmshade hillshade dem.tif hillshade.tif -az 315 -alt 45 -z 2
      ilmshade hillshade dem.tif hillshade.tif -multidirectional -alg ZevenbergenThorne
    """
    from ..io import write_raster
    from ..lighting import lambert, lambert_bytes

    prepare_output(input, output, overwrite, creation_options=creation_options, cog=cog,
                   output_type=output_type, driver=driver)
    # Byte output (GeoTIFF, PNG) is encoded in the shading pass itself: no float copy.
    as_bytes = output_type == "byte" and (driver is not None or output.suffix.lower() != ".npy")
    lambert_of = lambert_bytes if as_bytes else lambert
    light = describe_light(shading, azimuth, altitude)
    plan, hm = open_input(input, output, warm_up=lambda cells: lambert_of(cells, azimuth, altitude, **shading),
                          chunks=chunks, scheduler=scheduler, cog=cog, band=band,
                          height_range=height_range, cellsize=cellsize, scale=scale, quiet=quiet)
    if plan is not None:
        (rows, cols), summary = stream(
            plan, output, "lambert_bytes" if as_bytes else "lambert", label="Shading tiles", output_type=output_type,
            creation_options=creation_options, cog=cog, overwrite=overwrite, scheduler=scheduler,
            quiet=quiet, driver=driver, overviews=overviews, azimuth=azimuth, altitude=altitude,
            z_factor=z_factor, **shading)
        say(quiet, f"wrote {output}: Lambert shading of {rows}×{cols} cells, {light} ({summary.how})")
        return
    with steps("shading"):
        result = lambert_of(hm, azimuth, altitude, z_factor=z_factor, **shading)
    write_raster(output, result, like=hm, kind="intensity", output_type=output_type,
                 overwrite=overwrite, creation_options=creation_options, driver=driver,
                 overviews=overviews, world_file=True)
    say(quiet, f"wrote {output}: Lambert shading of {hm.shape[0]}×{hm.shape[1]} cells, {light}")
