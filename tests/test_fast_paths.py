"""The per-step shortcuts give the same answers as the plain computations they replace: the
norms, the walkway test, the handover monitor told which hands to watch, the robot's contacts
and the warning check. Same floats, not merely close ones, since a trial is bitwise
reproducible and the regression baseline was recorded with the plain versions."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from handing_sim import scenario
from handing_sim.errors import PhysicsError
from handing_sim.handover import HandoverMonitor
from handing_sim.vecmath import norm, row_norms
from handing_sim.world import World

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@given(arrays(np.float64, st.sampled_from([2, 3]), elements=finite))
def test_norm_is_numpys_bit_for_bit(v: np.ndarray) -> None:
    assert norm(v) == float(np.linalg.norm(v))


@given(arrays(np.float64, st.tuples(st.integers(0, 12), st.sampled_from([2, 3])), elements=finite))
def test_row_norms_are_numpys_bit_for_bit(a: np.ndarray) -> None:
    assert np.array_equal(row_norms(a, axis=1), np.linalg.norm(a, axis=1))
    assert np.array_equal(
        row_norms(a, axis=-1, keepdims=True), np.linalg.norm(a, axis=-1, keepdims=True)
    )


def _walkable_reference(geometry, points: np.ndarray, margin: float) -> np.ndarray:
    """The walkway test written out one opening at a time."""
    ok = geometry.free(points, margin)
    x, y = points[:, 0], points[:, 1]
    for op in geometry.openings:
        if not geometry.has_walkway(op):
            continue
        depth = -x - geometry.length / 2 if op.wall == "west" else x - geometry.length / 2
        across = np.abs(y - op.center)
        half = op.width / 2 - margin
        ok = ok | (depth >= -margin) & (depth <= geometry.approach - margin) & (across <= half)
    return ok


@pytest.mark.parametrize("name", ["field_experiment", "narrow_gate", "giver_study"])
@settings(max_examples=60, deadline=None)
@given(
    points=arrays(
        np.float64, st.tuples(st.integers(0, 30), st.just(2)), elements=st.floats(-13.0, 13.0)
    ),
    margin=st.floats(-1.0, 1.0),
)
def test_walkable_matches_the_opening_by_opening_test(
    name: str, points: np.ndarray, margin: float
) -> None:
    geometry = scenario.load(f"scenarios/{name}.toml").scenario.hall
    assert np.array_equal(
        geometry.walkable(points, margin), _walkable_reference(geometry, points, margin)
    )


@pytest.fixture(scope="module")
def world() -> World:
    return World(n_pedestrians=4)


@settings(max_examples=60, deadline=None)
@given(
    offsets=arrays(np.float64, (4, 3), elements=st.floats(-0.06, 0.06)),
    steps=st.integers(1, 30),
)
def test_a_monitor_told_which_hands_to_watch_agrees_with_one_watching_all(
    world: World, offsets: np.ndarray, steps: int
) -> None:
    """Hands scattered around the flyer site, some within 3 cm: watching just the slots whose
    hands are near (as the trial does, from physics_rows) picks the same slot at the same step
    as watching every hand; the far hands stay far."""
    world.reset()
    for k in range(4):
        world.activate_pedestrian(k, 1.7)
    near = [k for k in range(4) if np.abs(offsets[k]).max() <= 0.05]
    far = np.array([[3.0 + k, 3.0, 0.9] for k in range(4)])
    every, some = HandoverMonitor(), HandoverMonitor()
    for step in range(steps):
        hands = far.copy()
        wobble = offsets * (1.0 - 0.1 * (step % 3))
        hands[near] = world.hand_position() + wobble[near]
        world.set_pedestrians(np.arange(4), hands[:, :2] + 0.3, np.zeros(4), hands)
        t = step * world.dt
        got_all, got_some = every.update(world, t), None
        if got_all is not None:
            world.attach_flyer_to_clip()  # undo the release to ask the other monitor
        got_some = some.update(world, t, near)
        assert got_all == got_some
        if got_all is not None:
            break


def test_robot_contacts_are_the_array_versions(world: World) -> None:
    """A pedestrian pressed against the robot: the same slots as the contact-array reading."""
    world.reset()
    world.activate_pedestrian(2, 1.7)
    world.set_pedestrians(
        np.array([2]), np.array([[0.35, 0.0]]), np.array([np.pi]), np.array([[0.6, 0.0, 0.8]])
    )
    world.step(5)
    d = world.data
    geoms = d.contact.geom[: d.ncon]
    slot = world._geom_slot[geoms]
    robot = world._geom_is_robot[geoms]
    hit = np.concatenate([slot[robot[:, 0], 1], slot[robot[:, 1], 0]])
    expected = sorted({int(s) for s in hit if s >= 0})
    assert expected == [2]
    assert world.robot_pedestrian_contacts() == expected


def test_a_warning_is_caught_at_the_next_step_and_restore_forgets_the_shortcut(
    world: World,
) -> None:
    world.reset()
    world.check_warnings()
    snap = world.snapshot()
    world.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number += 1
    with pytest.raises(PhysicsError, match="BADQACC"):
        world.check_warnings()
    world.check_warnings()  # reported once
    world.restore(snap)
    world.check()  # the snapshot's counts are its own
    world.data.qvel[0] = np.nan
    with pytest.raises(PhysicsError, match="NaN"):
        world.check()
