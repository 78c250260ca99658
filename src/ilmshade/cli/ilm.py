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
    z_read_options,
)
from .pipeline import check_ilm_parameters, describe_ilm, prepare_output, reports_errors
from .runner import Output, StreamOptions, WriteOptions, run_raster


@click.command("ilm")
@input_argument
@output_argument
@ilm_options
@contrast_option("none")
@z_read_options
@output_type_option("float32")
@output_options
@format_options
@streaming_options
@quiet_option
@reports_errors
def ilm(input, output, ilm_params, contrast, read, light, output_type, overwrite, creation_options, driver,
        overviews, chunks, cog, scheduler, quiet):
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
    from ..ilm import intensity_level_map
    from ..io import holds_float32
    from ..tiled.product import WindowProduct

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
    product = WindowProduct("ilm", ilm_params, light=light, contrast=contrast)

    def line(result):
        low, high = result.value_range()
        rows, cols = result.shape
        return (f"wrote {output}{'' if result.how else encoding}: {what} of {rows}×{cols} cells, "
                f"{describe_ilm(ilm_params, result.dy, result.dx)}"
                f"{_stretch(result.product.contrast_ranges, contrast)}, range {low:.3f}..{high:.3f}"
                + (f" ({result.how})" if result.how else ""))

    write = WriteOptions(output_type, overwrite, creation_options, driver, overviews)
    run_raster(input, [Output(output, product, line, label="ILM tiles", write=write)], read=read, quiet=quiet,
               streaming=StreamOptions(chunks, cog, scheduler),
               warm_up=lambda cells: intensity_level_map(cells, params=ilm_params))


def _stretch(stretched, asked) -> str:
    """``; contrast auto 0.0123..0.201`` when a stretch was asked for, else nothing."""
    from ..contrast import describe_contrast

    return "" if asked == "none" else f"; {describe_contrast(stretched, asked)}"
