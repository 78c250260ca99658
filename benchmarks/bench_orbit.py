"""``ilmshade orbit IN OUT --frames 120``: the animation's size and time, GIF beside MP4.

On the 1 m lidar tile of ``../shared/data`` when present (else the procedural 1000² terrain),
with the command line's defaults (D = 8, ``-L auto``, contrast auto, -z chosen, shadows, ambient,
base, sky, MSAA 4), each case run as a whole process (start-up, reading, the ILM, the frames,
encoding, the atomic write):

- a GIF at its default size (480×360);
- a GIF at 800×600;
- an MP4 at its default size (800×600, H.264 through imageio-ffmpeg).

Reports the median wall time of ``--repeats`` runs and the file's size.

Run: ``.venv/bin/python benchmarks/bench_orbit.py [--frames 120] [--repeats 1]``; prints a
Markdown table.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

LIDAR = Path(__file__).resolve().parents[2] / "shared" / "data" / "lidar_1m_nodata.tif"

#: (label, file name, extra options)
CASES = (
    ("GIF, default size 480×360", "turn.gif", ()),
    ("GIF, --size 800 600", "turn800.gif", ("--size", "800", "600")),
    ("MP4, default size 800×600", "turn.mp4", ()),
)


def _input(folder: Path) -> tuple[Path, str]:
    if LIDAR.exists():
        return LIDAR, "1 m lidar tile (1000²)"
    import numpy as np

    from ilmshade.datasets import mountains_and_valleys

    path = folder / "dem1000.npy"
    np.save(path, mountains_and_valleys(1000, seed=3).z.astype(np.float32))
    return path, "procedural 1000² (no lidar tile here)"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        dem, name = _input(folder)
        print(f"{name}, `ilmshade orbit IN OUT --frames {args.frames}`, whole process, "
              f"median of {args.repeats}\n")
        print("| output | size | time |")
        print("|---|---:|---:|")
        for label, file_name, extra in CASES:
            out = folder / file_name
            times = []
            for _ in range(args.repeats):
                start = time.perf_counter()
                subprocess.run([sys.executable, "-m", "ilmshade", "orbit", str(dem), str(out),
                                "--frames", str(args.frames), "--overwrite", "-q", *extra], check=True)
                times.append(time.perf_counter() - start)
            size = out.stat().st_size / 1e6
            print(f"| {label} | {size:.1f} MB | {statistics.median(times):.1f} s |")


if __name__ == "__main__":
    main()
