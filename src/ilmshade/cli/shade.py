"""``ilmshade shade``: the main job, Lambert × Intensity Level Map, in a named look."""

from __future__ import annotations

import click

from .options import (
    FINITE,
    alpha_option,
    contrast_option,
    format_options,
    ilm_options,
    input_argument,
    light_options,
    look_option,
    output_argument,
    output_options,
    output_type_option,
    quiet_option,
    read_options,
    streaming_options,
    strength_option,
)
from .pipeline import check_ilm_parameters, describe_ilm, prepare_output, reports_errors
from .runner import Output, StreamOptions, WriteOptions, run_raster


@click.command("shade")
@input_argument
@output_argument
@light_options
@ilm_options
@strength_option
@contrast_option("auto")
@look_option
@click.option("--color", "color", default="gray", show_default=True, metavar="NAME|FILE",
              help="Colour multiplied by the shading, by height in the heights' own units: gray, "
                   "hypsometric (land: green lowlands to white above 4000 m), bathymetric (blues below "
                   "sea level 0, then the land ramp), relative (the hypsometric tints stretched over the "
                   "raster's own height range), or a gdaldem color-relief text file (elevation R G B per "
                   "line; N% stops are percentages of the height range).")
@click.option("--color-range", "color_range", nargs=2, type=FINITE, default=None, metavar="MIN MAX",
              help="Stretch the named colour ramp over MIN..MAX instead of its heights in metres (the "
                   "same range on every tile of a mosaic); its sea level stays at 0 where MIN < 0 < MAX.")
@read_options
@output_type_option("byte")
@output_options
@format_options
@alpha_option
@streaming_options
@quiet_option
@reports_errors
def shade(input, output, light, look, color, color_range, read, output_type, overwrite, creation_options, driver,
          overviews, alpha, chunks, cog, scheduler, quiet):
    """Shade IN so that depth shows: Lambert × ILM, written to OUT.

    Valleys and pits that plain hillshading lights like summits are darkened
    by how much higher terrain encloses them ("dark means deep"). The default
    look, map, is a relief base map in which depth reads at every scale: the
    ILM looks 5, 30, 100 and 300 cells out, each scale's darkening stretched
    over its own range, and the darkening is weighted by the light a cell
    already has, so slopes in shade keep their tone (--look paper is the
    paper's, --look depth a strong depth picture). OUT keeps IN's
    georeference and records the parameters as metadata (ILMSHADE_*): a Byte
    GeoTIFF like gdaldem's (1..255, 0 = nodata), float32 with --output-type
    float32, an 8-bit PNG, or .npy. With --color the output is RGB.

    Rasters too large for memory are streamed tile by tile into a GeoTIFF
    (--chunks N to choose the tile side, --cog for a Cloud-Optimized GeoTIFF,
    --scheduler to use a dask cluster); the result is the same, cell for cell.

    \b
    Examples:
      ilmshade shade dem.tif shaded.tif
      ilmshade shade dem.tif paper.tif --look paper
      ilmshade shade dem.tif shaded.png -alt 90 --color bathymetric
      ilmshade shade east.tif east_shaded.tif --contrast-from west_shaded.tif
      ilmshade shade heightmap.png shaded.png --height-range 0 1200 --cellsize 30 30
      ilmshade shade county_lidar.tif shaded.tif --chunks 2048 --scheduler local:4
    """
    from ..color import check_color_range, resolve_color
    from ..lighting import check_scale_weights
    from ..lighting import shade as shade_function
    from ..looks import provenance
    from ..tiled.product import WindowProduct

    prepare_output(input, output, overwrite, creation_options=creation_options, cog=cog,
                   output_type=output_type, driver=driver, bands=(1 if color == "gray" else 3) + alpha)
    if alpha and output_type != "byte":
        from ..errors import OutputError

        raise OutputError("--alpha needs Byte output (--output-type byte)")
    check_ilm_parameters(look.ilm)
    check_scale_weights(look.scale_weights, look.ilm)
    if color_range is not None:
        check_color_range(color_range)
    ramp = None if color == "gray" else resolve_color(color, color_range)
    product = WindowProduct.of_look("shade", look, light, ramp=ramp)

    def tags(computed):
        return provenance(look, contrast_ranges=computed.contrast_ranges, light=light)

    def line(result):
        rows, cols = result.shape
        how = f"; {result.how}" if result.how else ""
        return (f"wrote {output}: Lambert × ILM of {rows}×{cols} cells ({look.describe()}; "
                f"{describe_ilm(look.ilm, result.dy, result.dx)}; "
                f"{_describe_contrast(result.product.contrast_ranges, look)}; {light.brief()}{how})")

    write = WriteOptions(output_type, overwrite, creation_options, driver, overviews, alpha)
    run_raster(input, [Output(output, product, line, write=write, kind="intensity" if ramp is None else "rgb",
                              tags=tags)],
               read=read, quiet=quiet, streaming=StreamOptions(chunks, cog, scheduler),
               warm_up=lambda cells: shade_function(cells, light.azimuth, light.altitude, params=look.ilm,
                                                    contrast=look.contrast, scale_weights=look.scale_weights,
                                                    ambient=look.ambient, lit_darkening=look.lit_darkening,
                                                    overview=look.overview, **light.shading))


def _describe_contrast(ranges, look) -> str:
    """The result line's contrast phrase, one range per scale for a look with scale weights."""
    from ..contrast import describe_contrast

    asked = look.contrast if isinstance(look.contrast, str) else "fixed"
    if look.scale_weights is None or ranges is None:
        return describe_contrast(ranges, asked if asked != "fixed" else "none" if ranges is None else "fixed",
                                 look.strength)
    shown = ", ".join("none" if r is None else f"{r[0]:.3g}..{r[1]:.3g}" for r in ranges)
    return f"contrast {'auto ' if asked == 'auto' else ''}per scale {shown}, strength {look.strength:g}"
