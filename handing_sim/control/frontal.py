"""Frontal approach and handing nearby (paper V-B; our reading of the open details in
docs/model.md section 3).

The target is the decider's choice, with the same feasibility tests as the proposed model, so
both conditions approach the same kind of people. Two readings of "approaches the target person
from directly frontal" are implemented:

- `frontal` (docs/model.md 3): the robot meets the target head-on. Every 100 ms it heads for the
  earliest point of the target's predicted path (from the decider's filtered velocity) that it
  can reach, turned to face the target, before the target comes within the stop distance of
  it; once on the path it drives along it toward the target, facing it. When the target
  stands, walks away, or no point ahead can be reached in time, it heads straight at the
  target's latest tracked position.
- `frontal_pursuit` (the earlier reading, kept to measure how much the reading matters): straight
  at the target's latest tracked position throughout, re-aimed every 100 ms. Against a walking
  person this ends beside or behind them rather than in front.

Both drive at full speed and stop 1.2 m from the target's latest tracked position ("1.2 m" moves
with the target); the handing motion starts when the robot is 0.5 m from its stop position,
i.e. within 1.7 m of the target. Gaze, hand height k * H, "Please", speed limits and the end
test are shared with the proposed model."""

from __future__ import annotations

import math

import numpy as np

from handing_sim.control.formation import heading_rate
from handing_sim.control.loop import HandingController, TargetView
from handing_sim.control.target_decider import wrap_angle
from handing_sim.core.geometry import Geometry
from handing_sim.core.tracks import Track
from handing_sim.core.vecmath import norm
from handing_sim.robot.command import RobotState


class FrontalPursuitController(HandingController):
    """The frontal baseline read as pursuit: straight at the target's latest tracked position,
    braking so as to stand still 1.2 m from it."""

    name = "frontal_pursuit"
    has_side = False
    follows_plan = False

    def _clear_target(self) -> None:
        super()._clear_target()
        self._stopped = False

    def reset(self, geometry: Geometry, home_pose: np.ndarray, rng: np.random.Generator) -> None:
        super().reset(geometry, home_pose, rng)
        self._stopped = False

    def _aim(self, state: RobotState, track: Track, pos: np.ndarray) -> np.ndarray:
        """The point the base heads for this tick: the target's latest tracked position."""
        return pos

    def _drive(self, view: TargetView) -> tuple[float, float]:
        """Toward `_aim`'s point, braking so as to stand still 1.2 m from the target."""
        fp, kin = self.params.frontal, self.kin
        state, track, pos = view.state, view.track, view.pos
        rel = pos - state.pose[:2]
        dist = norm(rel)
        gap = dist - fp.stop_distance
        if gap <= 0.0:
            self._stopped = True
        elif self._stopped and gap > fp.restart_hysteresis:
            self._stopped = False
        aim = rel if self._stopped else self._aim(state, track, pos) - state.pose[:2]
        err = float(wrap_angle(math.atan2(aim[1], aim[0]) - state.pose[2]))
        omega = heading_rate(err, kin, self.params.formation.heading_gain)
        if self._stopped:  # standing, turned to face the target
            return 0.0, omega
        # The gap closes at the robot's speed plus the target's speed toward the robot u:
        # stopping from v at deceleration a takes v / a, so v <= -u + sqrt(u^2 + 2 a gap)
        # stops within it. The gap is first reduced by what closes during one control period
        # (the command holds that long), and a is the share of a_max kept for stopping.
        u = max(0.0, -float(track.velocity @ rel) / max(dist, 1e-9))
        a = self.params.formation.brake_fraction * kin.a_max
        gap -= (u + max(float(state.twist[0]), 0.0)) * self.params.control_period_s
        v = min(kin.v_max, -u + math.sqrt(u * u + 2.0 * a * max(gap, 0.0)))
        v = min(v, self._speed_cap(state, a))
        if abs(err) > math.radians(self.params.formation.turn_in_place_deg):
            return 0.0, omega
        return v * math.cos(err), omega

    def _speed_cap(self, state: RobotState, decel: float) -> float:
        """A further limit on the forward speed this tick (none for pursuit)."""
        return math.inf

    def _arm_due(self, view: TargetView) -> bool:
        """Within stop_distance + arm_lead (1.7 m) of the target's latest position."""
        fp = self.params.frontal
        return norm(view.pos - view.state.pose[:2]) <= fp.stop_distance + fp.arm_lead


