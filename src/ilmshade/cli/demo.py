"""``ilmshade demo``: the paper's figures on the built-in terrains, no input needed."""

from __future__ import annotations

from pathlib import Path

import click

from .options import contrast_option, light_angle_options, quiet_option, strength_option
from .pipeline import reports_errors, say

#: Output files per terrain: figure number → file name suffix.
FIGURES = {1: "fig1_lambert_vs_ilm", 3: "fig3_heightmap_vs_ilm", 5: "fig5_profile"}

#: Figure 4 (with --3d), for the procedural terrain only: file name suffix and panel size.
FIGURE_4 = "fig4_3d_lambert_vs_ilm"
FIGURE_4_SIZE = (640, 480)


@click.command("demo")
@click.argument("outdir", metavar="[OUTDIR]", required=False, default="ilmshade-demo",
                type=click.Path(file_okay=False, path_type=Path))
@click.option("--size", type=click.IntRange(min=8), default=200, show_default=True,
              help="Side of the procedural terrain, in cells (200 = the paper's 40,000 points).")
@click.option("--seed", type=int, default=None, help="Seed of the procedural terrain (default: fixed).")
@light_angle_options("Light altitude; 90 is the paper's light from above.",
                     "Light azimuth, degrees clockwise from north.")
@contrast_option("auto")
@strength_option
@click.option("--3d", "with_3d", is_flag=True,
              help="Also figure 4 for the procedural terrain: the same 3-D view without and with "
                   "the ILM (rendered headless through EGL, as `ilmshade render --compare`).")
@click.option("--overwrite", is_flag=True, help="Replace figures left by an earlier run.")
@quiet_option
@reports_errors
def demo(outdir, size, seed, light, contrast, strength, with_3d, overwrite, quiet):
    """Write the paper's figures for the default terrains into OUTDIR (default ./ilmshade-demo).

    Two terrains: a seeded procedural "mountains and valleys" heightmap of
    200×200 like the paper's, and the real USGS DEM of the Jacksboro fault
    that matplotlib ships. For each: figure 1 (Lambert beside Lambert × ILM),
    figure 3 (heightmap beside ILM) and figure 5 (one row's height, ILM,
    Lambert and Lambert × ILM against position), with D = 8, L = 5 and
    uniform weights, the paper's settings; its darkening is stretched over
    each terrain's own range (--contrast auto; --contrast none is the paper's
    Lambert × ILM exactly). With --3d, also figure 4 for the procedural
    terrain: a perspective view without and with the ILM.

    \b
    Examples:
      ilmshade demo out/ --size 400 --seed 3
      ilmshade demo out/ --3d
    """
    from ..datasets import DEFAULT_SEED, jacksboro_dem, mountains_and_valleys
    from ..io import check_output_path
    from ..io.atomic import output_group

    terrains = {
        "mountains": lambda: mountains_and_valleys(size, DEFAULT_SEED if seed is None else seed),
        "jacksboro": jacksboro_dem,
    }
    planned = {(name, n): outdir / f"{name}_{suffix}.png"
               for name in terrains for n, suffix in FIGURES.items()}
    if with_3d:
        planned["mountains", 4] = outdir / f"mountains_{FIGURE_4}.png"
    outdir.mkdir(parents=True, exist_ok=True)
    for path in planned.values():  # refuse before drawing anything
        check_output_path(path, overwrite=overwrite)
    if with_3d:
        from ..render3d.offscreen import create_context

        create_context().release()  # no EGL: say so before drawing anything

    from ..contrast import default_strength
    strength = default_strength(contrast) if strength is None else strength
    lines = []  # printed once every figure is written: all of them, or none (output_group)
    with output_group():
        _draw(terrains, planned, light, contrast, strength, overwrite, lines)
    for line in lines:
        say(quiet, line)


def _draw(terrains, planned, light, contrast, strength, overwrite, lines):
    """Every figure of :func:`demo` in ``light`` (a :class:`~ilmshade.light.Light`); the result lines are
    added to ``lines``."""
    import numpy as np

    from .. import figures
    from ..contrast import describe_contrast, resolve_contrast
    from ..ilm import intensity_level_map
    from ..lighting import combine, lambert

    for name, make in terrains.items():
        hm = make()
        ilm = intensity_level_map(hm, 8, 5, "uniform")
        lam = lambert(hm, light.azimuth, light.altitude)
        stretch = resolve_contrast(contrast, ilm)
        shaded = combine(lam, ilm, strength, stretch or "none")
        darkening = describe_contrast(stretch, contrast, strength)
        figures.figure_lambert_vs_ilm(hm, lam, shaded, planned[name, 1], light=f"{light.describe()}; {darkening}",
                                      overwrite=overwrite)
        figures.figure_heightmap_vs_ilm(hm, ilm, planned[name, 3], params="D = 8, L = 5, uniform",
                                        overwrite=overwrite)
        row = figures.profile_row(ilm)
        figures.figure_profile(hm, row, ilm, lam, shaded, planned[name, 5], overwrite=overwrite)
        darkest = ilm <= np.nanquantile(ilm, 0.1)
        lines.append(f"{hm.source}: ILM {np.nanmin(ilm):.2f}..1, exactly 1 (nothing higher within "
                   f"reach) on {100 * np.mean(ilm == 1):.1f}% of the cells; in the darkest tenth "
                   f"brightness falls from {np.nanmean(lam[darkest]):.2f} (Lambert) to "
                   f"{np.nanmean(shaded[darkest]):.2f} (Lambert × ILM; {darkening})")
        if (name, 4) in planned:
            _figure_4(hm, ilm, planned[name, 4], light, stretch, strength, overwrite)
        for n in sorted(n for (terrain, n) in planned if terrain == name):
            lines.append(f"  figure {n}: {planned[name, n]}")


def _figure_4(hm, ilm, path, light, stretch, strength, overwrite):
    """Figure 4: the terrain in 3-D from the south, without and with the ILM, in ``light``."""
    from ..render3d.figure import figure_render_compare
    from ..render3d.lod import terrain_geometry
    from ..render3d.offscreen import OffscreenRenderer
    from ..render3d.scene import Shading

    with OffscreenRenderer(terrain_geometry(hm, ilm, viewport=FIGURE_4_SIZE), FIGURE_4_SIZE) as renderer:
        camera = renderer.default_camera()
        plain = renderer.render(camera, Shading(light, ilm=False))
        deep = renderer.render(camera, Shading(light, ilm=True, strength=strength, contrast=stretch))
    caption = (f"camera from the south, {camera.elevation:g}° up; {light.describe()}; "
               f"ILM D = 8, L = 5, uniform")
    figure_render_compare(plain, deep, path, title=hm.source, caption=caption, overwrite=overwrite)
