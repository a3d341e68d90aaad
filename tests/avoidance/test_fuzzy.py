"""The fuzzy controller: one definition, two engines that agree, Table 2 cell by cell."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from quadavoid.avoidance import (
    MEMBERSHIP_TABLE,
    TABLE_2_COLUMNS,
    TABLE_2_RIGHT,
    AvoidanceError,
    CompiledEngine,
    SkfuzzyEngine,
    build_definition,
    default_definition,
)
from quadavoid.avoidance.membership import MIRROR_OUTPUT
from quadavoid.errors import QuadavoidError

TOL_DEG = 0.01  # the agreement bar


@pytest.fixture(scope="module")
def definition():
    return default_definition()


@pytest.fixture(scope="module")
def ours(definition):
    return CompiledEngine(definition)


@pytest.fixture(scope="module")
def ref(definition):
    return SkfuzzyEngine(definition)


def _random_inputs(n: int, seed: int):
    rng = np.random.default_rng(seed)
    # 10 % of distances beyond the 15 m universe: both engines clip them to its edge.
    d = rng.uniform(0.0, 16.5, n)
    theta = rng.uniform(-180.0, 180.0, n)
    return d, theta


# ---------------------------------------------------------------------------------------------
# Agreement
# ---------------------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("turn", ["right", "left"])
def test_engines_agree_on_random_inputs(ours, ref, turn):
    # 10⁵ random inputs through our batched engine; the reference (scikit-fuzzy's array path,
    # ~1 ms per element) checks an evenly spread 3 000 of them here; the full 10⁵ is the slow
    # test below.
    d, theta = _random_inputs(100_000, seed=6)
    mine, fired = ours.evaluate_batch(d, theta, turn)
    assert fired.all() and np.isfinite(mine).all()
    idx = np.linspace(0, d.size - 1, 3_000).astype(int)
    theirs, _ = ref.evaluate_batch(d[idx], theta[idx], turn)
    assert np.max(np.abs(mine[idx] - theirs)) < TOL_DEG


@pytest.mark.slow
@pytest.mark.parametrize("turn", ["right", "left"])
def test_engines_agree_on_all_1e5_random_inputs(ours, ref, turn):
    d, theta = _random_inputs(100_000, seed=6)
    mine, _ = ours.evaluate_batch(d, theta, turn)
    theirs, _ = ref.evaluate_batch(d, theta, turn)
    assert np.max(np.abs(mine - theirs)) < TOL_DEG


def _special_points(var, eps=(0.0, 1e-6, 0.03, 0.5)):
    """Every breakpoint of every set and the universe's ends, and points just beside them."""
    pts = {var.lo, var.hi}
    for name in var.names:
        pts.update(var.breakpoints(name))
    out = set()
    for p in pts:
        for e in eps:
            out.update((p - e, p + e))
    return sorted(out)


@pytest.mark.parametrize("turn", ["right", "left"])
def test_engines_agree_on_corners_and_breakpoints(definition, ours, ref, turn):
    system = definition.system(turn)
    d_pts = [x for x in _special_points(system.distance) if x >= 0.0]  # beyond 15: clipped
    th_pts = [x for x in _special_points(system.angle) if abs(x) <= 180.0]
    dd, tt = (np.array(v) for v in zip(*itertools.product(d_pts, th_pts), strict=True))
    mine, _ = ours.evaluate_batch(dd, tt, turn)
    theirs, _ = ref.evaluate_batch(dd, tt, turn)
    assert dd.size > 400
    assert np.max(np.abs(mine - theirs)) < TOL_DEG


def test_single_call_equals_batch(ours):
    d, theta = _random_inputs(500, seed=1)
    for turn in ("right", "left"):
        batch, _ = ours.evaluate_batch(d, theta, turn)
        single = [
            ours.evaluate(a, b, turn).heading_change_deg for a, b in zip(d, theta, strict=True)
        ]
        np.testing.assert_array_equal(batch, single)
    # The threaded path (≥ 20 000) runs the same kernel per element.
    d, theta = _random_inputs(30_000, seed=2)
    np.testing.assert_array_equal(
        ours.evaluate_batch(d, theta, parallel=True)[0],
        ours.evaluate_batch(d, theta, parallel=False)[0],
    )


def test_left_turn_is_the_mirror_of_the_right_turn(ours):
    d, theta = _random_inputs(100_000, seed=3)
    right, _ = ours.evaluate_batch(d, -theta, "right")
    left, _ = ours.evaluate_batch(d, theta, "left")
    np.testing.assert_allclose(left, -right, atol=1e-9)
    assert (right <= 1e-9).all()  # a right turn never turns left (Table 2 has only R sets)


