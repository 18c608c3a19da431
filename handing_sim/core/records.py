"""The trial record: one line of a results folder's `trials.jsonl`, as a frozen dataclass.

`TrialRecord` is the one schema that reading a results folder validates against, and the one
docs/records.md is generated from (`handing_sim.core.records_doc`). The JSON field names and
values are the format's: later versions may add fields, never rename or retype one. A record
read from a file keeps which fields it had and any field this version does not know, so that
`TrialRecord.from_json(d).to_json() == d` for every valid `d` and a folder rewritten by this
version (a resume dropping a cut line, `recode`) keeps every byte of what it did not change.

Times are seconds; `t_*` fields count from the end of the warm-up, when the robot starts its
pick-up gesture (t = 0), as the recording's `t` does."""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum, StrEnum
from typing import Any, TypeVar

from handing_sim.core.errors import UserError
from handing_sim.core.reactions import Reaction

__all__ = [
    "RESULTS_FORMAT",
    "CoderMeasures",
    "Events",
    "Reaction",
    "RecordError",
    "Side",
    "Status",
    "TimeSlot",
    "Timing",
    "TrialRecord",
]

# The version of the results folder's layout and record schema, written into run.json. It
# changes only when a reader of this version could misread a folder (never for an added field).
RESULTS_FORMAT = 1

T = TypeVar("T")
# The clock of every `t_*` field and of the recording.
T0 = "s from t = 0"


class Status(StrEnum):
    """How a trial ended."""

    OK = "ok"  # an interaction took place; the target's reaction is coded
    NO_TARGET = "no_target"  # no target was chosen before `trial.target_timeout_s`
    FAILED = "failed"  # the simulation or its worker failed (twice: failed trials are retried)


class TimeSlot(StrEnum):
    """The slot of the day whose arrival rate a trial's flow has (trial k: slot k mod 3)."""

    MORNING = "morning"
    MIDDAY = "midday"
    AFTERNOON = "afternoon"


class Side(StrEnum):
    """The side of the target the proposed controller's approach path aims for."""

    LEFT = "left"
    RIGHT = "right"


class RecordError(UserError):
    """A record that does not fit `TrialRecord`: names the field and what is allowed (the
    reader prefixes the file and the line)."""

    def __init__(self, key: str, problem: str) -> None:
        super().__init__(f"{key}: {problem}")
        self.key, self.problem = key, problem


def _doc(text: str, unit: str = "", **extra: Any) -> dict[str, Any]:
    return {"doc": text, "unit": unit, **extra}


def _f(default: Any, text: str, unit: str = "") -> Any:
    return field(default=default, metadata=_doc(text, unit))


# Bookkeeping of a record read from a file (not JSON fields): which of the declared fields the
# file's object lacked, and the fields this version does not declare.
_ABSENT = "_absent"
_EXTRA = "_extra"


def _internal() -> Any:
    return field(default=frozenset(), compare=False, repr=False, metadata={"internal": True})


def _internal_extra() -> Any:
    return field(default_factory=dict, compare=False, repr=False, metadata={"internal": True})


@dataclass(frozen=True)
class CoderMeasures:
    """What the reaction coder measured on the target's recorded track (docs/model.md section
    6), from t_gazestart on."""

    avoid_shift_m: float = _f(0.0, "largest lateral shift away from the robot", "m")
    return_shift_m: float = _f(0.0, "largest come-back toward the robot after that shift", "m")
    turn_deg: float = _f(0.0, "largest change of walking direction", "deg")
    stopped: bool = _f(False, "the target stopped (the coder's stop rule)")
    slowdown: float = _f(
        0.0, "largest fall of the smoothed speed below the baseline speed, as a share of it", "1"
    )
    fits: bool = _f(
        True,
        "the track meets every quantity of its category's definition; false: it fits none "
        "cleanly and has the nearest category (docs/paper_readings.md)",
    )
    _absent: frozenset[str] = _internal()
    _extra: Mapping[str, Any] = _internal_extra()


@dataclass(frozen=True)
class Events:
    """Timed events of the interaction."""

    please: tuple[float, ...] = _f((), "times the robot said 'Please'", T0)
    _absent: frozenset[str] = _internal()
    _extra: Mapping[str, Any] = _internal_extra()


@dataclass(frozen=True)
class Timing:
    """Where and how long a trial ran. Not part of the simulation's result: it differs between
    runs of the same trial."""

    wall_s: float | None = _f(None, "wall-clock time of the trial", "s")
    shared_prefix: bool | None = _f(
        None, "warm-up and pick-up were taken from another condition's run of this trial"
    )
    worker: int | None = _f(None, "process id of the worker that ran it")
    _absent: frozenset[str] = _internal()
    _extra: Mapping[str, Any] = _internal_extra()


