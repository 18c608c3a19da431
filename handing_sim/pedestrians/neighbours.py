"""Who is near whom: the candidate pairs of a pair mechanism (docs/model.md section 5).

A pair mechanism bounded by a range (the anticipation within its `range`) couples nobody farther
apart than that. In a crowd of a few dozen people or more, the pairs within range are a small
share of all n^2 at a given density, and a k-d tree (scipy.spatial.cKDTree) finds them in about
n log n, so the mechanism costs about linearly in people."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

# The tree's distances are rounded in their own way (squared, against its own r^2); a search
# this much wider than asked returns every pair a caller's own distance puts within range, so
# the caller decides the boundary itself, by the same floats as its all-pairs arrays.
_SLACK = 1e-9


def pairs_within(xy: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """(i, j): the ordered pairs i != j of the rows of `xy` (n, 2) at most `reach` apart (both
    (i, j) and (j, i)), with perhaps a few a hair farther (the caller tests the distance
    itself), in no particular order."""
    if len(xy) < 2:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    pairs = cKDTree(xy).query_pairs(reach * (1.0 + _SLACK) + _SLACK, output_type="ndarray")
    pairs = pairs.astype(np.intp, copy=False)
    return np.concatenate([pairs[:, 0], pairs[:, 1]]), np.concatenate([pairs[:, 1], pairs[:, 0]])


def row_sums(rows: np.ndarray, cols: np.ndarray, terms: np.ndarray, n: int) -> np.ndarray:
    """(n, 2): for each row k, 0.0 plus the `terms` (m, 2) of the pairs (`rows`, `cols`) whose
    row is k, added one after another in the order of their columns, as numpy sums axis 1 of
    (n, n, 2) arrays (never pairwise). The all-pairs sum's terms left out here are +0.0, and
    each row holds at least one (its pair with itself), so starting from +0.0 gives the same
    floats: x + 0.0 is x except for x = -0.0, and a sum that starts from +0.0 is never -0.0."""
    out = np.zeros((n, 2))
    if len(rows) == 0:
        return out
    m = len(rows)
    order = np.argsort(rows * n + cols)
    rows, terms = rows[order], terms[order]
    # The rank of each term within its row: terms of equal rank belong to different rows, so
    # each rank is one vectorised += over distinct rows.
    first = np.ones(m, dtype=bool)
    np.not_equal(rows[1:], rows[:-1], out=first[1:])
    starts = np.flatnonzero(first)
    rank = np.arange(m) - np.repeat(starts, np.diff(np.append(starts, m)))
    for k in range(int(rank.max()) + 1):
        at = rank == k
        out[rows[at]] += terms[at]
    return out
