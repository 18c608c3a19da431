"""The reaction coder on synthetic trajectories, one per category, with borderline cases."""

import numpy as np
import pytest

from handing_sim.analysis import coding
from handing_sim.analysis.coding import (
    AVOID_SHIFT,
    FRONT_RANGE,
    SPEED_CHANGE,
    STOP_DWELL,
    STOP_SPEED,
    Observation,
)
from handing_sim.core.reactions import Reaction

DT = 0.1
ROBOT = np.array([0.0, 0.7])  # robot stands 0.7 m left of a walking line along +x through y=0


def walk(segments, start=(-8.0, 0.0)):
    """Piecewise-constant velocities [(duration, vx, vy), ...] -> (t, xy) at 10 Hz."""
    xy = [np.array(start, dtype=float)]
    for duration, vx, vy in segments:
        for _ in range(round(duration / DT)):
            xy.append(xy[-1] + DT * np.array([vx, vy]))
    xy = np.array(xy)
    return np.arange(len(xy)) * DT, xy


def observe(t, xy, handover=None, robot=ROBOT, arm_from=None):
    """The video of a walk past a standing robot whose arm extends from `arm_from` s on (by
    default from 1 s before the handover; never when there is none)."""
    if arm_from is None and handover is not None:
        arm_from = handover - 1.0
    arm = np.zeros(len(t)) if arm_from is None else np.clip((t - arm_from) / 1.0, 0.0, 1.0)
    return Observation(
        t=t,
        target_xy=xy,
        robot_xy=np.tile(robot, (len(t), 1)),
        arm_extension=arm,
        t_start=0.0,
        t_handover=handover,
    )


def test_passed_by_straight_walk():
    t, xy = walk([(12.0, 1.3, 0.0)])
    assert coding.code(observe(t, xy)).reaction is Reaction.PASSED_BY


def test_kept_walking_receives_without_stopping():
    t, xy = walk([(12.0, 1.3, 0.0)])
    assert coding.code(observe(t, xy, handover=6.0)).reaction is Reaction.KEPT_WALKING


def test_avoided_shifts_away_from_the_robot():
    # 0.4 m to the right (away from the robot on the left) while approaching.
    t, xy = walk([(3.0, 1.3, 0.0), (2.0, 1.25, -0.2), (5.0, 1.3, 0.0)])
    coded = coding.code(observe(t, xy))
    assert coded.reaction is Reaction.AVOIDED
    assert coded.avoid_shift_m == pytest.approx(0.4, abs=0.05)


def test_shift_just_below_threshold_is_passing_by():
    shift = AVOID_SHIFT - 0.05
    t, xy = walk([(3.0, 1.3, 0.0), (2.0, 1.25, -shift / 2), (5.0, 1.3, 0.0)])
    assert coding.code(observe(t, xy)).reaction is Reaction.PASSED_BY


def test_shift_toward_the_robot_is_not_avoiding():
    t, xy = walk([(3.0, 1.3, 0.0), (2.0, 1.25, 0.2), (5.0, 1.3, 0.0)])
    assert coding.code(observe(t, xy)).reaction is Reaction.PASSED_BY


def test_turning_around_and_walking_away_is_avoiding():
    t, xy = walk([(3.0, 1.3, 0.0), (4.0, -1.3, 0.0)])
    assert coding.code(observe(t, xy)).reaction is Reaction.AVOIDED


def test_a_small_step_back_while_giving_way_is_not_a_reversal():
    # Slowing near the robot and shuffling 0.1 m back for 0.3 s before walking on.
    t, xy = walk([(4.0, 1.3, 0.0), (0.6, 0.3, 0.0), (0.3, -0.33, 0.0), (5.0, 1.3, 0.0)])
    coded = coding.code(observe(t, xy, robot=np.array([0.0, 1.5])))
    assert coded.reaction is Reaction.PASSED_BY
    assert coded.turn_rad < coding.REVERSAL


