"""Reads of the world taken once per control step by a shorter route give the floats of the
general accessors, bit for bit: the robot's up axis height, and the giver's appearance built
from a pose and flyer position the caller has just read."""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from handing_sim.sim.appearance import giver_appearance
from handing_sim.sim.world import World

_WORLD = World(n_pedestrians=2)


@settings(max_examples=60, deadline=None)
@given(
    quat=st.tuples(*[st.floats(-1.0, 1.0)] * 4).filter(lambda q: sum(v * v for v in q) > 1e-6),
    identity=st.booleans(),
)
def test_robot_up_z_is_robot_up(quat: tuple[float, ...], identity: bool) -> None:
    world = _WORLD
    world.reset()
    a = int(world.model.joint("root").qposadr[0])
    q = np.array((1.0, 0.0, 0.0, 0.0) if identity else quat)
    world.data.qpos[a + 3 : a + 7] = q / np.linalg.norm(q)
    assert world.robot_up_z() == world.robot_up()[2]
    world.reset()


@settings(max_examples=20, deadline=None)
@given(x=st.floats(-3, 3), y=st.floats(-3, 3), yaw=st.floats(-3, 3), holder=st.booleans())
def test_the_appearance_from_read_pose_and_flyer_is_the_appearance(
    x: float, y: float, yaw: float, holder: bool
) -> None:
    world = _WORLD
    world.reset((x, y, yaw))
    world.activate_pedestrian(1, 1.7)
    world.set_pedestrians(np.array([1]), np.array([[x + 1, y]]), np.array([0.3]), np.ones((1, 3)))
    if holder:
        world.give_flyer_to(1)
    plain = giver_appearance(world, 2.0, (0.5,), True)
    read = giver_appearance(world, 2.0, (0.5,), True, world.robot_pose(), world.flyer_position())
    for field in dataclasses.fields(plain):
        a, b = getattr(plain, field.name), getattr(read, field.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b), field.name
        else:
            assert a == b, field.name
    world.reset()
