"""The stepper's shortcuts change no physics. Each is checked against the plain computation
written beside it in handing_sim/sim/stepper.py, bit for bit: runs of equal setpoints in one
mj_step call against one call per step, the actuators' planned setpoints against step-by-step
updates, the handover rule over a few hands against the rule over every hand, and a whole trial
with every shortcut (MuJoCo alone while nobody is near, only the people near moved at every
step) against the same trial with none (`Stepper.shortcuts = False`); and the bound the
shortcuts rest on (the robot's reach) against sampled poses."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from _spy import spied
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from handing_sim.core.geometry import Geometry
from handing_sim.pedestrians.crowd import Crowd
from handing_sim.pedestrians.flows import FlowConfig
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.robot.arm import ARM_SPEC
from handing_sim.robot.base import BaseController
from handing_sim.robot.command import RobotCommand
from handing_sim.robot.head import HEAD_SPEC
from handing_sim.sim import scenario
from handing_sim.sim.handover import HandoverMonitor
from handing_sim.sim.stepper import (
    ROBOT_TILT_BOUND,
    Stepper,
    robot_reach_bound,
    robot_within_tilt_bound,
)
from handing_sim.sim.trial import run_trial
from handing_sim.sim.world import World


@pytest.fixture(scope="module")
def world() -> World:
    return World()


@settings(max_examples=25, deadline=None)
@given(
    v=st.floats(-0.7, 0.7),
    omega=st.floats(-0.8, 0.8),
    extension=st.floats(0.0, 1.0),
    height=st.floats(0.6, 1.3),
    gaze=st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(0.5, 2.0)),
    n=st.integers(1, 40),
)
def test_planned_setpoints_equal_stepwise_updates(
    world: World, v: float, omega: float, extension: float, height: float, gaze, n: int
) -> None:
    """plan(n) gives, row by row and bit for bit, the ctrl of n step-by-step updates: the base
    ramp stepped by BaseController.update, the servos by numpy's clip of the remaining way."""
    stepper = Stepper(world)
    stepper.reset()
    cmd = RobotCommand(
        v=v, omega=omega, arm_extension=extension, hand_height=height, gaze_target=gaze
    )
    act = stepper.actuators
    act.apply(cmd)
    current = act.setpoints()[2:]
    assert np.array_equal(current, world.ctrl(act.plan_ids[2:]))
    target = np.concatenate([act.head_target, act.arm_target])
    limit = np.concatenate([HEAD_SPEC.qdot_max, ARM_SPEC.qdot_max]) * world.dt
    reference = BaseController(act.base_limits)
    reference.command(cmd.v, cmd.omega)
    rows = act.plan(n, world.dt)
    for k in range(n):
        left, right = reference.update(world.dt)
        current = current + np.minimum(np.maximum(target - current, -limit), limit)
        assert rows[k, 0] == left and rows[k, 1] == right, f"wheels differ at step {k}"
        assert (rows[k, 2:] == current).all(), f"servos differ at step {k}"
    assert act.base.realised == reference.realised
    assert np.array_equal(act.setpoints(), rows[-1])


