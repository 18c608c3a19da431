"""One control step of physics: the only owner of the 200 Hz loop.

`Stepper.control_step(t, crowd_state)` advances the world through the 20 physics steps of one
100 ms control step with the robot's setpoints (`Actuators.plan`) and the pedestrian model's
frozen `CrowdState`: it writes the setpoints into MuJoCo, moves the pedestrian bodies and hands
(`PedestrianBodies`), applies the handover rule, and returns what happened (`StepOutcome`: the
physics times the tracker samples at, the handover, who touches the robot). Nothing above it
indexes MuJoCo's arrays, nothing below it (the world, the crowd, the actuators) calls another.

Every shortcut it takes is checked, bit for bit, against the plain computation written beside it
(tests/test_stepping.py, tests/test_scripted_steps.py); `Stepper.shortcuts = False` runs the plain
ones only:

- runs of equal setpoints go to mj_step in one call (`run_plan`; plain: one step per row);
- a control step in which nobody could touch the robot or reach the flyer runs MuJoCo alone and
  places everyone once at its end (`watched_rows` is empty; plain: everyone moved and watched
  at every step). The bound: the robot's reach (`robot_reach_bound`, valid up to
  ROBOT_TILT_BOUND of tilt) plus its motion under ROBOT_ACCEL_BOUND and CONTACT_SLACK, against
  each person's body or hanging hand walking in any direction (`PedestrianBodies.within_bound`);
- otherwise only the people within that bound (and any hand in motion) are moved at every
  step, the rest placed at the step's end (`PedestrianBodies.sync` with rows; plain: all rows);
- when those moves do not depend on the physics (nobody enters or leaves, no hand reaches for
  the flyer in the clip: bodies walk straight, hands hang at rest or go back to it), they are
  computed before the first step and MuJoCo runs the steps with them in one call
  (`Stepper._run_scripted`, `World.advance_scripted`: mujoco.rollout); the handover rule is
  then checked afterwards against the flyer site after each step (a position sensor), and a
  hand within a millimetre of its radius sends the control step back to its start and onto
  the per-step path (plain: one mj_step call per step, the rule after each);
- the handover rule measures only their hands, in plain floats (`_handover_near`; plain:
  `HandoverMonitor.update` over every hand)."""

from __future__ import annotations

import copy
import math
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from handing_sim.core.errors import AssetError
from handing_sim.core.frozen import quick_init
from handing_sim.pedestrians.behaviour import step_hand_floats
from handing_sim.pedestrians.model import CrowdState
from handing_sim.robot.actuators import Actuators
from handing_sim.sim.handover import HandoverMonitor
from handing_sim.sim.world import World, WorldSnapshot

ROBOT_TILT_BOUND = math.radians(8.0)  # rad: robot_reach_bound holds up to this tilt
_UPRIGHT_COS = math.cos(0.5 * ROBOT_TILT_BOUND)  # robot_within_tilt_bound's threshold
# Bounds on what can change within one control step, for deciding who needs watching at every
# physics step: the base's acceleration (the wheels' force limits give the 40 kg base at most
# 7.7 m/s^2; contacts with people only happen to people being watched), and a slack for float
# error and the one-step lag of MuJoCo's positions.
ROBOT_ACCEL_BOUND = 20.0  # m/s^2
CONTACT_SLACK = 0.05  # m


# ---------------------------------------------------------------------- the bounds
_REACH: weakref.WeakKeyDictionary[World, float] = weakref.WeakKeyDictionary()


def robot_reach_bound(world: World) -> float:
    """An upper bound (m) on the horizontal distance from the robot's root to any point of a
    colliding robot geom or to any robot site, for every joint angle and a body tilted up to
    ROBOT_TILT_BOUND: anything farther from the root than this cannot touch the robot.

    Walking down the kinematic tree: a body fixed to the root has an exact position; below a
    hinge its orientation is free, so it lies within a sphere around the hinged body's origin
    whose radius grows by every offset further down (and by twice a hinge's offset from its
    body's origin, the most a rotation about it moves that origin). Computed once per world."""
    cached = _REACH.get(world)
    if cached is not None:
        return cached
    m, root = world.model, world.robot_body
    centre = np.zeros((m.nbody, 3))  # in the root body's frame
    radius = np.zeros(m.nbody)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (m.nbody, 1))
    fixed = np.zeros(m.nbody, dtype=bool)
    fixed[root] = True
    for b in range(root + 1, m.nbody):  # MuJoCo orders bodies parents first
        if m.body_rootid[b] != root:
            continue
        parent = m.body_parentid[b]
        joints = range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])
        if any(m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE for j in joints):
            raise AssetError(
                f"{world.scene_path}: robot body {m.body(b).name!r} moves on a joint other "
                "than a hinge; the reach bound covers hinges only"
            )
        swing = sum(2.0 * float(np.linalg.norm(m.jnt_pos[j])) for j in joints)
        if fixed[parent]:
            offset = np.zeros(3)
            mujoco.mju_rotVecQuat(offset, m.body_pos[b], quat[parent])
            centre[b] = centre[parent] + offset
            mujoco.mju_mulQuat(quat[b], quat[parent], m.body_quat[b])
            radius[b] = swing
            fixed[b] = not joints
        else:
            centre[b] = centre[parent]
            radius[b] = radius[parent] + float(np.linalg.norm(m.body_pos[b])) + swing
    sin_tilt = math.sin(ROBOT_TILT_BOUND)

    def extent(b: int, pos: np.ndarray, size: float) -> float:
        if fixed[b]:
            offset = np.zeros(3)
            mujoco.mju_rotVecQuat(offset, pos, quat[b])
            c, r = centre[b] + offset, 0.0
        else:
            c, r = centre[b], radius[b] + float(np.linalg.norm(pos))
        return math.hypot(c[0], c[1]) + abs(c[2]) * sin_tilt + r + size

    reach = 0.0
    for g in world.robot_geoms():
        if m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0:
            continue
        size = float(m.geom_rbound[g] + m.geom_margin[g])
        reach = max(reach, extent(m.geom_bodyid[g], m.geom_pos[g], size))
    # The sites too: the handover rule measures at the clip's flyer site.
    for site in range(m.nsite):
        if m.body_rootid[m.site_bodyid[site]] == root:
            reach = max(reach, extent(m.site_bodyid[site], m.site_pos[site], 0.0))
    _REACH[world] = reach
    return reach


