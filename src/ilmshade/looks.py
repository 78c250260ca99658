"""Named looks: the ILM, the darkening and the light of a picture as one preset (``--look``).

A look fixes every number that decides how a shaded picture looks — the ILM's
parameters (:class:`~ilmshade.params.IlmParams`), how its darkening is
stretched and weighted, how strongly it darkens, and how it is combined with
Lambert's light — so that one word gives a picture measured on real DEMs
(docs/compare.md, "Looks"):

- ``map`` — the commands' default: a relief base map in which depth reads at
  every scale. Four scales of the horizon-rule ILM (5, 30, 100 and 300 cells
  out), each one's darkening stretched over its own 1st–93rd percentiles
  before they are weighted (0.55 for the finest, 0.15 for each of the others),
  so that the wide scales count as much as the near one although their sines
  are small; combined as ``I = (a + (1 − a)·I_L) × (1 − s·d·I_L²)`` with
  ambient ``a = 0.2`` and strength ``s = 0.9``: the darkening is weighted by
  the light a cell already has (``I_L²``), so slopes facing away from the sun
  are not pushed to black, while lit valley floors darken fully. The wide
  scales read their far levels from overviews of the heights (block means
  of 2, 8 and 16 cells, each at least 12 levels out), their near ones from
  the 5-cell scale, cell by cell: a tenth of the time of walking every
  scale on the grid, within a few grey levels of it (``--overview-levels 0`` walks
  them all).
- ``paper`` — exactly the paper's equation 6: D 8, L 5, the height rule,
  uniform weights, ``I = I_L × ILM`` (no stretch, strength 1).
- ``depth`` — a strong depth picture (the commands' default before ``map``):
  ten cells out by the horizon rule (``-L auto``), the darkening stretched over
  its 1st–93rd percentiles, strength 0.85, ``I = I_L × (1 − s·d)``.

Explicit options override a look's values. In Python a keyword counts as
given when it differs from the function's default (as :func:`resolve_params`
decides for the ILM's parameters), so ``shade(hm, look="map", strength=0.5)``
is the map look at half strength.

Only the standard library, :mod:`ilmshade.params` and :mod:`ilmshade.light` are imported here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .light import DEFAULT_LIGHT, Light
from .params import IlmParams

__all__ = ["Look", "LOOKS", "LOOK_NAMES", "DEFAULT_LOOK", "get_look", "look_arguments", "LOOK_FIELDS", "provenance",
           "contrast_from_tags", "TAG_PREFIX"]


@dataclass(frozen=True)
class Look:
    """A named picture: the ILM's parameters, the darkening and its combination with the light.

    Parameters
    ----------
    name : str
        The look's name (``--look NAME``).
    ilm : IlmParams
        The ILM's parameters; several scales with ``scale_weights``.
    contrast : "none", "auto" or (low, high)
        The darkening's stretch (:mod:`ilmshade.contrast`); with
        ``scale_weights``, applied to every scale's darkening apart.
    strength : float
        ``s`` of the combination.
    scale_weights : tuple of float, optional
        One weight per scale of ``ilm.levels`` (summing to 1): the darkening is
        ``Σ w_k · stretch(1 − ILM_k)``, every scale stretched over its own
        range. None: one ILM (several scales averaged, as SPEC §6).
    ambient : float
        ``a`` in ``I = (a + (1 − a)·I_L) × …``: light that reaches every cell (0: the paper's).
    lit_darkening : float
        ``γ`` in ``1 − s·d·I_L^γ``: 0 darkens every cell alike (the paper's);
        2 darkens a cell by how much light it has, so shaded slopes keep their tone.
    overview : int
        With ``scale_weights``: scales of at least twice this many levels are
        computed on overviews of the heights (:func:`ilmshade.scales.scale_levels`);
        0 computes every scale on the grid itself.
    """

    name: str
    ilm: IlmParams
    contrast: Any = "none"
    strength: float = 1.0
    scale_weights: tuple[float, ...] | None = None
    ambient: float = 0.0
    lit_darkening: float = 0.0
    overview: int = 0

    def describe(self) -> str:
        """``look map`` for result lines."""
        return f"look {self.name}"


#: The looks, by name. ``map`` is the commands' default.
LOOKS: dict[str, Look] = {
    "map": Look("map", IlmParams(levels=(5, 30, 100, 300), rule="angle", sampling="sparse"),
                contrast="auto", strength=0.9, scale_weights=(0.55, 0.15, 0.15, 0.15), ambient=0.2,
                lit_darkening=2.0, overview=12),
    "paper": Look("paper", IlmParams(), contrast="none", strength=1.0),
    "depth": Look("depth", IlmParams(levels="auto", rule="angle"), contrast="auto", strength=0.85),
}

#: The looks' names, in the order ``--help`` lists them.
LOOK_NAMES = tuple(LOOKS)

#: The look of every command that shades when none is given.
DEFAULT_LOOK = "map"

#: The keywords of the shading functions a look fills (besides the ILM's parameters).
LOOK_FIELDS = ("contrast", "strength", "scale_weights", "ambient", "lit_darkening", "overview")


def get_look(look: str | Look) -> Look:
    """The :class:`Look` of a name (any case), or the look itself; an error naming the known ones.

    Examples
    --------
    >>> get_look("Paper").ilm.describe()
    'D=8, L=5'
    >>> get_look("nope")
    Traceback (most recent call last):
    ...
    ValueError: look must be one of map, paper, depth; got 'nope'
    """
    if isinstance(look, Look):
        return look
    key = look.strip().lower() if isinstance(look, str) else look
    if key not in LOOKS:
        raise ValueError(f"look must be one of {', '.join(LOOK_NAMES)}; got {look!r}")
    return LOOKS[key]


def look_arguments(look: str | Look | None, arguments: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    """``arguments`` with a look's values wherever an argument is still at its default.

    ``arguments``: a shading function's keywords (``levels``, ``rule``, …,
    ``contrast``, ``strength``, ``ambient``, …, and ``params``); ``defaults``:
    the function's defaults. An argument that differs from its default was
    given and is kept; one at its default takes the look's value. With
    ``params`` (an :class:`IlmParams`) given, the ILM's parameters are its own.

    Examples
    --------
    >>> defaults = {"levels": 5, "rule": "height", "strength": 1.0, "contrast": "none", "params": None}
    >>> out = look_arguments("depth", dict(defaults, strength=0.5), defaults)
    >>> out["levels"], out["rule"], out["strength"], out["contrast"]
    ('auto', 'angle', 0.5, 'auto')
    """
    if look is None:
        return arguments
    chosen = get_look(look)
    out = dict(arguments)
    if out.get("params") is None:
        for name, value in chosen.ilm.keywords().items():
            if name in out and _same(out[name], defaults.get(name)):
                out[name] = value
    for name in LOOK_FIELDS:
        if name in out and _same(out[name], defaults.get(name)):
            out[name] = getattr(chosen, name)
    return out


def _same(value: Any, default: Any) -> bool:
    if isinstance(value, (list, tuple)) or isinstance(default, (list, tuple)):
        try:
            return tuple(value) == tuple(default)
        except TypeError:
            return False
    try:
        return bool(value == default)
    except (TypeError, ValueError):  # arrays
        return False


#: The GDAL metadata (default domain) every shaded output records, so it can be reproduced and matched.
TAG_PREFIX = "ILMSHADE_"


def provenance(look: Look, *, contrast_ranges, light: Light = DEFAULT_LIGHT) -> dict[str, str]:
    """The parameters of a shaded output as GDAL metadata items (``ILMSHADE_*``), all text.

    ``contrast_ranges``: the stretch as resolved (``(low, high)``, one per
    scale with scale weights, or None for no stretch), the numbers
    ``--contrast-from`` reads back to shade a neighbouring tile the same way;
    ``light``: the :class:`~ilmshade.light.Light` it was shaded with.

    Examples
    --------
    >>> tags = provenance(LOOKS["paper"], contrast_ranges=None, light=Light(azimuth=315, altitude=45))
    >>> tags["ILMSHADE_LOOK"], tags["ILMSHADE_LEVELS"], tags["ILMSHADE_CONTRAST"]
    ('paper', '5', 'none')
    """
    import json

    params = look.ilm
    levels = params.levels if isinstance(params.levels, (int, str)) else ",".join(map(str, params.levels))
    weights = params.weights if isinstance(params.weights, str) else ",".join(f"{w:g}" for w in params.weights)
    if contrast_ranges is None:
        contrast = "none"
    else:
        contrast = json.dumps(_plain(contrast_ranges))
    tags = {"LOOK": look.name, "DIRECTIONS": str(params.directions), "LEVELS": str(levels),
            "RULE": params.rule, "WEIGHTS": str(weights), "STEP": f"{params.step:g}", "SAMPLING": params.sampling,
            "CONTRAST": contrast, "STRENGTH": f"{look.strength:g}",
            "SCALE_WEIGHTS": "none" if look.scale_weights is None else ",".join(f"{w:g}" for w in look.scale_weights),
            "AMBIENT": f"{look.ambient:g}", "LIT_DARKENING": f"{look.lit_darkening:g}",
            "OVERVIEW": str(look.overview),
            "AZIMUTH": f"{light.azimuth:g}", "ALTITUDE": f"{light.altitude:g}", "LIGHT_MODE": light.mode,
            "ALGORITHM": light.algorithm, "Z_FACTOR": f"{light.z_factor:g}"}
    return {TAG_PREFIX + key: value for key, value in tags.items()}


def _plain(ranges):
    """Ranges as JSON-ready lists of floats (None kept)."""
    if ranges is None:
        return None
    items = list(ranges)
    if len(items) == 2 and not isinstance(items[0], (list, tuple)) and items[0] is not None:
        return [float(items[0]), float(items[1])]
    return [None if item is None else [float(item[0]), float(item[1])] for item in items]


def contrast_from_tags(tags: dict[str, str], where: str, scales: int | None):
    """The contrast recorded in another output's metadata, for ``--contrast-from``.

    ``scales``: how many scales this run stretches apart (its scale weights'
    count), or None for one ILM. An error naming ``where`` when the metadata is
    missing or was recorded for another number of scales.

    Examples
    --------
    >>> contrast_from_tags({"ILMSHADE_CONTRAST": "[0.01, 0.2]"}, "a.tif", None)
    (0.01, 0.2)
    >>> contrast_from_tags({}, "a.tif", None)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: a.tif records no contrast (ILMSHADE_CONTRAST): shade it with ilmshade shade first, ...
    """
    import json

    text = tags.get(TAG_PREFIX + "CONTRAST")
    if text is None:
        raise ValueError(f"{where} records no contrast ({TAG_PREFIX}CONTRAST): shade it with ilmshade shade "
                         "first, or give --contrast LOW,HIGH")
    if text == "none":
        return "none"
    try:
        value = json.loads(text)
    except ValueError:
        raise ValueError(f"{where}: its {TAG_PREFIX}CONTRAST is not readable: {text!r}") from None
    per_scale = isinstance(value, list) and bool(value) and (value[0] is None or isinstance(value[0], list))
    if scales is None and per_scale:
        raise ValueError(f"{where} was shaded with {len(value)} scales stretched apart (a look with scale "
                         "weights); shade with the same look and levels to match it")
    if scales is not None and (not per_scale or len(value) != scales):
        count = len(value) if per_scale else 1
        raise ValueError(f"{where} records the contrast of {count} scale(s); this run stretches {scales} "
                         "scales apart: shade with the same look and levels to match it")
    if per_scale:
        return tuple(None if item is None else (float(item[0]), float(item[1])) for item in value)
    return (float(value[0]), float(value[1]))
