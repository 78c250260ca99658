"""``ilmshade bench``: the paper's Tables 1 and 2 reproduced, peers, scaling, memory, start-up."""

from __future__ import annotations

from pathlib import Path

import click

from .pipeline import reports_errors


@click.command("bench")
@click.option("--quick", is_flag=True, help="Small sizes only, no peers: a minute-long smoke run.")
@click.option("--output", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the report as Markdown to this file (e.g. docs/benchmarks.md).")
@click.option("--plot", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the scaling plot (ns per cell·direction·level) as a PNG.")
@click.option("--render", "render", is_flag=True,
              help="Also Table 2 in 3-D: frame time of the rendered mesh with the ILM off and on "
                   "(needs EGL; see docs/rendering.md).")
@click.option("--overwrite", is_flag=True, help="Replace --output / --plot if they exist.")
@reports_errors
def bench(quick, output, plot, render, overwrite):
    """Measure ilmshade on this machine and print Markdown tables.

    Table 1 (ILM build time beside the paper's, and the speed-up over the
    numpy reference), Table 2 (Lambert vs Lambert × a stored ILM per frame),
    the ILM against RVT's sky-view factor and the command line against
    gdaldem hillshade (when installed), the cost per cell·direction·level
    against n and L, what skipping unoccluded cells saves, peak memory and
    start-up time. Medians of several runs after a warm-up; machine,
    versions and date are stated. The full run takes several minutes.

    \b
    Examples:
      ilmshade bench --quick
      ilmshade bench --render
      ilmshade bench --output docs/benchmarks.md --plot docs/images/scaling.png --overwrite
    """
    import contextlib

    from ..bench import run_all
    from ..errors import OutputError
    from ..io.atomic import atomic_output

    if plot is not None:  # the plot's format, before minutes of benchmarks rather than after
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        formats = FigureCanvasAgg.get_supported_filetypes()
        if plot.suffix[1:].lower() not in formats:
            raise OutputError(f"--plot {plot}: cannot write '{plot.suffix}' plots; name a .png file "
                              f"(or .{', .'.join(sorted(set(formats) - {'png'}))})")
    for path in (output, plot):
        if path is None:
            continue
        if not path.parent.is_dir():
            raise OutputError(f"output folder {path.parent} does not exist; create it first")
        if path.exists() and not overwrite:
            raise OutputError(f"{path} exists; pass --overwrite to replace it")
    with contextlib.ExitStack() as stack:
        plot_tmp = None if plot is None else stack.enter_context(atomic_output(plot, overwrite=overwrite))
        report = run_all(quick, plot=plot_tmp, echo=click.echo)
        if render:
            from ..render3d.benchmark import table_2

            sides = (50, 100) if quick else (100, 200, 300, 400, 1000, 2048)
            text = table_2(sides, frames=5 if quick else 30, warmup=2 if quick else 5,
                           size=(320, 240) if quick else (800, 600))[0]
            click.echo(text)
            report += "\n" + text
        if output is not None:
            out_tmp = stack.enter_context(atomic_output(output, overwrite=overwrite))
            Path(out_tmp).write_text("# Benchmarks\n\n" + report, encoding="utf-8")
    for path in (output, plot):
        if path is not None:
            click.echo(f"wrote {path}")
