"""The compiled ORCA (`handing_sim.pedestrians.orca`) against RVO2 itself (through pyrvo): RVO2's
own examples (Circle, Blocks, Roadmap) and random scenes with walls, convex and non-convex
polygons and crossing segments (which RVO2's obstacle tree splits), compared bit for bit in
every agent's position and velocity after every step; the obstacles as RVO2 splits them; a
subset's velocities against a whole step's; copies and the tree's agent order."""

from __future__ import annotations

import copy
import heapq
import math
import random

import numpy as np
import pyrvo
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handing_sim.core.geometry import Geometry
from handing_sim.pedestrians import orca
from handing_sim.pedestrians.locomotion import Locomotion
from handing_sim.pedestrians.params import PedestrianParams

BLOCKS = [
    [(-10.0, 40.0), (-40.0, 40.0), (-40.0, 10.0), (-10.0, 10.0)],
    [(10.0, 40.0), (10.0, 10.0), (40.0, 10.0), (40.0, 40.0)],
    [(10.0, -40.0), (40.0, -40.0), (40.0, -10.0), (10.0, -10.0)],
    [(-10.0, -40.0), (-10.0, -10.0), (-40.0, -10.0), (-40.0, -40.0)],
]


def _pair(settings_: tuple, polygons: list) -> tuple:
    """The same simulator twice: RVO2's (obstacles processed) and ours."""
    theirs = pyrvo.RVOSimulator(*settings_)
    for p in polygons:
        theirs.add_obstacle(p)
    theirs.process_obstacles()
    ours = orca.Simulator(*settings_, orca.Obstacles(polygons))
    return theirs, ours


def _state(sim: pyrvo.RVOSimulator) -> np.ndarray:
    n = sim.get_num_agents()
    rows = [
        sim.get_agent_position(a).to_tuple() + sim.get_agent_velocity(a).to_tuple()
        for a in range(n)
    ]
    return np.array(rows, dtype=np.float32).reshape(n, 4)


def _assert_same(theirs: pyrvo.RVOSimulator, ours: orca.Simulator, step: int) -> None:
    expected = _state(theirs)
    got = ours.agents[:, orca.PX : orca.VY + 1]
    differ = np.flatnonzero((expected != got).any(axis=1))
    assert len(differ) == 0, (
        f"step {step}: agents {differ[:8].tolist()} differ, e.g. RVO2 {expected[differ[0]]} "
        f"against {got[differ[0]]}"
    )


def _step_both(theirs: pyrvo.RVOSimulator, ours: orca.Simulator, step: int) -> None:
    """One step of each, then every agent compared."""
    theirs.do_step()
    ours.step()
    _assert_same(theirs, ours, step)


def _toward(goal: tuple[float, float], pos: tuple[float, float]) -> tuple[float, float]:
    gx, gy = goal[0] - pos[0], goal[1] - pos[1]
    if gx * gx + gy * gy > 1.0:
        norm = math.sqrt(gx * gx + gy * gy)
        gx, gy = gx / norm, gy / norm
    return gx, gy


def _set_pref(theirs: pyrvo.RVOSimulator, ours: orca.Simulator, a: int, pref: tuple) -> None:
    theirs.set_agent_pref_velocity(a, pref)
    ours.agents[a, orca.PREF_X], ours.agents[a, orca.PREF_Y] = pref


def _four_groups(theirs: pyrvo.RVOSimulator, ours: orca.Simulator) -> list[int]:
    """Blocks' and Roadmap's agents: four 5 x 5 grids at the corners; each one's goal corner."""
    goals = []
    for i in range(5):
        for j in range(5):
            for x, y, goal in (
                (55.0 + i * 10.0, 55.0 + j * 10.0, 0),
                (-55.0 - i * 10.0, 55.0 + j * 10.0, 1),
                (55.0 + i * 10.0, -55.0 - j * 10.0, 2),
                (-55.0 - i * 10.0, -55.0 - j * 10.0, 3),
            ):
                assert theirs.add_agent((x, y)) == ours.add_agent((x, y))
                goals.append(goal)
    return goals


