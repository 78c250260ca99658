"""``ilmshade compare``: the depth cues side by side, each scored on "dark means deep"."""

from __future__ import annotations

import os
from pathlib import Path

import click

from .options import input_argument, light_angle_options, quiet_option, read_options
from .pipeline import prepare_output, progress_bar, read_input, reports_errors, say

#: What every run writes into OUTDIR besides one PNG per panel.
REPORTS = ("contact_sheet.png", "scores.md", "scores.csv")

#: Extensions of those files and their formats, for the checks before any work.
FORMATS = {".png": "PNG", ".md": "Markdown", ".csv": "CSV"}


def _parse_scales(ctx, param, value):
    if value is None:
        return None
    try:
        scales = tuple(int(part) for part in value.split(","))
    except ValueError:
        raise click.BadParameter(f"expected whole numbers separated by commas, e.g. 5,20,80; "
                                 f"got {value!r}", ctx=ctx, param=param) from None
    return scales


def planned_outputs(outdir: Path, keys) -> list[Path]:
    """Every file a run writes into OUTDIR: one PNG per panel, then the contact sheet and scores."""
    return [outdir / f"{key}.png" for key in keys] + [outdir / name for name in REPORTS]


def prepare_outdir(input_path: Path, outdir: Path, outputs, overwrite: bool) -> None:
    """Check OUTDIR before any work: a folder (or one that can be made) and nothing to clobber."""
    from ..errors import OutputError

    if outdir.exists():
        if not outdir.is_dir():
            raise OutputError(f"{outdir} is a file, not a folder; give a folder for the outputs")
        for path in outputs:
            prepare_output(input_path, path, overwrite, formats=FORMATS)
        return
    parent = outdir.parent
    if not parent.is_dir():
        raise OutputError(f"output folder {parent} does not exist; create it first "
                          f"(only {outdir.name} itself is created)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot create {outdir}: folder {parent} is not writable")


@click.command("compare")
@input_argument
@click.argument("outdir", metavar="OUTDIR", type=click.Path(path_type=Path))
@light_angle_options("Light altitude, degrees above the horizon. The default, overhead, lights every "
                     "slope alike whatever way it faces, so the score measures the depth cue and "
                     "not the aspect.")
@click.option("-D", "--directions", type=int, default=8, show_default=True,
              help="Directions of the paper's ILM, the horizon-rule and multi-scale ILMs, the "
                   "sky-view factor and openness (8 or 4 are the paper's grid directions).")
@click.option("-L", "--levels", type=int, default=5, show_default=True,
              help="Steps the ILMs look out, and the radius of the sky-view factor and openness.")
@click.option("--sectors", type=int, default=32, show_default=True,
              help="Directions of the angle-sector ILM (evenly spaced, sampled between cells).")
@click.option("--scales", callback=_parse_scales, default=None, metavar="L1,L2,...",
              help="Scales of the multi-scale ILM.  [default: L,4L,16L]")
@click.option("--reach", type=int, default=None, metavar="CELLS",
              help="The score compares each cell's height with the mean height within this many "
                   "cells.  [default: L]")
@read_options
@click.option("--overwrite", is_flag=True, help="Replace files left in OUTDIR by an earlier run.")
@quiet_option
@reports_errors
def compare(input, outdir, light, directions, levels, sectors, scales, reach, read, overwrite, quiet):
    """Shade IN with every depth cue and score how well dark means deep, into OUTDIR.

    Seven panels, each Lambert times one depth cue: Lambert alone, the
    paper's ILM (D, L, height rule), the ILM in --sectors angle sectors, the
    ILM with the horizon rule, the multi-scale ILM (--scales), the sky-view
    factor and positive openness (radius L). A panel's score is the Spearman
    rank correlation between its brightness and each cell's height minus
    the mean height within --reach cells: positive when darker cells lie
    deeper than their surroundings, about 0 for Lambert alone under the
    overhead light.

    OUTDIR (created if missing; its parent must exist) receives one 8-bit
    PNG per panel (lambert.png, ilm.png, sectors.png, angle.png,
    multiscale.png, svf.png, openness.png), contact_sheet.png with every
    panel and its score, and the scores as scores.md and scores.csv; the
    table is printed too. Nothing else in OUTDIR is touched.

    \b
    Examples:
      ilmshade compare dem.tif compare/
      ilmshade compare dem.tif compare/ -L 10 --sectors 16 --scales 10,40 --overwrite
      ilmshade compare heightmap.png out/ --height-range 0 1200 --cellsize 30 30 -alt 60
    """
    from .. import compare as cues_module
    from ..io import write_raster
    from ..io.atomic import atomic_output, created_folder, output_group

    cues = cues_module.comparison_cues(directions=directions, levels=levels, sectors=sectors,
                                       scales=scales)
    if reach is None:
        reach = levels
    elif reach < 1:
        raise ValueError(f"reach must be at least 1 cell; got {reach}")
    outputs = planned_outputs(outdir, [cue.key for cue in cues])
    prepare_outdir(input, outdir, outputs, overwrite)

    hm = read_input(input, read)
    with progress_bar("cues", quiet) as progress:
        results = cues_module.compare_cues(hm, azimuth=light.azimuth, altitude=light.altitude,
                                           z_factor=light.z_factor, directions=directions, levels=levels,
                                           sectors=sectors, scales=scales, reach=reach,
                                           progress=progress)
    sheet, table_path, csv_path = outputs[len(results):]
    aspect = float(hm.dy.mean() / hm.dx.mean())
    phrase = light.describe()  # light azimuth 315°, altitude 90°
    caption = (f"{phrase}; score: Spearman correlation between brightness and height minus the "
               f"mean height within {reach} cells (positive: dark means deep)")
    table = cues_module.scores_table(results)
    with created_folder(outdir), output_group():  # every file, or none
        for result, path in zip(results, outputs):
            write_raster(path, result.image, like=hm, kind="intensity", overwrite=overwrite, world_file=False)
        cues_module.contact_sheet(results, sheet, title=f"Depth cues — {hm.source}", caption=caption,
                                  aspect=aspect, overwrite=overwrite)
        with atomic_output(table_path, overwrite=overwrite) as tmp:
            tmp.write_text(f"Depth cues of {hm.source}, {hm.shape[0]}×{hm.shape[1]} cells; {phrase}; "
                           f"score reach {reach} cells.\n\n{table}\n", encoding="utf-8")
        with atomic_output(csv_path, overwrite=overwrite) as tmp:
            tmp.write_text(cues_module.scores_csv(results), encoding="utf-8")
    say(quiet, table)
    say(quiet, f"wrote {len(outputs)} files to {outdir}: the panels, {sheet.name}, "
               f"{table_path.name} and {csv_path.name}")
