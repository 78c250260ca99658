"""Fixed outputs of every public function, as hashes: the results before and after a refactoring.

``python tests/golden.py`` writes ``tests/data/golden.json``;
``tests/test_golden.py`` recomputes every entry and compares. The hashes are of the exact
bytes of the float32 (or uint8) results, so they hold on the machine they were taken on:
numba may pick other vector instructions on another CPU. Rewrite the file only when a
change of results is intended, and say so in the commit.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).parent / "data" / "golden.json"


def _terrains():
    from ilmshade.datasets import jacksboro_dem, mountains_and_valleys

    hills = mountains_and_valleys(120, seed=3)
    holes = hills.z.copy()
    holes[40:47, 60:70] = np.nan
    from ilmshade.terrain import Heightmap

    return {"hills": hills, "jacksboro": jacksboro_dem(),
            "holes": Heightmap(holes, dy=hills.dy, dx=hills.dx)}


def _cases():
    """name → callable(heightmap) of every public function with a spread of parameters."""
    from types import SimpleNamespace

    from ilmshade import horizon, ilm, lighting

    m = SimpleNamespace(intensity_level_map=ilm.intensity_level_map, lambert=lighting.lambert,
                        lambert_bytes=lighting.lambert_bytes, shade=lighting.shade,
                        shade_color=lighting.shade_color, sky_view_factor=horizon.sky_view_factor,
                        positive_openness=horizon.positive_openness)
    return {
        "ilm": lambda h: m.intensity_level_map(h),
        "ilm_d4_l3": lambda h: m.intensity_level_map(h, directions=4, levels=3),
        "ilm_d16_l7_angle": lambda h: m.intensity_level_map(h, directions=16, levels=7, rule="angle"),
        "ilm_multi": lambda h: m.intensity_level_map(h, levels=(3, 9, 27), weights="linear"),
        "ilm_numpy": lambda h: m.intensity_level_map(h, levels=4, backend="numpy"),
        "ilm_step": lambda h: m.intensity_level_map(h, levels=6, step=1.5, z_factor=2.0),
        "lambert": lambda h: m.lambert(h),
        "lambert_low": lambda h: m.lambert(h, azimuth=100, altitude=12, z_factor=3.0),
        "lambert_bytes": lambda h: m.lambert_bytes(h),
        "lambert_multidirectional": lambda h: m.lambert(h, altitude=30, mode="multidirectional"),
        "lambert_combined_zt": lambda h: m.lambert(h, mode="combined", algorithm="zevenbergen-thorne"),
        "lambert_bytes_igor_nodata": lambda h: m.lambert_bytes(h, mode="igor", edges="nodata"),
        "shade_multidirectional": lambda h: m.shade(h, levels=3, mode="multidirectional"),
        "shade": lambda h: m.shade(h),
        "shade_half": lambda h: m.shade(h, strength=0.5, levels=9, altitude=90),
        "shade_color_gray": lambda h: m.shade_color(h),
        # "relative" is the percent-of-range ramp "hypsometric" named before the ramps went into metres.
        "shade_color_hyps": lambda h: m.shade_color(h, "relative", levels=4),
        "svf": lambda h: m.sky_view_factor(h),
        "openness": lambda h: m.positive_openness(h, 8, 6, sampling="rvt"),
    }


def _digest(array) -> str:
    array = np.ascontiguousarray(np.asarray(array))
    return f"{array.dtype}{list(array.shape)}:" + hashlib.sha256(array.tobytes()).hexdigest()[:32]


def compute() -> dict[str, str]:
    """Every case on every terrain: ``"case/terrain" → dtype, shape and hash``."""
    out = {}
    for tname, terrain in _terrains().items():
        for cname, case in _cases().items():
            out[f"{cname}/{tname}"] = _digest(case(terrain))
    return out


if __name__ == "__main__":
    GOLDEN.write_text(json.dumps(compute(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {len(json.loads(GOLDEN.read_text()))} hashes to {GOLDEN}", file=sys.stderr)
