"""Does depth show? ilmshade's default shading against RVT's sky-view factor, on real DEMs.

For each DEM, under an overhead light (so Lambert sees the slope only, not its
aspect), every picture is scored twice against each cell's height relative to
its 21 × 21-cell neighbourhood (``ilmshade.compare.relative_height``, reach 10):

- **depth contrast**: the mean 8-bit brightness of the highest tenth of the cells
  minus that of the deepest tenth (``ilmshade.compare.depth_contrast``);
- **rank score**: the Spearman correlation of brightness with relative height
  (``ilmshade.compare.spearman``).

Pictures: plain hillshade; the paper's ``shade`` (D = 8, L = 5, eq. 6); the depth look of
``ilmshade shade`` (auto reach, horizon rule, contrast auto, strength 0.85); and RVT's
sky-view factor with RVT's defaults (16 directions, radius 10, no noise removal) in its
default 8-bit stretch (0.6375..1 → 0..255).

Run from the repository root::

    .venv/bin/python benchmarks/depth_contrast.py                   # Jacksboro, and the lidar tile if present
    .venv/bin/python benchmarks/depth_contrast.py path/to/dem.tif   # any DEMs
    .venv/bin/python benchmarks/depth_contrast.py --crops docs/images/depth_before_after.png
"""

from __future__ import annotations

import argparse
import datetime
import platform
import sys
from pathlib import Path

import numpy as np

import ilmshade
from ilmshade.compare import depth_contrast, relative_height, spearman
from ilmshade.datasets import jacksboro_dem

#: The lidar tile of the test data, where the repository sits beside it.
LIDAR = Path(__file__).resolve().parents[2] / "shared" / "data" / "lidar_1m_nodata.tif"

#: RVT's default visualisation stretch of the sky-view factor.
RVT_SVF_STRETCH = (0.6375, 1.0)

REACH = 10


def rvt_svf(hm) -> np.ndarray:
    """RVT's sky-view factor with its defaults, in its 8-bit stretch, as intensity 0..1."""
    import rvt.vis

    nodata = -9999.0
    dem = np.where(np.isnan(hm.z), nodata, hm.z).astype(np.float32)
    svf = rvt.vis.sky_view_factor(dem, float(np.mean(hm.dx)), svf_n_dir=16, svf_r_max=10, svf_noise=0,
                                  no_data=nodata)["svf"]
    low, high = RVT_SVF_STRETCH
    return np.clip((svf - low) / (high - low), 0.0, 1.0)


def pictures(hm) -> dict[str, np.ndarray]:
    light = dict(azimuth=315.0, altitude=90.0)
    return {
        "hillshade": ilmshade.lambert(hm, **light),
        "paper's shade (D=8, L=5, eq. 6)": ilmshade.shade(hm, **light),
        "ilmshade shade --look depth": ilmshade.shade(hm, **light, levels="auto", rule="angle", contrast="auto",
                                                 strength=0.85),
        "RVT sky-view factor, default stretch": rvt_svf(hm),
    }


def measure(name: str, hm) -> list[str]:
    relative = relative_height(hm, REACH)
    ok = np.isfinite(relative)
    rows = [f"### {name} — {hm.shape[0]} × {hm.shape[1]} cells of {float(np.median(hm.dy)):.3g} m", "",
            "| picture | depth contrast (levels of 255) | rank score |", "|---|---:|---:|"]
    for label, image in pictures(hm).items():
        image = np.asarray(image, dtype=np.float32)
        valid = ok & np.isfinite(image)
        rows.append(f"| {label} | {depth_contrast(image, relative):.1f} | "
                    f"{spearman(image[valid], relative[valid]):.3f} |")
    return rows + [""]


def crops(dems, path: Path) -> None:
    """Before/after crops under the default light (315°/45°): hillshade, the paper's shade, the default."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ilmshade.encoding import intensity_to_byte

    light = dict(azimuth=315.0, altitude=45.0)
    columns = [("hillshade", lambda hm: ilmshade.lambert(hm, **light)),
               ("the paper's shade (D=8, L=5, eq. 6)", lambda hm: ilmshade.shade(hm, **light)),
               ("ilmshade shade --look depth", lambda hm: ilmshade.shade(
                   hm, **light, levels="auto", rule="angle", contrast="auto", strength=0.85))]
    fig, axes = plt.subplots(len(dems), len(columns), figsize=(4 * len(columns), 4.3 * len(dems)),
                             squeeze=False)
    for row, (name, hm) in enumerate(dems):
        side = min(300, *hm.shape)
        window = (slice(0, side), slice(0, side)) if "Jacksboro" in name else \
            (slice(300, 300 + side), slice(350, 350 + side))
        for col, (title, make) in enumerate(columns):
            ax = axes[row][col]
            ax.imshow(intensity_to_byte(make(hm))[window], cmap="gray", vmin=0, vmax=255,
                      interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{title}\n{name}" if col == 0 else title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dems", nargs="*", type=Path, help="DEM files (default: Jacksboro and the lidar tile)")
    parser.add_argument("--crops", type=Path, default=None,
                        help="Also write a PNG of 300-cell crops before/after under the default light")
    args = parser.parse_args(argv)
    dems = [(path.name, ilmshade.read_heightmap(path)) for path in args.dems]
    if not dems:
        dems = [("USGS Jacksboro DEM (matplotlib)", jacksboro_dem())]
        if LIDAR.exists():
            dems.append(("1 m lidar tile (RVT's test data)", ilmshade.read_heightmap(LIDAR)))
    from importlib.metadata import version

    print(f"# depth contrast — {datetime.date.today()}, {platform.processor() or platform.machine()}, "
          f"ilmshade {ilmshade.__version__}, rvt-py {version('rvt-py')}; light overhead, "
          f"relative height within {REACH} cells\n")
    for name, hm in dems:
        print("\n".join(measure(name, hm)))
    if args.crops is not None:
        crops(dems, args.crops)
    return 0


if __name__ == "__main__":
    sys.exit(main())
