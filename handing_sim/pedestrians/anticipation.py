"""Anticipating crossings with other walkers, before ORCA (docs/model.md section 5).

Each walker predicts, from what it perceives of the others (their positions and velocities)
and its own preferred velocity, the minimal predicted distance (MPD) and the time to the
closest approach with every walker in view (Olivier, Marin, Cretual & Pettre 2012):

    dp = x_j - x_i,  dv = v_j - v_i^pref,  tau* = max(0, -dp.dv / |dv|^2),
    r = dp + dv tau*,  MPD = |r|.

When the MPD is below the threshold (about 1 m) and tau* lies within the horizon, the walker
corrects its preferred velocity by moving its predicted position at tau* away from the other's,
by its share of the missing distance: dv_i = -r/|r| (threshold - MPD) / max(tau*, min_time).
The walker who would pass second, the one whose closest point lies behind the other's along
the pair's mean heading, takes the larger share (Olivier et al. 2013: the one giving way
contributes more); for it, away from the other means slower and behind, for the first faster
and ahead. ORCA then resolves what is left. Everything is vectorised over pairs: a few dozen
walkers cost one (n, n) pass, a larger crowd one pass over the pairs within `range` of each
other (found by a k-d tree, handing_sim.pedestrians.neighbours), so about n at a given density."""

from __future__ import annotations

import math

import numpy as np

from handing_sim.pedestrians.neighbours import pairs_within, row_sums
from handing_sim.pedestrians.params import AnticipationParams
from handing_sim.pedestrians.roles import FIRST, NONE, SECOND  # walker i's role against j