# ---------------------------------------------------------------------------------------------
# Table 2, cell by cell
# ---------------------------------------------------------------------------------------------

CELLS = [
    (row, col, TABLE_2_RIGHT[row][j])
    for row in TABLE_2_RIGHT
    for j, col in enumerate(TABLE_2_COLUMNS)
]


@pytest.mark.parametrize("turn", ["right", "left"])
@pytest.mark.parametrize(("angle_set", "distance_set", "output_set"), CELLS)
def test_table_2_cell(definition, ours, ref, turn, angle_set, distance_set, output_set):
    system = definition.system(turn)
    expected = output_set if turn == "right" else MIRROR_OUTPUT[output_set]
    d = system.distance.breakpoints(distance_set)[1]
    theta = system.angle.breakpoints(angle_set)[1]
    heading = system.heading
    # At the two peaks every other set of the (partition-of-unity) inputs is 0, so only this
    # cell fires (Zero− and Zero+ share θ = 0 and the same outputs): the answer is the centroid
    # of the named output set, and that set is the one the output belongs to most.
    a, b, c = heading.breakpoints(expected)
    centroid = (a + b + c) / 3.0
    for engine, tol in ((ours, 1e-9), (ref, 1e-3)):
        value = engine.evaluate(d, theta, turn).heading_change_deg
        assert value == pytest.approx(centroid, abs=tol)
        memberships = {n: float(heading.membership(n, value)) for n in heading.names}
        assert max(memberships, key=memberships.get) == expected, memberships


def test_right_turn_outputs_follow_table_2_order(ours):
    # Along θ = 0 (B on the line R→T) the turn weakens with distance: GR, BR, R (Table 2 rows
    # Zero±); at θ = +180° (RBA) it is zero at every distance.
    values = [ours.evaluate(d, 0.0).heading_change_deg for d in (0.0, 5.0, 15.0)]
    assert values == pytest.approx([-75.0, -160.0 / 3.0, -80.0 / 3.0])
    assert all(abs(ours.evaluate(d, 180.0).heading_change_deg) < 1e-9 for d in (0, 5, 15))


# ---------------------------------------------------------------------------------------------
# Definition as data
# ---------------------------------------------------------------------------------------------


def test_rules_print_as_if_then(definition):
    lines = definition.right.rules_text()
    assert len(lines) == 18
    assert lines[0] == "IF distance IS near AND theta_right IS LBA THEN heading IS GR"
    left = definition.left.rules_text()
    assert "IF distance IS far AND theta_left IS RBA THEN heading IS zero" in left
    assert "IF distance IS near AND theta_left IS LA THEN heading IS BL" in left


def test_left_sets_are_the_mirrored_right_sets(definition):
    for name in definition.right.angle.names:
        a, b, c = definition.right.angle.breakpoints(name)
        assert definition.left.angle.breakpoints(name) == (-c, -b, -a)


def test_input_sets_cover_their_universes(definition):
    # Partition of unity: some rule fires everywhere inside the universes (Zero± double at 0).
    np.testing.assert_allclose(definition.right.distance.sampled().sum(axis=1), 1.0, atol=1e-12)
    angle = definition.right.angle
    total = angle.sampled().sum(axis=1)
    np.testing.assert_allclose(
        np.where(angle.universe() == 0.0, total - 1.0, total), 1.0, atol=1e-12
    )


def test_unknown_set_in_rule_table_lists_valid_names():
    rules = dict(TABLE_2_RIGHT)
    rules["LA"] = ("BR", "R", "VeryRight")
    with pytest.raises(AvoidanceError, match="VeryRight") as info:
        build_definition(rules_right=rules)
    assert "GR, BR, R, LR, zero" in str(info.value)
    assert isinstance(info.value, QuadavoidError)
    bad_row = {**TABLE_2_RIGHT, "LBB": ("GR", "GR", "GR")}
    with pytest.raises(AvoidanceError, match=r"'LBB'.*LBA, LA, Zero-, Zero\+, RA, RBA"):
        build_definition(rules_right=bad_row)
    with pytest.raises(AvoidanceError, match=r"'close'.*near, zero, far"):
        build_definition(rules_right=TABLE_2_RIGHT, columns=("close", "zero", "far"))


