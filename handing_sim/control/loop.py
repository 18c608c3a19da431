"""The control loop shared by every controller: the `Controller` protocol the trial and the gym
env call, `ControlLoop` (10 Hz cadence and overhead), and `HandingController`, the engine every
built-in controller is a variant of (the per-trial `Timeline` is in `control.timeline`).

One `step()` per 100 ms: follow the target in the latest `TrackFrame` (`control.following`:
coasting it through short dropouts, re-identifying it under a new track id), re-run the target
decider every 500 ms until the arm starts (from then on the plan is committed), end the
interaction when the target has passed (delta >= 90 deg, paper IV-C), is lost, or never comes,
and otherwise let the variant drive the base and time the arm; the gesture controller adds
gaze, hand height and "Please", and the safety layer has the last word on the forward speed."""

from __future__ import annotations

import dataclasses
import math
import time
from typing import TYPE_CHECKING, NamedTuple, Protocol, runtime_checkable

import numpy as np

from handing_sim.control.following import TargetFollower
from handing_sim.control.formation import FormationController, Phase, go_to
from handing_sim.control.gesture import ArmTimeFn, ArmTimer, GestureController
from handing_sim.control.params import ControllerParams, DeciderParams, KinematicsParams
from handing_sim.control.safety import SafetyLayer
from handing_sim.control.target_decider import Plan, TargetDecider
from handing_sim.control.timeline import EndReason, Timeline
from handing_sim.core.geometry import Geometry
from handing_sim.core.tracks import Track, TrackFrame
from handing_sim.core.vecmath import norm
from handing_sim.robot.command import RobotCommand, RobotState

if TYPE_CHECKING:
    from handing_sim.robot.base import BaseLimits


__all__ = [
    "ControlLoop",
    "Controller",
    "EndReason",
    "HandingController",
    "ProposedController",
    "TargetView",
    "Timeline",
]


@runtime_checkable
class Controller(Protocol):
    """What a trial runs for the giver. `step` is called every 100 ms with t in `state.t`."""

    name: str
    giver_is_robot: bool  # embodiment fact for the pedestrians' perception

    @property
    def base_limits(self) -> BaseLimits: ...

    @property
    def arm_speed_scale(self) -> float: ...

    def reset(
        self, geometry: Geometry, home_pose: np.ndarray, rng: np.random.Generator
    ) -> None: ...

    def step(self, state: RobotState, frame: TrackFrame) -> RobotCommand: ...

    @property
    def target_track_id(self) -> int | None: ...

    @property
    def finished(self) -> bool: ...

    @property
    def timeline(self) -> Timeline: ...


class ControlLoop:
    """Calls a controller once per control period and measures its wall time.

    `due(t)` says whether a new decision is due at simulation time t; `step` makes it. A
    command's `say_please` is an event of that tick only."""

    def __init__(self, controller: Controller, period_s: float = 0.1) -> None:
        self.controller = controller
        self.period_s = period_s
        self._next = -math.inf
        self.overhead_s = 0.0
        self.steps = 0

    def reset(self, geometry: Geometry, home_pose: np.ndarray, rng: np.random.Generator) -> None:
        """Reset the controller and the cadence."""
        self.controller.reset(geometry, home_pose, rng)
        self._next = -math.inf
        self.overhead_s = 0.0
        self.steps = 0

    def due(self, t: float) -> bool:
        """Whether a control decision is due at `t`."""
        return t >= self._next - 1e-9

    def step(self, state: RobotState, frame: TrackFrame) -> RobotCommand:
        """One decision of the controller."""
        start = time.perf_counter()
        command = self.controller.step(state, frame)
        self.overhead_s += time.perf_counter() - start
        self.steps += 1
        self._next = state.t + self.period_s
        return command


class TargetView(NamedTuple):
    """What a variant's `_drive` and `_arm_due` are given of one tick with a target."""

    t: float  # s, now
    state: RobotState
    track: Track  # the target's track (its velocity the decider's filtered one)
    pos: np.ndarray  # (2,) the target's position extrapolated to now, m
    heading: np.ndarray | None  # its last known unit direction of motion (None: not yet)


