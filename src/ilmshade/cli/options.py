"""The options the commands share: one registry of click arguments and option decorators.

Only click and the standard library are imported here (and :mod:`ilmshade.params`,
which needs no more), so ``ilmshade --help`` is fast. What a command does with
them — reading IN, checking OUT, streaming, errors, signals, progress — is in
:mod:`.pipeline`.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import click


class FiniteFloat(click.FloatRange):
    """A float option that refuses NaN and ±inf at once (click's float and FloatRange take ``nan``).

    Bounds as :class:`click.FloatRange`'s; without them, any finite number.

    Examples
    --------
    >>> FiniteFloat(0, 1).convert("0.5", None, None)
    0.5
    >>> FiniteFloat().convert("nan", None, None)
    Traceback (most recent call last):
    ...
    click.exceptions.BadParameter: 'nan' is not a finite number.
    """

    name = "float"

    def convert(self, value, param, ctx):
        number = click.FLOAT.convert(value, param, ctx)
        if not math.isfinite(number):  # before the range, which inf may fail and NaN always passes
            self.fail(f"{value!r} is not a finite number.", param, ctx)
        return super().convert(number, param, ctx)

    def _describe_range(self) -> str:
        """The range ``--help`` shows: none for an unbounded option (click would print ``x<=None``)."""
        if self.min is None and self.max is None:
            return ""
        return super()._describe_range()

    def __repr__(self) -> str:
        return "FiniteFloat"


#: Any finite number: the type of every float option without bounds.
FINITE = FiniteFloat()


def _compose(*decorators):
    def apply(fn):
        for decorator in reversed(decorators):
            fn = decorator(fn)
        return fn
    return apply


def _parse_creation_options(ctx, param, values):
    options = {}
    for item in values:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise click.BadParameter(f"expected NAME=VALUE, got {item!r}", ctx=ctx, param=param)
        options[name.strip().upper()] = value.strip()
    return options


class _VerbatimPath(type(Path())):  # type: ignore[misc]  # PosixPath or WindowsPath, as Path() gives
    """A path that gives GDAL exactly the text typed: ``/vsizip//abs/…`` and URLs keep their ``//``.

    A :class:`~pathlib.Path` collapses ``//`` (``/vsizip//data/a.zip`` became
    the relative ``/vsizip/data/a.zip``, ``https://host/dem.tif`` became
    ``https:/host/dem.tif``); this one's ``str`` and ``os.fspath`` are the text
    as given. Paths derived from it (``.parent``, ``.with_suffix``) are plain.
    """

    _verbatim: str | None = None
    _gdal_name: str | None = None  # what the file system calls for, where GDAL needs another name

    def __str__(self) -> str:
        return self._verbatim if self._verbatim is not None else super().__str__()

    def __fspath__(self) -> str:
        return self._gdal_name if self._gdal_name is not None else str(self)


def is_virtual_name(text: str) -> bool:
    """Whether ``text`` names a GDAL virtual file (``/vsizip/…``, ``/vsicurl/…``) or a URL."""
    return text.startswith("/vsi") or "://" in text


class _RasterPath(click.Path):
    """IN: a local path (a :class:`~pathlib.Path`), or a GDAL virtual path or URL passed through untouched.

    A name that is not UTF-8 (raw bytes of another encoding) is opened
    through a UTF-8 alias (:func:`ilmshade.io.names.utf8_alias`), removed when
    the command ends; messages still show the name as given.
    """

    def __init__(self):
        super().__init__(path_type=Path)

    def convert(self, value, param, ctx):
        if isinstance(value, str) and is_virtual_name(value):
            path = _VerbatimPath(value)
            path._verbatim = value
            return path
        if isinstance(value, str) and not _is_utf8(value):
            from ..io.names import utf8_alias

            alias, remove = utf8_alias(value)
            if ctx is not None:
                ctx.call_on_close(remove)
            path = _VerbatimPath(value)
            path._gdal_name = alias
            return path
        return super().convert(value, param, ctx)


def _is_utf8(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


input_argument = click.argument("input", metavar="IN", type=_RasterPath())
output_argument = click.argument("output", metavar="OUT", type=click.Path(path_type=Path))

def _keep_progress(ctx, param, value):
    ctx.meta["ilmshade.progress"] = value  # pipeline.PROGRESS_KEY: read by the run's reporter
    return value


#: ``--progress auto|json|none`` (:mod:`.progress`), kept in click's context for the pipeline.
progress_option = click.option(
    "--progress", type=click.Choice(["auto", "json", "none"]), default="auto", show_default=True,
    expose_value=False, callback=_keep_progress,
    help="How long phases show progress on stderr: auto (a bar on a terminal, 'Progress:' lines "
         "otherwise), json (one {\"phase\", \"done\", \"total\"} object a line, for programs "
         "running the command; not silenced by -q), or none.")

#: ``-q`` and, with it, ``--progress``: every command that can be quiet can show progress.
quiet_option = _compose(click.option("-q", "--quiet", is_flag=True, help="Print nothing but errors."),
                        progress_option)


def _refused(err: ValueError) -> click.ClickException:
    """A value the light refuses, as one ``Error:`` line and exit 1 (as the command reports it)."""
    return click.ClickException(str(err))


def read_options_for(z_default: float | None = 1.0,
                     z_help: str = "Vertical exaggeration: heights are multiplied by it first.", *,
                     z_light: bool = False):
    """The terrain options, with ``-z``'s default (None: the command chooses one).

    The reading options (``-b``, ``-s``, ``--cellsize``, ``--height-range``)
    reach the command as one :class:`~ilmshade.readopts.ReadOptions`,
    ``read``; ``-z`` as ``z_factor`` (or inside the command's ``light``:
    :func:`light_options`, :func:`light_angle_options`). ``z_light`` True:
    ``-z`` as ``light``, a :class:`~ilmshade.light.Light` with that z-factor
    (for the commands without a light of their own).
    """

    def collect_for(fn):
        @functools.wraps(fn)
        def collect(*args, **kwargs):
            from ..readopts import ReadOptions

            if z_light:
                from ..light import Light

                try:
                    kwargs["light"] = Light(z_factor=kwargs.pop("z_factor"))
                except ValueError as err:
                    raise _refused(err) from None
            cellsize, height_range = kwargs.pop("cellsize"), kwargs.pop("height_range")
            kwargs["read"] = ReadOptions(band=kwargs.pop("band"), scale=kwargs.pop("scale"),
                                         cellsize=tuple(cellsize) if cellsize else None,
                                         height_range=tuple(height_range) if height_range else None)
            return fn(*args, **kwargs)

        return collect

    return _compose(
        click.option("-b", "--band", type=click.IntRange(min=1), default=None,
                     help="Band holding the heights (1-based); needed for multi-band rasters."),
        click.option("-z", "--zfactor", "z_factor", type=FINITE, default=z_default,
                     show_default=z_default is not None, help=z_help),
        *_TERRAIN_REST, collect_for)


_TERRAIN_REST = (
    click.option("-s", "--scale", type=FINITE, default=None,
                 help="Ratio of vertical to horizontal units, as gdaldem's -s "
                      "(111120 for metres over degrees); replaces the per-row geographic conversion."),
    click.option("--cellsize", nargs=2, type=FINITE, default=None, metavar="DY DX",
                 help="Cell size in height units, overriding the file's."),
    click.option("--height-range", nargs=2, type=FINITE, default=None, metavar="MIN MAX",
                 help="Heights of gray 0 and gray max for PNG heightmaps (default 0..gray max)."),
)

#: The raster commands' terrain options, ``read`` and ``z_factor``.
read_options = read_options_for(1.0)

#: The terrain options of the commands without a light of their own: ``read``, and ``-z`` as ``light``.
z_read_options = read_options_for(1.0, z_light=True)

_light_angle_options = (
    click.option("-az", "--azimuth", type=FINITE, default=315.0, show_default=True,
                 help="Light azimuth, degrees clockwise from north (up the raster)."),
    click.option("-alt", "--altitude", type=FINITE, default=45.0, show_default=True,
                 help="Light altitude, degrees above the horizon (90 = overhead)."),
)


def _check_algorithm(ctx, param, value):
    """gdaldem's -alg, in any case, as :func:`ilmshade.lighting.lambert`'s ``algorithm``."""
    algorithm = {"horn": "horn", "zevenbergenthorne": "zevenbergen-thorne"}.get(value.lower())
    if algorithm is None:
        raise click.BadParameter(f"expected Horn or ZevenbergenThorne (as gdaldem's -alg); got {value!r}",
                                 ctx=ctx, param=param)
    return algorithm


#: gdaldem hillshade's light modes: (keyword, flag, the light option that does not apply).
_MODES = (("multidirectional", "-multidirectional", "azimuth"), ("combined", "-combined", None),
          ("igor", "-igor", "altitude"))

_light_option_list = _compose(
    *_light_angle_options,
    click.option("-multidirectional", "--multidirectional", "multidirectional", is_flag=True,
                 help="Four lights, from 225°, 270°, 315° and 360°, weighted by the slope's aspect "
                      "(gdaldem's -multidirectional; -az does not apply)."),
    click.option("-combined", "--combined", "combined", is_flag=True,
                 help="The light times the darkening of steep slopes (gdaldem's -combined)."),
    click.option("-igor", "--igor", "igor", is_flag=True,
                 help="Igor's shading: slopes darkened by how much they face away from the light, flat "
                      "ground white (gdaldem's -igor; -alt does not apply)."),
    click.option("-alg", "--algorithm", "algorithm", default="Horn", show_default=True,
                 metavar="Horn|ZevenbergenThorne", callback=_check_algorithm,
                 help="Gradient: Horn's 3×3 window, or Zevenbergen and Thorne's four neighbours "
                      "(smoother terrain), as gdaldem's -alg."),
    click.option("--edges", type=click.Choice(["compute", "nodata"]), default="compute", show_default=True,
                 help="Edge cells and neighbours of nodata: computed as gdaldem -compute_edges does "
                      "(the missing cells extrapolated), or nodata as gdaldem writes them by default."),
    click.option("-compute_edges", "--compute-edges", "compute_edges", is_flag=True,
                 help="Accepted as in gdaldem; edges are computed by default (--edges compute)."),
)


def light_options(fn):
    """The light: angles, gdaldem's light mode, gradient and edges, and ``-z``, as one
    :class:`~ilmshade.light.Light`, ``light``.

    Must sit above :data:`read_options` (whose ``-z`` it takes). The modes
    exclude each other, as in gdaldem, and so do ``-multidirectional`` with
    ``-az`` and ``-igor`` with ``-alt``; a value the light refuses (``-alt
    120``) is a usage error naming the option, before any work.
    """

    @functools.wraps(fn)
    def collect(*args, **kwargs):
        from ..light import Light

        ctx = click.get_current_context()
        given = [(mode, flag, unused) for mode, flag, unused in _MODES if kwargs.pop(mode)]
        if len(given) > 1:
            raise click.UsageError(f"{' and '.join(flag for _, flag, _ in given)} exclude each other: "
                                   "give one light mode", ctx=ctx)
        mode, flag, unused = given[0] if given else ("single", None, None)
        source = ctx.get_parameter_source(unused) if unused else None
        if source is not None and source != click.core.ParameterSource.DEFAULT:
            option = {"azimuth": "-az/--azimuth", "altitude": "-alt/--altitude"}[unused]
            raise click.UsageError(f"{flag} does not take {option} (as in gdaldem)", ctx=ctx)
        compute_edges = kwargs.pop("compute_edges")
        edges = kwargs.pop("edges")
        if compute_edges and edges != "compute":
            raise click.UsageError(f"-compute_edges and --edges {edges} exclude each other", ctx=ctx)
        values = dict(azimuth=kwargs.pop("azimuth"), altitude=kwargs.pop("altitude"),
                      z_factor=kwargs.pop("z_factor"))
        try:
            kwargs["light"] = Light(**values, mode=mode, algorithm=kwargs.pop("algorithm"), edges=edges)
        except ValueError as err:
            hint = {"azimuth": "-az/--azimuth", "altitude": "-alt/--altitude", "z_factor": "-z/--zfactor"}
            raise click.BadParameter(str(err), ctx=ctx, param_hint=hint.get(str(err).split(" ", 1)[0])) from None
        return fn(*args, **kwargs)

    return _light_option_list(collect)


def light_angle_options(altitude_help: str,
                        azimuth_help: str = "Light azimuth, degrees clockwise from north (up the raster)."):
    """``-az`` and ``-alt`` (default 90: overhead), and ``-z`` where the command has it, as one
    :class:`~ilmshade.light.Light`, ``light``: the one light of ``compare`` and ``demo`` (no light modes).

    Must sit above :data:`read_options` where there is one (whose ``-z`` it
    takes; the z-factor is checked first). A value the light refuses (``-alt
    95``) is one ``Error:`` line and exit 1, before any work.
    """

    def decorate(fn):
        @functools.wraps(fn)
        def collect(*args, **kwargs):
            from ..light import Light
            from ..validation import check_z_factor

            values = dict(azimuth=kwargs.pop("azimuth"), altitude=kwargs.pop("altitude"))
            try:
                if "z_factor" in kwargs:
                    values["z_factor"] = check_z_factor(kwargs.pop("z_factor"))
                kwargs["light"] = Light(**values)
            except ValueError as err:
                raise _refused(err) from None
            return fn(*args, **kwargs)

        return _compose(
            click.option("-az", "--azimuth", type=FINITE, default=315.0, show_default=True, help=azimuth_help),
            click.option("-alt", "--altitude", type=FINITE, default=90.0, show_default=True, help=altitude_help),
        )(collect)

    return decorate


_ilm_option_list = _compose(
    click.option("-D", "--directions", type=int, default=8, show_default=True,
                 help="Directions looked along: 8 (with diagonals) or 4 are the paper's grid "
                      "directions; any other number gives evenly spaced azimuths sampled between "
                      "cells (16 or 32 remove the star around isolated peaks)."),
    click.option("-L", "--levels", default="auto", show_default=True, metavar="auto|L|L1,L2,...|30m",
                 help="How far each direction looks: auto (ten cells, held within 10 m and 1 km of "
                      "ground, so depth shows on 1 m lidar and 90 m DEMs alike), L steps (≥ 1; the "
                      "paper's is 5), several, e.g. 5,20,80, for a multi-scale ILM (the mean of every "
                      "scale's ILM), or a ground distance: 30m, 2km, 10m,40m,160m (turned into "
                      "steps from the cell size)."),
    click.option("--weights", default="uniform", show_default=True,
                 help="Level weights: uniform, linear, inverse, or L comma-separated "
                      "numbers summing to 1 (e.g. 0.4,0.3,0.2,0.1)."),
    click.option("--rule", type=click.Choice(["height", "angle"]), default="angle",
                 show_default=True,
                 help="Which levels count: angle (the horizon rule: none below the horizon seen so "
                      "far; ranks depth best on real DEMs) or height (the paper's: none lower than "
                      "an earlier level)."),
    click.option("--step", type=FINITE, default=1.0, show_default=True,
                 help="Cells between levels along a ray (a diagonal step is one diagonal cell)."),
    click.option("--sampling", type=click.Choice(["auto", "every", "sparse"]), default="auto",
                 show_default=True,
                 help="Sample every level, or far levels sparsely (fast for large L, slightly "
                      "darker); auto: every level for one L, sparse for several."),
)


def ilm_options(fn):
    """The ILM's options, handed to the command as one :class:`~ilmshade.params.IlmParams`, ``ilm_params``.

    (:mod:`ilmshade.params` imports no numpy, so ``--help`` stays fast.)
    """
    from ..params import ILM_PARAMETERS, IlmParams

    @functools.wraps(fn)
    def collect(*args, **kwargs):
        kwargs["ilm_params"] = IlmParams(**{name: kwargs.pop(name) for name in ILM_PARAMETERS})
        return fn(*args, **kwargs)

    return _ilm_option_list(collect)


def _check_contrast(ctx, param, value):
    from ..contrast import check_contrast

    try:
        return check_contrast(value)
    except ValueError as err:
        raise click.BadParameter(str(err), ctx=ctx, param=param) from None


def contrast_option(default: str):
    """``--contrast auto|none|LOW,HIGH`` with the command's default (:mod:`ilmshade.contrast`)."""
    return click.option(
        "--contrast", default=default, show_default=True, metavar="auto|none|LOW,HIGH",
        callback=_check_contrast,
        help="Stretch of the ILM's darkening d = 1 − ILM: auto (between its 1st and 93rd percentiles "
             "over the whole raster, so depth shows on any DEM), none (the paper's Lambert × (1 − "
             "s·d)), or LOW,HIGH (fixed, 0 ≤ LOW < HIGH ≤ 1, so tiles of a mosaic processed apart "
             "match).")


