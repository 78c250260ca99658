"""The options the commands share: one registry of click arguments and option decorators.

Only click and the standard library are imported here (and :mod:`ilmshade.params`,
which needs no more), so ``ilmshade --help`` is fast. What a command does with
them — reading IN, checking OUT, streaming, errors, signals, progress — is in
:mod:`.pipeline`.
"""

from __future__ import annotations

import functools
from pathlib import Path

import click


def _compose(*decorators):
    def apply(fn):
        for decorator in reversed(decorators):
            fn = decorator(fn)
        return fn
    return apply


def _parse_creation_options(ctx, param, values):
    options = {}
    for item in values:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise click.BadParameter(f"expected NAME=VALUE, got {item!r}", ctx=ctx, param=param)
        options[name.strip().upper()] = value.strip()
    return options


input_argument = click.argument("input", metavar="IN", type=click.Path(path_type=Path))
output_argument = click.argument("output", metavar="OUT", type=click.Path(path_type=Path))

quiet_option = click.option("-q", "--quiet", is_flag=True, help="Print nothing but errors.")

terrain_options = _compose(
    click.option("-b", "--band", type=click.IntRange(min=1), default=None,
                 help="Band holding the heights (1-based); needed for multi-band rasters."),
    click.option("-z", "--zfactor", "z_factor", type=float, default=1.0, show_default=True,
                 help="Vertical exaggeration: heights are multiplied by it first."),
    click.option("-s", "--scale", type=float, default=None,
                 help="Ratio of vertical to horizontal units, as gdaldem's -s "
                      "(111120 for metres over degrees); replaces the per-row geographic conversion."),
    click.option("--cellsize", nargs=2, type=float, default=None, metavar="DY DX",
                 help="Cell size in height units, overriding the file's."),
    click.option("--height-range", nargs=2, type=float, default=None, metavar="MIN MAX",
                 help="Heights of gray 0 and gray max for PNG heightmaps (default 0..gray max)."),
)

light_options = _compose(
    click.option("-az", "--azimuth", type=float, default=315.0, show_default=True,
                 help="Light azimuth, degrees clockwise from north (up the raster)."),
    click.option("-alt", "--altitude", type=float, default=45.0, show_default=True,
                 help="Light altitude, degrees above the horizon (90 = overhead)."),
)

_ilm_option_list = _compose(
    click.option("-D", "--directions", type=int, default=8, show_default=True,
                 help="Directions looked along: 8 (with diagonals) or 4 are the paper's grid "
                      "directions; any other number gives evenly spaced azimuths sampled between "
                      "cells (16 or 32 remove the star around isolated peaks)."),
    click.option("-L", "--levels", default="5", show_default=True, metavar="L|L1,L2,...",
                 help="Steps looked out along each direction (≥ 1); several, e.g. 5,20,80, for a "
                      "multi-scale ILM (the mean of every scale's ILM) in which valleys of every "
                      "size read as deep."),
    click.option("--weights", default="uniform", show_default=True,
                 help="Level weights: uniform, linear, inverse, or L comma-separated "
                      "numbers summing to 1 (e.g. 0.4,0.3,0.2,0.1)."),
    click.option("--rule", type=click.Choice(["height", "angle"]), default="height",
                 show_default=True,
                 help="Which levels count: height (the paper: none lower than an earlier level) "
                      "or angle (the horizon rule: none below the horizon seen so far)."),
    click.option("--step", type=float, default=1.0, show_default=True,
                 help="Cells between levels along a ray (a diagonal step is one diagonal cell)."),
    click.option("--sampling", type=click.Choice(["auto", "every", "sparse"]), default="auto",
                 show_default=True,
                 help="Sample every level, or far levels sparsely (fast for large L, slightly "
                      "darker); auto: every level for one L, sparse for several."),
)


def ilm_options(fn):
    """The ILM's options, handed to the command as one :class:`~ilmshade.params.IlmParams`, ``ilm_params``.

    (:mod:`ilmshade.params` imports no numpy, so ``--help`` stays fast.)
    """
    from ..params import ILM_PARAMETERS, IlmParams

    @functools.wraps(fn)
    def collect(*args, **kwargs):
        kwargs["ilm_params"] = IlmParams(**{name: kwargs.pop(name) for name in ILM_PARAMETERS})
        return fn(*args, **kwargs)

    return _ilm_option_list(collect)


output_options = _compose(
    click.option("--overwrite", is_flag=True, help="Replace OUT if it exists."),
    click.option("--co", "creation_options", multiple=True, metavar="NAME=VALUE",
                 callback=_parse_creation_options,
                 help="GeoTIFF creation option (repeatable), e.g. --co COMPRESS=LZW."),
)


streaming_options = _compose(
    click.option("--chunks", type=click.IntRange(min=16), default=None, metavar="N",
                 help="Stream IN tile by tile: read N×N-cell windows with their halo and write each "
                      "finished one into OUT (a tiled GeoTIFF), so memory stays at a few tiles "
                      "whatever the raster's size. Default: only rasters too large to hold "
                      "comfortably in memory stream, in 2048-cell tiles (see `ilmshade info`)."),
    click.option("--cog", is_flag=True,
                 help="Write OUT as a Cloud-Optimized GeoTIFF with overviews (streams)."),
    click.option("--scheduler", default=None, metavar="ADDRESS|local:N",
                 help="Run the tiles on a dask.distributed cluster (streams): a scheduler address "
                      "(tcp://HOST:8786) whose workers can read IN at the same path, or local:N "
                      "for N worker processes on this machine."),
)


def output_type_option(default: str):
    """``--output-type byte|float32`` with the command's default."""
    return click.option("--output-type", type=click.Choice(["byte", "float32"]), default=default,
                        show_default=True,
                        help="GeoTIFF data type: Byte 1..255 with 0 = nodata (as gdaldem), or float32 0..1.")
