"""The looks against hillshade and RVT's sky-view factor and openness pictures, on real DEMs.

For each DEM every picture is measured as docs/compare.md ("Looks") sets the goal:

- **tone** under the default light (315°/45°): the share of data cells darker than 64
  of 255, and the mean brightness (gdaldem's bytes, 1..255);
- **depth** under an overhead light: the rank correlation of brightness with each cell's
  height relative to the mean of its k×k neighbourhood (k = 21, 101, 301;
  ``ilmshade.compare.relative_height`` with reach 10, 50, 150), and the depth contrast
  (highest tenth minus deepest tenth by relative height at k = 21);
- **grain** on flat ground (slope under 3°, default light): the mean absolute difference,
  in levels, between a cell and the mean of its 3×3 neighbours.

Pictures: hillshade; the looks ``map``, ``paper`` and ``depth`` (``ilmshade.shade(hm, look=…)``,
the command's bytes), and ``map`` with every scale walked on the grid (``overview=0``); RVT's
sky-view factor (16 directions, radius 10, its 0.6375..1 stretch) and positive openness (the same
rays, its 60..95° stretch). DEMs: the shared 1 m lidar tile, the USGS Jacksboro DEM (3″, about
90 m), matplotlib's topography/bathymetry grid (2′, about 2.4 km × 3.7 km, sea floor included) and
a synthetic 30 m terrain.

Run from the repository root::

    .venv/bin/python benchmarks/looks.py                      # the table (markdown)
    .venv/bin/python benchmarks/looks.py --figure docs/images/looks.png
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
from ilmshade.datasets import jacksboro_dem, mountains_and_valleys, topobathy_dem

LIDAR = Path(__file__).resolve().parents[2] / "shared" / "data" / "lidar_1m_nodata.tif"
REACHES = (10, 50, 150)


def rvt_pictures(hm) -> dict[str, np.ndarray]:
    """RVT's sky-view factor and positive openness pictures (its defaults and stretches), 0..1."""
    import rvt.vis

    nodata = -9999.0
    dem = np.where(np.isnan(hm.z), nodata, hm.z).astype(np.float32)
    out = rvt.vis.sky_view_factor(dem, float(np.mean(hm.dx)), compute_svf=True, compute_opns=True,
                                  svf_n_dir=16, svf_r_max=10, svf_noise=0, no_data=nodata)
    return {"RVT sky-view factor": np.clip((out["svf"] - 0.6375) / (1 - 0.6375), 0, 1),
            "RVT openness": np.clip((out["opns"] - 60.0) / 35.0, 0, 1)}


def pictures(hm, altitude: float) -> dict[str, np.ndarray]:
    light = dict(azimuth=315.0, altitude=altitude)
    out = {"hillshade": ilmshade.lambert(hm, **light)}
    for look in ("map", "paper", "depth"):
        out[f"look {look}"] = ilmshade.shade(hm, **light, look=look)
    # The map look with every scale walked on the grid (--overview-levels 0), against its overviews.
    out["look map, overview 0"] = ilmshade.shade(hm, **light, look="map", overview=0)
    return out


def grain(image: np.ndarray, hm) -> float:
    from ilmshade.compare import _box_sums

    gy, gx = np.gradient(hm.z.astype(np.float64), float(np.median(hm.dy)), float(np.median(hm.dx)))
    flat = np.isfinite(image) & (np.degrees(np.arctan(np.hypot(gx, gy))) < 3.0)
    levels = 1 + 254 * np.nan_to_num(image)
    ok = np.isfinite(image)
    mean = _box_sums(np.where(ok, levels, 0), 1) / np.maximum(_box_sums(ok.astype(float), 1), 1)
    return float(np.mean(np.abs(levels - mean)[flat])) if flat.any() else float("nan")


def measure(hm) -> list[tuple[str, dict]]:
    relatives = [relative_height(hm, reach) for reach in REACHES]
    lit, top = pictures(hm, 45.0), pictures(hm, 90.0)
    rvt = rvt_pictures(hm)
    lit.update(rvt)
    top.update(rvt)  # RVT's pictures have no light
    rows = []
    for name in lit:
        image = np.asarray(lit[name], dtype=np.float32)
        ok = np.isfinite(image)
        levels = np.rint(1 + 254 * np.clip(image[ok], 0, 1))
        overhead = np.asarray(top[name], dtype=np.float32)
        ranks = []
        for relative in relatives:
            valid = np.isfinite(relative) & np.isfinite(overhead)
            ranks.append(spearman(overhead[valid], relative[valid]))
        rows.append((name, {"dark": float(np.mean(levels < 64) * 100), "mean": float(levels.mean()),
                            "ranks": ranks, "contrast": depth_contrast(overhead, relatives[0]),
                            "grain": grain(image, hm)}))
    return rows


def dems():
    out = []
    if LIDAR.exists():
        out.append(("1 m lidar tile", ilmshade.read_heightmap(LIDAR)))
    out += [("Jacksboro, 3″ (~90 m)", jacksboro_dem()),
            ("synthetic, 30 m", mountains_and_valleys(600, cellsize=30.0, relief=1500.0)),
            ("topography and bathymetry, 2′ (~2.4 km)", topobathy_dem())]
    return out


def figure(path: Path, chosen) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ilmshade.encoding import intensity_to_byte

    columns = ["hillshade", "look paper", "look depth", "look map"]
    fig, axes = plt.subplots(len(chosen), len(columns), figsize=(3.6 * len(columns), 3.8 * len(chosen)),
                             squeeze=False)
    for row, (name, hm) in enumerate(chosen):
        images = pictures(hm, 45.0)
        side = min(400, *hm.shape)
        r0, c0 = (hm.shape[0] - side) // 2, (hm.shape[1] - side) // 2
        for col, key in enumerate(columns):
            ax = axes[row][col]
            ax.imshow(intensity_to_byte(images[key])[r0:r0 + side, c0:c0 + side], cmap="gray", vmin=0, vmax=255,
                      interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{key}\n{name}" if col == 0 else key, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figure", type=Path, default=None, help="Also write the looks side by side (PNG)")
    args = parser.parse_args(argv)
    from importlib.metadata import version

    print(f"# looks — {datetime.date.today()}, {platform.machine()}, ilmshade {ilmshade.__version__}, "
          f"rvt-py {version('rvt-py')}\n")
    chosen = dems()
    for name, hm in chosen:
        print(f"### {name}: {hm.shape[0]} × {hm.shape[1]} cells\n")
        print("| picture | cells < 64 | mean | rank k=21 | k=101 | k=301 | depth contrast | grain |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|")
        for label, m in measure(hm):
            ranks = " | ".join(f"{r:.3f}" for r in m["ranks"])
            print(f"| {label} | {m['dark']:.1f}% | {m['mean']:.0f} | {ranks} | {m['contrast']:.1f} | "
                  f"{m['grain']:.2f} |")
        print()
        sys.stdout.flush()
    if args.figure is not None:
        figure(args.figure, [d for d in chosen if "synthetic" not in d[0]])
    return 0


if __name__ == "__main__":
    sys.exit(main())
