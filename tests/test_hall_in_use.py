"""The drawn warm-up (handing_sim.pedestrians.hall_in_use): the crowd a Poisson flow leaves on
its routes, against the numbers the process implies by hand; its place in a trial."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from handing_sim.core.errors import ScenarioError
from handing_sim.core.geometry import Box, Geometry, Opening
from handing_sim.pedestrians.crowd import Crowd
from handing_sim.pedestrians.flows import FlowConfig
from handing_sim.pedestrians.hall_in_use import WalkedPast, draw_walking
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.pedestrians.percept import GiverAppearance
from handing_sim.sim import scenario

RATE = 12.0 / 60.0  # arrival events per second
SPEED = 1.3  # m/s, every walker's (speed_sd 0)
GOAL_RADIUS = 0.4
# One route, west to east through openings 0.8 m wide (twice the entry margin), so that every
# walker enters at (-5.7, 0) and heads for (6.3, 0): the crowd removes it within 0.4 m of that
# goal, at x = 5.9, after 11.6 m, 11.6 / 1.3 = 8.92 s of walking.
NARROW = Geometry(
    openings=(Opening("station", "west", 0.0, 0.8), Opening("event_hall", "east", 0.0, 0.8))
)
WALK_M = 11.6
ONE_ROUTE = {f"w_{r}": 0.0 for r in ("station_shop", "shop_station", "event_shop", "shop_event")}


def flow(**kw: float) -> FlowConfig:
    values = {"speed_sd": 0.0, "speed_mean": SPEED, "pair_share": 0.0, "w_event_station": 0.0}
    return FlowConfig(**(ONE_ROUTE | values | kw))


def draw(f, geometry=NARROW, window=60.0, seed=0, capacity=100, t=0.0):
    return draw_walking(
        f,
        geometry,
        RATE,
        t,
        window,
        np.random.default_rng(seed),
        spacing=0.75,
        goal_radius=GOAL_RADIUS,
        capacity=capacity,
    )


def test_the_number_on_a_route_is_rate_times_walking_time():
    # Stationary (the window is longer than the walk): Poisson with mean rate x walking time.
    counts = np.array([len(draw(flow(), seed=s)) for s in range(3000)])
    mean = RATE * WALK_M / SPEED  # 1.785 people
    se = np.sqrt(mean / len(counts))
    assert abs(counts.mean() - mean) < 4 * se
    assert abs(counts.var() - mean) < 0.15 * mean  # a Poisson count: variance = mean


def test_a_young_hall_holds_only_the_window_s_arrivals():
    # In use for 5 s, shorter than the 8.9 s walk: nobody has left, the count is rate x 5 s.
    counts = np.array([len(draw(flow(), window=5.0, seed=s)) for s in range(3000)])
    mean = RATE * 5.0
    assert abs(counts.mean() - mean) < 4 * np.sqrt(mean / len(counts))


def test_distances_walked_are_uniform_along_the_route():
    start = np.array([-5.7, 0.0])
    walked = []
    for s in range(1500):
        for g in draw(flow(), seed=s):
            walked.append(float(np.hypot(*(g.xy[0] - start))))
            # walked at the walker's pace since its arrival, unless held back behind another
            assert walked[-1] <= -g.group.t * SPEED + 1e-9
    assert stats.kstest(np.array(walked) / WALK_M, "uniform").pvalue > 1e-3


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), t=st.floats(-30.0, 0.0))
def test_everyone_is_on_their_route_on_the_floor_and_apart(seed, t):
    geometry = Geometry(approach=5.0)
    groups = draw(FlowConfig(rate_midday=60.0), geometry=geometry, seed=seed, t=t)
    xy = np.concatenate([g.xy for g in groups]) if groups else np.zeros((0, 2))
    assert geometry.walkable(xy, -0.2).all()
    d = np.linalg.norm(xy[:, None] - xy[None], axis=2) + np.eye(len(xy)) * 9
    assert (d >= 0.6 - 1e-9).all()
    for g in groups:
        assert g.group.t < t  # arrived before now, walking since
        for k in range(len(g.group.traits)):
            a, b, p = g.group.starts[k], g.group.goals[k], g.xy[k]
            u = (b - a) / np.hypot(*(b - a))
            r = p - a
            assert abs(float(u[0] * r[1] - u[1] * r[0])) < 1e-9  # on the line to the goal
            assert -1e-9 <= float(u @ (p - a)) <= float(np.hypot(*(b - a)))


def test_pairs_walk_together_abreast():
    groups = [
        g for s in range(300) for g in draw(flow(pair_share=1.0), geometry=Geometry(), seed=s)
    ]
    pairs = [g for g in groups if len(g.group.traits) == 2]
    assert len(pairs) > 100
    for g in pairs:
        gap = g.xy[1] - g.xy[0]
        assert float(np.hypot(*gap)) == pytest.approx(0.75)
        # abreast: as far along their parallel routes, as they entered side by side
        np.testing.assert_allclose(gap, g.group.starts[1] - g.group.starts[0], atol=1e-9)
        assert g.group.traits[0].free_speed == g.group.traits[1].free_speed


def test_nobody_stands_in_a_barrier():
    gate = Geometry(
        approach=5.0,
        obstacles=(
            Box("south", (0.0, -2.5), (0.1, 1.5)),
            Box("north", (0.0, 2.5), (0.1, 1.5)),
        ),
    )
    xy = np.concatenate(
        [g.xy for s in range(200) for g in draw(FlowConfig(), geometry=gate, seed=s)]
    )
    for box in gate.obstacles:
        inside = (np.abs(xy - np.array(box.center)) < np.array(box.half_size) + 0.3 - 1e-9).all(1)
        assert not inside.any()
    assert (np.abs(xy[:, 0]) < 0.5).any()  # some are at the gate


def test_capacity_keeps_the_oldest():
    full = draw(FlowConfig(rate_midday=120.0), geometry=Geometry(approach=5.0), seed=3)
    capped = draw(
        FlowConfig(rate_midday=120.0), geometry=Geometry(approach=5.0), seed=3, capacity=4
    )
    assert sum(len(g.group.traits) for g in capped) <= 4
    assert [g.group.t for g in capped] == [g.group.t for g in full][: len(capped)]


def test_same_seed_same_draw():
    a, b = draw(FlowConfig(), seed=11), draw(FlowConfig(), seed=11)
    assert [g.group.t for g in a] == [g.group.t for g in b]
    assert all(np.array_equal(x.xy, y.xy) for x, y in zip(a, b, strict=True))


def test_the_crowd_walks_drawn_people_on():
    groups = draw(flow(pair_share=1.0), geometry=Geometry(), seed=5, t=-2.0)
    crowd = Crowd(Geometry(), flow(), PedestrianParams(), np.random.default_rng(0), 40, "midday")
    for g in groups:
        crowd.enter_walking(g.group, g.xy)
    state = crowd.state()
    assert len(state) == sum(len(g.group.traits) for g in groups) > 0
    np.testing.assert_allclose(np.hypot(*state.vel.T), SPEED)  # already walking
    for pid in state.ids:
        rec = crowd.log[int(pid)]
        assert rec.spawned_t < -2.0 and rec.partner_id is not None
    before = dict(zip(state.ids.tolist(), state.xy.tolist(), strict=True))
    crowd.step(-2.0, None, np.array([1e4, 1e4]), np.zeros(2))
    crowd.step(-1.9, None, np.array([1e4, 1e4]), np.zeros(2))
    ids, xy, _, _ = crowd.ground_truth()
    for i, p in zip(ids.tolist(), xy, strict=True):
        if i in before:
            assert p[0] - before[i][0] > 0.05  # on eastwards, towards the goals


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ('[trial]\nwarmup = "skipped"\n', "trial.warmup: got 'skipped', expected one of"),
        ("[trial]\nwarmup = 1\n", "trial.warmup: got 1, expected a string"),
        ("[trial]\nsettle_s = -1.0\n", "trial.settle_s: got -1.0, expected a value in [0.0"),
    ],
)
def test_the_warmup_keys_are_validated(tmp_path, text, needle):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as err:
        scenario.load(path)
    assert str(path) in str(err.value) and needle in str(err.value)
    assert "\n" not in str(err.value)


@pytest.fixture(scope="module")
def drawn_field():
    from handing_sim.sim.world import World

    sc = scenario.load().scenario
    sc = sc.override("trial.warmup", "drawn").override("trial.settle_s", 2.0)
    return sc, World(sc.hall, n_pedestrians=sc.trial.pedestrian_slots, scene=sc.scenario.scene)


def test_a_drawn_warm_up_simulates_only_the_settle_and_repeats(drawn_field):
    from handing_sim.sim.trial import TrialSession

    sc, world = drawn_field
    states, steps = [], []
    for _ in range(2):
        session = TrialSession(sc, "proposed", 4, 9, True, None, 1.0, world=world)
        calls = []
        step = session.crowd.step
        session.crowd.step = lambda t, *a, step=step, calls=calls: calls.append(t) or step(t, *a)
        session.warm_up()
        states.append(session.crowd.state())
        steps.append(calls)
        # people already walking when the settle began, the flow's own arrivals after it
        assert any(r.spawned_t < -2.0 for r in session.crowd.log.values())
    assert steps[0] == steps[1] and len(steps[0]) == 20 and steps[0][0] == -2.0
    a, b = states
    assert np.array_equal(a.ids, b.ids) and len(a.ids) > 0
    assert np.array_equal(a.xy, b.xy) and np.array_equal(a.vel, b.vel)


def test_same_seed_same_trial_with_a_drawn_warm_up(drawn_field):
    from handing_sim.sim.trial import run_trial

    sc, world = drawn_field
    records = []
    for _ in range(2):
        record, arrays = run_trial(sc, "proposed", 2, 5, world=world)
        record.pop("timing")
        records.append((record, arrays))
    assert records[0][0] == records[1][0]
    for key, value in records[0][1].items():
        np.testing.assert_array_equal(value, records[1][1][key])


def test_a_settle_as_long_as_the_warm_up_is_the_simulated_warm_up(drawn_field):
    from handing_sim.sim.trial import TrialSession

    sc, world = drawn_field
    # trial 1 is a midday trial; a busy one, so that the hall is not empty after 6 s
    short = sc.override("trial.warmup_s", 6.0).override("pedestrians.rate_midday", 60.0)
    states = []
    for s in (short.override("trial.settle_s", 6.0), short.override("trial.warmup", "simulated")):
        session = TrialSession(s, "frontal", 1, 3, False, None, 1.0, world=world)
        session.warm_up()
        states.append(session.crowd.state())
    a, b = states
    assert len(a.ids) > 0 and np.array_equal(a.ids, b.ids)
    assert np.array_equal(a.xy, b.xy) and np.array_equal(a.vel, b.vel)


def standing_giver(is_robot: bool) -> GiverAppearance:
    """A giver standing 1 m beyond the east door, looking further east (never at the walkers,
    who come towards it from the west): every walker has it in view, with no gaze and no
    approach, so noticing runs at the base rate (behaviour.notice_hazard)."""
    return GiverAppearance(
        t=0.0,
        position=np.array([7.0, 0.0]),
        velocity=np.zeros(2),
        yaw=0.0,
        radius=0.3,
        head_position=np.array([7.0, 0.0, 1.2]),
        gaze_direction=np.array([1.0, 0.0, 0.0]),
        hand_position=np.array([7.2, -0.2, 0.8]),
        flyer_position=np.array([7.2, -0.2, 0.8]),
        flyer_in_hand=True,
        hand_forward_m=0.0,
        please_times=(),
        is_robot=is_robot,
    )


def test_a_drawn_mind_has_noticed_as_often_as_its_walk_in_view_implies():
    # Each walker saw the giver at the base rate h from its first 10 Hz step at or after its
    # arrival to now: P(noticed) = 1 - exp(-h dt n) for its n steps (one draw a step).
    params = PedestrianParams()
    h, dt = params.noticing.base_rate.value, params.locomotion.time_step.value
    seen = WalkedPast(standing_giver(is_robot=False), since=-60.0, now=0.0)
    expected, noticed, var = 0.0, 0, 0.0
    for seed in range(150):
        crowd = Crowd(NARROW, flow(), params, np.random.default_rng(seed), 100, "midday")
        for g in draw(flow(), seed=seed):
            crowd.enter_walking(g.group, g.xy, seen)
        for rec in crowd.log.values():
            n = np.ceil((0.0 - rec.spawned_t) / dt - 1e-9) if rec.spawned_t > -60 else 600
            p = 1.0 - np.exp(-h * dt * n)
            expected, var = expected + p, var + p * (1 - p)
            if rec.noticed_t is not None:
                noticed += 1
                assert rec.spawned_t <= rec.noticed_t < 0.0  # on the way, before now
    assert var > 10  # enough walkers for the check to mean something
    assert abs(noticed - expected) < 4 * np.sqrt(var)


def test_a_drawn_mind_that_never_had_the_giver_in_view_has_not_noticed_it():
    behind = dataclasses.replace(
        standing_giver(is_robot=True),
        position=np.array([-7.5, 0.0]),
        head_position=np.array([-7.5, 0.0, 1.2]),
    )
    seen = WalkedPast(behind, since=-60.0, now=0.0)
    crowd = Crowd(NARROW, flow(), PedestrianParams(), np.random.default_rng(1), 100, "midday")
    groups = draw(flow(), seed=1)
    for g in groups:
        crowd.enter_walking(g.group, g.xy, seen)
    assert groups and all(rec.noticed_t is None for rec in crowd.log.values())
