"""The default pedestrian model: arrivals, perception, decisions and ORCA locomotion at 10 Hz.

Data flow: `step(t, giver, robot_xy, robot_vel)` (10 Hz) spawns due arrivals, lets each person
perceive the giver's appearance and decide, turns intents into preferred velocities, runs one
ORCA step with the robot as an agent, and returns the frozen `CrowdState` the simulation writes
into its bodies until the next step (handing_sim.pedestrians.model). The crowd never receives a
condition, controller, plan or track, and never sees the physics engine."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from functools import cached_property
from operator import itemgetter

import numpy as np

from handing_sim.core.geometry import Geometry
from handing_sim.pedestrians.anticipation import give_way
from handing_sim.pedestrians.behaviour import Intent, Mind, Mode, stirs
from handing_sim.pedestrians.flows import FlowConfig, GroupArrival, Traits, draw_group
from handing_sim.pedestrians.hall_in_use import WalkedPast
from handing_sim.pedestrians.locomotion import COMPILED_ABOVE, Locomotion
from handing_sim.pedestrians.log import BehaviourStep, PersonRecord
from handing_sim.pedestrians.model import CrowdState
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.pedestrians.percept import (
    Body,
    GiverAppearance,
    heading_of,
    headings_of,
    perceive_all,
    perceive_table_compiled,
)
from handing_sim.pedestrians.social import common_focus, look_hazard, seen_standing

_SPAWN_CLEARANCE = 0.6  # m: an entry point must be this clear of others (two body radii + gap)
# From this many people detouring at once, their preferred velocities are computed as arrays
# (`Crowd._detours`), below one by one in plain floats (`Crowd._detour`): the same floats.
_MANY_DETOURS = 6


# Reflexive avoidance of the giver is logged while it is within 3 m (a person's collision
# avoidance acts mostly inside ~3 m; Karamouzas et al. 2014's tau0 = 3 s).
DEFLECTION_RANGE = 3.0  # m
# Up to this many people, who is within DEFLECTION_RANGE is tested in plain floats
# (`near_robot`), beyond for all at once in numpy: the same floats either way.
_FEW_NEAR = 24


def near_robot(positions: list[list[float]], rx: float, ry: float) -> list[bool]:
    """Whether each of `positions` (x, y) is within DEFLECTION_RANGE of the robot at (rx, ry):
    `row_norms(xy - robot) <= DEFLECTION_RANGE` in plain floats, the same floats (the same
    differences and squares, numpy's sum of a row's two squares is their one addition, and
    sqrt is IEEE-exact), without numpy's per-call cost on a few rows."""
    out = []
    for x, y in positions:
        dx, dy = x - rx, y - ry
        out.append(math.sqrt(dx * dx + dy * dy) <= DEFLECTION_RANGE)
    return out


def within_range(xy: np.ndarray, rx: float, ry: float) -> list[bool]:
    """`near_robot` for the rows of `xy` (n, 2): in plain floats for a few people, beyond
    _FEW_NEAR in numpy for all at once, the same floats (x - rx, its square, the sum of the two
    squares and sqrt are each one IEEE operation either way)."""
    if len(xy) <= _FEW_NEAR:
        return near_robot(xy.tolist(), rx, ry)
    dx, dy = xy[:, 0] - rx, xy[:, 1] - ry
    return (np.sqrt(dx * dx + dy * dy) <= DEFLECTION_RANGE).tolist()


def _carried_rows(before: dict[int, int], pids: list[int]) -> tuple[np.ndarray, list[int]]:
    """For the people `pids` now, the row each held before (`before`: pid -> row), -1 for a
    newcomer, and the positions of the newcomers: what a table of the people before gives
    the table of the people now, the newcomers' rows to be filled in."""
    rows = [before.get(pid, -1) for pid in pids]
    return np.array(rows, dtype=np.intp), [k for k, r in enumerate(rows) if r < 0]


@dataclass
class _Person:
    pid: int
    group: int
    agent: int
    body: Body
    traits: Traits
    goal: np.ndarray
    mind: Mind
    xy: np.ndarray
    vel: np.ndarray = field(default_factory=lambda: np.zeros(2))
    yaw: float = 0.0
    partner: int | None = None
    vel_history: deque = field(default_factory=lambda: deque(maxlen=8))
    deflection: float = 0.0  # m, running sideways displacement by avoidance of the giver

    @cached_property
    def constants(self) -> tuple[float, ...]:
        """The columns of `_Roster` that hold floats, in its fields' order, then what the
        compiled percepts read of the body (a person's goal, traits and body never change)."""
        body, (gx, gy) = self.body, self.goal.tolist()
        return (
            self.traits.free_speed,
            gx,
            gy,
            self.traits.height,
            body.shoulder_half,
            body.shoulder_height,
            body.arm_length,
            body.wrist_height,
            body.eye_height,
            body.comfortable_height,
        )