def test_walking_back_a_step_is_a_reversal():
    # The same, but walking back 0.5 m (1.5 s at 0.35 m/s): the walking direction reversed.
    t, xy = walk([(4.0, 1.3, 0.0), (0.6, 0.3, 0.0), (1.5, -0.35, 0.0), (5.0, 1.3, 0.0)])
    coded = coding.code(observe(t, xy, robot=np.array([0.0, 1.5])))
    assert coded.turn_rad > coding.REVERSAL
    assert coded.reaction is Reaction.AVOIDED


def test_a_detour_begun_in_the_first_second_is_measured_from_the_line_before_it():
    # Giving way 0.35 m from 0.6 s after the robot picked the person: the walking line is the
    # first half second's, so the whole shift counts (a line judged over the first second
    # would lean 0.07 m into the detour and leave 0.28 m, under the threshold).
    t, xy = walk([(0.6, 1.3, 0.0), (2.0, 1.3, -0.175), (7.0, 1.3, 0.0)])
    coded = coding.code(observe(t, xy))
    assert coded.avoid_shift_m == pytest.approx(0.35, abs=0.02)
    assert coded.reaction is Reaction.AVOIDED


def test_turning_round_toward_the_robot_is_not_avoiding_it():
    # A taker who walked past the robot, reached too late and turned back toward it without
    # getting the flyer, and stood there: a reversal, but toward the robot, not out of its way.
    t, xy = walk([(8.5, 1.0, 0.0), (1.5, -0.4, 0.0), (3.0, 0.0, 0.0)])
    coded = coding.code(observe(t, xy, arm_from=7.0))
    assert coded.turn_rad > coding.REVERSAL
    assert coded.reaction is Reaction.STOPPED_AND_OBSERVED


def test_stopped_and_received():
    t, xy = walk([(5.0, 1.3, 0.0), (2.0, 0.0, 0.0), (4.0, 1.3, 0.0)])
    assert coding.code(observe(t, xy, handover=6.5)).reaction is Reaction.STOPPED_AND_RECEIVED


def test_slowing_not_enough_to_stop_is_kept_walking():
    t, xy = walk([(5.0, 1.3, 0.0), (2.0, STOP_SPEED + 0.1, 0.0), (4.0, 1.3, 0.0)])
    assert coding.code(observe(t, xy, handover=6.5)).reaction is Reaction.KEPT_WALKING


def test_a_stop_shorter_than_the_dwell_does_not_count():
    t, xy = walk([(5.0, 1.3, 0.0), (STOP_DWELL - 0.2, 0.0, 0.0), (5.0, 1.3, 0.0)])
    assert coding.code(observe(t, xy, handover=6.0)).reaction is Reaction.KEPT_WALKING


def test_turned_back_after_avoiding():
    # Shift 0.5 m away, then come back 0.5 m toward the robot when its arm extends (from
    # 4.5 s) and take the flyer.
    t, xy = walk([(3.0, 1.3, 0.0), (1.5, 1.0, -0.33), (1.5, 0.6, 0.33), (3.0, 1.3, 0.0)])
    coded = coding.code(observe(t, xy, handover=6.2, arm_from=4.5))
    assert coded.reaction is Reaction.TURNED_BACK and coded.fits


def test_coming_back_before_the_arm_extends_is_not_turning_back():
    # The same come-back, over by 6 s, with the arm extending only from 6.5 s: the person did
    # not turn back "when it extended arm"; received walking on, they kept walking.
    t, xy = walk([(3.0, 1.3, 0.0), (1.5, 1.0, -0.33), (1.5, 0.6, 0.33), (3.0, 1.3, 0.0)])
    coded = coding.code(observe(t, xy, handover=7.5, arm_from=6.5))
    assert coded.reaction is Reaction.KEPT_WALKING
    assert coded.return_shift_m == pytest.approx(0.0, abs=1e-9)


def test_a_stop_far_from_the_robot_before_receiving_is_not_stopping_in_front_of_it():
    # Stops 5 m from the robot (beyond the 3.6 m of "in front of the robot"), then walks up
    # and takes the flyer on the move within 3 s: kept walking, but not cleanly (it stopped).
    t, xy = walk([(2.3, 1.3, 0.0), (1.0, 0.0, 0.0), (3.0, 1.3, 0.0)], start=(-8.0, 0.0))
    stop_xy = xy[round(2.8 / DT)]
    assert np.linalg.norm(stop_xy - ROBOT) > FRONT_RANGE
    coded = coding.code(observe(t, xy, handover=5.5))
    assert coded.reaction is Reaction.KEPT_WALKING and not coded.fits


