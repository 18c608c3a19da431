"""What anyone in the hall could see or hear of the giver, read from the world's state: the
pedestrian model's only view of the robot (handing_sim.pedestrians.percept.GiverAppearance)."""

from __future__ import annotations

import numpy as np

from handing_sim.pedestrians.percept import GiverAppearance
from handing_sim.sim.world import World


def giver_appearance(
    world: World, t: float, please_times: tuple[float, ...], is_robot: bool
) -> GiverAppearance:
    """The giver's appearance at time `t` (poses, sites, who holds the flyer) with the
    utterances so far and the embodiment (a robot or a person: anyone sees which)."""
    x, y, yaw = world.robot_pose()
    # np.array copies: the appearance owns its arrays whatever the world hands out.
    return GiverAppearance(
        t=float(t),
        position=np.array([x, y], dtype=float),
        velocity=np.array(world.robot_velocity(), dtype=float),
        yaw=float(yaw),
        radius=float(world.robot_radius),
        head_position=np.array(world.head_position(), dtype=float),
        gaze_direction=np.array(world.gaze_direction(), dtype=float),
        hand_position=np.array(world.hand_position(), dtype=float),
        flyer_position=np.array(world.flyer_position(), dtype=float),
        flyer_in_hand=world.flyer_holder() is None,
        hand_forward_m=float(world.hand_forward()),
        please_times=tuple(float(p) for p in please_times),
        is_robot=bool(is_robot),
    )