def test_circle_example():
    # RVO2's Circle.cc: 250 agents on a circle of radius 200 m, each heading for the antipode;
    # a symmetric scene, full of neighbours at exactly equal distances.
    settings_ = (0.25, 15.0, 10, 10.0, 10.0, 1.5, 2.0)
    theirs, ours = _pair(settings_, [])
    n = 250
    goals = []
    for i in range(n):
        x, y = 200.0 * math.cos(i * 2.0 * math.pi / n), 200.0 * math.sin(i * 2.0 * math.pi / n)
        theirs.add_agent((x, y))
        ours.add_agent((x, y))
        goals.append((-x, -y))
    for step in range(160):
        for a in range(n):
            _set_pref(theirs, ours, a, _toward(goals[a], theirs.get_agent_position(a).to_tuple()))
        _step_both(theirs, ours, step)


def test_blocks_example():
    # RVO2's Blocks.cc: 100 agents in four groups crossing between four square blocks, each
    # preferred velocity perturbed by up to 1e-4 m/s.
    rnd = random.Random(1)
    theirs, ours = _pair((0.25, 15.0, 10, 5.0, 5.0, 2.0, 2.0), BLOCKS)
    goals = _four_groups(theirs, ours)
    corners = [(-75.0, -75.0), (75.0, -75.0), (-75.0, 75.0), (75.0, 75.0)]
    for step in range(250):
        for a, goal in enumerate(goals):
            gx, gy = _toward(corners[goal], theirs.get_agent_position(a).to_tuple())
            angle, dist = rnd.random() * 2.0 * math.pi, rnd.random() * 1e-4
            _set_pref(theirs, ours, a, (gx + math.cos(angle) * dist, gy + math.sin(angle) * dist))
        _step_both(theirs, ours, step)


def test_roadmap_example():
    # RVO2's Roadmap.cc: Blocks' scene with agents steered along a roadmap around the blocks
    # (shortest paths over the vertices that see each other, through RVO2's visibility
    # query), so that they walk close along the blocks' walls and corners.
    rnd = random.Random(2)
    theirs, ours = _pair((0.25, 15.0, 10, 5.0, 5.0, 2.0, 2.0), BLOCKS)
    roadmap = [(-75.0, -75.0), (75.0, -75.0), (-75.0, 75.0), (75.0, 75.0)]
    roadmap += [(x, y) for x in (-42.0, -8.0, 8.0, 42.0) for y in (-42.0, -8.0, 8.0, 42.0)]
    goals = _four_groups(theirs, ours)
    radius = theirs.get_agent_radius(0)
    near = [
        [j for j, q in enumerate(roadmap) if theirs.query_visibility(p, q, radius)] for p in roadmap
    ]
    to_goal = []
    for g in range(4):
        dist = [math.inf] * len(roadmap)
        dist[g] = 0.0
        queue = [(0.0, g)]
        while queue:
            d, u = heapq.heappop(queue)
            if d != dist[u]:
                continue
            for v in near[u]:
                w = d + math.dist(roadmap[u], roadmap[v])
                if w < dist[v]:
                    dist[v] = w
                    heapq.heappush(queue, (w, v))
        to_goal.append(dist)
    for step in range(220):
        for a, goal in enumerate(goals):
            pos = theirs.get_agent_position(a).to_tuple()
            best, target = math.inf, None
            for j, q in enumerate(roadmap):
                d = math.dist(q, pos) + to_goal[goal][j]
                if d < best and theirs.query_visibility(pos, q, radius):
                    best, target = d, q
            pref = (0.0, 0.0) if target is None else _toward(target, pos)
            angle, dist = rnd.random() * 2.0 * math.pi, rnd.random() * 1e-4
            jitter = (math.cos(angle) * dist, math.sin(angle) * dist)
            _set_pref(theirs, ours, a, (pref[0] + jitter[0], pref[1] + jitter[1]))
        _step_both(theirs, ours, step)


