"""``ilmshade info``: what ilmshade will make of a heightmap file."""

from __future__ import annotations

import click

from .options import input_argument, z_read_options
from .pipeline import auto_tile_side, reports_errors, stream_above_bytes


@click.command("info")
@input_argument
@z_read_options
@click.option("-L", "--levels", default=None, metavar="auto|L|30m",
              help="A reach to translate into cells for this file, as `shade -L` takes it (default: "
                   "the scales of shade's default look, map).")
@reports_errors
def info(input, read, light, levels):
    """Describe IN as ilmshade reads it: size, cell size and how it was derived, CRS, nodata, heights.

    Pass the same terrain options you would give `shade` to see their effect.
    The last line says whether `shade` and `ilm` will hold IN in memory or
    stream it tile by tile (GeoTIFF outputs of rasters whose in-memory run
    would pass 1 GiB, and rasters too large to hold comfortably in memory;
    the heights are then summarised tile by tile too).

    \b
    Example:
      ilmshade info dem.tif
      ilmshade info dem_wgs84.tif -s 111120
      ilmshade info lidar.tif -L 30m        # what a 30 m reach is in cells
    """
    import numpy as np

    from ..io import read_heightmap
    from ..params import IlmParams

    if levels is not None:
        IlmParams(levels=levels).validate()  # a bad -L before the file is read
    from ..io.limits import format_bytes, processing_mode, shade_peak
    from ..io.source import WHOLE_FILE_SUFFIXES, open_raster
    from ..tiled import DEFAULT_CHUNKS, raster_statistics

    streamable = input.suffix.lower() not in WHOLE_FILE_SUFFIXES and input.is_file()
    terrain = read.keywords
    source = open_raster(input, **terrain, warn=False) if streamable else None
    mode, need, available = processing_mode(*source.shape) if source is not None else ("memory", 0, None)
    threshold = stream_above_bytes()
    if mode == "memory" and source is not None and need > threshold:
        mode = "stream unasked"  # as the raster commands do for GeoTIFF outputs (cli.pipeline.streaming_plan)
    have = "" if available is None else f" of the {format_bytes(available)} available"
    peak = None if source is None else shade_peak(*source.shape)  # shade's defaults, in memory
    if mode == "memory":
        hm = read_heightmap(input, **terrain)
        rows, cols = hm.shape
        nodata_cells = int(np.isnan(hm.z).sum())
        lo, hi = hm.height_range()
        processing = (f"in memory (about {format_bytes(peak)} at the peak{have}; --chunks 2048 streams it "
                      f"in {_streamed(source)})"
                      if source is not None else "in memory (PNG and .npy files are read whole)")
    elif mode in ("stream", "stream unasked"):
        source.warn()  # RGB to luminance, heights converted between units
        hm = source
        rows, cols = source.shape
        valid, lo, hi = raster_statistics(source)  # tile by tile, like the shading
        nodata_cells = rows * cols - valid
        if mode == "stream":
            processing = (f"streamed in {DEFAULT_CHUNKS} × {DEFAULT_CHUNKS} tiles, {_streamed(source)} (in "
                          f"memory it would need about {format_bytes(need)}, more than half{have})")
        else:
            side = _auto_side(source)
            processing = (f"streamed unasked into GeoTIFF outputs, in {side} × {side} tiles, "
                          f"{_streamed(source, side)} (its cells need about {format_bytes(need)} in memory, more "
                          f"than the {format_bytes(threshold)} of ILMSHADE_STREAM_ABOVE; other outputs are "
                          "computed in memory)")
    else:
        hm = source
        rows, cols = source.shape
        nodata_cells, lo, hi = None, None, None
        only = "" if available is None else f", but only {format_bytes(available)} is available"
        processing = (f"refused unless asked for with --chunks N (in memory it would need about "
                      f"{format_bytes(need)}{only}; at {rows * cols:,} cells it does not stream unasked)")
    meta = ", ".join(f"{k} {v}" for k, v in hm.meta.items() if k not in _OWN_LINES)
    transform = hm.file_transform  # the file's own, which outputs keep
    lines = [
        ("file", f"{input}" + (f" ({meta})" if meta else "")),
        ("size", f"{rows} rows × {cols} columns = {rows * cols:,} cells"),
        ("cell size", _cellsize(hm)),
        ("derived", hm.cellsize_source),
        ("CRS", _crs(hm.crs)),
        ("transform", "none" if transform is None else
         f"origin ({transform.c:.15g}, {transform.f:.15g}), pixel ({transform.a:.15g}, {transform.e:.15g})"),
        *((label, hm.meta[key]) for key, label in _OWN_LINES.items() if key in hm.meta),
        ("nodata", ("none" if hm.nodata is None else f"{hm.nodata:g}")
         + (f" ({nodata_cells:,} cells)" if nodata_cells is not None else " (cells not counted)")),
        ("heights", ("not read" if lo is None else f"{lo:g} .. {hi:g}")
         + (f" (× z-factor {light.z_factor:g} when shading)" if light.z_factor != 1 else "")),
        ("ILM reach", _reach(levels, hm)),
        ("in memory", "not estimated (read whole)" if peak is None else
         f"about {format_bytes(peak)} at the peak to shade with the defaults"),
        ("processing", processing),
    ]
    width = max(len(k) for k, _ in lines)
    for key, value in lines:
        click.echo(f"{key + ':':<{width + 2}}{value}")


