"""Collision-avoiding locomotion: ORCA (van den Berg, Guy, Lin & Manocha 2011, "Reciprocal
n-body collision avoidance") through pyrvo, behind a small interface.

ORCA is anticipatory: each agent avoids velocities that would collide within `time_horizon`,
given the others' current velocities, so a person swerves from a robot driving at them seconds
before contact. The robot is one ORCA agent whose position and velocity are overwritten every
step from the simulator (its own ORCA solution is never used). ORCA assumes the other side does
half the avoiding; the robot does none, so its radius is inflated while it closes on anyone,
and not while it stands or moves away, so that a robot standing 0.7 m beside a path (radius sum
0.3 + ~0.22 m) does not make people swerve.

pyrvo computes in float32 and cannot remove agents: we keep positions in float64 ourselves,
write them into pyrvo before every step, and park freed agents far away for reuse. Nor can it
be copied; `copy.deepcopy` of a Locomotion rebuilds the simulator, agent by agent in the same
order. RVO2 rebuilds its k-d trees and ORCA lines at every step but keeps the order of the
tree's agent list, which decides between neighbours at exactly equal distances: a copy steps
as the original only once the original is rebuilt the same way (`renew`). Neighbour
search is RVO2's k-d tree, so the cost grows about linearly with the number of agents at a
fixed density."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pyrvo

from handing_sim.core.geometry import Geometry
from handing_sim.pedestrians.params import LocomotionParams

_PARK = 1.0e5  # m: parked agents sit this far away, spaced apart, out of everyone's reach
# Up to this many people, `Locomotion.robot_radius_for` tests them in plain floats (a field
# hall's few people cost more in numpy calls than in arithmetic), deciding as the arrays do
# wherever no value lies within _MARGIN (relative) of a bound: hypot and a dot product round
# differently by a few units of 1e-16 at most.
_FEW = 16
_MARGIN = 1e-9


class Locomotion:
    """ORCA agents for people plus one robot agent, in float64 state owned by the caller."""

    def __init__(self, geometry: Geometry, params: LocomotionParams) -> None:
        self.params = params
        self.dt = params.time_step.value
        self._obstacles: list[list[tuple[float, float]]] = [
            [(float(a[0]), float(a[1])), (float(b[0]), float(b[1]))]
            for a, b in geometry.wall_segments()
        ]
        for box in geometry.obstacles:
            (cx, cy), (hx, hy) = box.center, box.half_size
            # RVO2 wants polygon vertices counter-clockwise.
            self._obstacles.append(
                [(cx - hx, cy - hy), (cx + hx, cy - hy), (cx + hx, cy + hy), (cx - hx, cy + hy)]
            )
        self._sim = self._new_sim()
        self._robot = self._sim.add_agent((-_PARK, -_PARK))
        self._sim.set_agent_max_speed(self._robot, 5.0)
        self._free: list[int] = []
        self._parked = 0
        self.robot_xy = np.array([-_PARK, -_PARK])
        self.robot_vel = np.zeros(2)
        self.robot_base_radius = 0.0

    def _new_sim(self) -> Any:
        p = self.params
        sim = pyrvo.RVOSimulator(
            self.dt,
            p.neighbor_dist.value,
            int(p.max_neighbors.value),
            p.time_horizon.value,
            p.time_horizon_obst.value,
            0.2,
            2.0,
        )
        for vertices in self._obstacles:
            sim.add_obstacle(vertices)
        sim.process_obstacles()
        return sim

    def __deepcopy__(self, memo: dict[int, Any]) -> Locomotion:
        clone = object.__new__(Locomotion)
        memo[id(self)] = clone
        for name, value in vars(self).items():
            if name != "_sim":
                setattr(clone, name, copy.deepcopy(value, memo))
        clone._sim = self._rebuilt_sim()
        return clone

    def renew(self) -> None:
        """Rebuild the simulator from its agents in index order, as `copy.deepcopy` builds a
        copy's. RVO2 keeps one thing besides its agents from step to step: the order of its k-d
        tree's agent list, which each build reorders in place. Neighbours at exactly equal
        distances (float32) are taken in that order, so a copy and its original can step apart
        when such ties occur; after `renew` they step alike. A trial renews its crowd where
        another condition may take a copy of it (TrialSession.start), so that a trial run from
        a shared prefix and one run alone are the same."""
        self._sim = self._rebuilt_sim()

    def _rebuilt_sim(self) -> Any:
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

    def add(self, xy: np.ndarray, radius: float, max_speed: float) -> int:
        """An agent at `xy` (reusing a parked one when possible); returns its handle."""
        agent = (
            self._free.pop() if self._free else self._sim.add_agent((float(xy[0]), float(xy[1])))
        )
        self._sim.set_agent_position(agent, (float(xy[0]), float(xy[1])))
        self._sim.set_agent_velocity(agent, (0.0, 0.0))
        self._sim.set_agent_pref_velocity(agent, (0.0, 0.0))
        self._sim.set_agent_radius(agent, float(radius))
        self._sim.set_agent_max_speed(agent, float(max_speed))
        return agent

    def remove(self, agent: int) -> None:
        """Park `agent` far away for reuse (pyrvo cannot delete agents)."""
        self._parked += 1
        self._sim.set_agent_position(agent, (_PARK + 10.0 * self._parked, _PARK))
        self._sim.set_agent_velocity(agent, (0.0, 0.0))
        self._sim.set_agent_pref_velocity(agent, (0.0, 0.0))
        self._free.append(agent)

    def set_robot(self, xy: np.ndarray, vel: np.ndarray, radius: float) -> None:
        """The robot's pose and velocity this step (from the simulator) and its body radius."""
        self.robot_xy = np.asarray(xy, dtype=float).copy()
        self.robot_vel = np.asarray(vel, dtype=float).copy()
        self.robot_base_radius = float(radius)

    def robot_radius_for(self, people_xy: np.ndarray) -> float:
        """The robot's ORCA radius: inflated while it closes on anyone within neighbour range."""
        p = self.params
        if len(people_xy) == 0 or self.robot_base_radius <= 0:
            return self.robot_base_radius
        # Nobody is closed on faster than the robot's own speed (|d.v| / |d| <= |v|, with room
        # for rounding): a robot slower than the threshold inflates for no one.
        vx, vy = self.robot_vel.tolist()
        if math.sqrt(vx * vx + vy * vy) * (1.0 + 1e-9) < p.robot_toward_speed.value:
            return self.robot_base_radius
        if len(people_xy) <= _FEW:
            closing = self._closing(people_xy.tolist(), vx, vy)
            if closing is not None:
                return self.robot_base_radius + (p.robot_inflation.value if closing else 0.0)
        d = people_xy - self.robot_xy
        dist = np.hypot(d[:, 0], d[:, 1])
        near = (dist > 1e-6) & (dist <= p.neighbor_dist.value)
        if not np.any(near):
            return self.robot_base_radius
        toward = (d[near] @ self.robot_vel) / dist[near]
        if np.max(toward) > p.robot_toward_speed.value:
            return self.robot_base_radius + p.robot_inflation.value
        return self.robot_base_radius

    def _closing(self, people: list[list[float]], vx: float, vy: float) -> bool | None:
        """`robot_radius_for`'s test in plain floats for a few people: whether the robot closes
        on anyone within neighbour range faster than the threshold. Its distances and dot
        products may round otherwise than numpy's hypot and matmul in the last bit, so where
        any of them lies within a rounding margin of a bound the answer is None (the arrays
        decide); elsewhere it is theirs."""
        p = self.params
        reach, threshold = p.neighbor_dist.value, p.robot_toward_speed.value
        rx, ry = self.robot_xy.tolist()
        closing = False
        for x, y in people:
            dx, dy = x - rx, y - ry
            dist = math.hypot(dx, dy)
            if abs(dist - reach) <= _MARGIN * reach or abs(dist - 1e-6) <= _MARGIN:
                return None
            if not 1e-6 < dist <= reach:
                continue
            toward = (dx * vx + dy * vy) / dist
            if abs(toward - threshold) <= _MARGIN * (1.0 + abs(threshold)):
                return None
            closing = closing or toward > threshold
        return closing

    def _load(
        self, agents: np.ndarray, xy: np.ndarray, vel: np.ndarray, pref: np.ndarray | None
    ) -> None:
        """Write the agents' positions, velocities and (unless None) preferred velocities into
        pyrvo (which takes [x, y] lists as it takes tuples)."""
        sim = self._sim
        set_position, set_velocity = sim.set_agent_position, sim.set_agent_velocity
        if pref is None:
            for a, position, velocity in zip(
                agents.tolist(), xy.tolist(), vel.tolist(), strict=True
            ):
                set_position(a, position)
                set_velocity(a, velocity)
            return
        set_pref = sim.set_agent_pref_velocity
        rows = zip(agents.tolist(), xy.tolist(), vel.tolist(), pref.tolist(), strict=True)
        for a, position, velocity, preferred in rows:
            set_position(a, position)
            set_velocity(a, velocity)
            set_pref(a, preferred)

    def _solve(self, agents: np.ndarray) -> np.ndarray:
        self._sim.do_step()
        get = self._sim.get_agent_velocity
        velocities = [get(a).to_tuple() for a in agents.tolist()]
        return np.array(velocities, dtype=float).reshape(len(agents), 2)

    def step(
        self, agents: np.ndarray, xy: np.ndarray, vel: np.ndarray, pref: np.ndarray
    ) -> np.ndarray:
        """One ORCA step: new collision-free velocities (n, 2) for `agents` at `xy` moving at
        `vel` and preferring `pref`. Positions are not advanced here (the caller integrates)."""
        sim = self._sim
        position, velocity = self.robot_xy.tolist(), self.robot_vel.tolist()
        sim.set_agent_position(self._robot, position)
        sim.set_agent_velocity(self._robot, velocity)
        sim.set_agent_pref_velocity(self._robot, velocity)
        sim.set_agent_radius(self._robot, max(self.robot_radius_for(xy), 1e-3))
        self._load(agents, xy, vel, pref)
        return self._solve(agents)

    def without_robot(
        self, agents: np.ndarray, xy: np.ndarray, vel: np.ndarray, pref: np.ndarray
    ) -> np.ndarray:
        """The velocities the same step would give with the robot absent: the counterfactual
        that attributes avoidance to the robot (ground truth only). Call right after `step`,
        with its arguments; the next `step` overwrites every agent it moves, so the simulation
        itself is unchanged. An ORCA step moves the agents and sets their velocities, never
        their preferred velocities: those `step` wrote (`pref`) are still in place, so only
        the positions and velocities are written again."""
        sim = self._sim
        sim.set_agent_position(self._robot, (-_PARK, -_PARK))
        sim.set_agent_velocity(self._robot, (0.0, 0.0))
        sim.set_agent_pref_velocity(self._robot, (0.0, 0.0))
        self._load(agents, xy, vel, None)
        return self._solve(agents)
