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
    read_options,
    streaming_options,
)
from .pipeline import prepare_output, reports_errors
from .runner import Output, StreamOptions, WriteOptions, run_raster


@click.command("hillshade")
@input_argument
@output_argument
@light_options
@read_options
@output_type_option("byte")
@output_options
@format_options
@streaming_options
@quiet_option
@reports_errors
def hillshade(input, output, light, read, output_type, overwrite, creation_options, driver, overviews, chunks,
              cog, scheduler, quiet):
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
    from ..tiled.product import WindowProduct

    prepare_output(input, output, overwrite, creation_options=creation_options, cog=cog,
                   output_type=output_type, driver=driver)
    # Byte output (GeoTIFF, PNG) is encoded in the shading pass itself: no float copy.
    as_bytes = output_type == "byte" and (driver is not None or output.suffix.lower() != ".npy")
    product = WindowProduct("lambert_bytes" if as_bytes else "lambert", light=light)

    def line(result):
        rows, cols = result.shape
        how = f" ({result.how})" if result.how else ""
        return f"wrote {output}: Lambert shading of {rows}×{cols} cells, {light.describe()}{how}"

    write = WriteOptions(output_type, overwrite, creation_options, driver, overviews)
    run_raster(input, [Output(output, product, line, write=write)], read=read, quiet=quiet,
               streaming=StreamOptions(chunks, cog, scheduler),
               warm_up=lambda cells: product(cells, 1.0, 1.0))