_what_ok = {"reaction": "expected a coded reaction", "received": "expected true or false"}


@dataclass(frozen=True)
class TrialRecord:
    """One trial: its identity, how it ended, the interaction's timeline, the handover, the
    coded reaction and safety measures. Fields other than `condition`, `trial` and `status` may
    be missing from a record of a failed trial."""

    condition: str = field(
        metadata=_doc("controller (or policy) name, e.g. proposed, frontal, a giver strategy")
    )
    trial: int = field(metadata=_doc("trial index k within the condition (0-based)", lo=0))
    status: Status = field(metadata=_doc("how the trial ended"))
    attempts: int = field(
        default=1, metadata=_doc("runs it took (a failure is retried once)", lo=1)
    )
    seed: int | None = _f(None, "flow seed of trial k: the same for every condition (CRN)")
    master_seed: int | None = _f(None, "the run's --seed")
    scenario: str | None = _f(None, "the scenario's [scenario] name")
    time_slot: TimeSlot | None = _f(None, "slot of the day whose arrival rate the flow has")
    reason: str | None = _f(None, "why a failed trial failed (one line)")
    traceback: str | None = _f(None, "the failure's traceback, when it raised in a worker")
    timed_out: bool | None = _f(None, "present (true) when a timeout of [trial] ended the trial")
    t_gazestart: float | None = _f(None, "the robot first looked at a target", T0)
    t_approachstart: float | None = _f(None, "the robot started approaching the target", T0)
    t_armstart: float | None = _f(None, "the robot started extending its arm", T0)
    t_ready: float | None = _f(None, "the robot reached its handing position G_ready", T0)
    t_end: float | None = _f(
        None,
        "the controller ended the interaction (pass test; can precede t_handover, which the "
        "post-roll still records)",
        T0,
    )
    side: Side | None = _f(None, "side of the target the approach aimed for (proposed only)")
    target_switches: int | None = _f(None, "times the robot changed its target")
    target_track_id: int | None = _f(None, "tracker id of the coded target")
    target_person: int | None = _f(None, "simulated person id of the coded target")
    t_handover: float | None = _f(None, "someone took the flyer (null: nobody)", T0)
    received_by_other: bool | None = _f(None, "the flyer was taken by someone not the target")
    min_distance_m: float | None = _f(
        None,
        "closest centre-to-centre distance between the robot and anyone, at 10 Hz from t = 0",
        "m",
    )
    robot_contacts: int | None = _f(None, "contacts between the robot and a person")
    contact_speeds_mps: tuple[float, ...] | None = _f(None, "relative speed at each contact", "m/s")
    safety_violations: int | None = _f(
        None, "contacts faster than the safe contact speed (0.3 m/s)"
    )
    robot_time_s: float | None = _f(
        None,
        "robot time of the trial from t = 0, pick-up included (flyers per hour divide by it)",
        "s",
    )
    target_height_m: float | None = _f(None, "the target's body height", "m")
    received: bool | None = _f(
        None, "the target took the flyer (the coded reaction is a receiving one)"
    )
    reaction: Reaction | None = _f(None, "the coder's reaction category (paper section V-C)")
    reaction_truth: Reaction | None = _f(
        None, "the pedestrian model's own decision, to check the coder against"
    )
    coder: CoderMeasures | None = _f(None, "what the coder measured (ok trials with a target)")
    bystander_deviation_m: float | None = _f(
        None,
        "mean, over the others who came within 3 m of the robot, of their largest sideways "
        "distance from their straight walking line",
        "m",
    )
    bystanders: int | None = _f(None, "how many people the bystander deviation averages over")
    events: Events | None = _f(None, "timed events")
    timing: Timing | None = _f(None, "where and how long it ran (differs between runs)")
    _absent: frozenset[str] = _internal()
    _extra: Mapping[str, Any] = _internal_extra()

    def __post_init__(self) -> None:
        # What a coded trial's fields must agree on: a reaction for every ok trial, and
        # `received` is that reaction's.
        if self.status is Status.OK:
            for name in ("reaction", "received"):
                if name in self._absent or getattr(self, name) is None:
                    raise RecordError(name, f"missing or null in an ok record ({_what_ok[name]})")
            assert self.reaction is not None
            if self.received != self.reaction.received:
                raise RecordError(
                    "received",
                    f"is {str(self.received).lower()}, but reaction {self.reaction.value!r} "
                    f"means {str(self.reaction.received).lower()}",
                )

    @property
    def key(self) -> tuple[str, int]:
        return (self.condition, self.trial)

    def to_json(self) -> dict[str, Any]:
        """The record as `trials.jsonl` holds it (plain JSON values)."""
        return _to_json(self)

    @classmethod
    def from_json(cls, data: Any) -> TrialRecord:
        """Validate a decoded JSON value; a RecordError names the first field that does not
        fit and what is allowed."""
        return _from_json(cls, data, "")

    def replace(self, **changes: Any) -> TrialRecord:
        """A copy with fields changed (and validated again)."""
        return _from_json(TrialRecord, {**self.to_json(), **_plain_changes(changes)}, "")


