"""`social.common_focus` for many sets of onlookers at once, for a crowd that steps with the
compiled ORCA (a capacity above `locomotion.COMPILED_ABOVE`, where numba is loaded anyway):
the sums over each set's lines of sight in one compiled call, numpy's LAPACK for the 2 x 2
eigenvalues (only where a closed form lies too near the threshold to decide) and solves (all
sets in one stacked call, which solves each matrix as a call of its own would), and the counts
in a second compiled call.

The same floats as `common_focus`: its sums over the lookers (`proj.sum(axis=0)`, the
einsum and the means) are numpy's sequential reductions from +0.0 over the outer axis, written
out in the same order; the rest is elementwise (tests/test_large_crowd_paths.py compares the
two on random sets)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from handing_sim.pedestrians.social import _PARALLEL, FAR, SINGLE

# A closed-form eigenvalue this close (relative to the set's size) to the parallel threshold
# is decided by numpy's eigvalsh, as common_focus decides it.
_MARGIN = 1e-9


@njit(cache=True, nogil=True, error_model="numpy")
def _sums(members, offsets, points, facing):
    """Per set: the normal matrix `a` (4: a00 a01 a10 a11), `b` (2), the closed-form smaller
    eigenvalue of `a`, the sum of the facings (2) and the mean of the points (2), whether the
    closed form puts the lines of sight below the parallel threshold, and whether it lies too
    near the threshold to decide (`_MARGIN`)."""
    k_sets = len(offsets) - 1
    a = np.zeros((k_sets, 4))
    b = np.zeros((k_sets, 2))
    lam = np.zeros(k_sets)
    parallel = np.zeros(k_sets, dtype=np.bool_)
    unsure = np.zeros(k_sets, dtype=np.bool_)
    fsum = np.zeros((k_sets, 2))
    pmean = np.zeros((k_sets, 2))
    for s in range(k_sets):
        a00 = a01 = a10 = a11 = 0.0
        b0 = b1 = 0.0
        f0s = f1s = 0.0
        p0s = p1s = 0.0
        for q in range(offsets[s], offsets[s + 1]):
            k = members[q]
            f0, f1 = facing[k, 0], facing[k, 1]
            x0, x1 = points[k, 0], points[k, 1]
            # proj = eye - f f^T, entry by entry.
            e00, e01 = 1.0 - f0 * f0, 0.0 - f0 * f1
            e10, e11 = 0.0 - f1 * f0, 1.0 - f1 * f1
            a00 += e00
            a01 += e01
            a10 += e10
            a11 += e11
            b0 += e00 * x0 + e01 * x1
            b1 += e10 * x0 + e11 * x1
            f0s += f0
            f1s += f1
            p0s += x0
            p1s += x1
        m = offsets[s + 1] - offsets[s]
        a[s, 0], a[s, 1], a[s, 2], a[s, 3] = a00, a01, a10, a11
        b[s, 0], b[s, 1] = b0, b1
        half = 0.5 * (a00 - a11)
        lam[s] = 0.5 * (a00 + a11) - math.sqrt(half * half + a01 * a01)
        fsum[s, 0], fsum[s, 1] = f0s, f1s
        pmean[s, 0], pmean[s, 1] = p0s / m, p1s / m
        bound = _PARALLEL * m
        parallel[s] = lam[s] < bound
        unsure[s] = abs(lam[s] - bound) <= _MARGIN * max(float(m), 1.0)
    return a, b, fsum, pmean, parallel, unsure


@njit(cache=True, nogil=True, error_model="numpy")
def _finish(members, offsets, points, facing, parallel, q, fsum, pmean, cos_tolerance):
    """Per set, from the points `q` solved for (rows of sets not `parallel`): its count and
    point as `common_focus` returns them (a parallel set's point far along its lookers' mean
    facing, a lone looker's along its line of sight, lookers facing every which way none)."""
    k_sets = len(offsets) - 1
    size = np.zeros(k_sets)
    for s in range(k_sets):
        size[s] = np.hypot(fsum[s, 0], fsum[s, 1])
        if parallel[s]:
            d = size[s] if size[s] > 0.0 else 1.0
            q[s, 0] = pmean[s, 0] + fsum[s, 0] / d * FAR
            q[s, 1] = pmean[s, 1] + fsum[s, 1] / d * FAR
    counts = _counts(members, offsets, points, facing, q, cos_tolerance)
    point = np.empty((k_sets, 2))
    for s in range(k_sets):
        first = members[offsets[s]]
        if offsets[s + 1] - offsets[s] == 1:
            counts[s] = 1
            point[s, 0] = points[first, 0] + facing[first, 0] * SINGLE
            point[s, 1] = points[first, 1] + facing[first, 1] * SINGLE
        elif parallel[s] and size[s] < 1e-9:
            counts[s] = 0
            point[s, 0], point[s, 1] = pmean[s, 0], pmean[s, 1]
        else:
            point[s, 0], point[s, 1] = q[s, 0], q[s, 1]
    return counts, point


@njit(cache=True, nogil=True, error_model="numpy")
def _counts(members, offsets, points, facing, q, cos_tolerance):
    """Per set: how many of its lookers face its point `q` within the tolerance."""
    k_sets = len(offsets) - 1
    out = np.zeros(k_sets, dtype=np.int64)
    for s in range(k_sets):
        n = 0
        for r in range(offsets[s], offsets[s + 1]):
            k = members[r]
            tx, ty = q[s, 0] - points[k, 0], q[s, 1] - points[k, 1]
            dist = np.hypot(tx, ty)
            cos = (tx * facing[k, 0] + ty * facing[k, 1]) / (dist if dist > 1e-9 else 1e-9)
            if dist > 1e-9 and cos >= cos_tolerance:
                n += 1
        out[s] = n
    return out


def common_foci(
    members: np.ndarray,
    offsets: np.ndarray,
    points: np.ndarray,
    facing: np.ndarray,
    tolerance: float,
) -> list[tuple[int, np.ndarray]]:
    """`common_focus(points[set], facing[set], tolerance)` for every set, the sets given as
    the rows `members[offsets[s]:offsets[s + 1]]` of `points` and `facing` (each non-empty)."""
    a, b, fsum, pmean, parallel, unsure = _sums(members, offsets, points, facing)
    if unsure.any():
        sizes = np.diff(offsets)[unsure]
        a_unsure = a[unsure].reshape(-1, 2, 2)
        parallel[unsure] = np.linalg.eigvalsh(a_unsure)[:, 0] < _PARALLEL * sizes
    q = np.empty((len(offsets) - 1, 2))
    solve = ~parallel
    if solve.any():
        q[solve] = np.linalg.solve(a[solve].reshape(-1, 2, 2), b[solve][:, :, None])[:, :, 0]
    counts, point = _finish(
        members, offsets, points, facing, parallel, q, fsum, pmean, math.cos(tolerance)
    )
    return list(zip(counts.tolist(), point, strict=True))


@njit(cache=True, nogil=True, error_model="numpy")
def seen_standing(xy, speed, heading, viewers, standing_speed, reach, cos_fov):
    """`social.seen_standing` in one compiled call: (standing, seen), the same comparisons of
    the same floats (each difference, its length through the C library's hypot as numpy's,
    the dot product x + y as numpy sums a 2-vector's products, Python's `max`)."""
    n = len(xy)
    count = 0
    for k in range(n):
        if speed[k] < standing_speed:
            count += 1
    standing = np.empty(count, dtype=np.int64)
    count = 0
    for k in range(n):
        if speed[k] < standing_speed:
            standing[count] = k
            count += 1
    seen = np.zeros((len(viewers), count), dtype=np.bool_)
    for r in range(len(viewers)):
        v = viewers[r]
        for c in range(count):
            s = standing[c]
            dx, dy = xy[s, 0] - xy[v, 0], xy[s, 1] - xy[v, 1]
            dist = np.hypot(dx, dy)
            cos_b = (dx * heading[v, 0] + dy * heading[v, 1]) / max(dist, 1e-9)
            seen[r, c] = dist <= reach and dist > 1e-9 and cos_b >= cos_fov
    return standing, seen
