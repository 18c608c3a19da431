"""The crowd step's shortcuts give the same answers as the computations they skip: the plain-float
walkway test against the array one (also on the edges, where a rounding would show), the
preferred velocities of those who follow nobody against `_preferred`, and the state a step hands
over against the one rebuilt from the people. Same floats, not merely close ones: a trial is
bitwise reproducible."""

from __future__ import annotations

import numpy as np
import pytest
from _give_way_check import assert_give_way_pairs_are_the_arrays
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from handing_sim.core.geometry import FEW_POINTS, Geometry
from handing_sim.pedestrians.crowd import Crowd
from handing_sim.pedestrians.flows import FlowConfig
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.pedestrians.percept import GiverAppearance
from handing_sim.sim import scenario

HALLS = ["field_experiment", "narrow_gate", "giver_study"]


def _edges(geometry: Geometry, margin: float) -> list[float]:
    """Coordinates on and next to every edge the walkway test compares with."""
    hl, hw = geometry.length / 2, geometry.width / 2
    values = [hl - margin, hw - margin, -margin, geometry.approach - margin]
    values += [hl + geometry.approach - margin, hl - margin + 1e-12]
    for op in geometry.openings:
        values += [op.center + op.width / 2 - margin, op.center - op.width / 2 + margin]
    for box in geometry.obstacles:
        for c, h in zip(box.center, box.half_size, strict=True):
            values += [c + h + margin, c - h - margin]
    out = []
    for v in values:
        out += [v, -v, np.nextafter(v, np.inf), np.nextafter(v, -np.inf)]
    return out


@pytest.mark.parametrize("name", HALLS)
@settings(max_examples=80, deadline=None)
@given(data=st.data(), margin=st.sampled_from([-0.2, 0.0, 0.3, 0.15]))
def test_walkable_point_by_point_is_the_array_test(
    name: str, data: st.DataObject, margin: float
) -> None:
    geometry = scenario.load(f"scenarios/{name}.toml").scenario.hall
    coord = st.one_of(st.floats(-14.0, 14.0), st.sampled_from(_edges(geometry, margin)))
    points = data.draw(
        arrays(np.float64, (data.draw(st.integers(0, FEW_POINTS)), 2), elements=coord)
    )
    got = geometry.walkable(points, margin)
    assert got.dtype == bool and got.shape == (len(points),)
    assert np.array_equal(got, geometry._walkable_arrays(points, margin))


def _giver(t: float, xy: np.ndarray, v: np.ndarray) -> GiverAppearance:
    hand = np.array([xy[0] + 0.4, xy[1] - 0.2, 1.05])
    return GiverAppearance(
        t, xy.copy(), v.copy(), 0.0, 0.3, np.array([xy[0], xy[1], 1.1]),
        np.array([1.0, 0.0, 0.0]), hand, hand, True, 0.4, (t - 0.5,), True,
    )  # fmt: skip


def _crowd_past_a_robot(
    seed: int, rate: float, pair_share: float, capacity: int, placed: int
) -> Crowd:
    """A crowd in a hall with 5 m walkways, `placed` people in it at the start."""
    crowd = Crowd(
        Geometry(approach=5.0),
        FlowConfig(rate_midday=rate, pair_share=pair_share),
        PedestrianParams(),
        np.random.default_rng(seed),
        capacity,
        "midday",
    )
    crowd.populate(0.0, placed)
    return crowd


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**16), rate=st.sampled_from([20.0, 40.0, 60.0]))
def test_a_step_hands_over_the_state_rebuilt_from_the_people_and_prefers_as_preferred(
    seed: int, rate: float
) -> None:
    """Over 20 s of a crowd walking past a robot (pairs among them): each step's state equals
    the state built afresh from the people, and every row of the preferred velocities equals
    `_preferred` for that person (those walking on alone were left out of the loop)."""
    crowd = _crowd_past_a_robot(seed, rate, pair_share=0.6, capacity=30, placed=6)
    seen: list[tuple[np.ndarray, np.ndarray]] = []
    preferred_all = crowd._preferred_all

    def checked(people, intents, giver, xy, roster, acting, copying):  # type: ignore[no-untyped-def]
        pref = preferred_all(people, intents, giver, xy, roster, acting, copying)
        for k, (p, intent) in enumerate(zip(people, intents, strict=True)):
            seen.append((pref[k], crowd._preferred(p, intent, giver)))
        return pref

    crowd._preferred_all = checked  # type: ignore[method-assign]
    robot, v = np.array([-1.0, -0.5]), np.array([0.4, 0.1])
    for k in range(200):
        t = k * 0.1
        state = crowd.step(t, _giver(t, robot, v), robot, v)
        crowd._state = None
        fresh = crowd.state()
        for name in ("ids", "xy", "vel", "yaw", "heights", "reaching", "arm_length"):
            assert np.array_equal(getattr(state, name), getattr(fresh, name)), name
            assert not getattr(state, name).flags.writeable
        robot = robot + v * 0.1
    assert seen
    for got, want in seen:
        assert np.array_equal(got, want)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**16), rate=st.sampled_from([30.0, 80.0]))