@dataclass(frozen=True, eq=False)
class _Roster:
    """What the 10 Hz step reads of each person that stays fixed while the same people are in
    the hall, as arrays in the order of `Crowd._people`."""

    pids: list[int]
    agents: np.ndarray  # (n,) ORCA agent handles
    free_speed: np.ndarray  # (n,) m/s
    goals: np.ndarray  # (n, 2)
    partners: np.ndarray  # (n, n) bool: row k's walking partner, who it does not anticipate
    paired: list[int]  # the rows whose walking partner is in the hall too, ascending
    # What CrowdState shows of them (read-only: every state of these people shares them).
    ids: np.ndarray  # (n,) int64
    heights: np.ndarray
    shoulder_half: np.ndarray
    shoulder_height: np.ndarray
    arm_length: np.ndarray
    wrist_height: np.ndarray

    # Kept to build the next roster from: pid -> row, and the float columns as one table.
    index: dict[int, int]
    table: np.ndarray  # (n, 10): _Person.constants, row by row

    @cached_property
    def bodies(self) -> np.ndarray:
        """Every body as `percept.body_columns` has it (n, 4), for the compiled percepts."""
        return np.ascontiguousarray(self.table[:, [8, 4, 5, 9]])

    @classmethod
    def of(cls, people: list[_Person], previous: _Roster | None = None) -> _Roster:
        """The roster of `people`; the rows of those in `previous` (the roster before the
        last arrivals and departures) are copied from it rather than gathered again (the
        same floats: a person's constants never change)."""
        n = len(people)
        pids = [p.pid for p in people]
        index = {pid: k for k, pid in enumerate(pids)}
        partners = np.zeros((n, n), dtype=bool)
        paired = []
        for k, p in enumerate(people):
            if p.partner is not None and p.partner in index:
                partners[k, index[p.partner]] = True
                paired.append(k)
        src, fresh = _carried_rows({} if previous is None else previous.index, pids)
        if len(fresh) == n:
            # Every person's constants in one array (one pass over the people, not one per
            # column); each column copied out whole, C-contiguous as when built one by one.
            table = np.array([p.constants for p in people], dtype=float).reshape(n, 10)
            agents = np.array([p.agent for p in people])
        else:
            assert previous is not None
            table = previous.table[src]
            agents = previous.agents[src]
            if fresh:
                table[fresh] = np.array([people[k].constants for k in fresh], dtype=float)
                agents[fresh] = [people[k].agent for k in fresh]
        return cls(
            pids,
            agents,
            table[:, 0].copy(),
            table[:, 1:3].copy(),
            partners,
            paired,
            np.array(pids, dtype=np.int64),
            *(table[:, k].copy() for k in range(3, 8)),
            index,
            table,
        )


def ahead_below(dx: float, dy: float, ux: float, uy: float, limit: float) -> bool:
    """Whether `np.dot([dx, dy], [ux, uy]) < limit`, with np.dot (BLAS, which may round
    otherwise than plain floats, as with a fused multiply-add) called only when the plain-float
    dot is within 1e-6 of `limit`: the two differ by a few units in the last place of the
    products (1e-14 for a hall's metres), so farther out they fall on the same side."""
    along = dx * ux + dy * uy
    if abs(along - limit) > 1e-6:
        return along < limit
    return float(np.dot(np.array([dx, dy]), np.array([ux, uy]))) < limit