def test_runs_of_equal_setpoints_equal_single_steps(
    world: World, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Stepper.run_plan (runs of equal setpoints in one mj_step call) ends in the same state as
    one call per row."""
    cmd = RobotCommand(v=0.5, omega=0.3, arm_extension=1.0, gaze_target=(2.0, 1.0, 1.5))
    states = []
    for shortcuts in (True, False):
        monkeypatch.setattr(Stepper, "shortcuts", shortcuts)
        stepper = Stepper(world)
        stepper.reset()
        for _ in range(15):
            stepper.actuators.apply(cmd)
            stepper.drive(20)
        states.append(np.concatenate([world.data.qpos, world.data.qvel, world.data.ctrl]))
    np.testing.assert_array_equal(states[0], states[1])


def _colliding_robot_geoms(world: World) -> np.ndarray:
    m = world.model
    robot = m.body_rootid[m.geom_bodyid] == m.body("robovie").id
    return np.flatnonzero(robot & ((m.geom_contype != 0) | (m.geom_conaffinity != 0)))


def test_robot_reach_bounds_every_pose_and_is_not_loose(world: World) -> None:
    """No colliding robot geom (nor the clip's flyer site, where the handover rule measures)
    reaches farther from the root axis than `robot_reach_bound`, over random joint angles
    within their ranges, random headings and tilts within the bound; and the farthest sampled
    pose comes within 25% of it."""
    m = world.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    geoms = _colliding_robot_geoms(world)
    reach = robot_reach_bound(world)
    hinges = [
        j
        for j in range(m.njnt)
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        and m.body_rootid[m.jnt_bodyid[j]] == m.body("robovie").id
    ]
    root = m.joint("root")
    a = int(root.qposadr[0])
    farthest = 0.0
    for _ in range(400):
        for j in hinges:
            lo, hi = m.jnt_range[j] if m.jnt_limited[j] else (-math.pi, math.pi)
            d.qpos[m.jnt_qposadr[j]] = rng.uniform(lo, hi)
        tilt, axis = rng.uniform(0, ROBOT_TILT_BOUND), rng.uniform(0, 2 * np.pi)
        yaw = rng.uniform(-np.pi, np.pi)
        s = math.sin(tilt / 2)
        q_tilt = np.array([math.cos(tilt / 2), s * math.cos(axis), s * math.sin(axis), 0.0])
        q_yaw = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, q_tilt, q_yaw)
        d.qpos[a : a + 3] = (1.0, -2.0, 0.3)
        d.qpos[a + 3 : a + 7] = quat
        mujoco.mj_kinematics(m, d)
        horizontal = np.hypot(d.geom_xpos[geoms, 0] - 1.0, d.geom_xpos[geoms, 1] + 2.0)
        extent = horizontal + m.geom_rbound[geoms]
        farthest = max(farthest, float(extent.max()))
        assert extent.max() <= reach + 1e-9
        clip = d.site_xpos[m.site("r_clip").id]
        assert math.hypot(clip[0] - 1.0, clip[1] + 2.0) <= reach
    assert farthest >= 0.75 * reach


@settings(max_examples=60, deadline=None)
@given(
    offsets=arrays(np.float64, (4, 3), elements=st.floats(-0.06, 0.06)),
    steps=st.integers(1, 30),
)
def test_the_handover_rule_over_a_few_hands_equals_the_rule_over_all(
    offsets: np.ndarray, steps: int
) -> None:
    """Hands scattered around the flyer site, some within 3 cm: measuring just the slots whose
    hands are near (as the stepper does for the people it watches) picks the same slot at the
    same step as the monitor measuring every hand; the far hands stay far."""
    world = _HANDS_WORLD
    world.reset()
    for k in range(4):
        world.activate_pedestrian(k, 1.7)
    near = [k for k in range(4) if np.abs(offsets[k]).max() <= 0.05]
    far = np.array([[3.0 + k, 3.0, 0.9] for k in range(4)])
    plain, stepper = HandoverMonitor(), Stepper(world, monitor=HandoverMonitor())
    for step in range(steps):
        hands = far.copy()
        wobble = offsets * (1.0 - 0.1 * (step % 3))
        hands[near] = world.hand_position() + wobble[near]
        world.set_pedestrians(np.arange(4), hands[:, :2] + 0.3, np.zeros(4), hands)
        t = step * world.dt
        got_all = plain.update(world, t)
        if got_all is not None:
            world.attach_flyer_to_clip()  # undo the release to ask the other monitor
        got_some = stepper._handover_near(t, near)
        assert got_all == got_some
        if got_all is not None:
            assert world.flyer_holder() == got_all
            break


_HANDS_WORLD = World(n_pedestrians=4)


@pytest.mark.parametrize(("condition", "trial"), [("proposed", 0), ("frontal", 0)])
def test_a_trial_with_every_shortcut_is_the_trial_with_none(
    monkeypatch: pytest.MonkeyPatch, condition: str, trial: int
) -> None:
    """A trial with the stepper's shortcuts equals, bit for bit, the same trial with everyone
    moved and watched at every physics step, one mj_step call per step and the handover rule
    over every hand. Trial 0 of the proposed condition (master seed 11) has robot contacts,
    trial 0 of the frontal one a handover (measured with the drawn warm-up): both happen during
    the steps that the shortcuts run person by person, the handover in a control step whose
    physics ran in one call while the hands followed the flyer site step by step."""
    loaded = scenario.load()
    with spied(Stepper, "_run_reaching") as reaching:
        fast, fast_arrays = run_trial(loaded.scenario, condition, trial, 11)
    monkeypatch.setattr(Stepper, "shortcuts", False)
    slow, slow_arrays = run_trial(loaded.scenario, condition, trial, 11)
    fast.pop("timing")
    slow.pop("timing")
    assert fast == slow
    assert sorted(fast_arrays) == sorted(slow_arrays)
    for name in fast_arrays:
        np.testing.assert_array_equal(fast_arrays[name], slow_arrays[name], err_msg=name)
    # Hands reached for the flyer in control steps whose physics ran in one call
    # (Stepper._run_reaching); in the frontal trial the flyer changed hands in one of them.
    assert any(ran for ran, _ in reaching)
    if condition == "proposed":
        assert fast["robot_contacts"] >= 1
    else:
        assert fast["received"]
        assert any(ran and handover is not None for ran, handover in reaching)


def test_a_giver_trial_with_far_hands_run_alone_is_the_trial_with_no_shortcut(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """After a handover the taker walks on, its hand on the way back to rest: control steps
    in which only such hands are watched, too far to reach anything the robot can, run MuJoCo
    alone while the hands move on step by step (Stepper._hands_far). The human giver's trial
    is, bit for bit, the one with everyone moved and watched at every physics step."""
    loaded = scenario.load("giver_study")
    with spied(Stepper, "_hands_far") as far:
        fast, fast_arrays = run_trial(loaded.scenario, "extend_arm_first_and_wait", 0, 3)
    assert fast["received"] and sum(far) > 0
    monkeypatch.setattr(Stepper, "shortcuts", False)
    slow, slow_arrays = run_trial(loaded.scenario, "extend_arm_first_and_wait", 0, 3)
    fast.pop("timing")
    slow.pop("timing")
    assert fast == slow
    for name in fast_arrays:
        np.testing.assert_array_equal(fast_arrays[name], slow_arrays[name], err_msg=name)


def test_most_control_steps_of_a_trial_run_physics_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    """The shortcut is taken: in a field-experiment trial, most control steps have nobody who
    could touch the robot or reach the flyer (the people near it are the exception)."""
    counts = []
    rows_of = Stepper.watched_rows

    def counting(self: Stepper) -> np.ndarray | None:
        rows = rows_of(self)
        counts.append(-1 if rows is None else len(rows))
        return rows

    monkeypatch.setattr(Stepper, "watched_rows", counting)
    record, _ = run_trial(scenario.load().scenario, "proposed", 0, 11)
    alone = np.mean(np.asarray(counts) == 0)
    assert len(counts) == round(record["robot_time_s"] / 0.1)
    assert 0.5 <= alone < 1.0, f"{alone:.0%} of control steps ran physics alone"


def test_the_slots_of_the_watched_rows_are_those_of_their_people() -> None:
    """The slots the stepper hands the handover rule for some rows of the crowd's state are the
    slots those rows' people occupy, before any physics step of the control step."""
    world = World(n_pedestrians=4)
    stepper = Stepper(world)
    stepper.reset()
    crowd = Crowd(
        Geometry(), FlowConfig(), PedestrianParams(), np.random.default_rng(2), 4, "midday"
    )
    assert crowd.populate(0.0, 3) == 3
    state = crowd.step(0.0, None, np.zeros(2), np.zeros(2))
    stepper.bodies.begin(state, 0.0)
    slots = [stepper.bodies.slot_of(int(pid)) for pid in state.ids]
    assert stepper.bodies.slots_of(np.arange(len(state))) == slots
    assert stepper.bodies.slots_of(np.array([2, 0])) == [slots[2], slots[0]]
    assert sorted(slots) == [0, 1, 2]


def test_a_tilted_robot_is_watched_at_every_step(world: World) -> None:
    """Beyond the tilt the reach bound assumes, the stepper falls back to stepping everyone."""
    stepper = Stepper(world)
    stepper.reset()
    assert robot_within_tilt_bound(world)
    a = int(world.model.joint("root").qposadr[0])
    tilt = ROBOT_TILT_BOUND  # about the x axis, twice the margin the check keeps
    world.data.qpos[a + 3 : a + 7] = (math.cos(tilt / 2), math.sin(tilt / 2), 0.0, 0.0)
    assert not robot_within_tilt_bound(world)
    assert stepper.watched_rows() is None
    world.reset()
