"""The ``ilmshade`` command line: one module per command, shared options in :mod:`.options`."""

from __future__ import annotations

from . import process  # noqa: F401  (first: its environment defaults must precede numpy)

import click

from .. import __version__
from .bench import bench
from .compare import compare
from .demo import demo
from .hillshade import hillshade
from .ilm import ilm
from .info import info
from .orbit import orbit
from .render import render
from .shade import shade
from .view import view


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, prog_name="ilmshade")
def main():
    """Terrain shading that shows depth: Lambert × Intensity Level Map.

    \b
    The three things done most:
      ilmshade shade dem.tif shaded.tif           # the main job: Lambert × ILM
      ilmshade ilm dem.tif ilm.tif -D 8 -L 10     # the ILM alone, stored with the terrain
      ilmshade demo                               # the paper's figures, no input needed
    """


for command in (shade, ilm, hillshade, info, demo, compare, render, orbit, view, bench):
    main.add_command(command)
