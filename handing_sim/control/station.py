"""Station keeping for a narrow passage (paper VI, `proposed_station`).

"The robot should stay at the same location and wait a flow of visitors ... compute Gready
position for such potential visitors in a flow, and locate the robot there. The timing
computation for timely extend its arm ... will be still useful." The robot waits at a fixed
spot beside the flow; the decider only accepts meetings whose G_ready lies within `radius` of
the spot (the earliest such person is the next arriving one); the robot shifts there with the
formation controller (a shorter WayPoint, which fits a narrow space) and starts the arm at
t_ready - EstimatedArmTime. Without a target it returns to the spot and its home heading."""

from __future__ import annotations

import dataclasses

import numpy as np

from handing_sim.control.loop import HandingController
from handing_sim.control.params import DeciderParams
from handing_sim.robot.command import RobotState


class StationController(HandingController):
    """The proposed model, held near a fixed spot beside the flow."""

    name = "proposed_station"

    @property
    def spot(self) -> np.ndarray:
        """The waiting spot (x, y): the scenario's, else the home position."""
        spot = self.params.station.spot
        return np.asarray(spot if spot is not None else self.home[:2], dtype=float)

    def _decider_params(self) -> DeciderParams:
        return dataclasses.replace(
            self.params.decider, waypoint_distance=self.params.station.waypoint_distance
        )

    def _region(self) -> tuple[np.ndarray, float]:
        return self.spot, self.params.station.radius

    def _idle(self, state: RobotState) -> tuple[float, float]:
        return self._return_to(state, self.spot)
