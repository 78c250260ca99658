"""``ilmshade orbit``: a turntable animation of the terrain in 3-D (GIF or MP4)."""

from __future__ import annotations

import math

import click

from .options import FiniteFloat, ilm_options, input_argument, look_option_for, output_argument, quiet_option
from .pipeline import check_ilm_parameters, progress_bar, read_input, reports_errors, say
from .scene_options import (
    ANIMATION_SIZES,
    LOD_CHOICE,
    add_base,
    animation_picture_options,
    camera_options,
    check_camera,
    check_media_output,
    drape_option,
    lit_by,
    lit_text,
    look_ilm,
    look_options,
    look_text,
    read_drape_colors,
    scene_light_options,
    scene_terrain_options,
    view_caption,
)

#: Animation formats by extension.
ANIMATION_FORMATS = {".gif": "GIF", ".mp4": "MP4"}


#: Colours of the GIF's one palette (of GIF's 256).
GIF_COLORS = 255

#: The palette is chosen from about this many of the frames, spread over the turn.
PALETTE_FRAMES = 8


def gif_palette(frames, colors: int = GIF_COLORS):
    """One palette for a whole animation: median cut of a sample of its frames (a ``P`` image)."""
    import numpy as np
    from PIL import Image

    step = max(1, len(frames) // PALETTE_FRAMES)
    sample = np.concatenate(list(frames[::step]), axis=0)
    return Image.fromarray(sample, mode="RGB").quantize(colors, method=Image.Quantize.MEDIANCUT,
                                                         dither=Image.Dither.NONE)


def _write_gif(path, frames, fps: float) -> None:
    """A looping GIF, with Pillow (imageio's plugin retries a failed save when garbage-collected).

    Every frame is mapped to one palette (:func:`gif_palette`) without dithering: a
    dither's noise is what GIF's LZW compresses worst (it made the GIFs 40 % larger),
    and frames with their own palettes flicker. Pillow stores each frame after the
    first as the box where it differs from the one before.
    """
    from PIL import Image

    palette = gif_palette(frames)
    first, *rest = (Image.fromarray(frame, mode="RGB").quantize(palette=palette, dither=Image.Dither.NONE)
                    for frame in frames)
    first.save(path, format="GIF", save_all=True, append_images=rest,
               duration=round(1000.0 / fps), loop=0)


def _mp4_checker(frames: int, output):
    """A ``verify`` for :func:`~ilmshade.io.atomic.atomic_output`: ffmpeg reads back ``frames`` frames.

    The writer does not check ffmpeg's exit status: a full disk leaves a
    truncated MP4 (no index) that ffmpeg reports as written.
    """

    def verify(path) -> None:
        from imageio_ffmpeg import count_frames_and_secs

        from ..errors import OutputError

        try:
            found = count_frames_and_secs(str(path))[0]
        except (RuntimeError, OSError, ValueError):
            found = None
        if found != frames:
            got = "cannot be read back" if found is None else f"holds {found} of {frames} frames"
            raise OutputError(f"cannot write {output}: the MP4 ffmpeg wrote {got}; is the disk "
                              "full? Nothing was written")

    return verify


def _require_ffmpeg() -> None:
    import importlib.util

    if importlib.util.find_spec("imageio_ffmpeg") is None:  # imageio's FFMPEG plugin needs it
        raise click.ClickException(
            "MP4 output needs imageio-ffmpeg: pip install imageio-ffmpeg (or write a .gif)")


def _mp4_writer(path, fps: float):
    import imageio.v2 as iio2

    return iio2.get_writer(str(path), format="FFMPEG", fps=fps, codec="libx264", quality=8,
                           macro_block_size=2, ffmpeg_log_level="error")


@click.command("orbit")
@input_argument
@output_argument
@click.option("--frames", type=click.IntRange(2, 3600), default=120, show_default=True,
              help="Frames in one full turn.")
@click.option("--fps", type=FiniteFloat(1.0, 60.0), default=30.0, show_default=True,
              help="Frames per second of the animation.")
@camera_options
@scene_light_options
@click.option("--no-ilm", is_flag=True, help="Lambert alone (no ILM).")
@ilm_options
@look_option_for("depth")
@scene_terrain_options
@animation_picture_options
@look_options
@drape_option
@click.option("--overwrite", is_flag=True, help="Replace OUT if it exists.")
@quiet_option
@reports_errors
def orbit(input, output, frames, fps, camera_azimuth, elevation, distance, fov, light,
          color, no_ilm, look, read,
          size, samples, lod, shadows, ambient, base, background, drape, overwrite, quiet):
    """Render a turntable animation of IN: the camera circles the terrain once.

    The light stays fixed to the terrain while the camera turns clockwise
    from --azimuth, so the valleys' darkness from the ILM can be seen from
    every side. OUT is a looping GIF (one palette, 480×360 by default), or an
    MP4 (H.264, needs imageio-ffmpeg; 800×600 by default, --size even both
    ways; about as small as the default GIF with 2.8 times its pixels). Every
    frame holds the whole terrain. A progress bar shows on a terminal.

    \b
    Examples:
      ilmshade orbit dem.tif turn.gif
      ilmshade orbit dem.tif turn.gif --size 800 600 --drape ortho.tif
      ilmshade orbit dem.tif turn.mp4 --frames 240 -z 2 --color hypsometric
    """
    from ..color import resolve_color
    from ..io.atomic import atomic_output
    from ..render3d.lod import terrain_geometry
    from ..render3d.offscreen import OffscreenRenderer, create_context
    from ..render3d.scene import Shading

    if not math.isfinite(fps):  # click's range lets NaN through
        raise click.BadParameter(f"must be a number of frames per second; got {fps}", param_hint="--fps")
    kind = check_media_output(input, output, ANIMATION_FORMATS, overwrite)
    size = tuple(size) if size else ANIMATION_SIZES[kind]
    if kind == "MP4" and (size[0] % 2 or size[1] % 2):
        raise click.UsageError(f"MP4 needs an even width and height; got --size {size[0]} {size[1]}")
    if kind == "MP4":
        _require_ffmpeg()
    check_ilm_parameters(look.ilm)
    shading = Shading(light.angles, ilm=not no_ilm, shadows=shadows, ambient=ambient)
    ramp = resolve_color(color)
    hm = read_input(input, read)
    colors = read_drape_colors(drape, hm)
    light, z_text = light.for_terrain(hm)  # the terrain's, as the ILM's
    check_camera(hm, light, distance, camera_azimuth, elevation, fov)
    ctx = create_context()
    try:
        ilm = look_ilm(hm, look, light, quiet, needed=not no_ilm)
        shading = lit_by(shading, ilm, look)
        geometry = terrain_geometry(hm, ilm, light.z_factor, lod=LOD_CHOICE[lod], viewport=size)
        with OffscreenRenderer(geometry, size, color=ramp, samples=samples, ctx=ctx,
                               background=background) as renderer:
            add_base(renderer, hm, light, base)
            renderer.scene.set_drape(colors)
            start = renderer.orbit_camera(frames, camera_azimuth, elevation, distance, fov)
            check = _mp4_checker(frames, output) if kind == "MP4" else None
            with atomic_output(output, overwrite=overwrite, verify=check) as tmp, \
                    progress_bar("rendering", quiet) as progress:
                writer = _mp4_writer(tmp, fps) if kind == "MP4" else None
                pictures = []
                try:
                    for i in range(frames):
                        camera = start.orbit(360.0 * i / frames, 0.0)
                        picture = renderer.render(camera, shading)
                        if writer is not None:
                            writer.append_data(picture)
                        else:
                            pictures.append(picture)
                        if progress is not None:
                            progress(i + 1, frames)
                finally:
                    if writer is not None:
                        writer.close()
                if writer is None:
                    _write_gif(tmp, pictures, fps)
    finally:
        ctx.release()
    lit = lit_text(hm, look, shading)
    say(quiet, f"wrote {output}: {kind} of {frames} frames, {size[0]}×{size[1]}, {frames / fps:g} s, "
               f"{view_caption(start, shading, lit)}; {z_text}{look_text(shading, base)}")
