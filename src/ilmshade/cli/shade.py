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
@terrain_options
@output_type_option("byte")
@output_options
@format_options
@alpha_option
@streaming_options
@quiet_option
@reports_errors
def shade(input, output, azimuth, altitude, shading, look, color, color_range, band,
          z_factor, scale, cellsize, height_range, output_type, overwrite, creation_options, driver,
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
    from .. import lighting
    from ..color import check_color_range, resolve_color
    from ..contrast import resolve_contrast
    from ..ilm import intensity_level_map
    from ..io import write_raster
    from ..looks import provenance
    from ..terrain import as_grid

    prepare_output(input, output, overwrite, creation_options=creation_options, cog=cog,
                   output_type=output_type, driver=driver, bands=(1 if color == "gray" else 3) + alpha)
    if alpha and output_type != "byte":
        from ..errors import OutputError

        raise OutputError("--alpha needs Byte output (--output-type byte)")
    ilm_params = look.ilm
    check_ilm_parameters(ilm_params)
    lighting.check_scale_weights(look.scale_weights, ilm_params)
    if color_range is not None:
        check_color_range(color_range)
    ramp = None if color == "gray" else resolve_color(color, color_range)
    combination = dict(scale_weights=look.scale_weights, ambient=look.ambient, lit_darkening=look.lit_darkening)

    def tags(contrast_ranges):
        return provenance(look, contrast_ranges=contrast_ranges, azimuth=azimuth, altitude=altitude,
                          mode=shading["mode"], algorithm=shading["algorithm"], z_factor=z_factor)

    plan, hm = open_input(
        input, output, warm_up=lambda cells: lighting.shade(cells, azimuth, altitude, params=ilm_params,
                                                            contrast=look.contrast, **combination, **shading),
        chunks=chunks, scheduler=scheduler, cog=cog, band=band, height_range=height_range,
        cellsize=cellsize, scale=scale, quiet=quiet)
    if plan is not None:
        (rows, cols), summary = stream(
            plan, output, "shade", label="Shading tiles", output_type=output_type,
            creation_options=creation_options, cog=cog, overwrite=overwrite, scheduler=scheduler,
            quiet=quiet, ilm_params=ilm_params, driver=driver, alpha=alpha, overviews=overviews,
            azimuth=azimuth, altitude=altitude, strength=look.strength, contrast=look.contrast,
            z_factor=z_factor, ramp=ramp, tags=lambda product: tags(_resolved(product.contrast)),
            **combination, **shading)
        source = plan[0]
        say(quiet, f"wrote {output}: Lambert × ILM of {rows}×{cols} cells ({look.describe()}; "
                   f"{describe_ilm(ilm_params, source.dy, source.dx)}; "
                   f"{_describe_contrast(_resolved(summary.product.contrast), look)}; "
                   f"{_light(shading, azimuth, altitude)}; {summary.how})")
        return
    if look.scale_weights is not None:
        heights, dy, dx = as_grid(hm, None, z_factor)
        with progress_bar("ilm", quiet) as progress:  # one ILM a scale, each stretched apart
            level, ranges = lighting.scaled_level(heights, dy, dx, ilm_params, look.scale_weights, look.contrast,
                                                  progress=progress)
        del heights
        stretch = None
    else:
        with progress_bar("ilm", quiet) as progress:
            level = intensity_level_map(hm, z_factor=z_factor, progress=progress, params=ilm_params)
        with steps("histogram", look.contrast == "auto"):  # the percentiles of the ILM's darkening
            ranges = stretch = resolve_contrast(look.contrast, level)  # "auto": the two numbers, reported below
    shading_args = dict(z_factor=z_factor, strength=look.strength, contrast=stretch or "none", ilm=level,
                        ambient=look.ambient, lit_darkening=look.lit_darkening, **shading)
    with steps("shading"):
        if ramp is None:
            result = lighting.shade(hm, azimuth, altitude, **shading_args)
            kind = "intensity"
        else:
            result = lighting.shade_color(hm, color=ramp, azimuth=azimuth, altitude=altitude, **shading_args)
            kind = "rgb"
    del level
    write_raster(output, result, like=hm, kind=kind, output_type=output_type,
                 overwrite=overwrite, creation_options=creation_options, driver=driver, alpha=alpha,
                 overviews=overviews, world_file=True, tags=tags(ranges))
    say(quiet, f"wrote {output}: Lambert × ILM of {hm.shape[0]}×{hm.shape[1]} cells ({look.describe()}; "
               f"{describe_ilm(ilm_params, hm.dy, hm.dx)}; {_describe_contrast(ranges, look)}; "
               f"{_light(shading, azimuth, altitude)})")


def _resolved(contrast):
    """A product's contrast as resolved ranges: None for no stretch."""
    return None if isinstance(contrast, str) else contrast


def _describe_contrast(ranges, look) -> str:
    """The result line's contrast phrase, one range per scale for a look with scale weights."""
    from ..contrast import describe_contrast

    asked = look.contrast if isinstance(look.contrast, str) else "fixed"
    if look.scale_weights is None or ranges is None:
        return describe_contrast(ranges, asked if asked != "fixed" else "none" if ranges is None else "fixed",
                                 look.strength)
    shown = ", ".join("none" if r is None else f"{r[0]:.3g}..{r[1]:.3g}" for r in ranges)
    return f"contrast {'auto ' if asked == 'auto' else ''}per scale {shown}, strength {look.strength:g}"


def _light(shading: dict, azimuth: float, altitude: float) -> str:
    """``light 315°/45°`` for the result line, or the light mode in full when it is not the default."""
    if shading == {"mode": "single", "algorithm": "horn", "edges": "compute"}:
        return f"light {azimuth:g}°/{altitude:g}°"
    return describe_light(shading, azimuth, altitude)
