"""The trial's 10 Hz recording (what a video of the trial shows, plus ground-truth ids) and
what is read from it: one person's track, the coder's input, the bystanders' deviation."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from handing_sim.analysis import coding

BYSTANDER_RANGE = 3.0  # m: non-targets this close to the robot count as bystanders

# What the robot is doing at a step (the `phase` array holds indices into this tuple). "Please"
# is said once, when the arm starts, so it is an event (`please`), shown over the arm phase.
PHASES = ("unknown", "pick-up", "waiting", "gaze", "approach", "arm", "handover", "pass", "end")
_PHASE = {name: i for i, name in enumerate(PHASES)}
# The rows recorded where there is no point (shared, read-only: `arrays` copies the rows).
_NAN2, _NAN3 = np.full(2, np.nan), np.full(3, np.nan)
_NAN2.flags.writeable = _NAN3.flags.writeable = False


class _Source(Protocol):
    """What the recording reads from a controller each step: the Controller protocol's
    public state (handing_sim.control.loop.Controller)."""

    @property
    def timeline(self) -> Any: ...

    @property
    def finished(self) -> bool: ...

    @property
    def target_track_id(self) -> int | None: ...


def controller_phase(controller: _Source, handover: bool) -> str:
    """The phase of a step from the controller's state after its decision: waiting (no
    target), gaze (target chosen), approach (the base set off), arm (the arm started; "Please"
    is said then), handover (the flyer was taken), and once the interaction has ended, pass
    (the target walked past) or end (lost or timed out)."""
    tl = controller.timeline
    if controller.finished:
        return "pass" if tl.end_reason == "passed" else "end"
    if handover:
        return "handover"
    if controller.target_track_id is None:
        return "waiting"
    if tl.t_armstart is not None:
        return "arm"
    if tl.t_approachstart is not None:
        return "approach"
    return "gaze"


def planned_points(controller: _Source) -> tuple[np.ndarray, np.ndarray]:
    """(G_ready, WayPoint) the controller drives to now, NaN where it has none. G_ready is the
    timeline's (set only by controllers that approach to one side); WayPoint is read from the
    formation controller (or the plan) when the controller has one."""
    g = controller.timeline.g_ready
    if g is None or controller.target_track_id is None:
        return _NAN2, _NAN2  # read-only, as the pick-up steps' rows
    formation = getattr(controller, "formation", None)
    wp = getattr(formation, "waypoint", None)
    if wp is None:
        wp = getattr(getattr(controller, "plan", None), "waypoint", None)
    wp = _NAN2 if wp is None else np.asarray(wp, dtype=float)
    return np.asarray(g, dtype=float), wp


@dataclass
class Recording:
    """The trial's 10 Hz record: what a video shows plus ground-truth ids, kept for `report`,
    `recode`, the replay page and figures.

    The coder reads only t, robot, arm and people. The rest is for viewing: the flyer and the
    hand (x, y, z), the phase and "Please" of each step, the person the controller targets
    then, and its G_ready and WayPoint (NaN where it has none). Those come from the controller
    `follow` was given; steps recorded before that call are the pick-up."""

    t: list[float] = field(default_factory=list)
    robot: list[np.ndarray] = field(default_factory=list)  # (x, y, yaw)
    arm: list[float] = field(default_factory=list)
    people: list[np.ndarray] = field(default_factory=list)  # rows (step, person, x, y)
    flyer: list[np.ndarray] = field(default_factory=list)  # (x, y, z), m
    hand: list[np.ndarray] = field(default_factory=list)  # (x, y, z) of the clip, m
    phase: list[int] = field(default_factory=list)  # index into PHASES
    please: list[bool] = field(default_factory=list)
    target: list[int] = field(default_factory=list)  # person the controller targets, -1: none
    g_ready: list[np.ndarray] = field(default_factory=list)
    waypoint: list[np.ndarray] = field(default_factory=list)
    _source: _Source | None = field(default=None, repr=False, compare=False)
    _person_of: Callable[[int], int | None] | None = field(default=None, repr=False, compare=False)

    def follow(
        self, controller: _Source | None, person_of: Callable[[int], int | None] | None = None
    ) -> None:
        """From now on read the phase, target and planned points from `controller` (its
        target track mapped to a person by `person_of`); the steps so far were the pick-up."""
        self.phase = [_PHASE["pick-up"] if p == _PHASE["unknown"] else p for p in self.phase]
        self._source, self._person_of = controller, person_of

    def add(
        self,
        t: float,
        robot: np.ndarray,
        arm: float,
        ids: np.ndarray,
        xy: np.ndarray,
        flyer: np.ndarray | None = None,
        hand: np.ndarray | None = None,
        handover: bool = False,
        please: bool = False,
    ) -> None:
        # np.array copies: the recording keeps its own rows, whoever owns the arguments.
        step = len(self.t)
        self.t.append(t)
        self.robot.append(np.array(robot, dtype=float))
        self.arm.append(float(arm))
        n = len(ids)
        if n:
            rows = np.empty((n, 4))  # (step, person, x, y), as np.column_stack would give
            rows[:, 0] = step
            rows[:, 1] = ids
            rows[:, 2:] = xy
            self.people.append(rows)
        self.flyer.append(_NAN3 if flyer is None else np.array(flyer, dtype=float))
        self.hand.append(_NAN3 if hand is None else np.array(hand, dtype=float))
        self.please.append(bool(please))
        source = self._source
        if source is None:
            self.phase.append(_PHASE["handover" if handover else "unknown"])
            self.target.append(-1)
            self.g_ready.append(_NAN2)
            self.waypoint.append(_NAN2)
            return
        self.phase.append(_PHASE[controller_phase(source, handover)])
        track = source.target_track_id
        person = None
        if track is not None and self._person_of is not None:
            person = self._person_of(track)
        self.target.append(-1 if person is None else int(person))
        g, wp = planned_points(source)
        self.g_ready.append(g)
        self.waypoint.append(wp)

    def arrays(self) -> dict[str, np.ndarray]:
        people = np.concatenate(self.people) if self.people else np.zeros((0, 4))
        return {
            "t": np.asarray(self.t),
            "robot": np.asarray(self.robot).reshape(-1, 3),
            "arm": np.asarray(self.arm),
            "people": people,
            "flyer": np.asarray(self.flyer).reshape(-1, 3),
            "hand": np.asarray(self.hand).reshape(-1, 3),
            "phase": np.asarray(self.phase, dtype=np.int8),
            "phase_names": np.asarray(PHASES),
            "please": np.asarray(self.please, dtype=bool),
            "target": np.asarray(self.target, dtype=np.int64),
            "g_ready": np.asarray(self.g_ready).reshape(-1, 2),
            "waypoint": np.asarray(self.waypoint).reshape(-1, 2),
        }


def person_track(arrays: dict[str, np.ndarray], person: int) -> np.ndarray:
    """(T, 2) positions of one person on the recording's clock, NaN where absent."""
    out = np.full((len(arrays["t"]), 2), np.nan)
    rows = arrays["people"][arrays["people"][:, 1] == person]
    out[rows[:, 0].astype(int)] = rows[:, 2:4]
    return out


