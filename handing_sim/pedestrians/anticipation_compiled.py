"""`anticipation._give_way_neighbours`'s pass over the pairs, compiled with numba: for a crowd
that steps with the compiled ORCA (a capacity above `locomotion.COMPILED_ABOVE`, where numba is
loaded anyway), the pairs within range go through one call instead of some fifty numpy calls.

The same floats: every quantity is the same IEEE operation on the same operands in the same
order as the numpy version's elementwise arrays (a 2-vector's dot product or squared length is
x + y, as there), and each walker's corrections are summed over the others in index order,
starting from +0.0, as `neighbours.row_sums` sums them (tests/test_large_crowd_paths.py
compares the two on random crowds)."""

from __future__ import annotations

import numpy as np
from numba import njit

from handing_sim.pedestrians.roles import FIRST, NONE, SECOND


@njit(cache=True, nogil=True, error_model="numpy")
def corrections(
    i: np.ndarray,
    j: np.ndarray,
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
    """(any pair in conflict, the corrections (n, 2) summed per walker) over the candidate
    ordered pairs (`i`, `j`) of walkers, as `_give_way_neighbours` computes them."""
    n = len(xy)
    m = len(i)
    keys = np.empty(m, dtype=np.int64)
    tx = np.empty(m)
    ty = np.empty(m)
    count = 0
    for k in range(m):
        a, b = i[k], j[k]
        dpx, dpy = xy[b, 0] - xy[a, 0], xy[b, 1] - xy[a, 1]
        dist = np.sqrt(dpx * dpx + dpy * dpy)
        if not (dist <= reach) or excluded[a, b]:
            continue
        if not ((dpx * heading[a, 0] + dpy * heading[a, 1]) / max(dist, 1e-9) >= cos_fov):
            continue
        # closest_approach, pair by pair.
        dvx, dvy = vel[b, 0] - pref[a, 0], vel[b, 1] - pref[a, 1]
        vv = dvx * dvx + dvy * dvy
        tau = -(dpx * dvx + dpy * dvy) / vv if vv > 1e-12 else 0.0
        if not tau > 0.0:  # np.maximum(tau, 0.0) leaves nothing in conflict at tau <= 0
            continue
        rx, ry = dpx + dvx * tau, dpy + dvy * tau
        mpd = np.sqrt(rx * rx + ry * ry)
        if not (tau <= horizon and mpd < threshold):
            continue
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
        keys[count] = a * n + b
        tx[count], ty[count] = away_x * gain, away_y * gain
        count += 1
    out = np.zeros((n, 2))
    if count == 0:
        return False, out
    order = np.argsort(keys[:count])
    for k in order:
        a = keys[k] // n
        out[a, 0] += tx[k]
        out[a, 1] += ty[k]
    return True, out