strength_option = click.option(
    "--strength", type=FiniteFloat(min=0.0), default=None, metavar="S",
    help="How much the ILM darkens: Lambert × max(0, 1 − S·d). Default 0.85 with a contrast stretch "
         "(the deepest cells keep 15% of their light), 1 (the paper's Lambert × ILM) with "
         "--contrast none; above 1 darkens more, down to black.")


output_options = _compose(
    click.option("--overwrite", is_flag=True, help="Replace OUT if it exists."),
    click.option("-co", "--co", "creation_options", multiple=True, metavar="NAME=VALUE",
                 callback=_parse_creation_options,
                 help="Creation option of OUT's GDAL driver (repeatable; -co as gdaldem), e.g. "
                      "--co COMPRESS=LZW; one the driver does not accept is an error."),
)

format_options = _compose(
    click.option("-of", "--format", "driver", default=None, metavar="DRIVER",
                 help="GDAL raster driver of OUT (GTiff, PNG, JPEG, HFA, ENVI, netCDF, ... any that "
                      "can create; as gdaldem's -of). Default: from OUT's extension (.tif, .png, .npy)."),
    click.option("--overviews", is_flag=True,
                 help="Add averaged overviews (2, 4, 8, ... down to 256 cells) to a GeoTIFF OUT."),
)

