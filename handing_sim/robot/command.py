"""The interface between a controller and the robot's actuators.

A controller sees a `RobotState` (its own pose from localisation, as a localised robot would)
and a `TrackFrame` (other people), and returns a `RobotCommand`. The actuator layer
(`handing_sim.robot.actuators`) enforces the base's speed and acceleration limits and the arm's
joint speed limits, so a command is a request, not a guarantee."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handing_sim.core.frozen import quick_init


@quick_init
@dataclass(frozen=True)
class RobotState:
    """The robot's own state as its localisation and joint encoders report it."""

    t: float  # s, simulation time
    pose: np.ndarray  # (x, y, yaw): m, m, rad in the hall frame
    twist: np.ndarray  # (v, omega): forward speed m/s, yaw rate rad/s
    arm_extension: float  # 0 = default pose, 1 = handing pose reached (joint-space fraction)
    hand_height: float  # m above the floor, of the flyer site
    holding_flyer: bool


@quick_init
@dataclass(frozen=True)
class RobotCommand:
    """One 10 Hz control decision."""

    v: float = 0.0  # m/s forward; clipped by the base to [-0.7, 0.7] and 0.6 m/s^2
    omega: float = 0.0  # rad/s; clipped to 45 deg/s and 30 deg/s^2
    arm_extension: float = 0.0  # target in [0, 1] toward the handing pose
    hand_height: float = 0.9  # m, hand height of the handing pose (k * H for the target)
    gaze_target: np.ndarray | None = None  # (x, y, z) m the head should point at; None: ahead
    say_please: bool = False  # emit the "Please" utterance this step (an event others hear)
