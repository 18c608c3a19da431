"""The field-size crowd step's shortcuts give the same answers as what they skip: the last step's
position and velocity arrays against those gathered from the people, and the state's read-only
arrays. Same floats, not merely close ones: a trial is bitwise reproducible."""

from __future__ import annotations

import math
from dataclasses import FrozenInstanceError, fields, replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_crowd_shortcuts import _giver

from handing_sim.core.geometry import Geometry
from handing_sim.core.vecmath import norm, row_norms
from handing_sim.pedestrians.behaviour import Mode
from handing_sim.pedestrians.crowd import (
    DEFLECTION_RANGE,
    Crowd,
    ahead_below,
    near_robot,
    within_range,
)
from handing_sim.pedestrians.flows import FlowConfig
from handing_sim.pedestrians.log import BehaviourStep
from handing_sim.pedestrians.model import CrowdState
from handing_sim.pedestrians.params import PedestrianParams


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**16), rate=st.sampled_from([10.0, 30.0, 60.0]))
def test_the_last_steps_arrays_are_those_gathered_from_the_people(seed: int, rate: float) -> None:
    """Over 15 s of arrivals, departures and pairs walking past a robot: at every step's start
    the arrays the step reads equal everyone's p.xy and p.vel gathered afresh, and the last
    step's arrays are taken exactly while the same people are in the hall."""
    reused, rebuilt, _, _ = _walk_past_a_robot(seed, rate)
    assert reused > 0 and rebuilt > 0


def test_a_behaviour_step_logs_away_from_where_the_giver_is_now() -> None:
    # The same walk, at a seed where people act on decisions: the check inside ran.
    _, _, steps, sided = _walk_past_a_robot(0, 30.0)
    assert steps > 0 and sided > 0


def _walk_past_a_robot(seed: int, rate: float) -> tuple[int, int, int, int]:
    """15 s of a crowd past a robot driving by, checking every step's arrays and behaviour
    log; how often the last step's arrays were reused and rebuilt, how many behaviour steps
    were logged, and of those how many had a walking direction to judge "away" by."""
    crowd = Crowd(
        Geometry(approach=5.0),
        FlowConfig(rate_midday=rate, pair_share=0.6),
        PedestrianParams(),
        np.random.default_rng(seed),
        8,
        "midday",
    )
    crowd.populate(0.0, 3)
    reused = rebuilt = steps = sided = 0
    robot, v = np.array([-1.0, -0.5]), np.array([0.4, 0.1])
    for k in range(150):
        people, pids = list(crowd._people.values()), list(crowd._people)
        moved = crowd._moved
        xy, vel = crowd._positions_velocities(people, pids)
        assert np.array_equal(xy, crowd._positions(people))
        assert np.array_equal(vel, crowd._velocities(people))
        assert xy.shape == vel.shape == (len(people), 2)
        if moved is not None and moved[0] == pids:
            assert xy is moved[1] and vel is moved[2]
            reused += 1
        else:
            rebuilt += 1
        t = k * 0.1
        prior = {p.pid: p.vel.tolist() for p in people}
        logged = {p.pid: len(p.mind.record.behaviour_trace) for p in people}
        crowd.step(t, _giver(t, robot, v), robot, v)
        # Each behaviour step logged now reads where the person is and how it walked in.
        for p in crowd._people.values():
            trace = p.mind.record.behaviour_trace
            if p.pid in logged and len(trace) > logged[p.pid]:
                step = trace[-1]
                assert (step.t, step.x, step.y) == (t, *p.xy.tolist())
                assert [step.prior_vx, step.prior_vy] == prior[p.pid]
                assert step.speed == float(np.hypot(*p.vel))
                # "Away" is the side of the walking direction the giver (standing at the
                # robot's position) is not on now, hand-computed from the cross product.
                vx, vy = prior[p.pid]
                cross = vx * (robot[1] - step.y) - vy * (robot[0] - step.x)
                if vx * vx + vy * vy >= 0.01 and cross != 0.0:
                    assert step.away_left == (-1.0 if cross > 0.0 else 1.0)
                    sided += 1
                steps += 1
        robot = robot + v * 0.1
    return reused, rebuilt, steps, sided


def test_a_state_makes_every_array_read_only() -> None:
    n = 3
    arrays = [np.arange(n, dtype=np.int64), np.ones((n, 2)), np.ones((n, 2))]
    arrays += [np.ones(n) for _ in range(6)] + [np.zeros(n, dtype=bool)]
    state = CrowdState(0.0, 0.1, *arrays, 0.5, 0.2)
    for array in arrays:
        assert not array.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        state.xy[0, 0] = 2.0


