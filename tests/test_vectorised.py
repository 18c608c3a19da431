"""The crowd's mechanisms computed for everyone at once give the same floats as the per-person
computations they replace (percept.perceive and heading_of row by row; the anticipation's
pairs in plain floats against its (n, n) arrays): not merely close ones, since a trial is
bitwise reproducible and the regression baseline was recorded with the per-person versions."""

from __future__ import annotations

import dataclasses
import math
import struct

import numpy as np
from _give_way_check import assert_give_way_pairs_are_the_arrays
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.pedestrians.percept import (
    Body,
    GiverAppearance,
    body_columns,
    heading_of,
    headings_of,
    perceive,
    perceive_all,
    perceive_table_compiled,
)

PARAMS = PedestrianParams()
coord = st.floats(-8.0, 8.0, allow_nan=False)
speed = st.floats(-2.0, 2.0, allow_nan=False)
# Exact zeros and the speeds around heading_of's 0.2 m/s switch, besides the rest.
small = st.sampled_from([0.0, 0.2, -0.2, 0.1999999, 1e-12])


def _rows(n: int, elements: st.SearchStrategy[float]) -> st.SearchStrategy[np.ndarray]:
    return arrays(np.float64, (n, 2), elements=elements)


@st.composite
def scenes(draw: st.DrawFn) -> tuple:
    n = draw(st.integers(0, 9))
    xy = draw(_rows(n, coord))
    vel = draw(_rows(n, st.one_of(speed, small)))
    yaw = draw(arrays(np.float64, n, elements=st.floats(-math.pi, math.pi)))
    heights = draw(arrays(np.float64, n, elements=st.floats(1.4, 2.0)))
    pleases = draw(st.lists(st.one_of(st.none(), st.floats(-5.0, 0.0)), min_size=n, max_size=n))
    wanted = draw(st.one_of(st.none(), st.lists(st.booleans(), min_size=n, max_size=n)))
    gaze = draw(st.sampled_from([(1.0, 0.0, 0.0), (0.0, 0.6, -0.8), (0.0, 0.0, 0.0)]))
    giver = GiverAppearance(
        t=0.0,
        position=np.array(draw(st.tuples(coord, coord))),
        velocity=np.array(draw(st.tuples(st.one_of(speed, small), st.one_of(speed, small)))),
        yaw=0.3,
        radius=0.3,
        head_position=np.array([draw(coord), draw(coord), 1.2]),
        gaze_direction=np.array(gaze),
        hand_position=np.array([0.3, 0.1, 1.0]),
        flyer_position=np.array([draw(coord), draw(coord), draw(st.floats(0.5, 1.6))]),
        flyer_in_hand=draw(st.booleans()),
        hand_forward_m=0.3,
        please_times=(),
        is_robot=draw(st.booleans()),
    )
    return xy, vel, yaw, heights, pleases, wanted, giver


@settings(max_examples=300, deadline=None)
@given(scenes())
def test_perceive_all_is_perceive_row_by_row(scene: tuple) -> None:
    xy, vel, yaw, heights, pleases, wanted, giver = scene
    bodies = [Body.from_height(float(h), PARAMS.body) for h in heights]
    speeds = [1.0 + 0.1 * k for k in range(len(xy))]
    got = perceive_all(
        0.5,
        xy,
        vel,
        yaw.tolist(),
        bodies,
        speeds,
        pleases,
        giver,
        PARAMS.perception,
        PARAMS.obstruction,
        wanted,
    )
    for k in range(len(xy)):
        expected = perceive(
            0.5,
            xy[k],
            vel[k],
            float(yaw[k]),
            bodies[k],
            speeds[k],
            pleases[k],
            giver,
            PARAMS.perception,
            PARAMS.obstruction,
        )
        if wanted is not None and not wanted[k]:
            assert got[k] is None
        else:
            assert got[k] == expected  # every field, exactly


def _exact(percept: object) -> tuple:
    """A percept's fields as exact values: floats by their bytes (-0.0 is not 0.0), with types."""
    if percept is None:
        return ()
    return tuple(
        (type(v).__name__, struct.pack("<d", v) if isinstance(v, float) else v)
        for v in dataclasses.astuple(percept)
    )


