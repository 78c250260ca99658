"""``ilmshade ilm``: the Intensity Level Map of a heightmap."""

from __future__ import annotations

import click

from .options import (
    contrast_option,
    format_options,
    ilm_options,
    input_argument,
    output_argument,
    output_options,
    output_type_option,
    quiet_option,
    streaming_options,
    terrain_options,
)
from .pipeline import (
    check_ilm_parameters,
    describe_ilm,
    open_input,
    prepare_output,
    progress_bar,
    reports_errors,
    say,
    steps,
    stream,
)


@click.command("ilm")
@input_argument
@output_argument
@ilm_options
@contrast_option("none")
@terrain_options
@output_type_option("float32")
@output_options
@format_options
@streaming_options
@quiet_option
@reports_errors
def ilm(input, output, ilm_params, contrast, band, z_factor, scale, cellsize, height_range,
        output_type, overwrite, creation_options, driver, overviews, chunks, cog, scheduler, quiet):
    """Compute the Intensity Level Map of IN and write it to OUT.

    The ILM is 1 where nothing within reach is higher and darker the more
    higher terrain encloses a cell. It depends only on the heights: compute it
    once, store it beside the terrain, and multiply any shading by it.
    OUT is a GeoTIFF (float32 by default, keeping IN's georeference), a PNG
    (8-bit) or a .npy file. It is the raw ILM; with --contrast auto or
    LOW,HIGH it is 1 − the stretched darkening that `shade` multiplies by.

    Rasters too large for memory are streamed tile by tile into a GeoTIFF
    (--chunks N to choose the tile side, --scheduler to use a dask cluster);
    the result is the same, cell for cell.

    \b
    Examples:
      ilmshade ilm dem.tif dem_ilm.tif -D 8 -L 10 --weights linear
      ilmshade ilm dem.tif dem_ilm.tif -D 32 -L 5,20,80   # multi-scale, no star artefacts
      ilmshade ilm big_dem.tif big_ilm.tif --chunks 2048 --cog
    """
    import numpy as np

    from ..contrast import resolve_contrast, stretch
    from ..ilm import intensity_level_map
    from ..io import holds_float32, write_raster

    what = "ILM" if contrast == "none" else "stretched ILM"
    encoding = ""
    given = click.get_current_context().get_parameter_source("output_type")
    if (output_type == "float32" and given == click.core.ParameterSource.DEFAULT
            and not holds_float32(output, driver)):
        # PNG, JPEG, ...: 8-bit, as --output-type byte writes it
        output_type, encoding = "byte", " (8-bit: 1 + 254·ILM, 0 = nodata)"
    elif output_type == "float32" and not holds_float32(output, driver):
        from ..errors import OutputError

        raise OutputError(f"{output}: this format is 8-bit; use --output-type byte (1 + 254·ILM, "
                          "0 = nodata), or write a .tif or .npy for float32 values")
    prepare_output(input, output, overwrite, creation_options=creation_options, cog=cog,
                   output_type=output_type, driver=driver)
    check_ilm_parameters(ilm_params)
    plan, hm = open_input(
        input, output, warm_up=lambda cells: intensity_level_map(cells, params=ilm_params),
        chunks=chunks, scheduler=scheduler, cog=cog, band=band, height_range=height_range,
        cellsize=cellsize, scale=scale, quiet=quiet)
    if plan is not None:
        (rows, cols), summary = stream(
            plan, output, "ilm", label="ILM tiles", output_type=output_type,
            creation_options=creation_options, cog=cog, overwrite=overwrite, scheduler=scheduler,
            quiet=quiet, ilm_params=ilm_params, driver=driver, overviews=overviews, z_factor=z_factor,
            contrast=contrast)
        source = plan[0]
        say(quiet, f"wrote {output}: {what} of {rows}×{cols} cells, "
                   f"{describe_ilm(ilm_params, source.dy, source.dx)}{_stretch(summary.product.contrast, contrast)}, "
                   f"range {summary.low:.3f}..{summary.high:.3f} ({summary.how})")
        return
    with progress_bar("ilm", quiet) as progress:
        result = intensity_level_map(hm, z_factor=z_factor, progress=progress, params=ilm_params)
    with steps("histogram", contrast == "auto"):  # the percentiles of the ILM's darkening
        stretched = resolve_contrast(contrast, result)
    if stretched is not None:
        result = 1.0 - stretch(result, *stretched)
    write_raster(output, result, like=hm, kind="intensity", output_type=output_type,
                 overwrite=overwrite, creation_options=creation_options, driver=driver,
                 overviews=overviews, world_file=True)
    shown = _stretch(stretched, contrast)
    say(quiet, f"wrote {output}{encoding}: {what} of {hm.shape[0]}×{hm.shape[1]} cells, "
               f"{describe_ilm(ilm_params, hm.dy, hm.dx)}{shown}, "
               f"range {np.nanmin(result):.3f}..{np.nanmax(result):.3f}")


def _stretch(stretched, asked) -> str:
    """``; contrast auto 0.0123..0.201`` when a stretch was asked for, else nothing."""
    from ..contrast import describe_contrast

    return "" if asked == "none" else f"; {describe_contrast(stretched, asked)}"