def _random_polygons(rng: np.random.Generator) -> list[list[tuple[float, float]]]:
    """The hall's walls and boxes, plus star-shaped polygons (non-convex vertices) and segments
    that cross others (RVO2's tree splits them)."""
    loco = Locomotion(Geometry(), PedestrianParams().locomotion)
    polygons = [list(p) for p in loco._obstacles]
    for _ in range(rng.integers(0, 3)):
        c = rng.uniform(-5.0, 5.0, 2).tolist()
        k = int(rng.integers(3, 8))
        angles = np.sort(rng.uniform(0.0, 2.0 * np.pi, k))
        radii = rng.uniform(0.3, 1.5, k)
        star = zip(radii.tolist(), angles.tolist(), strict=True)
        polygons.append([(c[0] + r * math.cos(t), c[1] + r * math.sin(t)) for r, t in star])
    for _ in range(rng.integers(0, 4)):
        a, b = rng.uniform(-6.0, 6.0, 2), rng.uniform(-6.0, 6.0, 2)
        polygons.append([(float(a[0]), float(a[1])), (float(b[0]), float(b[1]))])
    return polygons


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_random_scenes_with_walls_and_split_obstacles(seed):
    rng = np.random.default_rng(seed)
    polygons = _random_polygons(rng)
    settings_ = (0.1, 6.0, int(rng.integers(1, 12)), 3.0, 1.0, 0.2, 2.0)
    theirs, ours = _pair(settings_, polygons)
    # The obstacles as RVO2's tree left them: vertices, links and the split ones.
    assert theirs.get_num_obstacle_vertices() == len(ours.obstacles)
    for k in range(len(ours.obstacles)):
        v = theirs.get_obstacle_vertex(k)
        assert (np.float32(v.x), np.float32(v.y)) == tuple(ours.obstacles.point[k])
        assert theirs.get_next_obstacle_vertex(k) == ours.obstacles.next[k]
        assert theirs.get_prev_obstacle_vertex(k) == ours.obstacles.prev[k]
    n = int(rng.integers(1, 40))
    for _ in range(n):
        xy = tuple(rng.uniform(-6.5, 6.5, 2).tolist())
        a = theirs.add_agent(xy)
        assert ours.add_agent(xy) == a
        radius, speed = float(rng.uniform(0.1, 0.4)), float(rng.uniform(0.3, 3.0))
        theirs.set_agent_radius(a, radius)
        theirs.set_agent_max_speed(a, speed)
        ours.agents[a, orca.RADIUS], ours.agents[a, orca.MAX_SPEED] = radius, speed
    for step in range(6):
        for a in range(n):
            # Now and then an agent is put somewhere (as the crowd writes its people), close
            # enough to others to collide.
            if rng.random() < 0.3:
                xy = tuple(rng.uniform(-6.5, 6.5, 2).tolist())
                vel = tuple(rng.uniform(-2.0, 2.0, 2).tolist())
                theirs.set_agent_position(a, xy)
                theirs.set_agent_velocity(a, vel)
                ours.agents[a, orca.PX : orca.PY + 1] = xy
                ours.agents[a, orca.VX : orca.VY + 1] = vel
            _set_pref(theirs, ours, a, tuple(rng.uniform(-2.0, 2.0, 2).tolist()))
        _step_both(theirs, ours, step)


def _busy_hall(seed: int, n: int = 30) -> orca.Simulator:
    rng = np.random.default_rng(seed)
    loco = Locomotion(Geometry(), PedestrianParams().locomotion)
    sim = orca.Simulator(0.1, 6.0, 10, 3.0, 1.0, 0.2, 2.0, orca.Obstacles(loco._obstacles))
    for _ in range(n):
        a = sim.add_agent(tuple(rng.uniform(-5.5, 5.5, 2).tolist()))
        sim.agents[a, orca.VX : orca.PREF_Y + 1] = rng.uniform(-1.5, 1.5, 4)
    return sim


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_subset_gets_a_whole_steps_velocities_and_the_tree_its_order(seed):
    whole, part = _busy_hall(seed), _busy_hall(seed)
    which = np.random.default_rng(seed).choice(30, size=7, replace=False)
    before = part.agents.copy()
    got = part.new_velocities(which)
    np.testing.assert_array_equal(part.agents, before)  # nobody moved
    whole.step()
    assert got.tobytes() == whole.agents[which, orca.VX : orca.VY + 1].tobytes()
    np.testing.assert_array_equal(part.order, whole.order)


