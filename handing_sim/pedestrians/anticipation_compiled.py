"""`anticipation._give_way_neighbours`'s pass over the pairs, compiled with numba: for a crowd
that steps with the compiled ORCA (a capacity above `locomotion.COMPILED_ABOVE`, where numba is
loaded anyway), the pairs within range are found and go through one call instead of a k-d tree
and some fifty numpy calls.

The same floats: every quantity is the same IEEE operation on the same operands in the same
order as the numpy version's elementwise arrays (a 2-vector's dot product or squared length is
x + y, as there), and each walker's corrections are summed over the others in index order,
starting from +0.0, as `neighbours.row_sums` sums them (tests/test_large_crowd_paths.py
compares the two on random crowds)."""

from __future__ import annotations

import numpy as np
from numba import njit

from handing_sim.pedestrians.roles import FIRST, NONE, SECOND


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _pair(a, b, dpx, dpy, heading, vel, pref, reach, cos_fov, horizon, threshold, margin, second,
          min_time):  # fmt: skip
    """Walker a's correction for walker b, `dpx, dpy` from a to b (xy[b] - xy[a], coordinate
    by coordinate), as `_give_way_neighbours` computes it: (in conflict, x, y)."""
    dist = np.sqrt(dpx * dpx + dpy * dpy)
    if not (dist <= reach):
        return False, 0.0, 0.0
    if not ((dpx * heading[a, 0] + dpy * heading[a, 1]) / max(dist, 1e-9) >= cos_fov):
        return False, 0.0, 0.0
    # closest_approach, pair by pair.
    dvx, dvy = vel[b, 0] - pref[a, 0], vel[b, 1] - pref[a, 1]
    vv = dvx * dvx + dvy * dvy
    tau = -(dpx * dvx + dpy * dvy) / vv if vv > 1e-12 else 0.0
    if not tau > 0.0:  # np.maximum(tau, 0.0) leaves nothing in conflict at tau <= 0
        return False, 0.0, 0.0
    rx, ry = dpx + dvx * tau, dpy + dvy * tau
    mpd = np.sqrt(rx * rx + ry * ry)
    if not (tau <= horizon and mpd < threshold):
        return False, 0.0, 0.0
    # passing_roles along the sum of the pair's headings.
    mx, my = heading[a, 0] + heading[b, 0], heading[a, 1] + heading[b, 1]
    along = rx * mx + ry * my
    scale = np.sqrt(mx * mx + my * my)
    ahead = along / (scale if scale > 1e-9 else 1e-9)
    role = SECOND if ahead > margin else (FIRST if ahead < -margin else NONE)
    # _corrections.
    share = second if role == SECOND else (1.0 - second if role == FIRST else 0.5)
    if mpd > 1e-9:
        away_x, away_y = -rx / mpd, -ry / mpd
    else:
        sign = 1.0 if role == FIRST else -1.0
        away_x, away_y = sign * heading[a, 0], sign * heading[a, 1]
    gain = share * (threshold - mpd) / (tau if tau > min_time else min_time)
    return True, away_x * gain, away_y * gain


