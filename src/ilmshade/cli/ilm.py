"""``ilmshade ilm``: the Intensity Level Map of a heightmap."""

from __future__ import annotations

import click

from .options import (check_ilm_parameters, ilm_options, input_argument, output_argument, output_options,
                      output_type_option, prepare_output, progress_bar, quiet_option, read_input,
                      reports_errors, say, terrain_options)


@click.command("ilm")
@input_argument
@output_argument
@ilm_options
@terrain_options
@output_type_option("float32")
@output_options
@quiet_option
@reports_errors
def ilm(input, output, directions, levels, weights, band, z_factor, scale, cellsize, height_range,
        output_type, overwrite, creation_options, quiet):
    """Compute the Intensity Level Map of IN and write it to OUT.

    The ILM is 1 where nothing within reach is higher and darker the more
    higher terrain encloses a cell. It depends only on the heights: compute it
    once, store it beside the terrain, and multiply any shading by it.
    OUT is a GeoTIFF (float32 by default, keeping IN's georeference), a PNG
    (8-bit) or a .npy file.

    \b
    Example:
      ilmshade ilm dem.tif dem_ilm.tif -D 8 -L 10 --weights linear
    """
    import numpy as np

    from ..ilm import intensity_level_map
    from ..io import write_raster

    prepare_output(input, output, overwrite)
    check_ilm_parameters(directions, levels, weights)
    hm = read_input(input, band=band, height_range=height_range, cellsize=cellsize, scale=scale)
    with progress_bar("ILM", quiet) as progress:
        result = intensity_level_map(hm, directions, levels, weights, z_factor=z_factor,
                                     progress=progress)
    write_raster(output, result, like=hm, kind="intensity", output_type=output_type,
                 overwrite=overwrite, creation_options=creation_options)
    say(quiet, f"wrote {output}: ILM of {hm.shape[0]}×{hm.shape[1]} cells, D={directions} L={levels}, "
               f"range {np.nanmin(result):.3f}..{np.nanmax(result):.3f}")