alpha_option = click.option(
    "--alpha", is_flag=True,
    help="Add an alpha band to RGB output (--color): 255 where there is data, 0 where nodata.")


streaming_options = _compose(
    click.option("--chunks", type=click.IntRange(min=16), default=None, metavar="N",
                 help="Stream IN tile by tile: read N×N-cell windows with their halo and write each "
                      "finished one into OUT (a tiled GeoTIFF), so memory stays at a few tiles "
                      "whatever the raster's size. Default: only rasters too large to hold "
                      "comfortably in memory stream, in 2048-cell tiles (1024 for svf and openness; "
                      "see `ilmshade info`)."),
    click.option("--cog", is_flag=True,
                 help="Write OUT as a Cloud-Optimized GeoTIFF with overviews (streams)."),
    click.option("--scheduler", default=None, metavar="ADDRESS|local:N",
                 help="Run the tiles on a dask.distributed cluster (streams): a scheduler address "
                      "(tcp://HOST:8786) whose workers can read IN at the same path, or local:N "
                      "for N worker processes on this machine."),
)


def output_type_option(default: str):
    """``--output-type byte|float32`` with the command's default."""
    return click.option("--output-type", type=click.Choice(["byte", "float32"]), default=default,
                        show_default=True,
                        help="GeoTIFF data type: Byte 1..255 with 0 = nodata (as gdaldem), or float32 0..1.")


