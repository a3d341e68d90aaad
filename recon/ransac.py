"""A generic, geometry-free RANSAC loop (COLMAP's ``RANSAC<Estimator>`` / ``LORANSAC`` split).

The loop only samples, scores and keeps the best; an estimator says its minimal sample size,
fits models from samples and computes residuals. Everything is vectorized over a leading batch
of hypotheses: one call fits ``B`` minimal samples at once and one call scores ``B`` models
against all ``N`` data points, so there is no Python loop over hypotheses, only over batches.

Estimator protocol (duck-typed)::

    sample_size: int                                    # minimal sample size
    fit_batch(samples (B, s, D)) -> models (M, ...)     # any number of models per sample
    residuals_batch(models (M, ...), data (N, D)) -> (M, N) squared residuals
    fit(sample (s, D)) -> list[model]                   # thin wrappers over the batched pair
    residuals(model, data (N, D)) -> (N,)

Scoring is MSAC (Torr & Zisserman 2000): the sum of squared residuals truncated at the squared
threshold, which ranks models of equal inlier count by how well they fit; ``support`` reports
the inlier count. The trial count adapts to the best inlier ratio found so far
(:func:`num_trials_required`, Hartley & Zisserman 2nd ed. §4.7.1, Eq. 4.18).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from quadavoid import checks
from quadavoid.errors import OptionsError


class Estimator(Protocol):
    sample_size: int

    def fit_batch(self, samples: np.ndarray) -> np.ndarray: ...

    def residuals_batch(self, models: np.ndarray, data: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class RansacOptions:
    """Options of :func:`ransac`; ``max_error`` is in the residual's own (unsquared) units."""

    max_error: float = 1.0  # inlier threshold on the unsquared residual (e.g. px); squared inside
    confidence: float = 0.999  # probability that at least one sample is outlier-free
    min_num_trials: int = 64  # never stop before this many hypotheses
    max_num_trials: int = 10_000  # hard cap on hypotheses
    batch_size: int = 64  # hypotheses fitted and scored per vectorized step
    min_inlier_ratio: float = 0.0  # a best model below this inlier ratio is success=False
    local_optimization: bool = True  # LO-RANSAC: refit on the inliers of each new best model
    lo_num_iterations: int = 4  # refits per local optimisation
    lo_threshold_multiplier: float = 2.0  # LO first refits on a looser set, then shrinks to 1×

    def __post_init__(self) -> None:
        checks.positive(self, "max_error")
        checks.in_range(self, "confidence", 0.0, 1.0, low_open=True, high_open=True)
        checks.integer(self, "min_num_trials", minimum=1)
        checks.integer(self, "max_num_trials", minimum=1)
        if self.max_num_trials < self.min_num_trials:
            raise OptionsError(
                "max_num_trials",
                f"must be >= min_num_trials ({self.min_num_trials}), got {self.max_num_trials}",
            )
        checks.integer(self, "batch_size", minimum=1)
        checks.probability(self, "min_inlier_ratio")
        checks.boolean(self, "local_optimization")
        checks.integer(self, "lo_num_iterations", minimum=0)
        checks.finite(self, "lo_threshold_multiplier")
        if self.lo_threshold_multiplier < 1.0:
            raise OptionsError(
                "lo_threshold_multiplier", f"must be >= 1, got {self.lo_threshold_multiplier}"
            )


@dataclass
class RansacReport:
    """What :func:`ransac` found. ``success=False`` (not an exception) when nothing fits."""

    success: bool
    num_trials: int
    support: int  # number of inliers of ``model``
    score: float  # MSAC cost of ``model`` (lower is better)
    inlier_mask: np.ndarray  # (N,) bool
    model: Any = None
    reason: str = ""
    residuals: np.ndarray | None = field(default=None, repr=False)  # (N,) squared, of ``model``


def num_trials_required(
    num_inliers: int, num_samples: int, sample_size: int, confidence: float
) -> int:
    """Trials needed to draw one all-inlier sample with probability ``confidence``.

    ``k = log(1 - p) / log(1 - w^s)`` with w the inlier ratio and s the sample size
    (Hartley & Zisserman §4.7.1, Eq. 4.18), rounded up. Returns 0 when there are no samples to
    draw, 1 when every point is an inlier and a huge number when there are no inliers.
    """
    if num_samples <= 0 or num_inliers < sample_size:
        return np.iinfo(np.int64).max if num_samples > 0 else 0
    ratio = num_inliers / num_samples
    p_good = ratio**sample_size
    if p_good >= 1.0:
        return 1
    denom = math.log1p(-p_good)
    if denom == 0.0:  # p_good below float resolution
        return np.iinfo(np.int64).max
    return math.ceil(math.log(1.0 - confidence) / denom)