class FrontalController(FrontalPursuitController):
    """The frontal baseline (docs/model.md 3): onto the target's predicted path ahead of it,
    then along the path toward the target, facing it."""

    name = "frontal"

    def reset(self, geometry: Geometry, home_pose: np.ndarray, rng: np.random.Generator) -> None:
        super().reset(geometry, home_pose, rng)
        self._on_path = False
        self.meeting: np.ndarray | None = None  # the path point headed for (None: pursuit)
        # The meeting point's candidate times, one per control period up to the horizon.
        step = self.params.control_period_s
        self._path_times = np.arange(1, round(self.params.decider.horizon_s / step) + 1) * step

    def _clear_target(self) -> None:
        super()._clear_target()
        self._on_path = False
        self.meeting = None

    def _aim(self, state: RobotState, track: Track, pos: np.ndarray) -> np.ndarray:
        """The point the base heads for: a carrot along the path toward the target once on it,
        else the earliest reachable point of the path ahead, else the target itself."""
        fp = self.params.frontal
        speed = norm(track.velocity)
        robot = state.pose[:2]
        if speed < self.params.decider.min_speed:  # standing: no path to meet it on
            self._on_path, self.meeting = False, None
            return pos
        u = track.velocity / speed
        normal = np.array([-u[1], u[0]])
        along = float((robot - pos) @ u)  # how far ahead of the target the robot is
        lateral = float((robot - pos) @ normal)
        if along <= 0.0:  # the target walks away from the robot: pursue
            self._on_path, self.meeting = False, None
            return pos
        # On the path: drive along it toward the target (a carrot on the line between the
        # robot and the target), which faces the robot at the target. Hysteresis so that
        # tracking noise on the path's direction does not toggle the mode.
        limit = fp.leave_path_radius if self._on_path else fp.on_path_radius
        if abs(lateral) <= limit:
            self._on_path = True
            self.meeting = pos + along * u
            carrot = along - fp.lookahead
            # Once the carrot would lie within the arm's start distance of the target, head
            # at the target itself: the line is drawn again every tick through the tracked
            # position along the tracked velocity, so a degree of error in that direction
            # moves it centimetres beside a robot standing on the path, and the short carrot
            # turns that into a turn of several times the error (docs/testing.md), which the
            # base cannot stop at its angular limit when the line swings back.
            if carrot <= fp.stop_distance + fp.arm_lead:
                return pos
            return pos + carrot * u
        self._on_path = False
        self.meeting = self._meeting_point(state, pos, u, speed)
        return pos if self.meeting is None else self.meeting

    def _speed_cap(self, state: RobotState, decel: float) -> float:
        """On the way to the meeting point: brake so as to stand on it (it is where the robot
        turns to face the target), whatever the distance to the target."""
        if self._on_path or self.meeting is None:
            return math.inf
        left = norm(self.meeting - state.pose[:2])
        left -= max(float(state.twist[0]), 0.0) * self.params.control_period_s
        return math.sqrt(2.0 * decel * max(left, 0.0))

    def _meeting_point(
        self, state: RobotState, pos: np.ndarray, u: np.ndarray, speed: float
    ) -> np.ndarray | None:
        """The earliest point of the target's predicted path P(t) = pos + speed * u * t that
        the robot reaches, turned to face the target, before the target is within the stop
        distance of it; on the floor. None when there is none.

        The robot's time is the paper's EstimatedTime at maximum speeds (turn toward the point,
        drive there, turn to face the target) times TimeToleranceFactor, as in eq. 3."""
        fp, dp, kin = self.params.frontal, self.params.decider, self.kin
        times = self._path_times
        points = pos + path_offsets(times, speed, u)
        rel = points - state.pose[:2]
        dist = np.hypot(rel[:, 0], rel[:, 1])
        toward = np.arctan2(rel[:, 1], rel[:, 0])
        face = math.atan2(-u[1], -u[0])
        turns = np.abs(wrap_angle(toward - state.pose[2])) + np.abs(wrap_angle(face - toward))
        est = dist / kin.v_max + turns / kin.omega_max
        due = times - fp.stop_distance / speed
        ok = (est * dp.time_tolerance_factor <= due) & self.geometry.walkable(
            points, dp.floor_margin
        )
        hits = np.flatnonzero(ok)
        return points[hits[0]] if hits.size else None


def path_offsets(times: np.ndarray, speed: float, u: np.ndarray) -> np.ndarray:
    """np.outer(times * speed, u), the path's offsets (m, 2) at `times`, as the one multiply
    np.outer makes, without its Python-level wrapper."""
    return (times * speed)[:, None] * u[None, :]
