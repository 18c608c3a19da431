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
    eigenvalue of `a`, the sum of the facings (2) and the mean of the points (2)."""
    k_sets = len(offsets) - 1
    a = np.zeros((k_sets, 4))
    b = np.zeros((k_sets, 2))
    lam = np.zeros(k_sets)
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
    return a, b, lam, fsum, pmean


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
    sizes = np.diff(offsets)
    a, b, lam, fsum, pmean = _sums(members, offsets, points, facing)
    a = a.reshape(-1, 2, 2)
    bound = _PARALLEL * sizes
    parallel = lam < bound
    unsure = np.abs(lam - bound) <= _MARGIN * np.maximum(sizes, 1.0)
    if unsure.any():
        parallel[unsure] = np.linalg.eigvalsh(a[unsure])[:, 0] < bound[unsure]
    q = np.empty((len(sizes), 2))
    solve = ~parallel
    if solve.any():
        q[solve] = np.linalg.solve(a[solve], b[solve][:, :, None])[:, :, 0]
    size = np.hypot(fsum[:, 0], fsum[:, 1])
    q[parallel] = (pmean + fsum / np.where(size > 0.0, size, 1.0)[:, None] * FAR)[parallel]
    counts = _counts(members, offsets, points, facing, q, math.cos(tolerance)).tolist()
    firsts = members[offsets[:-1]]
    # Single lookers, and lookers facing every which way (no common point), as common_focus.
    single = points[firsts] + facing[firsts] * SINGLE
    nowhere = (parallel & (size < 1e-9)).tolist()
    out = []
    for s, m in enumerate(sizes.tolist()):
        if m == 1:
            out.append((1, single[s]))
        elif nowhere[s]:
            out.append((0, pmean[s]))
        else:
            out.append((counts[s], q[s]))
    return out
