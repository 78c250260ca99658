"""``ilmshade view``: the interactive desktop viewer (moderngl-window, ``pip install 'ilmshade[viewer]'``)."""

from __future__ import annotations

from dataclasses import replace

import click

from .options import (
    contrast_option,
    ilm_options,
    input_argument,
    look_option_for,
    quiet_option,
    strength_option,
)
from .pipeline import check_ilm_parameters, describe_ilm, read_input, reports_errors, say
from .scene_options import (
    LOD_CHOICE,
    drape_option,
    read_drape_colors,
    scene_light_angle_options,
    scene_terrain_options,
    terrain_ilm,
)

# The key list is written out here (not imported) so that ``--help`` stays fast; a test holds
# it equal to ilmshade.render3d.viewer.KEYS.
_HELP = """Open IN in an interactive 3-D window, lit with Lambert × ILM.

\b
Mouse:
  left drag     orbit around the terrain
  right drag    pan (also middle drag, or shift + left drag)
  wheel         zoom
\b
Keys:
  I   switch the ILM on / off (Lambert × ILM vs Lambert alone)
  ←   turn the light 15° anticlockwise (azimuth − 15°)
  →   turn the light 15° clockwise (azimuth + 15°)
  ↑   raise the light 5° (altitude + 5°, at most 90° = overhead)
  ↓   lower the light 5° (altitude − 5°)
  Z   more vertical exaggeration (z_factor × 1.25; mesh and ILM recomputed)
  X   less vertical exaggeration (z_factor ÷ 1.25; mesh and ILM recomputed)
  D   ILM directions D: 4 → 8 → 16 → 32 → 4 (recomputed in the background)
  L   ILM levels L + 1, every scale (recomputed in the background)
  K   ILM levels L − 1, every scale, at least 1
  C   colour: gray ↔ hypsometric
  R   reset: the first z_factor, ILM parameters, light, ILM on/off, colour and camera
  H   show / hide this list of keys over the view
  Esc quit

D, L and z_factor changes recompute the ILM in a background thread: the
window keeps drawing meanwhile and switches when the new ILM is ready. A
line at the top shows the settings and the frame time. Needs a display and
moderngl-window (pip install 'ilmshade[viewer]').

\b
Examples:
  ilmshade view dem.tif
  ilmshade view dem.tif -z 2 -L 10 --color hypsometric --light-altitude 60
"""


@click.command("view", help=_HELP)
@input_argument
@scene_light_angle_options
@strength_option
@contrast_option("auto")
@click.option("--color", type=click.Choice(["gray", "hypsometric"]), default="gray", show_default=True,
              help="Colour multiplied by the shading (C switches it).")
@click.option("--no-ilm", is_flag=True, help="Start with Lambert alone (I switches).")
@ilm_options
@look_option_for("depth")
@scene_terrain_options
@click.option("--size", nargs=2, type=click.IntRange(64, 8192), default=(1280, 800), show_default=True,
              metavar="W H", help="Window size in pixels.")
@click.option("--lod", type=click.Choice(["auto", "on", "off"]), default="auto", show_default=True,
              help="Tiles with level of detail, each drawn as coarse as the window allows: where the "
                   "full mesh would have more triangles than the window has pixels (auto), always, "
                   "or never (off: every grid point).")
@click.option("--window", "window", default="pyglet", show_default=True,
              type=click.Choice(["pyglet", "glfw", "sdl2", "pygame2", "pyqt5", "pyside2", "tk", "headless"]),
              help="Window library of moderngl-window (headless: offscreen, for scripts).")
@click.option("--frames", type=click.IntRange(min=1), default=None,
              help="Close after this many frames (default: when the window is closed).")
@drape_option
@quiet_option
@reports_errors
def view(input, light, color, no_ilm, look,
         read, size, lod, window, frames, drape, quiet):
    from ..render3d.lod import terrain_geometry
    from ..render3d.viewer import NoDisplayError, ViewerSettings, check_display, run_viewer

    if look.scale_weights is not None:
        raise click.UsageError(f"view recomputes one ILM as its keys change L: give --look depth or paper, or "
                               f"-L (the {look.name} look's scales, each stretched apart, are for render, orbit "
                               "and export)")
    ilm_params, contrast = look.ilm, look.contrast
    check_ilm_parameters(ilm_params)
    try:
        check_display(window)  # before reading and computing anything
    except NoDisplayError as exc:
        raise click.ClickException(str(exc)) from None
    weights = ilm_params.weights
    if weights.strip().lower() not in ("uniform", "linear", "inverse") and not quiet:
        # Explicit weights fit one L only.
        click.echo(f"Warning: explicit --weights fit L = {ilm_params.levels} only; the L and K keys will report "
                   "an error (use a preset: uniform, linear, inverse)",
                   err=True)
    from ..contrast import resolve_contrast

    hm = read_input(input, read)
    colors = read_drape_colors(drape, hm)
    light, _ = light.for_terrain(hm)  # -z, or chosen from the relief
    settings = ViewerSettings(light=light, ilm=not no_ilm, strength=look.strength,
                              color=color, ilm_params=ilm_params, contrast=contrast)
    ilm = terrain_ilm(hm, ilm_params, light, quiet)
    settings = replace(settings, stretch=resolve_contrast(contrast, ilm))
    geometry = terrain_geometry(hm, ilm, light.z_factor, lod=LOD_CHOICE[lod], viewport=size)
    try:
        viewer = run_viewer(hm, settings, geometry=geometry, window=window, size=size,
                            lod=LOD_CHOICE[lod], frames=frames, drape=colors)
    except NoDisplayError as exc:
        raise click.ClickException(str(exc)) from None
    s = viewer.settings
    say(quiet, f"viewed {hm.shape[0]}×{hm.shape[1]} points for {viewer.frames} frames; last settings: "
               f"light {s.light.azimuth:g}°/{s.light.altitude:g}°, ILM {'on' if s.ilm else 'off'} "
               f"({describe_ilm(s.ilm_params, hm.dy, hm.dx)}), z_factor {s.z_factor:.3g}")
