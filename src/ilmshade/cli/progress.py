"""How a command shows the progress of its phases: a bar, ``Progress:`` lines, JSON objects, or nothing.

One :class:`RunProgress` per command run (:func:`.pipeline.reports_errors`
installs it with :func:`ilmshade.progress.reporting_to`), in the mode of
``--progress``:

- ``auto`` (the default): a bar per phase on a terminal once the run has
  taken :data:`BAR_AFTER_S`; where stderr is not a terminal,
  ``Progress: Writing 40% (2 of 5)`` lines once the run has taken
  :data:`LOG_EVERY_S`, at every tenth of a phase done or every
  :data:`LOG_EVERY_S`, and at each phase's end; nothing with ``-q``.
- ``json``: one JSON object a line on stderr, ``{"phase": "ilm", "done": 40,
  "total": 400}``, from the start, at each percent done and at each phase's
  end (``done == total``), for programs that run the command (``-q`` does not
  silence them: asked for by name, they are the output such a program reads).
  Other stderr lines stay plain text.
- ``none``: nothing.

Only click and the standard library are imported here.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import click

#: The modes of ``--progress``.
MODES = ("auto", "json", "none")

#: The phases the commands report, by the name JSON gives, with the label a bar or line shows.
PHASES = {
    "reading": "Reading",
    "statistics": "Height range",
    "histogram": "Contrast histogram",
    "ilm": "ILM",
    "shading": "Shading",
    "horizons": "Horizons",
    "tiles": "Tiles",
    "writing": "Writing",
    "overviews": "Overviews",
    "cog": "Cloud-Optimized GeoTIFF",
    "verifying": "Verifying",
    "rendering": "Rendering",
    "cues": "Depth cues",
}

#: Where stderr is not a terminal, progress lines start once a run has taken this many seconds,
#: then come at every tenth of a phase done or this often. ``ILMSHADE_PROGRESS_AFTER_S`` replaces
#: it (``0``: from the start, as tests comparing the lines use).
LOG_EVERY_S = 5.0


#: On a terminal, bars start once a run has taken this many seconds (shorter runs would only flicker);
#: ``ILMSHADE_PROGRESS_AFTER_S`` replaces it too.
BAR_AFTER_S = 1.0


def lines_after_s(default: float = LOG_EVERY_S) -> float:
    """``default``, or ``ILMSHADE_PROGRESS_AFTER_S`` where it is set to a number ≥ 0."""
    given = os.environ.get("ILMSHADE_PROGRESS_AFTER_S", "").strip()
    try:
        value = float(given)
    except ValueError:
        return default
    return value if value >= 0 else default


def resolve_mode(asked: str, quiet: bool, *, terminal: bool | None = None) -> str:
    """What is shown: ``"bar"``, ``"lines"``, ``"json"`` or ``"none"``, for ``--progress asked`` and ``-q``.

    Examples
    --------
    >>> resolve_mode("auto", False, terminal=False), resolve_mode("auto", True), resolve_mode("json", True)
    ('lines', 'none', 'json')
    """
    if asked not in MODES:
        raise ValueError(f"--progress must be one of {', '.join(MODES)}; got {asked!r}")
    if asked == "json":
        return "json"
    if asked == "none" or quiet:
        return "none"
    if terminal is None:
        terminal = sys.stderr.isatty()
    return "bar" if terminal else "lines"


def progress_lines(label: str, clock=time.monotonic, since: float | None = None):
    """``callback(done, total)`` writing ``Progress: ILM 40% (160 of 400)`` lines.

    Nothing until :func:`lines_after_s` seconds after ``since`` (default: now);
    then a line at every tenth done, or every :data:`LOG_EVERY_S` seconds,
    whichever comes first, and the end (``done == total``).
    """
    after = lines_after_s()
    started = clock() if since is None else since
    last = {"at": clock(), "tenth": -1}

    def update(done: int, total: int) -> None:
        now = clock()
        if total <= 0 or now - started < after:
            return
        tenth = 10 * done // total
        if tenth > last["tenth"] or now - last["at"] >= LOG_EVERY_S:
            click.echo(f"Progress: {label} {100 * done / total:.0f}% ({done:,} of {total:,})", err=True)
            last.update(at=now, tenth=tenth)

    return update


def json_lines(name: str):
    """``callback(done, total)`` writing ``{"phase": name, "done": d, "total": t}`` at each percent and the end."""
    last = {"percent": -1, "ended": False}

    def update(done: int, total: int) -> None:
        done, total = int(done), int(total)
        percent = 100 * done // total if total > 0 else 100
        ended = done >= total
        if (percent > last["percent"] and not ended) or (ended and not last["ended"]):
            click.echo(json.dumps({"phase": name, "done": done, "total": total}), err=True)
            last.update(percent=percent, ended=ended)

    return update


class RunProgress:
    """The progress of one run's phases, shown in one mode (:func:`resolve_mode`).

    :meth:`phase` starts a phase (ending the one before: a bar is closed);
    :meth:`finish` ends the last, before the result line.
    """

    def __init__(self, mode: str, clock: Callable[[], float] = time.monotonic):
        if mode not in ("bar", "lines", "json", "none"):
            raise ValueError(f"progress mode must be bar, lines, json or none; got {mode!r}")
        self.mode = mode
        self.clock = clock
        self.started = clock()
        self._bar: tuple[Callable[[int, int], None], Any] | None = None  # (its update, the click bar)
        #: Labels of this run's phases where they differ from :data:`PHASES` (e.g. ``"Shading tiles"``).
        self.labels: dict[str, str] = {}

    def phase(self, name: str, label: str | None = None):
        """The ``callback(done, total)`` of phase ``name`` (shown as ``label``, default :data:`PHASES`'s), or None."""
        self.finish()
        label = label or self.labels.get(name) or PHASES.get(name, name)
        if self.mode == "none":
            return None
        if self.mode == "json":
            return json_lines(name)
        if self.mode == "lines":
            return progress_lines(label, clock=self.clock, since=self.started)
        return self._bar_update(label)

    def _bar_update(self, label: str):
        shown = 0
        after = lines_after_s(BAR_AFTER_S)

        def update(done: int, total: int) -> None:
            nonlocal shown
            if self._bar is None or self._bar[0] is not update:
                if self.clock() - self.started < after:
                    return  # the run is still short: no bar yet
                self.finish()
                bar = click.progressbar(length=max(int(total), 1), label=label, file=sys.stderr)
                bar.__enter__()
                self._bar = (update, bar)
            self._bar[1].update(done - shown)
            shown = done

        return update

    def seconds_until_shown(self) -> float | None:
        """How long until bars or lines start showing (0: they do now); None where time plays no part."""
        if self.mode not in ("bar", "lines"):
            return None
        after = lines_after_s(BAR_AFTER_S if self.mode == "bar" else LOG_EVERY_S)
        return max(0.0, after - (self.clock() - self.started))

    def finish(self) -> None:
        """End the phase shown (a bar gets its last line)."""
        if self._bar is not None:
            bar, self._bar = self._bar[1], None
            bar.__exit__(None, None, None)
