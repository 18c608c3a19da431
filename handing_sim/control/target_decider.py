"""Target decider (paper IV-B, eqs. 1, 3-7): which pedestrian to hand to, on which side, when.

For every tracked pedestrian i, candidate meeting time t in 0..40 s (1 s steps) and Side in
{left, right}, the pedestrian's predicted position P_ready = EP_i(t) (eq. 7) gives the robot's
handing position G_ready (eq. 1) and WayPoint; the candidate is feasible when the robot can get
there in time (CanArrive, eq. 3), the arm can be extended in time (CanArmReady, eq. 4), and
G_ready, WayPoint and P_ready lie on free floor. The target is the feasible candidate with the
smallest t (eqs. 5, 6), the previous round's target preferred while any of its candidates is
feasible. The whole grid is evaluated at once with numpy: no Python loop over candidates."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np

from handing_sim.control.params import DeciderParams, KinematicsParams
from handing_sim.core.geometry import Geometry
from handing_sim.core.tracks import TrackFrame
from handing_sim.core.vecmath import row_norms

_EPS = 1e-6


class Side(Enum):
    """Which side of the pedestrian's path the robot hands from (eq. 1's Side)."""

    LEFT = "left"
    RIGHT = "right"


SIDES: tuple[Side, Side] = (Side.LEFT, Side.RIGHT)
# +1 puts G_ready on the pedestrian's left (the left normal of the direction of motion).
SIDE_SIGN = np.array([1.0, -1.0])


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped into [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def _nan_array(shape: tuple[int, ...]) -> np.ndarray:
    """np.full(shape, np.nan) without np.full's Python-level wrapper (half its cost on the
    few-element arrays of a control step)."""
    out = np.empty(shape)
    out.fill(np.nan)
    return out


def g_ready(
    p_ready: np.ndarray,
    heading: np.ndarray,
    side_sign: np.ndarray | float,
    d_frontal: float,
    d_horizontal: float,
) -> np.ndarray:
    """eq. 1: G_ready = P_ready + D_frontal * u + Side * D_horizontal * n, with u the unit
    direction of motion and n its left normal; arrays broadcast over leading axes (..., 2)."""
    u = np.asarray(heading, dtype=float)
    normal = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    sign = np.asarray(side_sign, dtype=float)[..., None]
    return np.asarray(p_ready) + d_frontal * u + sign * d_horizontal * normal


def waypoint(g: np.ndarray, p_ready: np.ndarray, distance: float) -> np.ndarray:
    """WayPoint: `distance` m from G_ready on the line P_ready -> G_ready, beyond G_ready
    (the far side from the pedestrian; our reading of the paper's Fig. 9, docs/model.md 2)."""
    d = np.asarray(g) - np.asarray(p_ready)
    norm = row_norms(d, axis=-1, keepdims=True)
    unit = np.divide(d, norm, out=np.zeros_like(d), where=norm > _EPS)
    return np.asarray(g) + distance * unit


def estimated_time(
    pose: np.ndarray,
    wp: np.ndarray,
    g: np.ndarray,
    p_ready: np.ndarray,
    v_max: float,
    omega_max: float,
    reach_radius: float = 0.0,
    line_heading: np.ndarray | None = None,
) -> np.ndarray:
    """EstimatedTime(G_current -> WayPoint -> G_ready) of eq. 3 at maximum speeds, s.

    `line_heading` optionally gives the heading of WayPoint -> G_ready (broadcastable; on the
    decider's grid it depends on the pedestrian and side only, not on t).

    The path: turn in place toward WayPoint, drive to it, turn onto the line to G_ready, drive
    along it, turn to face P_ready. Within `reach_radius` of the segment WayPoint -> G_ready
    the WayPoint counts as reached (the formation controller joins the line there): the path
    is then the turn onto the line's heading and the remaining distance to G_ready. A leg
    shorter than 1 um has no heading and costs no turn. With a positive WayPoint distance
    the last turn is zero (the line already points at P_ready); with WayPoint distance
    0 it is the whole facing turn."""
    x0, y0, yaw0 = float(pose[0]), float(pose[1]), float(pose[2])
    wp, g, p_ready = np.asarray(wp, float), np.asarray(g, float), np.asarray(p_ready, float)
    fx, fy = p_ready[..., 0] - g[..., 0], p_ready[..., 1] - g[..., 1]
    sx, sy = g[..., 0] - wp[..., 0], g[..., 1] - wp[..., 1]
    if line_heading is None:
        line_heading = np.arctan2(sy, sx)
    # with a line the robot ends facing along it, which points at P_ready; without one (a
    # WayPoint distance of 0) it turns to face P_ready
    has_line = sx * sx + sy * sy > _EPS * _EPS
    face = np.where(has_line, line_heading, np.arctan2(fy, fx))
    face = np.where(fx * fx + fy * fy > _EPS * _EPS, face, np.nan)
    return _estimated_time_xy(
        x0,
        y0,
        yaw0,
        wp[..., 0],
        wp[..., 1],
        g[..., 0],
        g[..., 1],
        line_heading,
        face,
        v_max,
        omega_max,
        reach_radius,
    )


def _estimated_time_xy(
    x0: float,
    y0: float,
    yaw0: float,
    wx: np.ndarray,
    wy: np.ndarray,
    gx: np.ndarray,
    gy: np.ndarray,
    line_heading: np.ndarray,
    face_heading: np.ndarray,
    v_max: float,
    omega_max: float,
    reach_radius: float,
    a_max: float = math.inf,
    alpha_max: float = math.inf,
) -> np.ndarray:
    """`estimated_time` on contiguous coordinate arrays; `face_heading` NaN: no facing turn.
    With finite `a_max`/`alpha_max` each leg and each turn starts and ends at rest with a
    trapezoidal speed profile (the base stops to turn in place)."""
    sx, sy = gx - wx, gy - wy  # the line WayPoint -> G_ready
    seg_len2 = sx * sx + sy * sy
    rx, ry = x0 - wx, y0 - wy
    along = np.clip((rx * sx + ry * sy) / np.maximum(seg_len2, _EPS), 0.0, 1.0)
    dx, dy = rx - along * sx, ry - along * sy
    # sqrt(x*x + y*y): np.hypot is several times slower on these arrays
    skip = dx * dx + dy * dy <= reach_radius * reach_radius
    len1 = np.where(skip, 0.0, np.sqrt(rx * rx + ry * ry))
    ex, ey = gx - x0, gy - y0
    len2 = np.where(skip, np.sqrt(ex * ex + ey * ey), np.sqrt(seg_len2))
    h1 = np.where(len1 > _EPS, np.arctan2(-ry, -rx), yaw0)
    # along the line the robot holds the line's heading (a joined line is followed, not cut)
    h2 = np.where((seg_len2 > _EPS * _EPS) & (len2 > _EPS), line_heading, h1)
    h3 = np.where(np.isnan(face_heading), h2, face_heading)
    if math.isinf(a_max) and math.isinf(alpha_max):
        turns = _abs_turn(h1 - yaw0) + _abs_turn(h2 - h1) + _abs_turn(h3 - h2)
        return (len1 + len2) / v_max + turns / omega_max
    legs = _profile_time(len1, v_max, a_max) + _profile_time(len2, v_max, a_max)
    turns = (
        _profile_time(_abs_turn(h1 - yaw0), omega_max, alpha_max)
        + _profile_time(_abs_turn(h2 - h1), omega_max, alpha_max)
        + _profile_time(_abs_turn(h3 - h2), omega_max, alpha_max)
    )
    return legs + turns


def _profile_time(d: np.ndarray, v: float, a: float) -> np.ndarray:
    """Time to cover `d` from rest to rest at speed limit v and acceleration a: d/v + v/a on
    a trapezoid, 2 sqrt(d/a) on a triangle when the leg is too short to reach v."""
    if math.isinf(a):
        return d / v
    return np.where(d >= v * v / a, d / v + v / a, 2.0 * np.sqrt(np.maximum(d, 0.0) / a))


def _abs_turn(a: np.ndarray) -> np.ndarray:
    """|a| wrapped into [0, pi] (cheaper than wrap_angle for the grid)."""
    return np.abs(a - 2.0 * math.pi * np.rint(a / (2.0 * math.pi)))


def can_arrive(
    est: np.ndarray, t: np.ndarray, time_tolerance_factor: float | np.ndarray
) -> np.ndarray:
    """eq. 3: CanArrive = EstimatedTime * TimeToleranceFactor <= t."""
    return np.asarray(est) * time_tolerance_factor <= np.asarray(t)


def can_arm_ready(arm_time: np.ndarray, t: np.ndarray) -> np.ndarray:
    """eq. 4: CanArmReady = EstimatedArmTime <= t."""
    return np.asarray(arm_time) <= np.asarray(t)


@dataclass(frozen=True)
class CandidateGrid:
    """Every candidate (i, t, Side) of one decider round; axes (pedestrian, time, side)."""

    ids: np.ndarray  # (n,) track ids
    times: np.ndarray  # (n, m) candidate t relative to now, s (NaN: no such candidate)
    p_ready: np.ndarray  # (n, m, 2)
    g_ready: np.ndarray  # (n, m, 2, 2)
    waypoint: np.ndarray  # (n, m, 2, 2)
    estimated_time: np.ndarray  # (n, m, 2), s
    arm_time: np.ndarray  # (n,), s
    feasible: np.ndarray  # (n, m, 2) bool: CanArrive & CanArmReady & on free floor


def candidate_grid(
    pose: np.ndarray,
    ids: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    headings: np.ndarray,
    arm_time: np.ndarray,
    params: DeciderParams,
    kinematics: KinematicsParams,
    geometry: Geometry,
    extra_time: np.ndarray | None = None,
    region: tuple[np.ndarray, float] | None = None,
    previous_id: int | None = None,
    settled: np.ndarray | None = None,
) -> CandidateGrid:
    """Evaluate eqs. 1, 3, 4, 7 for all pedestrians x times x sides.

    `positions` are extrapolated to now; `headings` are unit directions of motion, NaN where a
    track has none (it is then infeasible). `extra_time` (n,) adds one candidate time per
    pedestrian (NaN: none), used for the previous plan's exact meeting time. `region`
    (centre, radius) keeps only G_ready within radius of centre (station keeping). The
    previous target's current plan (its `extra_time`) uses `keep_tolerance_factor` in eq. 3.
    `settled` (n,) bool: tracks whose velocity is not yet settled are infeasible."""
    n = len(ids)
    grid_t = np.arange(0.0, params.horizon_s + 1e-9, params.horizon_step_s)
    # P_ready must lie on the floor, so times after every pedestrian has left the floor's
    # rectangle are infeasible: drop them from the grid (exact; it only saves work).
    grid_t = grid_t[grid_t <= _last_time_on_floor(positions, velocities, geometry) + 1e-9]
    extra = _nan_array((n,)) if extra_time is None else np.asarray(extra_time, dtype=float)
    times = np.concatenate([np.broadcast_to(grid_t, (n, grid_t.size)), extra[:, None]], axis=1)
    # eq. 7: EP_i(t) = P_i + v_i t, as contiguous coordinate arrays (n, m)
    px = positions[:, 0, None] + velocities[:, 0, None] * times
    py = positions[:, 1, None] + velocities[:, 1, None] * times
    # eq. 1: G_ready - P_ready depends on (pedestrian, side) only, (n, 1, 2)
    offset = g_ready(
        np.zeros(2), headings[:, None, :], SIDE_SIGN, params.d_frontal, params.d_horizontal
    )[:, None]
    ox, oy = offset[..., 0], offset[..., 1]
    norm = np.sqrt(ox * ox + oy * oy)
    scale = np.divide(params.waypoint_distance, norm, out=np.zeros_like(norm), where=norm > _EPS)
    gx, gy = px[..., None] + ox, py[..., None] + oy
    wx, wy = gx + scale * ox, gy + scale * oy
    line_heading = np.arctan2(-oy, -ox)
    if params.waypoint_distance > 0.0:
        face = line_heading
    else:
        face = np.where(norm > _EPS, np.arctan2(-oy, -ox), np.nan)
    est = _estimated_time_xy(
        float(pose[0]),
        float(pose[1]),
        float(pose[2]),
        wx,
        wy,
        gx,
        gy,
        line_heading,
        face,
        kinematics.v_max,
        kinematics.omega_max,
        params.waypoint_reach,
        kinematics.a_max if params.account_acceleration else math.inf,
        kinematics.alpha_max if params.account_acceleration else math.inf,
    )
    # The plan being driven is re-tested as the paper does (speeds only): the base is already
    # under way on it, so rest-to-rest legs would overstate what is left. It may also finish
    # straight to G_ready and turn there (a robot already near G_ready need not go back out to
    # the WayPoint: without this, tracking noise that moves the WayPoint line by a few cm can
    # make the remaining estimate jump by the whole WayPoint detour and drop a good plan).
    pose_args = (float(pose[0]), float(pose[1]), float(pose[2]))
    speeds = (kinematics.v_max, kinematics.omega_max, params.waypoint_reach)
    g_last = (gx[:, -1:], gy[:, -1:])
    via = _estimated_time_xy(
        *pose_args, wx[:, -1:], wy[:, -1:], *g_last, line_heading, face, *speeds
    )
    direct = _estimated_time_xy(*pose_args, *g_last, *g_last, line_heading, face, *speeds)
    est[:, -1:] = np.minimum(via, direct)
    p_ready = np.stack([px, py], axis=-1)
    g = np.stack([gx, gy], axis=-1)
    wp = np.stack([wx, wy], axis=-1)
    t3 = times[:, :, None]
    # The plan being driven (the extra column) keeps `keep_tolerance_factor`; every new
    # candidate needs the full TimeToleranceFactor.
    factor = np.empty((*times.shape, 1))
    factor.fill(params.time_tolerance_factor)
    if previous_id is not None:
        factor[ids == previous_id, -1] = params.keep_tolerance_factor
    feasible = (
        can_arrive(est, t3, factor)  # eq. 3
        & can_arm_ready(arm_time[:, None, None], t3)  # eq. 4
        & np.isfinite(t3)
        & (t3 >= 0.0)
        & np.isfinite(headings[:, None, None, 0])
        & geometry.free(g, params.floor_margin)
        & geometry.free(wp, params.floor_margin)
        & geometry.free(p_ready, 0.0)[:, :, None]
    )
    if settled is not None:
        feasible &= np.asarray(settled, dtype=bool)[:, None, None]
    if region is not None:
        centre, radius = region
        feasible &= row_norms(g - np.asarray(centre), axis=-1) <= radius
    return CandidateGrid(ids, times, p_ready, g, wp, est, np.asarray(arm_time), feasible)


def _last_time_on_floor(positions: np.ndarray, velocities: np.ndarray, geometry: Geometry) -> float:
    """The latest time at which any pedestrian's EP_i(t) is still inside the floor rectangle."""
    if len(positions) == 0:
        return 0.0
    half = np.array([geometry.length / 2, geometry.width / 2])
    v = np.asarray(velocities, dtype=float)
    # A walker far off the floor and barely moving leaves it at an infinite time: inf is the
    # answer, not an error.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        bound = np.where(v >= 0.0, half, -half)
        t_axis = np.where(np.abs(v) > _EPS, (bound - positions) / v, np.inf)
    t_exit = np.maximum(t_axis.min(axis=1), 0.0)
    return float(t_exit.max())


def choose(
    grid: CandidateGrid, previous_id: int | None = None, previous_side: Side | None = None
) -> tuple[int, int, int] | None:
    """eqs. 5, 6: the feasible (i, t, Side) with the smallest arriveTime = t, as grid indices.

    Our reading of eq. 5 (docs/model.md 2): the previous target is kept while any of its candidates
    is feasible; among them its current plan (the grid's extra column, its exact t_ready) is
    kept while it holds, so that the meeting time does not jump to an earlier grid time the
    robot then has to turn for. Ties in t go to the larger margin (smaller EstimatedTime),
    then the previous side, then the lower track id, so that the choice is deterministic."""
    feasible = grid.feasible
    if previous_id is not None:
        row = np.flatnonzero(grid.ids == previous_id)
        if row.size and feasible[row[0]].any():
            keep = np.zeros_like(feasible)
            if feasible[row[0], -1].any():
                keep[row[0], -1] = feasible[row[0], -1]  # the current plan while it holds
            else:
                keep[row[0]] = feasible[row[0]]
            feasible = keep
    i, j, s = np.nonzero(feasible)
    if i.size == 0:
        return None
    t = grid.times[i, j]
    est = grid.estimated_time[i, j, s]
    prev_s = -1 if previous_side is None else SIDES.index(previous_side)
    side_rank = (s != prev_s).astype(int)
    order = np.lexsort((grid.ids[i], side_rank, est, t))
    k = order[0]
    return int(i[k]), int(j[k]), int(s[k])


@dataclass(frozen=True)
class Plan:
    """The latest decider output: hand to `track_id` at `t_ready` from `side`."""

    track_id: int
    t_decided: float  # s, simulation time of the decision
    t_ready: float  # s, absolute planned meeting time (t_approachready = t_armready)
    side: Side
    p_ready: np.ndarray  # (2,) predicted pedestrian position at t_ready
    g_ready: np.ndarray  # (2,) handing position
    waypoint: np.ndarray  # (2,)
    estimated_time: float  # s, EstimatedTime at the decision
    arm_time: float  # s, EstimatedArmTime for this target's hand height


class TargetDecider:
    """Stateful decider: keeps each track's last known direction of motion and the previous
    target, and re-chooses (i, t, Side) on every call from the latest tracks.

    `arm_time` maps measured heights (n,) to EstimatedArmTime (n,) for hand height k * H."""

    def __init__(
        self,
        params: DeciderParams,
        kinematics: KinematicsParams,
        arm_time: Callable[[np.ndarray], np.ndarray],
        geometry: Geometry,
        region: tuple[np.ndarray, float] | None = None,
    ) -> None:
        self.params = params
        self.kinematics = kinematics
        self.arm_time = arm_time
        self.geometry = geometry
        self.region = region
        self._headings: dict[int, np.ndarray] = {}
        self._velocity: dict[int, tuple[float, np.ndarray]] = {}

    def reset(self) -> None:
        """Forget the directions of motion and velocities seen so far."""
        self._headings.clear()
        self._velocity.clear()

    def smooth(
        self, now: float, ids: np.ndarray, velocities: np.ndarray, ages: np.ndarray
    ) -> np.ndarray:
        """Each track's velocity low-pass filtered (first order, `velocity_smoothing_s`). The
        filter passes the raw value through while a track is younger than
        `velocity_settle_s` (its first velocities come from a few samples) and restarts
        while its output is slower than `min_speed`."""
        # Plain floats, track by track: the same operations as on arrays of a few tracks (exp
        # is the C library's in both), without numpy's per-call overhead.
        tau = self.params.velocity_smoothing_s
        settle, min_speed = self.params.velocity_settle_s, self.params.min_speed
        raw = np.asarray(velocities, dtype=float)
        out = np.empty((len(ids), 2))
        rows = zip(ids.tolist(), raw.tolist(), np.asarray(ages).tolist(), strict=True)
        for k, (tid, (rx, ry), age) in enumerate(rows):
            entry = self._velocity.get(tid)
            if entry is not None and age >= settle:
                t0, (px, py) = entry[0], entry[1].tolist()
                if math.sqrt(px * px + py * py) >= min_speed:
                    dt = now - t0
                    if tau > 0.0:
                        alpha = 1.0 - math.exp(-max(dt, 0.0) / tau) if dt > 0.0 else 0.0
                    else:
                        alpha = 1.0
                    out[k] = (px + alpha * (rx - px), py + alpha * (ry - py))
                    self._velocity[tid] = (now, out[k])
                    continue
            out[k] = (rx, ry)
            self._velocity[tid] = (now, out[k])
        return out

    def observe(self, now: float, frame: TrackFrame) -> tuple[np.ndarray, np.ndarray]:
        """Update the velocity filters and directions of motion from `frame` (idempotent for
        the same `now`); returns (filtered velocities (n, 2), headings (n, 2))."""
        ids, _, vel, _ = frame.arrays()
        ages = np.fromiter((tr.age for tr in frame.tracks), dtype=float, count=len(ids))
        vel = self.smooth(now, ids, vel, ages)
        return vel, self.headings(ids, vel)

    def velocity_of(self, track_id: int) -> np.ndarray | None:
        """The latest filtered velocity of a track, or None."""
        entry = self._velocity.get(track_id)
        return None if entry is None else entry[1]

    def headings(self, ids: np.ndarray, velocities: np.ndarray) -> np.ndarray:
        """Unit directions of motion (n, 2): from the velocity when the track moves faster than
        `min_speed`, else the last direction seen for that track, else NaN."""
        # Plain floats, track by track (the same operations as row_norms and the division).
        out = _nan_array((len(ids), 2))
        least = max(self.params.min_speed, _EPS)
        for k, (tid, (vx, vy)) in enumerate(zip(ids.tolist(), velocities.tolist(), strict=True)):
            speed = math.sqrt(vx * vx + vy * vy)
            if speed >= least:
                out[k] = (vx / speed, vy / speed)
                self._headings[tid] = out[k]
            else:
                last = self._headings.get(tid)
                if last is not None:
                    out[k] = last
        return out

    def heading_of(self, track_id: int) -> np.ndarray | None:
        """The last known direction of motion of a track, or None."""
        return self._headings.get(track_id)

    def grid(
        self, now: float, pose: np.ndarray, frame: TrackFrame, previous: Plan | None = None
    ) -> CandidateGrid:
        """The candidate grid for the tracks in `frame`, extrapolated to `now`."""
        ids, pos, vel, heights = frame.arrays()
        ages = np.fromiter((now - tr.t for tr in frame.tracks), dtype=float, count=len(ids))
        pos = pos + vel * ages[:, None]
        vel, headings = self.observe(now, frame)
        extra = None
        if previous is not None:
            extra = np.where(ids == previous.track_id, previous.t_ready - now, np.nan)
        return candidate_grid(
            pose,
            ids,
            pos,
            vel,
            headings,
            self.arm_time(heights),
            self.params,
            self.kinematics,
            self.geometry,
            extra,
            self.region,
            None if previous is None else previous.track_id,
            self._settled(frame, previous),
        )

    def _settled(self, frame: TrackFrame, previous: Plan | None) -> np.ndarray:
        """Tracks old enough for their velocity to be trusted (the previous target always)."""
        keep = -1 if previous is None else previous.track_id
        return np.fromiter(
            (tr.age >= self.params.velocity_settle_s or tr.track_id == keep for tr in frame.tracks),
            dtype=bool,
            count=len(frame.tracks),
        )

    def decide(
        self, now: float, pose: np.ndarray, frame: TrackFrame, previous: Plan | None = None
    ) -> Plan | None:
        """The latest plan, or None when every candidate is infeasible (no target)."""
        if not frame.tracks:
            return None
        grid = self.grid(now, pose, frame, previous)
        pick = choose(
            grid,
            None if previous is None else previous.track_id,
            None if previous is None else previous.side,
        )
        if pick is None:
            return None
        i, j, s = pick
        return Plan(
            track_id=int(grid.ids[i]),
            t_decided=now,
            t_ready=now + float(grid.times[i, j]),
            side=SIDES[s],
            p_ready=grid.p_ready[i, j].copy(),
            g_ready=grid.g_ready[i, j, s].copy(),
            waypoint=grid.waypoint[i, j, s].copy(),
            estimated_time=float(grid.estimated_time[i, j, s]),
            arm_time=float(grid.arm_time[i]),
        )
