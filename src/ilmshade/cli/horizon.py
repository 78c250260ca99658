"""``ilmshade svf`` and ``ilmshade openness``: the sky-view factor and positive openness of a heightmap.

Both look for the horizon along the same rays (:mod:`ilmshade.horizon`); asked
for both (``svf IN OUT --openness OPEN_OUT``, or ``openness IN OUT --svf
SVF_OUT``), a raster read into memory takes one walk of the rays for the two
(the kernel's ``Mode.HORIZONS``); a streamed one is streamed twice, once per
output.
"""

from __future__ import annotations

from pathlib import Path

import click

from .options import (
    input_argument,
    output_argument,
    output_options,
    quiet_option,
    streaming_options,
    z_read_options,
)
from .pipeline import check_files_apart, prepare_output, reports_errors
from .runner import Output, StreamOptions, WriteOptions, run_raster

#: What each command writes: (name on the result line, progress label).
_NAMES = {"svf": ("sky-view factor", "SVF tiles"), "openness": ("positive openness", "openness tiles")}


def _horizon_options(other: str):
    """RVT's parameters (its names in the help), and the option writing the other product too."""
    other_flag = {"svf": "--svf", "openness": "--openness"}[other]
    other_help = {"svf": "Also write the sky-view factor to SVF_OUT (float32, 0..1) from the same rays.",
                  "openness": "Also write positive openness to OPEN_OUT (float32 degrees) from the same "
                              "rays: in memory one walk of the rays gives both."}[other]
    metavar = {"svf": "SVF_OUT", "openness": "OPEN_OUT"}[other]
    decorators = [
        click.option("-D", "--directions", type=int, default=16, show_default=True, metavar="N",
                     help="Directions looked along, evenly spaced azimuths (RVT's svf_n_dir)."),
        click.option("--radius", type=int, default=10, show_default=True, metavar="CELLS",
                     help="How far each direction looks for the horizon, in cells (RVT's svf_r_max)."),
        click.option("--noise", type=int, default=0, show_default=True, metavar="0..3",
                     help="Noise removal as RVT's svf_noise: the rays start 0, 10, 20 or 40% of the "
                          "radius out (at least one cell), so small bumps near a cell cast no horizon."),
        click.option("--sampling", type=click.Choice(["every", "rvt"]), default="every",
                     show_default=True,
                     help="Samples along each ray: every cell step (bilinear between cells), or RVT's "
                          "(radii in 1/3-cell steps rounded to whole cells; equals RVT within 1e-3)."),
        click.option(other_flag, "other_output", type=click.Path(path_type=Path), default=None,
                     metavar=metavar, help=other_help),
    ]

    def apply(fn):
        for decorator in reversed(decorators):
            fn = decorator(fn)
        return fn

    return apply


def _run(kind: str, input: Path, output: Path, other_output: Path | None, *, directions, radius, noise,
         sampling, read, light, overwrite, creation_options, chunks, cog, scheduler, quiet) -> None:
    """Write ``kind`` (``"svf"`` or ``"openness"``) of IN to OUT, and the other product to ``other_output``.

    ``light``: a :class:`~ilmshade.light.Light` holding ``-z`` (the horizons take its z-factor only).
    """
    from ..errors import OutputError
    from ..horizon import first_radius, horizon_plan

    other = "openness" if kind == "svf" else "svf"
    outputs = {kind: output}
    if other_output is not None:
        if other_output.resolve() == output.resolve():
            raise OutputError(f"{output} is asked for both products; give the "
                              f"{'--openness' if kind == 'svf' else '--svf'} output another name")
        outputs[other] = other_output
    horizon_plan(directions, radius, sampling=sampling, noise=noise, shape=(1, 1))  # every check, before any work
    for path in outputs.values():  # PNG is 8-bit (openness / 180°); everything else float32
        prepare_output(input, path, overwrite, creation_options=creation_options, cog=cog,
                       output_type=_output_type(path))
    if len(outputs) == 2:  # neither may write the other's side files (o.tif.aux.xml beside o.tif)
        check_files_apart(input, {path: dict(creation_options=creation_options) for path in outputs.values()})
    streams = chunks is not None or cog or scheduler is not None
    for path in outputs.values():
        if streams and path.suffix.lower() not in (".tif", ".tiff"):
            raise OutputError(f"--chunks / --cog / --scheduler stream into GeoTIFFs; {path} must end in "
                              ".tif or .tiff")
    options = dict(sampling=sampling, noise=noise)
    start = first_radius(radius, noise)
    rays = (f"D={directions}, radius {radius} cells, sampling {sampling}"
            + (f", noise {noise} (rays from {start} cells)" if noise else ""))
    mode = "both" if len(outputs) == 2 else kind

    def warm_up(cells):
        from ..horizon import positive_openness, sky_view_and_openness, sky_view_factor

        {"svf": sky_view_factor, "openness": positive_openness,
         "both": sky_view_and_openness}[mode](cells, directions, radius, **options)

    from ..tiled.product import WindowProduct

    def line_of(what, path):
        def line(result):
            low, high = result.value_range()
            rows, cols = result.shape
            return (f"wrote {path}: {_NAMES[what][0]} of {rows}×{cols} cells, {rays}, range {low:.3f}..{high:.3f}"
                    + (f" ({result.how})" if result.how else ""))

        return line

    run_raster(input, [Output(path, WindowProduct(what, light=light, horizon=(directions, radius, sampling, noise)),
                              line_of(what, path), label=_NAMES[what][1],
                              write=WriteOptions(_output_type(path), overwrite, creation_options, world_file=False),
                              encode=_degrees_in_bytes if what == "openness" and _output_type(path) == "byte" else None)
                       for what, path in outputs.items()],
               read=read, quiet=quiet, streaming=StreamOptions(chunks, cog, scheduler), warm_up=warm_up)