def robot_within_tilt_bound(world: World) -> bool:
    """Whether the robot stands within ROBOT_TILT_BOUND of upright (where `robot_reach_bound`
    holds), with margin for a step's further tilt."""
    return world.robot_up_z() >= _UPRIGHT_COS


# ---------------------------------------------------------------------- the pedestrians' bodies
class PoolFull(ValueError):
    """More people in the hall than the world has pedestrian bodies (a world built with fewer
    than the scenario's `pedestrian_slots`: the trial can run again on a larger one)."""


class SlotPool:
    """Which MuJoCo pedestrian slot each person in the hall occupies: a person takes the lowest
    free slot on entering and frees it on leaving (those who left are freed before anyone
    new takes one)."""

    def __init__(self, n: int) -> None:
        self.slot_of: dict[int, int] = {}
        self._person_at: dict[int, int] = {}
        self._free = list(range(n))

    def update(self, state: CrowdState) -> tuple[list[int], list[tuple[int, float]]]:
        """Follow `state`: (slots of those who left, (slot, height) of those who entered)."""
        present = set(state.ids.tolist())
        if present == self.slot_of.keys():  # the common case: the same people as before
            return [], []
        left = [s for pid, s in self.slot_of.items() if pid not in present]
        for slot in left:
            del self.slot_of[self._person_at.pop(slot)]
        self._free.extend(left)
        self._free.sort()
        entered = []
        for pid, height in zip(state.ids.tolist(), state.heights.tolist(), strict=True):
            if pid not in self.slot_of:
                if not self._free:
                    raise PoolFull(
                        f"{len(state)} people in the hall; the world's pool holds "
                        f"{len(self.slot_of) + len(self._free)}"
                    )
                slot = self._free.pop(0)
                self.slot_of[pid], self._person_at[slot] = slot, pid
                entered.append((slot, height))
        return left, entered

    def person_at(self, slot: int) -> int | None:
        """The person whose body occupies `slot`, if any."""
        return self._person_at.get(slot)


@dataclass
class _Pack:
    """A `CrowdState` laid out for the 200 Hz writes, with everyone's hands (the hands are the
    simulation's: they follow the flyer at every physics step). What the arm model reads of one
    person at every physics step is in plain lists: indexing numpy per element costs more."""

    state: CrowdState
    slots: np.ndarray  # (n,) the MuJoCo slot of each row
    quat: np.ndarray  # (n, 4) body orientation
    rest: np.ndarray  # (n, 2) m, rest hand offset from the body centre
    body_ids: np.ndarray
    hand_ids: np.ndarray
    at_rest: list[bool]  # the hand hangs at its rest point
    hands: np.ndarray  # (n, 3) m, the hands as last written
    yaw: list[float]
    shoulder_half: list[float]
    shoulder_height: list[float]
    arm_length: list[float]
    wrist: list[float]
    reaching: list[bool]
    # by row, computed when first needed: how near the flyer must be for the hand to set off
    # (the walking speed is the state's, constant until the next one)
    onset: dict[int, float] = field(default_factory=dict)


@dataclass
class _Subset:
    """Some rows of a `_Pack` (all of them for `rows` None), with their mocap indices, and their
    positions at the times `PedestrianBodies.prepare` announced (kept while the same rows are
    written at every physics step of a control step)."""

    pack: _Pack
    rows: np.ndarray | None
    sel: slice | np.ndarray
    index: list[int]  # the pack's row of each
    xy: np.ndarray
    vel: np.ndarray
    rest: np.ndarray
    wrist: np.ndarray
    ids: np.ndarray  # mocap indices: the bodies, then the hands
    quats: np.ndarray  # their orientations, in the same order
    placed: bool = False  # orientations written
    times: tuple[float, ...] = ()  # the prepared times, in the order they are synced
    table: np.ndarray | None = None  # (len(times), 2m, 3): `positions` at `times`
    next: int = 0  # the index into `times` of the next sync
    # (flyer in the clip, the rows whose hands need the arm model then); None once a hand's
    # at_rest changes
    active: tuple[bool, list[int]] | None = None

    def positions(self, h: float | np.ndarray) -> np.ndarray:
        """Positions (2m, 3) `h` s into the state, or (T, 2m, 3) for an array `h` (T, 1, 1) of
        such times, for `place_pedestrian_points`: the bodies in the first m rows (on the floor,
        along their velocities), the hands in the last m (hanging at rest beside the hip). The
        same elementwise operations for every time: body xy + vel * h, hand body + rest."""
        m = len(self.index)
        out = np.zeros((len(h), 2 * m, 3) if isinstance(h, np.ndarray) else (2 * m, 3))
        out[..., m:, 2] = self.wrist
        body = out[..., :m, :2]
        np.multiply(self.vel, h, out=body)
        np.add(self.xy, body, out=body)
        np.add(body, self.rest, out=out[..., m:, :2])
        return out

    def positions_over(self, times: Sequence[float]) -> np.ndarray:
        """`positions` at each of `times` (T, 2m, 3), in one go."""
        since = self.pack.state.since
        return self.positions(np.array([since(t) for t in times]).reshape(-1, 1, 1))

    def positions_at(self, t: float) -> np.ndarray:
        """`positions` at time `t` (2m, 3): the prepared ones if `t` is the next prepared time
        (each is handed out once: the caller writes the moving hands into it)."""
        k = self.next
        if self.table is not None and k < len(self.times) and self.times[k] == t:
            self.next = k + 1
            return self.table[k]
        return self.positions(self.pack.state.since(t))


