"""Frontal baselines (docs/model.md 3): `frontal` meets the target head-on on its predicted path
and stops 1.2 m ahead of it, facing it; `frontal_pursuit` drives straight at the target's
latest tracked position. Both stop at 1.2 m and start the arm 0.5 m before the stop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _scripted_tracker import Walker, run_in_world, run_kinematic

from handing_sim.control import make_controller

HOME = (2.5, -2.0, math.pi)
# Walks along y = -0.5 in +x at 0.8 m/s: the robot starts 1.5 m off that path, ahead of them.
WALKER = Walker(1, (-5.8, -0.5), (0.8, 0.0), 1.65)
# For the head-on meeting the robot starts 10.3 m ahead of the walker: from 1.5 m aside, facing
# them, it needs two quarter turns and the leg between at 45 deg/s and 0.7 m/s (paper IV-A)
# before the walker is within 1.2 m. From HOME, once the real tracker's track has settled
# (about 1.5 s) no such point is left and the robot would pursue.
FAR_HOME = (4.5, -2.0, math.pi)


def first_rest(c, log) -> int:
    """Index of the tick at which the base came to rest for good after driving (a pause to
    turn in place on the way does not count), judged while the walker is still more than
    0.9 m away: scripted walkers ignore the robot and push it aside when they reach it."""
    near = [k for k, p in enumerate(log.people) if np.linalg.norm(p[0] - log.pose[k][:2]) < 0.9]
    speeds = np.array([tw[0] for tw in log.twist])[: near[0] if near else len(log.t)]
    moving = np.flatnonzero(np.abs(speeds) >= 0.03)
    assert moving.size and speeds.max() > 0.3, "the base never drove"
    k = int(moving[-1]) + 1
    assert k < len(speeds), "the base was still moving when the walker reached it"
    return k


def stop_and_arm_distances(c, log) -> tuple[float, float]:
    """(true distance to the target when the base first came to rest after driving,
    true distance when the arm started)."""
    k = first_rest(c, log)
    d_stop = float(np.linalg.norm(log.people[k][0] - log.pose[k][:2]))
    j = log.t.index(c.timeline.t_armstart)
    d_arm = float(np.linalg.norm(log.people[j][0] - log.pose[j][:2]))
    return d_stop, d_arm


def meeting_geometry(log, k: int, walker: Walker) -> tuple[float, float, float]:
    """At tick k: (robot's distance from the walker's path, how far ahead of the walker along
    their motion the robot is, the robot's heading error to the walker in degrees)."""
    u = np.asarray(walker.velocity) / np.linalg.norm(walker.velocity)
    normal = np.array([-u[1], u[0]])
    rel = log.pose[k][:2] - log.people[k][0]
    to_person = -rel
    err = math.remainder(math.atan2(to_person[1], to_person[0]) - log.pose[k][2], 2 * math.pi)
    return abs(float(rel @ normal)), float(rel @ u), abs(math.degrees(err))


def assert_met_head_on(c, log, walker: Walker) -> None:
    k = first_rest(c, log)
    off_path, ahead, err_deg = meeting_geometry(log, k, walker)
    assert off_path < 0.15, f"{off_path:.2f} m off the walker's path"
    assert ahead == pytest.approx(1.2, abs=0.1)
    assert err_deg < 15.0, f"heading error {err_deg:.1f} deg"


def test_frontal_uses_the_decider_and_has_no_side():
    for name in ("frontal", "frontal_pursuit"):
        c = make_controller(name)
        log = run_kinematic(c, [WALKER], HOME, 15.0)
        tl = c.timeline
        assert c.name == name
        assert tl.plans and tl.plans[0][1] == 1  # the decider chose the person
        assert tl.side is None and tl.g_ready is None
        assert tl.end_reason == "passed"
        assert max(tw[0] for tw in log.twist) >= 0.65  # full speed


@pytest.mark.parametrize("name", ["frontal", "frontal_pursuit"])
def test_kinematic_frontal_stops_at_1_2_m_and_arms_0_5_m_before(name):
    c = make_controller(name)
    log = run_kinematic(c, [WALKER], HOME, 15.0)
    d_stop, d_arm = stop_and_arm_distances(c, log)
    assert d_stop == pytest.approx(1.2, abs=0.1)
    assert d_arm == pytest.approx(1.7, abs=0.15)


def test_kinematic_frontal_ends_on_the_path_facing_the_walker():
    c = make_controller("frontal")
    log = run_kinematic(c, [WALKER], FAR_HOME, 15.0)
    assert_met_head_on(c, log, WALKER)


def test_pursuit_ends_beside_the_path_not_in_front():
    # The earlier reading chases the walker's current position, so it arrives at an angle from
    # the side it started on: well off the path (what the corrected reading fixes).
    c = make_controller("frontal_pursuit")
    log = run_kinematic(c, [WALKER], HOME, 15.0)
    off_path, _, _ = meeting_geometry(log, first_rest(c, log), WALKER)
    assert off_path > 0.4


# A grid, not random examples: random ones fell inside a defect, since mended (the carrot near
# the walker, docs/testing.md), in about one run in six (2 of 12 hypothesis seeds), so the
# suite's verdict was a lottery. Its three cells (0.625 m/s, 1 m to the right) are in the grid.
_HEAD_ON = [
    (speed, offset, lane)
    # Up to 0.85 m/s: the robot comes to rest when the gap left is under what the walker closes
    # in one 100 ms control period, so the rest distance is 1.2 m plus up to 0.1 * speed; for
    # faster walkers that alone approaches the 0.1 m tolerance (docs/paper_readings.md)
    for speed in (0.6, 0.625, 0.65, 0.7, 0.75, 0.8, 0.85)
    for offset in (-1.5, -1.0, 1.0, 1.5)
    for lane in (-1.0, 0.0, 1.0)
]


@pytest.mark.parametrize(("speed", "offset", "lane"), _HEAD_ON)
def test_kinematic_frontal_meets_straight_walkers_head_on(speed, offset, lane):
    # A walker on y = lane at constant speed from the hall's west end; the robot stands
    # `offset` m beside that path, 10.3 m ahead of them, facing back along it (hall 12 x 8 m).
    walker = Walker(1, (-5.8, lane), (speed, 0.0), 1.65)
    c = make_controller("frontal")
    log = run_kinematic(c, [walker], (4.5, lane + offset, math.pi), 15.0)
    assert_met_head_on(c, log, walker)


def test_mujoco_frontal_ends_on_the_path_facing_the_walker_at_1_2_m():
    # Closed loop through the real tracker (noise, dropouts) and the MuJoCo base.
    pytest.importorskip("handing_sim.sim.world")
    c = make_controller("frontal")
    log = run_in_world(c, [WALKER], FAR_HOME, 15.0, seed=2)
    assert_met_head_on(c, log, WALKER)
    d_stop, d_arm = stop_and_arm_distances(c, log)
    assert d_stop == pytest.approx(1.2, abs=0.1)
    assert d_arm == pytest.approx(1.7, abs=0.15)


def test_mujoco_frontal_pursuit_stops_at_1_2_m_and_arms_0_5_m_before():
    pytest.importorskip("handing_sim.sim.world")
    c = make_controller("frontal_pursuit")
    log = run_in_world(c, [WALKER], HOME, 15.0, seed=2)
    d_stop, d_arm = stop_and_arm_distances(c, log)
    assert d_stop == pytest.approx(1.2, abs=0.1)
    assert d_arm == pytest.approx(1.7, abs=0.15)
    # facing the target when stopped: it drove straight at it
    _, _, err_deg = meeting_geometry(log, first_rest(c, log), WALKER)
    assert err_deg < 15.0


def _aim_at(track_xy, velocity, robot_pose) -> tuple[np.ndarray, object]:
    from handing_sim.core.geometry import Geometry
    from handing_sim.core.tracks import Track
    from handing_sim.robot.command import RobotState

    c = make_controller("frontal")
    c.reset(Geometry(), np.asarray(robot_pose, float), np.random.default_rng(0))
    track = Track(1, np.asarray(track_xy, float), np.asarray(velocity, float), 1.65, 0.0, 2.0)
    state = RobotState(0.0, np.asarray(robot_pose, float), np.zeros(2), 0.0, 0.9, True)
    return c._aim(state, track, track.position), c


@pytest.mark.parametrize(
    ("velocity", "robot"),
    [
        ((0.0, 0.0), (3.0, -1.5, math.pi)),  # standing
        ((0.1, 0.05), (3.0, -1.5, math.pi)),  # swaying: below the slowest known direction
        ((-1.0, 0.0), (3.0, -1.5, math.pi)),  # walking away from the robot
        ((2.0, 0.0), (3.0, -3.0, math.pi / 2)),  # too fast to be met ahead in the hall
    ],
)
def test_frontal_without_a_reachable_path_point_heads_at_the_target(velocity, robot):
    aim, c = _aim_at((-1.0, 0.0), velocity, robot)
    assert c.meeting is None
    assert np.allclose(aim, (-1.0, 0.0))


def test_frontal_heads_for_a_point_of_the_path_ahead_of_the_target():
    # 0.6 m/s from x = -5: the first reachable point is near x = 0.5 (hand-estimated at the
    # paper's EstimatedTime x 1.2); none at all from x = -1 to 0.
    aim, c = _aim_at((-5.0, 0.0), (0.6, 0.0), (3.0, -1.5, math.pi))
    assert c.meeting is not None and np.allclose(aim, c.meeting)
    assert abs(aim[1]) < 1e-9 and 0.0 < aim[0] < 1.0  # on the path, ahead of the target


@pytest.mark.parametrize("tilt_deg", [-3.0, 0.0, 2.2])
def test_frontal_on_the_path_near_the_target_heads_at_the_target(tilt_deg):
    # The robot on the path (x axis) 2.15 m ahead of a walker at the origin, the track's
    # direction tilted by `tilt_deg`: the carrot, 0.5 m ahead of the robot, would lie 1.65 m
    # from the walker, within the arm's start distance (1.2 + 0.5 m), so the robot heads at the
    # tracked position itself, whatever the tilt.
    a = math.radians(tilt_deg)
    velocity = (0.625 * math.cos(a), 0.625 * math.sin(a))
    aim, c = _aim_at((0.0, 0.0), velocity, (2.15, 0.0, math.pi))
    assert c._on_path
    assert np.allclose(aim, (0.0, 0.0))


def test_frontal_on_the_path_farther_out_heads_for_the_carrot():
    # 4 m ahead of the walker, on a path tilted 2 deg: the carrot 0.5 m ahead of the robot on
    # the tracked line, 3.5 m from the walker (by hand: 3.5 * (cos 2 deg, sin 2 deg)).
    a = math.radians(2.0)
    aim, c = _aim_at((0.0, 0.0), (0.625 * math.cos(a), 0.625 * math.sin(a)), (4.0, 0.0, math.pi))
    assert c._on_path
    along = 4.0 * math.cos(a)  # the robot's distance ahead of the walker along the line
    assert np.allclose(aim, (along - 0.5) * np.array([math.cos(a), math.sin(a)]))
