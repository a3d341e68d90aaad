"""The dense matcher's reduction in one pass: nearest, second-nearest and reverse-nearest.

``match_features`` forms the squared distances d²(i, j) = (|a_i|² + |b_j|²) − 2 a_i·b_j from one
BLAS product and needs, per row, the nearest column, its distance and the second-smallest
distance (Lowe's ratio), and per column the nearest row (the mutual check). numpy gets these in
five passes over the (n1, n2) matrix, one of them a column-wise ``argmin`` that walks it with a
stride of a whole row; :func:`nearest_two_and_reverse` reads the product once. It computes every
distance with numpy's float32 operations in numpy's order and keeps numpy's tie rule (the first
index of a minimum), so the matches are bit-identical to the numpy path.
"""

from __future__ import annotations

import numpy as np

from quadavoid.jit import njit


@njit(nogil=True)
def nearest_two_and_reverse(
    dot: np.ndarray, norm1: np.ndarray, norm2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """From ``dot`` (n1, n2) float32 = A·Bᵀ and the squared norms ``norm1`` (n1,), ``norm2``
    (n2,) float32: per row the nearest column (n1,) int64, its squared distance and the second
    smallest (n1,) float32; per column the nearest row (n2,) int64."""
    n1, n2 = dot.shape
    two = np.float32(2.0)
    best = np.zeros(n1, np.int64)
    d_best = np.full(n1, np.inf, np.float32)
    d_second = np.full(n1, np.inf, np.float32)
    col_best = np.zeros(n2, np.int64)
    col_d = np.full(n2, np.inf, np.float32)
    for i in range(n1):
        b1 = np.float32(np.inf)
        b2 = np.float32(np.inf)
        k = 0
        ni = norm1[i]
        for j in range(n2):
            d = (ni + norm2[j]) - two * dot[i, j]  # numpy's float32 operations, in its order
            if d < b1:
                b2 = b1
                b1 = d
                k = j
            elif d < b2:
                b2 = d
            if d < col_d[j]:  # strict: the first row of a tie keeps it, as argmin does
                col_d[j] = d
                col_best[j] = i
        best[i] = k
        d_best[i] = b1
        d_second[i] = b2
    return best, d_best, d_second, col_best
