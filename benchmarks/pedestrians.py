"""Cost of one 10 Hz crowd step (perception, decisions, ORCA): ms per step for 10, 30 and 100
pedestrians in the 8 m x 12 m hall with a robot approaching; then, at a fixed density of 0.3
people per m^2 in an open area sized to fit (walkers crossing to the far side; the crowd's leave
and new ones arrive), 30, 100, 300 and 1,000 people beside bare pyrvo with the crowd's own ORCA
settings (the same time step, neighbour distance and count, time horizons, radii, speed caps and
walls; agents walking to the far side and back, one preferred velocity each per step) and, when
it is importable, navground's ORCA, and the compiled ORCA the crowd steps with
(`handing_sim.pedestrians.orca`) alone in the same way: the fastest of 4 alternated runs each,
the ratio, and the cost per 100 people (flat when the cost is linear in people).

Run: PYTHONPATH=. python benchmarks/pedestrians.py"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import time
from collections.abc import Callable

import numpy as np
import pyrvo

from handing_sim.core.geometry import Geometry, Opening
from handing_sim.pedestrians.crowd import Crowd
from handing_sim.pedestrians.flows import FlowConfig
from handing_sim.pedestrians.locomotion import COMPILED_ABOVE, Locomotion
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.pedestrians.percept import GiverAppearance

STEPS = 100
RUNS = 4  # alternated runs per size; the fastest counts (the machine is shared)
DENSITY = 0.3  # people per m^2


def _robot(t: float, xy: np.ndarray, v: np.ndarray) -> GiverAppearance:
    hand = np.array([xy[0] + 0.4, xy[1] - 0.2, 1.05])
    return GiverAppearance(
        t,
        xy.copy(),
        v.copy(),
        0.0,
        0.3,
        np.array([xy[0], xy[1], 1.1]),
        np.array([1.0, 0.0, 0.0]),
        hand,
        hand,
        True,
        0.4,
        (),
        True,
    )


def _bench(geometry: Geometry, n: int, rate: float, seed: int = 0) -> tuple[float, float]:
    flow = FlowConfig(rate_midday=rate)
    crowd = Crowd(geometry, flow, PedestrianParams(), np.random.default_rng(seed), n + 50, "midday")
    crowd.populate(0.0, n)
    xy, v = np.array([0.0, -2.0]), np.array([0.3, 0.1])
    counts = []
    t0 = time.perf_counter()
    for k in range(STEPS):
        t = k * 0.1
        crowd.step(t, _robot(t, xy, v), xy, v)
        counts.append(len(crowd.ground_truth()[0]))
        xy = xy + v * 0.1
    ms = (time.perf_counter() - t0) / STEPS * 1e3
    return ms, float(np.mean(counts))


def _open_area(n: int) -> Geometry:
    side = math.sqrt(n / DENSITY)
    return Geometry(
        length=side,
        width=side,
        openings=(
            Opening("station", "west", 0.0, side - 1.0),
            Opening("event_hall", "east", 0.0, side - 1.0),
            Opening("shop", "north", 0.0, side / 3),
        ),
    )


def _start_points(geometry: Geometry, n: int, rng: np.random.Generator) -> np.ndarray:
    """`n` points on the floor at least 0.5 m apart (random, as the crowd's populate)."""
    hl, hw = geometry.length / 2 - 1.0, geometry.width / 2 - 1.0
    points = np.zeros((0, 2))
    while len(points) < n:
        p = rng.uniform([-hl, -hw], [hl, hw])
        d = p[None, :] - points
        if np.all(np.hypot(d[:, 0], d[:, 1]) >= 0.5):
            points = np.vstack([points, p])
    return points


@dataclasses.dataclass
class _BareWalkers:
    """What the bare ORCA runs share: the crowd's ORCA settings (RVOSimulator's arguments), the
    walls as the crowd's Locomotion gives them, `n` start points, the walkers' radius (mean
    height), speed cap and free speed, and each one's goal on the far side."""

    settings: tuple
    walls: list
    xy: np.ndarray
    radius: float
    max_speed: float
    v0: float
    goal_x: np.ndarray

    @classmethod
    def of(cls, geometry: Geometry, n: int, seed: int) -> _BareWalkers:
        params = PedestrianParams()
        loco, flow = params.locomotion, FlowConfig()
        settings = (
            loco.time_step.value,
            loco.neighbor_dist.value,
            int(loco.max_neighbors.value),
            loco.time_horizon.value,
            loco.time_horizon_obst.value,
            0.2,
            2.0,
        )
        walls = [  # as handing_sim.pedestrians.locomotion builds them
            [(float(a[0]), float(a[1])), (float(b[0]), float(b[1]))]
            for a, b in geometry.wall_segments()
        ]
        rng = np.random.default_rng(seed)
        xy = _start_points(geometry, n, rng)
        height = (flow.male_height_mean + flow.female_height_mean) / 2
        v0 = flow.speed_mean
        far = geometry.length / 2 - 1.0
        goal_x = np.where(rng.random(n) < 0.5, -far, far)
        radius = params.body.body_radius.value * height
        return cls(settings, walls, xy, radius, v0 * loco.max_speed_factor.value, v0, goal_x)

    def preferred(self, pos: np.ndarray) -> np.ndarray:
        """Toward each walker's goal at the free speed, turning back at the far side."""
        arrived = np.abs(pos[:, 0] - self.goal_x) < 0.5
        self.goal_x[arrived] = -self.goal_x[arrived]
        d = np.column_stack([self.goal_x, pos[:, 1]]) - pos
        return d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None] * self.v0


