"""ORCA through pyrvo (RVO2 2.0.3's own C++), behind the interface of the compiled
`orca.Simulator`: the two give the same velocities, bit for bit (`tests/test_orca.py`).

pyrvo is the cheaper of the two for the few people of a field hall: numba's import and the
loading of the compiled kernels cost about 0.75 s of every process that uses them (and their
first compilation on a new machine, all the kernels, about 35 s), which a field trial's four
people never earn back (`docs/performance.md`). pyrvo takes one Python call per value set or
read, so a step costs about a dozen calls per person."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pyrvo


class PyrvoSimulator:
    """pyrvo's RVOSimulator with `orca.Simulator`'s methods. It cannot be copied in place: a
    copy is rebuilt agent by agent in index order, which leaves its k-d tree's agent list in
    index order as `renew` does (`renewed_copy`)."""

    def __init__(
        self,
        time_step: float,
        neighbor_dist: float,
        max_neighbors: int,
        time_horizon: float,
        time_horizon_obst: float,
        radius: float,
        max_speed: float,
        polygons: Sequence[Sequence[tuple[float, float]]],
    ) -> None:
        self._settings = (
            time_step,
            neighbor_dist,
            max_neighbors,
            time_horizon,
            time_horizon_obst,
            radius,
            max_speed,
        )
        self._polygons = [list(p) for p in polygons]
        self._sim = self._new_sim()

    def _new_sim(self) -> pyrvo.RVOSimulator:
        sim = pyrvo.RVOSimulator(*self._settings)
        for vertices in self._polygons:
            sim.add_obstacle(vertices)
        sim.process_obstacles()
        return sim

    def add_agent(self, xy: tuple[float, float]) -> int:
        """A new agent at `xy` with the defaults; its number (agents are numbered in order)."""
        return int(self._sim.add_agent(xy))

    def place(
        self,
        agent: int,
        xy: tuple[float, float],
        radius: float | None = None,
        max_speed: float | None = None,
    ) -> None:
        """Put `agent` at `xy`, standing and preferring to stand, and set what is given."""
        sim = self._sim
        sim.set_agent_position(agent, xy)
        sim.set_agent_velocity(agent, (0.0, 0.0))
        sim.set_agent_pref_velocity(agent, (0.0, 0.0))
        if radius is not None:
            sim.set_agent_radius(agent, radius)
        if max_speed is not None:
            sim.set_agent_max_speed(agent, max_speed)

    def solve(
        self,
        agents: np.ndarray,
        xy: np.ndarray,
        vel: np.ndarray,
        pref: np.ndarray | None,
        robot: int,
        robot_state: tuple[float, float, float, float, float],
        which: np.ndarray | None = None,
    ) -> np.ndarray:
        """`orca.Simulator.solve`: with `which` None a step's new velocities of `agents`, else
        those of `agents[which]` (pyrvo solves every agent either way)."""
        sim = self._sim
        x, y, vx, vy, radius = robot_state
        sim.set_agent_position(robot, (x, y))
        sim.set_agent_velocity(robot, (vx, vy))
        sim.set_agent_pref_velocity(robot, (vx, vy))
        if radius >= 0.0:
            sim.set_agent_radius(robot, radius)
        set_position, set_velocity = sim.set_agent_position, sim.set_agent_velocity
        if pref is None:
            rows = zip(agents.tolist(), xy.tolist(), vel.tolist(), strict=True)
            for a, position, velocity in rows:
                set_position(a, position)
                set_velocity(a, velocity)
        else:
            set_pref = sim.set_agent_pref_velocity
            prefs = zip(agents.tolist(), xy.tolist(), vel.tolist(), pref.tolist(), strict=True)
            for a, position, velocity, preferred in prefs:
                set_position(a, position)
                set_velocity(a, velocity)
                set_pref(a, preferred)
        sim.do_step()
        wanted = agents if which is None else agents[which]
        get = sim.get_agent_velocity
        velocities = [get(a).to_tuple() for a in wanted.tolist()]
        return np.array(velocities, dtype=float).reshape(len(wanted), 2)

    def renew(self) -> None:
        """Rebuild the simulator from its agents in index order (`orca.Simulator.renew`)."""
        self._sim = self._rebuilt()

    def renewed_copy(self) -> PyrvoSimulator:
        """A copy whose k-d tree's agent list is in index order."""
        clone = object.__new__(PyrvoSimulator)
        clone._settings, clone._polygons = self._settings, self._polygons
        clone._sim = self._rebuilt()
        return clone

    def _rebuilt(self) -> pyrvo.RVOSimulator:
        """A new simulator holding this one's agents, added in index order."""
        old, sim = self._sim, self._new_sim()
        for a in range(old.get_num_agents()):
            pos = old.get_agent_position(a)
            if sim.add_agent((pos.x, pos.y)) != a:  # RVO2 numbers agents in order of adding
                raise RuntimeError("pyrvo renumbered agents while copying")
            vel, pref = old.get_agent_velocity(a), old.get_agent_pref_velocity(a)
            sim.set_agent_velocity(a, (vel.x, vel.y))
            sim.set_agent_pref_velocity(a, (pref.x, pref.y))
            sim.set_agent_radius(a, old.get_agent_radius(a))
            sim.set_agent_max_speed(a, old.get_agent_max_speed(a))
            sim.set_agent_neighbor_dist(a, old.get_agent_neighbor_dist(a))
            sim.set_agent_max_neighbors(a, old.get_agent_max_neighbors(a))
            sim.set_agent_time_horizon(a, old.get_agent_time_horizon(a))
            sim.set_agent_time_horizon_obst(a, old.get_agent_time_horizon_obst(a))
        return sim
