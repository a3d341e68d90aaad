"""Tracks: union-find against scipy's connected components, and the track rules."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from quadavoid.errors import OptionsError
from quadavoid.recon.tracks import (
    VerifyOptions,
    build_tracks,
    sequential_pairs,
    union_find,
    verify_matches,
)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_union_find_matches_scipy_components(seed):
    rng = np.random.default_rng(seed)
    n = 2000
    edges = rng.integers(0, n, (1500, 2))
    labels = union_find(n, edges)
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    k, ref = connected_components(graph, directed=False)
    # same partition: a bijection between our roots and scipy's labels
    pairs = np.unique(np.column_stack([labels, ref]), axis=0)
    assert len(pairs) == k == len(np.unique(labels))
    # the root is the smallest node of its component
    for comp in range(0, k, 97):
        members = np.flatnonzero(ref == comp)
        assert np.all(labels[members] == members.min())


def test_union_find_long_chain():
    n = 1000
    edges = np.column_stack([np.arange(1, n), np.arange(n - 1)])[::-1]  # a path, reversed
    assert np.all(union_find(n, edges) == 0)


def test_build_tracks_chains_and_drops_ambiguous_frames():
    # frame 0 kp 0 - frame 1 kp 0 - frame 2 kp 0: one track of three
    # frame 0 kp 1 - frame 1 kp 1, and frame 1 kp 2 - frame 2 kp 1 - frame 0 kp 1:
    # the second track holds kp 1 and kp 2 of frame 1: both dropped, frames 0 and 2 stay
    matches = {
        (0, 1): np.array([[0, 0], [1, 1]]),
        (1, 2): np.array([[0, 0], [2, 1]]),
        (0, 2): np.array([[1, 1]]),
    }
    tr = build_tracks([3, 3, 3], matches)
    assert len(tr) == 2
    t0 = tr.track_of[0][0]
    assert tr.track_of[1][0] == t0 and tr.track_of[2][0] == t0
    t1 = tr.track_of[0][1]
    assert t1 != t0 and tr.track_of[2][1] == t1
    assert tr.track_of[1][1] == -1 and tr.track_of[1][2] == -1
    assert sorted(tr.lengths.tolist()) == [2, 3]
    fr, kp = tr.observations(t1)
    assert sorted(zip(fr.tolist(), kp.tolist(), strict=True)) == [(0, 1), (2, 1)]


def test_sequential_pairs():
    assert sequential_pairs(4, 2) == [(0, 1), (0, 2), (1, 2), (1, 3), (2, 3)]


def test_verify_matches_keeps_the_epipolar_inliers():
    rng = np.random.default_rng(0)
    X = rng.uniform([-4, -3, 6], [4, 3, 12], (200, 3))
    t = np.array([-0.5, 0.05, 0.1])
    u1 = X[:, :2] / X[:, 2:] * 500 + [320, 240]
    X2 = X + t
    u2 = X2[:, :2] / X2[:, 2:] * 500 + [320, 240]
    u2[:40] = rng.uniform([0, 0], [640, 480], (40, 2))  # 40 outliers
    m = np.column_stack([np.arange(200), np.arange(200)])
    kept = verify_matches(u1, u2, m, VerifyOptions(), np.random.default_rng(1))
    assert set(kept[:, 0].tolist()) >= set(range(40, 200))
    assert len(set(kept[:, 0].tolist()) & set(range(40))) <= 2  # a random point may lie on it


def test_verify_options_name_the_field():
    with pytest.raises(OptionsError, match="max_error_px"):
        VerifyOptions(max_error_px=0)
