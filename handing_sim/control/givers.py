"""The four human-giver strategies (paper III-B, Fig. 3, Table 1; docs/model.md 4), for calibration.

All four run on the robot's own base and arm controllers with human kinematics (walking
1.2 m/s, turning 120 deg/s, an arm extension of about 0.65 s: `GiverParams`), so one
embodiment serves every strategy; the pedestrians perceive the giver as a person. All use the
decider's choice of person and the hand height k * H. Standing givers wait at a fixed spot
beside the main walking line and take the people whose meeting point falls near it:
1. extend arm first and wait: stands; the arm goes out as soon as the target is chosen;
2. wait and extend arm nearby: stands with the flyer at the waist; the arm goes out so as to
   complete when the target is at the handing distance (1.5 m) or closest;
3. extend arm first and approach: the arm goes out at once, then the giver walks to G_ready;
4. approach and extend arm nearby: the proposed model with human kinematics."""

from __future__ import annotations

import numpy as np

from handing_sim.control.formation import heading_rate
from handing_sim.control.gesture import default_arm_time_fn
from handing_sim.control.loop import HandingController, TargetView
from handing_sim.control.params import KinematicsParams
from handing_sim.control.target_decider import wrap_angle
from handing_sim.robot.command import RobotState


class HumanGiver(HandingController):
    """A person handing out flyers: human kinematics, perceived as a person."""

    giver_is_robot = False

    def _kinematics(self) -> KinematicsParams:
        return self.params.giver.kinematics

    @property
    def arm_speed_scale(self) -> float:
        """Joint-speed multiplier that makes the arm model's extension for the reference
        height take the human arm time (0.65 s): the model's times scale as 1 / speed_scale."""
        g = self.params.giver
        fn = self._arm_fn if self._arm_fn is not None else default_arm_time_fn()
        robot_time = fn(self.params.gesture.k * g.arm_time_reference_height, 1.0)
        return float(robot_time) / g.arm_time_s

    @property
    def pickup_duration_s(self) -> float:
        return self.params.giver.pickup_duration_s


class StandingGiver(HumanGiver):
    """Waits at `GiverParams.spot`; turns to face the target but never walks to it."""

    approaches = False
    has_side = False
    follows_plan = False

    @property
    def spot(self) -> np.ndarray:
        """The standing spot (x, y) beside the main walking line."""
        spot = self.params.giver.spot
        return np.asarray(spot if spot is not None else self.home[:2], dtype=float)

    def _region(self) -> tuple[np.ndarray, float]:
        return self.spot, self.params.giver.stand_radius

    def _idle(self, state: RobotState) -> tuple[float, float]:
        """Walk to the spot if elsewhere (before the first target), then face home's heading."""
        return self._return_to(state, self.spot)

    def _drive(self, view: TargetView) -> tuple[float, float]:
        state = view.state
        rel = view.pos - state.pose[:2]
        err = float(wrap_angle(np.arctan2(rel[1], rel[0]) - state.pose[2]))
        return 0.0, heading_rate(err, self.kin, self.params.formation.heading_gain)


class ExtendArmFirstAndWait(StandingGiver):
    """Strategy 1: the arm is fully out while the pedestrian is still far."""

    name = "extend_arm_first_and_wait"

    def _arm_due(self, view: TargetView) -> bool:
        return True


class WaitAndExtendArmNearby(StandingGiver):
    """Strategy 2: extends only when the pedestrian is very close."""

    name = "wait_and_extend_arm_nearby"

    def _arm_due(self, view: TargetView) -> bool:
        """True when, an arm time from now, the target (eq. 7) will be within the handing
        distance, or its closest approach comes within the arm time."""
        arm_time = self.arm_timer.for_height(self.gesture.height.value or view.track.height)
        rel = view.pos - view.state.pose[:2]
        vel = view.track.velocity
        ahead = rel + vel * arm_time
        if float(np.linalg.norm(ahead)) <= self.params.giver.handover_distance:
            return True
        speed2 = float(vel @ vel)
        t_closest = -float(rel @ vel) / speed2 if speed2 > 1e-9 else np.inf
        return t_closest <= arm_time


class ExtendArmFirstAndApproach(HumanGiver):
    """Strategy 3: arm out at the target's choice, then walks to the handing position."""

    name = "extend_arm_first_and_approach"

    def _arm_due(self, view: TargetView) -> bool:
        return True


class ApproachAndExtendArmNearby(HumanGiver):
    """Strategy 4: the proposed model (approach, arm timed to complete on arrival)."""

    name = "approach_and_extend_arm_nearby"
