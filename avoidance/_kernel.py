"""Numba kernels of the compiled fuzzy engine (see engines.CompiledEngine).

Per evaluation:

1. input memberships by linear interpolation in the precomputed samples (the same arrays
   scikit-fuzzy interpolates, so the two engines fuzzify identically), inputs clipped to the
   universe as ``ControlSystemSimulation(clip_to_bounds=True)`` does;
2. rule strengths: min over the two antecedents, max per output set (Mamdani min/max) via the
   precomputed rule table ``rule_out[angle_set, distance_set] -> output set``;
3. centroid of the aggregated output ``max_k min(s_k, tri_k(y))`` integrated *exactly* in
   closed form: the output sets form a chain sorted by peak, so at most two clipped sets overlap
   anywhere and inclusion–exclusion over clipped triangles gives area and moment in O(number of
   sets), not O(samples). scikit-fuzzy integrates the same piecewise-linear function on its
   sampled universe (refined at the clip levels), so the two differ only where two clipped sets
   cross between samples: ~1e-4° with the 0.1° output grid.
"""

from __future__ import annotations

import numba
import numpy as np

from quadavoid.jit import njit

_NJIT = {"nogil": True, "fastmath": False, "error_model": "numpy"}


@njit(**_NJIT)
def _interp_row(x, lo, step, n, samples, out):
    # Clip to the universe (scikit-fuzzy's default), then linear interpolation between samples.
    hi = lo + step * (n - 1)
    if x <= lo:
        x = lo
    elif x >= hi:
        x = hi
    k = int((x - lo) / step)
    if k > n - 2:
        k = n - 2
    if k < 0:
        k = 0
    x0 = lo + step * k
    t = (x - x0) / step
    for j in range(samples.shape[1]):
        out[j] = samples[k, j] + t * (samples[k + 1, j] - samples[k, j])


@njit(**_NJIT)
def _clipped_triangle(p, xm, q, h, level):
    """Area and first moment of the triangle (p, 0)–(xm, h)–(q, 0) clipped at ``level``."""
    t = min(level, h)
    if t <= 0.0 or q <= p:
        return 0.0, 0.0
    r = t / h
    xl = p + r * (xm - p)  # the left side reaches the clip level
    xr = q - r * (q - xm)
    a1 = 0.5 * t * (xl - p)
    a2 = t * (xr - xl)
    a3 = 0.5 * t * (q - xr)
    m = a1 * (p + 2.0 * (xl - p) / 3.0) + a2 * 0.5 * (xl + xr) + a3 * (xr + (q - xr) / 3.0)
    return a1 + a2 + a3, m


@njit(**_NJIT)
def _centroid(s, oa, ob, oc):
    """Exact centroid of max_k min(s_k, tri_k(y)); returns (value, area).

    The output sets form a chain (each overlaps only its neighbours), so at most two clipped
    sets are non-zero at any y and inclusion–exclusion is exact:
    ∫max = Σ_k ∫min(s_k, tri_k) − Σ_k ∫min(s_k, s_k+1, fall_k, rise_k+1), where the last
    integrand is the clipped triangle under both neighbours' sides. O(K), no sampling.
    """
    nk = s.shape[0]
    area = 0.0
    moment = 0.0
    for k in range(nk):
        if s[k] > 0.0:
            ak, mk = _clipped_triangle(oa[k], ob[k], oc[k], 1.0, s[k])
            area += ak
            moment += mk
        if k + 1 < nk and s[k] > 0.0 and s[k + 1] > 0.0:
            p = oa[k + 1]  # the right neighbour rises from here …
            q = oc[k]  # … while this set falls to zero here
            if q > p:
                wl = oc[k] - ob[k]
                wr = ob[k + 1] - oa[k + 1]
                xm = (q * wr + p * wl) / (wl + wr)  # the two sides cross
                h = (q - xm) / wl
                ao, mo = _clipped_triangle(p, xm, q, h, min(s[k], s[k + 1]))
                area -= ao
                moment -= mo
    if area <= 0.0:
        return 0.0, 0.0
    return moment / area, area


@njit(**_NJIT)
def _eval_one(
    d, th, dlo, dstep, dsamp, alo, astep, asamp, rule_out, oa, ob, oc, ulo, uhi, mud, mua, s
):
    _interp_row(d, dlo, dstep, dsamp.shape[0], dsamp, mud)
    _interp_row(th, alo, astep, asamp.shape[0], asamp, mua)
    for k in range(s.shape[0]):
        s[k] = 0.0
    for i in range(mua.shape[0]):
        if mua[i] <= 0.0:
            continue
        for j in range(mud.shape[0]):
            w = min(mua[i], mud[j])
            k = rule_out[i, j]
            if k >= 0 and w > s[k]:
                s[k] = w
    return _centroid(s, oa, ob, oc)


@njit(**_NJIT)
def evaluate_scalar(d, th, dlo, dstep, dsamp, alo, astep, asamp, rule_out, oa, ob, oc, ulo, uhi):
    mud = np.empty(dsamp.shape[1])
    mua = np.empty(asamp.shape[1])
    s = np.empty(oa.shape[0])
    return _eval_one(
        d, th, dlo, dstep, dsamp, alo, astep, asamp, rule_out, oa, ob, oc, ulo, uhi, mud, mua, s
    )


@njit(**_NJIT)
def _batch_range(
    start,
    stop,
    d,
    th,
    dlo,
    dstep,
    dsamp,
    alo,
    astep,
    asamp,
    rule_out,
    oa,
    ob,
    oc,
    ulo,
    uhi,
    out,
    area,
):
    mud = np.empty(dsamp.shape[1])
    mua = np.empty(asamp.shape[1])
    s = np.empty(oa.shape[0])
    for n in range(start, stop):
        out[n], area[n] = _eval_one(
            d[n],
            th[n],
            dlo,
            dstep,
            dsamp,
            alo,
            astep,
            asamp,
            rule_out,
            oa,
            ob,
            oc,
            ulo,
            uhi,
            mud,
            mua,
            s,
        )


@njit(**_NJIT)
def evaluate_batch(
    d, th, dlo, dstep, dsamp, alo, astep, asamp, rule_out, oa, ob, oc, ulo, uhi, out, area
):
    _batch_range(
        0,
        d.shape[0],
        d,
        th,
        dlo,
        dstep,
        dsamp,
        alo,
        astep,
        asamp,
        rule_out,
        oa,
        ob,
        oc,
        ulo,
        uhi,
        out,
        area,
    )


@njit(parallel=True, **_NJIT)
def evaluate_batch_parallel(
    d, th, dlo, dstep, dsamp, alo, astep, asamp, rule_out, oa, ob, oc, ulo, uhi, out, area
):
    # Contiguous chunks, one per thread-sized slice; each chunk owns its scratch arrays.
    n = d.shape[0]
    chunks = 64
    size = (n + chunks - 1) // chunks
    for c in numba.prange(chunks):
        start = c * size
        stop = min(n, start + size)
        if start < stop:
            _batch_range(
                start,
                stop,
                d,
                th,
                dlo,
                dstep,
                dsamp,
                alo,
                astep,
                asamp,
                rule_out,
                oa,
                ob,
                oc,
                ulo,
                uhi,
                out,
                area,
            )
