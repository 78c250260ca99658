"""Depth shows on real DEMs: the default shading reads deeper than RVT's sky-view factor (issue 13).

Under an overhead light, against each cell's height relative to its 21 × 21
neighbourhood: the depth contrast (8-bit brightness of the highest tenth of
the cells minus the deepest tenth) and the rank score (Spearman) of
``ilmshade shade``'s default are at least those of RVT's sky-view factor in
RVT's default 8-bit stretch, and far above the paper's own combination.
benchmarks/depth_contrast.py prints the same numbers; docs/compare.md has them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rvt.vis

import ilmshade
from ilmshade.compare import depth_contrast, relative_height, spearman
from ilmshade.datasets import jacksboro_dem, topobathy_dem

LIDAR = Path(__file__).resolve().parents[2] / "shared" / "data" / "lidar_1m_nodata.tif"

#: The DEMs at hand: Jacksboro always; the 1 m lidar tile where the test data sits beside the clone.
DEMS = {"jacksboro": jacksboro_dem} | ({"lidar": lambda: ilmshade.read_heightmap(LIDAR)} if LIDAR.exists() else {})


def scores(image, relative):
    image = np.asarray(image, dtype=np.float32)
    ok = np.isfinite(relative) & np.isfinite(image)
    return depth_contrast(image, relative), spearman(image[ok], relative[ok])


@pytest.mark.parametrize("name", sorted(DEMS))
def test_the_default_shows_depth_at_least_as_rvts_sky_view_factor(name):
    hm = DEMS[name]()
    relative = relative_height(hm, 10)
    default = ilmshade.shade(hm, 315, 90, look="depth")  # the default before the map look
    paper = ilmshade.shade(hm, 315, 90)
    dem = np.where(np.isnan(hm.z), -9999.0, hm.z).astype(np.float32)
    svf = rvt.vis.sky_view_factor(dem, float(np.mean(hm.dx)), svf_n_dir=16, svf_r_max=10, svf_noise=0,
                                  no_data=-9999.0)["svf"]
    rvt_picture = np.clip((svf - 0.6375) / (1 - 0.6375), 0, 1)
    ours, theirs, papers = scores(default, relative), scores(rvt_picture, relative), scores(paper, relative)
    assert ours[0] >= theirs[0] and ours[1] >= theirs[1], (ours, theirs)
    assert ours[0] > 3 * papers[0]  # the paper's eq. 6 barely shows depth on real slopes


# --- the map look: a base map in which depth reads at every scale (issue 23) ------------------

#: The DEMs the map look's goal is held on: real DEMs of three resolutions (the lidar tile where present).
MAP_DEMS = DEMS | {"topobathy": topobathy_dem}


def _rvt_pictures(hm):
    dem = np.where(np.isnan(hm.z), -9999.0, hm.z).astype(np.float32)
    out = rvt.vis.sky_view_factor(dem, float(np.mean(hm.dx)), compute_svf=True, compute_opns=True, svf_n_dir=16,
                                  svf_r_max=10, svf_noise=0, no_data=-9999.0)
    return np.clip((out["svf"] - 0.6375) / (1 - 0.6375), 0, 1), np.clip((out["opns"] - 60.0) / 35.0, 0, 1)


def _ranks(image, relatives):
    out = []
    for relative in relatives:
        ok = np.isfinite(relative) & np.isfinite(image)
        out.append(spearman(image[ok], relative[ok]))
    return out


@pytest.mark.parametrize("name", sorted(MAP_DEMS))
def test_the_map_look_is_a_light_base_map_that_reads_depth_at_every_scale(name):
    hm = MAP_DEMS[name]()
    lit = ilmshade.shade(hm, 315, 45, look="map")
    levels = np.rint(1 + 254 * lit[np.isfinite(lit)])
    assert np.mean(levels < 64) <= 0.02 and levels.mean() >= 140, (np.mean(levels < 64), levels.mean())
    relatives = [relative_height(hm, reach) for reach in (10, 50, 150)]  # k = 21, 101, 301
    overhead = ilmshade.shade(hm, 315, 90, look="map")
    svf, openness = _rvt_pictures(hm)
    ours, sky, opens = _ranks(overhead, relatives), _ranks(svf, relatives), _ranks(openness, relatives)
    assert all(a >= b for a, b in zip(ours, sky)), (ours, sky)
    assert ours[1] >= opens[1] and ours[2] >= opens[2], (ours, opens)
    assert depth_contrast(overhead, relatives[0]) >= depth_contrast(svf, relatives[0])
