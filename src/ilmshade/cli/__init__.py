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

#: The commands, and the module of each (``cli/<module>.py`` defines the command of that name). A
#: module is imported when its command runs, or for ``--help``: a run pays for its own command only.
COMMANDS = {"shade": "shade", "ilm": "ilm", "hillshade": "hillshade", "svf": "horizon", "openness": "horizon",
            "info": "info", "demo": "demo", "compare": "compare", "render": "render", "orbit": "orbit",
            "view": "view", "export": "export", "bench": "bench"}

#: Exit status of a command-line usage error (unknown option, bad value); other errors exit 1.
USAGE_EXIT_STATUS = 2


class _OneLineUsageError(click.ClickException):
    """A usage error shown as one line, ``Error: MESSAGE (see 'ilmshade CMD --help')``."""

    exit_code = USAGE_EXIT_STATUS


#: What ilmshade offers for gdaldem's single-dash options it does not take by that name.
GDALDEM_EQUIVALENTS = {
    "-of": "ilm, shade and hillshade take -of/--format DRIVER; elsewhere OUT's extension picks the format",
    "-co": "ilm, shade and hillshade take -co/--co NAME=VALUE",
    "-scale": "ilmshade has -s/--scale",
    "-xscale": "ilmshade has --cellsize DY DX (or -s/--scale)",
    "-yscale": "ilmshade has --cellsize DY DX (or -s/--scale)",
    "-azimuth": "ilmshade has -az/--azimuth",
    "-altitude": "ilmshade has -alt/--altitude",
    "-band": "ilmshade has -b/--band",
    "-quiet": "ilmshade has -q/--quiet",
    "-compute_edges": "ilmshade hillshade and shade compute edges by default (--edges compute|nodata)",
    "-multidirectional": "ilmshade hillshade and shade take it",
    "-combined": "ilmshade hillshade and shade take it",
    "-igor": "ilmshade hillshade and shade take it",
    "-alg": "ilmshade hillshade and shade take -alg Horn|ZevenbergenThorne",
}


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _takes(param: click.Parameter) -> int:
    """How many values follow an option on the command line (0 for flags and counts)."""
    return 0 if getattr(param, "is_flag", False) or getattr(param, "count", False) else param.nargs


def _accepts(param: click.Parameter, value: str, ctx: click.Context) -> bool:
    """Whether ``value``, attached to a short option (``-z2``), is a value it takes."""
    try:
        param.type.convert(value, param, ctx)
    except click.BadParameter:
        return False
    return True


def unknown_single_dash_option(command: click.Command, ctx: click.Context, args: list[str]) -> str | None:
    """The first ``-word`` in ``args`` that is none of ``command``'s options, whole (gdaldem's style).

    click reads an unknown ``-compute_edges`` as the short options ``-c -o …``
    (or ``-zero_for_flat`` as ``-z`` with the value ``ero_for_flat``) and names
    one letter; this finds the word the user typed. Values of options, negative
    numbers, clusters of short flags (``-qb 2``) and attached values (``-z2``)
    are not option names; nothing after ``--`` is looked at.
    """
    takes: dict[str, click.Parameter] = {}
    for param in command.get_params(ctx):
        if isinstance(param, click.Option):
            for name in (*param.opts, *param.secondary_opts):
                takes[name] = param
    index = 0
    while index < len(args):
        token = args[index]
        index += 1
        if token == "--":
            return None
        if not token.startswith("-") or len(token) < 2 or _is_number(token):
            continue
        name, attached = token.split("=", 1)[0], "=" in token
        if name in takes:
            index += 0 if attached else _takes(takes[name])
            continue
        if token.startswith("--") or len(token) == 2:
            return None  # click names these itself
        for position, letter in enumerate(token[1:], start=1):
            short = takes.get("-" + letter)
            if short is None:
                return name
            if _takes(short):
                rest = token[position + 1:]
                if rest and not _accepts(short, rest, ctx):
                    return name
                if not rest:
                    index += _takes(short)
                break
    return None


