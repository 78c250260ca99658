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
from ilmshade.datasets import jacksboro_dem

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
    default = ilmshade.shade(hm, 315, 90, levels="auto", rule="angle", contrast="auto", strength=0.85)
    paper = ilmshade.shade(hm, 315, 90)
    dem = np.where(np.isnan(hm.z), -9999.0, hm.z).astype(np.float32)
    svf = rvt.vis.sky_view_factor(dem, float(np.mean(hm.dx)), svf_n_dir=16, svf_r_max=10, svf_noise=0,
                                  no_data=-9999.0)["svf"]
    rvt_picture = np.clip((svf - 0.6375) / (1 - 0.6375), 0, 1)
    ours, theirs, papers = scores(default, relative), scores(rvt_picture, relative), scores(paper, relative)
    assert ours[0] >= theirs[0] and ours[1] >= theirs[1], (ours, theirs)
    assert ours[0] > 3 * papers[0]  # the paper's eq. 6 barely shows depth on real slopes
