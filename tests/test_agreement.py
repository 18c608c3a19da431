"""The ground-truth labelling behind the coder's kappa: decisions carried out, reflexive
avoidance measured against ORCA without the robot, pairs reacting together."""

from __future__ import annotations

import numpy as np
import pytest

from handing_sim.analysis.agreement import (
    deflection_since,
    detour_walked_since,
    ground_truth_reaction,
)
from handing_sim.core.geometry import Geometry
from handing_sim.core.reactions import Reaction
from handing_sim.pedestrians.locomotion import Locomotion
from handing_sim.pedestrians.log import (
    BehaviourStep,
    Decision,
    DecisionEvent,
    PersonRecord,
    TakeMode,
)
from handing_sim.pedestrians.params import PedestrianParams

P = PedestrianParams()


def _record(pid: int = 0, partner: int | None = None) -> PersonRecord:
    return PersonRecord(pid, 0, partner, "station", "event_hall", 1.7, 1.3, 0.0, 0.0, 0.0, 0.0)


def _steps(mode: str, t0: float, t1: float, speed: float) -> list[BehaviourStep]:
    return [_step(t, mode, speed) for t in np.arange(t0, t1, 0.1)]


def _step(t: float, mode: str, speed: float, following: bool = False) -> BehaviourStep:
    """A step whose position does not matter (no detour is read from it)."""
    return BehaviourStep(t, mode, following, speed, 0.0, 0.0, speed, 0.0, 1.0)


def test_nothing_decided_is_passing_by():
    assert ground_truth_reaction({0: _record()}, 0, False, 5.0) is Reaction.PASSED_BY


def test_reflexive_avoidance_counts_inside_the_window_only():
    rec = _record()
    rec.deflection_trace = [(2.0, 0.5), (6.0, 0.1)]
    assert ground_truth_reaction({0: rec}, 0, False, 5.0) is Reaction.PASSED_BY
    rec.deflection_trace.append((7.0, 0.35))
    assert ground_truth_reaction({0: rec}, 0, False, 5.0) is Reaction.AVOIDED


def test_reflexive_avoidance_under_way_counts_from_the_window_start():
    """A deflection of 0.35 m at t_start that grows to 0.45 m added 0.1 m in view."""
    rec = _record()
    rec.deflection_trace = [(round(4.0 + 0.1 * k, 1), 0.25 + 0.02 * k) for k in range(11)]
    assert deflection_since(rec, 4.55) == pytest.approx(0.45 - 0.35)
    assert ground_truth_reaction({0: rec}, 0, False, 4.55) is Reaction.PASSED_BY
    assert ground_truth_reaction({0: rec}, 0, False, 0.0) is Reaction.AVOIDED


def _detour(t0: float, away_mps: float, seconds: float, following: bool = False) -> list:
    """A walker going +x at 1.2 m/s with the giver on its left turns away from it (toward -y)
    at `away_mps` sideways for `seconds`, logged at 10 Hz."""
    steps = []
    for k in range(round(seconds / 0.1)):
        prior_vy = 0.0 if k == 0 else -away_mps
        steps.append(
            BehaviourStep(
                round(t0 + 0.1 * k, 1),
                "detour",
                following,
                1.2,
                x=1.2 * 0.1 * k,
                y=-away_mps * 0.1 * k,
                prior_vx=1.2,
                prior_vy=prior_vy,
                away_left=-1.0,
            )
        )
    return steps


def test_a_decided_detour_is_avoiding_only_when_walked_visibly_away():
    rec = _record()
    rec.decisions = [DecisionEvent(6.0, Decision.AVOID, "obstruction", detour_m=0.5)]
    rec.behaviour_trace = _detour(6.0, 0.1, 2.0)  # 0.2 m: a nudge
    assert ground_truth_reaction({0: rec}, 0, False, 5.0) is Reaction.PASSED_BY
    rec.behaviour_trace = _detour(6.0, -0.3, 2.0)  # 0.6 m, but toward the giver
    assert ground_truth_reaction({0: rec}, 0, False, 5.0) is Reaction.PASSED_BY
    rec.behaviour_trace = _detour(6.0, 0.3, 2.0)  # 0.57 m away
    assert detour_walked_since(rec, 5.0) == pytest.approx(0.57)
    assert ground_truth_reaction({0: rec}, 0, False, 5.0) is Reaction.AVOIDED
    # Begun before the robot chose the person and walked on as a straight oblique line: no
    # change of direction in the window.
    assert detour_walked_since(rec, 6.05) == pytest.approx(0.0, abs=1e-9)
    assert ground_truth_reaction({0: rec}, 0, False, 6.05) is Reaction.PASSED_BY
    # A second detour begun in the window counts from its own start.
    rec.behaviour_trace += _detour(9.0, 0.2, 2.0)
    assert detour_walked_since(rec, 6.05) == pytest.approx(0.38)


