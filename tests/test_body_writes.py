"""The pedestrian bodies' writes at every physics step give the same floats however they are
computed: positions announced for a control step's physics steps (`PedestrianBodies.prepare`)
against the same steps computed one at a time, and the shoulder, resting-hand points and the
hand model in plain floats against the numpy expressions they replace. Bit for bit, since a
trial is reproducible to the last bit and the regression baseline was recorded with the
step-by-step version."""

from __future__ import annotations

import math

import numpy as np
from _crowd_states import people_around_robot
from hypothesis import given, settings
from hypothesis import strategies as st

from handing_sim.pedestrians.behaviour import step_hand, step_hand_floats
from handing_sim.pedestrians.model import CrowdState
from handing_sim.sim.stepper import PedestrianBodies
from handing_sim.sim.world import World

_WORLD = World(n_pedestrians=6)
DT = _WORLD.dt


def _run(states: list[CrowdState], rows: list[np.ndarray | None], prepared: bool) -> list:
    """Two control steps of 20 physics steps: the bodies and hands after every step, and the
    hands carried to the next control step."""
    world = _WORLD
    world.reset()
    bodies = PedestrianBodies(world)
    seen = []
    for state, watched in zip(states, rows, strict=True):
        bodies.begin(state, state.t)
        times = tuple(state.t + (k + 1) * DT for k in range(20))
        if prepared:
            bodies.prepare(times[:-1], watched)
        for k, ts in enumerate(times):
            bodies.sync(ts, watched if k < 19 else None)
            seen.append(world.data.mocap_pos.copy())
            seen.append(world.data.mocap_quat.copy())
        seen.append([bodies.hand_of(int(pid)) for pid in state.ids])
    return seen


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 6), watch_all=st.booleans())
def test_prepared_positions_are_the_step_by_step_ones(seed: int, n: int, watch_all: bool) -> None:
    """Bodies and hands (some reaching for the flyer, then returning to rest) are written with
    the same floats whether a control step's positions were announced or not, for a subset of
    the people or everyone."""
    rng = np.random.default_rng(seed)
    ids = np.arange(n) + 7
    first = people_around_robot(rng, 0.0, ids, rng.random(n) < 0.6)
    # Every hand goes back to rest.
    second = people_around_robot(rng, 0.1, ids, np.zeros(n, dtype=bool))
    rows: list[np.ndarray | None] = []
    for _ in range(2):
        picked = np.flatnonzero(rng.random(n) < 0.7)
        rows.append(None if watch_all else picked if len(picked) else np.arange(n))
    a = _run([first, second], rows, prepared=True)
    b = _run([first, second], rows, prepared=False)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        if isinstance(x, list):
            for hx, hy in zip(x, y, strict=True):
                assert np.array_equal(hx, hy)
        else:
            assert np.array_equal(x, y)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 6), written=st.integers(0, 18))
def test_followed_hands_are_the_synced_ones(seed: int, n: int, written: int) -> None:
    """`follow` (a physics step that has run, the writes left for later) returns the hands a
    `sync` at the same time would write, with the flyer site moving between the steps, and
    `place_followed` then leaves the world as that sync did, after a write in between (one
    before a handover) or only at the end."""
    rng = np.random.default_rng(seed)
    ids = np.arange(n) + 7
    state = people_around_robot(rng, 0.0, ids, rng.random(n) < 0.6)
    picked = np.flatnonzero(rng.random(n) < 0.7)
    rows = picked if len(picked) else np.arange(n)
    times = tuple(state.t + (k + 1) * DT for k in range(19))
    world = _WORLD
    sites = world.hand_position() + rng.normal(0.0, 0.05, (len(times), 3))
    runs = []
    for followed in (False, True):
        world.reset()
        bodies = PedestrianBodies(world)
        bodies.begin(state, state.t)
        bodies.sync(state.t)  # everyone placed, as the control step before leaves them
        bodies.prepare(times, rows)
        hands, written_at = [], []
        for k, (ts, site) in enumerate(zip(times, sites, strict=True)):
            if followed:
                hands.append(bodies.follow(ts, rows, site))
                if k == written:
                    bodies.place_followed()
            else:
                bodies.sync(ts, rows, site)
                hands.append(world.ped_hand_rows(bodies.slots_of(rows)))
            if k == written:
                written_at.append(world.data.mocap_pos.copy())
        bodies.place_followed()
        runs.append((hands, written_at, world.data.mocap_pos.copy(), world.data.mocap_quat.copy()))
    (hands_a, at_a, pos_a, quat_a), (hands_b, at_b, pos_b, quat_b) = runs
    assert hands_a == hands_b
    assert all(np.array_equal(x, y) for x, y in zip(at_a, at_b, strict=True))
    assert np.array_equal(pos_a, pos_b)
    assert np.array_equal(quat_a, quat_b)


finite = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    yaw=st.floats(-10.0, 10.0),
    half=st.floats(0.0, 0.5),
    height=st.floats(0.5, 2.0),
    x=finite,
    y=finite,
    fx=finite,
    fy=finite,
    towards=st.booleans(),
)
def test_shoulder_and_rest_hand_in_plain_floats_are_the_numpy_ones(
    yaw: float, half: float, height: float, x: float, y: float, fx: float, fy: float, towards: bool
) -> None:
    """The plain-float shoulder and resting hand are the numpy expressions, bit for bit."""
    xy = np.array([x, y])
    flyer = np.array([fx, fy]) if towards else None
    # The numpy versions they replace.
    h = np.array([math.cos(yaw), math.sin(yaw)])
    normal = np.array([-h[1], h[0]])
    side = 1.0
    if flyer is not None and float(np.dot(flyer - xy, normal)) < 0:
        side = -1.0
    s = xy + side * normal * half
    shoulder = np.array([s[0], s[1], height])
    r = xy + normal * half
    rest = np.array([r[0], r[1], 0.8])
    got_shoulder = PedestrianBodies._shoulder(yaw, half, height, [x, y], flyer)
    assert np.array_equal(got_shoulder, shoulder)
    assert np.array_equal(PedestrianBodies._rest_hand(yaw, half, 0.8, [x, y]), rest)
    assert np.array_equal(PedestrianBodies._rest_hand(yaw, half, 0.8, xy), rest)


coordinate = st.floats(-3.0, 3.0, allow_nan=False)
point = st.tuples(coordinate, coordinate, coordinate)


@settings(max_examples=400, deadline=None)
@given(
    hand=point,
    shoulder=point,
    target=point,
    speed=st.floats(0.0, 5.0),
    arm_length=st.floats(0.3, 0.9),
    dt=st.sampled_from([0.005, 0.01, 0.1]),
)
def test_the_hand_model_in_plain_floats_is_the_numpy_one(
    hand: tuple[float, float, float],
    shoulder: tuple[float, float, float],
    target: tuple[float, float, float],
    speed: float,
    arm_length: float,
    dt: float,
) -> None:
    """`step_hand_floats`, which the stepper moves hands with at every physics step, is
    `step_hand` bit for bit: the hand's path, wherever it starts and whatever it heads for."""
    for _ in range(3):  # and on from where it got to
        expected = step_hand(
            np.array(hand), np.array(shoulder), np.array(target), speed, arm_length, dt
        )
        got = step_hand_floats(hand, shoulder, target, speed, arm_length, dt)
        assert np.array(got).tobytes() == expected.tobytes()
        hand = got