def test_a_straight_walk_past_fits_passed_by_cleanly():
    coded = coding.code(observe(*walk([(12.0, 1.3, 0.0)])))
    assert coded.reaction is Reaction.PASSED_BY and coded.fits
    assert coded.slowdown == pytest.approx(0.0, abs=0.02)


def test_slowing_without_stopping_or_turning_is_passed_by_not_cleanly():
    # 1.3 -> 0.7 m/s for 2 s near the robot, then on: a change of speed the definition of
    # "passed by" excludes, but neither a stop nor a change of direction.
    t, xy = walk([(4.0, 1.3, 0.0), (2.0, 0.7, 0.0), (5.0, 1.3, 0.0)])
    coded = coding.code(observe(t, xy))
    assert coded.reaction is Reaction.PASSED_BY and not coded.fits
    assert coded.slowdown > SPEED_CHANGE


def test_a_slowing_within_the_threshold_is_still_a_clean_pass():
    slow = 1.3 * (1.0 - SPEED_CHANGE / 2)
    t, xy = walk([(4.0, 1.3, 0.0), (2.0, slow, 0.0), (5.0, 1.3, 0.0)])
    coded = coding.code(observe(t, xy))
    assert coded.reaction is Reaction.PASSED_BY and coded.fits


def test_stopped_and_observed_near_the_robot():
    t, xy = walk([(5.0, 1.3, 0.0), (3.0, 0.0, 0.0), (5.0, 1.3, 0.0)])
    # offered while they stood: the definition's "when the robot ... handed the flyer"
    coded = coding.code(observe(t, xy, arm_from=6.0))
    assert coded.reaction is Reaction.STOPPED_AND_OBSERVED and coded.fits
    # never offered: still stopping to look, but not cleanly
    coded = coding.code(observe(t, xy))
    assert coded.reaction is Reaction.STOPPED_AND_OBSERVED and not coded.fits


def test_a_stop_far_from_the_robot_is_not_observing_it():
    # Stops 7.5 m away from the robot (beyond the 5 m observing range), then walks on.
    t, xy = walk([(0.5, 1.0, 0.0), (3.0, 0.0, 0.0), (12.0, 1.3, 0.0)], start=(-8.0, 0.0))
    assert coding.code(observe(t, xy)).reaction is Reaction.PASSED_BY


def test_turn_after_passing_the_robot_is_not_a_reaction():
    # Walks straight past the robot, then turns 90 deg to a shop door 3 m later.
    t, xy = walk([(8.5, 1.3, 0.0), (3.0, 0.0, -1.3)])
    assert coding.code(observe(t, xy)).reaction is Reaction.PASSED_BY


def test_missing_samples_are_ignored():
    t, xy = walk([(12.0, 1.3, 0.0)])
    xy[:20] = np.nan
    assert coding.code(observe(t, xy)).reaction is Reaction.PASSED_BY


def test_a_trial_records_the_coders_slowdown_and_fit():
    # The record carries what the coder measured, as the coder measures it on the saved track.
    from handing_sim.analysis.recording import observation
    from handing_sim.sim import scenario
    from handing_sim.sim.trial import run_trial

    rec, arrays = run_trial(scenario.load().scenario, "frontal", 2, 11)
    assert rec["status"] == "ok" and rec["target_person"] is not None
    received = rec["t_handover"] is not None and not rec["received_by_other"]
    obs = observation(
        arrays,
        rec["target_person"],
        rec["t_gazestart"] or 0.0,
        rec["t_handover"] if received else None,
    )
    result = coding.code(obs)
    assert rec["coder"]["slowdown"] == round(result.slowdown, 3)
    assert rec["coder"]["fits"] is result.fits
    assert rec["reaction"] == result.reaction.value