def _check_look(ctx, param, value):
    from ..looks import get_look

    try:
        return get_look(value)
    except ValueError as err:
        raise click.BadParameter(str(err), ctx=ctx, param=param) from None


def _look_choice(default: str):
    return click.option(
        "--look", "look", default=default, show_default=True, metavar="map|paper|depth", callback=_check_look,
        help="A named look: map (a relief base map in which depth reads at every scale: four scales of the "
             "ILM, 5 to 300 cells out, each stretched apart, darkening weighted by the light), paper (the "
             "paper's D 8, L 5, height rule, Lambert × ILM), depth (ten cells out, stretched, strong). -D, -L, "
             "--weights, --rule, --step, --sampling, --contrast and --strength given explicitly override the "
             "look's values.")


_overview_option = click.option(
    "--overview-levels", "overview", type=click.IntRange(0, 1_000_000), default=None, metavar="N",
    help="Compute each scale of the look that reaches at least 2·N cells on an overview of the DEM (block "
         "means of 2, 4, 8… cells, at least N levels out), its near levels from the finest scale cell by "
         "cell: far faster, within a few grey levels. 0 walks every scale on the full grid. [default: the "
         "look's; 12 for map]")


_contrast_from_option = click.option(
    "--contrast-from", "contrast_from", default=None, metavar="FILE",
    help="Take the contrast stretch recorded in FILE (an output of ilmshade shade), so neighbouring tiles "
         "shaded apart match at the seam.")