class Crowd:
    """The people in the hall, driven by flows, their minds and ORCA."""

    def __init__(
        self,
        geometry: Geometry,
        flow: FlowConfig,
        params: PedestrianParams,
        rng: np.random.Generator,
        capacity: int,
        time_slot: str,
    ) -> None:
        self.geometry, self.flow, self.params, self.rng = geometry, flow, params, rng
        self.capacity = int(capacity)  # the most people in the hall at once
        self.dt = params.locomotion.time_step.value
        self._rate = flow.rate(time_slot)
        self._loco = Locomotion(geometry, params.locomotion, self.capacity > COMPILED_ABOVE)
        self._people: dict[int, _Person] = {}
        self._queue: deque[GroupArrival] = deque()
        self._next_arrival: float | None = None
        self._next_pid = 0
        self._next_group = 0
        self._t_step: float | None = None
        self._giver: GiverAppearance | None = None
        self._state: CrowdState | None = None  # see state(); None once the people change
        self._roster: _Roster | None = None  # see _roster_arrays(); None once they change
        self._last_roster: _Roster | None = None  # the last one built, to build the next from
        # The last step's people (pids), positions and velocities: see _positions_velocities().
        self._moved: tuple[list[int], np.ndarray, np.ndarray] | None = None
        self.log: dict[int, PersonRecord] = {}

    # -- arrivals -------------------------------------------------------------------------
    def _new_person(
        self,
        t: float,
        xy: np.ndarray,
        goal: np.ndarray,
        traits: Traits,
        group: int,
        entrance: str,
        goal_name: str,
    ) -> _Person:
        pid = self._next_pid
        self._next_pid += 1
        body = Body.from_height(traits.height, self.params.body)
        # Each person draws from their own Generator, so one person's draws never shift another's.
        own = self.rng.spawn(1)[0]
        record = PersonRecord(
            pid,
            group,
            None,
            entrance,
            goal_name,
            traits.height,
            traits.free_speed,
            traits.willingness,
            traits.hurry,
            traits.curiosity,
            t,
        )
        agent = self._loco.add(
            xy, body.radius, traits.free_speed * self.params.locomotion.max_speed_factor.value
        )
        d = goal - xy
        person = _Person(
            pid,
            group,
            agent,
            body,
            traits,
            goal.astype(float),
            Mind(record, traits, body, self.params, own),
            xy.astype(float).copy(),
            yaw=math.atan2(d[1], d[0]),
        )
        self._state = self._roster = None
        self._people[pid] = person
        self.log[pid] = record
        return person

    def _clear(self, points: np.ndarray, xy: np.ndarray | None = None) -> bool:
        """Whether `points` (k, 2) are clear of everyone in the hall (at `xy`, when the caller
        has their positions already)."""
        if not self._people:
            return True
        if xy is None:
            xy = self._positions(list(self._people.values()))
        # The norm of each difference as np.linalg.norm takes it (the root of the sum of the
        # two squares), one point at a time: no (k, n, 2) array.
        for px, py in points.tolist():
            dx, dy = xy[:, 0] - px, xy[:, 1] - py
            if not np.all(np.sqrt(dx * dx + dy * dy) >= _SPAWN_CLEARANCE):
                return False
        return True

    def _spawn_group(self, g: GroupArrival, t: float, starts: np.ndarray) -> list[_Person]:
        group = self._next_group
        self._next_group += 1
        members = [
            self._new_person(t, starts[k], g.goals[k], g.traits[k], group, g.entrance, g.goal)
            for k in range(len(g.traits))
        ]
        if len(members) == 2:
            a, b = members
            a.partner, b.partner = b.pid, a.pid
            a.mind.record.partner_id, b.mind.record.partner_id = b.pid, a.pid
        return members

    def _spawn_due(self, t: float, xy: np.ndarray | None = None) -> None:
        """Let in the groups due by `t` whose way in is clear (`xy`: the positions of
        everyone in the hall, when the caller has them)."""
        if self._next_arrival is None:
            self._next_arrival = t + (
                self.rng.exponential(1 / self._rate) if self._rate > 0 else math.inf
            )
        while self._next_arrival <= t:
            self._queue.append(
                draw_group(
                    self.flow,
                    self.geometry,
                    self._next_arrival,
                    self.rng,
                    spacing=self.params.pair.spacing.value,
                )
            )
            self._next_arrival += self.rng.exponential(1 / self._rate)
        if not self._queue:
            return
        # Groups wait at the door while it is crowded or the hall holds `capacity` people.
        waiting: deque[GroupArrival] = deque()
        while self._queue:
            g = self._queue.popleft()
            if not self._room_for(len(g.traits)):
                waiting.append(g)
                continue
            if xy is None and self._people:  # everyone's positions, gathered once
                xy = self._positions(list(self._people.values()))
            if self._clear(g.starts, xy):
                members = self._spawn_group(g, t, g.starts)
                if xy is not None:
                    xy = np.concatenate([xy, self._positions(members)])
            else:
                waiting.append(g)
        self._queue = waiting

    def _room_for(self, n: int) -> bool:
        return len(self._people) + n <= self.capacity

    def populate(self, t: float, n: int) -> int:
        """Place up to `n` lone walkers at random points along their routes (a hall already in
        use); returns how many were placed."""
        placed = 0
        for _ in range(20 * n):
            if placed >= n or not self._room_for(1):
                break
            g = draw_group(self.flow, self.geometry, t, self.rng, size=1)
            f = self.rng.uniform(0.05, 0.95)
            xy = g.starts[0] + f * (g.goals[0] - g.starts[0])
            if not self.geometry.free(xy[None], 0.3)[0] or not self._clear(xy[None]):
                continue
            self._spawn_group(g, t, xy[None])
            placed += 1
        return placed

    def _despawn(self, t: float, people: list[_Person], xy: np.ndarray) -> np.ndarray:
        """Remove those of `people` (at `xy`) who left the walkable area or reached their goal;
        returns the positions of those who stay."""
        radius = self.params.locomotion.goal_radius.value
        if not people:
            return xy
        out = ~self.geometry.walkable(xy, -0.2)
        to_goal = xy - self._roster_arrays(people).goals
        leaving = out | (np.hypot(to_goal[:, 0], to_goal[:, 1]) <= radius)
        gone = [p.pid for p, g in zip(people, leaving.tolist(), strict=True) if g]
        for pid in gone:
            self._state = self._roster = None
            p = self._people.pop(pid)
            p.mind.record.left_t = t
            self._loco.remove(p.agent)
            if p.partner is not None and p.partner in self._people:
                self._people[p.partner].partner = None
        return xy[~leaving] if gone else xy

    # -- the 10 Hz step -------------------------------------------------------------------
    def _roster_arrays(self, people: list[_Person]) -> _Roster:
        """The per-person constants the step reads as arrays, rebuilt when the people change."""
        roster = self._roster
        if roster is None or roster.pids != [p.pid for p in people]:
            roster = _Roster.of(people, self._last_roster)
            self._roster = self._last_roster = roster
        return roster

    def step(
        self, t: float, giver: GiverAppearance | None, robot_xy: np.ndarray, robot_vel: np.ndarray
    ) -> CrowdState:
        """Advance the crowd to time `t` and choose everyone's velocity for the next step."""
        t_prev = self._t_step
        people = list(self._people.values())
        pids = list(self._people)
        xy, vel = self._positions_velocities(people, pids)
        if t_prev is not None:
            # Everyone at once: the same x + v h, coordinate by coordinate, as person by person.
            xy = xy + vel * (t - t_prev)
            for p, row in zip(people, xy, strict=True):
                p.xy = row
        self._t_step = float(t)
        self._state = None
        self._giver = giver
        self._spawn_due(t, self._despawn(t, people, xy))
        if not self._people:
            return self.state()
        if list(self._people) != pids:  # someone left or arrived
            people = list(self._people.values())
            xy, vel = self._rows_after(people, pids, xy, vel)
        roster = self._roster_arrays(people)
        pp = self.params
        dt = self.dt if t_prev is None else max(t - t_prev, 1e-9)
        yaw = np.array([p.yaw for p in people], dtype=float)
        minds = [p.mind for p in people]
        if giver is not None:
            if t_prev is not None:
                self._hear(t_prev, t, xy, minds, giver)
            intents = self._decide(t, dt, people, minds, xy, vel, yaw, giver, roster)
        else:
            intents = [m.intent for m in minds]
        if pp.social.enabled.value:
            self._social(t, dt, people, intents, xy, vel, yaw)
        # Who acts on a decision this step: those not walking on, and walkers copying a
        # partner who is not (`_leader`); the preferred velocities and the log read both.
        acting = [k for k, intent in enumerate(intents) if intent.mode is not Mode.WALK]
        copying = self._copying(people, intents, roster)
        pref = self._preferred_all(people, intents, giver, xy, roster, acting, copying)
        if pp.anticipation.enabled.value:
            pref = self._anticipate(people, pref, xy, vel, yaw, roster)
        for p, row in zip(people, pref, strict=True):
            if p.partner is not None:  # only a partner's history is ever read (_follow)
                p.vel_history.append(row.copy())
        self._loco.set_robot(robot_xy, robot_vel, giver.radius if giver is not None else 0.3)
        agents = roster.agents
        new = self._loco.step(agents, xy, vel, pref)
        self._log_deflection(t, people, agents, xy, vel, pref, new, robot_xy, dt)
        self._log_behaviour(t, people, intents, new, xy, vel, acting, copying)
        speed = np.hypot(new[:, 0], new[:, 1])
        heading = np.arctan2(new[:, 1], new[:, 0])
        rows = zip(people, new, intents, (speed > 0.2).tolist(), heading.tolist(), strict=True)
        for p, v, i, moving, facing in rows:
            p.vel = v
            if moving:
                p.yaw = facing
            elif i.mode is Mode.OBSERVE and p.mind.look_point is not None:
                d = p.mind.look_point - p.xy
                p.yaw = math.atan2(d[1], d[0])
            elif giver is not None and i.mode in (Mode.OBSERVE, Mode.STOP_TAKE, Mode.TURN_BACK):
                d = giver.position - p.xy
                p.yaw = math.atan2(d[1], d[0])
        # The state shows where everyone is (`xy`, where the step began) and the velocities
        # just chosen (`new`, of which each p.vel is a row): the arrays themselves, not copies.
        self._state = self._state_of(people, xy, new)
        self._moved = (roster.pids, xy, new)
        return self._state

    def _decide(
        self,
        t: float,
        dt: float,
        people: list[_Person],
        minds: list[Mind],
        xy: np.ndarray,
        vel: np.ndarray,
        yaw: np.ndarray,
        giver: GiverAppearance,
        roster: _Roster,
    ) -> list[Intent]:
        """Everyone's intent after perceiving `giver`: `Mind.update` with the percept, for
        those whose update can change something."""
        pp = self.params
        # A mind that holds a flyer or gave up keeps its intent (Mind.update): no percept.
        active = [not m.settled for m in minds]
        heard = [m.last_please for m in minds]
        if not self._loco.compiled:
            percepts = perceive_all(
                t,
                xy,
                vel,
                yaw.tolist(),
                [p.body for p in people],
                [p.traits.free_speed for p in people],
                heard,
                giver,
                pp.perception,
                pp.obstruction,
                active,
            )
        else:
            # The bodies and walking speeds as the roster holds them (the same floats).
            table = perceive_table_compiled(
                t,
                xy,
                vel,
                yaw,
                roster.bodies,
                roster.free_speed,
                heard,
                giver,
                pp.perception,
                pp.obstruction,
                active,
            )
            who = table.who.tolist()
            calm = np.array([minds[k].calm for k in who], dtype=bool)
            skip = None
            if calm.any():
                # A calm mind whose percept does not stir it changes nothing in its update:
                # neither is built nor run (the arrays decide for all, `stirs`).
                walking = np.array([minds[k].intent.mode is Mode.WALK for k in who], dtype=bool)
                skip = calm & ~stirs(table, walking, pp)
                for k in table.who[skip].tolist():
                    active[k] = False
            percepts = table.percepts(len(xy), skip)
        # A walker who sees no giver changes nothing in `Mind.update` (Mind.idle): skipped.
        intents = [m.intent for m in minds]
        for k in [k for k, go in enumerate(active) if go]:
            m, percept = minds[k], percepts[k]
            if percept is not None or not m.idle:
                intents[k] = m.update(t, dt, percept)
        return intents

    def _positions_velocities(
        self, people: list[_Person], pids: list[int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Everyone's position and velocity (n, 2) each: while the same people are in the hall
        as at the last step's end, that step's arrays themselves (each person's p.xy and p.vel
        are their rows, and only `step` sets either: the arrays are read-only in the state,
        and a person's id is never reused), else gathered from the people."""
        moved = self._moved
        if moved is not None and moved[0] == pids:
            return moved[1], moved[2]
        return self._positions(people), self._velocities(people)

    def _rows_after(
        self, people: list[_Person], pids: list[int], xy: np.ndarray, vel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Everyone's position and velocity (n, 2) after arrivals and departures: the rows of
        those who were in the hall as `pids` copied from `xy` and `vel` (their p.xy and p.vel),
        the newcomers' gathered from them."""
        if not pids:
            return self._positions(people), self._velocities(people)
        src, fresh = _carried_rows({pid: k for k, pid in enumerate(pids)}, [p.pid for p in people])
        out_xy, out_vel = xy[src], vel[src]
        if fresh:
            out_xy[fresh] = self._positions([people[k] for k in fresh])
            out_vel[fresh] = self._velocities([people[k] for k in fresh])
        return out_xy, out_vel

    @staticmethod
    def _positions(people: list[_Person]) -> np.ndarray:
        """Everyone's position (n, 2)."""
        return np.array([p.xy for p in people], dtype=float).reshape(len(people), 2)

    @staticmethod
    def _velocities(people: list[_Person]) -> np.ndarray:
        """Everyone's velocity (n, 2)."""
        return np.array([p.vel for p in people], dtype=float).reshape(len(people), 2)

    def _hear(
        self, t_prev: float, t: float, xy: np.ndarray, minds: list[Mind], giver: GiverAppearance
    ) -> None:
        """`hear` for everyone: the latest "Please" in (t_prev, t] reaches those in earshot."""
        heard = [p for p in giver.please_times if t_prev < p <= t]
        if not heard:
            return
        latest = max(heard)
        d = np.hypot(giver.position[0] - xy[:, 0], giver.position[1] - xy[:, 1])
        near = (d <= self.params.perception.earshot.value).tolist()
        for m, within in zip(minds, near, strict=True):
            if within:
                m.hear(latest)

    def _social(
        self,
        t: float,
        dt: float,
        people: list[_Person],
        intents: list[Intent],
        xy: np.ndarray,
        vel: np.ndarray,
        yaw: np.ndarray,
    ) -> None:
        """Mechanism k (docs/model.md section 5): each walker who may still stop counts the
        people it sees standing and looking at the same point, and stops to look there with
        the hazard that count sets. Only positions, speeds and facings are read (`xy`, `vel`,
        `yaw`: everyone's at the step's start)."""
        sp = self.params.social
        # Only a mind looking somewhere has a look to end (`look_over` does nothing to others).
        for k in [k for k, p in enumerate(people) if p.mind.look_point is not None]:
            mind = people[k].mind
            mind.look_over(t)
            if mind.intent is not intents[k] and mind.intent.mode is Mode.WALK:
                intents[k] = mind.intent
        speed = np.hypot(vel[:, 0], vel[:, 1])
        standing = (speed < sp.standing_speed.value).tolist()
        if not any(standing):
            return
        # Everyone on the move looks first; only those who see someone standing are asked
        # whether social influence can still stop them (each viewer's row is its own, so the
        # same rows and the same walkers, in the same order, as asking everyone first).
        viewers = [k for k, still in enumerate(standing) if not still]
        if not viewers:
            return
        facing = np.array([np.cos(yaw), np.sin(yaw)]).T.copy()  # as np.stack(axis=1), C order
        heading = headings_of(vel, yaw, speed)
        fov = self.params.perception.fov_half_angle.value
        if self._loco.compiled:
            from handing_sim.pedestrians import social_compiled

            them, seen = social_compiled.seen_standing(
                xy,
                speed,
                heading,
                np.array(viewers, dtype=np.int64),
                sp.standing_speed.value,
                sp.range.value,
                math.cos(fov),
            )
        else:
            them, seen = seen_standing(xy, speed, heading, fov, sp, np.array(viewers))
        rows = [
            r for r in np.flatnonzero(seen.any(axis=1)).tolist() if people[viewers[r]].mind.may_look
        ]
        if not rows:
            return
        # Each looker's row of `seen` by its bytes, sliced from one copy of the rows.
        mask = seen[rows]
        raw, width = mask.tobytes(), mask.shape[1]
        keyed = [
            (viewers[r], raw[i * width : (i + 1) * width], mask[i]) for i, r in enumerate(rows)
        ]
        # Walkers who see the same standing people see the same focus: each set's once.
        focus = self._foci({key: row for _, key, row in keyed}, them, xy, facing)
        # Each set's chance of stopping within dt, once: its walkers draw against the same one.
        chance = {}
        for key, (n, _) in focus.items():
            h = look_hazard(n, sp)
            chance[key] = 1.0 - math.exp(-h * dt) if h > 0.0 else None
        for k, key, _ in keyed:
            p_stop = chance[key]
            mind = people[k].mind
            if p_stop is not None and mind.rng.random() < p_stop:
                point = focus[key][1]
                intents[k] = mind.look(t, point, float(mind.rng.exponential(sp.look_mean.value)))

    def _foci(
        self, sets: dict[bytes, np.ndarray], them: np.ndarray, xy: np.ndarray, facing: np.ndarray
    ) -> dict[bytes, tuple[int, np.ndarray]]:
        """`common_focus` of each set of standing people (a mask over `them`, by its bytes):
        one by one, or in a crowd on the compiled ORCA (numba is loaded) all in one batch
        (`social_compiled.common_foci`), which gives the same foci."""
        tolerance = self.params.social.gaze_tolerance.value
        if not self._loco.compiled:
            return {
                key: common_focus(xy[them[row]], facing[them[row]], tolerance)
                for key, row in sets.items()
            }
        if not sets:
            return {}
        from handing_sim.pedestrians.social_compiled import common_foci

        mask = np.array(list(sets.values()))
        # Row by row, each set's members in index order, as xy[them[row]] takes them.
        members = them[np.nonzero(mask)[1]]
        offsets = np.concatenate([[0], np.cumsum(mask.sum(axis=1))])
        return dict(zip(sets, common_foci(members, offsets, xy, facing, tolerance), strict=True))

    def _anticipate(
        self,
        people: list[_Person],
        pref: np.ndarray,
        xy: np.ndarray,
        vel: np.ndarray,
        yaw: np.ndarray,
        roster: _Roster,
    ) -> np.ndarray:
        """Mechanism j (docs/model.md section 5): the walker due to pass second gives way more,
        from the others' positions and velocities, before ORCA."""
        speed = np.hypot(pref[:, 0], pref[:, 1])
        going = speed > 1e-9
        # Along the preferred velocity, or where the body walks (or faces) when it prefers none
        # (when all prefer one, the same quotients without the bodies' headings).
        if going.all():
            heading = pref / speed[:, None]
        else:
            heading = np.where(
                going[:, None],
                pref / np.where(going, speed, 1.0)[:, None],
                headings_of(vel, yaw, np.hypot(vel[:, 0], vel[:, 1])),
            )
        return give_way(
            xy,
            vel,
            pref,
            heading,
            roster.partners,
            self.params.perception.fov_half_angle.value,
            self.params.anticipation,
            self._loco.compiled,
        )

    def _log_deflection(
        self,
        t: float,
        people: list[_Person],
        agents: np.ndarray,
        xy: np.ndarray,
        vel: np.ndarray,
        pref: np.ndarray,
        new: np.ndarray,
        robot_xy: np.ndarray,
        dt: float,
    ) -> None:
        """Ground truth only (never read by the model): integrate the sideways part of the
        velocity change the robot's presence caused (ORCA's answer with the robot minus its
        answer for the same moment without it), while the robot is within DEFLECTION_RANGE."""
        rx, ry = np.asarray(robot_xy).tolist()
        near = within_range(xy, rx, ry)
        if not any(near):
            for p in people:
                p.deflection = 0.0
            return
        # Plain floats, person by person: the same operations as on their 2-vectors.
        speeds = np.hypot(pref[:, 0], pref[:, 1]).tolist()
        # Only those near the robot and walking are logged, so only they are solved again.
        wanted = [k for k, (c, v) in enumerate(zip(near, speeds, strict=True)) if c and v >= 0.3]
        logged = set(wanted)
        for k, p in enumerate(people):
            if k not in logged:
                p.deflection = 0.0
        if not wanted:
            return
        alone = self._loco.without_robot(agents, xy, vel, np.array(wanted, dtype=int))
        rows = zip(
            wanted,
            pref[wanted].tolist(),
            xy[wanted].tolist(),
            new[wanted].tolist(),
            alone.tolist(),
            strict=True,
        )
        t = float(t)
        for k, (px, py), (x, y), (ax, ay), (bx, by) in rows:
            p, speed = people[k], speeds[k]
            nx, ny = -py / speed, px / speed
            # Signed away from the robot: a push toward it is no avoidance of it.
            away = -1.0 if (rx - x) * nx + (ry - y) * ny > 0 else 1.0
            p.deflection += away * ((ax - bx) * nx + (ay - by) * ny) * dt
            rec = p.mind.record
            shown = max(0.0, p.deflection)
            rec.giver_deflection_m = max(rec.giver_deflection_m, shown)
            rec.deflection_trace.append((t, shown))

    def _log_behaviour(
        self,
        t: float,
        people: list[_Person],
        intents: list[Intent],
        vel: np.ndarray,
        xy: np.ndarray,
        prior: np.ndarray,
        acting: list[int],
        copying: list[int],
    ) -> None:
        """Ground truth only: how each person carries out a decision (the mode, own or copied
        from a partner, the speed, and where they walk, from which a detour's shift is read).
        `vel`: the velocities just chosen; `xy` and `prior`: where everyone is and the velocity
        they walked into the step with (the rows of each p.xy and p.vel); `acting` and
        `copying`: the rows acting on a decision of their own and those copying a partner's
        (`step`)."""
        # (k, person, mode, following, side) of those acting on a decision, in row order.
        logged = [(k, people[k], intents[k].mode, False, intents[k].side) for k in acting]
        if copying:
            for k in copying:
                leader = self._leader(people[k]).mind.intent  # type: ignore[union-attr]
                logged.append((k, people[k], leader.mode, True, leader.side))
            logged.sort(key=itemgetter(0))
        if not logged:
            return
        # The logged rows only: np.hypot element by element gives the same floats whichever
        # rows it is given.
        which = [entry[0] for entry in logged]
        speeds = np.hypot(vel[which, 0], vel[which, 1]).tolist()
        rows = zip(logged, speeds, xy[which].tolist(), prior[which].tolist(), strict=True)
        t = float(t)
        giver = self._giver
        gx, gy = giver.position.tolist() if giver is not None else (0.0, 0.0)
        for (_, p, mode, following, side), speed, (x, y), (vx, vy) in rows:
            # Away from the giver is the side of my walking direction it is not on now: the
            # side the person goes round it as walked, which is the decided side (`side` +1:
            # the giver passes on my left) unless the giver moved across the path or the walk
            # was pushed round its other side. Standing (under 0.1 m/s), there is no walking
            # direction to judge it by.
            cross = vx * (gy - y) - vy * (gx - x)
            moving = giver is not None and vx * vx + vy * vy >= 0.01 and cross != 0.0
            away = (-1.0 if cross > 0.0 else 1.0) if moving else -side
            p.mind.record.behaviour_trace.append(
                BehaviourStep(t, mode.value, following, speed, x, y, vx, vy, away)
            )

    def _preferred_all(
        self,
        people: list[_Person],
        intents: list[Intent],
        giver: GiverAppearance | None,
        xy: np.ndarray,
        roster: _Roster,
        acting: list[int],
        copying: list[int],
    ) -> np.ndarray:
        """Everyone's preferred velocity (n, 2): straight to the goal at the free speed for
        those walking on their own (all rows at once), `_preferred` for the others: the rows
        `acting` on a decision of their own and those `copying` a partner's (`step`)."""
        to_goal = roster.goals - xy
        dist = np.maximum(np.hypot(to_goal[:, 0], to_goal[:, 1]), 1e-9)
        pref = to_goal / dist[:, None] * roster.free_speed[:, None]
        # A walker who follows no partner walks straight to the goal: its row already is
        # `_preferred`'s u * v0 (the same floats). Each other row is its own, whatever the
        # order they are filled in.
        detouring = []
        for k in acting:
            if intents[k].mode is Mode.DETOUR and giver is not None:
                detouring.append(k)
            else:
                pref[k] = self._preferred(people[k], intents[k], giver)
        for k in copying:
            pref[k] = self._preferred(people[k], intents[k], giver)
        if len(detouring) >= _MANY_DETOURS:
            assert giver is not None
            sides = np.array([intents[k].side for k in detouring], dtype=float)
            pref[detouring] = self._detours(detouring, sides, giver, xy, roster)
        else:
            for k in detouring:
                pref[k] = self._detour(people[k], intents[k].side, giver)  # type: ignore[arg-type]
        return pref

    def _preferred(self, p: _Person, intent: Intent, giver: GiverAppearance | None) -> np.ndarray:
        mode = intent.mode
        if mode is Mode.DETOUR and giver is not None:
            return self._detour(p, intent.side, giver)
        v0 = p.traits.free_speed
        to_goal = p.goal - p.xy
        u = to_goal / max(float(np.hypot(*to_goal)), 1e-9)
        if mode is Mode.WALK:
            follow = self._follow(p)
            return follow if follow is not None else u * v0
        if mode is Mode.OBSERVE and p.mind.look_point is not None:
            return np.zeros(2)
        if giver is None:
            return u * v0
        if mode is Mode.OBSERVE:
            return np.zeros(2)
        flyer = giver.flyer_position[:2]
        if mode is Mode.REACH_WALK:
            h = heading_of(p.vel, p.yaw)
            hn = np.array([-h[1], h[0]])
            aim = p.xy + hn * intent.shift_m + h * 1.5
            d = aim - p.xy
            near = float(np.hypot(*(flyer - p.xy))) < 2.0
            speed = v0 * (self.params.hand.reach_slowdown.value if near else 1.0)
            return d / max(float(np.hypot(*d)), 1e-9) * speed
        # STOP_TAKE and TURN_BACK: walk to a stand point facing the flyer, then stand.
        r_h = p.body.horizontal_reach(float(giver.flyer_position[2]))
        away = p.xy - flyer
        away = away / max(float(np.hypot(*away)), 1e-9)
        stand = flyer + away * max(0.25, 0.7 * r_h)
        off = stand - giver.position
        min_gap = giver.radius + p.body.radius + 0.05
        if float(np.hypot(*off)) < min_gap:
            stand = giver.position + off / max(float(np.hypot(*off)), 1e-9) * min_gap
        d = stand - p.xy
        dist = float(np.hypot(*d))
        if dist < 0.08:
            return np.zeros(2)
        # Slow to a stop: the speed that stops within the remaining distance at ~1 m/s^2.
        speed = min(v0, math.sqrt(2 * self.params.effort.deceleration.value * dist), dist / self.dt)
        return d / dist * speed

    def _detour(self, p: _Person, side: float, giver: GiverAppearance) -> np.ndarray:
        """DETOUR's preferred velocity: at the free speed toward a point beside the giver, off
        the line to the goal on the side away from it (`side` +1: the giver on my left), and
        1 m further along once that point is less than 0.3 m ahead. Plain floats, coordinate by
        coordinate, in the same operations as on the 2-vectors (the lengths by np.hypot and the
        one dot product by np.dot, as there), since a detour is walked over many steps."""
        (x, y), (gx, gy) = p.xy.tolist(), p.goal.tolist()
        tx, ty = gx - x, gy - y
        length = max(float(np.hypot(tx, ty)), 1e-9)
        ux, uy = tx / length, ty / length
        nx, ny = -uy, ux  # to the left of the way to the goal
        clearance = self._detour_clearance(giver)
        cx, cy = giver.position.tolist()
        wx, wy = cx - side * nx * clearance, cy - side * ny * clearance
        if ahead_below(wx - x, wy - y, ux, uy, 0.3):
            wx, wy = wx + ux * 1.0, wy + uy * 1.0
        dx, dy = wx - x, wy - y
        d = max(float(np.hypot(dx, dy)), 1e-9)
        v0 = p.traits.free_speed
        return np.array([dx / d * v0, dy / d * v0])

    def _detour_clearance(self, giver: GiverAppearance) -> float:
        """How far beside the giver's centre a detour's waypoint lies (m)."""
        obstruction = self.params.obstruction
        return giver.radius + obstruction.personal_space.value + obstruction.detour_margin.value

    def _detours(
        self,
        which: list[int],
        sides: np.ndarray,
        giver: GiverAppearance,
        xy: np.ndarray,
        roster: _Roster,
    ) -> np.ndarray:
        """`_detour` for the people `which` (rows of `xy` and `roster`, each p.xy and goal)
        with their `sides`, all at once: the same operations element by element (numpy's
        hypot is the C library's, as for one pair), so the same floats; where the waypoint's
        distance ahead lies within `ahead_below`'s margin of the switch, `ahead_below` itself
        decides."""
        x, y = xy[which, 0], xy[which, 1]
        goals = roster.goals[which]
        tx, ty = goals[:, 0] - x, goals[:, 1] - y
        length = np.maximum(np.hypot(tx, ty), 1e-9)
        ux, uy = tx / length, ty / length
        nx, ny = -uy, ux
        clearance = self._detour_clearance(giver)
        cx, cy = giver.position.tolist()
        wx, wy = cx - sides * nx * clearance, cy - sides * ny * clearance
        along = (wx - x) * ux + (wy - y) * uy
        below = along < 0.3
        for k in np.flatnonzero(np.abs(along - 0.3) <= 1e-6).tolist():
            below[k] = ahead_below(
                float(wx[k] - x[k]), float(wy[k] - y[k]), float(ux[k]), float(uy[k]), 0.3
            )
        wx = np.where(below, wx + ux * 1.0, wx)
        wy = np.where(below, wy + uy * 1.0, wy)
        dx, dy = wx - x, wy - y
        d = np.maximum(np.hypot(dx, dy), 1e-9)
        v0 = roster.free_speed[which]
        return np.stack([dx / d * v0, dy / d * v0], axis=1)

    def _leader(self, p: _Person) -> _Person | None:
        """The partner `p` copies now (`_follow`): in the hall and not walking on."""
        if p.partner is None:
            return None
        q = self._people.get(p.partner)
        return None if q is None or q.mind.intent.mode is Mode.WALK else q

    def _copying(self, people: list[_Person], intents: list[Intent], roster: _Roster) -> list[int]:
        """The rows of those walking on who copy a partner (`_leader`), ascending: only a row
        whose partner is in the hall (`roster.paired`) can."""
        walk = Mode.WALK
        return [
            k
            for k in roster.paired
            if intents[k].mode is walk and self._leader(people[k]) is not None
        ]

    def _follow(self, p: _Person) -> np.ndarray | None:
        """A partner keeps abreast of the other when the other stops, detours or turns back,
        copying its motion with a lag."""
        q = self._leader(p)
        if q is None:
            return None
        lag = round(self.params.pair.lag.value / self.dt)
        hist = q.vel_history
        lagged = hist[-1 - lag] if len(hist) > lag else (hist[0] if hist else np.zeros(2))
        to_goal = q.goal - q.xy
        u = to_goal / max(float(np.hypot(*to_goal)), 1e-9)
        n = np.array([-u[1], u[0]])
        side = 1.0 if float(np.dot(p.xy - q.xy, n)) >= 0 else -1.0
        target = q.xy + side * n * self.params.pair.spacing.value
        v = lagged + (target - p.xy) / 1.0
        cap = 1.5 * p.traits.free_speed
        s = float(np.hypot(*v))
        return v * (cap / s) if s > cap else v

    # -- what the simulation reads ------------------------------------------------------
    def state(self) -> CrowdState:
        """Everyone in the hall at the last `step` (or as placed since), built once per change."""
        if self._state is None:
            people = list(self._people.values())
            self._state = self._state_of(people, self._positions(people), self._velocities(people))
        return self._state

    def _state_of(self, people: list[_Person], xy: np.ndarray, vel: np.ndarray) -> CrowdState:
        """The state of `people` at `xy` (n, 2) moving at `vel` (n, 2): the state takes those
        arrays over (read-only from then on)."""
        roster = self._roster_arrays(people)
        stepped = self._t_step is not None
        return CrowdState(
            t=self._t_step if stepped else 0.0,  # type: ignore[arg-type]
            horizon=self.dt if stepped else 0.0,
            ids=roster.ids,
            xy=xy,
            vel=vel,
            yaw=np.array([p.yaw for p in people], dtype=float),
            heights=roster.heights,
            shoulder_half=roster.shoulder_half,
            shoulder_height=roster.shoulder_height,
            arm_length=roster.arm_length,
            wrist_height=roster.wrist_height,
            reaching=np.array(
                [p.mind.intent.reach and not p.mind.holding for p in people], dtype=bool
            ),
            hand_speed=self.params.hand.speed.value,
            reach_onset_s=self.params.hand.reach_onset.value,
        )

    def ground_truth(
        self, t: float | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(person_ids, xy (n,2), vel (n,2), heights) of the people in the hall at time `t`
        within the current 10 Hz step (default: the step's start)."""
        state = self.state()
        xy = state.xy if t is None else state.positions(t)
        return state.ids, xy, state.vel, state.heights

    def on_handover(self, person_id: int, t: float) -> None:
        """The flyer reached the hand of person `person_id`."""
        p = self._people.get(person_id)
        if p is not None and not p.mind.holding:
            self._state = None
            p.mind.on_handover(t)

    def height_of(self, person_id: int) -> float:
        """A person's true stature (m)."""
        return self.log[person_id].height

    def intent_of(self, person_id: int) -> Intent | None:
        """The current intent of a person in the hall (for tests and analysis only)."""
        p = self._people.get(person_id)
        return None if p is None else p.mind.intent

    def add_person(
        self, t: float, xy: np.ndarray, goal: np.ndarray, traits: Traits, entrance: str = "scripted"
    ) -> int:
        """Place one person with known traits (scripted scenes and tests); returns the id."""
        group = self._next_group
        self._next_group += 1
        return self._new_person(
            t,
            np.asarray(xy, dtype=float),
            np.asarray(goal, dtype=float),
            traits,
            group,
            entrance,
            "scripted",
        ).pid

    def enter_walking(
        self, group: GroupArrival, xy: np.ndarray, seen: WalkedPast | None = None
    ) -> None:
        """Place a group that arrived at `group.t` and has walked to `xy` (k, 2), walking on
        towards its goals at its free speed (a hall in use: handing_sim.pedestrians.hall_in_use).
        With `seen`, each member's mind first lives through the walk it was drawn to have had
        (`recall_walk`)."""
        first = self._next_pid
        self._spawn_group(group, group.t, np.asarray(xy, dtype=float))
        for pid in range(first, self._next_pid):
            p = self._people[pid]
            d = p.goal - p.xy
            p.vel = d / max(float(np.hypot(*d)), 1e-9) * p.traits.free_speed
            if seen is not None:
                self.recall_walk(p, group.starts[pid - first], group.t, seen)

    def recall_walk(self, p: _Person, start: np.ndarray, arrived: float, seen: WalkedPast) -> None:
        """Run `p`'s mind over the 10 Hz steps of the walk it was drawn to have had: from
        `start` at time `arrived` straight to where it stands now, at the velocity it walks on
        with, seeing the giver as `seen` has it. A person placed mid-walk has had the giver in
        view on the way (or not, if it entered behind it), so its noticing, and what noticing
        leads to (a wish to watch a robot), has had as long to happen as in a simulated
        warm-up; the percepts are those of the free walk (no hearing: the giver says nothing
        before a trial), and the intents are not acted on before `seen.now`."""
        pp, dt = self.params, self.dt
        # The simulated warm-up's steps: the first at or after the arrival (`_spawn_due`).
        k0 = math.ceil((arrived - seen.since) / dt - 1e-9)
        k1 = math.ceil((seen.now - seen.since) / dt - 1e-9)
        if k1 <= k0:
            return
        times = seen.since + np.arange(k0, k1) * dt
        span = seen.now - arrived
        share = np.clip((times - arrived) / span, 0.0, 1.0) if span > 0 else np.ones(len(times))
        xy = start + (p.xy - start) * share[:, None]
        n = len(times)
        percepts = perceive_all(
            seen.now,
            xy,
            np.tile(p.vel, (n, 1)),
            [p.yaw] * n,
            [p.body] * n,
            [p.traits.free_speed] * n,
            [None] * n,
            seen.giver,
            pp.perception,
            pp.obstruction,
        )
        for t, percept in zip(times.tolist(), percepts, strict=True):
            if p.mind.settled:  # as in `step`
                break
            p.mind.update(t, dt, None if percept is None else percept.at(t))

    def stop_arrivals(self) -> None:
        """No more arrivals (scripted scenes)."""
        self._rate = 0.0
        self._next_arrival = math.inf

    def renew(self) -> None:
        """Rebuild the ORCA simulator as a copy of this crowd would have it (`Locomotion.renew`),
        so that this crowd and any copy taken from now on step alike, bit for bit."""
        self._loco.renew()