def _base_limits(kin: KinematicsParams) -> BaseLimits:
    from handing_sim.robot.base import BaseLimits

    return BaseLimits(
        v_max=kin.v_max, omega_max=kin.omega_max, a_max=kin.a_max, alpha_max=kin.alpha_max
    )


class HandingController:
    """The proposed model (paper IV) and the engine its variants override.

    Variants override `_drive` (base command toward the target), `_arm_due` (when the arm
    starts), `_idle` (base command without a target), `_region` (where meetings may be) and the
    class attributes below. `arm_time_fn(hand_height, speed_scale)` defaults to
    `handing_sim.robot.arm.estimated_arm_time_for_height`."""

    name = "proposed"
    giver_is_robot = True
    approaches = True  # the base moves toward the target (t_approachstart is recorded)
    has_side = True  # the approach is to one side of the path (eq. 1)
    # The base drives the decider's plan, so the decider re-plans every round (eq. 5). A
    # variant that does not drive to G_ready keeps the person the decider chose until the
    # interaction ends: its plans would soon look infeasible only because it went elsewhere.
    follows_plan = True

    def __init__(
        self, params: ControllerParams | None = None, arm_time_fn: ArmTimeFn | None = None
    ) -> None:
        self.params = params if params is not None else ControllerParams()
        self._arm_fn = arm_time_fn
        self.kin = self._kinematics()
        self._timeline = Timeline()
        self._finished = False
        self.follower: TargetFollower | None = None  # made by reset
        self.plan: Plan | None = None

    # -- embodiment ---------------------------------------------------------------------
    def _kinematics(self) -> KinematicsParams:
        return self.params.robot

    @property
    def base_limits(self) -> BaseLimits:
        """The base's limits for this giver (handing_sim.robot.base.BaseLimits)."""
        return _base_limits(self.kin)

    @property
    def arm_speed_scale(self) -> float:
        """Multiplier on the arm's joint speed limits (1.0: the robot's own)."""
        return 1.0

    @property
    def pickup_duration_s(self) -> float:
        """Duration of the pre-trial gesture that puts a flyer in the hand, s."""
        return self.params.pickup_duration_s

    # -- Controller protocol ----------------------------------------------------------------
    @property
    def target_track_id(self) -> int | None:
        return None if self.follower is None else self.follower.track_id

    @property
    def finished(self) -> bool:
        return self._finished

    @property
    def timeline(self) -> Timeline:
        return self._timeline

    def reset(self, geometry: Geometry, home_pose: np.ndarray, rng: np.random.Generator) -> None:
        """Start a trial: the robot stands at `home_pose` (x, y, yaw) in `geometry`. The
        controllers are deterministic; `rng` is kept for variants that draw."""
        p = self.params
        self.geometry = geometry
        self.home = np.asarray(home_pose, dtype=float).copy()
        self.rng = rng
        self.arm_timer = ArmTimer(p.gesture.k, self.arm_speed_scale, self._arm_fn)
        # The decider's parameters, once per trial (a variant may build them).
        self._dp = dp = self._decider_params()
        self.decider = TargetDecider(dp, self.kin, self.arm_timer, geometry, self._region())
        self.formation = FormationController(p.formation, dp, self.kin)
        self.gesture = GestureController(p.gesture)
        self.safety = SafetyLayer(p.safety, geometry)
        self._timeline = Timeline()
        self._finished = False
        # The decider keeps the tracks' directions of motion; the follower reads them for the
        # pass test and carries a re-identified target's over to its new id.
        self.follower = TargetFollower(
            self._timeline, self.decider._headings, dp.lost_timeout_s, dp.reidentify_radius
        )
        self.plan = None
        self._t_decide = -math.inf

    def step(self, state: RobotState, frame: TrackFrame) -> RobotCommand:
        """One 10 Hz decision. A finished interaction stands still, whatever `state` and
        `frame` say (so the trial need not build them for it)."""
        t = state.t
        if self._finished:
            return RobotCommand()
        self.decider.observe(t, frame)
        follower = self.follower
        assert follower is not None, "reset() starts a trial"
        track = follower.follow(t, frame)
        if follower.lost:
            self._lose(t)
        elif self.plan is not None and self.plan.track_id != follower.track_id:
            # Re-identified under a new track id: the plan is for the same person.
            self.plan = dataclasses.replace(self.plan, track_id=follower.track_id)
        if self._finished:
            return RobotCommand()
        # Committed once the arm has started or the base has reached G_ready: re-planning then
        # could only pull the giver out of its handing position.
        # Deviation (documented in DeciderParams.commit_radius): within commit_radius of
        # G_ready the robot is committed to the plan, as when the arm has started or the base
        # has arrived; re-planning there only chases tracking noise in G_ready.
        near = (
            self.follows_plan
            and self.plan is not None
            and norm(state.pose[:2] - self.plan.g_ready) <= self._dp.commit_radius
        )
        committed = (
            self.gesture.t_armstart is not None
            or near
            or (self.follows_plan and self.formation.phase is Phase.ARRIVED)
        )
        period = self._dp.period_s
        coasting = track is not None and frame.by_id(track.track_id) is None
        replan = self.plan is None or self.follows_plan
        if replan and not committed and not coasting and t - self._t_decide >= period - 1e-9:
            self._t_decide = t
            previous = self.plan if track is not None else None
            self._adopt(t, self.decider.decide(t, state.pose, frame, previous))
            target = follower.track_id
            track = frame.by_id(target) if target is not None else None
            if track is not None:
                follower.last, follower.last_seen = track, t
        if self.plan is None or track is None:
            v, omega = self._idle(state)
            return RobotCommand(v=self._safe(v, state, frame, None), omega=omega)

        plan = self.plan
        smoothed = self.decider.velocity_of(track.track_id)
        if smoothed is not None:
            # The track with the filtered velocity (what dataclasses.replace makes, directly).
            tr = track
            track = Track(tr.track_id, tr.position, smoothed, tr.height, tr.t, tr.age)
        pos = track.position + track.velocity * (t - track.t)
        heading = self.decider.heading_of(track.track_id)
        if follower.passed(heading, state.pose[:2], pos):
            return self._finish(t, EndReason.PASSED)
        if t > plan.t_ready + self.params.gesture.hold_timeout_s:
            return self._finish(t, EndReason.TIMEOUT)

        view = TargetView(t, state, track, pos, heading)
        v, omega = self._drive(view)
        arm_due = self._arm_due(view)
        look = self._look_point(state, pos, track.velocity, omega)
        gaze, hand_h, extension, say = self.gesture.command(t, look, track.height, arm_due)
        tl = self._timeline
        if say:
            tl.t_armstart = t
            tl.armstart_target_id = track.track_id
        v = self._safe(v, state, frame, track)
        if self.approaches and tl.t_approachstart is None and (abs(v) > 1e-3 or abs(omega) > 1e-3):
            tl.t_approachstart = t
        self._record_points()
        return RobotCommand(
            v=float(v),
            omega=float(omega),
            arm_extension=extension,
            hand_height=hand_h,
            gaze_target=gaze,
            say_please=say,
        )

    # -- target bookkeeping -------------------------------------------------------------------
    def _lose(self, t: float) -> None:
        if self.gesture.t_armstart is not None:
            self._finish(t, EndReason.LOST)
        else:
            self._adopt(t, None)
        return None

    def _adopt(self, t: float, plan: Plan | None) -> None:
        """Take the decider's latest plan; a new target restarts the interaction's onsets."""
        old, tl = self.plan, self._timeline
        follower = self.follower
        assert follower is not None
        if plan is None:
            if old is not None:
                follower.switch(t, None)
                self._clear_target()
            return
        if old is None or plan.track_id != old.track_id:
            follower.switch(t, plan.track_id)
            self._clear_target()
        elif plan.side != old.side:
            self.formation.reset()
        else:
            self.formation.replan()
        changed = (
            old is None
            or plan.track_id != old.track_id
            or plan.side != old.side
            or abs(plan.t_ready - old.t_ready) > 1e-6
        )
        self.plan = plan
        if changed:
            tl.plans.append((t, plan.track_id, plan.t_ready, plan.side.value))
        tl.t_ready = plan.t_ready
        tl.side = plan.side.value if self.has_side else None
        self._record_points()

    def _clear_target(self) -> None:
        """Forget the plan and the gesture of a target that is no longer one (the follower
        has switched)."""
        self.plan = None
        self.formation.reset()
        self.gesture.reset()

    def _look_point(
        self, state: RobotState, pos: np.ndarray, velocity: np.ndarray, omega: float
    ) -> np.ndarray:
        """The point the head is sent to. The head's angles are set relative to the body once
        per period, so the command aims at mid-period: the target moved on by half a period,
        and rotated back about the robot by the half-period turn the body will make."""
        half = self.params.control_period_s / 2
        ahead = pos + velocity * half
        c, s = math.cos(-omega * half), math.sin(-omega * half)
        rel = ahead - state.pose[:2]
        return state.pose[:2] + np.array([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1]])

    def _finish(self, t: float, reason: EndReason) -> RobotCommand:
        self._finished = True
        self._timeline.end(t, reason)
        return RobotCommand()

    def _record_points(self) -> None:
        if not self.has_side or self.plan is None:
            return
        g = self.formation.g_ready if self.formation.g_ready is not None else self.plan.g_ready
        p = self.formation.p_ready if self.formation.p_ready is not None else self.plan.p_ready
        self._timeline.g_ready = (float(g[0]), float(g[1]))
        self._timeline.p_ready = (float(p[0]), float(p[1]))

    def _safe(self, v: float, state: RobotState, frame: TrackFrame, target: Track | None) -> float:
        if v <= 0.0:  # the safety layer lowers forward speeds only (SafetyLayer.filter)
            return v
        if not frame.tracks:
            return self.safety.filter(v, state.pose, np.zeros((0, 2)), np.zeros(0, bool))
        ids, pos, vel, _ = frame.arrays()
        ages = np.fromiter((state.t - tr.t for tr in frame.tracks), float, len(ids))
        pos = pos + vel * ages[:, None]
        is_target = ids == (target.track_id if target is not None else -1)
        if target is not None and not is_target.any():
            pos = np.vstack([pos, target.position])
            is_target = np.append(is_target, True)
        return self.safety.filter(v, state.pose, pos, is_target)

    # -- variant hooks ------------------------------------------------------------------------
    def _decider_params(self) -> DeciderParams:
        return self.params.decider

    def _region(self) -> tuple[np.ndarray, float] | None:
        return None

    def _idle(self, state: RobotState) -> tuple[float, float]:
        """Base command while no target is chosen: stand still."""
        return 0.0, 0.0

    def _return_to(self, state: RobotState, spot: np.ndarray) -> tuple[float, float]:
        """An `_idle` for variants that wait at a spot: walk to `spot` if elsewhere, then face
        home's heading."""
        return go_to(
            state.pose,
            spot,
            float(self.home[2]),
            self.kin,
            self.params.formation,
            self.params.station.return_radius,
        )

    def _drive(self, view: TargetView) -> tuple[float, float]:
        """Base command toward the target: the spatial formation controller (eq. 8)."""
        t, state, track, pos, heading = view
        self.formation.update(t, self.plan, pos, track.velocity, heading)
        return self.formation.command(t, state.pose, self.plan.t_ready, pos)

    def _arm_due(self, view: TargetView) -> bool:
        """Whether the arm starts this tick: at t_armstart = t_ready - EstimatedArmTime, for
        the target's mean measured height, rounded to the nearest tick."""
        height = self.gesture.height.value or view.track.height
        arm_time = self.arm_timer.for_height(height)
        t_arm = GestureController.arm_start_time(self.plan.t_ready, arm_time)
        return view.t >= t_arm - self.params.control_period_s / 2


class ProposedController(HandingController):
    """The distributional-handing model (paper IV)."""

    name = "proposed"
