"""Table 2 of the paper, for the 3-D renderer: frame time with the ILM off and on.

The measuring code of ``benchmarks/bench_render.py`` (and of an
``ilmshade bench --render``), kept in the package so that an installed
ilmshade can run it.

For every mesh size n (grid points) it builds the procedural terrain, its ILM
(D = 8, L = 5), the mesh, uploads it, and then times frames of the same view
with the ILM off and on — interleaved, so both see the same machine load —
each frame waited for with ``ctx.finish()``; the median of ``--frames``
frames after ``--warmup``. Beside them: the paper's Table 2 (lighting time on
a Pentium 4, SPEC §7), and the one-off costs: ILM, mesh build, upload.

It draws through the same headless path as the command line and the tests
(:class:`ilmshade.render3d.offscreen.OffscreenRenderer`, EGL).

See :func:`table_2`.
"""

from __future__ import annotations

import datetime
import os
import platform
import statistics
import time

import numpy as np

#: The paper's Table 2: n → (Lambert, Lambert × ILM) lighting time in ms (C#, Pentium 4 2.4 GHz).
PAPER_TABLE_2 = {10_000: (62, 63), 40_000: (246, 250), 90_000: (551, 560), 160_000: (994, 1000)}

#: Frame time that still gives 30 frames per second, ms.
INTERACTIVE_MS = 1000.0 / 30.0


def machine() -> dict:
    """CPU, cores, library versions and the date."""
    import moderngl
    import numba

    from .. import __version__
    from ..bench import cpu_model

    # moderngl's stubs leave out the module's __version__.
    moderngl_version = moderngl.__version__  # type: ignore[attr-defined]
    return {"cpu": cpu_model(), "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "numba": numba.__version__, "moderngl": moderngl_version,
            "ilmshade": __version__, "date": datetime.date.today().isoformat()}


def timed(fn, *args, **kwargs):
    start = time.perf_counter()
    value = fn(*args, **kwargs)
    return value, time.perf_counter() - start


def _frame_times(renderer, camera, frames: int, warmup: int):
    """Median ms per frame with the ILM off and on, interleaved; and the triangles drawn."""
    from .scene import Shading

    ctx = renderer.ctx
    off, on = Shading(ilm=False), Shading(ilm=True)
    for _ in range(warmup):
        renderer.draw(camera, off)
        renderer.draw(camera, on)
    ctx.finish()
    times: dict[bool, list[float]] = {False: [], True: []}
    for i in range(frames):
        for shading in ((off, on) if i % 2 == 0 else (on, off)):
            begin = time.perf_counter()
            renderer.draw(camera, shading)
            ctx.finish()
            times[shading.ilm].append(time.perf_counter() - begin)
    stats = renderer.scene.stats
    return (1000 * statistics.median(times[False]), 1000 * statistics.median(times[True]),
            stats.triangles, stats.tiles)


#: The close view of the tiled rows: the default view, 3.3 times nearer and 15° lower.
CLOSE_ZOOM, CLOSE_TILT = 0.3, -15.0


def measure(side: int, *, lod, frames: int, warmup: int, size, samples: int, ctx) -> dict:
    """One row: one-off costs and median frame times with the ILM off and on.

    Tiled rows are also timed from a close, low view (near tiles fine, far
    ones coarse), where the level of detail has work to do.
    """
    from ..datasets import mountains_and_valleys
    from ..ilm import intensity_level_map
    from ..lighting import combine, lambert
    from .lod import terrain_geometry
    from .offscreen import OffscreenRenderer

    hm = mountains_and_valleys(side, relief=1000.0, cellsize=30.0)
    ilm, t_ilm = timed(intensity_level_map, hm, 8, 5)
    # CPU per-vertex lighting, the paper's measurement: Lambert, and Lambert × ILM.
    lam, t_lambert = timed(lambert, hm, 315.0, 45.0)
    _, t_combine = timed(combine, lam, ilm)
    geometry, t_mesh = timed(terrain_geometry, hm, ilm, lod=lod)
    tiled = type(geometry).__name__ == "LodTerrain"
    del lam
    start = time.perf_counter()
    renderer = OffscreenRenderer(geometry, size, samples=samples, ctx=ctx)
    ctx.finish()
    t_upload = time.perf_counter() - start
    try:
        camera = renderer.default_camera()
        off_ms, on_ms, triangles, tiles = _frame_times(renderer, camera, frames, warmup)
        row = {"side": side, "n": side * side, "lod": tiled, "tiles": len(geometry.tiles) if tiled else 0,
               "triangles_drawn": triangles, "tiles_drawn": tiles,
               "frame_off_ms": off_ms, "frame_on_ms": on_ms, "ratio": on_ms / off_ms,
               "ilm_ms": 1000 * t_ilm, "mesh_ms": 1000 * t_mesh, "upload_ms": 1000 * t_upload,
               "cpu_lambert_ms": 1000 * t_lambert, "cpu_lambert_ilm_ms": 1000 * (t_lambert + t_combine),
               "frames": frames}
        if tiled:
            close = camera.zoom(CLOSE_ZOOM).orbit(0.0, CLOSE_TILT)
            c_off, c_on, c_tri, c_tiles = _frame_times(renderer, close, frames, warmup)
            row.update(close_off_ms=c_off, close_on_ms=c_on, close_ratio=c_on / c_off,
                       close_triangles=c_tri, close_tiles=c_tiles)
    finally:
        renderer.release()
    return row


