"""The figures beyond the paper: star artefacts, the two rules of v(i), the multi-scale ILM."""

import numpy as np
import pytest

from ilmshade import Heightmap, intensity_level_map
from ilmshade.errors import OutputError
from ilmshade.figures import (
    RULE_PROFILE,
    RULE_PROFILE_CELLSIZE,
    figure_multiscale,
    figure_rule_profile,
    figure_star_artefacts,
    narrow_peak,
    profile_levels,
    ring_variation,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


# ring_variation ------------------------------------------------------------------------------

def test_ring_variation_hand_worked_with_diagonals():
    # Radius 1 ± 0.5 around the centre of a 5×5 map: the four axis neighbours (distance 1) and
    # the four diagonals (√2 ≈ 1.41); the next cells out are 2 away. 1 − ILM is 0.2 on the axes
    # and 0.4 on the diagonals: mean 0.3, population standard deviation 0.1.
    ilm = np.zeros((5, 5))
    ilm[1:4, 1:4] = 0.6
    ilm[[1, 2, 2, 3], [2, 1, 3, 2]] = 0.8
    assert ring_variation(ilm, (2, 2), 1.0) == pytest.approx(0.1 / 0.3)


def test_ring_variation_leaves_out_nodata_and_off_centre_rings():
    ilm = np.full((5, 7), 0.5)
    ilm[2, 4] = 0.9  # on the ring around (2, 3): 1 − ILM is 0.1 there, 0.5 elsewhere
    ilm[1, 3] = np.nan
    # Ring cells: (2, 2), (2, 4), (3, 3) — (1, 3) is nodata. Values 0.5, 0.1, 0.5.
    values = np.array([0.5, 0.1, 0.5])
    assert ring_variation(ilm, (2, 3), 1.0, width=0.25) == pytest.approx(values.std() / values.mean())


def test_ring_variation_of_an_even_ring_is_zero():
    yy, xx = np.mgrid[0:9, 0:9]
    assert ring_variation(np.full((9, 9), 0.9), (4, 4), 3) == pytest.approx(0.0, abs=1e-12)
    assert ring_variation(np.ones((9, 9)), (4, 4), 3) == 0.0  # nothing darkened: no variation
    ilm = 1 - 0.01 * np.hypot(yy - 4, xx - 4)  # depends on the distance alone
    assert ring_variation(ilm, (4, 4), 3, width=0.01) == pytest.approx(0.0, abs=1e-12)


def test_ring_variation_rejects_an_empty_ring():
    with pytest.raises(ValueError, match="no valid cell"):
        ring_variation(np.ones((5, 5)), (2, 2), 10)
    with pytest.raises(ValueError, match="width"):
        ring_variation(np.ones((5, 5)), (2, 2), 1, width=0)


# Star artefacts ------------------------------------------------------------------------------

def test_narrow_peak_is_rotationally_symmetric():
    hm = narrow_peak()
    z = hm.z
    assert hm.shape == (101, 101)
    assert z[50, 50] == pytest.approx(100.0)
    np.testing.assert_array_equal(z, z.T)
    np.testing.assert_array_equal(z, z[::-1])
    np.testing.assert_array_equal(z, z[:, ::-1])
    assert z[50, 53] == pytest.approx(100 / np.e, rel=1e-6)  # 1/e at sigma = 3 cells
    assert z[0, 0] < 1e-20  # flat ground at the edges


def test_angle_sectors_even_out_the_ring_around_a_narrow_peak():
    hm = narrow_peak()
    cv = {d: ring_variation(intensity_level_map(hm, d, 30), (50, 50), 20) for d in (8, 16, 32)}
    # Eight rays miss the peak from most of the ring: a strong star.
    assert cv[8] > 0.5
    assert cv[16] < 0.25 * cv[8]
    assert cv[32] < 0.25 * cv[8]
    assert cv[32] < cv[16]


# The height and the angle rule ---------------------------------------------------------------

def _one_row_ilm_intensity(profile, cellsize, rule, backend="numba"):
    """I_d of the east ray of the first cell, from the library on a 1-row heightmap.

    D = 4 on one row: N and S leave the grid at once and the first cell has nothing to its
    west, so only the east ray (exact grid steps) contributes: I_d = D·(1 − ILM).
    """
    z = np.asarray(profile, dtype=np.float64)[None, :]
    ilm = intensity_level_map(Heightmap.from_array(z, cellsize), 4, z.size - 1, rule=rule,
                              backend=backend)
    return 4.0 * (1.0 - float(ilm[0, 0]))


@pytest.mark.parametrize("rule", ["height", "angle"])
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_profile_levels_agrees_with_the_library(rule, backend):
    _, _, intensity = profile_levels(RULE_PROFILE, RULE_PROFILE_CELLSIZE, rule=rule)
    library = _one_row_ilm_intensity(RULE_PROFILE, RULE_PROFILE_CELLSIZE, rule, backend)
    assert library == pytest.approx(intensity, abs=2e-6)


@pytest.mark.parametrize("seed", range(6))
def test_profile_levels_agrees_on_random_profiles_with_nodata(seed):
    rng = np.random.default_rng(seed)
    profile = rng.normal(0, 20, size=rng.integers(2, 25)).cumsum()
    profile[1:][rng.random(profile.size - 1) < 0.15] = np.nan  # nodata levels are passed over
    for rule in ("height", "angle"):
        _, _, intensity = profile_levels(profile, 3.0, rule=rule)
        assert _one_row_ilm_intensity(profile, 3.0, rule) == pytest.approx(intensity, abs=2e-6)


def test_the_rule_profile_counts_as_drawn():
    height, _, i_height = profile_levels(RULE_PROFILE, RULE_PROFILE_CELLSIZE, rule="height")
    angle, _, i_angle = profile_levels(RULE_PROFILE, RULE_PROFILE_CELLSIZE, rule="angle")
    levels = np.arange(1, RULE_PROFILE.size)
    # The steep rise (1–3) and the far hill's top (12) count by both rules; the gentle rise
    # (4–6, 8, 9) and the far hill's flank (10, 11) only by height; the dip (7) and the far
    # side of the hill (13, 14) by neither.
    assert levels[angle].tolist() == [1, 2, 3, 12]
    assert levels[height].tolist() == [1, 2, 3, 4, 5, 6, 8, 9, 10, 11, 12]
    assert i_angle < i_height


@pytest.mark.parametrize("seed", range(20))
def test_the_angle_rule_never_counts_a_level_the_height_rule_drops(seed):
    # A level above the horizon of every earlier one is also higher than each of them.
    profile = np.random.default_rng(seed).normal(0, 5, size=30).cumsum()
    height, _, _ = profile_levels(profile, 1.0, rule="height")
    angle, _, _ = profile_levels(profile, 1.0, rule="angle")
    assert not np.any(angle & ~height)


def test_profile_levels_validates():
    with pytest.raises(ValueError, match="rule"):
        profile_levels([0.0, 1.0], rule="slope")
    with pytest.raises(ValueError, match="1-D"):
        profile_levels([0.0])
    with pytest.raises(ValueError, match="test point"):
        profile_levels([np.nan, 1.0])


# The figures ---------------------------------------------------------------------------------

@pytest.mark.parametrize("draw", [figure_star_artefacts, figure_rule_profile, figure_multiscale])
def test_figures_write_a_png_and_keep_an_existing_file(tmp_path, draw):
    path = tmp_path / "figure.png"
    assert draw(path) == path
    data = path.read_bytes()
    assert data.startswith(PNG_SIGNATURE) and len(data) > 20_000
    with pytest.raises(OutputError):
        draw(path)
    assert path.read_bytes() == data