def chosen_look(look, ilm_params, contrast, strength, contrast_from=None, overview=None):
    """The :class:`~ilmshade.looks.Look` a command computes with: ``look``'s values where an option was
    not given on the command line, the options' own where it was.

    An explicit ``-L`` replaces the look's scales, and with them its scale weights; an explicit
    ``--contrast`` without ``--strength`` takes the strength that goes with it (1 with ``none``, the
    paper's, else the look's).
    """
    import dataclasses

    from ..params import ILM_PARAMETERS

    ctx = click.get_current_context()

    def given(name):
        source = ctx.get_parameter_source(name)
        return source is not None and source != click.core.ParameterSource.DEFAULT

    chosen = {name: getattr(ilm_params, name) for name in ILM_PARAMETERS if given(name)}
    ilm = look.ilm.replace(**chosen)
    scale_weights = None if given("levels") else look.scale_weights
    if contrast_from is not None:
        if given("contrast"):
            raise click.UsageError("--contrast and --contrast-from exclude each other", ctx=ctx)
        contrast = _recorded_contrast(contrast_from, scale_weights, ctx)
    elif not given("contrast"):
        contrast = look.contrast
    if not given("strength"):  # --contrast none alone: the paper's strength
        strength = 1.0 if given("contrast") and contrast == "none" else look.strength
    return dataclasses.replace(look, ilm=ilm, contrast=contrast, strength=strength, scale_weights=scale_weights,
                               overview=look.overview if overview is None else overview)