def observation(
    arrays: dict[str, np.ndarray], person: int, t_start: float, t_handover: float | None
) -> coding.Observation:
    """What a video of the trial shows about `person` (the coder's input)."""
    return coding.Observation(
        t=arrays["t"],
        target_xy=person_track(arrays, person),
        robot_xy=arrays["robot"][:, :2],
        arm_extension=arrays["arm"],
        t_start=t_start,
        t_handover=t_handover,
    )


def bystander_deviation(arrays: dict[str, np.ndarray], target: int | None) -> tuple[float, int]:
    """Mean, over non-target people who came within 3 m of the robot, of their largest lateral
    distance from the straight chord between where they were first and last seen (m)."""
    people = arrays["people"]
    robot = arrays["robot"][:, :2]
    devs = []
    for pid in np.unique(people[:, 1]) if len(people) else ():
        if target is not None and pid == target:
            continue
        rows = people[people[:, 1] == pid]
        steps = rows[:, 0].astype(int)
        xy = rows[:, 2:4]
        if len(xy) < 3 or np.linalg.norm(xy - robot[steps], axis=1).min() > BYSTANDER_RANGE:
            continue
        chord = xy[-1] - xy[0]
        length = float(np.linalg.norm(chord))
        if length < 1.0:  # someone standing or barely moving has no walking line to leave
            continue
        normal = np.array([-chord[1], chord[0]]) / length
        devs.append(float(np.abs((xy - xy[0]) @ normal).max()))
    return (float(np.mean(devs)) if devs else 0.0, len(devs))