@settings(max_examples=300, deadline=None)
@given(scenes(), st.sampled_from([0.5, 12.25]))
def test_compiled_percepts_are_perceive_alls(scene: tuple, t: float) -> None:
    """The compiled percepts (numba, for a crowd on the compiled ORCA) are perceive_all's, every
    field's bytes and type, people out of view or not wanted included, with the bodies, facings
    and speeds given as lists or (as a compiled crowd's roster holds them) as arrays."""
    xy, vel, yaw, heights, pleases, wanted, giver = scene
    bodies = [Body.from_height(float(h), PARAMS.body) for h in heights]
    speeds = [1.0 + 0.1 * k for k in range(len(xy))]
    rest = (PARAMS.perception, PARAMS.obstruction, wanted)
    expected = perceive_all(t, xy, vel, yaw.tolist(), bodies, speeds, pleases, giver, *rest)
    for table in (
        perceive_table_compiled(t, xy, vel, yaw.tolist(), bodies, speeds, pleases, giver, *rest),
        perceive_table_compiled(
            t, xy, vel, yaw, body_columns(bodies), np.array(speeds), pleases, giver, *rest
        ),
    ):
        got = table.percepts(len(xy))
        assert [_exact(p) for p in got] == [_exact(p) for p in expected]


@settings(max_examples=200, deadline=None)
@given(
    st.integers(0, 9).flatmap(
        lambda n: st.tuples(
            _rows(n, st.one_of(speed, small)),
            arrays(np.float64, n, elements=st.floats(-math.pi, math.pi)),
        )
    )
)
def test_headings_of_is_heading_of_row_by_row(case: tuple) -> None:
    vel, yaw = case
    got = headings_of(vel, yaw, np.hypot(vel[:, 0], vel[:, 1]))
    for k in range(len(vel)):
        assert np.array_equal(got[k], heading_of(vel[k], float(yaw[k])))


# -- anticipation: the pairs in plain floats against the (n, n) arrays ---------------------
@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    n=st.integers(2, 7),
    spread=st.sampled_from([0.5, 2.0, 6.0]),
)
def test_give_way_pairs_are_the_arrays(seed: int, n: int, spread: float) -> None:
    assert_give_way_pairs_are_the_arrays(seed, n, spread)


# Percept fields near the mechanisms' thresholds (gaze at me, Please remembered, the giver
# ahead, the lateral clearance), exact and signed zeros, never-heard, besides the rest.
_field = st.one_of(
    st.floats(-4.0, 4.0, allow_nan=False),
    st.sampled_from([0.0, -0.0, math.inf, 0.3, 0.35, 0.65, 0.7, 1e-300, -1e-300]),
)


@settings(max_examples=300, deadline=None)
@given(
    rows=arrays(np.float64, st.tuples(st.integers(0, 12), st.just(16)), elements=_field),
    offered=st.booleans(),
    arm=st.sampled_from([0.0, 0.15, 0.2, 0.4]),
    giver_radius=st.sampled_from([0.0, 0.3, 0.35]),
    walking=st.data(),
)
def test_offer_cues_forced_detours_and_stirs_are_the_mechanisms_row_by_row(
    rows: np.ndarray, offered: bool, arm: float, giver_radius: float, walking: st.DataObject
) -> None:
    """The array twins of mechanisms b and d (`offer_cues`, `forced_detours`) give, for every
    row of a percept table, what `offer_cue` and `forced_detour` give for the row's `Percept`
    (the detour bit for bit), and `stirs` is a cue or, for a walker, a detour of at least
    `avoid_detour_min`, for a detourer the giver behind."""
    from handing_sim.pedestrians.behaviour import (
        forced_detour,
        forced_detours,
        offer_cue,
        offer_cues,
        stirs,
    )
    from handing_sim.pedestrians.percept import PerceptTable

    m = len(rows)
    table = PerceptTable(1.0, np.arange(m), rows, 0.3, 1.0, arm, offered, giver_radius, True)
    percepts = table.percepts(m)
    walks = np.array(walking.draw(st.lists(st.booleans(), min_size=m, max_size=m)), dtype=bool)
    cues = offer_cues(table, PARAMS.understanding, PARAMS.perception)
    detours = forced_detours(table, PARAMS.obstruction)
    stirred = stirs(table, walks, PARAMS)
    assert cues.shape == detours.shape == stirred.shape == (m,)
    for k, p in enumerate(percepts):
        assert p is not None
        assert bool(cues[k]) == offer_cue(p, PARAMS.understanding, PARAMS.perception)
        want = forced_detour(p, PARAMS.obstruction)
        assert struct.pack("<d", detours[k]) == struct.pack("<d", want)
        moved = (
            want >= PARAMS.decision.avoid_detour_min.value if walks[k] else p.giver_ahead_m < 0.0
        )
        assert bool(stirred[k]) == (bool(cues[k]) or moved)