class _Commands(click.Group):
    """The ``ilmshade`` group: click's usage errors become one line (docs/cli.md, Errors).

    click prints a usage error in three lines (usage, a hint, the error);
    every other error of ilmshade is one ``Error:`` line, so these are too.
    An unknown gdaldem-style ``-word`` option is named whole, with what
    ilmshade offers instead where it has an equivalent (:data:`GDALDEM_EQUIVALENTS`).
    """

    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        if name not in COMMANDS:
            return None
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{COMMANDS[name]}"), name)

    @property
    def commands(self):
        """Every command, by name (all imported: for tools that walk the group)."""
        return {name: self.get_command(None, name) for name in COMMANDS}

    @commands.setter
    def commands(self, value):
        if value:
            raise TypeError("the ilmshade commands are listed in COMMANDS")

    def resolve_command(self, ctx, args):
        name, command, rest = super().resolve_command(ctx, args)
        if command is not None and not ctx.resilient_parsing:
            unknown = unknown_single_dash_option(command, ctx, rest)
            if unknown is not None:
                hint = GDALDEM_EQUIVALENTS.get(unknown)
                message = f"No such option '{unknown}'" + (f"; {hint}" if hint else "")
                raise _OneLineUsageError(f"{message} (see '{ctx.command_path} {name} --help')")
        return name, command, rest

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


def run() -> None:
    """The ``ilmshade`` script (and ``python -m ilmshade``): :func:`main`, and an exit no late signal spoils.

    Once a command has done all its work (outputs published, result lines
    printed), what is left is the interpreter's exit, which may wait for
    worker threads; a Ctrl-C or SIGTERM arriving then has nothing to stop,
    and Python would print it as an ignored ``KeyboardInterrupt`` traceback
    and exit 0. From that moment the process ignores both
    (``pipeline.IGNORE_LATE_SIGNALS``): the run ends as it finished. Before
    it a signal interrupts the run as usual (exit 130 or 143, with the line
    that says what was written).
    """
    from . import pipeline

    pipeline.IGNORE_LATE_SIGNALS = True
    hide_scipy_from_numba()
    try:
        main(prog_name="ilmshade")
    except SystemExit as done:
        exit_now(done.code)
    exit_now(0)


def exit_now(code) -> None:
    """End the script's process with ``code`` as ``sys.exit`` would, without the interpreter's teardown.

    Every output is written and closed by then, the result lines printed;
    the exit handlers run (:mod:`atexit`), the standard streams are flushed,
    and the process ends (:func:`os._exit`). Python's own teardown, freeing
    every module's objects one by one, took 0.2–0.3 s once numba had loaded
    a kernel (its typing tables), a sixth of a large ``hillshade``'s time,
    and did nothing a finished run needs.
    """
    import atexit
    import os
    import sys

    if code is None:
        code = 0
    elif not isinstance(code, int):  # sys.exit("message"): the message on stderr, status 1
        print(code, file=sys.stderr)
        code = 1
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (| head): nothing more can be said there
            pass
    os._exit(code)


def hide_scipy_from_numba() -> None:
    """Hide scipy from numba's BLAS check until the kernels load numba (the script's first step).

    numba checks whether scipy's BLAS is there when it lays out its numpy
    functions (``numba.np.arraymath``, for ``np.dot`` and ``np.linalg`` in
    compiled code, which no kernel here calls); with scipy installed that
    imports ``scipy.linalg``, 0.1 s of every command's start, a quarter of
    loading the kernels. The script's process compiles nothing but the
    kernels, so ``import scipy`` fails in it until the kernels' JIT module
    (:mod:`ilmshade.kernels.jit`, which every compiled kernel imports) has
    loaded numba, and works as usual from then on. A library user's process,
    which may compile its own ``np.dot``, is left as it is.
    """
    import sys

    if "scipy" not in sys.modules and "numba" not in sys.modules:
        sys.modules["scipy"] = None  # type: ignore[assignment]  # "import scipy" raises ImportError
