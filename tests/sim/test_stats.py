"""Campaign statistics against scipy's binomial test and Newcombe's published intervals."""

from __future__ import annotations

import math

import pytest
from scipy.stats import binomtest

from quadavoid.sim.stats import mcnemar_exact, paired_tests, wilson_interval


@pytest.mark.parametrize(
    ("k", "n"), [(0, 1), (1, 1), (0, 20), (1, 29), (15, 148), (81, 263), (11, 1200), (997, 1000)]
)
def test_wilson_interval_matches_scipy(k, n):
    ref = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(float(ref.low), abs=1e-12)
    assert hi == pytest.approx(float(ref.high), abs=1e-12)


def test_wilson_interval_matches_newcombe_1998_table():
    # Newcombe, Statistics in Medicine 17 (1998) 857-872, Table I, method 3 (score, no CC).
    for (k, n), (lo, hi) in {
        (81, 263): (0.2553, 0.3662),
        (15, 148): (0.0624, 0.1605),
        (0, 20): (0.0, 0.1611),
        (1, 29): (0.0061, 0.1718),
    }.items():
        got = wilson_interval(k, n)
        assert got[0] == pytest.approx(lo, abs=6e-5) and got[1] == pytest.approx(hi, abs=6e-5)


def test_wilson_interval_edges():
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


@pytest.mark.parametrize(
    ("b", "c"), [(0, 0), (0, 1), (1, 0), (3, 0), (5, 5), (2, 9), (12, 3), (40, 61), (1200, 1300)]
)
def test_mcnemar_exact_is_the_two_sided_binomial_test_on_discordant_pairs(b, c):
    ref = 1.0 if b + c == 0 else binomtest(b, b + c, 0.5, alternative="two-sided").pvalue
    assert mcnemar_exact(b, c) == pytest.approx(ref, rel=1e-12, abs=1e-300)


def test_mcnemar_by_hand():
    # b=3, c=0: P[X ≤ 0] = 1/8 for Binomial(3, ½); two-sided 2/8.
    assert mcnemar_exact(3, 0) == 0.25
    assert mcnemar_exact(2, 2) == 1.0


def test_paired_tests_count_discordant_scenes():
    # Scenes 0-4; a succeeds on 0, 1, 2, 3; b on 2, 3, 4. Discordant: a-only {0, 1}, b-only {4}.
    rows = [
        {"scene": s, "controller": c, "success": ok, "collision": not ok}
        for c, wins in (("a", {0, 1, 2, 3}), ("b", {2, 3, 4}))
        for s in range(5)
        for ok in [s in wins]
    ]
    rows.append({"scene": 9, "controller": "a", "success": True, "collision": False})  # a only
    (success, collision) = paired_tests(rows, ("a", "b"), ("success", "collision"))
    assert (success.scenes, success.a_only, success.b_only) == (5, 2, 1)
    assert (collision.a_only, collision.b_only) == (1, 2)
    assert success.p_value == binomtest(2, 3, 0.5).pvalue
    assert success.to_dict() == {
        "scenes": 5, "a_only": 2, "b_only": 1, "discordant": 3, "p_value": 1.0
    }  # fmt: skip
