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
def _pair(a, b, xy, vel, pref, heading, excluded, reach, cos_fov, horizon, threshold, margin,
          second, min_time):  # fmt: skip
    """Walker a's correction for walker b, as `_give_way_neighbours` computes it: (in
    conflict, x, y)."""
    dpx, dpy = xy[b, 0] - xy[a, 0], xy[b, 1] - xy[a, 1]
    dist = np.sqrt(dpx * dpx + dpy * dpy)
    if not (dist <= reach) or excluded[a, b]:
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
def _summed(keys, tx, ty, count, n):
    """(any pair in conflict, each walker's corrections (n, 2)): the terms of the pairs
    (`keys`: a * n + b) added per walker from +0.0 in the order of the other's index, as
    `neighbours.row_sums` adds them."""
    out = np.zeros((n, 2))
    if count == 0:
        return False, out
    order = np.argsort(keys[:count])
    for k in order:
        a = keys[k] // n
        out[a, 0] += tx[k]
        out[a, 1] += ty[k]
    return True, out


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
    them. The pairs are found through a grid of square cells a hair wider than `reach`: a pair
    whose distance as `_pair` computes it is within `reach` differs by at most that in each
    coordinate, so it lies in the same or adjacent cells and passes the box test, and the
    sums do not depend on the order the pairs are met in. About linear in walkers at a given
    density, as the k-d tree that `_give_way_neighbours` uses."""
    n = len(xy)
    w = len(walkers)
    if w < 2:
        return _summed(np.empty(0, dtype=np.int64), np.empty(0), np.empty(0), 0, n)
    x0, y0 = xy[walkers[0], 0], xy[walkers[0], 1]
    x1, y1 = x0, y0
    for r in range(w):
        x, y = xy[walkers[r], 0], xy[walkers[r], 1]
        x0, x1 = min(x0, x), max(x1, x)
        y0, y1 = min(y0, y), max(y1, y)
    # The box test's half-width, a hair beyond `reach` (a coordinate difference an ulp beyond
    # it can still give a distance within it), and cells wider still, so that two coordinates
    # that far apart fall in the same or adjacent cells whatever the quotients' rounding.
    box = reach * (1.0 + 1e-9) + 1e-9
    box2 = box * box
    size = box * (1.0 + 1e-6)
    # Wider cells where the walkers are spread thin: a few cells per walker at most.
    while (int((x1 - x0) / size) + 1) * (int((y1 - y0) / size) + 1) > 4 * w + 16:
        size *= 2.0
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
    members = np.empty(w, dtype=np.int64)
    fill = start[:-1].copy()
    for r in range(w):
        c = cx[r] * ny + cy[r]
        members[fill[c]] = walkers[r]
        fill[c] += 1
    # At most every walker's neighbours in the adjacent cells: room for every term, allocated
    # once (arrays grown inside the loop would cost numba's reference counting at every pair).
    room = 0
    for gx in range(nx):
        for gy in range(ny):
            near = 0
            for hx in range(max(gx - 1, 0), min(gx + 2, nx)):
                for hy in range(max(gy - 1, 0), min(gy + 2, ny)):
                    near += start[hx * ny + hy + 1] - start[hx * ny + hy]
            room += (start[gx * ny + gy + 1] - start[gx * ny + gy]) * near
    keys = np.empty(room, dtype=np.int64)
    tx = np.empty(room)
    ty = np.empty(room)
    count = 0
    for r in range(w):
        a = walkers[r]
        for gx in range(max(cx[r] - 1, 0), min(cx[r] + 2, nx)):
            for gy in range(max(cy[r] - 1, 0), min(cy[r] + 2, ny)):
                c = gx * ny + gy
                for q in range(start[c], start[c + 1]):
                    b = members[q]
                    if b == a:
                        continue
                    dx, dy = xy[b, 0] - xy[a, 0], xy[b, 1] - xy[a, 1]
                    if dx * dx + dy * dy > box2:  # beyond reach whatever the rounding
                        continue
                    hit, x, y = _pair(a, b, xy, vel, pref, heading, excluded, reach, cos_fov,
                                      horizon, threshold, margin, second, min_time)  # fmt: skip
                    if not hit:
                        continue
                    keys[count] = a * n + b
                    tx[count], ty[count] = x, y
                    count += 1
    return _summed(keys, tx, ty, count, n)
