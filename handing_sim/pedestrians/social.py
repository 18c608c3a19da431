"""Stopping to look where others look: social influence (docs/model.md section 5).

A walker sees the people standing within range and inside its visual field, and where each of
them faces (a physical quantity: a body's and head's orientation). The point they look at is
the one their lines of sight come closest to (least squares over the lines); when those lines
are about parallel, the point lies far along their mean direction (Milgram, Bickman & Berkowitz
1969's crowd looked up at a building window). The walker counts the standing people who face
that point within the gaze tolerance, k, and stops to look there with hazard

    h(k) = rate_max k / (k + k_half),

rising with the size of the group (Milgram et al. 1969) and saturating (Gallup et al. 2012).
Those who stop look at the point, and so draw others in turn."""

from __future__ import annotations

import math

import numpy as np

from handing_sim.pedestrians.params import SocialParams

# Lines of sight whose least-squares normal matrix has an eigenvalue below this (per line) are
# treated as parallel: they meet beyond any point of the hall.
_PARALLEL = 0.03
FAR = 20.0  # m: where parallel lines of sight are taken to meet, along their mean direction
SINGLE = 3.0  # m: a lone looker's point, along its line of sight


def common_focus(
    points: np.ndarray, facing: np.ndarray, tolerance: float
) -> tuple[int, np.ndarray]:
    """(k, q): the point q the lines of sight (from `points` (m, 2) along the unit `facing`
    directions) come closest to, and how many of them face q within `tolerance` (rad)."""
    m = len(points)
    if m == 0:
        return 0, np.zeros(2)
    if m == 1:
        return 1, points[0] + facing[0] * SINGLE
    proj = np.eye(2)[None, :, :] - facing[:, :, None] * facing[:, None, :]
    a = proj.sum(axis=0)
    b = np.einsum("kij,kj->i", proj, points)
    if float(np.linalg.eigvalsh(a)[0]) < _PARALLEL * m:
        mean = facing.sum(axis=0)
        size = float(np.hypot(*mean))
        if size < 1e-9:  # facing every which way: they look at nothing in common
            return 0, points.mean(axis=0)
        q = points.mean(axis=0) + mean / size * FAR
    else:
        q = np.linalg.solve(a, b)
    to_q = q[None, :] - points
    dist = np.hypot(to_q[:, 0], to_q[:, 1])
    cos = np.sum(to_q * facing, axis=1) / np.maximum(dist, 1e-9)
    k = int(np.sum((dist > 1e-9) & (cos >= math.cos(tolerance))))
    return k, q


def look_hazard(k: int, params: SocialParams) -> float:
    """Hazard (1/s) of stopping to look where `k` standing people look."""
    if k <= 0:
        return 0.0
    return params.rate_max.value * k / (k + params.k_half.value)


def seen_standing(
    xy: np.ndarray,
    speed: np.ndarray,
    heading: np.ndarray,
    fov_half_angle: float,
    params: SocialParams,
    viewers: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(standing, seen): the indices of the people standing (`speed` below the standing speed),
    and (len(viewers), len(standing)) whether each of the `viewers` (indices; default everyone)
    sees each of them within range and its visual field (positions `xy`, speeds `speed`, unit
    walking directions `heading`, all (n, ...)). Only the standing people's columns are
    computed: they are the few that can be seen standing, and the rest of the n^2 pairs would
    cost a crowd quadratically for nothing."""
    standing = np.flatnonzero(speed < params.standing_speed.value)
    if viewers is None:
        viewers = np.arange(len(xy))
    d = xy[None, standing, :] - xy[viewers, None, :]
    dist = np.hypot(d[:, :, 0], d[:, :, 1])
    cos_b = np.sum(d * heading[viewers, None, :], axis=2) / np.maximum(dist, 1e-9)
    seen = (dist <= params.range.value) & (dist > 1e-9) & (cos_b >= math.cos(fov_half_angle))
    return standing, seen


def onlookers(
    i: int,
    xy: np.ndarray,
    speed: np.ndarray,
    facing: np.ndarray,
    heading: np.ndarray,
    fov_half_angle: float,
    params: SocialParams,
) -> tuple[int, np.ndarray]:
    """(k, q) as walker `i` sees it: the standing people within range and view of `i` (everyone
    else's position `xy`, `speed` and unit `facing`; `heading`: i's walking direction)."""
    headings = np.zeros_like(xy)
    headings[i] = heading
    standing, seen = seen_standing(xy, speed, headings, fov_half_angle, params, np.array([i]))
    them = standing[seen[0] & (standing != i)]
    if len(them) == 0:
        return 0, np.zeros(2)
    return common_focus(xy[them], facing[them], params.gaze_tolerance.value)
