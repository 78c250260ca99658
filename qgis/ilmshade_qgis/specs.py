"""The five algorithms' parameters: which option of the command each one is, and its help.

Plain Python (no ``qgis`` import). Every parameter is optional and has no
default of its own: one left out is not passed, so the command's default
applies, and a run with only INPUT and OUTPUT writes what ``ilmshade
COMMAND IN OUT`` writes.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .runner import CommandError, creation_option_arguments


@dataclass(frozen=True)
class Spec:
    """One parameter: its ``name`` in Processing, the command's ``flag``, and how its value is passed.

    ``kind``: ``"float"``, ``"int"``, ``"text"``, ``"enum"`` (``choices``,
    passed as ``flag CHOICE``), ``"mode"`` (``choices`` that are flags
    themselves, ``-CHOICE``), ``"flag"`` (a boolean: the flag when true),
    ``"band"``, ``"file"``, ``"creation"`` (``--co`` per ``NAME=VALUE``),
    ``"pair"`` (two numbers in one text, passed as ``flag A B``).
    """

    name: str
    flag: str
    kind: str
    label: str
    help: str
    choices: tuple[str, ...] = ()
    advanced: bool = False

    @property
    def title(self) -> str:
        """The label with the command's default where it is short: ``Light azimuth (degrees), default 315``.

        (The parameter itself has no default: one left out is not passed.)
        """
        match = re.search(r"Default:? ([^.]+(?:\.\d+)?)\.$", self.help)
        if match is None or len(match.group(1)) > 24:
            return self.label
        return f"{self.label}, default {match.group(1)}"

    def arguments(self, value: Any) -> list[str]:
        """The command-line arguments for ``value`` (given, not None)."""
        if self.kind == "flag":
            return [self.flag] if value else []
        if self.kind == "creation":
            return creation_option_arguments(str(value))
        if self.kind == "mode":
            return ["-" + self._choice(value)]
        if self.kind == "enum":
            return [self.flag, self._choice(value)]
        if self.kind == "int" or self.kind == "band":
            number = float(value)
            if number != int(number):
                raise CommandError(f"{self.label}: expected a whole number, got {value!r}")
            return [self.flag, str(int(number))]
        if self.kind == "float":
            return [self.flag, repr(float(value))]
        if self.kind == "pair":  # two numbers, e.g. --color-range MIN MAX
            parts = str(value).replace(",", " ").split()
            if len(parts) != 2:
                raise CommandError(f"{self.label}: expected two numbers, MIN MAX; got {value!r}")
            return [self.flag, *parts]
        return [self.flag, str(value).strip()]

    def _choice(self, value: Any) -> str:
        text = str(value)
        if text in self.choices:
            return text
        if text.isdigit() and int(text) < len(self.choices):  # an enum's index
            return self.choices[int(text)]
        raise CommandError(f"{self.label}: expected one of {', '.join(self.choices)}; got {value!r}")


_BAND = Spec("BAND", "--band", "band", "Band holding the heights",
             "Needed for multi-band rasters (1-based). Default: the only band.")
_ZFACTOR = Spec("ZFACTOR", "--zfactor", "float", "Z factor (vertical exaggeration)",
                "Heights are multiplied by it first. Default 1.", advanced=True)
_SCALE = Spec("SCALE", "--scale", "float", "Scale (ratio of vertical to horizontal units)",
              "As gdaldem's -s (111120 for metres over degrees); replaces the per-row geographic "
              "conversion. Default: from the CRS.", advanced=True)
_AZIMUTH = Spec("AZIMUTH", "--azimuth", "float", "Light azimuth (degrees)",
                "Clockwise from north (up the raster). Default 315.")
_ALTITUDE = Spec("ALTITUDE", "--altitude", "float", "Light altitude (degrees)",
                 "Above the horizon; 90 is overhead. Default 45.")
_MODE = Spec("LIGHT_MODE", "", "mode", "Light mode",
             "multidirectional (four lights, 225° to 360°, weighted by aspect; azimuth does not apply), "
             "combined (the light times the darkening of steep slopes) or igor (slopes darkened by how "
             "much they face away from the light; altitude does not apply), as gdaldem's. "
             "Default: one light.", choices=("multidirectional", "combined", "igor"))
_GRADIENT = Spec("GRADIENT", "--algorithm", "enum", "Gradient",
                 "Horn's 3×3 window, or Zevenbergen and Thorne's four neighbours (smoother), as "
                 "gdaldem's -alg. Default Horn.", choices=("Horn", "ZevenbergenThorne"), advanced=True)
_EDGES = Spec("EDGES", "--edges", "enum", "Edges",
              "compute: edge cells and neighbours of nodata extrapolated, as gdaldem -compute_edges; "
              "nodata: as gdaldem's default. Default compute.", choices=("compute", "nodata"), advanced=True)
_DIRECTIONS_ILM = Spec("DIRECTIONS", "--directions", "int", "Directions",
                       "8 (with diagonals) or 4 are the paper's grid directions; any other number gives "
                       "evenly spaced azimuths sampled between cells. Default 8.")
_LEVELS = Spec("LEVELS", "--levels", "text", "Levels (reach)",
               "auto (ten cells, held within 10 m and 1 km of ground), a number of steps (the paper's "
               "is 5), several for a multi-scale ILM (5,20,80), or a ground distance (30m, 2km, "
               "10m,40m,160m). Default auto.")
_LEVELS_SHADE = Spec("LEVELS", "--levels", "text", "Levels (reach)",
                     "A number of steps, several for a multi-scale ILM (5,20,80), a ground distance (30m, "
                     "2km) or auto (ten cells); given, it replaces the look's scales. Default: the look's "
                     "(5,30,100,300 cells for map).")
_WEIGHTS = Spec("WEIGHTS", "--weights", "text", "Level weights",
                "uniform, linear, inverse, or one number per level summing to 1 (0.4,0.3,0.2,0.1). "
                "Default uniform.", advanced=True)
_RULE = Spec("RULE", "--rule", "enum", "Rule",
             "angle (the horizon rule: no level below the horizon seen so far) or height (the paper's: "
             "no level lower than an earlier one). Default angle.", choices=("angle", "height"))
_STEP = Spec("STEP", "--step", "float", "Step (cells between levels)",
             "Along a ray; a diagonal step is one diagonal cell. Default 1.", advanced=True)
_SAMPLING_ILM = Spec("SAMPLING", "--sampling", "enum", "Sampling",
                     "every level, or far levels sparsely (fast for many levels); auto: every level for "
                     "one reach, sparse for several. Default auto.", choices=("auto", "every", "sparse"),
                     advanced=True)
_CONTRAST_SHADE = Spec("CONTRAST", "--contrast", "text", "Contrast",
                       "Stretch of the ILM's darkening: auto (between its 1st and 93rd percentiles; for map "
                       "every scale apart), none (the paper's), or LOW,HIGH (fixed). Default: the look's "
                       "(auto for map and depth).")
_CONTRAST_ILM = Spec("CONTRAST", "--contrast", "text", "Contrast",
                     "none (the raw ILM), auto or LOW,HIGH (1 − the stretched darkening that shade "
                     "multiplies by). Default none.")
_STRENGTH = Spec("STRENGTH", "--strength", "float", "Strength",
                 "How much the ILM darkens: Lambert × max(0, 1 − S·d). Default: the look's (0.9 for map, 1 "
                 "for paper, 0.85 for depth).")
_LOOK = Spec("LOOK", "--look", "enum", "Look",
             "map (a relief base map in which depth reads at every scale: four scales of the ILM, 5 to 300 "
             "cells out, each stretched apart, darkening weighted by the light), paper (the paper's D 8, "
             "L 5, height rule, Lambert × ILM) or depth (ten cells out, stretched, strong). Levels, rule, "
             "contrast and strength given here override the look's. Default map.",
             choices=("map", "paper", "depth"))
_OVERVIEW = Spec("OVERVIEW", "--overview-levels", "int", "Overview levels",
                 "The look's scales of at least 2·N cells are computed on overviews of the DEM (block means of "
                 "2, 4, 8… cells, at least N levels out): far faster, within a few grey levels. 0 walks every "
                 "scale on the full grid. Default: the look's (12 for map).", advanced=True)
_CONTRAST_FROM = Spec("CONTRAST_FROM", "--contrast-from", "file", "Contrast from another output",
                      "An earlier output of ilmshade shade: its recorded contrast stretch is used, so "
                      "neighbouring tiles shaded apart match at the seam.", advanced=True)
_COLOR = Spec("COLOR", "--color", "enum", "Colour",
              "gray, hypsometric (by height in metres), bathymetric (blues below sea level 0, then the land "
              "ramp) or relative (the hypsometric tints over the raster's own range); RGB output. Default gray.",
              choices=("gray", "hypsometric", "bathymetric", "relative"))
_COLOR_RANGE = Spec("COLOR_RANGE", "--color-range", "pair", "Colour range (MIN MAX)",
                    "The heights the colour ramp spans instead of its own metres, the same on every tile "
                    "(sea level kept at 0).", advanced=True)
_COLOR_FILE = Spec("COLOR_FILE", "--color", "file", "Colour ramp file",
                   "A gdaldem color-relief text file (elevation R G B per line), instead of Colour.")
_ALPHA = Spec("ALPHA", "--alpha", "flag", "Alpha band",
              "Add an alpha band to RGB output: 255 where there is data, 0 where nodata.", advanced=True)


def _output_type(default: str) -> Spec:
    return Spec("OUTPUT_TYPE", "--output-type", "enum", "Output data type",
                f"byte (1..255, 0 = nodata, as gdaldem) or float32 (0..1). Default {default}.",
                choices=("byte", "float32"))


_CREATION = Spec("CREATION_OPTIONS", "--co", "creation", "Creation options",
                 "GDAL creation options of the output, NAME=VALUE separated by spaces "
                 "(COMPRESS=LZW PREDICTOR=2); one the driver does not accept is an error.", advanced=True)
_OVERVIEWS = Spec("OVERVIEWS", "--overviews", "flag", "Overviews",
                  "Add averaged overviews to a GeoTIFF output.", advanced=True)
_CHUNKS = Spec("CHUNKS", "--chunks", "int", "Tile side (cells)",
               "Stream the raster tile by tile in N×N-cell windows (GeoTIFF output). Default: rasters "
               "whose in-memory run would pass 1 GiB stream unasked.", advanced=True)
_COG = Spec("COG", "--cog", "flag", "Cloud-Optimized GeoTIFF",
            "Write a Cloud-Optimized GeoTIFF with overviews (streams).", advanced=True)


def _horizon(directions_help: str) -> tuple[Spec, ...]:
    return (
        _BAND,
        Spec("DIRECTIONS", "--directions", "int", "Directions", directions_help),
        Spec("RADIUS", "--radius", "int", "Radius (cells)",
             "How far each direction looks for the horizon (RVT's svf_r_max). Default 10."),
        Spec("NOISE", "--noise", "int", "Noise removal (0..3)",
             "As RVT's svf_noise: the rays start 0, 10, 20 or 40% of the radius out. Default 0.", advanced=True),
        Spec("SAMPLING", "--sampling", "enum", "Sampling",
             "every cell step (bilinear between cells), or RVT's (equals RVT within 1e-3). Default every.",
             choices=("every", "rvt"), advanced=True),
        _ZFACTOR, _SCALE, _CREATION, _CHUNKS, _COG,
    )


@dataclass(frozen=True)
class Command:
    """One algorithm: the ``ilmshade`` command it runs, its texts and parameters."""

    name: str
    display: str
    output_label: str
    help: str
    specs: tuple[Spec, ...]


COMMANDS: dict[str, Command] = {command.name: command for command in (
    Command("shade", "Shade (Lambert × ILM)", "Shaded relief",
            "Shades the DEM so that depth shows: Lambert's hillshade times the Intensity Level Map. "
            "Valleys and pits that plain hillshading lights like summits are darkened by how much higher "
            "terrain encloses them. The output keeps the input's georeference: a Byte GeoTIFF like "
            "gdaldem's (1..255, 0 = nodata), float32, or RGB with a colour ramp. Runs `ilmshade shade`.",
            (_BAND, _LOOK, _AZIMUTH, _ALTITUDE, _MODE, _DIRECTIONS_ILM, _LEVELS_SHADE, _RULE, _CONTRAST_SHADE,
             _STRENGTH, _COLOR, _COLOR_FILE, _COLOR_RANGE, _output_type("byte"), _WEIGHTS, _STEP, _SAMPLING_ILM,
             _GRADIENT, _EDGES, _ZFACTOR, _SCALE, _OVERVIEW, _CONTRAST_FROM, _CREATION, _ALPHA, _OVERVIEWS, _CHUNKS,
             _COG)),
    Command("ilm", "Intensity Level Map", "Intensity Level Map",
            "The Intensity Level Map of the DEM: 1 where nothing within reach is higher, darker the more "
            "higher terrain encloses a cell. It depends only on the heights: multiply any shading by it. "
            "float32 GeoTIFF by default (8-bit for PNG). Runs `ilmshade ilm`.",
            (_BAND, _DIRECTIONS_ILM, _LEVELS, _RULE, _CONTRAST_ILM, _output_type("float32"), _WEIGHTS, _STEP,
             _SAMPLING_ILM, _ZFACTOR, _SCALE, _CREATION, _OVERVIEWS, _CHUNKS, _COG)),
    Command("hillshade", "Hillshade (Lambert)", "Hillshade",
            "Lambert's law alone, as gdaldem hillshade -compute_edges (within one level on every cell): "
            "Horn's or Zevenbergen–Thorne's gradient, the multidirectional, combined and igor light "
            "modes, Byte output (1..255, 0 = nodata). Runs `ilmshade hillshade`.",
            (_BAND, _AZIMUTH, _ALTITUDE, _MODE, _GRADIENT, _EDGES, _output_type("byte"), _ZFACTOR, _SCALE,
             _CREATION, _OVERVIEWS, _CHUNKS, _COG)),
    Command("svf", "Sky-view factor", "Sky-view factor",
            "The share of the sky each cell sees: 1 on a plane or a summit, lower in valleys and pits "
            "(1 − mean over the directions of sin of the horizon angle). float32 GeoTIFF on the input's "
            "grid. Runs `ilmshade svf`.",
            _horizon("Evenly spaced azimuths (RVT's svf_n_dir). Default 16.")),
    Command("openness", "Positive openness", "Positive openness",
            "Positive openness in degrees: 90° − the mean horizon angle within the radius; 90° on a "
            "plane, more on ridges, less in valleys. float32 GeoTIFF on the input's grid. "
            "Runs `ilmshade openness`.",
            _horizon("Evenly spaced azimuths. Default 16.")),
)}


def command_arguments(command: str, given: Mapping[str, Any]) -> list[str]:
    """The options of ``ilmshade COMMAND`` for the parameters ``given`` (those left out are not there)."""
    spec_of = {spec.name: spec for spec in COMMANDS[command].specs}
    if "COLOR" in given and "COLOR_FILE" in given:
        raise CommandError("Colour and Colour ramp file exclude each other: give one")
    arguments: list[str] = []
    for name, value in given.items():
        spec = spec_of.get(name)
        if spec is None:
            raise CommandError(f"ilmshade {command} has no parameter {name}")
        arguments += spec.arguments(value)
    return arguments


def full_arguments(executable: str, command: str, input_path: str, output_path: str,
                   given: Mapping[str, Any], extra: Sequence[str] = ()) -> list[str]:
    """``[executable, command, IN, OUT, options..., --overwrite]``.

    ``--overwrite``: Processing has already asked whether to replace OUT;
    the command writes atomically, so a failed run leaves an existing OUT as it was.
    """
    return [executable, command, input_path, output_path, *command_arguments(command, given), *extra,
            "--overwrite"]


def help_html(command: str) -> str:
    """The algorithm's help: what it does, then each parameter with its help."""
    from html import escape

    spec = COMMANDS[command]
    items = "".join(f"<li><b>{escape(s.label, quote=False)}</b>: {escape(s.help, quote=False)}</li>"
                    for s in spec.specs)
    return (f"<p>{escape(spec.help, quote=False)}</p><p>Every parameter is optional; one left empty is not passed, "
            f"so the command's own default applies.</p><ul>{items}</ul>")


def given_values(values: Mapping[str, Any | None]) -> dict[str, Any]:
    """The entries of ``values`` that were given: not None, not empty text; false flags dropped too."""
    return {name: value for name, value in values.items()
            if value is not None and not (isinstance(value, str) and not value.strip())}