def draw_samples(
    rng: np.random.Generator, num_data: int, sample_size: int, count: int
) -> np.ndarray:
    """(count, sample_size) indices, each row ``sample_size`` distinct indices of ``num_data``.

    Rows of independent uniform draws, redrawn where a row repeats an index: a uniform random
    subset (rejection sampling). With N ≫ s repeats are rare (8 of 1000: 2.8 % of rows), so this
    is a few integer draws per row instead of an O(N) shuffle; for N close to s, where rejection
    would loop, the first s of a random permutation are used.
    """
    if sample_size > num_data:
        raise ValueError(f"cannot draw {sample_size} distinct indices from {num_data}")
    if num_data < 4 * sample_size:
        return np.argsort(rng.random((count, num_data)), axis=1)[:, :sample_size]
    idx = rng.integers(0, num_data, (count, sample_size))
    while True:
        srt = np.sort(idx, axis=1)
        bad = np.any(srt[:, 1:] == srt[:, :-1], axis=1)
        if not bad.any():
            return idx
        idx[bad] = rng.integers(0, num_data, (int(bad.sum()), sample_size))


def _msac(residuals_sq: np.ndarray, threshold_sq: float) -> np.ndarray:
    """(M, N) squared residuals -> (M,) truncated-quadratic costs; NaN counts as an outlier."""
    # fmin returns the threshold where the residual is NaN (and inf exceeds it anyway)
    return np.fmin(residuals_sq, threshold_sq).sum(axis=-1)


def ransac(
    estimator: Any,
    data: np.ndarray,
    options: RansacOptions,
    rng: np.random.Generator,
    local_estimator: Any | None = None,
) -> RansacReport:
    """Robustly fit ``estimator`` to ``data`` (N, D).

    ``local_estimator`` (defaults to ``estimator``) is the non-minimal solver used for local
    optimisation (LO-RANSAC, Chum et al. 2003): each time a hypothesis beats the best so far,
    it is refitted on its inliers — first at ``lo_threshold_multiplier`` × the threshold, then
    at the threshold — and the refit replaces it when it scores better.
    """
    data = np.asarray(data, dtype=np.float64)
    if data.ndim != 2:
        raise ValueError(f"data must be (N, D), got shape {data.shape}")
    n = data.shape[0]
    s = int(estimator.sample_size)
    thr_sq = float(options.max_error) ** 2
    empty = np.zeros(n, dtype=bool)
    if n < s:
        return RansacReport(False, 0, 0, math.inf, empty, reason=f"{n} points, need >= {s}")
    lo_est = local_estimator if local_estimator is not None else estimator

    best_model = None
    best_cost = math.inf
    best_res: np.ndarray | None = None
    trials = 0
    needed = options.max_num_trials
    while trials < min(max(needed, options.min_num_trials), options.max_num_trials):
        count = min(options.batch_size, options.max_num_trials - trials)
        idx = draw_samples(rng, n, s, count)  # (B, s)
        trials += count
        models = estimator.fit_batch(data[idx])  # (M, ...)
        if len(models) == 0:
            continue
        res = estimator.residuals_batch(models, data)  # (M, N)
        costs = _msac(res, thr_sq)
        k = int(np.argmin(costs))
        if costs[k] >= best_cost:
            continue
        best_model, best_cost, best_res = models[k], float(costs[k]), res[k]
        if options.local_optimization and options.lo_num_iterations > 0:
            best_model, best_cost, best_res = _local_optimization(
                lo_est, data, best_model, best_cost, best_res, options
            )
        num_inl = int(np.count_nonzero(best_res <= thr_sq))
        needed = min(num_trials_required(num_inl, n, s, options.confidence), options.max_num_trials)

    if best_model is None or best_res is None:
        return RansacReport(False, trials, 0, math.inf, empty, reason="no model could be fitted")
    mask = best_res <= thr_sq
    support = int(np.count_nonzero(mask))
    ok = support >= s and support >= options.min_inlier_ratio * n
    reason = "" if ok else f"best model has {support} inliers of {n}"
    return RansacReport(ok, trials, support, best_cost, mask, best_model, reason, best_res)


def _local_optimization(
    estimator: Any,
    data: np.ndarray,
    model: Any,
    cost: float,
    res: np.ndarray,
    options: RansacOptions,
) -> tuple[Any, float, np.ndarray]:
    thr_sq = float(options.max_error) ** 2
    mults = np.linspace(options.lo_threshold_multiplier, 1.0, options.lo_num_iterations)
    previous: np.ndarray | None = None
    for mult in mults:
        inl = res <= thr_sq * mult**2
        if np.count_nonzero(inl) <= estimator.sample_size:
            break
        if previous is not None and np.array_equal(inl, previous):
            continue  # the same inliers refit to the same model
        previous = inl
        refit = estimator.fit_batch(data[inl][None])  # one non-minimal sample
        if len(refit) == 0:
            break
        r = estimator.residuals_batch(refit, data)
        c = _msac(r, thr_sq)
        k = int(np.argmin(c))
        if c[k] < cost:
            model, cost, res = refit[k], float(c[k]), r[k]
    return model, cost, res
