"""Table 2 as the paper prints it, and the controller's answers worked out without our engines.

Every expected value below is written in this file: the paper's 18 cells (right turn) copied
from its Table 2, their left-turn mirror ("When quadcopter turn left the rules will be the
analogous way"), the membership breakpoints documented in ``avoidance/membership.py`` (the
paper's Fig. 5–8 are missing, DESIGN.md erratum 7, so those numbers are the project's choice),
and a Mamdani controller (min AND, max aggregation, min implication, centroid) written here in
numpy. scikit-fuzzy, built here from the same literal tables, is the second reference.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from quadavoid.avoidance import (
    MEMBERSHIP_TABLE,
    TABLE_2_COLUMNS,
    TABLE_2_RIGHT,
    CompiledEngine,
    SkfuzzyEngine,
    default_definition,
)

# ---------------------------------------------------------------------------------------------
# The paper's Table 2 ("The rules of fuzzy logic", right turn), cell by cell as printed:
#
#   yaw      distance
#                near   zero   far
#   R-angle LBA  GR     GR     GR
#           LA   BR     R      LR
#           Zero- GR    BR     R
#           Zero+ GR    BR     R
#           RA   BR     R      LR
#           RBA  zero   zero   zero
# ---------------------------------------------------------------------------------------------
PAPER_COLUMNS = ("near", "zero", "far")
PAPER_ROWS = ("LBA", "LA", "Zero-", "Zero+", "RA", "RBA")
PAPER_RIGHT = {
    ("LBA", "near"): "GR",
    ("LBA", "zero"): "GR",
    ("LBA", "far"): "GR",
    ("LA", "near"): "BR",
    ("LA", "zero"): "R",
    ("LA", "far"): "LR",
    ("Zero-", "near"): "GR",
    ("Zero-", "zero"): "BR",
    ("Zero-", "far"): "R",
    ("Zero+", "near"): "GR",
    ("Zero+", "zero"): "BR",
    ("Zero+", "far"): "R",
    ("RA", "near"): "BR",
    ("RA", "zero"): "R",
    ("RA", "far"): "LR",
    ("RBA", "near"): "zero",
    ("RBA", "zero"): "zero",
    ("RBA", "far"): "zero",
}
# The left turn, written out by hand: every right output replaced by its left twin. The row
# names keep their meaning relative to the turn (LBA is the big angle on the side turned to).
PAPER_LEFT = {
    ("LBA", "near"): "GL",
    ("LBA", "zero"): "GL",
    ("LBA", "far"): "GL",
    ("LA", "near"): "BL",
    ("LA", "zero"): "L",
    ("LA", "far"): "LL",
    ("Zero-", "near"): "GL",
    ("Zero-", "zero"): "BL",
    ("Zero-", "far"): "L",
    ("Zero+", "near"): "GL",
    ("Zero+", "zero"): "BL",
    ("Zero+", "far"): "L",
    ("RA", "near"): "BL",
    ("RA", "zero"): "L",
    ("RA", "far"): "LL",
    ("RBA", "near"): "zero",
    ("RBA", "zero"): "zero",
    ("RBA", "far"): "zero",
}

# ---------------------------------------------------------------------------------------------
# The documented membership functions (feet and peak (a, b, c) of each triangle) and universes
# (lo, hi, sampling step). Distance in m, angles in degrees; heading change > 0 turns left.
# ---------------------------------------------------------------------------------------------
DISTANCE_RANGE = (0.0, 15.0, 0.05)
DISTANCE_SETS = {"near": (0.0, 0.0, 5.0), "zero": (0.0, 5.0, 15.0), "far": (5.0, 15.0, 15.0)}
THETA_RANGE = (-180.0, 180.0, 0.1)
THETA_RIGHT_SETS = {
    "LBA": (-180.0, -180.0, -45.0),
    "LA": (-180.0, -45.0, 0.0),
    "Zero-": (-45.0, 0.0, 0.0),
    "Zero+": (0.0, 0.0, 45.0),
    "RA": (0.0, 45.0, 180.0),
    "RBA": (45.0, 180.0, 180.0),
}
# Fig. 7 (left turn): Fig. 6 reflected about θ = 0, written out.
THETA_LEFT_SETS = {
    "LBA": (45.0, 180.0, 180.0),
    "LA": (0.0, 45.0, 180.0),
    "Zero-": (0.0, 0.0, 45.0),
    "Zero+": (-45.0, 0.0, 0.0),
    "RA": (-180.0, -45.0, 0.0),
    "RBA": (-180.0, -180.0, -45.0),
}
HEADING_RANGE = (-90.0, 90.0, 0.1)
HEADING_SETS = {
    "GR": (-90.0, -90.0, -45.0),
    "BR": (-90.0, -45.0, -25.0),
    "R": (-45.0, -25.0, -10.0),
    "LR": (-25.0, -10.0, 0.0),
    "zero": (-10.0, 0.0, 10.0),
    "LL": (0.0, 10.0, 25.0),
    "L": (10.0, 25.0, 45.0),
    "BL": (25.0, 45.0, 90.0),
    "GL": (45.0, 90.0, 90.0),
}
PAPER = {"right": (PAPER_RIGHT, THETA_RIGHT_SETS), "left": (PAPER_LEFT, THETA_LEFT_SETS)}


# ---------------------------------------------------------------------------------------------
# A Mamdani controller written from scratch (numpy only)
# ---------------------------------------------------------------------------------------------


def tri(x, a, b, c):
    """Triangular membership with feet a, c and peak b; a vertical side where a == b or b == c."""
    x = np.asarray(x, dtype=np.float64)
    up = np.ones_like(x) if b == a else (x - a) / (b - a)
    down = np.ones_like(x) if c == b else (c - x) / (c - b)
    mu = np.where(x <= b, up, down)
    return np.where((x < a) | (x > c), 0.0, np.clip(mu, 0.0, 1.0))


# 0.005° steps over the output universe: the trapezoid rule is exact on each linear piece, so
# the error comes from the few samples straddling a kink, ~1e-6° on the centroid.
Y = np.linspace(-90.0, 90.0, 36_001)


def aggregate(d, theta, turn):
    """The aggregated output membership on Y: max over the 18 rules of min(firing, output)."""
    table, theta_sets = PAPER[turn]
    d = min(max(d, DISTANCE_RANGE[0]), DISTANCE_RANGE[1])  # beyond 15 m is "far"
    agg = np.zeros_like(Y)
    for (row, col), out in table.items():
        w = min(float(tri(d, *DISTANCE_SETS[col])), float(tri(theta, *theta_sets[row])))
        if w > 0.0:
            agg = np.maximum(agg, np.minimum(w, tri(Y, *HEADING_SETS[out])))
    return agg


def centroid(agg):
    """∫ y·μ(y) dy / ∫ μ(y) dy by the trapezoid rule on Y."""
    return float(np.trapezoid(agg * Y, Y) / np.trapezoid(agg, Y))


def hand_mamdani(d, theta, turn="right"):
    return centroid(aggregate(d, theta, turn))


@pytest.fixture(scope="module")
def compiled():
    return CompiledEngine()


@pytest.fixture(scope="module")
def package_skfuzzy():
    return SkfuzzyEngine()


# ---------------------------------------------------------------------------------------------
# Table 2 and the breakpoints, literally
# ---------------------------------------------------------------------------------------------


def test_package_table_2_is_the_papers_table():
    assert tuple(TABLE_2_COLUMNS) == PAPER_COLUMNS
    assert tuple(TABLE_2_RIGHT) == PAPER_ROWS
    got = {
        (row, col): TABLE_2_RIGHT[row][j]
        for row in TABLE_2_RIGHT
        for j, col in enumerate(TABLE_2_COLUMNS)
    }
    assert got == PAPER_RIGHT


@pytest.mark.parametrize("turn", ["right", "left"])
def test_definition_rule_tables_are_the_papers_and_their_mirror(turn):
    system = default_definition().system(turn)
    table, _ = PAPER[turn]
    got = {(row, col): out for col, row, out in system.table.rules()}
    assert got == table
    assert len(system.table.rules()) == 18


def test_membership_table_breakpoints_are_the_documented_ones():
    got = {
        name: {k: tuple(map(float, v)) for k, v in entry["sets"].items()}
        for name, entry in MEMBERSHIP_TABLE.items()
    }
    assert got == {
        "distance": DISTANCE_SETS,
        "theta_right": THETA_RIGHT_SETS,
        "heading": HEADING_SETS,
    }
    ranges = {name: tuple(map(float, entry["range"])) for name, entry in MEMBERSHIP_TABLE.items()}
    assert ranges == {
        "distance": DISTANCE_RANGE,
        "theta_right": THETA_RANGE,
        "heading": HEADING_RANGE,
    }


@pytest.mark.parametrize("turn", ["right", "left"])
def test_definition_sets_are_the_documented_ones(turn):
    system = default_definition().system(turn)
    _, theta_sets = PAPER[turn]
    for var, sets in (
        (system.distance, DISTANCE_SETS),
        (system.angle, theta_sets),
        (system.heading, HEADING_SETS),
    ):
        assert {n: var.breakpoints(n) for n in var.names} == sets, var.name


# ---------------------------------------------------------------------------------------------
# The controller at the peaks of every (d, θ) pair: one cell fires, at full strength
# ---------------------------------------------------------------------------------------------

# The peaks of the documented sets: d = 0 / 5 / 15 m; θ = ∓180, ∓45, 0, 0, ±45, ±180°. At a
# peak every other set of that input is 0 (each set ends where its neighbours peak), so only
# the cell (row, col) fires, with strength 1 (at θ = 0 Zero− and Zero+ both fire, and their
# cells are equal). The output is then the whole output triangle, whose centroid is
# (a + b + c) / 3:
#   GR (−90, −90, −45) → −75;  BR → −160/3 = −53.33;  R → −80/3 = −26.67;
#   LR → −35/3 = −11.67;  zero → 0;  and the left twins with the opposite sign.
CENTROID_OF_WHOLE_SET = {
    "GR": -75.0,
    "BR": -160.0 / 3.0,
    "R": -80.0 / 3.0,
    "LR": -35.0 / 3.0,
    "zero": 0.0,
    "LL": 35.0 / 3.0,
    "L": 80.0 / 3.0,
    "BL": 160.0 / 3.0,
    "GL": 75.0,
}
PEAK_CASES = [
    (turn, row, col)
    for turn in ("right", "left")
    for row, col in itertools.product(PAPER_ROWS, PAPER_COLUMNS)
]


def _peak(turn, row, col):
    return DISTANCE_SETS[col][1], PAPER[turn][1][row][1]


def _best_set(value):
    mu = {n: float(tri(value, *abc)) for n, abc in HEADING_SETS.items()}
    return max(mu, key=mu.get)


def test_the_hand_controller_reproduces_the_whole_set_centroids():
    # The reference itself, against the closed forms above (a check of the numpy integration).
    for turn, row, col in PEAK_CASES:
        out = PAPER[turn][0][row, col]
        assert hand_mamdani(*_peak(turn, row, col), turn) == pytest.approx(
            CENTROID_OF_WHOLE_SET[out], abs=1e-6
        )


@pytest.mark.parametrize(("turn", "row", "col"), PEAK_CASES)
def test_controller_at_the_peaks_lands_in_the_papers_cell(
    compiled, package_skfuzzy, turn, row, col
):
    d, theta = _peak(turn, row, col)
    out = PAPER[turn][0][row, col]
    for engine, tol in ((compiled, 1e-6), (package_skfuzzy, 1e-3)):
        value = engine.evaluate(d, theta, turn).heading_change_deg
        assert value == pytest.approx(CENTROID_OF_WHOLE_SET[out], abs=tol), type(engine)
        assert _best_set(value) == out


# ---------------------------------------------------------------------------------------------
# Hand-computed centroids between the peaks (several rules fire, clipped and max-aggregated)
# ---------------------------------------------------------------------------------------------


def test_hand_centroid_of_one_clipped_set():
    # d = 2.5 m: near (0, 0, 5) → (5 − 2.5)/5 = 0.5, zero (0, 5, 15) → 2.5/5 = 0.5, far 0.
    # θ = −180° (right turn): LBA = 1, every other angle set 0.
    # Rules: near∧LBA → GR at min(0.5, 1) = 0.5; zero∧LBA → GR at 0.5. So the output is GR
    # (−90, −90, −45) clipped at 0.5: flat 0.5 on [−90, −67.5] (GR falls through 0.5 at −67.5),
    # then a triangle down to 0 at −45.
    #   rectangle: area 22.5·0.5 = 11.25, centroid −78.75
    #   triangle:  area 22.5·0.5/2 = 5.625, centroid −67.5 + 22.5/3 = −60
    #   centroid = (11.25·(−78.75) + 5.625·(−60)) / 16.875 = −72.5
    assert hand_mamdani(2.5, -180.0) == pytest.approx(-72.5, abs=1e-6)
    assert CompiledEngine().evaluate(2.5, -180.0).heading_change_deg == pytest.approx(
        -72.5, abs=1e-6
    )
    # The left turn is its mirror image: LBA is θ = +180° there, the output GL.
    assert CompiledEngine().evaluate(2.5, 180.0, "left").heading_change_deg == pytest.approx(
        72.5, abs=1e-6
    )


def test_hand_centroid_of_four_rules(compiled, package_skfuzzy):
    # d = 2.5 m: near 0.5, zero 0.5. θ = −22.5°: LA (−180, −45, 0) → (0 + 22.5)/45 = 0.5,
    # Zero− (−45, 0, 0) → (−22.5 + 45)/45 = 0.5, the other angle sets 0. Four cells fire at 0.5:
    #   near∧LA → BR, zero∧LA → R, near∧Zero− → GR, zero∧Zero− → BR,
    # so the output is max(GR, BR, R), each clipped at 0.5:
    #   GR ≥ 0.5 on [−90, −67.5]; BR ≥ 0.5 on [−67.5, −35]; R ≥ 0.5 on [−35, −17.5], then R
    #   falls as (−10 − y)/15 to 0 at −10 (BR and GR are 0 there).
    #   plateau 0.5 on [−90, −17.5]: area 36.25, centroid −53.75
    #   triangle from 0.5 at −17.5 to 0 at −10: area 1.875, centroid −17.5 + 7.5/3 = −15
    closed_form = (36.25 * -53.75 + 1.875 * -15.0) / 38.125  # = −51.8443
    assert closed_form == pytest.approx(-51.8443, abs=1e-4)
    assert hand_mamdani(2.5, -22.5) == pytest.approx(closed_form, abs=1e-5)
    assert compiled.evaluate(2.5, -22.5).heading_change_deg == pytest.approx(closed_form, abs=1e-6)
    # scikit-fuzzy's centroid is a sum over 0.1° samples.
    assert package_skfuzzy.evaluate(2.5, -22.5).heading_change_deg == pytest.approx(
        closed_form, abs=1e-2
    )


def test_hand_centroid_far_and_abeam(compiled):
    # d = 10 m: zero (0, 5, 15) → 5/10 = 0.5, far (5, 15, 15) → 5/10 = 0.5, near 0.
    # θ = +90° (right turn): RA (0, 45, 180) → 90/135 = 2/3, RBA (45, 180, 180) → 45/135 = 1/3.
    # zero∧RA → R at 0.5, far∧RA → LR at 0.5, zero∧RBA and far∧RBA → zero at 1/3. The output
    # max(R∧0.5, LR∧0.5, zero∧1/3), piece by piece (area, first moment):
    #   R rises (y + 45)/20 on [−45, −35]: area 5/2, centroid −35 − 10/3
    #   0.5 on [−35, −5] (R's plateau to −17.5, then LR's): area 15, centroid −20
    #   LR falls −y/10 on [−5, −10/3] down to 1/3 (zero is clipped at 1/3 there):
    #     area ∫ −y/10 dy = 25/36, moment ∫ −y²/10 dy = −475/162
    #   zero's plateau 1/3 on [−10/3, 20/3] (zero reaches 1/3 at −20/3, leaves it at 20/3):
    #     area 10/3, centroid 5/3
    #   zero falls (10 − y)/10 on [20/3, 10]: area 5/9, centroid 20/3 + 10/9
    # centroid = (−575/6 − 300 − 475/162 + 50/9 + 350/81) / (5/2 + 15 + 25/36 + 10/3 + 5/9)
    #          = −2800/159 = −17.6101°
    expected = -2800.0 / 159.0
    assert hand_mamdani(10.0, 90.0) == pytest.approx(expected, abs=1e-5)
    assert compiled.evaluate(10.0, 90.0).heading_change_deg == pytest.approx(expected, abs=1e-6)
    # Left turn, mirrored input: the mirrored answer.
    assert compiled.evaluate(10.0, -90.0, "left").heading_change_deg == pytest.approx(
        -expected, abs=1e-6
    )


# ---------------------------------------------------------------------------------------------
# Anywhere on the input plane: the package against the numpy controller and against a
# scikit-fuzzy system built here from the literal tables
# ---------------------------------------------------------------------------------------------


def _grid_inputs():
    # Breakpoints, midpoints and a few odd values of each input, every pairing: 11 × 15 inputs.
    ds = [0.0, 1.0, 2.5, 4.0, 5.0, 6.5, 8.0, 10.0, 12.5, 15.0, 17.0]
    ths = [
        -180.0,
        -150.0,
        -100.0,
        -45.0,
        -30.0,
        -22.5,
        -5.0,
        0.0,
        5.0,
        22.5,
        30.0,
        45.0,
        100.0,
        150.0,
        180.0,
    ]
    return [(d, th) for d in ds for th in ths]


@pytest.mark.parametrize("turn", ["right", "left"])
def test_compiled_engine_matches_the_hand_controller_everywhere(compiled, turn):
    inputs = _grid_inputs()
    d = np.array([p[0] for p in inputs])
    th = np.array([p[1] for p in inputs])
    got, fired = compiled.evaluate_batch(d, th, turn)
    assert fired.all()  # the documented sets cover both universes
    expected = np.array([hand_mamdani(a, b, turn) for a, b in inputs])
    np.testing.assert_allclose(got, expected, atol=1e-4)


@pytest.fixture(scope="module")
def literal_skfuzzy():
    """scikit-fuzzy ControlSystems for both turns, built from this file's tables only."""
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    sims = {}
    for turn, (table, theta_sets) in PAPER.items():
        dist = ctrl.Antecedent(np.arange(0.0, 15.0 + 1e-9, 0.05), "d")
        angle = ctrl.Antecedent(np.round(np.arange(-1800, 1801) * 0.1, 10), "theta")
        heading = ctrl.Consequent(np.round(np.arange(-900, 901) * 0.1, 10), "heading")
        for var, sets in ((dist, DISTANCE_SETS), (angle, theta_sets)):
            for name, abc in sets.items():
                var[name] = fuzz.trimf(var.universe, list(abc))
        used = set(table.values())
        for name, abc in HEADING_SETS.items():
            if name in used:  # scikit-fuzzy 0.5 rejects a consequent term no rule uses
                heading[name] = fuzz.trimf(heading.universe, list(abc))
        rules = [
            ctrl.Rule(dist[col] & angle[row], heading[out]) for (row, col), out in table.items()
        ]
        sims[turn] = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules), cache=False)
    return sims


@pytest.mark.parametrize("turn", ["right", "left"])
def test_compiled_engine_matches_a_literal_skfuzzy_system(compiled, literal_skfuzzy, turn):
    import warnings

    sim = literal_skfuzzy[turn]
    for d, th in _grid_inputs()[::10]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            sim.input["d"] = d
            sim.input["theta"] = th
            sim.compute()
        ref = float(sim.output["heading"])
        got = compiled.evaluate(d, th, turn).heading_change_deg
        # scikit-fuzzy's centroid is a sum over the 0.1° output samples: ~1e-3° from exact.
        assert got == pytest.approx(ref, abs=0.01), (d, th)
        assert math.isfinite(got)
