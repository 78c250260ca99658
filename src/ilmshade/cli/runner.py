"""One runner for every raster command: a product in, its file out, in memory or streamed.

A raster command (``ilm``, ``shade``, ``hillshade``, ``svf``, ``openness``)
builds what it computes — one :class:`~ilmshade.tiled.product.WindowProduct`
per output, from its value objects — and hands it, with IN, OUT and the write
options, to :func:`run_raster`. The runner decides whether IN is read whole
or streamed tile by tile (:func:`.pipeline.open_input`), runs the same
product function on the whole raster or on every tile, writes OUT and prints
the command's result line. No command forks itself.

Only click and the standard library are imported at the top (``--help`` stays fast).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .pipeline import open_input, progress_bar, say, steps, stream, stream_several

__all__ = ["WriteOptions", "StreamOptions", "Output", "Result", "run_raster"]


@dataclass(frozen=True)
class WriteOptions:
    """How OUT is written: :func:`ilmshade.io.write_raster`'s options (``--output-type``, ``--co``, ``-of`` …)."""

    output_type: str = "byte"
    overwrite: bool = False
    creation_options: dict = field(default_factory=dict)
    driver: str | None = None
    overviews: bool = False
    alpha: bool = False
    world_file: bool = True


@dataclass(frozen=True)
class StreamOptions:
    """``--chunks``, ``--cog`` and ``--scheduler``: asked to stream, and how."""

    chunks: int | None = None
    cog: bool = False
    scheduler: str | None = None

    @property
    def asked(self) -> bool:
        return self.chunks is not None or self.cog or self.scheduler is not None


@dataclass(frozen=True)
class Result:
    """What was written, for the command's result line.

    ``product``: as computed (its contrast resolved); ``how``: the streaming
    phrase (``streamed in 4 tiles …``), None in memory; :meth:`value_range`:
    the values' range (from the tiles' summary, or the array in memory,
    computed only where a result line shows it).
    """

    path: Path
    shape: tuple[int, int]
    dy: Any
    dx: Any
    product: Any
    how: str | None = None
    low: float | None = None
    high: float | None = None
    values: Any = None

    def value_range(self) -> tuple[float, float]:
        """``(low, high)`` of the values written, NaN left out."""
        if self.low is not None and self.high is not None:
            return self.low, self.high
        import numpy as np

        return float(np.nanmin(self.values)), float(np.nanmax(self.values))


@dataclass(frozen=True)
class Output:
    """One output of a run: where, what (a product), how it is written, and its result line.

    ``line(result)``: the result line. ``label``: the progress label of its
    tiles when streamed. ``kind``: :func:`ilmshade.io.write_raster`'s
    (``"intensity"`` or ``"rgb"``). ``tags(product)``: metadata for OUT, from
    the product as computed. ``encode(values)``: the values as written in
    memory (openness in an 8-bit PNG, ÷ 180°).
    """

    path: Path
    product: Any
    line: Callable[[Result], str]
    label: str = "Shading tiles"
    write: WriteOptions = WriteOptions()
    kind: str = "intensity"
    tags: Callable[[Any], dict] | None = None
    encode: Callable[[Any], Any] | None = None


#: The phase each kind of product reports while computed in memory (:data:`.progress.PHASES`).
_PHASES = {"ilm": "ilm", "shade": "shading", "lambert": "shading", "lambert_bytes": "shading",
           "svf": "horizons", "openness": "horizons"}


def run_raster(input_path: Path, outputs: list[Output], *, read, streaming: StreamOptions, quiet: bool,
               warm_up: Callable[[Any], Any]) -> list[Result]:
    """Compute every output's product over IN and write it: in memory, or streamed tile by tile.

    ``read``: the :class:`~ilmshade.readopts.ReadOptions`; ``warm_up(cells)``:
    the command's kernels on a few cells (:func:`.pipeline.warming_up`).
    Every product is validated before IN is read. Streamed where asked
    (``--chunks``, ``--cog``, ``--scheduler``), or where holding IN in memory
    would take more than :func:`.pipeline.stream_above_bytes` (1 GiB) and
    every OUT can be streamed (a GeoTIFF), or where IN is too large for
    memory (:func:`.pipeline.streaming_plan`); otherwise read whole, and each
    product runs on the whole raster as on one tile. Several outputs are published
    together or not at all. Prints each result line; returns the results.
    """
    from ..io.atomic import output_group

    for output in outputs:
        output.product.validate()
    streamable = all(_streamable(output) for output in outputs)
    plan, hm = open_input(input_path, outputs[0].path, warm_up=warm_up, streaming=streaming, read=read,
                          quiet=quiet, streamable=streamable)
    if plan is not None:
        from ..errors import OutputError

        for output in outputs:
            if output.path.suffix.lower() not in (".tif", ".tiff"):
                raise OutputError(f"{input_path} is streamed tile by tile, and only GeoTIFF output can be: "
                                  f"{output.path} must end in .tif or .tiff")
        results = []
        with output_group():  # all published or none
            if _walk_together(outputs):  # the sky-view factor and openness: one pass, one walk of the rays
                results = _streamed_together(plan, outputs, streaming)
            else:  # one pass per output
                for output in outputs:
                    results.append(_streamed(plan, output, streaming, quiet))
    else:
        results = _in_memory(hm, outputs, quiet)
    for output, result in zip(outputs, results):
        say(quiet, output.line(result))
    return results