def test_a_partner_detour_takes_the_pair_along():
    me, partner = _record(0, 1), _record(1, 0)
    partner.decisions = [DecisionEvent(6.0, Decision.AVOID, "obstruction", detour_m=0.5)]
    me.behaviour_trace = _detour(6.0, 0.3, 2.0, following=True)
    assert ground_truth_reaction({0: me, 1: partner}, 0, False, 5.0) is Reaction.AVOIDED


def test_observing_needs_a_stand():
    rec = _record()
    rec.decisions = [DecisionEvent(6.0, Decision.OBSERVE, "offer")]
    # A watch cut short while still walking at 0.8 m/s: no visible reaction.
    rec.behaviour_trace = _steps("observe", 6.0, 7.5, 0.8)
    assert ground_truth_reaction({0: rec}, 0, False, 5.0) is Reaction.PASSED_BY
    # Standing (under 0.2 m/s) for 0.4 s is still no stop; for 0.6 s it is.
    rec.behaviour_trace += _steps("observe", 7.5, 7.9, 0.05)
    assert ground_truth_reaction({0: rec}, 0, False, 5.0) is Reaction.PASSED_BY
    rec.behaviour_trace += _steps("observe", 7.9, 8.2, 0.05)
    assert ground_truth_reaction({0: rec}, 0, False, 5.0) is Reaction.STOPPED_AND_OBSERVED


def test_receiving_on_the_move_or_standing():
    rec = _record()
    rec.decisions = [DecisionEvent(6.0, Decision.TAKE, "offer", take_mode=TakeMode.WALK)]
    rec.took_t = 9.0
    rec.behaviour_trace = _steps("reach_walk", 6.0, 9.0, 0.9)
    assert ground_truth_reaction({0: rec}, 0, True, 5.0) is Reaction.KEPT_WALKING
    # The same take, but the person ended up standing for a second before the hand met it.
    rec.behaviour_trace = _steps("reach_walk", 6.0, 8.0, 0.9) + _steps("reach_walk", 8.0, 9.0, 0.0)
    assert ground_truth_reaction({0: rec}, 0, True, 5.0) is Reaction.STOPPED_AND_RECEIVED
    rec.decisions = [DecisionEvent(6.0, Decision.TAKE, "offer", take_mode=TakeMode.STOP)]
    rec.behaviour_trace = _steps("stop_take", 6.0, 9.0, 0.4)  # met the flyer before standing
    assert ground_truth_reaction({0: rec}, 0, True, 5.0) is Reaction.KEPT_WALKING
    rec.decisions = [DecisionEvent(6.0, Decision.TAKE, "offer", take_mode=TakeMode.TURN_BACK)]
    assert ground_truth_reaction({0: rec}, 0, True, 5.0) is Reaction.TURNED_BACK


def test_a_reach_that_overshot_and_turned_round_is_turning_back():
    """Decided on the move, but the walker passed the flyer by and turned round for it: the
    take went on without a new decision, and the turn shows in how it was carried out."""
    rec = _record()
    rec.decisions = [DecisionEvent(6.0, Decision.TAKE, "offer", take_mode=TakeMode.WALK)]
    rec.took_t = 9.5
    rec.behaviour_trace = _steps("reach_walk", 6.0, 8.0, 0.9) + _steps("turn_back", 8.0, 9.5, 0.5)
    assert ground_truth_reaction({0: rec}, 0, True, 5.0) is Reaction.TURNED_BACK
    # A partner's turn copied by the pair is not this person's.
    rec.behaviour_trace = _steps("reach_walk", 6.0, 8.0, 0.9) + [
        _step(8.0 + 0.1 * k, "turn_back", 0.5, following=True) for k in range(15)
    ]
    assert ground_truth_reaction({0: rec}, 0, True, 5.0) is Reaction.KEPT_WALKING


@pytest.mark.parametrize("compiled", [False, True])
def test_counterfactual_without_robot_leaves_the_simulation_alone(compiled: bool) -> None:
    """ORCA without the robot differs from ORCA with it for a walker heading at it, and asking
    for the counterfactual does not change the next real step (with either ORCA)."""
    g = Geometry()

    def run(ask: bool) -> tuple[np.ndarray, np.ndarray | None]:
        loco = Locomotion(g, P.locomotion, compiled)
        agent = loco.add(np.array([-3.0, 0.0]), 0.22, 1.8)
        agents = np.array([agent])
        xy, vel, pref = np.array([[-3.0, 0.0]]), np.array([[1.3, 0.0]]), np.array([[1.3, 0.0]])
        loco.set_robot(np.array([0.0, 0.05]), np.array([-0.4, 0.0]), 0.3)
        with_robot = loco.step(agents, xy, vel, pref)
        alone = loco.without_robot(agents, xy, vel, np.array([0])) if ask else None
        nxt = loco.step(agents, xy + with_robot * 0.1, with_robot, pref)
        return np.concatenate([with_robot, nxt]), alone

    plain, _ = run(False)
    asked, alone = run(True)
    assert np.array_equal(plain, asked)
    assert alone is not None
    np.testing.assert_allclose(alone[0], [1.3, 0.0], atol=1e-5)  # nothing in the way
    assert abs(plain[0, 1]) > 0.05  # with the robot ahead, ORCA steers sideways
