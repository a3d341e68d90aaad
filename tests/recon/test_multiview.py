"""N-view triangulation (Eq. 3–4 stacked) on exact synthetic views."""

from __future__ import annotations

import numpy as np

from quadavoid.frames import rotation_from_euler
from quadavoid.recon.multiview import max_triangulation_angle, triangulate_multiview

K = np.array([[700.0, 0, 320], [0, 700, 240], [0, 0, 1]])


def _views(n):
    R = rotation_from_euler(0.02 * np.arange(n), -0.01 * np.arange(n), 0.03 * np.arange(n))
    t = np.column_stack([-0.4 * np.arange(n), 0.05 * np.arange(n), 0.1 * np.arange(n)])
    return R, t


def test_exact_points_from_padded_views():
    rng = np.random.default_rng(0)
    R, t = _views(6)
    X = rng.uniform([-3, -2, 8], [3, 2, 20], (50, 3))
    M = K @ np.concatenate([R, t[:, :, None]], axis=2)  # (6, 3, 4)
    Xc = np.einsum("vij,pj->pvi", R, X) + t  # (P, V, 3)
    px = Xc[..., :2] / Xc[..., 2:] @ K[:2, :2].T + K[:2, 2]
    mask = rng.random((50, 6)) < 0.6
    mask[:, :2] = True  # at least two views each
    garbage = np.where(mask[..., None], px, 1e6)  # padded views hold nonsense
    out = triangulate_multiview(np.broadcast_to(M, (50, 6, 3, 4)), garbage, mask)
    assert np.max(np.abs(out - X)) < 1e-8


def test_one_view_is_nan():
    R, t = _views(2)
    M = K @ np.concatenate([R, t[:, :, None]], axis=2)
    out = triangulate_multiview(M[None], np.zeros((1, 2, 2)), np.array([[True, False]]))
    assert np.all(np.isnan(out))


def test_max_triangulation_angle_right_angle():
    centres = np.array([[[1.0, 0, 0], [0, 1.0, 0], [0.5, 0.5, 0]]])
    angle = max_triangulation_angle(centres, np.zeros((1, 3)), np.array([[True, True, False]]))
    assert np.isclose(np.degrees(angle[0]), 90.0)