def _streamable(output: Output) -> bool:
    """Whether OUT can be written tile by tile: a GeoTIFF, without an alpha band."""
    from ..io import output_format

    write = output.write
    return (output.path.suffix.lower() in (".tif", ".tiff") and not write.alpha
            and (write.driver is None or output_format(output.path, write.driver) == "GeoTIFF"))


def _walk_together(outputs: list[Output]) -> bool:
    """Whether the outputs are the sky-view factor and openness of the same rays, written alike as float32
    GeoTIFFs: streamed in one pass that walks the rays once (:func:`ilmshade.tiled.stream_together`)."""
    if len(outputs) != 2:
        return False
    first, second = (output.product for output in outputs)
    writes = [output.write for output in outputs]
    return (sorted((first.kind, second.kind)) == ["openness", "svf"] and first.horizon == second.horizon
            and first.light == second.light and first.backend == second.backend
            and all(o.encode is None and o.tags is None for o in outputs)
            and all(w.output_type == "float32" and w.driver is None and not w.alpha for w in writes)
            and writes[0].creation_options == writes[1].creation_options
            and writes[0].overviews == writes[1].overviews and writes[0].overwrite == writes[1].overwrite)


def _streamed_together(plan, outputs: list[Output], streaming: StreamOptions) -> list[Result]:
    write = outputs[0].write
    (rows, cols), summaries = stream_several(
        plan, [(output.path, output.product) for output in outputs], label=" and ".join(o.label for o in outputs),
        creation_options=write.creation_options, cog=streaming.cog, overwrite=write.overwrite,
        scheduler=streaming.scheduler, overviews=write.overviews)
    source = plan[0]
    return [Result(output.path, (rows, cols), source.dy, source.dx, summary.product, summary.how, summary.low,
                   summary.high) for output, summary in zip(outputs, summaries)]


def _streamed(plan, output: Output, streaming: StreamOptions, quiet: bool) -> Result:
    write = output.write
    (rows, cols), summary = stream(
        plan, output.path, output.product, label=output.label, output_type=write.output_type,
        creation_options=write.creation_options, cog=streaming.cog, overwrite=write.overwrite,
        scheduler=streaming.scheduler, quiet=quiet, driver=write.driver, alpha=write.alpha,
        overviews=write.overviews, tags=output.tags)
    source = plan[0]
    return Result(output.path, (rows, cols), source.dy, source.dx, summary.product, summary.how,
                  summary.low, summary.high)


def _in_memory(hm, outputs: list[Output], quiet: bool) -> list[Result]:
    """Every product on the whole raster, written: the ILM computed once for the contrast and the picture."""
    from ..io import write_raster
    from ..io.atomic import output_group
    from ..tiled.product import compute_together

    heights, dy, dx = hm.z, hm.dy, hm.dx
    products = [output.product for output in outputs]
    if len(products) == 1 and products[0].kind in ("ilm", "shade"):
        product = products[0]
        with progress_bar("ilm", quiet) as progress:  # with scale weights: one ILM a scale, stretched apart
            level, ranges = product.level_of(heights, dy, dx, progress=progress)
        with steps("histogram", product.contrast == "auto" and product.scale_weights is None):
            product = product.resolved_on(level, ranges)  # "auto": the whole raster's percentiles
        with steps("shading", product.kind == "shade"):
            values = [product(heights, dy, dx, level=level)]
        del level
        products = [product]
    else:
        with steps(_PHASES[products[0].kind]):
            values = compute_together(products, heights, dy, dx)
    with output_group():  # several outputs: all verified before any is renamed; on failure none is
        for output, product, array in zip(outputs, products, values):
            write = output.write
            write_raster(output.path, array if output.encode is None else output.encode(array), like=hm,
                         kind=output.kind, output_type=write.output_type, overwrite=write.overwrite,
                         creation_options=write.creation_options, driver=write.driver, alpha=write.alpha,
                         overviews=write.overviews, world_file=write.world_file,
                         tags=None if output.tags is None else output.tags(product))
    return [Result(output.path, hm.shape, dy, dx, product, values=array)
            for output, product, array in zip(outputs, products, values)]