def _timed(step: Callable[[], None]) -> float:
    """ms per call of `step`, over STEPS calls after 10 to get under way."""
    for _ in range(10):
        step()
    t0 = time.perf_counter()
    for _ in range(STEPS):
        step()
    return (time.perf_counter() - t0) / STEPS * 1e3


def _bare_pyrvo(geometry: Geometry, n: int, seed: int = 0) -> float:
    """ms per 0.1 s step of pyrvo alone with the crowd's ORCA settings: `n` walkers of mean
    height at the mean free speed, each walking to the far side and back."""
    w = _BareWalkers.of(geometry, n, seed)
    sim = pyrvo.RVOSimulator(*w.settings)
    for wall in w.walls:
        sim.add_obstacle(wall)
    sim.process_obstacles()
    agents = [sim.add_agent((float(x), float(y))) for x, y in w.xy]
    for a in agents:
        sim.set_agent_radius(a, w.radius)
        sim.set_agent_max_speed(a, w.max_speed)

    def step() -> None:
        pos = np.array([(q.x, q.y) for q in map(sim.get_agent_position, agents)])
        for a, v in zip(agents, w.preferred(pos).tolist(), strict=True):
            sim.set_agent_pref_velocity(a, (v[0], v[1]))
        sim.do_step()

    return _timed(step)


def _bare_compiled(geometry: Geometry, n: int, seed: int = 0) -> float:
    """`_bare_pyrvo` with the compiled ORCA (`handing_sim.pedestrians.orca`, RVO2's floats):
    the same walkers, walls and settings, its rows written and read as arrays."""
    from handing_sim.pedestrians import orca

    w = _BareWalkers.of(geometry, n, seed)
    sim = orca.Simulator(*w.settings, orca.Obstacles(w.walls))
    for x, y in w.xy:
        sim.add_agent((float(x), float(y)))
    sim.agents[:, orca.RADIUS] = w.radius
    sim.agents[:, orca.MAX_SPEED] = w.max_speed

    def step() -> None:
        pos = sim.agents[:, orca.PX : orca.PY + 1].astype(float)
        sim.agents[:, orca.PREF_X : orca.PREF_Y + 1] = w.preferred(pos)
        sim.step()

    return _timed(step)


def _navground(geometry: Geometry, n: int, seed: int = 0) -> float:
    """ms per 0.1 s step of navground's ORCA behaviour (C++) with the same walkers, walls and
    time horizon, stepped by its own simulation; only when navground is importable."""
    from navground import core, sim  # type: ignore[import-not-found]

    params, flow = PedestrianParams(), FlowConfig()
    loco = params.locomotion
    world = sim.World()
    for a, b in geometry.wall_segments():
        # navground 0.7 takes numpy 2-vectors (core.Vector2 is only their type).
        world.add_wall(sim.Wall(tuple(map(float, a)), tuple(map(float, b))))
    rng = np.random.default_rng(seed)
    xy = _start_points(geometry, n, rng)
    height = (flow.male_height_mean + flow.female_height_mean) / 2
    far = geometry.length / 2 - 1.0
    for x, y in xy:
        goal = -far if rng.random() < 0.5 else far
        behavior = core.behaviors.ORCABehavior()
        behavior.time_horizon = loco.time_horizon.value
        behavior.optimal_speed = flow.speed_mean
        task = sim.tasks.WaypointsTask(waypoints=[(goal, y), (-goal, y)], loop=True, tolerance=0.5)
        agent = sim.Agent(
            radius=params.body.body_radius.value * height,
            behavior=behavior,
            kinematics=core.kinematics.OmnidirectionalKinematics(
                flow.speed_mean * loco.max_speed_factor.value
            ),
            task=task,
            state_estimations=[
                sim.state_estimations.BoundedStateEstimation(range=loco.neighbor_dist.value)
            ],
        )
        agent.pose = core.Pose2((x, y), 0.0)
        world.add_agent(agent)
    dt = loco.time_step.value
    world.run(10, dt)
    t0 = time.perf_counter()
    world.run(STEPS, dt)
    return (time.perf_counter() - t0) / STEPS * 1e3