def closest_approach(
    xy: np.ndarray, own_vel: np.ndarray, other_vel: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(r, tau): for every ordered pair (i, j), the other's position relative to mine at the
    closest approach (n, n, 2) if i moves at `own_vel[i]` and j at `other_vel[j]`, and the time
    to it (n, n), tau >= 0 (0 when receding or not moving relative to each other)."""
    dp = xy[None, :, :] - xy[:, None, :]
    dv = other_vel[None, :, :] - own_vel[:, None, :]
    vv = np.sum(dv * dv, axis=2)
    moving = vv > 1e-12
    tau = np.where(moving, -np.sum(dp * dv, axis=2) / np.where(moving, vv, 1.0), 0.0)
    tau = np.maximum(tau, 0.0)
    return dp + dv * tau[:, :, None], tau


def passing_roles(r: np.ndarray, heading: np.ndarray, margin: float) -> np.ndarray:
    """(n, n) roles: SECOND when the other's closest point lies more than `margin` ahead of mine
    along the pair's mean heading (so it passes in front of me), FIRST when behind, NONE
    otherwise (head-on, or too close to call). `heading`: unit walking directions (n, 2)."""
    return _roles(r, heading[:, None, :] + heading[None, :, :], margin)


def _roles(r: np.ndarray, mean: np.ndarray, margin: float) -> np.ndarray:
    """`passing_roles` from the closest points `r` (..., 2) and the sums of the pairs' two
    headings `mean` (..., 2), for the (n, n) arrays or a list of pairs alike."""
    along = np.sum(r * mean, axis=-1)
    scale = np.maximum(np.linalg.norm(mean, axis=-1), 1e-9)
    ahead = along / scale
    roles = np.full(ahead.shape, NONE, dtype=int)
    roles[ahead > margin] = SECOND
    roles[ahead < -margin] = FIRST
    return roles


def give_way(
    xy: np.ndarray,
    vel: np.ndarray,
    pref: np.ndarray,
    heading: np.ndarray,
    excluded: np.ndarray,
    fov_half_angle: float,
    params: AnticipationParams,
    compiled: bool = False,
) -> np.ndarray:
    """The preferred velocities (n, 2) after anticipation. `xy`, `vel`: everyone's position and
    current velocity (what the others perceive); `pref`: each walker's own preferred velocity;
    `heading`: unit walking directions; `excluded`: (n, n) pairs that do not anticipate each
    other (a person and its walking partner). Below SMALL walkers, the pairs are walked in
    plain floats (`_give_way_pairs`), from LARGE on only the pairs within range are
    (`_give_way_neighbours`, or with `compiled` the same pass compiled with numba,
    `_give_way_compiled`): the same floats as the (n, n) arrays."""
    n = len(xy)
    if n < 2:
        return pref
    if n < SMALL:
        pass_over = _give_way_pairs
    elif n < LARGE:
        pass_over = _give_way_arrays
    elif compiled:
        pass_over = _give_way_compiled
    else:
        pass_over = _give_way_neighbours
    delta = pass_over(xy, vel, pref, heading, excluded, fov_half_angle, params)
    if delta is None:
        return pref
    size = np.hypot(delta[:, 0], delta[:, 1])
    cap = params.max_change.value
    delta = delta * np.minimum(1.0, cap / np.maximum(size, 1e-12))[:, None]
    return pref + delta


# Below this many walkers, `give_way` walks the pairs in plain floats: numpy's per-call
# overhead on (n, n) arrays of a dozen people costs more than the arithmetic (beyond, the
# n^2 Python pairs cost more). Both give the same floats at any n: numpy sums axis 1 of the
# C-ordered (n, n, 2) terms one row after another in index order, never pairwise, as the
# plain floats do (tests/test_crowd_shortcuts.py checks both up to 32 walkers).
SMALL = 12
# From this many walkers on, `give_way` computes only the pairs within `range` of each other,
# found by a k-d tree: at a given density their number grows about linearly in people,
# the (n, n) arrays' quadratically. Below, the tree and the bookkeeping of a pair list cost
# more than the arrays (measured on random crowds in the 12 m x 8 m hall and at 0.3 people
# per m^2: equal at about 26 walkers, the arrays twice as dear at 48).
# Both give the same floats at any n (tests/test_large_crowd_paths.py).
LARGE = 28


def _give_way_arrays(
    xy: np.ndarray,
    vel: np.ndarray,
    pref: np.ndarray,
    heading: np.ndarray,
    excluded: np.ndarray,
    fov_half_angle: float,
    params: AnticipationParams,
) -> np.ndarray | None:
    """The uncapped corrections (n, 2) of `give_way` over all pairs at once, or None when no
    pair is in conflict."""
    n = len(xy)
    walking = _walking(vel, pref, params)
    r, tau = closest_approach(xy, pref, vel)
    mpd = np.linalg.norm(r, axis=2)
    dp = xy[None, :, :] - xy[:, None, :]
    dist = np.linalg.norm(dp, axis=2)
    cos_bearing = np.sum(dp * heading[:, None, :], axis=2) / np.maximum(dist, 1e-9)
    in_view = (dist <= params.range.value) & (cos_bearing >= np.cos(fov_half_angle))
    threshold = params.mpd_threshold.value
    conflict = (
        walking[:, None]
        & walking[None, :]
        & in_view
        & ~excluded
        & ~np.eye(n, dtype=bool)
        & (tau > 0.0)
        & (tau <= params.horizon.value)
        & (mpd < threshold)
    )
    if not conflict.any():
        return None
    roles = passing_roles(r, heading, params.role_margin.value)
    terms = _corrections(r, mpd, tau, roles, heading[:, None, :], params)
    return np.sum(np.where(conflict[:, :, None], terms, 0.0), axis=1)


def _walking(vel: np.ndarray, pref: np.ndarray, params: AnticipationParams) -> np.ndarray:
    """Mask (n,): who walks and means to, both faster than `min_speed` (only walkers
    anticipate, and only walkers are anticipated)."""
    speed = np.hypot(vel[:, 0], vel[:, 1])
    pref_speed = np.hypot(pref[:, 0], pref[:, 1])
    min_speed = params.min_speed.value
    return (pref_speed >= min_speed) & (speed >= min_speed)


def _corrections(
    r: np.ndarray,
    mpd: np.ndarray,
    tau: np.ndarray,
    roles: np.ndarray,
    own_heading: np.ndarray,
    params: AnticipationParams,
) -> np.ndarray:
    """The correction (..., 2) each walker makes for each pair in conflict, elementwise over
    the pairs' arrays (the (n, n) grid or a list of pairs): its share of the missing distance
    over the time left, away from the other's closest point `r`. `own_heading`: the walker's
    heading, broadcast against `r`."""
    second, threshold = params.share_second.value, params.mpd_threshold.value
    share = np.where(roles == SECOND, second, np.where(roles == FIRST, 1.0 - second, 0.5))
    # On an exact collision course (r = 0) the second slows and the first speeds up along its
    # heading.
    fallback = np.where((roles == FIRST)[..., None], 1.0, -1.0) * own_heading
    away = np.where((mpd > 1e-9)[..., None], -r / np.maximum(mpd, 1e-9)[..., None], fallback)
    gain = share * (threshold - mpd) / np.maximum(tau, params.min_time.value)
    return away * gain[..., None]


def _give_way_neighbours(
    xy: np.ndarray,
    vel: np.ndarray,
    pref: np.ndarray,
    heading: np.ndarray,
    excluded: np.ndarray,
    fov_half_angle: float,
    params: AnticipationParams,
) -> np.ndarray | None:
    """`_give_way_arrays` over the pairs of walkers within `range` of each other only (a pair
    farther apart is never in view, so never in conflict), in the same elementwise operations
    on each pair, each walker's corrections summed over the others in index order
    (`row_sums`), so the same floats. The 2-vectors are held as their x and y columns: a dot
    product or squared length is then x + y, what numpy's sum over an axis of two adds (but
    for the sign of a zero, as numpy starts from +0.0; here a zero dot product only meets a
    comparison, and a zero tau none, so no result can tell)."""
    n = len(xy)
    pairs = _candidate_pairs(xy, vel, pref, params)
    if pairs is None:
        return None
    i, j = pairs
    reach = params.range.value
    x, y = xy[:, 0], xy[:, 1]
    hx, hy = heading[:, 0], heading[:, 1]
    dpx, dpy = x[j] - x[i], y[j] - y[i]
    dist = np.sqrt(dpx * dpx + dpy * dpy)
    keep = (dist <= reach) & ~excluded[i, j]
    keep &= (dpx * hx[i] + dpy * hy[i]) / np.maximum(dist, 1e-9) >= np.cos(fov_half_angle)
    i, j, dpx, dpy = i[keep], j[keep], dpx[keep], dpy[keep]
    # closest_approach, pair by pair.
    dvx, dvy = vel[j, 0] - pref[i, 0], vel[j, 1] - pref[i, 1]
    vv = dvx * dvx + dvy * dvy
    moving = vv > 1e-12
    tau = np.where(moving, -(dpx * dvx + dpy * dvy) / np.where(moving, vv, 1.0), 0.0)
    tau = np.maximum(tau, 0.0)
    rx, ry = dpx + dvx * tau, dpy + dvy * tau
    mpd = np.sqrt(rx * rx + ry * ry)
    threshold = params.mpd_threshold.value
    conflict = (tau > 0.0) & (tau <= params.horizon.value) & (mpd < threshold)
    if not conflict.any():
        return None
    i, j, tau, mpd = i[conflict], j[conflict], tau[conflict], mpd[conflict]
    r = np.stack([rx[conflict], ry[conflict]], axis=1)
    roles = _roles(r, heading[i] + heading[j], params.role_margin.value)
    return row_sums(i, j, _corrections(r, mpd, tau, roles, heading[i], params), n)


def _walkers(vel: np.ndarray, pref: np.ndarray, params: AnticipationParams) -> np.ndarray | None:
    """The indices of the walkers (`_walking`), or None with fewer than two: nobody to pass."""
    walkers = np.flatnonzero(_walking(vel, pref, params))
    return walkers if len(walkers) >= 2 else None


def _candidate_pairs(
    xy: np.ndarray, vel: np.ndarray, pref: np.ndarray, params: AnticipationParams
) -> tuple[np.ndarray, np.ndarray] | None:
    """The ordered pairs (i, j) of walkers within about `range` of each other (a k-d tree's
    candidates: the caller tests the distance itself), or None with fewer than two walkers."""
    walkers = _walkers(vel, pref, params)
    if walkers is None:
        return None
    i, j = pairs_within(xy[walkers], params.range.value)
    return walkers[i], walkers[j]


def _give_way_compiled(
    xy: np.ndarray,
    vel: np.ndarray,
    pref: np.ndarray,
    heading: np.ndarray,
    excluded: np.ndarray,
    fov_half_angle: float,
    params: AnticipationParams,
) -> np.ndarray | None:
    """`_give_way_neighbours` with the search for the pairs within range and the pass over them
    in one compiled call (`anticipation_compiled.corrections`), so the same floats."""
    from handing_sim.pedestrians.anticipation_compiled import corrections

    walkers = _walkers(vel, pref, params)
    if walkers is None:
        return None
    any_conflict, delta = corrections(
        walkers.astype(np.int64),
        xy,
        vel,
        pref,
        heading,
        excluded,
        params.range.value,
        float(np.cos(fov_half_angle)),
        params.horizon.value,
        params.mpd_threshold.value,
        params.role_margin.value,
        params.share_second.value,
        params.min_time.value,
    )
    return delta if any_conflict else None


def _give_way_pairs(
    xy: np.ndarray,
    vel: np.ndarray,
    pref: np.ndarray,
    heading: np.ndarray,
    excluded: np.ndarray,
    fov_half_angle: float,
    params: AnticipationParams,
) -> np.ndarray | None:
    """`_give_way_arrays` pair by pair in plain floats, in the same operations and order (the
    speeds through one np.hypot call, the C library's; a 2-vector's dot and squared length as
    the left-to-right sum; each walker's corrections summed over the others in index order, as
    numpy reduces a short axis), so the same floats."""
    n = len(xy)
    lengths = np.hypot(*np.concatenate([vel, pref]).T).tolist()
    min_speed = params.min_speed.value
    walking = [lengths[k] >= min_speed and lengths[n + k] >= min_speed for k in range(n)]
    if sum(walking) < 2:
        return None
    pos, v, pv, head = xy.tolist(), vel.tolist(), pref.tolist(), heading.tolist()
    skip = excluded.tolist()
    reach, horizon = params.range.value, params.horizon.value
    threshold, min_time = params.mpd_threshold.value, params.min_time.value
    margin, second = params.role_margin.value, params.share_second.value
    cos_fov = math.cos(fov_half_angle)
    # Each walker's position, velocity and heading unpacked once, not once per pair.
    others = [(j, *pos[j], *v[j], *head[j]) for j in range(n) if walking[j]]
    delta: list[tuple[float, float]] | None = None
    for i in range(n):
        if not walking[i]:
            continue
        (xi, yi), (pxi, pyi), (hxi, hyi) = pos[i], pv[i], head[i]
        skip_i = skip[i]
        terms: list[tuple[int, float, float]] = []
        # max(a, b) as a conditional where it is a bound (the same float: max keeps a unless
        # b > a), as the builtin's call costs more than the arithmetic around it.
        for j, xj, yj, vxj, vyj, hxj, hyj in others:
            if j == i or skip_i[j]:
                continue
            dpx, dpy = xj - xi, yj - yi
            dist = math.sqrt(dpx * dpx + dpy * dpy)
            if dist > reach or (dpx * hxi + dpy * hyi) / (1e-9 if 1e-9 > dist else dist) < cos_fov:
                continue
            dvx, dvy = vxj - pxi, vyj - pyi
            vv = dvx * dvx + dvy * dvy
            tau = -(dpx * dvx + dpy * dvy) / vv if vv > 1e-12 else 0.0
            if 0.0 > tau:
                tau = 0.0
            if not 0.0 < tau <= horizon:
                continue
            rx, ry = dpx + dvx * tau, dpy + dvy * tau
            mpd = math.sqrt(rx * rx + ry * ry)
            if mpd >= threshold:
                continue
            # passing_roles: ahead of me along the pair's mean heading.
            mx, my = hxi + hxj, hyi + hyj
            scale = math.sqrt(mx * mx + my * my)
            ahead = (rx * mx + ry * my) / (1e-9 if 1e-9 > scale else scale)
            role = SECOND if ahead > margin else FIRST if ahead < -margin else NONE
            share = second if role == SECOND else 1.0 - second if role == FIRST else 0.5
            if mpd > 1e-9:
                ax, ay = -rx / mpd, -ry / mpd
            else:
                sign = 1.0 if role == FIRST else -1.0
                ax, ay = sign * hxi, sign * hyi
            gain = share * (threshold - mpd) / (min_time if min_time > tau else tau)
            terms.append((j, ax * gain, ay * gain))
        if not terms:
            continue
        if delta is None:
            delta = [(0.0, 0.0)] * n
        # numpy's sum over the others: starting from the first other's term (0.0 where
        # there is no conflict), in index order.
        column = {t[0]: (t[1], t[2]) for t in terms}
        sx, sy = column.get(0, (0.0, 0.0))
        for j in range(1, n):
            tx, ty = column.get(j, (0.0, 0.0))
            sx, sy = sx + tx, sy + ty
        delta[i] = (sx, sy)
    if delta is None:
        return None
    return np.array(delta)