def test_rosters_and_rows_carried_over_arrivals_and_departures_are_those_gathered_afresh(
    seed: int, rate: float
) -> None:
    """Over 30 s of a busy crowd (people arriving, waiting at the door, leaving; pairs among
    them), every roster built from the last one (`_Roster.of(people, previous)`) equals the one
    gathered from the people, field by field and byte for byte, and every step's positions and
    velocities carried over from the step before (`_rows_after`) are the people's own."""
    crowd = _crowd_past_a_robot(seed, rate, pair_share=0.5, capacity=40, placed=20)
    rows_after, carried = crowd._rows_after, []

    def checked(people, pids, xy, vel):  # type: ignore[no-untyped-def]
        got = rows_after(people, pids, xy, vel)
        carried.append(len(pids))
        wanted = (crowd._positions(people), crowd._velocities(people))
        for have, want in zip(got, wanted, strict=True):
            assert have.dtype == want.dtype and have.flags.c_contiguous
            assert have.tobytes() == want.tobytes()
        return got

    crowd._rows_after = checked  # type: ignore[method-assign]
    robot, v = np.array([-1.0, -0.5]), np.array([0.3, 0.1])
    rebuilt = 0
    for k in range(300):
        t = k * 0.1
        before = crowd._last_roster
        crowd.step(t, _giver(t, robot, v), robot, v)
        roster = crowd._roster_arrays(list(crowd._people.values()))
        if roster is before:
            continue
        rebuilt += 1
        fresh = type(roster).of(list(crowd._people.values()))
        assert roster.pids == fresh.pids and roster.index == fresh.index
        for name in (
            "agents",
            "free_speed",
            "goals",
            "partners",
            "ids",
            "heights",
            "shoulder_half",
            "shoulder_height",
            "arm_length",
            "wrist_height",
            "table",
        ):
            a, b = getattr(roster, name), getattr(fresh, name)
            assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), name
            assert a.flags.c_contiguous, name
        robot = robot + v * 0.1
    assert rebuilt > 20 and any(n > 0 for n in carried)


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 32))
def test_numpy_sums_the_middle_axis_in_index_order(seed: int, n: int) -> None:
    """What lets `give_way` walk the pairs in plain floats at any size: summing axis 1 of a
    C-ordered (n, n, 2) array adds the rows one after another, not pairwise."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, n, 2)) * 10.0 ** rng.integers(-8, 8, (n, n, 2))
    a = np.where(rng.random((n, n, 1)) < 0.6, a, 0.0)
    expected = a[:, 0, :].copy()
    for j in range(1, n):
        expected = expected + a[:, j, :]
    assert np.array_equal(np.sum(a, axis=1), expected)


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    n=st.integers(8, 32),
    spread=st.sampled_from([0.5, 2.0, 6.0]),
)
def test_give_way_pairs_are_the_arrays_for_larger_crowds(seed: int, n: int, spread: float) -> None:
    """tests/test_vectorised.py's check below 8 walkers, for 8 to 32 (`SMALL` may be any)."""
    assert_give_way_pairs_are_the_arrays(seed, n, spread)


