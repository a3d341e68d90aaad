"""The numba kernel of the scipy backend's DBSCAN (see zone.cluster_points).

Given the pairs of points within the radius, one pass counts neighbours, a union–find over the
core–core pairs joins the clusters (Tarjan's disjoint sets, path halving), and a last pass gives
each border point the cluster of its first core neighbour in pair order. The partition is the
one the connected components of the core–core graph give; only the cluster numbers differ
(zone._relabel then numbers clusters by first point, whatever the input numbering).
"""

from __future__ import annotations

import numpy as np

from quadavoid.jit import njit

_NJIT = {"nogil": True, "fastmath": False, "error_model": "numpy"}


@njit(**_NJIT)
def _root(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]  # path halving
        i = parent[i]
    return i


@njit(**_NJIT)
def dbscan_labels(n, pairs, min_points):
    """Cluster labels (n,) int64 from the pairs (P, 2) of points within the radius: a core
    point (≥ ``min_points`` within the radius, itself included) gets the index of its cluster's
    root, a border point that of a core neighbour, noise −1."""
    counts = np.ones(n, np.int64)
    for k in range(pairs.shape[0]):
        counts[pairs[k, 0]] += 1
        counts[pairs[k, 1]] += 1
    core = counts >= min_points
    parent = np.arange(n)
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        if core[a] and core[b]:
            ra, rb = _root(parent, a), _root(parent, b)
            if ra != rb:
                parent[max(ra, rb)] = min(ra, rb)
    labels = np.full(n, -1, np.int64)
    for i in range(n):
        if core[i]:
            labels[i] = _root(parent, i)
    owner = np.full(n, -1, np.int64)
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        if core[a] and not core[b] and owner[b] < 0:
            owner[b] = a
        elif core[b] and not core[a] and owner[a] < 0:
            owner[a] = b
    for i in range(n):
        if owner[i] >= 0:
            labels[i] = labels[owner[i]]
    return labels