def test_solve_writes_rows_as_pyrvo_rounds_them_and_keeps_the_robots_radius():
    sim = _busy_hall(4, n=6)
    agents = np.arange(1, 6)
    rng = np.random.default_rng(4)
    xy, vel, pref = (rng.uniform(-3.0, 3.0, (5, 2)) for _ in range(3))
    sim.agents[0, orca.RADIUS] = 0.45
    twin = sim.copy()
    got = sim.solve(agents, xy, vel, pref, 0, (0.3, -0.2, 0.4, 0.1, -1.0))
    twin.agents[agents, orca.PX : orca.PY + 1] = xy
    twin.agents[agents, orca.VX : orca.VY + 1] = vel
    twin.agents[agents, orca.PREF_X : orca.PREF_Y + 1] = pref
    twin.agents[0, orca.PX : orca.PREF_Y + 1] = (0.3, -0.2, 0.4, 0.1, 0.4, 0.1)
    twin.step()
    assert sim.agents[0, orca.RADIUS] == np.float32(0.45)
    assert got.dtype == np.float64
    assert got.tobytes() == twin.agents[agents, orca.VX : orca.VY + 1].astype(float).tobytes()
    np.testing.assert_array_equal(sim.agents, twin.agents)


def test_a_copy_steps_as_its_original_and_renew_forgets_the_order():
    sim = _busy_hall(5)
    for _ in range(3):
        sim.step()
    clone = sim.copy()
    for _ in range(5):
        sim.step()
        clone.step()
    np.testing.assert_array_equal(sim.agents, clone.agents)
    clone.agents[0, orca.PX] += 1.0  # independent arrays
    assert sim.agents[0, orca.PX] != clone.agents[0, orca.PX]
    # A renewed simulator lists its agents as a new one would: in index order, before the build.
    fresh = orca.Simulator(0.1, 6.0, 10, 3.0, 1.0, 0.2, 2.0, sim.obstacles)
    for row in sim.agents:
        a = fresh.add_agent((float(row[orca.PX]), float(row[orca.PY])))
        fresh.agents[a] = row
    sim.renew()
    sim.step()
    fresh.step()
    np.testing.assert_array_equal(sim.agents, fresh.agents)
    np.testing.assert_array_equal(sim.order, fresh.order)


def test_an_obstacle_needs_two_vertices():
    with pytest.raises(ValueError, match="at least 2 vertices"):
        orca.Obstacles([[(0.0, 0.0)]])


def _giver(t: float, xy: np.ndarray, v: np.ndarray) -> object:
    """A robot offering a flyer, facing along its velocity, looking ahead."""
    from handing_sim.pedestrians.percept import GiverAppearance

    ahead = np.array([np.sign(v[0]) or 1.0, 0.0, 0.0])
    hand = np.array([xy[0] + 0.4 * ahead[0], xy[1] - 0.2, 1.0])
    head = np.array([xy[0], xy[1], 1.1])
    return GiverAppearance(
        t, xy.copy(), v.copy(), 0.0, 0.3, head, ahead, hand, hand, True, 0.4, (), True
    )


