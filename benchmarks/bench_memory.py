"""Peak memory and wall time of ``ilmshade shade`` with its defaults, against ``info``'s estimate.

For each SIZE, a synthetic float32 tiled GeoTIFF (benchmarks/synthetic_dem.py) is shaded in
memory and streamed (``--chunks CHUNKS``), each as its own process under ``/usr/bin/time -v``
(maximum resident set size), and set beside ``io.limits.shade_peak`` / ``streamed_peak``, the
numbers ``ilmshade info`` prints. Streamed and in-memory outputs are compared cell for cell.

Usage::

    .venv/bin/python benchmarks/bench_memory.py --sizes 4000 8000 12000
    .venv/bin/python benchmarks/bench_memory.py --sizes 4000 --streamed-only --extra --rule height -L 5
"""

from __future__ import annotations

import argparse
import datetime
import re
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from synthetic_dem import write_dem  # noqa: E402

ILMSHADE = str(Path(sys.executable).with_name("ilmshade"))


def measured(command: list[str]) -> tuple[float, int]:
    """(seconds, max RSS bytes) of one process under /usr/bin/time -v."""
    run = subprocess.run(["/usr/bin/time", "-v", *command], capture_output=True, text=True, check=True)
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", run.stderr).group(1)) * 1024
    clock = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", run.stderr).group(1)
    seconds = sum(float(part) * 60**i for i, part in enumerate(reversed(clock.split(":"))))
    return seconds, rss


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[4000, 8000])
    parser.add_argument("--chunks", type=int, default=2048)
    parser.add_argument("--streamed-only", action="store_true")
    parser.add_argument("--extra", nargs=argparse.REMAINDER, default=[], help="more options for shade")
    args = parser.parse_args()

    import numpy as np
    import rasterio

    from ilmshade.io.limits import shade_peak, streamed_peak
    from ilmshade.looks import DEFAULT_LOOK, LOOKS
    from ilmshade.tiled import WindowProduct
    from ilmshade.tiled.runners import tiles_at_once

    print(f"# {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, shade {' '.join(args.extra)}")
    print("| size | path | wall s | peak MiB | estimate MiB | estimate / peak |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for size in args.sizes:
            dem = write_dem(size, Path(folder) / f"dem{size}.tif")
            outputs = {}
            look = LOOKS[DEFAULT_LOOK]
            halo = WindowProduct("ilm", look.ilm).halo_for((size, size))
            runs = {"streamed": ["--chunks", str(args.chunks)]}
            if not args.streamed_only:
                runs = {"in memory": [], **runs}
            for path, flags in runs.items():
                out = Path(folder) / f"out{size}{len(outputs)}.tif"
                seconds, rss = measured([ILMSHADE, "shade", str(dem), str(out), "-q", *flags, *args.extra])
                estimate = (shade_peak(size, size) if not flags else
                            streamed_peak(args.chunks, halo, tiles_at_once(None, None)[0], shape=(size, size),
                                          keeps_levels=not args.extra))
                print(f"| {size}² | {path} | {seconds:.1f} | {rss / 2**20:.0f} | {estimate / 2**20:.0f} | "
                      f"{estimate / rss:.2f} |", flush=True)
                outputs[path] = out
            if len(outputs) == 2:
                with rasterio.open(outputs["in memory"]) as a, rasterio.open(outputs["streamed"]) as b:
                    assert np.array_equal(a.read(), b.read()), "streamed and in-memory outputs differ"
            for out in outputs.values():
                out.unlink()
            dem.unlink()


if __name__ == "__main__":
    main()
