"""``ilmshade info``: what ilmshade will make of a heightmap file."""

from __future__ import annotations

import click

from .options import input_argument, reports_errors, terrain_options


@click.command("info")
@input_argument
@terrain_options
@reports_errors
def info(input, band, z_factor, scale, cellsize, height_range):
    """Describe IN as ilmshade reads it: size, cell size and how it was derived, CRS, nodata, heights.

    Pass the same terrain options you would give `shade` to see their effect.

    \b
    Example:
      ilmshade info dem.tif
      ilmshade info dem_wgs84.tif -s 111120
    """
    import numpy as np

    from ..io import read_heightmap
    from ..io.limits import BYTES_PER_CELL

    hm = read_heightmap(input, band=band, height_range=height_range,
                        cellsize=tuple(cellsize) if cellsize else None, scale=scale)
    rows, cols = hm.shape
    nodata_cells = int(np.isnan(hm.z).sum())
    lo, hi = hm.height_range()
    meta = ", ".join(f"{k} {v}" for k, v in hm.meta.items())
    lines = [
        ("file", f"{input}" + (f" ({meta})" if meta else "")),
        ("size", f"{rows} rows × {cols} columns = {rows * cols:,} cells"),
        ("cell size", _cellsize(hm)),
        ("derived", hm.cellsize_source),
        ("CRS", _crs(hm.crs)),
        ("transform", "none" if hm.transform is None else
         f"origin ({hm.transform.c:g}, {hm.transform.f:g}), pixel ({hm.transform.a:g}, {hm.transform.e:g})"),
        ("nodata", ("none" if hm.nodata is None else f"{hm.nodata:g}") + f" ({nodata_cells:,} cells)"),
        ("heights", f"{lo:g} .. {hi:g}" + (f" (× z-factor {z_factor:g} when shading)" if z_factor != 1 else "")),
        ("in memory", f"about {rows * cols * BYTES_PER_CELL / 2**20:,.1f} MiB to shade"),
    ]
    width = max(len(k) for k, _ in lines)
    for key, value in lines:
        click.echo(f"{key + ':':<{width + 2}}{value}")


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