def _crowd_walk(compiled: bool, monkeypatch: pytest.MonkeyPatch) -> tuple[list, list]:
    """A busy hall's crowd for 40 s with a robot offering flyers driving through it and back
    (so that people perceive it, avoid it and the counterfactual without it is solved, and
    enough walk at once for the anticipation's pass over the pairs within range), with a copy
    taken half way: every step's people, positions and velocities, and everyone's record."""
    from handing_sim.pedestrians import crowd as crowd_module
    from handing_sim.pedestrians.crowd import Crowd
    from handing_sim.pedestrians.flows import FlowConfig

    monkeypatch.setattr(crowd_module, "COMPILED_ABOVE", -1 if compiled else 10**6)
    crowd = Crowd(
        Geometry(),
        FlowConfig(rate_midday=90.0),
        PedestrianParams(),
        np.random.default_rng(8),
        60,
        "midday",
    )
    assert crowd._loco.compiled is compiled
    crowd.populate(0.0, 30)
    steps = []
    for k in range(400):
        if k == 200:
            crowd = copy.deepcopy(crowd)
        x = -5.0 + 0.03 * (k % 200) if k < 200 else 1.0 - 0.03 * (k % 200)
        robot, v = np.array([x, 0.4]), np.array([0.3 if k < 200 else -0.3, 0.0])
        crowd.step(0.1 * k, _giver(0.1 * k, robot, v), robot, v)
        ids, xy, vel, _ = crowd.ground_truth()
        steps.append((list(ids), xy.tobytes(), vel.tobytes()))
    records = [(pid, repr(rec)) for pid, rec in sorted(crowd.log.items())]
    return steps, records


def test_a_crowd_walks_the_same_with_either_orca(monkeypatch: pytest.MonkeyPatch) -> None:
    """With the compiled ORCA the crowd also perceives and anticipates through compiled code;
    every position, velocity and record is what it is with pyrvo and the Python paths."""
    pyrvo_steps, pyrvo_records = _crowd_walk(False, monkeypatch)
    compiled_steps, compiled_records = _crowd_walk(True, monkeypatch)
    assert pyrvo_steps == compiled_steps
    assert pyrvo_records == compiled_records
    assert max(len(ids) for ids, _, _ in compiled_steps) >= 28  # the pairs' compiled pass ran
    assert sum("deflection_trace=[(" in r for _, r in compiled_records) > 5


def _dense_walk(compiled: bool, monkeypatch: pytest.MonkeyPatch) -> tuple[list, list, int]:
    """100 people at about 0.3 per m^2 in an open area with exits on three sides and a robot
    offering flyers among them, for 15 s: enough people stand and look for social influence's
    foci (and the anticipation's pairs within range, and the percepts) to run at scale."""
    from handing_sim.core.geometry import Opening
    from handing_sim.pedestrians import crowd as crowd_module
    from handing_sim.pedestrians.crowd import Crowd
    from handing_sim.pedestrians.flows import FlowConfig

    monkeypatch.setattr(crowd_module, "COMPILED_ABOVE", -1 if compiled else 10**6)
    side = math.sqrt(100 / 0.3)
    area = Geometry(
        length=side,
        width=side,
        openings=(
            Opening("station", "west", 0.0, side - 1.0),
            Opening("event_hall", "east", 0.0, side - 1.0),
            Opening("shop", "north", 0.0, side / 3),
        ),
    )
    rate = 100 * 60 / (side / 1.3)
    crowd = Crowd(
        area,
        FlowConfig(rate_midday=rate),
        PedestrianParams(),
        np.random.default_rng(5),
        150,
        "midday",
    )
    crowd.populate(0.0, 100)
    robot, v = np.array([0.0, -2.0]), np.array([0.3, 0.1])
    steps = []
    for k in range(150):
        crowd.step(0.1 * k, _giver(0.1 * k, robot, v), robot, v)
        ids, xy, vel, _ = crowd.ground_truth()
        steps.append((list(ids), xy.tobytes(), vel.tobytes()))
        robot = robot + v * 0.1
    looked = sum(p.mind._looked for p in crowd._people.values())
    records = [(pid, repr(rec)) for pid, rec in sorted(crowd.log.items())]
    return steps, records, looked


def test_a_dense_crowd_walks_the_same_with_either_crowd(monkeypatch: pytest.MonkeyPatch) -> None:
    """At scale, where the compiled foci, pairs and percepts all run: every position, velocity
    and record is what pyrvo and the Python paths give."""
    python_steps, python_records, _ = _dense_walk(False, monkeypatch)
    compiled_steps, compiled_records, looked = _dense_walk(True, monkeypatch)
    assert python_steps == compiled_steps
    assert python_records == compiled_records
    assert looked > 3  # social influence's looks happened
