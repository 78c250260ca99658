"""``ilmshade demo``: the paper's figures on the built-in terrains, no input needed."""

from __future__ import annotations

from pathlib import Path

import click

from .options import quiet_option, reports_errors, say

#: Output files per terrain: figure number → file name suffix.
FIGURES = {1: "fig1_lambert_vs_ilm", 3: "fig3_heightmap_vs_ilm", 5: "fig5_profile"}


@click.command("demo")
@click.argument("outdir", metavar="[OUTDIR]", required=False, default="ilmshade-demo",
                type=click.Path(file_okay=False, path_type=Path))
@click.option("--size", type=click.IntRange(min=8), default=200, show_default=True,
              help="Side of the procedural terrain, in cells (200 = the paper's 40,000 points).")
@click.option("--seed", type=int, default=None, help="Seed of the procedural terrain (default: fixed).")
@click.option("-az", "--azimuth", type=float, default=315.0, show_default=True,
              help="Light azimuth, degrees clockwise from north.")
@click.option("-alt", "--altitude", type=float, default=90.0, show_default=True,
              help="Light altitude; 90 is the paper's light from above.")
@click.option("--overwrite", is_flag=True, help="Replace figures left by an earlier run.")
@quiet_option
@reports_errors
def demo(outdir, size, seed, azimuth, altitude, overwrite, quiet):
    """Write the paper's figures for the default terrains into OUTDIR (default ./ilmshade-demo).

    Two terrains: a seeded procedural "mountains and valleys" heightmap of
    200×200 like the paper's, and the real USGS DEM of the Jacksboro fault
    that matplotlib ships. For each: figure 1 (Lambert beside Lambert × ILM),
    figure 3 (heightmap beside ILM) and figure 5 (one row's height, ILM,
    Lambert and Lambert × ILM against position), with D = 8, L = 5 and
    uniform weights, the paper's settings.

    \b
    Example:
      ilmshade demo out/ --size 400 --seed 3
    """
    import numpy as np

    from .. import figures
    from ..datasets import DEFAULT_SEED, jacksboro_dem, mountains_and_valleys
    from ..ilm import intensity_level_map
    from ..io import check_output_path
    from ..lighting import combine, lambert

    terrains = {
        "mountains": lambda: mountains_and_valleys(size, DEFAULT_SEED if seed is None else seed),
        "jacksboro": jacksboro_dem,
    }
    planned = {(name, n): outdir / f"{name}_{suffix}.png"
               for name in terrains for n, suffix in FIGURES.items()}
    outdir.mkdir(parents=True, exist_ok=True)
    for path in planned.values():  # refuse before drawing anything
        check_output_path(path, overwrite=overwrite)

    light = f"light azimuth {azimuth:g}°, altitude {altitude:g}°"
    for name, make in terrains.items():
        hm = make()
        ilm = intensity_level_map(hm, 8, 5, "uniform")
        lam = lambert(hm, azimuth, altitude)
        shaded = combine(lam, ilm)
        figures.figure_lambert_vs_ilm(hm, lam, shaded, planned[name, 1], light=light, overwrite=overwrite)
        figures.figure_heightmap_vs_ilm(hm, ilm, planned[name, 3], params="D = 8, L = 5, uniform",
                                        overwrite=overwrite)
        row = figures.profile_row(ilm)
        figures.figure_profile(hm, row, ilm, lam, shaded, planned[name, 5], overwrite=overwrite)
        darkest = ilm <= np.nanquantile(ilm, 0.1)
        say(quiet, f"{hm.source}: ILM {np.nanmin(ilm):.2f}..1, exactly 1 (nothing higher within "
                   f"reach) on {100 * np.mean(ilm == 1):.1f}% of the cells; in the darkest tenth "
                   f"brightness falls from {np.nanmean(lam[darkest]):.2f} (Lambert) to "
                   f"{np.nanmean(shaded[darkest]):.2f} (Lambert × ILM)")
        for n in FIGURES:
            say(quiet, f"  figure {n}: {planned[name, n]}")