def test_bad_membership_tables_are_rejected():
    def table_with(**sets):
        t = {k: dict(v) for k, v in MEMBERSHIP_TABLE.items()}
        t["distance"] = {"unit": "m", "range": (0.0, 15.0, 0.05), "sets": sets}
        return t

    with pytest.raises(AvoidanceError, match="a ≤ b ≤ c"):
        build_definition(table_with(near=(0, 5, 2), zero=(0, 5, 15), far=(5, 15, 15)))
    with pytest.raises(AvoidanceError, match=r"not on the 0\.05 grid"):
        build_definition(table_with(near=(0, 0, 5.01), zero=(0, 5, 15), far=(5, 15, 15)))
    typo = {k: dict(v) for k, v in MEMBERSHIP_TABLE.items()}
    typo["heading"]["ragne"] = (0, 1, 0.1)
    with pytest.raises(AvoidanceError, match="ragne"):
        build_definition(typo)


def test_compiled_engine_rejects_output_sets_that_are_not_a_chain():
    t = {k: dict(v) for k, v in MEMBERSHIP_TABLE.items()}
    sets = dict(t["heading"]["sets"])
    sets["R"] = (-60.0, -25.0, -5.0)  # reaches past LR's peak (−10)
    t["heading"] = {**t["heading"], "sets": sets}
    definition = build_definition(t)
    with pytest.raises(AvoidanceError, match="neighbours"):
        CompiledEngine(definition)
    SkfuzzyEngine(definition)  # the reference has no such restriction


# ---------------------------------------------------------------------------------------------
# No rule fires; bad inputs
# ---------------------------------------------------------------------------------------------


def _gappy_definition():
    # Distance sets that leave 5–10 m uncovered: nothing fires there.
    t = {k: dict(v) for k, v in MEMBERSHIP_TABLE.items()}
    t["distance"] = {
        "unit": "m",
        "range": (0.0, 15.0, 0.05),
        "sets": {"near": (0.0, 0.0, 5.0), "far": (10.0, 15.0, 15.0)},
    }
    rules = {k: (v[0], v[2]) for k, v in TABLE_2_RIGHT.items()}
    return build_definition(t, rules, ("near", "far"))


def test_no_rule_fires_means_no_turn_in_both_engines():
    definition = _gappy_definition()
    ours, ref = CompiledEngine(definition), SkfuzzyEngine(definition)
    for turn in ("right", "left"):
        for engine in (ours, ref):
            ev = engine.evaluate(7.0, 10.0, turn)
            assert (ev.heading_change_deg, ev.fired) == (0.0, False)
        out, fired = ours.evaluate_batch([7.0, 3.0, 12.0], [10.0, 10.0, -30.0], turn)
        out_ref, fired_ref = ref.evaluate_batch([7.0, 3.0, 12.0], [10.0, 10.0, -30.0], turn)
        assert fired.tolist() == fired_ref.tolist() == [False, True, True]
        assert out[0] == out_ref[0] == 0.0
        np.testing.assert_allclose(out, out_ref, atol=TOL_DEG)


@pytest.mark.parametrize(
    ("d", "theta", "match"),
    [
        (math.nan, 0.0, "distance d must be finite"),
        (math.inf, 0.0, "distance d must be finite"),
        (-math.inf, 0.0, "distance d must be finite"),
        (-0.1, 0.0, "≥ 0"),
        (3.0, math.nan, "angle theta must be finite"),
        (3.0, -math.inf, "angle theta must be finite"),
        (3.0, 270.0, r"\[-180, 180\]"),
        (3.0, -180.5, r"\[-180, 180\]"),
    ],
)
def test_bad_inputs_raise(ours, ref, d, theta, match):
    for engine in (ours, ref):
        with pytest.raises(AvoidanceError, match=match):
            engine.evaluate(d, theta)
        with pytest.raises(AvoidanceError, match=match):
            engine.evaluate_batch([1.0, d], [0.0, theta])
    with pytest.raises(AvoidanceError, match=match):
        ours.heading_change(d, theta)


def test_bad_turn_and_shapes(ours):
    with pytest.raises(AvoidanceError, match="'right' or 'left'"):
        ours.evaluate(3.0, 0.0, "up")
    with pytest.raises(AvoidanceError, match="incompatible shapes"):
        ours.evaluate_batch([1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(AvoidanceError, match="1-D"):
        ours.evaluate_batch(np.ones((2, 2)), np.ones((2, 2)))


def test_surface_grid(ours):
    d, th, z = ours.surface("right", n_d=31, n_theta=73)
    assert d.shape == (31,) and th.shape == (73,) and z.shape == (73, 31)
    assert z[36, 0] == pytest.approx(-75.0)  # θ = 0, d = 0: GR
    assert np.all(z <= 1e-9) and np.all(z >= -90.0)
