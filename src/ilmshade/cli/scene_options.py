"""The options and helpers the 3-D commands share (``render``, ``orbit``, ``view``, ``export``).

The camera, the scene's light, the picture's size and quality, the finished
look (shadows, ambient, base, background), the drape, the terrain options with
``-z`` chosen from the relief, and what the commands do with them (the look's
ILM, the light's phrase on a result line, the caption). moderngl and numpy are
imported only when a command runs.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import click

from .options import (
    FINITE,
    FiniteFloat,
    _compose,
    contrast_option,
    read_options_for,
    strength_option,
)
from .pipeline import describe_ilm, prepare_output, progress_bar

if TYPE_CHECKING:
    from ..light import Light

camera_options = _compose(
    click.option("--azimuth", "camera_azimuth", type=FINITE, default=180.0, show_default=True,
                 help="Camera direction seen from the terrain's centre, degrees clockwise from "
                      "north (180 = from the south, north at the top)."),
    click.option("--elevation", type=FiniteFloat(-89.0, 90.0), default=40.0, show_default=True,
                 help="Camera height above the horizon, degrees (90 = straight down)."),
    click.option("--distance", type=FiniteFloat(min=0.0, min_open=True), default=None,
                 help="Camera distance from the terrain's centre, ground units "
                      "(default: just far enough to see all of it)."),
    click.option("--fov", type=FiniteFloat(5.0, 120.0), default=35.0, show_default=True,
                 help="Vertical field of view, degrees."),
)


@dataclass(frozen=True)
class SceneLight:
    """The light of a 3-D command as asked, before the terrain is read: the angles, and ``-z``.

    ``angles`` is a :class:`~ilmshade.light.Light` (its z-factor 1);
    ``z_factor`` is ``-z`` as given (validated), or None: chosen from the
    relief once the terrain is read (:meth:`for_terrain`).
    """

    angles: Light
    z_factor: float | None = None

    def for_terrain(self, hm):
        """``(light, text)``: the light with ``-z``, or with
        :func:`ilmshade.render3d.look.default_exaggeration`'s for ``hm``; the text for the result line."""
        if self.z_factor is not None:
            return self.angles.replace(z_factor=self.z_factor), f"z {self.z_factor:g}"
        from ..render3d.look import default_exaggeration

        z, why = default_exaggeration(hm)
        return self.angles.replace(z_factor=z), f"z {z:g} (auto: {why})"


def _light_collected(fn):
    """``--light-azimuth``, ``--light-altitude`` and ``-z`` handed to the command as one
    :class:`SceneLight`, ``light``: must sit above :data:`scene_terrain_options` (whose ``-z`` it
    takes). A ``-z`` the light refuses (``-z 0``) is one ``Error:`` line and exit 1, before any work."""

    @functools.wraps(fn)
    def collect(*args, **kwargs):
        from ..light import Light
        from ..validation import check_z_factor

        angles = Light(azimuth=kwargs.pop("light_azimuth"), altitude=kwargs.pop("light_altitude"))
        asked = kwargs.pop("z_factor")
        try:
            kwargs["light"] = SceneLight(angles, None if asked is None else check_z_factor(asked))
        except ValueError as err:
            raise click.ClickException(str(err)) from None
        return fn(*args, **kwargs)

    return collect


#: The scene's light, one :class:`SceneLight` (``light``, with ``-z``): every 3-D command's.
scene_light_angle_options = _compose(
    click.option("--light-azimuth", type=FINITE, default=315.0, show_default=True,
                 help="Light azimuth, degrees clockwise from north."),
    click.option("--light-altitude", type=FiniteFloat(0.0, 90.0), default=45.0, show_default=True,
                 help="Light altitude, degrees above the horizon (90 = overhead)."),
    _light_collected,
)

#: The light and the darkening of render, orbit and export.
scene_light_options = _compose(
    scene_light_angle_options,
    strength_option,
    contrast_option("auto"),
    click.option("--color", "color", default="gray", show_default=True, metavar="gray|hypsometric|FILE",
                 help="Colour multiplied by the shading: white, the built-in hypsometric ramp, "
                      "or a gdaldem color-relief text file."),
)


def _size_option(default, help_text: str = "Picture size in pixels."):
    return click.option("--size", nargs=2, type=click.IntRange(16, 8192), default=default,
                        show_default=default is not None, metavar="W H", help=help_text)


_quality_options = _compose(
    click.option("--samples", type=click.IntRange(0, 16), default=4, show_default=True,
                 help="Multisample anti-aliasing samples (0 = off)."),
    click.option("--lod", type=click.Choice(["auto", "on", "off"]), default="auto", show_default=True,
                 help="Tiles with level of detail, each drawn as coarse as the picture allows: where the "
                      "full mesh would have more triangles than the picture has pixels (auto), always, "
                      "or never (off: every grid point)."),
)

