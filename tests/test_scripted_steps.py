"""Physics steps run in one call into MuJoCo with every step's writes given beforehand
(`World.advance_scripted`, MuJoCo's rollout) are the steps run one at a time with the same
writes between them, bit for bit: the whole of mjData that the next steps and the readers use,
and the flyer site after each step. Returning to an `integration_state` and stepping on is
stepping on from there the first time. And a trial whose scripted control steps all fall back
to the per-step path (as when a hand comes near the flyer) is the trial with no shortcut."""

from __future__ import annotations

from unittest.mock import patch

import mujoco
import numpy as np
import pytest
from _mjdata import mjdata
from _spy import spied
from hypothesis import given, settings
from hypothesis import strategies as st

from handing_sim.robot.actuators import Actuators
from handing_sim.sim import scenario
from handing_sim.sim.stepper import Stepper
from handing_sim.sim.trial import run_trial
from handing_sim.sim.world import World

_WORLD = World(n_pedestrians=4)


def _setup(seed: int) -> tuple[World, Actuators, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The robot driving into people standing and walking around it: (world, actuators, a
    plan of 20 steps, mocap ids, their positions after each step but the last, their
    orientations)."""
    rng = np.random.default_rng(seed)
    world = _WORLD
    world.reset((0.0, 0.0, float(rng.uniform(-3, 3))))
    acts = Actuators(world)
    for k in range(4):
        world.activate_pedestrian(k, float(rng.uniform(1.55, 1.85)))
    slots = np.arange(4)
    xy = rng.uniform(-0.6, 0.6, size=(4, 2))
    vel = rng.uniform(-1.5, 1.5, size=(4, 2))
    yaw = rng.uniform(-3, 3, size=4)
    hands = np.column_stack([xy + 0.2, np.full(4, 0.8)])
    world.set_pedestrians(slots, xy, yaw, hands)
    world.forward()
    acts.base.command(float(rng.uniform(-0.7, 0.7)), float(rng.uniform(-0.8, 0.8)))
    acts.base._v = float(rng.uniform(-0.7, 0.7))
    acts.arm_target = acts.arm_target + rng.uniform(-0.5, 0.5, size=4)
    plan = acts.plan(20, world.dt)
    body, hand = world.pedestrian_mocap_ids(slots)
    ids = np.concatenate([body, hand])
    h = (np.arange(1, 20) * world.dt).reshape(-1, 1, 1)
    points = np.zeros((19, 8, 3))
    points[:, :4, :2] = xy + vel * h
    points[:, 4:, :2] = hands[:, :2] + vel * h
    points[:, 4:, 2] = 0.8
    quat = np.concatenate([world.yaw_quaternions(yaw)] * 2)
    return world, acts, plan, ids, points, quat


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_scripted_steps_equal_single_steps(seed: int) -> None:
    world, acts, plan, ids, points, quat = _setup(seed)
    start = world.integration_state()
    sites = []
    for k, row in enumerate(plan):
        world.write_ctrl(acts.plan_ids, row)
        world.advance(1)
        sites.append(world.hand_position())
        if k < len(plan) - 1:
            world.place_pedestrian_points(ids, points[k], quat)
    plain = mjdata(world)
    world.set_integration_state(start)
    scripted_sites = world.advance_scripted(
        acts.plan_ids, plan, ids, points, quat, flyer_sites=True
    )
    scripted = mjdata(world)
    for name, value in plain.items():
        np.testing.assert_array_equal(scripted[name], value, err_msg=name)
    np.testing.assert_array_equal(scripted_sites, np.array(sites))
    world.check_warnings()  # the warning counts are those accepted before the steps


def test_some_scripted_steps_touch_people() -> None:
    """The examples above are not trivial: in some, the robot touches people mid-steps."""
    touched = 0
    for seed in range(10):
        world, acts, plan, ids, points, quat = _setup(seed)
        world.advance_scripted(acts.plan_ids, plan, ids, points, quat)
        touched += bool(world.robot_pedestrian_contacts())
    assert touched >= 2


def test_returning_to_an_integration_state_steps_on_the_same() -> None:
    world, acts, plan, ids, points, quat = _setup(3)
    world.advance_scripted(acts.plan_ids, plan[:5], ids, points[:4], quat)
    saved = world.integration_state()
    world.advance_scripted(acts.plan_ids, plan[5:], ids, points[5:], quat)
    first = mjdata(world)
    world.set_integration_state(saved)
    mujoco.mj_forward(world.model, world.data)  # derived fields from elsewhere: overwritten
    world.advance_scripted(acts.plan_ids, plan[5:], ids, points[5:], quat)
    again = mjdata(world)
    for name, value in first.items():
        np.testing.assert_array_equal(again[name], value, err_msg=name)


@pytest.mark.parametrize("condition", ["proposed", "frontal"])
def test_a_trial_whose_scripted_steps_all_fall_back_is_the_plain_trial(
    monkeypatch: pytest.MonkeyPatch, condition: str
) -> None:
    """With a margin around the flyer site that every hand is inside, every control step that
    ran its physics in one call returns to its start and runs the per-step path: the trial is,
    bit for bit, the one with no shortcut at all."""
    loaded = scenario.load()
    fell_back = []
    restore = World.set_integration_state

    def counting(self: World, saved: tuple[np.ndarray, np.ndarray]) -> None:
        fell_back.append(1)
        restore(self, saved)

    monkeypatch.setattr(World, "set_integration_state", counting)
    monkeypatch.setattr(Stepper, "flyer_margin", 1e9)
    fast, fast_arrays = run_trial(loaded.scenario, condition, 0, 11)
    assert fell_back
    monkeypatch.setattr(Stepper, "shortcuts", False)
    slow, slow_arrays = run_trial(loaded.scenario, condition, 0, 11)
    fast.pop("timing")
    slow.pop("timing")
    assert fast == slow
    for name in fast_arrays:
        np.testing.assert_array_equal(fast_arrays[name], slow_arrays[name], err_msg=name)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), corner=st.booleans())
def test_scripted_steps_on_the_lean_scene_are_the_worlds(seed: int, corner: bool) -> None:
    # All but the last of the steps run on the lean scene (the pool, only the walls the robot
    # can reach, nothing that feeds nothing back), the last here: the same mjData and flyer
    # sites as the whole rollout on this world, people bumping into the robot, in the middle
    # of the hall or pressed into a corner (two walls within reach, touching its chassis).
    world, acts, plan, ids, points, quat = _setup(seed)
    if corner:
        offset = np.array([-5.72, -3.72]) - world.robot_pose()[:2]
        pose = world.robot_pose()
        world.reset((pose[0] + offset[0], pose[1] + offset[1], pose[2]))
        body_xy = points[:, :, :2] + offset
        points = np.concatenate([body_xy, points[:, :, 2:]], axis=2)
        slots = np.arange(4)
        first = points[0, :4, :2] - (points[1, :4, :2] - points[0, :4, :2])
        world.set_pedestrians(slots, first, np.zeros(4), np.c_[first, np.full(4, 0.8)])
        world.forward()
    start = world.integration_state()
    with spied(World, "_scripted_lean") as lean:
        lean_sites = world.advance_scripted(acts.plan_ids, plan, ids, points, quat, True)
    lean_data = mjdata(world)
    world.set_integration_state(start)
    with patch.object(World, "_scripted_lean", lambda self, *args: False):
        sites = world.advance_scripted(acts.plan_ids, plan, ids, points, quat, True)
    assert [out is not False for out in lean] == [True]
    for name, value in mjdata(world).items():
        np.testing.assert_array_equal(lean_data[name], value, err_msg=name)
    np.testing.assert_array_equal(lean_sites, sites)