def look_option_for(default: str = "map"):
    """``--look`` (default ``default``) and ``--contrast-from``: the command gets ``look``
    (:func:`chosen_look`) instead of ``ilm_params``, ``contrast`` and ``strength``.

    Must sit below :func:`ilm_options`, :func:`contrast_option` and :data:`strength_option`
    (their values arrive already collected).
    """

    def decorate(fn):
        @functools.wraps(fn)
        def collect(*args, **kwargs):
            kwargs["look"] = chosen_look(kwargs.pop("look"), kwargs.pop("ilm_params"), kwargs.pop("contrast"),
                                         kwargs.pop("strength"), kwargs.pop("contrast_from"), kwargs.pop("overview"))
            return fn(*args, **kwargs)

        return _compose(_look_choice(default), _overview_option, _contrast_from_option)(collect)

    return decorate


#: shade's: the map look by default.
look_option = look_option_for("map")


def _recorded_contrast(path, scale_weights, ctx):
    """The contrast another output records (``--contrast-from``), or a usage error naming the file."""
    from ..looks import contrast_from_tags

    try:
        import rasterio

        with rasterio.open(path) as src:
            tags = src.tags()
    except Exception as err:  # rasterio's errors, a missing file: one line either way
        raise click.BadParameter(f"cannot read {path}: {err}", ctx=ctx, param_hint="--contrast-from") from None
    try:
        return contrast_from_tags(tags, str(path), None if scale_weights is None else len(scale_weights))
    except ValueError as err:
        raise click.BadParameter(str(err), ctx=ctx, param_hint="--contrast-from") from None
