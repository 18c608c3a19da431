"""The world's and the actuators' accessors read at every control step give the same floats as
the general computations written beside them: the flyer site's forward distance against the
point in the robot's frame, the gaze column against the site's rotation matrix, the flyer's
centre and orientation against MuJoCo's quaternion calls, the arm's extension against its
projection computed afresh. Bit for bit, since a trial is reproducible to the last bit."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handing_sim.robot.actuators import Actuators
from handing_sim.robot.arm import ARM_JOINTS, DEFAULT_POSE
from handing_sim.robot.command import RobotCommand
from handing_sim.sim.world import FLYER_OFFSET, FLYER_QUAT, World


@pytest.fixture(scope="module")
def world() -> World:
    return World(n_pedestrians=3)


def _pose(world: World, x: float, y: float, yaw: float, tilt: float, arm: list[float]) -> None:
    """The robot at (x, y, yaw), tilted by `tilt` about its x axis, arm joints at `arm`."""
    world.reset((x, y, yaw))
    m, d = world.model, world.data
    a = int(m.joint("root").qposadr[0])
    q_tilt = np.array([math.cos(tilt / 2), math.sin(tilt / 2), 0.0, 0.0])
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, d.qpos[a + 3 : a + 7].copy(), q_tilt)
    d.qpos[a + 3 : a + 7] = quat
    for name, q in zip(ARM_JOINTS, arm, strict=True):
        d.qpos[m.joint(name).qposadr[0]] = q
    world.forward()


def _flyer_reference(world: World) -> tuple[np.ndarray, np.ndarray]:
    """The flyer's centre and orientation in its holder, from MuJoCo's quaternion calls."""
    d = world.data
    q_holder = np.zeros(4)
    if world.flyer_holder() is None:
        site = d.site("r_clip")
        pos = site.xpos.copy()
        mujoco.mju_mat2Quat(q_holder, site.xmat)
    else:
        mid = world.model.body(f"ped{world.flyer_holder()}_hand_body").mocapid[0]
        pos = d.mocap_pos[mid].copy()
        q_holder[:] = d.mocap_quat[mid]
    offset, q_flyer = np.zeros(3), np.zeros(4)
    mujoco.mju_rotVecQuat(offset, FLYER_OFFSET, q_holder)
    mujoco.mju_mulQuat(q_flyer, q_holder, FLYER_QUAT)
    return pos + offset, q_flyer


poses = {
    "x": st.floats(-5.0, 5.0),
    "y": st.floats(-5.0, 5.0),
    "yaw": st.floats(-4.0, 4.0),
    "tilt": st.floats(-0.2, 0.2),
    "arm": st.lists(st.floats(-1.5, 1.5), min_size=4, max_size=4),
}


@settings(max_examples=50, deadline=None)
@given(**poses)
def test_the_giver_accessors_are_the_general_computations(
    world: World, x: float, y: float, yaw: float, tilt: float, arm: list[float]
) -> None:
    _pose(world, x, y, yaw, tilt, arm)
    assert world.hand_forward() == float(world.to_robot_frame(world.hand_position())[0])
    gaze = world.data.site("gaze").xmat.reshape(3, 3)[:, 0]
    assert np.array_equal(world.gaze_direction(), gaze)
    assert world.robot_radius == float(world.model.geom("chassis").size[0])
    centre, quat = _flyer_reference(world)
    assert np.array_equal(world.flyer_position(), centre)
    world.place_flyer()
    mid = world.model.body("flyer").mocapid[0]
    assert np.array_equal(world.data.mocap_pos[mid], centre)
    assert np.array_equal(world.data.mocap_quat[mid], quat)


@settings(max_examples=30, deadline=None)
@given(**poses, hand=st.floats(0.0, 1.0))
def test_the_flyer_in_a_hand_is_the_general_computation(
    world: World, x: float, y: float, yaw: float, tilt: float, arm: list[float], hand: float
) -> None:
    _pose(world, x, y, yaw, tilt, arm)
    world.activate_pedestrian(1, 1.7)
    world.set_pedestrians(
        np.array([1]), np.array([[x + 1.0, y]]), np.array([yaw + hand]), np.array([[x, y, hand]])
    )
    world.give_flyer_to(1)
    centre, quat = _flyer_reference(world)
    assert np.array_equal(world.flyer_position(), centre)
    mid = world.model.body("flyer").mocapid[0]
    assert np.array_equal(world.data.mocap_quat[mid], quat)


@settings(max_examples=30, deadline=None)
@given(**poses, heights=st.lists(st.floats(0.6, 1.3), min_size=1, max_size=4))
def test_the_arm_extension_is_its_projection_afresh(
    world: World,
    x: float,
    y: float,
    yaw: float,
    tilt: float,
    arm: list[float],
    heights: list[float],
) -> None:
    """After commands for several hand heights (and a state restored), the extension is the
    projection on the current handing pose's span, computed anew."""
    act = Actuators(world)
    _pose(world, x, y, yaw, tilt, arm)
    saved = act.state()
    for h in heights:
        act.apply(RobotCommand(arm_extension=0.5, hand_height=h))
        span = act._handing - DEFAULT_POSE
        q = world.arm_joint_angles()
        expected = float(min(max((q - DEFAULT_POSE) @ span / float(span @ span), 0.0), 1.0))
        assert act.arm_extension() == expected
    act.set_state(saved)
    span = act._handing - DEFAULT_POSE
    q = world.arm_joint_angles()
    expected = float(min(max((q - DEFAULT_POSE) @ span / float(span @ span), 0.0), 1.0))
    assert act.arm_extension() == expected