def markdown(rows, info, size, samples) -> str:
    """The two tables (full mesh, then tiled) as Markdown."""
    frames = rows[0]["frames"] if rows else 0
    lines = [
        f"Frame time of one {size[0]}×{size[1]} view (MSAA {samples}), median of {frames} frames "
        "after warm-up, ILM off and on interleaved (so both see the same machine load); "
        "procedural terrain (30 m cells, 1000 m relief), D = 8, L = 5, camera from the south 40° up "
        "framing the whole terrain.",
        f"Machine: {info['cpu']}, {info['cores']} cores, renderer {info['renderer']}; "
        f"Python {info['python']}, numpy {info['numpy']}, numba {info['numba']}, "
        f"moderngl {info['moderngl']}, ilmshade {info['ilmshade']}; {info['date']}.",
        "",
        "| n points | triangles drawn | frame, ILM off (ms) | frame, ILM on (ms) | on/off | "
        "paper: Lambert / × ILM (ms) | paper on/off | CPU lighting: Lambert / × ILM (ms) | "
        "ILM (ms) | mesh (ms) | upload (ms) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    full = [r for r in rows if not r["lod"]]
    tiled = [r for r in rows if r["lod"]]
    for r in full:
        paper = PAPER_TABLE_2.get(r["n"])
        paper_text = f"{paper[0]} / {paper[1]}" if paper else "—"
        paper_ratio = f"{paper[1] / paper[0]:.3f}" if paper else "—"
        lines.append(
            f"| {r['n']:,} | {r['triangles_drawn']:,} | {r['frame_off_ms']:.2f} | {r['frame_on_ms']:.2f} | "
            f"{r['ratio']:.3f} | {paper_text} | {paper_ratio} | "
            f"{r['cpu_lambert_ms']:.1f} / {r['cpu_lambert_ilm_ms']:.1f} | {r['ilm_ms']:.0f} | "
            f"{r['mesh_ms']:.0f} | {r['upload_ms']:.0f} |")
    if tiled:
        lines += [
            "",
            f"Tiled with level of detail (geometrical mipmapping, 2-pixel tolerance); the close view "
            f"is {1 / CLOSE_ZOOM:.1f}× nearer and {-CLOSE_TILT:g}° lower.",
            "",
            "| n points | tiles | whole view: triangles | off / on (ms) | on/off | close view: triangles "
            "| off / on (ms) | on/off | ILM (ms) | tiles built (ms) | upload (ms) |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in tiled:
            lines.append(
                f"| {r['n']:,} | {r['tiles']} | {r['triangles_drawn']:,} | "
                f"{r['frame_off_ms']:.2f} / {r['frame_on_ms']:.2f} | {r['ratio']:.3f} | "
                f"{r['close_triangles']:,} | {r['close_off_ms']:.2f} / {r['close_on_ms']:.2f} | "
                f"{r['close_ratio']:.3f} | {r['ilm_ms']:.0f} | {r['mesh_ms']:.0f} | {r['upload_ms']:.0f} |")

    def slowest(r):
        return max(r["frame_off_ms"], r["frame_on_ms"], r.get("close_off_ms", 0), r.get("close_on_ms", 0))

    lines.append("")
    for name, group in (("full mesh", full), ("tiled", tiled)):
        fast = [r["n"] for r in group if slowest(r) <= INTERACTIVE_MS]
        if group:
            lines.append(f"Largest {name} at ≥ 30 frames per second here: "
                         + (f"{max(fast):,} points." if fast else "none measured."))
    lines.append("")
    return "\n".join(lines)


def table_2(sides=(100, 200, 300, 400, 1000, 2048, 4096), lod_sides=(), *, frames: int = 30,
            warmup: int = 5, size=(800, 600), samples: int = 0, echo=None):
    """Measure every size and return ``(markdown, machine, rows)``.

    Parameters
    ----------
    sides : sequence of int
        Grid sides of the full-mesh rows (n = side²).
    lod_sides : sequence of int
        Grid sides drawn in tiles with level of detail.
    frames, warmup : int
        Timed frames per setting (the median is reported) and untimed ones first.
    size : (width, height)
        Picture size.
    samples : int
        Multisample anti-aliasing samples.
    echo : callable(str), optional
        Called with a progress line after each size.
    """
    from ..datasets import mountains_and_valleys
    from ..ilm import intensity_level_map
    from ..lighting import lambert
    from .offscreen import create_context

    if frames < 1 or warmup < 0:
        raise ValueError(f"frames must be at least 1 and warmup at least 0; got {frames}, {warmup}")
    warm = mountains_and_valleys(32)
    intensity_level_map(warm, 8, 5)  # compile the kernels first
    lambert(warm)
    ctx = create_context()
    info = machine()
    info["renderer"] = f"{ctx.info['GL_RENDERER']} ({ctx.info['GL_VERSION']})"
    rows = []
    try:
        for side, lod in [(s, False) for s in sides] + [(s, True) for s in lod_sides]:
            row = measure(side, lod=lod, frames=frames, warmup=warmup, size=tuple(size),
                          samples=samples, ctx=ctx)
            rows.append(row)
            if echo is not None:
                echo(f"n = {row['n']:>11,}: off {row['frame_off_ms']:8.2f} ms, "
                     f"on {row['frame_on_ms']:8.2f} ms, on/off {row['ratio']:.3f}")
    finally:
        ctx.release()
    return markdown(rows, info, size, samples), info, rows
