"""The actuator layer between a `RobotCommand` and MuJoCo's ctrl: the base's speed and
acceleration limits, and the arm's and head's joint speed limits.

`apply` (10 Hz) stores a request; `plan(n, dt)` gives the setpoints of the next n physics steps
(the stepper, handing_sim.sim.stepper, writes them into MuJoCo, one row per step): the base
ramps and each position servo's setpoint moves toward its target by at most
qdot_max * speed_scale * dt per step, so the servos follow joint trajectories no faster than
the joints' speed limits allow and EstimatedArmTime (paper eq. 4) is what the arm really
takes."""

from __future__ import annotations

import copy
import math
from typing import Protocol

import numpy as np

from handing_sim.robot.arm import ARM_JOINTS, ARM_SPEC, DEFAULT_POSE, handing_pose
from handing_sim.robot.base import BaseController, BaseLimits
from handing_sim.robot.command import RobotCommand
from handing_sim.robot.head import HEAD_JOINTS, HEAD_SPEC, STRAIGHT_AHEAD, gaze_angles


class RobotBody(Protocol):
    """What the actuators read of the simulated robot (the MuJoCo world implements it): its
    actuators' indices and its measured pose and joints. They never write to it."""

    def actuator_ids(self, names: tuple[str, ...]) -> np.ndarray: ...

    def to_robot_frame(self, point: np.ndarray) -> np.ndarray: ...

    def arm_joint_angles(self) -> np.ndarray: ...


WHEEL_ACTUATORS: tuple[str, str] = ("wheel_left", "wheel_right")
DEFAULT_HAND_HEIGHT = 0.9  # m, RobotCommand's default; sets the handing pose before any command


