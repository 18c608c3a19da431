"""What anyone in the hall could see or hear of the giver, read from the world's state: the
pedestrian model's only view of the robot (handing_sim.pedestrians.percept.GiverAppearance)."""

from __future__ import annotations

import numpy as np

from handing_sim.pedestrians.percept import GiverAppearance
from handing_sim.sim.world import World


def giver_appearance(
    world: World,
    t: float,
    please_times: tuple[float, ...],
    is_robot: bool,
    pose: np.ndarray | None = None,
    flyer: np.ndarray | None = None,
) -> GiverAppearance:
    """The giver's appearance at time `t` (poses, sites, who holds the flyer) with the
    utterances so far and the embodiment (a robot or a person: anyone sees which). `pose`
    and `flyer`: the robot's pose and the flyer's position (the appearance's own copy), if
    the caller has just read them from the world."""
    x, y, yaw = world.robot_pose() if pose is None else pose
    # The world's accessors hand out fresh copies: the appearance owns its arrays.
    return GiverAppearance(
        t=float(t),
        position=np.array([x, y], dtype=float),
        velocity=world.robot_velocity(),
        yaw=float(yaw),
        radius=float(world.robot_radius),
        head_position=world.head_position(),
        gaze_direction=world.gaze_direction(),
        hand_position=world.hand_position(),
        flyer_position=world.flyer_position() if flyer is None else flyer,
        flyer_in_hand=world.flyer_holder() is None,
        hand_forward_m=float(world.hand_forward()),
        please_times=tuple(float(p) for p in please_times),
        is_robot=bool(is_robot),
    )