def _detour_on_vectors(p, side: float, giver: GiverAppearance, params: PedestrianParams):  # type: ignore[no-untyped-def]
    """The detour's preferred velocity as written on the 2-vectors (what `_detour` replaces)."""
    to_goal = p.goal - p.xy
    u = to_goal / max(float(np.hypot(*to_goal)), 1e-9)
    n = np.array([-u[1], u[0]])
    clearance = (
        giver.radius
        + params.obstruction.personal_space.value
        + params.obstruction.detour_margin.value
    )
    w = giver.position - side * n * clearance
    if float(np.dot(w - p.xy, u)) < 0.3:
        w = w + u * 1.0
    d = w - p.xy
    return d / max(float(np.hypot(*d)), 1e-9) * p.traits.free_speed


@settings(max_examples=300, deadline=None)
@given(
    xy=st.tuples(st.floats(-8, 8), st.floats(-5, 5)),
    goal=st.tuples(st.floats(-8, 8), st.floats(-5, 5)),
    giver_xy=st.tuples(st.floats(-8, 8), st.floats(-5, 5)),
    ahead=st.floats(-1.0, 1.0),
    side=st.sampled_from([1.0, -1.0]),
    speed=st.floats(0.5, 2.0),
)
def test_detour_in_plain_floats_is_the_vector_expression(
    xy: tuple, goal: tuple, giver_xy: tuple, ahead: float, side: float, speed: float
) -> None:
    """The giver anywhere, also shifted along the person's way (`ahead`), so that the waypoint
    falls on both sides of the 0.3 m switch."""
    from handing_sim.pedestrians.flows import Traits

    crowd = Crowd(
        Geometry(), FlowConfig(), PedestrianParams(), np.random.default_rng(0), 4, "midday"
    )
    traits = Traits(height=1.7, free_speed=speed, willingness=0.0, hurry=0.0, curiosity=0.0)
    pid = crowd.add_person(0.0, np.array(xy), np.array(goal), traits)
    p = crowd._people[pid]
    to_goal = p.goal - p.xy
    u = to_goal / max(float(np.hypot(*to_goal)), 1e-9)
    g = _giver(0.0, np.array(giver_xy) + u * ahead, np.zeros(2))
    got = crowd._detour(p, side, g)
    assert np.array_equal(got, _detour_on_vectors(p, side, g, crowd.params))


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 40),
    near_switch=st.sampled_from([0.0, 0.5, 1.0]),
)
def test_detours_as_arrays_are_each_detour(seed: int, n: int, near_switch: float) -> None:
    """`_detours` over `n` detouring people equals `_detour` person by person, bit for bit,
    with a share of them (`near_switch`) placed so that their waypoint lies within a hair of
    the 0.3 m switch ahead (on either side of it, or on it to the last bits)."""
    from handing_sim.pedestrians.flows import Traits

    rng = np.random.default_rng(seed)
    params = PedestrianParams()
    crowd = Crowd(Geometry(), FlowConfig(), params, np.random.default_rng(0), n, "midday")
    giver = _giver(0.0, rng.uniform([-6, -4], [6, 4]), np.zeros(2))
    clearance = (
        giver.radius
        + params.obstruction.personal_space.value
        + params.obstruction.detour_margin.value
    )
    sides = rng.choice([-1.0, 1.0], n)
    for k in range(n):
        u = rng.normal(size=2)
        u /= np.hypot(*u)
        if rng.random() < near_switch:
            normal = np.array([-u[1], u[0]])
            gap = 0.3 + rng.choice([0.0, 1e-15, -1e-15, 3e-7, -3e-7, 2e-6, -2e-6])
            xy = giver.position - sides[k] * normal * clearance - u * gap
        else:
            xy = giver.position + rng.uniform(-4, 4, 2)
        speed = float(rng.uniform(0.5, 2.0))
        traits = Traits(height=1.7, free_speed=speed, willingness=0.0, hurry=0.0, curiosity=0.0)
        crowd.add_person(0.0, xy, xy + u * rng.uniform(0.5, 20), traits)
    people = list(crowd._people.values())
    roster = crowd._roster_arrays(people)
    got = crowd._detours(list(range(n)), sides, giver, crowd._positions(people), roster)
    want = np.array([crowd._detour(p, s, giver) for p, s in zip(people, sides, strict=True)])
    assert got.tobytes() == want.tobytes()