class Actuators:
    """Base, arm and head actuation of one robot: its setpoints, kept here (the stepper writes
    `plan`'s rows into the simulation; `setpoints` are those of the last row).

    `arm_speed_scale` (> 0) multiplies every arm and head joint speed limit (human givers move
    faster than the robot: docs/model.md section 4)."""

    def __init__(
        self,
        body: RobotBody,
        base_limits: BaseLimits = BaseLimits(),  # noqa: B008 (frozen)
        arm_speed_scale: float = 1.0,
    ) -> None:
        if not (math.isfinite(arm_speed_scale) and arm_speed_scale > 0.0):
            raise ValueError(f"arm_speed_scale must be > 0, got {arm_speed_scale!r}")
        self._body = body
        self.base = BaseController(base_limits)
        self.arm_speed_scale = arm_speed_scale
        self._wheel_ids = body.actuator_ids(WHEEL_ACTUATORS)
        self._arm_ids = body.actuator_ids(ARM_JOINTS)
        self._head_ids = body.actuator_ids(HEAD_JOINTS)
        self._arm_step = np.asarray(ARM_SPEC.qdot_max) * arm_speed_scale
        self._head_step = np.asarray(HEAD_SPEC.qdot_max) * arm_speed_scale
        servo_ids = np.concatenate([self._head_ids, self._arm_ids])
        self._servo_speed = np.concatenate([self._head_step, self._arm_step])
        self._limits: dict[float, list[float]] = {}  # by dt: the servos' most per step (`plan`)
        # The ctrl columns `plan` fills: the two wheels, then the head and arm servos.
        self.plan_ids = np.concatenate([self._wheel_ids, servo_ids])
        self._servo_setpoints: list[float] = []  # head then arm, as in plan's rows; see reset
        self._wheel_setpoints: list[float] = [0.0, 0.0]
        self.reset()

    @property
    def base_limits(self) -> BaseLimits:
        return self.base.limits

    def reset(self) -> None:
        """Stop the base; arm at DEFAULT_POSE and head straight, targets and setpoints alike."""
        self.base.reset()
        self._hand_height = DEFAULT_HAND_HEIGHT
        self._set_handing(handing_pose(self._hand_height))
        self.arm_target = DEFAULT_POSE.copy()
        self.head_target = STRAIGHT_AHEAD.copy()
        self._wheel_setpoints = [0.0, 0.0]
        self._servo_setpoints = [*self.head_target.tolist(), *self.arm_target.tolist()]

    def setpoints(self) -> np.ndarray:
        """The setpoints now, in `plan_ids` order (after `reset`: at rest; after `plan`: its
        last row)."""
        return np.array([*self._wheel_setpoints, *self._servo_setpoints])

    def state(self) -> dict[str, object]:
        """What `apply` and `plan` have changed since `reset` (for `World.snapshot`)."""
        return {
            "base": copy.copy(self.base),
            "arm_speed_scale": self.arm_speed_scale,
            "hand_height": self._hand_height,
            "handing": self._handing.copy(),
            "arm_target": self.arm_target.copy(),
            "head_target": self.head_target.copy(),
            "setpoints": (tuple(self._wheel_setpoints), tuple(self._servo_setpoints)),
        }

    def set_state(self, state: dict[str, object]) -> None:
        """Return to a `state()` of actuators with the same limits."""
        base = state["base"]
        if not isinstance(base, BaseController) or base.limits != self.base.limits:
            raise ValueError("actuator state taken with other base limits")
        if state["arm_speed_scale"] != self.arm_speed_scale:
            raise ValueError("actuator state taken with another arm speed scale")
        self.base = copy.copy(base)
        self._hand_height = float(state["hand_height"])  # type: ignore[arg-type]
        self._set_handing(np.array(state["handing"]))
        self.arm_target = np.array(state["arm_target"])
        self.head_target = np.array(state["head_target"])
        wheels, servos = state["setpoints"]  # type: ignore[misc]
        self._wheel_setpoints, self._servo_setpoints = list(wheels), list(servos)

    def apply(self, cmd: RobotCommand, arm: bool = True) -> None:
        """Store a 10 Hz command: base request, arm target on the way to the handing pose for
        cmd.hand_height, and the head pointing at cmd.gaze_target (None: straight ahead).
        With `arm=False` the arm keeps the target `set_arm_target` gave it (a scripted gesture
        such as the printer pick-up)."""
        self.base.command(cmd.v, cmd.omega)
        if arm:
            if cmd.hand_height != self._hand_height:
                self._hand_height = float(cmd.hand_height)
                self._set_handing(handing_pose(self._hand_height))
            # arm_pose(cmd.arm_extension, hand height) with the handing pose kept for the
            # height (its span): the same floats without solving the pose at every step.
            e = min(max(float(cmd.arm_extension), 0.0), 1.0)
            self.arm_target = DEFAULT_POSE + e * self._span
        if cmd.gaze_target is None:
            self.head_target = STRAIGHT_AHEAD.copy()
        else:
            self.head_target = gaze_angles(self._body.to_robot_frame(cmd.gaze_target))

    def set_arm_target(self, q: np.ndarray) -> None:
        """Send the arm toward joint angles `q` (4,), e.g. PRINTER_POSE for the pick-up."""
        self.arm_target = ARM_SPEC.clip(np.asarray(q, dtype=float).reshape(4))

    def plan(self, n: int, dt: float) -> np.ndarray:
        """The ctrl setpoints (n, len(plan_ids)) of the next `n` physics steps of `dt` s, one
        row per step, in `plan_ids` order (wheels, head, arm). Advances the base ramp and the
        setpoints by n steps: the caller runs the n steps with these rows. Each servo setpoint
        moves from its current value toward its target by at most
        qdot_max * speed_scale * dt per step; the base's (v, omega) by at most a_max * dt and
        alpha_max * dt, then through the drive's inverse kinematics. Plain floats, one channel
        at a time, in the same operations as a step-by-step update, so stepping with the rows
        is the same bit for bit; rows stop changing once every channel is at its target, which
        lets the stepper hand runs of equal rows to mj_step in one call."""
        return self.plan_runs(n, dt)[0]

    def plan_runs(self, n: int, dt: float) -> tuple[np.ndarray, list[int]]:
        """`plan(n, dt)` and the rows at which its runs of equal rows start (0 first, if n > 0):
        those where a row differs from the one before in some column."""
        if n <= 0:
            return np.empty((0, len(self.plan_ids))), []
        wheels = self.base.advance(n, dt)
        target = [*self.head_target.tolist(), *self.arm_target.tolist()]
        current = list(self._servo_setpoints)
        limit = self._limits.get(dt)
        if limit is None:
            limit = self._limits[dt] = (self._servo_speed * dt).tolist()
        moving = [i for i, (c, g) in enumerate(zip(current, target, strict=True)) if c != g]
        rows: list[list[float]] = []
        for k, (left, right) in enumerate(wheels):
            if moving:
                still = []
                for i in moving:
                    step = min(max(target[i] - current[i], -limit[i]), limit[i])
                    current[i] = current[i] + step
                    if current[i] != target[i]:
                        still.append(i)
                moving = still
            elif k and wheels[k] is wheels[k - 1]:
                break  # the base ramp repeats its last speeds (advance) and no servo moves
            rows.append([left, right, *current])
        plan = np.empty((n, len(self.plan_ids)))
        plan[: len(rows)] = rows
        plan[len(rows) :] = rows[-1]
        self._wheel_setpoints = list(rows[-1][:2])
        self._servo_setpoints = current
        # Float lists compare element by element with the floats' ==, as numpy's != does.
        starts = [0, *(k for k in range(1, len(rows)) if rows[k] != rows[k - 1])]
        return plan, starts

    def _set_handing(self, q: np.ndarray) -> None:
        """The handing pose the arm heads for, and the span `arm_extension` projects on (read
        twice per control step, changed only with the hand height)."""
        self._handing = q
        self._span = q - DEFAULT_POSE
        self._span2 = float(self._span @ self._span)

    def arm_extension(self) -> float:
        """How far the measured arm joints are from DEFAULT_POSE toward the current handing pose:
        the joint-space projection, in [0, 1]."""
        span, norm2 = self._span, self._span2
        if norm2 < 1e-12:
            return 1.0
        q = self._body.arm_joint_angles()
        return float(min(max((q - DEFAULT_POSE) @ span / norm2, 0.0), 1.0))

    @property
    def hand_height_target(self) -> float:
        """The hand height (m) of the handing pose the arm is heading for."""
        return self._hand_height