def _degrees_in_bytes(values):
    """Openness in an 8-bit PNG: 0° black, 180° white."""
    import numpy as np

    return values / np.float32(180.0)


def _output_type(path: Path) -> str:
    return "byte" if path.suffix.lower() == ".png" else "float32"


@click.command("svf")
@input_argument
@output_argument
@_horizon_options("openness")
@z_read_options
@output_options
@streaming_options
@quiet_option
@reports_errors
def svf(input, output, directions, radius, noise, sampling, other_output, read, light, overwrite,
        creation_options, chunks, cog, scheduler, quiet):
    """Compute the sky-view factor of IN and write it to OUT.

    The share of the sky each cell sees, 1 − mean over the directions of
    sin(max(γ, 0)), γ the horizon angle within the radius: 1 on a plane or a
    summit, lower in valleys and pits. OUT is a float32 GeoTIFF on IN's grid,
    a .npy file or an 8-bit PNG. With --openness OPEN_OUT positive openness
    is written too, from the same horizons.

    Rasters too large for memory are streamed tile by tile into a GeoTIFF
    (--chunks N to choose the tile side, --scheduler to use a dask cluster);
    the result is the same, cell for cell.

    \b
    Examples:
      ilmshade svf dem.tif svf.tif                       # 16 directions, radius 10 cells
      ilmshade svf dem.tif svf.tif --sampling rvt --noise 1 --openness opns.tif
      ilmshade svf big_dem.tif big_svf.tif --chunks 2048 --cog
    """
    _run("svf", input, output, other_output, directions=directions, radius=radius, noise=noise,
         sampling=sampling, read=read, light=light, overwrite=overwrite,
         creation_options=creation_options,
         chunks=chunks, cog=cog, scheduler=scheduler, quiet=quiet)


@click.command("openness")
@input_argument
@output_argument
@_horizon_options("svf")
@z_read_options
@output_options
@streaming_options
@quiet_option
@reports_errors
def openness(input, output, directions, radius, noise, sampling, other_output, read, light, overwrite,
        creation_options, chunks, cog, scheduler, quiet):
    """Compute the positive openness of IN, in degrees, and write it to OUT.

    90° − the mean over the directions of the horizon angle γ within the
    radius: 90° on a plane, more on ridges and summits, less in valleys.
    OUT is a float32 GeoTIFF on IN's grid, a .npy file, or an 8-bit PNG
    (openness / 180°). With --svf SVF_OUT the sky-view factor is written
    too, from the same horizons.

    Rasters too large for memory are streamed tile by tile into a GeoTIFF
    (--chunks N, --scheduler), the same cell for cell.

    \b
    Examples:
      ilmshade openness dem.tif opns.tif --directions 32 --radius 20
      ilmshade openness dem.tif opns.tif --svf svf.tif
    """
    _run("openness", input, output, other_output, directions=directions, radius=radius, noise=noise,
         sampling=sampling, read=read, light=light, overwrite=overwrite,
         creation_options=creation_options,
         chunks=chunks, cog=cog, scheduler=scheduler, quiet=quiet)
