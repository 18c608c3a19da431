"""What a trial needs from a pedestrian model, and the state a model hands the simulation.

A pedestrian model is stepped at the 10 Hz control rate. At each step it receives what anyone in
the hall could perceive of the giver (`GiverAppearance`, or None during the warm-up when nobody
gives anything) and the robot's planar position and velocity (an obstacle to walk around), and
returns a frozen `CrowdState`: who is in the hall, where, how fast, facing where, how tall, with
which arm geometry, and who reaches for the flyer. The simulation (handing_sim.sim.stepper)
writes that state into MuJoCo at every physics step: bodies move along their velocities until the
next state, the hands of those who reach go for the flyer. When a hand takes the flyer, the
simulation tells the model (`on_handover`). The model never sees MuJoCo, the condition, the
controller or the tracker. See docs/pedestrian_models.md for a worked example."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from handing_sim.core.frozen import quick_init
from handing_sim.core.geometry import Geometry
from handing_sim.pedestrians.flows import FlowConfig
from handing_sim.pedestrians.log import PersonRecord
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.pedestrians.percept import GiverAppearance


@quick_init
@dataclass(frozen=True, eq=False)
class CrowdState:
    """Everyone in the hall after one 10 Hz step at time `t` (hall frame, m, m/s, rad), one row
    per person in the same order in every array. Arrays are read-only.

    Between `t` and `t + horizon` a body is at `xy + vel * (s - t)`; past the horizon it waits
    at `xy + vel * horizon` for the next state. A hand hangs `shoulder_half` to the left of the
    body's centre line at `wrist_height`; a person with `reaching` set reaches for the flyer
    while it is in the giver's clip (the simulation's hand model: arm of `arm_length` from a
    shoulder at `shoulder_height`, at most `hand_speed` m/s, setting off `reach_onset_s` of
    walking before the flyer is within arm's length)."""

    t: float  # s
    horizon: float  # s, how long the velocities hold (the model's step)
    ids: np.ndarray  # (n,) int64 person ids, unique while in the hall
    xy: np.ndarray  # (n, 2)
    vel: np.ndarray  # (n, 2)
    yaw: np.ndarray  # (n,) facing direction
    heights: np.ndarray  # (n,) body height (stature)
    shoulder_half: np.ndarray  # (n,) lateral offset of a shoulder from the body axis
    shoulder_height: np.ndarray  # (n,)
    arm_length: np.ndarray  # (n,) shoulder to the middle of the hand
    wrist_height: np.ndarray  # (n,) the hand hanging at rest
    reaching: np.ndarray  # (n,) bool: goes for the flyer (and holds none yet)
    hand_speed: float  # m/s
    reach_onset_s: float  # s

    def __post_init__(self) -> None:
        # The arrays themselves rather than their names: built at every 10 Hz step. setflags
        # rather than `flags.writeable = False`, which builds a flags object per array (a
        # microsecond each, two thirds of the state's cost with a few people).
        for array in (
            self.ids,
            self.xy,
            self.vel,
            self.yaw,
            self.heights,
            self.shoulder_half,
            self.shoulder_height,
            self.arm_length,
            self.wrist_height,
            self.reaching,
        ):
            array.setflags(write=False)

    def __len__(self) -> int:
        return len(self.ids)

    def since(self, t: float) -> float:
        """How far (s) into this state `t` is, within [0, horizon]."""
        return min(max(t - self.t, 0.0), self.horizon)

    def positions(self, t: float) -> np.ndarray:
        """Everyone's floor position (n, 2) at time `t`."""
        return self.xy + self.vel * self.since(t)

    @classmethod
    def empty(cls, t: float, horizon: float) -> CrowdState:
        """Nobody in the hall (nobody's hand moves: the hand parameters are 0)."""
        none = np.zeros(0)
        return cls(
            float(t),
            float(horizon),
            np.zeros(0, dtype=np.int64),
            np.zeros((0, 2)),
            np.zeros((0, 2)),
            none,
            none.copy(),
            none.copy(),
            none.copy(),
            none.copy(),
            none.copy(),
            np.zeros(0, dtype=bool),
            0.0,
            0.0,
        )


@runtime_checkable
class PedestrianModel(Protocol):
    """What a trial needs from a crowd (the ORCA-based `Crowd` is the default implementation,
    `ConstantVelocityCrowd` a null model that ignores the giver).

    `log` holds one `PersonRecord` per person who entered (ground truth for the analysis, never
    read by the controllers); a model fills in what it models of each record (a model that
    never decides anything leaves the decision fields empty)."""

    log: Mapping[int, PersonRecord]

    def step(
        self, t: float, giver: GiverAppearance | None, robot_xy: np.ndarray, robot_vel: np.ndarray
    ) -> CrowdState:
        """Advance to time `t` (s) and choose everyone's motion until the next step."""
        ...

    def on_handover(self, person_id: int, t: float) -> None:
        """The flyer reached person `person_id`'s hand at time `t`."""
        ...

    def height_of(self, person_id: int) -> float:
        """A person's stature (m)."""
        ...


class PedestrianModelFactory(Protocol):
    """Builds one trial's pedestrian model. `capacity`: the most people the hall's body pool
    holds at once (arrivals wait at the door beyond it); `rng`: the trial's flow stream, the
    only source of randomness; `time_slot`: the time of day the flow's rate is read for."""

    def __call__(
        self,
        geometry: Geometry,
        flow: FlowConfig,
        params: PedestrianParams,
        rng: np.random.Generator,
        capacity: int,
        time_slot: str,
    ) -> PedestrianModel: ...
