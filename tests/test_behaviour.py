"""Behaviour mechanisms with known traits: noticing, understanding, obstruction, effort, the
decision and the hand, as pure numpy on GiverAppearance (no MuJoCo)."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handing_sim.pedestrians.behaviour import (
    Mind,
    Mode,
    forced_detour,
    notice_hazard,
    offer_cue,
    step_hand,
    take_option,
    utility,
)
from handing_sim.pedestrians.flows import Traits
from handing_sim.pedestrians.log import Decision, PersonRecord, TakeMode
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.pedestrians.percept import Body, GiverAppearance, Percept, perceive

P = PedestrianParams()
H = 1.71
BODY = Body.from_height(H, P.body)


def standing_giver(
    xy=(0.0, 0.7),
    flyer_dxy=(0.0, -0.4),
    flyer_z=None,
    arm=0.4,
    gaze_at=None,
    t=0.0,
    velocity=(0.0, 0.0),
    is_robot=True,
    please=(),
    holding=True,
) -> GiverAppearance:
    """A giver at `xy` holding the flyer at `xy + flyer_dxy`, head at 1.1 m looking at `gaze_at`."""
    pos = np.array(xy, dtype=float)
    z = 0.632 * H if flyer_z is None else flyer_z
    flyer = np.array([pos[0] + flyer_dxy[0], pos[1] + flyer_dxy[1], z])
    head = np.array([pos[0], pos[1], 1.1])
    target = np.array([-5.0, 0.0, 0.936 * H]) if gaze_at is None else np.asarray(gaze_at, float)
    gaze = (target - head) / np.linalg.norm(target - head)
    return GiverAppearance(
        t,
        pos,
        np.array(velocity, float),
        -math.pi / 2,
        0.3,
        head,
        gaze,
        flyer,
        flyer,
        holding,
        arm,
        tuple(please),
        is_robot,
    )


def percept_of(giver: GiverAppearance, me=(-5.0, 0.0), v=(1.3, 0.0), last_please=None) -> Percept:
    p = perceive(
        giver.t,
        np.array(me, float),
        np.array(v, float),
        0.0,
        BODY,
        1.3,
        last_please,
        giver,
        P.perception,
        P.obstruction,
    )
    assert p is not None
    return p


def test_body_proportions_hand_computed():
    assert math.isclose(BODY.shoulder_half, 0.259 * H / 2)
    assert math.isclose(BODY.arm_length, (0.186 + 0.146 + 0.054) * H)
    assert math.isclose(BODY.reach, 0.8 * BODY.arm_length)
    # A flyer at shoulder height is reachable at the full comfortable reach.
    assert math.isclose(BODY.horizontal_reach(BODY.shoulder_height), BODY.reach)
    assert BODY.horizontal_reach(BODY.shoulder_height + 2 * BODY.reach) == 0.0


def test_field_of_view_and_range():
    g = standing_giver(xy=(-8.0, 0.0))  # behind a walker heading +x at x = -5
    assert (
        perceive(
            0.0,
            np.array([-5.0, 0.0]),
            np.array([1.3, 0.0]),
            0.0,
            BODY,
            1.3,
            None,
            g,
            P.perception,
            P.obstruction,
        )
        is None
    )
    far = standing_giver(xy=(20.0, 0.0))
    assert (
        perceive(
            0.0,
            np.array([-5.0, 0.0]),
            np.array([1.3, 0.0]),
            0.0,
            BODY,
            1.3,
            None,
            far,
            P.perception,
            P.obstruction,
        )
        is None
    )
    beside = standing_giver(xy=(-5.0, 2.0))  # 90 deg: inside the 200 deg visual field
    assert percept_of(beside).bearing_rad == math.pi / 2


def test_closest_approach_hand_computed():
    # Robot standing 0.7 m left of my path, 5 m ahead: closest approach 0.7 m after 5/1.3 s.
    p = percept_of(standing_giver(xy=(0.0, 0.7)))
    assert math.isclose(p.closest_approach_m, 0.7, abs_tol=1e-9)
    assert math.isclose(p.closest_approach_s, 5.0 / 1.3)
    assert math.isclose(p.giver_lateral_m, 0.7, abs_tol=1e-9)
    assert math.isclose(p.time_to_reach_s, math.hypot(5.0, 0.7) / 1.3)
    # Head-on at 0.7 m/s: closing at 2.0 m/s, meeting after 2.5 s on my path.
    q = percept_of(standing_giver(xy=(0.0, 0.0), velocity=(-0.7, 0.0)))
    assert math.isclose(q.closest_approach_s, 2.5)
    assert math.isclose(q.closest_approach_m, 0.0, abs_tol=1e-9)
    assert math.isclose(q.closing_speed_mps, 2.0)
    assert math.isclose(q.giver_approach_mps, 0.7)


def test_obstruction_frontal_large_beside_small():
    beside = forced_detour(percept_of(standing_giver(xy=(0.0, 0.7))), P.obstruction)
    frontal = forced_detour(
        percept_of(standing_giver(xy=(0.0, 0.0), velocity=(-0.7, 0.0))), P.obstruction
    )
    assert math.isclose(beside, 0.3 + 0.45 - 0.7, abs_tol=1e-9)
    assert beside < P.decision.avoid_detour_min.value
    assert math.isclose(frontal, 0.75, abs_tol=1e-9)
    behind = forced_detour(percept_of(standing_giver(xy=(-5.1, 1.0))), P.obstruction)
    assert behind == 0.0


def test_effort_zero_when_flyer_passes_within_reach():
    # The flyer 0.3 m off my path at 0.632 H: within comfortable reach of the left shoulder.
    opt = take_option(percept_of(standing_giver(flyer_dxy=(0.0, -0.4))), BODY, 1.3, P.effort)
    assert opt.mode is TakeMode.WALK and opt.cost_s == 0.0


def test_effort_far_flyer_needs_drift_or_stop():
    # Flyer 1.2 m off my path: drifting d costs 2 d / v.
    g = standing_giver(xy=(0.0, 1.6), flyer_dxy=(0.0, -0.4))
    opt = take_option(percept_of(g), BODY, 1.3, P.effort)
    drift = 1.2 - BODY.shoulder_half - BODY.horizontal_reach(0.632 * H)
    assert opt.mode is TakeMode.WALK
    assert math.isclose(opt.cost_s, 2 * drift / 1.3, rel_tol=1e-9)
    assert opt.shift_m > 0  # toward the giver on my left


def test_late_close_offer_on_my_path_needs_a_stop():
    # A giver stopped 1.2 m in front on my path, flyer 0.4 m toward me: no room to drift.
    g = standing_giver(xy=(-3.8, 0.0), flyer_dxy=(-0.4, -0.15))
    opt = take_option(percept_of(g), BODY, 1.3, P.effort)
    assert opt.mode is TakeMode.STOP
    assert opt.cost_s == pytest.approx(1.3 / 1.0 + P.effort.dwell.value)
    # Seen from far away it is still a stop: nobody can pass a giver standing on their path
    # at a comfortable clearance and still reach a flyer held 0.15 m off that path.
    far = take_option(percept_of(g, me=(-10.0, 0.0)), BODY, 1.3, P.effort)
    assert far.mode is TakeMode.STOP
    # A giver 0.7 m beside the path, equally close, is passed without stopping.
    beside = standing_giver(xy=(-3.8, 0.7), flyer_dxy=(-0.1, -0.4))
    assert take_option(percept_of(beside), BODY, 1.3, P.effort).mode is TakeMode.WALK
    # A giver 1.2 m off the path, 1.2 m ahead: no room to drift 0.5 m, so a stop.
    off = standing_giver(xy=(-3.8, 1.6), flyer_dxy=(0.0, -0.4))
    assert take_option(percept_of(off), BODY, 1.3, P.effort).mode is TakeMode.STOP


def test_effort_flyer_behind_turns_back():
    g = standing_giver(xy=(-5.0, 1.0), flyer_dxy=(-0.5, -0.4))
    p = percept_of(g)
    opt = take_option(p, BODY, 1.3, P.effort)
    assert opt.mode is TakeMode.TURN_BACK
    assert opt.cost_s >= 1.3 / P.effort.deceleration.value + P.effort.dwell.value


def test_flyer_at_uncomfortable_height_costs_more():
    low = take_option(percept_of(standing_giver(xy=(0.0, 1.2), flyer_z=0.3)), BODY, 1.3, P.effort)
    ok = take_option(percept_of(standing_giver(xy=(0.0, 1.2))), BODY, 1.3, P.effort)
    assert low.cost_s > ok.cost_s


def test_offer_needs_arm_and_gaze_or_please():
    me_eye = (-5.0, 0.0, 0.936 * H)
    looking = percept_of(standing_giver(gaze_at=me_eye))
    assert offer_cue(looking, P.understanding, P.perception)
    not_looking = percept_of(standing_giver(gaze_at=(0.0, 8.0, 1.0)))
    assert not offer_cue(not_looking, P.understanding, P.perception)
    heard = percept_of(standing_giver(gaze_at=(0.0, 8.0, 1.0)), last_please=-1.0)
    assert offer_cue(heard, P.understanding, P.perception)
    arm_in = percept_of(standing_giver(gaze_at=me_eye, arm=0.1))
    assert not offer_cue(arm_in, P.understanding, P.perception)
    # An arm out and a gaze at me offer nothing once the giver's hand is empty.
    empty = percept_of(standing_giver(gaze_at=me_eye, holding=False), last_please=-1.0)
    assert not offer_cue(empty, P.understanding, P.perception)


def test_noticing_hazard_grows_with_gaze_approach_and_robot():
    base = percept_of(standing_giver(gaze_at=(0.0, 8.0, 1.0), is_robot=False))
    gaze = percept_of(standing_giver(gaze_at=(-5.0, 0.0, 0.936 * H), is_robot=False))
    moving = percept_of(
        standing_giver(xy=(0.0, 0.0), gaze_at=(0.0, 8.0, 1.0), velocity=(-0.7, 0.0), is_robot=False)
    )
    robot = percept_of(standing_giver(gaze_at=(0.0, 8.0, 1.0), is_robot=True))
    h0 = notice_hazard(base, P.noticing, P.perception)
    assert math.isclose(h0, P.noticing.base_rate.value)
    assert math.isclose(notice_hazard(gaze, P.noticing, P.perception), 3 * h0)
    assert math.isclose(notice_hazard(moving, P.noticing, P.perception), h0 * (1 + 1.5 * 0.7))
    assert math.isclose(notice_hazard(robot, P.noticing, P.perception), 2 * h0)


@settings(max_examples=60, deadline=None)
@given(
    lead=st.floats(0, 20),
    effort=st.floats(0, 10),
    detour=st.floats(0, 1.5),
    w=st.floats(-3, 3),
    hurry=st.floats(0, 3),
    bump=st.floats(0.01, 5),
)
def test_utility_decreases_with_lead_effort_detour(lead, effort, detour, w, hurry, bump):
    tr = Traits(1.7, 1.3, w, hurry, 0.0)
    d = P.decision
    u = utility(tr, lead, effort, detour, d)
    assert utility(tr, lead, effort + bump, detour, d) < u
    assert utility(tr, lead, effort, detour + bump, d) < u
    assert utility(tr, lead + bump, effort, detour, d) <= u
    assert utility(Traits(1.7, 1.3, w, hurry + bump, 0.0), lead, effort, detour, d) <= u


@settings(max_examples=100, deadline=None)
@given(
    hand=st.tuples(*[st.floats(-1, 1)] * 3),
    target=st.tuples(*[st.floats(-3, 3)] * 3),
    dt=st.floats(0.001, 0.1),
)
def test_hand_speed_and_reach_limits(hand, target, dt):
    shoulder = np.array([0.0, 0.0, 1.4])
    arm = 0.66
    h0 = shoulder + np.asarray(hand) * (arm / max(np.linalg.norm(hand), 1.0)) / math.sqrt(3)
    h1 = step_hand(h0, shoulder, shoulder + np.asarray(target), 1.2, arm, dt)
    assert np.linalg.norm(h1 - shoulder) <= arm + 1e-9
    assert np.linalg.norm(h1 - h0) <= 1.2 * dt + 1e-9


def _mind(willingness: float, hurry: float = 0.0, curiosity: float = 0.0, seed: int = 0) -> Mind:
    tr = Traits(H, 1.3, willingness, hurry, curiosity)
    rec = PersonRecord(
        0, 0, None, "station", "event_hall", H, 1.3, willingness, hurry, curiosity, 0.0
    )
    return Mind(rec, tr, BODY, P, np.random.default_rng(seed))


def _run_mind(mind: Mind, giver_at, walker_v=1.3, t_end=6.0) -> list[Mode]:
    """Walk a mind along y = 0 past a scripted giver (kinematic walker, no ORCA)."""
    xy = np.array([-5.0, 0.0])
    modes = []
    t = 0.0
    while t < t_end:
        g = giver_at(t)
        p = perceive(
            t,
            xy,
            np.array([walker_v, 0.0]),
            0.0,
            BODY,
            1.3,
            mind.last_please,
            g,
            P.perception,
            P.obstruction,
        )
        modes.append(mind.update(t, 0.1, p).mode)
        xy = xy + np.array([walker_v, 0.0]) * 0.1
        t += 0.1
    return modes


def test_willing_pedestrian_takes_walking_from_well_placed_giver():
    me_eye = lambda t: (-5.0 + 1.3 * t, 0.0, 0.936 * H)  # noqa: E731
    mind = _mind(willingness=6.0)
    modes = _run_mind(mind, lambda t: standing_giver(gaze_at=me_eye(t), t=t))
    rec = mind.record
    assert rec.noticed_t is not None and rec.understood_t is not None
    takes = [d for d in rec.decisions if d.decision is Decision.TAKE]
    assert takes and takes[0].take_mode is TakeMode.WALK
    assert Mode.STOP_TAKE not in modes and Mode.DETOUR not in modes


def test_unwilling_pedestrian_passes_by():
    me_eye = lambda t: (-5.0 + 1.3 * t, 0.0, 0.936 * H)  # noqa: E731
    mind = _mind(willingness=-8.0)
    modes = _run_mind(mind, lambda t: standing_giver(gaze_at=me_eye(t), t=t))
    assert mind.record.final_decision is Decision.IGNORE
    assert set(modes) == {Mode.WALK}


def test_frontal_blocking_robot_is_avoided():
    # A robot driving head-on along my path: obstruction makes me detour, before any offer.
    mind = _mind(willingness=0.0)
    modes = _run_mind(
        mind,
        lambda t: standing_giver(xy=(4.0 - 0.7 * t, 0.0), velocity=(-0.7, 0.0), arm=0.0, t=t),
        t_end=3.0,
    )
    assert Decision.AVOID in [d.decision for d in mind.record.decisions]
    assert Mode.DETOUR in modes


def test_avoid_then_turn_back_when_arm_comes_out_late():
    # Obstructed first (detour), then the arm comes out once I am beside the robot.
    me_eye = lambda t: (-5.0 + 1.3 * t, 0.0, 0.936 * H)  # noqa: E731

    def giver(t):
        if t < 3.5:
            return standing_giver(xy=(1.0, 0.2), flyer_dxy=(0.0, -0.1), arm=0.0, t=t)
        return standing_giver(xy=(1.0, 0.2), flyer_dxy=(-0.4, -0.1), gaze_at=me_eye(t), t=t)

    mind = _mind(willingness=8.0)
    _run_mind(mind, giver, t_end=6.0)
    kinds = [d.decision for d in mind.record.decisions]
    assert kinds[0] is Decision.AVOID and Decision.TAKE in kinds


def test_curious_pedestrian_stops_to_watch_a_robot_only():
    mind = _mind(willingness=-8.0, curiosity=1.0)
    modes = _run_mind(mind, lambda t: standing_giver(arm=0.0, t=t), t_end=4.0)
    assert Mode.OBSERVE in modes and mind.record.watch_started_t is not None
    human = _mind(willingness=-8.0, curiosity=1.0)
    modes = _run_mind(human, lambda t: standing_giver(arm=0.0, t=t, is_robot=False), t_end=4.0)
    assert Mode.OBSERVE not in modes


def test_mind_inputs_are_typed_percepts_only():
    sig = inspect.signature(Mind.update)
    assert [p.annotation for p in sig.parameters.values()][1:] == [
        "float",
        "float",
        "Percept | None",
    ]


@pytest.mark.parametrize("seed", [4, 9])
def test_an_idle_mind_without_a_percept_is_left_as_it_is(seed: int) -> None:
    """`Mind.idle`: a walker's update without a percept changes nothing (which the crowd relies
    on to skip it): at every step of a busy hall with a robot offering flyers, every idle,
    unsettled mind updated without a percept keeps every attribute, its record and its random
    state, and returns its intent."""
    import copy

    from handing_sim.core.geometry import Geometry
    from handing_sim.pedestrians.crowd import Crowd
    from handing_sim.pedestrians.flows import FlowConfig

    crowd = Crowd(
        Geometry(), FlowConfig(rate_midday=40.0), P, np.random.default_rng(seed), 40, "midday"
    )
    crowd.populate(0.0, 12)

    def state(m: Mind) -> dict:
        return {
            k: v.bit_generator.state if isinstance(v, np.random.Generator) else repr(v)
            for k, v in vars(m).items()
        }

    checked = 0
    for k in range(300):
        t = 0.1 * k
        robot, v = np.array([-3.0 + 0.02 * k, 0.3]), np.array([0.2, 0.0])
        giver = standing_giver(tuple(robot), t=t, velocity=tuple(v))
        for p in crowd._people.values():
            if p.mind.idle and not p.mind.settled:
                twin = copy.deepcopy(p.mind)
                assert twin.update(t, 0.1, None) is twin.intent
                assert state(twin) == state(p.mind)
                checked += 1
        crowd.step(t, giver, robot, v)
    assert checked > 1000
    noticed = sum(r.noticed_t is not None for r in crowd.log.values())
    assert noticed > 5  # minds in every state of noticing, understanding and deciding


@pytest.mark.parametrize(("seed", "curiosity"), [(3, 0.1), (8, 0.7)])
def test_a_calm_mind_changes_in_its_update_exactly_when_its_percept_stirs_it(
    seed: int, curiosity: float
) -> None:
    """`Mind.calm` and `stirs` (which the compiled crowd relies on to leave a calm, unstirred
    mind's percept unbuilt and its update unrun): at every step of a busy hall with a robot
    that offers flyers, gazes across the hall and says "Please" (and, in one run, among curious
    walkers, many of whom notice it before they are near enough to stop and watch), every calm
    mind with the giver in view is updated with its percept on a copy; the copy keeps every
    attribute, its record and its random state exactly when `stirs` says the percept does not
    stir it."""
    import copy

    from handing_sim.core.geometry import Geometry
    from handing_sim.pedestrians.behaviour import Mode, stirs
    from handing_sim.pedestrians.crowd import Crowd
    from handing_sim.pedestrians.flows import FlowConfig
    from handing_sim.pedestrians.percept import perceive_all, perceive_table_compiled

    flow = FlowConfig(rate_midday=40.0, curiosity_mean=curiosity)
    crowd = Crowd(Geometry(), flow, P, np.random.default_rng(seed), 40, "midday")
    crowd.populate(0.0, 12)

    def state(m: Mind) -> dict:
        return {
            k: v.bit_generator.state if isinstance(v, np.random.Generator) else repr(v)
            for k, v in vars(m).items()
        }

    seen = {True: 0, False: 0}
    for k in range(300):
        t = 0.1 * k
        robot, v = np.array([-3.0 + 0.02 * k, 0.3]), np.array([0.2, 0.0])
        giver = standing_giver(
            tuple(robot),
            t=t,
            velocity=tuple(v),
            gaze_at=(-5.0 + 0.05 * k, 2.0 * math.sin(0.1 * k), 0.936 * H),
            please=tuple(0.1 * j for j in range(0, k + 1, 25)),
        )
        people = list(crowd._people.values())
        minds = [p.mind for p in people]
        args = (
            t,
            crowd._positions(people),
            crowd._velocities(people),
            [p.yaw for p in people],
            [p.body for p in people],
            [p.traits.free_speed for p in people],
            [m.last_please for m in minds],
            giver,
            P.perception,
            P.obstruction,
            [not m.settled for m in minds],
        )
        table, percepts = perceive_table_compiled(*args), perceive_all(*args)
        who = table.who.tolist()
        walking = np.array([minds[i].intent.mode is Mode.WALK for i in who], dtype=bool)
        stirred = stirs(table, walking, P).tolist()
        for i, stirs_it in zip(who, stirred, strict=True):
            if minds[i].calm:
                twin = copy.deepcopy(minds[i])
                twin.update(t, 0.1, percepts[i])
                assert (state(twin) != state(minds[i])) == stirs_it
                seen[stirs_it] += 1
        crowd.step(t, giver, robot, v)
    assert seen[False] > 250 and seen[True] >= 5, seen
