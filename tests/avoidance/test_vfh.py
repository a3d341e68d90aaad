"""VFH+ stage by stage against histograms worked by hand (Ulrich & Borenstein 1998, Eq. 2–14).

The options used throughout: 36 sectors (α = 10°, sector k centred on 10k°), window 6 m
(m = 2 − d²/36), r_r+s = 0.3 + 0.2 = 0.5 m, τ_low = 0.75, τ_high = 1.5, turn radius 3 m,
s_max = 8, μ = (5, 2, 2).
"""

import math

import numpy as np
import pytest

from quadavoid.avoidance.vfh import (
    VfhOptions,
    binary_histogram,
    candidate_directions,
    masked_histogram,
    occupied_cells,
    polar_density,
    sector_distance,
    select_direction,
    turn_limits,
    valleys,
    vfh_step,
)
from quadavoid.errors import OptionsError
from quadavoid.frames import yaw_from_heading

OPT = VfhOptions(sectors=36, safety_m=0.2, s_max=8)
DEG = math.pi / 180


def test_polar_density_one_cell_by_hand():
    # d = 2: m = 2 − 4/36 = 17/9; γ = asin(0.5/2) = 14.48° covers the sectors at 350°, 0°, 10°.
    h = polar_density(np.array([[2.0, 0.0]]), OPT)
    expected = np.zeros(36)
    expected[[35, 0, 1]] = 17 / 9
    np.testing.assert_allclose(h, expected, atol=1e-12)


def test_polar_density_sums_cells_and_ignores_the_window_outside():
    # (0, 3): m = 2 − 9/36 = 1.75, γ = asin(0.5/3) = 9.59° → only the 90° sector; (7, 0) lies
    # outside the 6 m window; (0, −2) adds 17/9 at 260°, 270°, 280°.
    h = polar_density(np.array([[0.0, 3.0], [7.0, 0.0], [0.0, -2.0]]), OPT)
    expected = np.zeros(36)
    expected[9] = 1.75
    expected[[26, 27, 28]] = 17 / 9
    np.testing.assert_allclose(h, expected, atol=1e-12)


def test_polar_density_cell_inside_the_enlargement_fills_a_half_plane():
    # d = 0.4 < r_r+s: γ = 90°, the 19 sectors from −90° to 90° inclusive.
    h = polar_density(np.array([[0.4, 0.0]]), OPT)
    m = 2 - 0.16 / 36
    assert np.count_nonzero(h) == 19
    np.testing.assert_allclose(h[[27, 0, 9]], m)
    assert h[10] == 0 and h[26] == 0


def test_occupied_cells_count_each_cell_once_at_its_mean():
    pts = np.array([[0.05, 0.05], [0.15, 0.05], [1.1, 0.1]])  # two in cell (0, 0), one in (4, 0)
    cells = occupied_cells(pts, 0.25)
    np.testing.assert_allclose(sorted(cells.tolist()), [[0.1, 0.05], [1.1, 0.1]])


def test_binary_histogram_hysteresis():
    h = np.array([2.0, 1.0, 0.5, 1.0])
    np.testing.assert_array_equal(binary_histogram(h, None, OPT), [True, False, False, False])
    prev = np.array([False, True, True, False])
    # Between the thresholds the previous value stays; below τ_low free, above τ_high blocked.
    np.testing.assert_array_equal(binary_histogram(h, prev, OPT), [True, True, False, False])


def test_turn_limits_and_masked_histogram_by_hand():
    # Heading +x, r = 3: right centre (0, −3), left centre (0, 3); r + r_r+s = 3.5.
    # (2, −1): 2.83 m from the right centre → φ_r = atan2(−1, 2) = −26.57°.
    # (3, 2): 3.16 m from the left centre → φ_l = atan2(2, 3) = 33.69°.
    # (5, 1): 5.39 m from the left centre → no limit.
    cells = np.array([[2.0, -1.0], [3.0, 2.0], [5.0, 1.0]])
    phi_r, phi_l = turn_limits(cells, 0.0, OPT)
    assert phi_r == pytest.approx(math.atan2(-1, 2))
    assert phi_l == pytest.approx(math.atan2(2, 3))
    masked = masked_histogram(np.zeros(36, dtype=bool), 0.0, phi_r, phi_l, OPT)
    assert sorted(np.flatnonzero(~masked).tolist()) == [0, 1, 2, 3, 34, 35]  # −20° … 30°