picture_options = _compose(_size_option((800, 600)), _quality_options)

#: ``orbit`` without ``--size``: GIFs smaller (every frame's pixels are stored, a few bits each), MP4s as stills.
ANIMATION_SIZES = {"GIF": (480, 360), "MP4": (800, 600)}

#: The picture options of ``orbit``: the size's default depends on the format.
animation_picture_options = _compose(
    _size_option(None, "Picture size in pixels. Default: 480 360 for a GIF (about 5 MB for 120 frames "
                       "of the lidar tile), 800 600 for an MP4."),
    _quality_options)

LOD_CHOICE = {"auto": "auto", "on": True, "off": False}

#: The terrain options of the 3-D commands: -z chosen from the terrain when not given.
scene_terrain_options = read_options_for(
    None, "Vertical exaggeration: heights are multiplied by it first. Default: chosen from the relief "
          "and the extent, so the relief spans about 15% of the longest side (1 to 10; printed).")


def _check_color(ctx, param, value):
    from ..render3d.look import parse_background, parse_color

    if value is None:
        return None
    try:
        if param.name == "background":
            return parse_background(value)
        return None if value.strip().lower() == "none" else parse_color(value)
    except ValueError as err:
        raise click.BadParameter(str(err), ctx=ctx, param=param) from None


#: The finished look of stills and animations (render, orbit).
look_options = _compose(
    click.option("--shadows/--no-shadows", default=True, show_default=True,
                 help="Cast shadows from the light (a shadow map)."),
    click.option("--ambient", type=FiniteFloat(0.0, 1.0), default=0.25, show_default=True,
                 help="Share of the light that reaches every point, darkened by the ILM as the direct "
                      "light is: shadowed slopes keep ambient × ILM instead of going black (0: the "
                      "paper's Lambert × ILM)."),
    click.option("--base", "base", default="soil", show_default=True, metavar="soil|none|COLOR",
                 callback=_check_color,
                 help="A solid base: walls from the terrain's edge down to a floor below its lowest "
                      "point, in this colour (a name or #rrggbb); none: the bare surface."),
    click.option("--background", "background", default="sky", show_default=True,
                 metavar="sky|COLOR|TOP,BOTTOM", callback=_check_color,
                 help="Behind the terrain: the default sky gradient, one colour, or a vertical "
                      "gradient from TOP to BOTTOM."),
)


def _check_font(ctx, param, value):
    if value is None:
        return None
    from ..render3d.furniture import check_font

    try:
        return check_font(value)
    except ValueError as err:
        raise click.BadParameter(str(err), ctx=ctx, param=param) from None


#: ``--drape IMAGE`` of render, orbit, view and export.
drape_option = click.option(
    "--drape", "drape", default=None, metavar="IMAGE",
    help="Colour the terrain with an image — an orthophoto or any georeferenced RGB raster, resampled "
         "onto the terrain's grid (its CRS to IN's) — lit with Lambert × ILM instead of --color "
         "(which shows where the image has no data).")


def read_drape_colors(path, hm):
    """The drape's colours on the heightmap's grid (:func:`ilmshade.io.drape.read_drape`), or None."""
    if path is None:
        return None
    from ..io.drape import read_drape

    return read_drape(path, hm)


def add_base(renderer, hm, light, color) -> None:
    """Put the solid base under the renderer's terrain, in ``color`` (None: no base).

    ``light``: the scene's :class:`~ilmshade.light.Light`, whose z-factor is the terrain's (``-z``).
    """
    if color is None:
        return
    from ..render3d.look import terrain_base

    renderer.scene.set_base(terrain_base(hm, light.z_factor), color)


def check_media_output(input_path: Path, output_path: Path, suffixes: dict, overwrite: bool) -> str:
    """Check OUT before any work; return its format (a value of ``suffixes``).

    Parameters
    ----------
    input_path, output_path : Path
    suffixes : dict
        Accepted lower-case extensions → format name, e.g. ``{".png": "PNG"}``.
    overwrite : bool
        Allow replacing OUT.

    Raises
    ------
    OutputError
        A wrong extension, a missing or unwritable folder, OUT is a folder or
        the input, or OUT exists without ``overwrite``.
    """
    prepare_output(input_path, output_path, overwrite, formats=suffixes)
    return suffixes[output_path.suffix.lower()]