def against_peers(sizes: tuple[int, ...] = (30, 100, 300, 1000)) -> None:
    """The crowd beside bare pyrvo (and navground) at DENSITY, alternated, fastest of RUNS."""
    has_navground = importlib.util.find_spec("navground") is not None
    best: dict[tuple[str, int], float] = {}
    people: dict[int, float] = {}
    for _ in range(RUNS):
        for n in sizes:
            g = _open_area(n)
            ms, mean_n = _bench(g, n, rate=n * 60 / (g.length / 1.3))
            people[n] = mean_n
            runs = {"crowd": ms, "pyrvo": _bare_pyrvo(g, n), "compiled": _bare_compiled(g, n)}
            if has_navground:
                try:
                    runs["navground"] = _navground(g, n)
                except Exception as exc:  # an optional peer whose API may have moved
                    print(f"  navground failed ({type(exc).__name__}: {exc}); not measured")
                    has_navground = False
            for name, value in runs.items():
                best[name, n] = min(best.get((name, n), math.inf), value)
    print(
        f"open area at {DENSITY} /m^2: ms per 0.1 s step, fastest of {RUNS} alternated runs "
        "(the crowd with the compiled ORCA)"
        + ("" if has_navground else " (navground not importable: not measured)")
    )
    print("  (per 100: ms per step per 100 people, the crowd's by its mean count; flat if linear)")
    for n in sizes:
        crowd, rvo = best["crowd", n], best["pyrvo", n]
        line = (
            f"  {n:4d} people (crowd's mean {people[n]:6.1f}): crowd {crowd:7.2f} "
            f"({crowd / people[n] * 100:5.2f} per 100), bare pyrvo {rvo:6.3f} "
            f"({rvo / n * 100:5.3f} per 100) ms/step: crowd / pyrvo {crowd / rvo:5.1f}x; "
            f"bare compiled ORCA {best['compiled', n]:6.3f} ms/step"
        )
        if ("navground", n) in best:
            nav = best["navground", n]
            line += f"; navground ORCA {nav:6.3f} ms/step: crowd / navground {crowd / nav:5.1f}x"
        print(line)


def _load_compiled() -> None:
    """Import numba and load the compiled kernels (the ORCA, the anticipation's pairs, the
    percepts, social influence's foci) before anything is timed, once per process (a crowd that
    can hold more than COMPILED_ABOVE people steps with them), and say what that costs."""
    t0 = time.perf_counter()
    Locomotion(Geometry(), PedestrianParams().locomotion, compiled=True)
    t1 = time.perf_counter()
    area = _open_area(30)
    _bench(area, 30, rate=30 * 60 / (area.length / 1.3))  # every kernel runs in it
    t2 = time.perf_counter()
    print(
        f"compiled crowd: numba imported in {t1 - t0:.2f} s; a first crowd of 30, its kernels "
        f"loaded, {STEPS} steps in {t2 - t1:.2f} s (compiled on first use on a new "
        "machine: longer)"
    )


def main() -> None:
    _load_compiled()
    few = COMPILED_ABOVE - 50  # the crowd holds n + 50
    print(f"hall 12 x 8 m with a robot (pyrvo's ORCA up to {few} people, else compiled)")
    for n in (10, 30, 100):
        ms, mean_n = _bench(Geometry(), n, rate=n * 60 / 10.0)
        print(
            f"  {n:5d} people (mean {mean_n:6.1f}): {ms:7.2f} ms/step, "
            f"{ms / mean_n * 1e3:6.1f} us/person"
        )
    against_peers()


if __name__ == "__main__":
    main()
