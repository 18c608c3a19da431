"""The actuators' per-step shortcuts against the plain computations, bit for bit: the arm
target from the handing pose kept for the hand height against `arm_pose`, and the runs of
equal rows `plan_runs` reports against the rows' own comparison."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from handing_sim.robot.actuators import Actuators
from handing_sim.robot.arm import arm_pose
from handing_sim.robot.command import RobotCommand
from handing_sim.sim.world import World

_WORLD = World(n_pedestrians=0)


@settings(max_examples=40, deadline=None)
@given(
    commands=st.lists(st.tuples(st.floats(-0.5, 1.5), st.floats(0.6, 1.3)), min_size=1, max_size=6)
)
def test_the_arm_target_is_arm_pose(commands: list[tuple[float, float]]) -> None:
    acts = Actuators(_WORLD)
    for extension, height in commands:
        acts.apply(RobotCommand(arm_extension=extension, hand_height=height))
        assert np.array_equal(acts.arm_target, arm_pose(extension, height))
        # After a round trip through the actuators' state too.
        other = Actuators(_WORLD)
        other.set_state(acts.state())
        other.apply(RobotCommand(arm_extension=extension, hand_height=height))
        assert np.array_equal(other.arm_target, arm_pose(extension, height))


@settings(max_examples=40, deadline=None)
@given(
    v=st.floats(-0.7, 0.7),
    omega=st.floats(-0.8, 0.8),
    extension=st.sampled_from([0.0, 0.0, 0.3, 1.0]),
    n=st.integers(1, 40),
    repeats=st.integers(1, 3),
)
def test_plan_runs_start_where_rows_change(
    v: float, omega: float, extension: float, n: int, repeats: int
) -> None:
    acts = Actuators(_WORLD)
    acts.apply(RobotCommand(v=v, omega=omega, arm_extension=extension))
    for _ in range(repeats):  # later plans start at the request: longer runs
        plan, starts = acts.plan_runs(n, _WORLD.dt)
        changed = np.flatnonzero((plan[1:] != plan[:-1]).any(axis=1)) + 1
        assert starts == [0, *changed.tolist()]
    twin = Actuators(_WORLD)
    twin.apply(RobotCommand(v=v, omega=omega, arm_extension=extension))
    for _ in range(repeats):
        alone = twin.plan(n, _WORLD.dt)
    assert np.array_equal(alone, plan)