@dataclass
class _Script:
    """The writes of some syncs known beforehand (`PedestrianBodies.scripted`): mocap ids,
    positions (T, 2m, 3) at each sync's time and orientations (2m, 4); and, if those syncs
    moved hands, what the bodies were before them (`PedestrianBodies.rewind`)."""

    ids: np.ndarray
    points: np.ndarray
    quats: np.ndarray
    mark: tuple[np.ndarray, list[bool], float] | None


@dataclass
class _BodiesState:
    """What `PedestrianBodies` carries from one control step to the next."""

    pool: SlotPool
    hands: dict[int, list[float]] = field(default_factory=dict)  # by person id: x, y, z
    at_rest: dict[int, bool] = field(default_factory=dict)


class PedestrianBodies:
    """Writes a `CrowdState` into the world's mocap pedestrians: (de)activates slots as people
    come and go, moves bodies along their velocities, and moves hands (at rest beside the hip,
    or reaching for the clip's flyer site for those who reach). A caller that knows the times
    of its next syncs announces them (`prepare`): the bodies' and resting hands' positions at
    all of them are then computed at once, with the same floats (tests/test_body_writes.py)."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.reset()

    def reset(self) -> None:
        """Nobody in the hall."""
        self._keep = _BodiesState(SlotPool(self.world.n_pedestrians))
        self._pack: _Pack | None = None
        self._subset_cache: _Subset | None = None
        self._leaving: list[int] = []
        self._entering: list[tuple[int, float]] = []
        self._t_hand = 0.0
        self._followed: tuple[_Subset, np.ndarray] | None = None  # `follow`'s, not yet written

    def state(self) -> _BodiesState:
        """A copy of what carries over between control steps (see `set_state`)."""
        self._flush()
        return copy.deepcopy(self._keep)

    def set_state(self, kept: _BodiesState) -> None:
        self._pack, self._subset_cache, self._followed = None, None, None
        self._leaving, self._entering = [], []
        self._keep = copy.deepcopy(kept)

    def _flush(self) -> None:
        """Write the pack's hands back by person (before it is dropped or copied)."""
        pk = self._pack
        if pk is not None:
            ids = pk.state.ids.tolist()
            self._keep.hands.update(zip(ids, pk.hands.tolist(), strict=True))
            self._keep.at_rest.update(zip(ids, pk.at_rest, strict=True))

    def begin(self, state: CrowdState, t: float) -> None:
        """A new 10 Hz state at time `t`: who left and entered is applied at the next `sync`."""
        self._flush()
        keep = self._keep
        left, entered = keep.pool.update(state)
        if left:  # everyone else with a hand is still present
            present = keep.pool.slot_of
            for pid in [p for p in keep.hands if p not in present]:
                del keep.hands[pid], keep.at_rest[pid]
            self._leaving.extend(left)
            self._entering = [(s, h) for s, h in self._entering if s not in left]
        self._entering.extend(entered)
        self._t_hand = float(t)
        self._pack = self._build(state)

    def _build(self, state: CrowdState) -> _Pack:
        keep, world = self._keep, self.world
        ids = state.ids.tolist()
        yaw = state.yaw.tolist()
        half = state.shoulder_half.tolist()
        wrist = state.wrist_height.tolist()
        # The same scalar arithmetic as _rest_hand, so packed and per-person hands agree.
        rest = np.array(
            [(-math.sin(y) * s, math.cos(y) * s) for y, s in zip(yaw, half, strict=True)]
        ).reshape(-1, 2)
        hands, at_rest = keep.hands, keep.at_rest
        for k, pid in enumerate(ids):
            if pid not in hands:  # a newcomer's hand hangs at rest
                xy = state.xy[k].tolist()
                hands[pid] = self._rest_hand(yaw[k], half[k], wrist[k], xy).tolist()
                at_rest[pid] = True
        slot_of = keep.pool.slot_of
        slots = np.array([slot_of[pid] for pid in ids], dtype=int)
        body_ids, hand_ids = world.pedestrian_mocap_ids(slots)
        return _Pack(
            state,
            slots,
            world.yaw_quaternions(state.yaw),
            rest,
            body_ids,
            hand_ids,
            [at_rest[pid] for pid in ids],
            np.array([hands[pid] for pid in ids]).reshape(-1, 3),
            yaw,
            half,
            state.shoulder_height.tolist(),
            state.arm_length.tolist(),
            wrist,
            state.reaching.tolist(),
        )

    # -- queries ---------------------------------------------------------------------------
    def __len__(self) -> int:
        """How many people the current state holds."""
        return 0 if self._pack is None else len(self._pack.state)

    def person_at(self, slot: int) -> int | None:
        """The person whose body occupies `slot`, if any."""
        return self._keep.pool.person_at(slot)

    def slot_of(self, person_id: int) -> int | None:
        """The slot person `person_id` occupies, if in the hall."""
        return self._keep.pool.slot_of.get(person_id)

    def slots_of(self, rows: np.ndarray) -> list[int]:
        """The slots of the current state's `rows`."""
        return [] if self._pack is None else self._pack.slots[rows].tolist()

    def hand_of(self, person_id: int) -> np.ndarray | None:
        """A person's hand (3,), as last written."""
        self._flush()
        hand = self._keep.hands.get(person_id)
        return None if hand is None else np.array(hand)

    def leaving_within(
        self, centre: np.ndarray, radius: float, body_radius: float, slack: float
    ) -> bool:
        """Whether someone who has just left (their body not yet parked) stands within `radius`
        of `centre` with their body or hand."""
        world = self.world
        for slot in self._leaving:  # still standing where they were last placed
            body = world.pedestrian_pose(slot)[:2] - centre
            hand = world.ped_hand_position(slot)[:2] - centre
            if min(math.hypot(*body) - body_radius, math.hypot(*hand) - slack) <= radius:
                return True
        return False

    def within_bound(
        self,
        centre: np.ndarray,
        radius: float,
        body_radius: float,
        hand_slack: float,
        horizon: float,
    ) -> np.ndarray:
        """Mask over the state's rows: whose body (`body_radius` around its centre line) or
        hanging hand (`hand_slack` around it) could come within `radius` of the floor point
        `centre` in `horizon` s, walking in any direction."""
        pk = self._pack
        assert pk is not None
        st = pk.state
        travel = np.hypot(st.vel[:, 0], st.vel[:, 1]) * horizon
        gap = np.hypot(st.xy[:, 0] - centre[0], st.xy[:, 1] - centre[1]) - travel
        reach = np.maximum(body_radius, st.shoulder_half + hand_slack)
        return gap <= radius + reach

    def beyond(
        self,
        rows: np.ndarray,
        centre: np.ndarray,
        radius: float,
        body_radius: float,
        hand_slack: float,
        horizon: float,
    ) -> bool:
        """Whether none of the state's `rows` could, walking in any direction for `horizon` s,
        come within `radius` of the floor point `centre` with its body (`body_radius` around
        its centre line) or with a hand anywhere within its arm's length of a shoulder
        (`hand_slack` around it)."""
        pk = self._pack
        assert pk is not None
        st = pk.state
        vel, xy = st.vel[rows], st.xy[rows]
        travel = np.hypot(vel[:, 0], vel[:, 1]) * horizon
        gap = np.hypot(xy[:, 0] - centre[0], xy[:, 1] - centre[1]) - travel
        reach = np.maximum(body_radius, st.shoulder_half[rows] + st.arm_length[rows] + hand_slack)
        return bool((gap > radius + reach).all())

    def hands_in_motion(self) -> list[int]:
        """The state's rows whose hands reach (flyer in the clip) or are on their way back to
        rest, in row order."""
        pk = self._pack
        assert pk is not None
        in_clip = self.world.flyer_holder() is None
        rows = zip(pk.reaching, pk.at_rest, strict=True)
        return [k for k, (r, a) in enumerate(rows) if (in_clip and r) or not a]

    # -- the write ---------------------------------------------------------------------------
    @staticmethod
    def _shoulder(
        yaw: float,
        half: float,
        height: float,
        xy: Sequence[float],
        flyer_xy: Sequence[float] | None,
    ) -> np.ndarray:
        """The shoulder (3,) of a body at `xy` facing `yaw`: the left one, or the one on the side
        of the floor point `flyer_xy` (its first two entries)."""
        x, y = xy
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array(PedestrianBodies._shoulder_floats(c, s, half, height, x, y, flyer_xy))

    @staticmethod
    def _shoulder_floats(
        c: float,
        s: float,
        half: float,
        height: float,
        x: float,
        y: float,
        flyer_xy: Sequence[float] | None,
    ) -> tuple[float, float, float]:
        """`_shoulder` of a body facing (c, s) = (cos, sin) of its yaw, in plain floats in
        numpy's elementwise order (xy + side * n * half). The side test is numpy's dot of two
        2-vectors, a + b, except within 1e-12 of zero, where numpy's dot itself decides."""
        side = 1.0
        if flyer_xy is not None:
            ax, ay = flyer_xy[0] - x, flyer_xy[1] - y
            d = ax * -s + ay * c
            if abs(d) < 1e-12:
                d = float(np.dot(np.array((ax, ay)), np.array((-s, c))))
            if d < 0:
                side = -1.0
        return (x + side * -s * half, y + side * c * half, height)

    @staticmethod
    def _rest_hand(yaw: float, half: float, wrist: float, xy: Sequence[float]) -> np.ndarray:
        """The hand (3,) hanging at rest beside the hip of a body at `xy` facing `yaw`: plain
        floats in numpy's elementwise order (xy + n * half)."""
        x, y = xy
        return np.array((x + -math.sin(yaw) * half, y + math.cos(yaw) * half, wrist))

    def prepare(self, times: tuple[float, ...], rows: np.ndarray | None = None) -> None:
        """Announce the next `sync`s of `rows` (None: everyone), at `times` in this order: their
        positions at all of them are computed now, in one go (the same floats as one at a
        time)."""
        pk = self._pack
        if pk is None or len(pk.state) == 0 or not times:
            return
        sub = self._subset(pk, rows)
        sub.times, sub.next = tuple(times), 0
        sub.table = sub.positions_over(times)

    def scripted(self, times: tuple[float, ...], rows: np.ndarray) -> _Script | None:
        """What `sync(ts, rows)` at each of `times` would write, when none of it depends on the
        physics: nobody enters or leaves, and no hand of `rows` reaches for the flyer in the
        clip (every hand then either hangs at its rest point, a function of time alone, or
        is on its way back to it, a function of time and its own path), until a handover
        sets hands off: the caller's to rule out. The bodies are left as those syncs leave
        them (`rewind` undoes it); None, and nothing changed, otherwise."""
        pk = self._pack
        if self._leaving or self._entering or pk is None or not times or not len(rows):
            return None
        in_clip = self.world.flyer_holder() is None
        index = rows.tolist()
        if in_clip and any(pk.reaching[k] for k in index):
            return None
        sub = self._subset(pk, rows)
        at_rest = pk.at_rest
        if all(at_rest[k] for k in index):
            # Every hand at rest: all the positions at once. What the syncs would leave behind
            # (the rows' hands, `_t_hand`), a sync of everyone at the next time overwrites
            # (with no hand in motion, `_t_hand` is not read): nothing to keep.
            return _Script(sub.ids, sub.positions_over(times), sub.quats, None)
        mark = (pk.hands.copy(), list(at_rest), self._t_hand)
        self.prepare(times, rows)
        points = np.empty((len(times), 2 * len(index), 3))
        for k, t in enumerate(times):
            moved = self._move(t, rows)
            assert moved is not None
            points[k] = moved[1]
        sub.placed = True  # the scripted steps write the orientations
        return _Script(sub.ids, points, sub.quats, mark)

    def walking(self, times: tuple[float, ...], rows: np.ndarray) -> _Script | None:
        """The rows' bodies at each of `times` (walking straight), with their hands hanging at
        rest, for steps in which nobody enters or leaves: (mocap ids, positions (T, 2m, 3),
        orientations); None otherwise. The hands are not those the syncs at `times` would write
        where a hand moves: for physics steps that hands cannot change (Stepper._run_reaching)."""
        pk = self._pack
        if self._leaving or self._entering or pk is None or not len(rows):
            return None
        sub = self._subset(pk, rows)
        return _Script(sub.ids, sub.positions_over(times), sub.quats, None)

    def rewind(self, script: _Script) -> None:
        """Undo what `scripted` changed (its steps were not run after all)."""
        pk, sub = self._pack, self._subset_cache
        if script.mark is None or pk is None or sub is None:
            return
        hands, at_rest, self._t_hand = script.mark
        pk.hands[:] = hands
        pk.at_rest[:] = at_rest
        sub.active, sub.placed, sub.next = None, False, 0

    def sync(
        self, t: float, rows: np.ndarray | None = None, site: np.ndarray | None = None
    ) -> None:
        """Move the bodies to time `t`: everyone, or only `rows` of the state (the others stay
        where they were last written); `site`: the clip's flyer site as the hands see it (by
        default the world's now, `World.hand_position`)."""
        world = self.world
        if self._leaving:
            for slot in self._leaving:
                world.deactivate_pedestrian(slot)
            self._leaving = []
        if self._entering:
            for slot, height in self._entering:
                world.activate_pedestrian(slot, height)
            self._entering = []
        moved = self._move(t, rows, site)
        if moved is not None:
            self._place(*moved)

    def _place(self, sub: _Subset, points: np.ndarray) -> None:
        """Write `_move`'s positions of `sub` into the world."""
        # The orientations hold for the whole control step: set once per subset.
        self.world.place_pedestrian_points(sub.ids, points, None if sub.placed else sub.quats)
        sub.placed = True

    def follow(self, t: float, rows: np.ndarray, site: np.ndarray) -> list[list[float]]:
        """`sync(t, rows, site)` for a physics step that has already run, in a control step in
        which nobody enters or leaves (`walking`): the rows' hands moved on to `t` and returned
        in row order, as plain floats (the values the sync would write), the writes into the
        world left for `place_followed`. Nothing MuJoCo computed of that step read them (hands
        collide with nothing), so only the last of a run of such syncs, and one after which
        someone takes the flyer (its holder's hand places the flyer), need be written."""
        if self._leaving or self._entering:
            raise RuntimeError("follow() is for control steps in which nobody enters or leaves")
        moved = self._move(t, rows, site)
        assert moved is not None  # the rows are the pack's
        self._followed = moved
        sub, points = moved
        return points[len(sub.index) :].tolist()

    def place_followed(self) -> None:
        """Write into the world what the last `follow` moved (nothing if it was written)."""
        moved, self._followed = self._followed, None
        if moved is not None:
            self._place(*moved)

    def _move(
        self, t: float, rows: np.ndarray | None, site: np.ndarray | None = None
    ) -> tuple[_Subset, np.ndarray] | None:
        """`sync`'s work but the writes into the world: the subset of `rows` and its positions
        (2m, 3) at `t`, with the hands in motion moved on (and kept) to `t`."""
        world = self.world
        dt = max(t - self._t_hand, 0.0)
        self._t_hand = float(t)
        pk = self._pack
        if pk is None or len(pk.state) == 0:
            return None
        sub = self._subset(pk, rows)
        points = sub.positions_at(t)
        m = len(sub.index)
        in_clip = world.flyer_holder() is None
        # Only a hand that reaches or is still on its way back needs the arm model; every other
        # hand hangs at its rest point beside the hip.
        if sub.active is None or sub.active[0] != in_clip:
            at_rest, reach = pk.at_rest, pk.reaching
            index = sub.index
            moving = [j for j, k in enumerate(index) if (in_clip and reach[k]) or not at_rest[k]]
            sub.active = (in_clip, moving)
        flyer: list[float] | None = None
        speed, hands = pk.state.hand_speed, pk.hands
        # Plain floats: _shoulder's and _rest_hand's arithmetic, step_hand's as
        # step_hand_floats does it, and each length as norm's (the same floats).
        for j in sub.active[1]:
            k = sub.index[j]
            x, y = points[j, :2].tolist()
            yaw, half, wrist = pk.yaw[k], pk.shoulder_half[k], pk.wrist[k]
            c, s = math.cos(yaw), math.sin(yaw)
            rest = (x + -s * half, y + c * half, wrist)
            reaching = in_clip and pk.reaching[k]
            if reaching:
                # The grasp point is the clip's flyer site, where the handover rule measures.
                if flyer is None:
                    flyer = (world.hand_position() if site is None else site).tolist()
                fx, fy, fz = flyer
                shoulder = self._shoulder_floats(c, s, half, pk.shoulder_height[k], x, y, flyer)
                # The hand sets off one movement time before the flyer is within arm's length
                # (at the current walking speed) and heads for it; step_hand keeps it on the
                # arm's sphere until the flyer is within reach.
                onset = pk.onset.get(k)
                if onset is None:
                    st = pk.state
                    onset = pk.arm_length[k] + float(np.hypot(*st.vel[k])) * st.reach_onset_s
                    pk.onset[k] = onset
                ax, ay, az = fx - shoulder[0], fy - shoulder[1], fz - shoulder[2]
                within = math.sqrt((ax * ax + ay * ay) + az * az) <= onset
                target = (fx, fy, fz) if within else rest
            else:
                shoulder = self._shoulder_floats(c, s, half, pk.shoulder_height[k], x, y, None)
                target = rest
            hand = step_hand_floats(
                hands[k].tolist(), shoulder, target, speed, pk.arm_length[k], dt
            )
            ex, ey, ez = hand[0] - target[0], hand[1] - target[1], hand[2] - target[2]
            rest_now = not reaching and math.sqrt((ex * ex + ey * ey) + ez * ez) < 0.01
            if pk.at_rest[k] != rest_now:
                pk.at_rest[k] = rest_now
                sub.active = None  # this loop's list stays as it was
            points[m + j] = hand
        pk.hands[sub.sel] = points[m:]
        return sub, points

    def _subset(self, pk: _Pack, rows: np.ndarray | None) -> _Subset:
        """The pack's rows `rows` (None: all), kept while the same rows of the same pack are
        written at every physics step of a control step."""
        cached = self._subset_cache
        if cached is not None and cached.pack is pk and cached.rows is rows:
            return cached
        st = pk.state
        if rows is None:  # everyone: the pack's own arrays
            sel: slice | np.ndarray = slice(None)
            index = list(range(len(st)))
            xy, vel, rest, wrist = st.xy, st.vel, pk.rest, st.wrist_height
            body_ids, hand_ids, quat = pk.body_ids, pk.hand_ids, pk.quat
        else:
            sel = rows
            index = [int(k) for k in rows]
            xy, vel, rest, wrist = st.xy[rows], st.vel[rows], pk.rest[rows], st.wrist_height[rows]
            body_ids, hand_ids, quat = pk.body_ids[rows], pk.hand_ids[rows], pk.quat[rows]
        sub = _Subset(
            pk,
            rows,
            sel,
            index,
            xy,
            vel,
            rest,
            wrist,
            np.concatenate([body_ids, hand_ids]),
            np.concatenate([quat, quat]),
        )
        self._subset_cache = sub
        return sub