def check_camera(hm, light, distance, camera_azimuth: float, elevation: float, fov: float) -> None:
    """Refuse camera options the picture cannot be made from, before the ILM and the mesh.

    Angles must be finite (click's ranges let NaN through); the distance is
    held to the terrain's radius, here that of the box around its cells (as
    the mesh's, up to rounding; :func:`ilmshade.render3d.camera.check_distance`).
    Also checks the light's z-factor (the terrain's, ``-z``) against the heights
    (:func:`ilmshade.terrain.check_magnitudes`).
    """
    import numpy as np

    from ..render3d.camera import OrbitCamera, check_distance
    from ..render3d.look import terrain_extent
    from ..terrain import check_magnitudes

    OrbitCamera(azimuth=camera_azimuth, elevation=elevation, distance=1.0, fov_y=fov)
    check_magnitudes(hm.z, light.z_factor)
    if distance is None:
        return
    relief, width, depth = terrain_extent(hm)
    check_distance(distance, max(float(np.linalg.norm([width, depth, relief * light.z_factor])) / 2.0, 1e-6))


def lit_by(shading, ilm, look):
    """``shading`` with the look's strength and its contrast's two numbers from the full ILM.

    ``ilm`` None (no ILM): no stretch. A look with scale weights hands the
    renderer its level map (:func:`look_ilm`), already stretched: no stretch.
    """
    from ..contrast import resolve_contrast

    stretched = ilm is None or look.scale_weights is not None
    contrast = None if stretched else resolve_contrast(look.contrast, ilm)
    return replace(shading, strength=look.strength, contrast=contrast)


def lit_text(hm, look, shading) -> str:
    """``Lambert × ILM (look depth; D=8, L=10 (auto: 10 m), rule angle; contrast auto …, strength 0.85)``."""
    from ..contrast import describe_contrast

    if not shading.ilm:
        return "Lambert"
    if look.scale_weights is not None:
        stretch = f"every scale stretched apart ({look.contrast if isinstance(look.contrast, str) else 'fixed'}), " \
                  f"strength {shading.strength:g}"
    else:
        asked = look.contrast if isinstance(look.contrast, str) else "fixed"
        stretch = describe_contrast(shading.contrast, asked, shading.strength)
    return f"Lambert × ILM ({look.describe()}; {describe_ilm(look.ilm, hm.dy, hm.dx)}; {stretch})"


def look_ilm(hm, look, light, quiet, needed: bool = True):
    """The level map the renderer draws for ``look``, with a progress bar; None when not needed.

    ``light``: the scene's :class:`~ilmshade.light.Light`, whose z-factor is the terrain's (``-z``).

    The ILM of the look's parameters, or, for a look with scale weights (``map``),
    its level map ``1 − Σ w_k·stretch(1 − ILM_k)`` (:func:`ilmshade.lighting.scaled_level`).
    In 3-D the light is the renderer's own (shadows, its ambient): a look gives
    the ILM, its stretch and its strength.
    """
    if not needed:
        return None
    if look.scale_weights is None:
        return terrain_ilm(hm, look.ilm, light, quiet)
    from ..lighting import scaled_level
    from ..terrain import as_grid

    heights, dy, dx = as_grid(hm, None, light.z_factor)
    with progress_bar("ilm", quiet) as progress:
        level, _ = scaled_level(heights, dy, dx, look.ilm, look.scale_weights, look.contrast, progress=progress,
                                overview=look.overview)
    return level


def terrain_ilm(hm, ilm_params, light, quiet, needed: bool = True):
    """The ILM of a heightmap under the light's z-factor with a progress bar, or None when it is not needed."""
    if not needed:
        return None
    from ..ilm import intensity_level_map

    with progress_bar("ilm", quiet) as progress:
        return intensity_level_map(hm, z_factor=light.z_factor, progress=progress, params=ilm_params)


def ground_units(hm) -> str:
    """The name of the mesh's ground units for a scale bar: ft for a CRS in feet, else m."""
    crs = getattr(hm, "crs", None)
    try:
        units = str(crs.linear_units).lower() if crs is not None and crs.is_projected else "m"
    except (AttributeError, ValueError):
        units = "m"
    return "ft" if "foot" in units or "feet" in units else "m"


def look_text(shading, base) -> str:
    """``; shadows, ambient 0.25, base`` for the result line."""
    parts = [part for part, on in (("shadows", shading.shadows), (f"ambient {shading.ambient:g}", shading.ambient),
                                   ("base", base is not None)) if on]
    return "; " + ", ".join(parts) if parts else ""


def view_caption(camera, shading, ilm_text: str) -> str:
    """One line saying how a view was made."""
    return (f"camera {camera.azimuth:g}°/{camera.elevation:g}° at {camera.distance:,.0f}, "
            f"light {shading.light.azimuth:g}°/{shading.light.altitude:g}°, {ilm_text}")


def write_png(path: Path, pixels, overwrite: bool) -> None:
    """Write uint8 RGB pixels as a PNG, atomically."""
    from PIL import Image

    from ..io.atomic import atomic_output

    with atomic_output(path, overwrite=overwrite) as tmp:
        Image.fromarray(pixels, mode="RGB").save(tmp, format="PNG")
