"""Campaign statistics: Wilson score intervals for rates, exact McNemar tests for paired outcomes.

Every controller flies the same scenes, so two controllers are compared scene by scene: only
the scenes where their outcomes differ (the discordant pairs) carry information about which
is better (McNemar 1947). With few discordant pairs the χ² approximation is poor; the exact
test conditions on their number n = b + c and asks how surprising the split b : c is under
H0 "either controller is as likely to win a discordant scene", b ~ Binomial(n, ½).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations
from typing import Any

# Two-sided 95 %: the standard normal's 0.975 quantile (scipy.stats.norm.ppf(0.975)).
Z_95 = 1.959963984540054


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval (Wilson 1927; Newcombe 1998, method 3) for a binomial rate.

    The set of p for which the score test |p̂ − p| ≤ z·√(p(1 − p)/n) does not reject:
    centre (p̂ + z²/2n)/(1 + z²/n), half-width z·√(p̂(1 − p̂)/n + z²/4n²)/(1 + z²/n). Unlike the
    normal (Wald) interval it stays inside [0, 1] and is not empty at 0 or n successes: 0 of
    200 collisions gives [0, 1.9 %], the honest "we did not see any, and that is all".
    Returns ``(nan, nan)`` when there are no trials.
    """
    if trials < 0 or not 0 <= successes <= trials:
        raise ValueError(f"need 0 ≤ successes ≤ trials, got {successes} of {trials}")
    if trials == 0:
        return (math.nan, math.nan)
    n = trials
    p = successes / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4 * n * n)) / denom
    # Round-off can leave the bounds a hair outside [0, 1] (or off 0 exactly at p̂ = 0).
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return (lo, hi)


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value for ``b`` and ``c`` discordant pairs.

    p = min(1, 2·P[X ≤ min(b, c)]) with X ~ Binomial(b + c, ½): the conditional binomial test
    (equal tails, since the null distribution is symmetric). Computed with exact integers, so
    it is right for any count (no underflow at thousands of pairs). No discordant pair at all
    gives p = 1: nothing tells the two apart.
    """
    if b < 0 or c < 0:
        raise ValueError(f"discordant counts must be ≥ 0, got b={b}, c={c}")
    n = b + c
    if n == 0:
        return 1.0
    k = min(b, c)
    tail = sum(math.comb(n, i) for i in range(k + 1))
    # 2·tail / 2ⁿ: Python divides two integers of any size with one correct rounding.
    return min(1.0, (2 * tail) / (1 << n))


@dataclass(frozen=True)
class PairedTest:
    """One outcome (success, or collision) of controller ``a`` against ``b`` on shared scenes."""

    a: str
    b: str
    outcome: str  # "success" or "collision"
    scenes: int  # scenes both flew
    a_only: int  # McNemar's b: scenes where a had the outcome and b did not
    b_only: int  # McNemar's c: scenes where b had the outcome and a did not
    p_value: float  # exact two-sided McNemar

    def to_dict(self) -> dict[str, Any]:
        return {
            "scenes": self.scenes,
            f"{self.a}_only": self.a_only,
            f"{self.b}_only": self.b_only,
            "discordant": self.a_only + self.b_only,
            "p_value": self.p_value,
        }


def paired_tests(
    rows: list[dict[str, Any]], controllers: tuple[str, ...], outcomes: tuple[str, ...]
) -> list[PairedTest]:
    """Exact McNemar tests for every pair of controllers and every boolean outcome column.

    ``rows`` are flights (``scene``, ``controller`` and the outcome columns); only scenes flown
    by both controllers of a pair count.
    """
    by: dict[str, dict[int, dict[str, Any]]] = {c: {} for c in controllers}
    for r in rows:
        if r["controller"] in by:
            by[r["controller"]][int(r["scene"])] = r
    tests = []
    for a, b in combinations(controllers, 2):
        shared = sorted(set(by[a]) & set(by[b]))
        for outcome in outcomes:
            a_only = sum(1 for s in shared if by[a][s][outcome] and not by[b][s][outcome])
            b_only = sum(1 for s in shared if by[b][s][outcome] and not by[a][s][outcome])
            tests.append(PairedTest(a, b, outcome, len(shared), a_only, b_only,
                                    mcnemar_exact(a_only, b_only)))  # fmt: skip
    return tests