# ---------------------------------------------------------------------- the stepper
@quick_init
@dataclass(frozen=True)
class StepOutcome:
    """What happened in one control step."""

    times: tuple[float, ...]  # s, the physics steps' end times (the tracker samples at these)
    handover: tuple[float, int] | None  # (time s, slot) the flyer reached a hand, if it did
    touching: frozenset[int]  # slots whose bodies touch the robot after the last step


@dataclass(frozen=True)
class StepperSnapshot:
    """A `Stepper`'s state at one instant (`Stepper.snapshot`)."""

    world: WorldSnapshot
    actuators: dict[str, object]
    bodies: _BodiesState
    monitor: HandoverMonitor


class Stepper:
    """Advances one world through control steps: the robot's plan and the crowd's state in,
    `StepOutcome` out. `n_sub` physics steps make a control step. Without `actuators`, the
    robot's (default limits); without `monitor`, the default handover rule."""

    shortcuts = True  # False: only the plain computations (tests/test_stepping.py)
    # m: a hand this much beyond the handover radius of the flyer site after every step of a
    # control step run in one call took no flyer (the test's own rounding stays out of it)
    flyer_margin = 1e-3

    def __init__(
        self,
        world: World,
        actuators: Actuators | None = None,
        monitor: HandoverMonitor | None = None,
        n_sub: int = 20,
    ) -> None:
        self.world = world
        self.actuators = actuators if actuators is not None else Actuators(world)
        self.monitor = monitor if monitor is not None else HandoverMonitor()
        self.n_sub = int(n_sub)
        self.bodies = PedestrianBodies(world)
        self.reach = robot_reach_bound(world)

    def reset(self, robot_pose: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0)) -> None:
        """The world at its keyframe with the robot at `robot_pose`, the actuators at rest, the
        pool empty."""
        self.actuators.reset()
        self.world.reset(robot_pose)
        self.world.write_ctrl(self.actuators.plan_ids, self.actuators.setpoints())
        self.world.forward()
        self.bodies.reset()
        self.monitor.reset()

    def snapshot(self) -> StepperSnapshot:
        """Everything stepping changes: `restore` returns to it exactly (also in another stepper
        of a world built the same way, with actuators of the same limits)."""
        return StepperSnapshot(
            self.world.snapshot(),
            self.actuators.state(),
            self.bodies.state(),
            copy.deepcopy(self.monitor),
        )

    def restore(self, snap: StepperSnapshot) -> None:
        self.world.restore(snap.world)
        self.actuators.set_state(snap.actuators)
        self.bodies.set_state(snap.bodies)
        self.monitor = copy.deepcopy(snap.monitor)

    # -- the robot's setpoints -------------------------------------------------------------
    def run_plan(self, plan: np.ndarray, starts: list[int] | None = None) -> None:
        """Run one physics step per row of `plan` (rows of `Actuators.plan`), no checks;
        `starts`: where its runs of equal rows start, if known (`Actuators.plan_runs`)."""
        ids, world = self.actuators.plan_ids, self.world
        n = len(plan)
        if not self.shortcuts:  # the plain computation
            for row in plan:
                world.write_ctrl(ids, row)
                world.advance(1)
            return
        # The shortcut: runs of equal rows in one mj_step call.
        if starts is None:
            starts = [0, *(np.flatnonzero((plan[1:n] != plan[: n - 1]).any(axis=1)) + 1).tolist()]
        world.advance_runs(ids, plan, starts)

    def drive(self, n: int = 1) -> None:
        """`n` physics steps of the robot alone (the pedestrians stay where they are), then the
        world's checks; for tools and tests that move the robot without a crowd."""
        self.run_plan(self.actuators.plan(n, self.world.dt))
        self.world.check()
        self.world.place_flyer()

    # -- the crowd ---------------------------------------------------------------------------
    def place_crowd(self, state: CrowdState, t: float, at: float) -> None:
        """Write `state` (the crowd's step at `t`) at time `at`, no physics (the warm-up)."""
        self.bodies.begin(state, t)
        self.bodies.sync(at)

    def watched_rows(self) -> np.ndarray | None:
        """The rows of the current crowd state to move and watch at every physics step of the
        next control step; None: everyone (the robot is tilted beyond the bound, or the plain
        computation is asked for). An empty array: nobody could touch the robot or reach the
        flyer, whose hands are all at rest."""
        world, bodies = self.world, self.bodies
        if not self.shortcuts or not robot_within_tilt_bound(world):
            return None
        speed = float(np.hypot(*world.robot_velocity()))
        horizon = self.n_sub * world.dt
        radius = self.reach + speed * horizon + 0.5 * ROBOT_ACCEL_BOUND * horizon**2 + CONTACT_SLACK
        centre = np.asarray(world.robot_pose(), dtype=float)[:2]
        body_radius, hand_slack = world.pedestrian_radius, self.monitor.radius_m
        n = len(bodies)
        if bodies.leaving_within(centre, radius, body_radius, hand_slack):
            return np.arange(n)
        if n == 0:
            return np.empty(0, dtype=int)
        near = bodies.within_bound(centre, radius, body_radius, hand_slack, horizon)
        moving = bodies.hands_in_motion()
        if moving:  # rarely: the watched rows are then those near and those whose hands move
            near[moving] = True
        return np.flatnonzero(near)

    def _hands_far(self, times: tuple[float, ...], rows: np.ndarray) -> bool:
        """Whether the watched `rows` are watched only for hands in motion that cannot come
        within the handover radius of anything the robot can reach in this control step (a hand
        stays within its arm's length of its shoulder), their bodies beyond the robot's reach
        too; and if so, those hands moved on through the syncs at every time but the last,
        as the steps between the physics steps would have moved them (`scripted`: hands that
        hang at rest or go back to it along paths that depend on time alone). They collide
        with nothing, so MuJoCo can run the physics steps alone."""
        world, bodies = self.world, self.bodies
        speed = float(np.hypot(*world.robot_velocity()))
        horizon = self.n_sub * world.dt
        radius = self.reach + speed * horizon + 0.5 * ROBOT_ACCEL_BOUND * horizon**2 + CONTACT_SLACK
        centre = np.asarray(world.robot_pose(), dtype=float)[:2]
        if not bodies.beyond(
            rows, centre, radius, world.pedestrian_radius, self.monitor.radius_m, horizon
        ):
            return False
        return bodies.scripted(times[:-1], rows) is not None

    def _run_scripted(self, plan: np.ndarray, times: tuple[float, ...], rows: np.ndarray) -> bool:
        """The control step's physics steps in one call into MuJoCo, the rows moved between
        them as the per-step path's syncs of the rows at all times but the last move them, if
        those moves do not depend on the physics (`PedestrianBodies.scripted`) and, the flyer
        being in the clip, no hand of the rows comes near the flyer site after any of those
        steps (the handover rule would then have found nobody's hand inside at each, which
        leaves its state as `monitor.reset` does). Else the world and the bodies return to
        where they were and False says so: the per-step path runs instead."""
        world, bodies = self.world, self.bodies
        script = bodies.scripted(times[:-1], rows)
        if script is None:
            return False
        in_clip = world.flyer_holder() is None
        saved = world.integration_state() if in_clip else None
        sites = world.advance_scripted(
            self.actuators.plan_ids, plan, script.ids, script.points, script.quats, in_clip
        )
        if saved is None or sites is None:
            return True
        # After step k the rule measures the rows' hands as synced at times[k] against the
        # site (the last step's hands come from the sync of everyone, after this).
        hands = script.points[:, len(rows) :]
        gap = hands - sites[:-1, None, :]
        if np.sqrt((gap * gap).sum(axis=2)).min() > self.monitor.radius_m + self.flyer_margin:
            return True
        world.set_integration_state(saved)
        bodies.rewind(script)
        return False

    def _run_reaching(
        self,
        plan: np.ndarray,
        starts: list[int],
        times: tuple[float, ...],
        rows: np.ndarray,
        slots: list[int],
    ) -> tuple[bool, tuple[float, int] | None]:
        """The per-step path's physics steps, syncs of the rows and handover rule, with all
        but the last physics step in one call into MuJoCo: (whether it ran, the handover).

        The hands and the flyer are mocap bodies that collide with nothing (the world's
        `memo_sound`): where they are changes nothing MuJoCo computes of the robot, and the
        rows' bodies walk straight whatever the hands do. So MuJoCo's rollout runs the first
        n - 1 steps with the bodies where the syncs would put them (the hands anywhere),
        recording the flyer site after each; then the syncs and the handover rule run step
        by step against those sites, as they would have between the steps, writing the same
        hands, taking the same flyer; and the last step runs here, from the same state with
        the same poses, so every derived quantity is the per-step path's. Not for a control
        step in which someone enters or leaves (bodies change shape between its steps)."""
        world, bodies, n = self.world, self.bodies, len(times)
        if n < 3 or not world.memo_sound:
            return False, None
        script = bodies.walking(times[:-2], rows)
        if script is None:
            return False, None
        ids = self.actuators.plan_ids
        sites = world.advance_scripted(
            ids, plan[:-1], script.ids, script.points, script.quats, True
        )
        assert sites is not None
        world.check_warnings()  # where the per-step path would have stopped, it stops
        bodies.prepare(times[:-1], rows)
        handover: tuple[float, int] | None = None
        # The syncs' writes into the world wait (`follow`): the handover rule measures the hands
        # they would write, and only the last step's (before the last physics step) and those
        # before a handover are written.
        for ts, site in zip(times[:-1], sites, strict=True):
            hands = bodies.follow(ts, rows, site)
            slot = self._handover_near(ts, slots, site, hands, bodies.place_followed)
            if slot is not None and handover is None:
                handover = (ts, slot)
        bodies.place_followed()
        if starts[-1] == n - 1:  # else the rollout left the last run's row in place
            world.write_ctrl(ids, plan[-1])
        world.advance(1)
        world.check_warnings()
        return True, handover

    def _handover_near(
        self,
        t: float,
        slots: list[int] | None,
        site: np.ndarray | None = None,
        hands: list[list[float]] | None = None,
        before_handover: Callable[[], None] | None = None,
    ) -> int | None:
        """The handover rule at `t`, measuring only the hands of `slots` (None: every hand, the
        plain `HandoverMonitor.update`) against the flyer site `site` (by default the world's
        now); `hands`: the slots' hands, where they are not yet written into the world
        (`PedestrianBodies.follow`), which `before_handover` then writes before a hand takes
        the flyer."""
        world, monitor = self.world, self.monitor
        if slots is None or not self.shortcuts:
            return monitor.update(world, t)
        n = world.n_pedestrians
        if world.flyer_holder() is not None or n == 0:
            return monitor.decide(t, n, None)
        # A few hands at every physics step: plain floats, in the same operations (and order
        # of the sum) as the monitor's array version, so both give the same answer.
        fx, fy, fz = (world.hand_position() if site is None else site).tolist()
        radius = monitor.radius_m
        rows = world.ped_hand_rows(slots) if hands is None else hands
        near = [
            k
            for k, (x, y, z) in zip(slots, rows, strict=True)
            if math.sqrt((x - fx) * (x - fx) + (y - fy) * (y - fy) + (z - fz) * (z - fz)) <= radius
        ]
        if not near:  # the common case, as the monitor takes it: nobody's hand at the flyer
            return monitor.decide(t, n, None)
        inside = np.zeros(n, dtype=bool)
        inside[near] = True
        k = monitor.decide(t, n, inside)
        if k is not None:
            if before_handover is not None:
                before_handover()  # the flyer goes to the taker's hand where it is written
            world.give_flyer_to(k)
        return k

    def control_step(self, t: float, state: CrowdState) -> StepOutcome:
        """The `n_sub` physics steps of the control step starting at `t` with the actuators'
        plan and the crowd's `state` (its step at `t`). Raises PhysicsError on a NaN or a
        MuJoCo warning."""
        world, bodies, n = self.world, self.bodies, self.n_sub
        bodies.begin(state, t)
        plan, starts = self.actuators.plan_runs(n, world.dt)
        times = tuple(t + (k + 1) * world.dt for k in range(n))
        rows = self.watched_rows()
        handover: tuple[float, int] | None = None
        if rows is not None and (len(rows) == 0 or self._hands_far(times, rows)):
            # Nobody could touch the robot or reach the flyer: MuJoCo runs alone (a step the
            # world ran before from the same state is replayed, World.advance_alone), everyone
            # is placed once at the end (a straight walk nothing touched; hands in motion far
            # from the robot moved on step by step), no hand meets the flyer.
            world.advance_alone(self.actuators.plan_ids, plan, starts)
            world.check()
            bodies.sync(times[-1])
            self.monitor.reset()
        else:
            # Only the rows' hands can come within the handover radius (watched_rows).
            slots = None if rows is None else bodies.slots_of(rows)
            last = times[-1]
            ran = False
            if rows is not None and self._run_scripted(plan, times, rows):
                # The rows' bodies walked straight and their hands hung at rest or went back
                # to it, none at the flyer: MuJoCo ran the physics steps in one call.
                world.check_warnings()
                self.monitor.reset()
                ran = True
            elif rows is not None:
                # A hand reaches for the flyer or comes near it: the hands follow the flyer
                # site step by step, after MuJoCo ran all but the last step in one call.
                ran, handover = self._run_reaching(plan, starts, times, rows, slots)  # type: ignore[arg-type]
            if not ran:
                # Their positions at every step but the last (which moves everyone), in one go.
                bodies.prepare(times[:-1], rows)
                ids = self.actuators.plan_ids
                # A row equal to the one before leaves ctrl as it is: write only where they
                # change.
                writes = set(starts)
                for k, ts in enumerate(times):
                    if k in writes:
                        world.write_ctrl(ids, plan[k])
                    world.advance(1)
                    world.check_warnings()
                    if k == n - 1:
                        break
                    bodies.sync(ts, rows)
                    slot = self._handover_near(ts, slots)
                    if slot is not None and handover is None:
                        handover = (ts, slot)
            bodies.sync(last)
            slot = self._handover_near(last, slots)
            if slot is not None and handover is None:
                handover = (last, slot)
            world.check()
        world.place_flyer()
        return StepOutcome(times, handover, frozenset(world.robot_pedestrian_contacts()))
