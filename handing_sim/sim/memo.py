"""Physics steps a world has run before, remembered (`StepMemo`), for the control steps in
which nothing but the robot's own state and setpoints can change what MuJoCo computes.

MuJoCo's step is a deterministic function of its integration state (positions, velocities,
actuator activations, warm start, every input). Mocap bodies have no degrees of freedom: they
enter the physics only through the contacts their geoms make. So while no pedestrian body can
touch the robot (`Stepper.watched_rows` proves that for a control step) and every other mocap
geom collides with nothing, a control step that starts from a state the world started from
before, with the same setpoints, ends in the state it ended in then, bit for bit, wherever the
people are and whatever the clock says. Trials repeat such steps often: every trial's pick-up
starts from the same keyframe and runs the same arm motion, and a robot that then waits at home
for someone to come often does so from the same state.

A remembered step is replayed as its last physics step alone, from the state it started from:
MuJoCo then computes every derived quantity (positions, contacts, sensors, the warm start) as
the original last step did, so mjData after the replay equals mjData after the original in
every state and derived field (MuJoCo's own counters of memory use and time aside), and the 19
steps before it are skipped. Time is not part of the key (nothing in the model depends on it,
and the project installs no MuJoCo callback); the clock is advanced by the same additions
MuJoCo makes. tests/test_step_memo.py checks replays against stepping on random plans and
whole trials with and without the memo.

The memo assumes that nothing edits the model between the world's resets but the world itself
(the pedestrians' shapes, which cannot reach the robot): `World.reset` and `World.restore`
compare a fingerprint of everything else in the model and forget every step on a change. Code
that edits `world.model` at other times calls `world.memo.clear()` (or sets `world.memo.enabled
= False`)."""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Iterable

import mujoco
import numpy as np

__all__ = ["MEMO_SPEC", "StepMemo", "model_fingerprint"]

_S = mujoco.mjtState
# Everything mj_step reads of mjData but the clock, the mocap poses (placed by the stepper:
# they change no contact while nobody is near) and the applied forces (nothing here applies
# any; `World.advance_alone` neither looks up nor stores a step while one is applied).
MEMO_SPEC = int(_S.mjSTATE_INTEGRATION) & ~int(
    _S.mjSTATE_TIME
    | _S.mjSTATE_MOCAP_POS
    | _S.mjSTATE_MOCAP_QUAT
    | _S.mjSTATE_QFRC_APPLIED
    | _S.mjSTATE_XFRC_APPLIED
)


def model_fingerprint(model: mujoco.MjModel, skip_geoms: Iterable[int] = ()) -> bytes:
    """A digest of every array and option of `model`, leaving out the rows of `skip_geoms` in
    the geom fields the world edits at run time (the pedestrians' shapes)."""
    keep = np.ones(model.ngeom, dtype=bool)
    keep[np.fromiter(skip_geoms, dtype=int)] = False
    digest = hashlib.blake2b(digest_size=16)
    for name in _model_arrays(model):
        value = getattr(model, name)
        if name.startswith("geom_") and value.shape[:1] == (model.ngeom,):
            value = value[keep]
        digest.update(name.encode())
        digest.update(np.ascontiguousarray(value).tobytes())
    opt = model.opt
    for name in sorted(n for n in dir(opt) if not n.startswith("_")):
        value = getattr(opt, name)
        if isinstance(value, np.ndarray):
            digest.update(value.tobytes())
        elif isinstance(value, (int, float)):
            digest.update(f"{name}={value!r}".encode())
    return digest.digest()


# Fields that cannot change a physics step: the textures' pixels (1.4 MB of the hall's floor
# and walls, which would dominate the digest's cost) and the names.
_NOT_PHYSICS = ("tex_", "name_", "names", "paths", "text_")


_ARRAY_FIELDS: dict[type, tuple[str, ...]] = {}


def _model_arrays(model: mujoco.MjModel) -> tuple[str, ...]:
    """The names of the model's array fields that can change a physics step (the same for
    every model of these bindings: found once)."""
    names = _ARRAY_FIELDS.get(type(model))
    if names is None:
        names = tuple(
            n
            for n in sorted(dir(model))
            if not n.startswith(("_", *_NOT_PHYSICS))
            and isinstance(getattr(model, n, None), np.ndarray)
        )
        _ARRAY_FIELDS[type(model)] = names
    return names


class StepMemo:
    """The control steps a world ran with nothing near the robot, by the state they started
    from and their setpoints: for each, the state its last physics step started from.

    `capacity`: entries kept (least recently used first out; about 3 kB each with the
    project's robot: 12 MB when full). `hits` and `misses` count lookups since construction."""

    def __init__(self, capacity: int = 4096) -> None:
        self.capacity = int(capacity)
        self.enabled = True
        self.hits = 0
        self.misses = 0
        self._table: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self._fingerprint: bytes | None = None
        self._cleared = False

    def __len__(self) -> int:
        return len(self._table)

    @property
    def fingerprint(self) -> bytes | None:
        """The model's fingerprint at the last check; None after `clear` (the model may have
        been edited since) until the next check."""
        return None if self._cleared else self._fingerprint

    def clear(self) -> None:
        """Forget every step (after an edit of the model)."""
        self._table.clear()
        self._cleared = True

    def check_model(self, fingerprint: bytes) -> None:
        """Forget every step if the model's `fingerprint` changed since the last check."""
        if fingerprint != self._fingerprint:
            self._table.clear()
            self._fingerprint = fingerprint
        self._cleared = False

    def get(self, key: bytes) -> np.ndarray | None:
        """The state the remembered step's last physics step started from (MEMO_SPEC), or
        None."""
        table = self._table
        found = table.get(key)
        if found is None:
            self.misses += 1
            return None
        table.move_to_end(key)
        self.hits += 1
        return found

    def put(self, key: bytes, last_start: np.ndarray) -> None:
        table = self._table
        table[key] = last_start
        if len(table) > self.capacity:
            table.popitem(last=False)
