"""ORCA locomotion: walls over a long flow, anticipation of a robot, radii at the handing
geometry, agent recycling and bitwise determinism."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handing_sim.core.geometry import Geometry
from handing_sim.pedestrians.crowd import Crowd
from handing_sim.pedestrians.flows import FlowConfig, Traits
from handing_sim.pedestrians.locomotion import Locomotion
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.pedestrians.percept import GiverAppearance

P = PedestrianParams()
G = Geometry()
FAR = np.array([1.0e4, 1.0e4])


def _inside_or_in_opening(xy: np.ndarray, g: Geometry) -> np.ndarray:
    hl, hw = g.length / 2, g.width / 2
    ok = (np.abs(xy[:, 0]) <= hl) & (np.abs(xy[:, 1]) <= hw)
    for op in g.openings:
        if op.wall in ("west", "east"):
            sx = -1 if op.wall == "west" else 1
            gap = (sx * xy[:, 0] > hl - 0.01) & (np.abs(xy[:, 1] - op.center) <= op.width / 2)
        else:
            sy = -1 if op.wall == "south" else 1
            gap = (sy * xy[:, 1] > hw - 0.01) & (np.abs(xy[:, 0] - op.center) <= op.width / 2)
        ok |= gap
    return ok


def test_walls_hold_over_ten_minutes_of_flow():
    # A busy flow (3x midday) and a standing robot in the hall, 10 simulated minutes.
    flow = FlowConfig(rate_midday=24.0)
    crowd = Crowd(G, flow, P, np.random.default_rng(3), 60, "midday")
    robot = np.array([0.0, 1.0])
    crossed = 0
    for k in range(6000):
        crowd.step(k * 0.1, None, robot, np.zeros(2))
        _, xy, _, _ = crowd.ground_truth()
        assert np.all(_inside_or_in_opening(xy, G)), f"someone left through a wall at step {k}"
        # Inside the hall nobody stands in the robot.
        if len(xy):
            assert np.min(np.linalg.norm(xy - robot, axis=1)) > 0.3
    crossed = sum(r.left_t is not None for r in crowd.log.values())
    assert crossed > 200


def _robot(t: float, xy: np.ndarray, v: np.ndarray) -> GiverAppearance:
    """A robot with its arm in, facing along its velocity (or -x), looking ahead."""
    yaw = float(np.arctan2(v[1], v[0])) if np.hypot(*v) > 0 else np.pi
    ahead = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    hand = np.array([xy[0] + 0.1 * ahead[0], xy[1] + 0.1 * ahead[1], 0.8])
    return GiverAppearance(
        t,
        xy.copy(),
        v.copy(),
        yaw,
        0.3,
        np.array([xy[0], xy[1], 1.1]),
        ahead,
        hand,
        hand,
        True,
        0.1,
        (),
        True,
    )


def _head_on(robot_speed: float) -> tuple[float, float]:
    """A walker on y = 0 toward +x meets a robot on its path driving at it at `robot_speed`
    (exactly head-on, where ORCA alone is symmetric). Returns (lateral deviation when the
    centre gap first reaches 2 m, minimum gap)."""
    crowd = Crowd(G, FlowConfig(), P, np.random.default_rng(0), 4, "midday")
    crowd.stop_arrivals()
    pid = crowd.add_person(
        0.0, np.array([-5.5, 0.0]), np.array([6.5, 0.0]), Traits(1.7, 1.3, 0, 0, 0)
    )
    robot = np.array([4.0, 0.0])
    v = np.array([-robot_speed, 0.0])
    dev_at_2m, min_gap = None, np.inf
    for k in range(150):
        crowd.step(k * 0.1, _robot(k * 0.1, robot, v), robot, v)
        ids, xy, _, _ = crowd.ground_truth()
        if pid not in ids:
            break
        q = xy[list(ids).index(pid)]
        gap = float(np.linalg.norm(q - robot))
        min_gap = min(min_gap, gap)
        if dev_at_2m is None and gap <= 2.0:
            dev_at_2m = abs(float(q[1]))
        robot = robot + v * 0.1
    return dev_at_2m, min_gap


@pytest.mark.parametrize("robot_speed", [0.7, 0.0])
def test_anticipates_a_robot_on_its_path(robot_speed):
    dev, min_gap = _head_on(robot_speed)
    assert dev is not None and dev >= 0.3
    # Body radius 0.22 m + robot 0.3 m: never touching.
    assert min_gap > 0.3 + 0.13 * 1.7


def test_standing_robot_beside_the_path_makes_nobody_swerve():
    crowd = Crowd(G, FlowConfig(), P, np.random.default_rng(0), 4, "midday")
    crowd.stop_arrivals()
    pid = crowd.add_person(
        0.0, np.array([-5.5, 0.0]), np.array([6.5, 0.0]), Traits(1.7, 1.3, 0, 0, 0)
    )
    robot = np.array([0.0, 0.7])  # the handing position: 0.7 m beside the path (eq. 1)
    lateral = []
    for k in range(100):
        crowd.step(k * 0.1, None, robot, np.zeros(2))
        ids, xy, _, _ = crowd.ground_truth()
        if pid not in ids:
            break
        lateral.append(abs(xy[list(ids).index(pid), 1]))
    assert max(lateral) < 0.1


def test_robot_radius_inflated_only_while_closing():
    loco = Locomotion(G, P.locomotion)
    people = np.array([[0.0, 0.0]])
    loco.set_robot(np.array([3.0, 0.7]), np.array([-0.5, 0.0]), 0.3)
    assert loco.robot_radius_for(people) == pytest.approx(0.5)
    loco.set_robot(np.array([3.0, 0.7]), np.zeros(2), 0.3)
    assert loco.robot_radius_for(people) == pytest.approx(0.3)
    loco.set_robot(np.array([3.0, 0.7]), np.array([0.5, 0.0]), 0.3)
    assert loco.robot_radius_for(people) == pytest.approx(0.3)


def _radius_by_arrays(loco: Locomotion, people_xy: np.ndarray) -> float:
    """`robot_radius_for` as the arrays compute it (numpy's hypot and matmul)."""
    p = loco.params
    if np.hypot(*loco.robot_vel) * (1.0 + 1e-9) < p.robot_toward_speed.value:
        return loco.robot_base_radius
    d = people_xy - loco.robot_xy
    dist = np.hypot(d[:, 0], d[:, 1])
    near = (dist > 1e-6) & (dist <= p.neighbor_dist.value)
    if not near.any():
        return loco.robot_base_radius
    toward = (d[near] @ loco.robot_vel) / dist[near]
    inflated = np.max(toward) > p.robot_toward_speed.value
    return loco.robot_base_radius + (p.robot_inflation.value if inflated else 0.0)


@settings(max_examples=300, deadline=None)
@given(
    n=st.integers(1, 20),
    seed=st.integers(0, 2**31 - 1),
    speed=st.sampled_from([0.0, 0.2, 0.25, 0.3, 0.5, 0.7]),
    on_bounds=st.booleans(),
)
def test_robot_radius_of_a_few_people_is_the_arrays(
    n: int, seed: int, speed: float, on_bounds: bool
) -> None:
    """The plain-float test for a few people decides as the arrays do, on random crowds and on
    people placed exactly at the neighbour range or closed on at exactly the threshold."""
    rng = np.random.default_rng(seed)
    loco = Locomotion(G, P.locomotion)
    heading = rng.uniform(-np.pi, np.pi)
    vel = speed * np.array([np.cos(heading), np.sin(heading)])
    robot = rng.uniform(-3, 3, 2)
    loco.set_robot(robot, vel, 0.3)
    people = robot + rng.uniform(-8, 8, (n, 2))
    if on_bounds:
        reach, threshold = P.locomotion.neighbor_dist.value, P.locomotion.robot_toward_speed.value
        angles = rng.uniform(-np.pi, np.pi, n)
        people = robot + reach * np.c_[np.cos(angles), np.sin(angles)]
        if speed > 0:  # closed on at the threshold: the angle whose cosine is threshold/speed
            c = min(threshold / speed, 1.0)
            a = heading + np.arccos(c)
            people[0] = robot + 0.5 * reach * np.array([np.cos(a), np.sin(a)])
    assert loco.robot_radius_for(people) == _radius_by_arrays(loco, people)


def test_agents_are_recycled():
    loco = Locomotion(G, P.locomotion)
    a = loco.add(np.zeros(2), 0.2, 1.5)
    loco.remove(a)
    assert loco.add(np.ones(2), 0.2, 1.5) == a


def _trajectory(seed: int) -> np.ndarray:
    crowd = Crowd(G, FlowConfig(), P, np.random.default_rng(seed), 30, "midday")
    crowd.populate(0.0, 12)
    out = []
    for k in range(300):
        crowd.step(k * 0.1, None, np.array([0.0, 1.0]), np.array([0.1, 0.0]))
        ids, xy, _, _ = crowd.ground_truth()
        out.append(np.concatenate([ids.astype(float), xy.ravel()]))
    return np.concatenate(out)


def test_same_seed_bitwise_identical():
    a, b = _trajectory(11), _trajectory(11)
    assert a.shape == b.shape and np.array_equal(a, b)
    assert not np.array_equal(a[: min(len(a), 500)], _trajectory(12)[: min(len(a), 500)])


def _tied_steps(loco: Locomotion, agents: np.ndarray, seed: int, renew: bool) -> int:
    """Steps (of 30) in which a copy of `loco` chose other velocities than `loco` itself, for
    people on a 0.5 m grid (so that many neighbours tie at exactly equal distances) who swap
    places between steps (so that RVO2's k-d tree reorders its agents)."""
    rng = np.random.default_rng(seed)
    grid = np.array([[x, y] for x in np.arange(-2.0, 2.0, 0.5) for y in np.arange(-1.0, 1.5, 0.5)])
    apart = 0
    for _ in range(30):
        xy = grid[rng.permutation(len(grid))]
        vel, pref = rng.normal(size=(2, len(grid), 2)) * np.array([0.3, 0.5])[:, None, None]
        if renew:
            loco.renew()
        twin = copy.deepcopy(loco)
        apart += not np.array_equal(
            loco.step(agents, xy, vel, pref), twin.step(agents, xy, vel, pref)
        )
    return apart


def test_a_renewed_simulator_steps_as_its_copy_through_ties():
    # A trial renews its crowd at the end of its prefix (TrialSession.start) so that the
    # condition that ran the prefix and the one that copied it step alike; without the renewal
    # RVO2's reordered k-d tree decides ties between equally distant neighbours otherwise.
    loco = Locomotion(Geometry(), PedestrianParams().locomotion)
    agents = np.array([loco.add(np.zeros(2), 0.22, 1.5) for _ in range(40)])
    loco.set_robot(np.array([-9.0, -9.0]), np.zeros(2), 0.3)
    assert _tied_steps(loco, agents, seed=1, renew=True) == 0
    assert _tied_steps(loco, agents, seed=1, renew=False) > 0  # the ties the renewal settles