def test_valleys_and_candidates_by_hand():
    masked = np.ones(36, dtype=bool)
    masked[[34, 35, 0, 1, 2, 3]] = False  # one narrow valley across 0°
    assert valleys(masked) == [(34, 3)]
    assert candidate_directions(masked, 0, OPT) == [0]  # the middle of 6: third sector, 0°
    wide = np.ones(36, dtype=bool)
    wide[0:20] = False  # 20 sectors > s_max = 8: c_r = 0 + 4, c_l = 19 − 4
    assert candidate_directions(wide, 10, OPT) == [4, 10, 15]  # k_t between them joins
    assert candidate_directions(wide, 2, OPT) == [4, 15]
    assert candidate_directions(np.zeros(36, dtype=bool), 7, OPT) == [7]  # nothing blocked


def test_cost_function_by_hand():
    # g(4) = 5·2 + 2·4 + 2·11 = 40; g(15) = 5·13 + 2·15 + 2·0 = 95.
    assert select_direction([4, 15], 2, 0, 15, OPT) == 4
    # Without the previous term: g(4) = 18, g(15) = 95; with μ1 = 0, μ3 = 10 the previous wins.
    heavy = VfhOptions(sectors=36, safety_m=0.2, s_max=8, mu_goal=0.0, mu_previous=10.0)
    assert select_direction([4, 15], 2, 0, 15, heavy) == 15
    assert sector_distance(np.array([35, 1, 18]), 1, 36).tolist() == [2, 0, 17]


def test_one_step_with_the_turn_mask_by_hand():
    # Vehicle at the origin heading 10°, target on +x, one point 2 m ahead on +x.
    # H^p: 17/9 at 350°, 0°, 10° → blocked. Right centre (3 sin 10°, −3 cos 10°) is 3.30 m
    # from the point (< 3.5): φ_r = −10° (its bearing from the heading), so every direction
    # right of 0° is masked; φ_l = π. Free: 20° … 180° (17 sectors > s_max): c_r = 2 + 4 = 6,
    # c_l = 18 − 4 = 14, k_t = 0 outside → g(6) = 5·6 + 2·5 = 40, g(14) = 5·14 + 2·13 = 96.
    step = vfh_step(
        np.array([[2.0, 0.0, 3.0]]),
        np.array([0.0, 0.0, 3.0]),
        10 * DEG,
        np.array([20.0, 0.0, 3.0]),
        None,
        None,
        OPT,
    )
    assert sorted(np.flatnonzero(step.binary).tolist()) == [0, 1, 35]
    assert sorted(np.flatnonzero(~step.masked).tolist()) == list(range(2, 19))
    assert step.candidates == (6, 14)
    assert step.sector == 6 and step.direction == pytest.approx(60 * DEG)


def test_free_view_flies_to_the_target_and_ignores_other_heights():
    # The point lies 1.5 m under the altitude: outside the ±1 m slab, nothing is blocked.
    step = vfh_step(
        np.array([[2.0, 0.0, 1.5]]), np.array([0.0, 0.0, 3.0]), 0.0, np.array([10.0, 3.0, 3.0]),
        None, None, OPT,
    )  # fmt: skip
    assert not step.blocked
    assert step.direction == pytest.approx(math.atan2(3.0, 10.0))


def test_controller_steers_and_flies_to_goal():
    from quadavoid.sim.controllers import ControllerOptions, make_controller

    c = make_controller("vfh", np.array([20.0, 0.0, 3.0]), ControllerOptions(vfh=OPT))
    state = np.zeros(16)
    state[2], state[8] = 3.0, yaw_from_heading(10 * DEG)
    d = c.decide(0.0, state, np.array([[2.0, 0.0, 3.0]]))
    assert d.name == "steer" and d.heading == pytest.approx(60 * DEG)
    assert c.decide(0.1, state, np.zeros((0, 3))).heading is None  # H^p = 0 < τ_low: free


def test_options_refuse_bad_values():
    with pytest.raises(OptionsError, match=r"vfh\.tau_low"):
        VfhOptions(tau_low=2.0, tau_high=1.0)
    with pytest.raises(OptionsError, match=r"vfh\.sectors"):
        VfhOptions(sectors=4)
