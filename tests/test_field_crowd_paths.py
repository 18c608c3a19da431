"""The field-size crowd step's shortcuts give the same answers as what they skip: the last step's
position and velocity arrays against those gathered from the people, and the state's read-only
arrays. Same floats, not merely close ones: a trial is bitwise reproducible."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_crowd_shortcuts import _giver

from handing_sim.core.geometry import Geometry
from handing_sim.pedestrians.crowd import Crowd
from handing_sim.pedestrians.flows import FlowConfig
from handing_sim.pedestrians.model import CrowdState
from handing_sim.pedestrians.params import PedestrianParams


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**16), rate=st.sampled_from([10.0, 30.0, 60.0]))
def test_the_last_steps_arrays_are_those_gathered_from_the_people(seed: int, rate: float) -> None:
    """Over 15 s of arrivals, departures and pairs walking past a robot: at every step's start
    the arrays the step reads equal everyone's p.xy and p.vel gathered afresh, and the last
    step's arrays are taken exactly while the same people are in the hall."""
    crowd = Crowd(
        Geometry(approach=5.0),
        FlowConfig(rate_midday=rate, pair_share=0.6),
        PedestrianParams(),
        np.random.default_rng(seed),
        8,
        "midday",
    )
    crowd.populate(0.0, 3)
    reused = rebuilt = 0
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
        crowd.step(t, _giver(t, robot, v), robot, v)
        robot = robot + v * 0.1
    assert reused > 0 and rebuilt > 0


def test_a_state_makes_every_array_read_only() -> None:
    n = 3
    arrays = [np.arange(n, dtype=np.int64), np.ones((n, 2)), np.ones((n, 2))]
    arrays += [np.ones(n) for _ in range(6)] + [np.zeros(n, dtype=bool)]
    state = CrowdState(0.0, 0.1, *arrays, 0.5, 0.2)
    for array in arrays:
        assert not array.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        state.xy[0, 0] = 2.0
