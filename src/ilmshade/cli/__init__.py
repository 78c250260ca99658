"""The ``ilmshade`` command line: one module per command.

The options the commands share are registered in :mod:`.options`; what every command does
around its work (errors, signals, progress, reading IN, checking OUT, streaming) is :mod:`.pipeline`.
"""

from __future__ import annotations

# isort: off
from . import process  # noqa: F401  (first: its environment defaults must precede numpy)
# isort: on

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

#: Exit status of a command-line usage error (unknown option, bad value); other errors exit 1.
USAGE_EXIT_STATUS = 2


class _OneLineUsageError(click.ClickException):
    """A usage error shown as one line, ``Error: MESSAGE (see 'ilmshade CMD --help')``."""

    exit_code = USAGE_EXIT_STATUS


class _Commands(click.Group):
    """The ``ilmshade`` group: click's usage errors become one line (docs/cli.md, Errors).

    click prints a usage error in three lines (usage, a hint, the error);
    every other error of ilmshade is one ``Error:`` line, so these are too.
    """

    @staticmethod
    def _one_line(err: click.UsageError) -> _OneLineUsageError:
        where = err.ctx.command_path if err.ctx is not None else "ilmshade"
        message = " ".join(err.format_message().split()).rstrip(".")
        return _OneLineUsageError(f"{message} (see '{where} --help')")

    def make_context(self, *args, **kwargs):
        try:
            return super().make_context(*args, **kwargs)
        except click.exceptions.NoArgsIsHelpError:
            raise  # plain ``ilmshade``: the help itself
        except click.UsageError as err:
            raise self._one_line(err) from None

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except click.UsageError as err:
            raise self._one_line(err) from None


@click.group(cls=_Commands,
             context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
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