@settings(max_examples=200, deadline=None)
@given(
    values=st.tuples(
        st.floats(allow_nan=False),
        st.sampled_from([m.value for m in Mode]),
        st.booleans(),
        *[st.floats(allow_nan=False)] * 5,
        st.sampled_from([1.0, -1.0, 0.0, -0.0]),
    )
)
def test_a_behaviour_step_is_the_one_dataclasses_builds(values: tuple) -> None:
    # BehaviourStep's constructor is core.frozen.quick_init's (one __dict__ update); `built` is
    # the one dataclasses wrote for it.
    fast = BehaviourStep(*values)
    built = object.__new__(BehaviourStep)
    BehaviourStep.__init__.__wrapped__(built, *values)  # type: ignore[misc]
    assert type(fast) is BehaviourStep and fast == built
    assert repr(fast) == repr(built) and vars(fast) == vars(built)
    signs = [
        [math.copysign(1.0, getattr(step, f.name)) for f in fields(step) if f.name != "mode"]
        for step in (fast, built)
    ]
    assert signs[0] == signs[1]


_EDGE = [3.0, np.nextafter(3.0, 0.0), np.nextafter(3.0, 4.0), 1.8, 2.4, 0.0, -0.0]


_ROBOT = st.tuples(st.floats(-8, 8), st.floats(-5, 5))


def _offsets(most: int) -> st.SearchStrategy[list]:
    """Up to `most` people's offsets from the robot, on the range's edge too."""
    coordinate = st.one_of(st.floats(-6, 6), st.sampled_from(_EDGE + [-v for v in _EDGE]))
    return st.lists(st.tuples(coordinate, coordinate), min_size=0, max_size=most)


def _placed_and_near(robot: tuple, offsets: list) -> tuple[np.ndarray, list[bool]]:
    """People at `offsets` from the robot (n, 2), and whether each is within range of it as
    row_norms puts it."""
    rxy = np.array(robot)
    xy = rxy + np.array(offsets, dtype=float).reshape(len(offsets), 2)
    return xy, (row_norms(xy - rxy[None], axis=1) <= DEFLECTION_RANGE).tolist()


@settings(max_examples=300, deadline=None)
@given(robot=_ROBOT, offsets=_offsets(12))
def test_near_robot_in_plain_floats_is_row_norms(robot: tuple, offsets: list) -> None:
    """Also on the range's edge (offsets of exactly 3 m and one float either side)."""
    xy, want = _placed_and_near(robot, offsets)
    assert near_robot(xy.tolist(), *robot) == want


@settings(max_examples=200, deadline=None)
@given(robot=_ROBOT, offsets=_offsets(60))
def test_within_range_is_row_norms_for_few_and_many(robot: tuple, offsets: list) -> None:
    """Plain floats for a few people, numpy beyond 24: row_norms' answer either way."""
    xy, want = _placed_and_near(robot, offsets)
    assert within_range(xy, *robot) == want


@settings(max_examples=500, deadline=None)
@given(
    d=st.tuples(st.floats(-30, 30), st.floats(-30, 30)),
    angle=st.floats(-math.pi, math.pi),
    limit=st.floats(-2.0, 2.0),
    on_edge=st.booleans(),
    ulps=st.integers(-3, 3),
)
def test_ahead_below_is_the_dot_products_comparison(
    d: tuple, angle: float, limit: float, on_edge: bool, ulps: int
) -> None:
    """Also where the dot product lands on the limit itself, give or take a few floats (there
    the comparison is np.dot's own)."""
    ux, uy = math.cos(angle), math.sin(angle)
    dx, dy = d
    if on_edge:  # move (dx, dy) along u so that the plain dot is (about) the limit
        shift = limit - (dx * ux + dy * uy)
        dx, dy = dx + shift * ux, dy + shift * uy
        limit = float(np.dot([dx, dy], [ux, uy]))
        for _ in range(abs(ulps)):
            limit = float(np.nextafter(limit, math.copysign(math.inf, ulps)))
    want = float(np.dot(np.array([dx, dy]), np.array([ux, uy]))) < limit
    assert ahead_below(dx, dy, ux, uy, limit) == want


@settings(max_examples=300, deadline=None)
@given(
    v=st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
    gaze=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)),
)
def test_a_givers_speed_and_gaze_length_are_read_once_as_computed(v: tuple, gaze: tuple) -> None:
    giver = replace(_giver(0.0, np.zeros(2), np.array(v)), gaze_direction=np.array(gaze))
    assert giver.speed == float(np.hypot(*np.array(v)))
    assert giver.gaze_norm == norm(np.array(gaze))
    assert vars(giver)["speed"] is giver.speed and vars(giver)["gaze_norm"] is giver.gaze_norm
    with pytest.raises(FrozenInstanceError):
        giver.speed = 0.0  # type: ignore[misc]