@njit(cache=True, nogil=True, error_model="numpy")
def corrections(
    walkers: np.ndarray,
    xy: np.ndarray,
    vel: np.ndarray,
    pref: np.ndarray,
    heading: np.ndarray,
    excluded: np.ndarray,
    reach: float,
    cos_fov: float,
    horizon: float,
    threshold: float,
    margin: float,
    second: float,
    min_time: float,
) -> tuple[bool, np.ndarray]:
    """(any pair in conflict, the corrections (n, 2) summed per walker) over the ordered pairs
    of the `walkers` (indices) within `reach` of each other, as `_give_way_neighbours` computes
    them. The pairs are found through a grid of square cells a hair wider than half of
    `reach`: a pair whose distance as `_pair` computes it is within `reach` differs by at most
    that in each coordinate, so it lies at most two cells apart and passes the box test, and
    the sums do not depend on the order the pairs are met in. About linear in walkers at a
    given density, as the k-d tree that `_give_way_neighbours` uses."""
    n = len(xy)
    w = len(walkers)
    out = np.zeros((n, 2))
    if w < 2:
        return False, out
    x0, y0 = xy[walkers[0], 0], xy[walkers[0], 1]
    x1, y1 = x0, y0
    for r in range(w):
        x, y = xy[walkers[r], 0], xy[walkers[r], 1]
        x0, x1 = min(x0, x), max(x1, x)
        y0, y1 = min(y0, y), max(y1, y)
    # The box test's half-width, a hair beyond `reach` (a coordinate difference an ulp beyond
    # it can still give a distance within it), and cells a hair wider than half of it, so
    # that two coordinates that far apart fall at most two cells apart whatever the quotients'
    # rounding. Half-width cells: the 5 x 5 cells searched cover 0.69 of the 3 x 3 cells of
    # the box's width (2.25 against 3.24 box widths squared), and the candidates with them.
    box = reach * (1.0 + 1e-9) + 1e-9
    box2 = box * box
    size = 0.5 * box * (1.0 + 1e-6)
    # Wider cells where the walkers are spread thin: a few cells per walker at most (from a
    # box's width on, adjacent cells are enough).
    while (int((x1 - x0) / size) + 1) * (int((y1 - y0) / size) + 1) > 4 * w + 16:
        size *= 2.0
    span = 2 if size < box else 1
    nx, ny = int((x1 - x0) / size) + 1, int((y1 - y0) / size) + 1
    cx = np.empty(w, dtype=np.int64)
    cy = np.empty(w, dtype=np.int64)
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    for r in range(w):
        cx[r] = min(int((xy[walkers[r], 0] - x0) / size), nx - 1)
        cy[r] = min(int((xy[walkers[r], 1] - y0) / size), ny - 1)
        start[cx[r] * ny + cy[r] + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    # The walkers cell by cell, with their positions beside them: a column's cells are
    # consecutive, so the cells searched in it are one run of members.
    members = np.empty(w, dtype=np.int64)
    mx = np.empty(w)
    my = np.empty(w)
    fill = start[:-1].copy()
    for r in range(w):
        c = cx[r] * ny + cy[r]
        q = fill[c]
        members[q] = walkers[r]
        mx[q], my[q] = xy[walkers[r], 0], xy[walkers[r], 1]
        fill[c] += 1
    # Each walker's terms, collected and then added from +0.0 in the order of the other's
    # index, as `neighbours.row_sums` adds them (a walker has at most w - 1).
    others = np.empty(w, dtype=np.int64)
    tx = np.empty(w)
    ty = np.empty(w)
    any_conflict = False
    for r in range(w):
        a = walkers[r]
        ax, ay = xy[a, 0], xy[a, 1]
        count = 0
        for gx in range(max(cx[r] - span, 0), min(cx[r] + span + 1, nx)):
            column = gx * ny
            first = start[column + max(cy[r] - span, 0)]
            last = start[column + min(cy[r] + span + 1, ny)]
            for q in range(first, last):
                b = members[q]
                if b == a:
                    continue
                dx, dy = mx[q] - ax, my[q] - ay
                if dx * dx + dy * dy > box2 or excluded[a, b]:  # beyond reach whatever the rounding
                    continue
                hit, x, y = _pair(a, b, dx, dy, heading, vel, pref, reach, cos_fov, horizon,
                                  threshold, margin, second, min_time)  # fmt: skip
                if hit:
                    others[count] = b
                    tx[count], ty[count] = x, y
                    count += 1
        if count == 0:
            continue
        any_conflict = True
        for k in np.argsort(others[:count]):
            out[a, 0] += tx[k]
            out[a, 1] += ty[k]
    return any_conflict, out
