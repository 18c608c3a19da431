"""Collision-avoiding locomotion: ORCA (van den Berg, Guy, Lin & Manocha 2011, "Reciprocal
n-body collision avoidance") as RVO2 computes it, behind a small interface.

ORCA is anticipatory: each agent avoids velocities that would collide within `time_horizon`,
given the others' current velocities, so a person swerves from a robot driving at them seconds
before contact. The robot is one ORCA agent whose position and velocity are overwritten every
step from the simulator (its own ORCA solution is never used). ORCA assumes the other side does
half the avoiding; the robot does none, so its radius is inflated while it closes on anyone,
and not while it stands or moves away, so that a robot standing 0.7 m beside a path (radius sum
0.3 + ~0.22 m) does not make people swerve.

RVO2 computes in float32 and cannot remove agents: we keep positions in float64 ourselves,
write them in before every step, and park freed agents far away for reuse. RVO2 rebuilds its
k-d trees and ORCA lines at every step but keeps the order of the tree's agent list, which
decides between neighbours at exactly equal distances; `copy.deepcopy` of a Locomotion holds
the agents with that order forgotten (pyrvo's simulator can only be rebuilt, agent by agent),
so a copy steps as the original only once the original has forgotten it too (`renew`).
Neighbour search is RVO2's k-d tree, so the cost grows about linearly with the number of
agents at a fixed density. Two implementations give the same floats: pyrvo (RVO2's C++) and
`orca` (RVO2 transcribed and compiled with numba, over arrays); see `Locomotion`."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from handing_sim.core.geometry import Geometry
from handing_sim.pedestrians.params import LocomotionParams
from handing_sim.pedestrians.rvo import PyrvoSimulator

_PARK = 1.0e5  # m: parked agents sit this far away, spaced apart, out of everyone's reach
# Up to this many people, `Locomotion.robot_radius_for` tests them in plain floats (a field
# hall's few people cost more in numpy calls than in arithmetic), deciding as the arrays do
# wherever no value lies within _MARGIN (relative) of a bound: hypot and a dot product round
# differently by a few units of 1e-16 at most.
_FEW = 16
_MARGIN = 1e-9
# A crowd that can hold more people than this steps with the compiled ORCA (`Locomotion`).
COMPILED_ABOVE = 60


class Locomotion:
    """ORCA agents for people plus one robot agent, in float64 state owned by the caller.

    `compiled` chooses the ORCA: `orca.Simulator` (numba) or pyrvo (`rvo.PyrvoSimulator`).
    Both give the same velocities bit for bit; the compiled one costs less per step from a few
    tens of people on, and about 0.75 s more per process (`rvo`'s docstring), so a crowd picks
    it when it can hold more than COMPILED_ABOVE people."""

    def __init__(
        self, geometry: Geometry, params: LocomotionParams, compiled: bool = False
    ) -> None:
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
        self.compiled = compiled
        self._sim = self._new_sim()
        self._robot = self._sim.add_agent((-_PARK, -_PARK))
        self._sim.place(self._robot, (-_PARK, -_PARK), max_speed=5.0)
        self._free: list[int] = []
        self._parked = 0
        self.robot_xy = np.array([-_PARK, -_PARK])
        self.robot_vel = np.zeros(2)
        self.robot_base_radius = 0.0

    def _new_sim(self) -> Any:
        p = self.params
        settings = (
            self.dt,
            p.neighbor_dist.value,
            int(p.max_neighbors.value),
            p.time_horizon.value,
            p.time_horizon_obst.value,
            0.2,
            2.0,
        )
        if self.compiled:
            # Imported here: numba's import is what a pyrvo crowd saves.
            from handing_sim.pedestrians import orca

            return orca.Simulator(*settings, orca.Obstacles(self._obstacles))
        return PyrvoSimulator(*settings, self._obstacles)

    def __deepcopy__(self, memo: dict[int, Any]) -> Locomotion:
        clone = object.__new__(Locomotion)
        memo[id(self)] = clone
        for name, value in vars(self).items():
            if name != "_sim":
                setattr(clone, name, copy.deepcopy(value, memo))
        clone._sim = self._sim.renewed_copy()
        return clone

    def renew(self) -> None:
        """Forget the order of the ORCA k-d tree's agent list, as a copy (`copy.deepcopy`)
        holds none. RVO2 keeps that order from step to step, each build reordering it in
        place, and neighbours at exactly equal distances (float32) are taken in it, so a
        copy and its original could step apart when such ties occur; after `renew` they
        step alike. A trial renews its crowd where another condition may take a copy of it
        (TrialSession.start), so that a trial run from a shared prefix and one run alone
        are the same."""
        self._sim.renew()

    def add(self, xy: np.ndarray, radius: float, max_speed: float) -> int:
        """An agent at `xy` (reusing a parked one when possible); returns its handle."""
        at = (float(xy[0]), float(xy[1]))
        agent = self._free.pop() if self._free else self._sim.add_agent(at)
        self._sim.place(agent, at, float(radius), float(max_speed))
        return agent

    def remove(self, agent: int) -> None:
        """Park `agent` far away for reuse (ORCA's agents are numbered and never deleted)."""
        self._parked += 1
        self._sim.place(agent, (_PARK + 10.0 * self._parked, _PARK))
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

    def step(
        self, agents: np.ndarray, xy: np.ndarray, vel: np.ndarray, pref: np.ndarray
    ) -> np.ndarray:
        """One ORCA step: new collision-free velocities (n, 2) for `agents` at `xy` moving at
        `vel` and preferring `pref`. Positions are not advanced here (the caller integrates)."""
        (x, y), (vx, vy) = self.robot_xy.tolist(), self.robot_vel.tolist()
        radius = max(self.robot_radius_for(xy), 1e-3)
        return self._sim.solve(agents, xy, vel, pref, self._robot, (x, y, vx, vy, radius))

    def without_robot(
        self, agents: np.ndarray, xy: np.ndarray, vel: np.ndarray, which: np.ndarray
    ) -> np.ndarray:
        """The velocities (len(which), 2) that the same step would give the agents
        `agents[which]` with the robot absent: the counterfactual that attributes avoidance to
        the robot (ground truth only). Call right after `step`, with its arguments; the next
        `step` overwrites every agent it moves, so the simulation itself is unchanged. An ORCA
        step moves the agents and sets their velocities, never their preferred velocities:
        those `step` wrote are still in place, so only the positions and velocities are
        written again. The compiled ORCA solves only the agents asked for, in a tree built as
        a whole step builds it (which reorders the tree's agent list as RVO2's step would);
        pyrvo solves everyone."""
        return self._sim.solve(agents, xy, vel, None, self._robot, _ROBOT_AWAY, which)


# The robot out of everyone's reach, standing, its radius kept.
_ROBOT_AWAY = (-_PARK, -_PARK, 0.0, 0.0, -1.0)
