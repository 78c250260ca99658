"""The 3-D defaults on a CPU-only machine: frame time, orbit, the viewer, Table 2 with shadows.

On a 1000×1000 DEM (the 1 m lidar tile of ``../shared/data`` when present, else the procedural
terrain) and a 4000×4000 procedural one:

- one 800×600 frame with the command line's defaults (level of detail chosen from the picture,
  shadows, ambient 0.25, the base, the sky) against the full mesh (``--lod off``, no extras):
  the median of ``--frames`` frames after a warm-up (the first frame draws the shadow map,
  once per light: timed apart), each waited for and read back;
- Table 2 in 3-D with shadows on: the same frame with the ILM off and on, interleaved;
- ``ilmshade orbit IN turn.gif --frames 120 --size 480 360`` end to end, as a process;
- the viewer (``ilmshade view``'s :func:`~ilmshade.render3d.viewer.run_viewer`, headless window,
  800×600, its defaults): frames per second from the time of 62 frames against the time of 2,
  the geometry built once beforehand (so building and uploading cancel out).

Run: ``.venv/bin/python benchmarks/bench_look.py [--frames 20]``; prints Markdown tables.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

LIDAR = Path(__file__).resolve().parents[2] / "shared" / "data" / "lidar_1m_nodata.tif"


def _terrain(side: int):
    from ilmshade.datasets import mountains_and_valleys
    from ilmshade.io import read_heightmap

    if side == 1000 and LIDAR.exists():
        return read_heightmap(LIDAR), "1 m lidar tile (1000²)"
    return mountains_and_valleys(side, seed=3), f"procedural {side}²"


def _frames(renderer, camera, shading, count: int) -> float:
    times = []
    for _ in range(count):
        start = time.perf_counter()
        renderer.render(camera, shading)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def frame_table(frames: int) -> str:
    from ilmshade.contrast import resolve_contrast
    from ilmshade.ilm import intensity_level_map
    from ilmshade.render3d.lod import terrain_geometry
    from ilmshade.render3d.look import SKY, SOIL, default_exaggeration, terrain_base
    from ilmshade.render3d.offscreen import OffscreenRenderer
    from ilmshade.render3d.scene import Shading

    lines = ["### One 800×600 frame (ms, median, drawn and read back)", "",
             "| terrain | what | triangles | first frame | frame | ILM on / off (shadows on) |",
             "|---|---|---:|---:|---:|---:|"]
    for side in (1000, 4000):
        hm, name = _terrain(side)
        z, _ = default_exaggeration(hm)
        ilm = intensity_level_map(hm, 8, 10, rule="angle", z_factor=z)
        stretch = resolve_contrast("auto", ilm)
        look = Shading(strength=0.85, contrast=stretch, shadows=True, ambient=0.25)
        for what, lod, shading, extras in (("defaults", "auto", look, True),
                                           ("full mesh, no extras", False, Shading(strength=0.85,
                                                                                   contrast=stretch), False)):
            if side == 4000 and lod is False:
                continue  # 32 million triangles: seconds a frame
            geometry = terrain_geometry(hm, ilm, z, lod=lod, viewport=(800, 600))
            with OffscreenRenderer(geometry, (800, 600), samples=4,
                                   background=SKY if extras else (0.80, 0.85, 0.91)) as r:
                if extras:
                    r.scene.set_base(terrain_base(hm, z), SOIL)
                camera = r.default_camera()
                start = time.perf_counter()
                r.render(camera, shading)
                first = time.perf_counter() - start
                frame = _frames(r, camera, shading, frames)
                ratio = ""
                if extras:
                    on, off = [], []
                    for _ in range(frames):  # interleaved
                        on.append(_frames(r, camera, shading, 1))
                        off.append(_frames(r, camera, Shading(**{**shading.__dict__, "ilm": False}), 1))
                    ratio = f"{statistics.median(on) / statistics.median(off):.3f}"
                triangles = r.scene.stats.triangles
            lines.append(f"| {name} | {what} | {triangles:,} | {first * 1000:.0f} | {frame * 1000:.0f} | {ratio} |")
    return "\n".join(lines)


def _cli(*args) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "ilmshade", *map(str, args)], check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def process_table() -> str:
    from ilmshade.io import write_raster

    lines = ["### Whole processes (s)", "", "| command | terrain | time | frames per second |", "|---|---|---:|---:|"]
    with tempfile.TemporaryDirectory() as tmp:
        for side in (1000, 4000):
            hm, name = _terrain(side)
            dem = Path(tmp) / f"dem{side}.tif"
            write_raster(dem, hm, kind="height")
            if side == 1000:
                t = _cli("orbit", dem, Path(tmp) / "turn.gif", "--frames", 120, "--size", 480, 360, "-q")
                lines.append(f"| `orbit --frames 120 --size 480 360` | {name} | {t:.1f} | |")
            fps = viewer_fps(hm)
            lines.append(f"| viewer, headless 800×600, 62 frames against 2 | {name} | | {fps:.0f} |")
    return "\n".join(lines)


def viewer_fps(hm) -> float:
    from ilmshade.contrast import resolve_contrast
    from ilmshade.ilm import intensity_level_map
    from ilmshade.render3d.lod import terrain_geometry
    from ilmshade.render3d.look import default_exaggeration
    from ilmshade.render3d.viewer import ViewerSettings, run_viewer

    z, _ = default_exaggeration(hm)
    settings = ViewerSettings(z_factor=z)
    ilm = intensity_level_map(hm, z_factor=z, params=settings.ilm_params)
    settings = ViewerSettings(z_factor=z, stretch=resolve_contrast(settings.contrast, ilm))
    geometry = terrain_geometry(hm, ilm, z, viewport=(800, 600))
    times = {}
    for frames in (2, 62, 2, 62):
        start = time.perf_counter()
        run_viewer(hm, settings, geometry=geometry, window="headless", size=(800, 600), frames=frames)
        times.setdefault(frames, []).append(time.perf_counter() - start)
    return 60 / max(min(times[62]) - min(times[2]), 1e-9)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20)
    args = parser.parse_args()
    from ilmshade.bench import machine

    info = machine()
    print(f"Machine: {info['cpu']}, {info['cores']} cores; {info['date']}\n")
    print(frame_table(args.frames), "\n")
    print(process_table())
    np.seterr(all="ignore")


if __name__ == "__main__":
    main()