#: Reader findings shown on lines of their own (meta key → label), not in the file line.
_OWN_LINES = {"orientation": "orientation", "height_scale": "height values",
              "vertical_units": "vertical units", "infinite": "infinite"}


def _default_product(source):
    """What shade computes with its default look on IN's cells."""
    import dataclasses

    from ..looks import DEFAULT_LOOK, LOOKS
    from ..tiled import WindowProduct

    look = LOOKS[DEFAULT_LOOK]
    return WindowProduct.of_look("shade", dataclasses.replace(look, ilm=look.ilm.in_cells(source.dy, source.dx)))


def _default_halo(source) -> int:
    """The halo of shade's default look on IN's cells."""
    return _default_product(source).halo_for(source.shape)


def _auto_side(source) -> int:
    """The tile side the raster commands take when they stream IN unasked (:func:`.pipeline.auto_tile_side`)."""
    return auto_tile_side(source.shape, _default_halo(source), None)


def _streamed(source, side: int | None = None) -> str:
    """``about 420.0 MiB at the peak on 2 threads``: shade's defaults streamed in ``side``-cell tiles
    (default 2048)."""
    from ..io.limits import format_bytes, streamed_peak
    from ..tiled import DEFAULT_CHUNKS
    from ..tiled.runners import tiles_at_once

    product = _default_product(source)
    at_once, where = tiles_at_once(None, None)
    peak = streamed_peak(side or DEFAULT_CHUNKS, product.halo_for(source.shape), at_once, shape=source.shape,
                         keeps_levels=product.needs_contrast_range, recomputes=product.on_overviews)
    return f"about {format_bytes(peak)} at the peak {where}"


def _reach(levels, hm) -> str:
    """``-L auto → L=10 cells (10 m)``: what a reach becomes on this file's cells."""
    from ..params import IlmParams
    from ..rays import representative_cell, resolve_levels

    overview = ""
    if levels is None:
        from ..looks import DEFAULT_LOOK, LOOKS
        from ..scales import scale_blocks

        look = LOOKS[DEFAULT_LOOK]
        asked = look.ilm
        levels = f"of the {DEFAULT_LOOK} look"
        blocks = [b for b in scale_blocks(asked, look.overview) if b > 1] if look.scale_weights else []
        if blocks:
            overview = (f"; the {len(blocks)} wide ones on overviews of {', '.join(map(str, blocks))}-cell "
                        f"blocks (--overview-levels {look.overview})")
    else:
        asked = IlmParams(levels=levels).validate()
    resolved = asked.in_cells(hm.dy, hm.dx).validate()
    cell = representative_cell(hm.dy, hm.dx)
    scales = resolve_levels(resolved.levels)
    cells = ",".join(map(str, scales))
    ground = ", ".join(f"{n * cell:.3g} m" for n in scales)
    prefix = levels if levels.startswith("of the") else f"-L {levels}"
    return f"{prefix} → L={cells} cell{'s' * (scales != (1,))} ({ground} along a row or column){overview}"


def _cellsize(hm) -> str:
    def span(values):
        lo, hi = float(values.min()), float(values.max())
        return f"{lo:g}" if lo == hi else f"{lo:.4g}..{hi:.4g} (per row)"

    return f"dy {span(hm.dy)}, dx {span(hm.dx)}"


def _crs(crs) -> str:
    if crs is None:
        return "none"
    epsg = crs.to_epsg()
    name = crs.to_dict().get("proj", "") if epsg is None else f"EPSG:{epsg}"
    kind = "geographic" if crs.is_geographic else "projected"
    return f"{name} ({kind})"
