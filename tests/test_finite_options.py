"""Every float option of every command refuses NaN and ±inf before any work: one line, exit 2 (issue 21)."""

from __future__ import annotations

import click
import pytest
from click.testing import CliRunner

from ilmshade.cli import COMMANDS, main
from ilmshade.cli.options import FiniteFloat


def _float_options():
    """``(command, option, nargs)`` for every option of a float type, found in the commands themselves."""
    found = []
    for name in sorted(COMMANDS):
        command = main.get_command(None, name)
        for param in command.params:
            if isinstance(param, click.Option) and isinstance(param.type, click.FloatRange | type(click.FLOAT)):
                found.append((name, param.opts[-1], param.nargs))
    return found


FLOAT_OPTIONS = _float_options()


def test_every_float_option_is_finite():
    # click's own float types take "nan"; every float option is a FiniteFloat
    assert FLOAT_OPTIONS, "no float option found"
    for name in sorted(COMMANDS):
        for param in main.get_command(None, name).params:
            if isinstance(param, click.Option) and isinstance(param.type, (click.FloatRange, type(click.FLOAT))):
                assert isinstance(param.type, FiniteFloat), (name, param.opts)


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
@pytest.mark.parametrize("command, option, nargs", FLOAT_OPTIONS, ids=[f"{c}{o}" for c, o, _ in FLOAT_OPTIONS])
def test_nan_and_inf_are_refused_at_once(tmp_path, command, option, nargs, bad):
    values = [bad] + ["1"] * (nargs - 1)
    args = [command, str(tmp_path / "in.tif")]
    if command not in ("info", "view", "compare", "demo", "bench"):
        args.append(str(tmp_path / "out.tif"))
    if command == "compare":
        args.append(str(tmp_path / "outdir"))
    result = CliRunner().invoke(main, [*args, option, *values])
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert sum(line.startswith("Error:") for line in lines) == 1, result.output
    assert "not a finite number" in result.output and "Traceback" not in result.output
    assert not list(tmp_path.iterdir())  # nothing written


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help_shows_a_range_only_where_an_option_has_one(command):
    # an unbounded FiniteFloat is a FloatRange to click, which would print "x<=None"
    result = CliRunner().invoke(main, [command, "--help"])
    assert result.exit_code == 0, result.output
    assert "None" not in result.output.replace("--no-", "")