def _plain_changes(changes: dict[str, Any]) -> dict[str, Any]:
    return {k: _plain(v) for k, v in changes.items()}


def json_fields(cls: type) -> list[dataclasses.Field]:
    """The JSON fields of a record class, in declaration order."""
    return [f for f in dataclasses.fields(cls) if not f.metadata.get("internal")]


def _plain(value: Any) -> Any:
    if isinstance(value, Enum):
        return value.value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _to_json(value)
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def _to_json(obj: Any) -> dict[str, Any]:
    absent = getattr(obj, _ABSENT)
    out = {
        f.name: _plain(getattr(obj, f.name)) for f in json_fields(type(obj)) if f.name not in absent
    }
    out.update(getattr(obj, _EXTRA))
    return out


def _what(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return f"{_what(args[0])} or null"
    if isinstance(tp, type) and issubclass(tp, Enum):
        return "one of " + ", ".join(repr(m.value) for m in tp)
    if dataclasses.is_dataclass(tp):
        return "an object"
    if origin is tuple:
        return f"a list of {_what(typing.get_args(tp)[0])}s"
    return {int: "an integer", float: "a number", bool: "true or false", str: "a string"}[tp]


def _convert(value: Any, tp: Any, f: dataclasses.Field | None, key: str) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None:
            return None
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if dataclasses.is_dataclass(args[0]) or typing.get_origin(args[0]) is tuple:
            return _convert(value, args[0], f, key)  # its error names the inner field
        try:
            return _convert(value, args[0], f, key)
        except RecordError:
            raise RecordError(key, f"got {_short(value)}, expected {_what(tp)}") from None
    bad = RecordError(key, f"got {_short(value)}, expected {_what(tp)}")
    if isinstance(tp, type) and issubclass(tp, Enum):
        if not isinstance(value, str):
            raise bad
        try:
            return tp(value)
        except ValueError:
            raise bad from None
    if dataclasses.is_dataclass(tp):
        return _from_json(tp, value, key)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise bad
        inner = typing.get_args(tp)[0]
        return tuple(_convert(v, inner, None, f"{key}[{i}]") for i, v in enumerate(value))
    if tp is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if tp is str:
        if not isinstance(value, str):
            raise bad
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise bad
    if tp is int:
        if not isinstance(value, int):
            raise bad
        lo = f.metadata.get("lo") if f is not None else None
        if lo is not None and value < lo:
            raise RecordError(key, f"got {value!r}, expected an integer >= {lo}")
        return value
    if not math.isfinite(value):
        raise RecordError(key, f"got {value!r}, expected a finite number")
    return value  # an int stays an int, so that a rewritten file keeps its bytes


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


@functools.cache
def _type_hints(cls: type) -> dict[str, Any]:
    """The field types of a record class, evaluated once: evaluating its string annotations
    was two thirds of the time to read a record back."""
    return typing.get_type_hints(cls)


def _from_json(cls: type[T], data: Any, prefix: str) -> T:
    if not isinstance(data, Mapping):
        raise RecordError(prefix or "record", f"got {_short(data)}, expected a JSON object")
    hints = _type_hints(cls)
    fields = json_fields(cls)
    kwargs: dict[str, Any] = {}
    absent = set()
    for f in fields:
        key = f"{prefix}.{f.name}" if prefix else f.name
        if f.name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise RecordError(key, "missing (a required field)")
            absent.add(f.name)
            continue
        kwargs[f.name] = _convert(data[f.name], hints[f.name], f, key)
    names = {f.name for f in fields}
    extra = {k: v for k, v in data.items() if k not in names}
    bad_keys = [k for k in extra if not isinstance(k, str) or k.startswith("_")]
    if bad_keys:
        raise RecordError(prefix or "record", f"field name {bad_keys[0]!r} is not allowed")
    try:
        return cls(**kwargs, _absent=frozenset(absent), _extra=extra)  # type: ignore[call-arg]
    except RecordError as exc:
        if prefix:
            raise RecordError(f"{prefix}.{exc.key}", exc.problem) from None
        raise
