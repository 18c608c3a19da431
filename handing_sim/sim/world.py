"""The MuJoCo world of a scenario: its compiled model (handing_sim.sim.scene builds it) and data,
with dm_control-style named accessors. A leaf: it builds nothing above it and decides nothing;
the stepper (handing_sim.sim.stepper) writes the actuators' setpoints and the crowd's state into
it and advances it. Nothing else in the project indexes `qpos`, `ctrl` or `mocap_pos` by hand.

Positions read from `data.xpos`/`site_xpos` are those MuJoCo computed at the start of the last
physics step, i.e. at most one step (5 ms) old; poses read from `qpos` and `mocap_pos` are now."""

from __future__ import annotations

import copy
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import mujoco.rollout
import numpy as np

from handing_sim.core.errors import PhysicsError, UserError
from handing_sim.core.geometry import Geometry
from handing_sim.core.paths import asset
from handing_sim.robot.arm import ARM_JOINTS
from handing_sim.sim.memo import MEMO_SPEC, StepMemo, model_fingerprint
from handing_sim.sim.scene import (
    CORRIDOR_GEOMETRY,
    FLYER_SITE_SENSOR,
    PED_DEFAULT_HEIGHT,
    PED_HEAD_RADIUS,
    PED_HEIGHT_RANGE,
    PED_TORSO_RADIUS,
    POOL_LIMIT,
    build_lean,
    build_model,
    build_robot_alone,
    one_line,
    park,
    ped_shapes,
)

__all__ = ["CORRIDOR_GEOMETRY", "POOL_LIMIT", "World", "WorldSnapshot"]

# The flyer in its holder's frame: the clip grips 1 cm of the sheet's short edge and the sheet
# extends 0.21 m beyond the fingertips (holder -z), its width across the hand (holder y).
_FLYER_HALF_LENGTH = 0.105
FLYER_OFFSET = np.array([0.0, 0.0, -(_FLYER_HALF_LENGTH - 0.01)])
FLYER_ROT = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # columns: box axes
FLYER_QUAT = np.zeros(4)
mujoco.mju_mat2Quat(FLYER_QUAT, FLYER_ROT.ravel())

# What `advance_scripted` hands MuJoCo's rollout for every step: all of mjData's user inputs
# (ctrl, applied forces, equality switches, mocap poses, userdata), so that it clears none.
_USER = int(mujoco.mjtState.mjSTATE_USER)
_FULLPHYSICS = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
_INTEGRATION = int(mujoco.mjtState.mjSTATE_INTEGRATION)

_WARNING_NAMES = {
    int(v): name for name, v in mujoco.mjtWarning.__members__.items() if name != "mjNWARNING"
}


def _yaw_quat(yaw: np.ndarray) -> np.ndarray:
    half = 0.5 * np.asarray(yaw, dtype=float)
    q = np.zeros((*half.shape, 4))
    q[..., 0] = np.cos(half)
    q[..., 3] = np.sin(half)
    return q


# The model fields activate_pedestrian changes (a trial's only edits to the model).
_SHAPE_FIELDS = ("geom_size", "geom_pos", "geom_rbound", "geom_aabb")
# The robot alone leaves out the walls and obstacles it cannot reach within a control step
# (World._advance_robot_alone): every robot geom that collides lies within ROBOT_REACH of the
# base's origin, seen from above, whatever the joints (tests/test_step_memo.py checks this over
# the joints' ranges), and the base moves less than STEP_TRAVEL in a control step (0.07 m at
# its top speed; a larger move discards the steps on the robot alone).
ROBOT_REACH = 1.0  # m
STEP_TRAVEL = 0.5  # m
_REACH_MARGIN = 0.5  # m: how far the robot moves before the walls within reach are listed again
# What a lean model (the robot alone, the lean scene) holds as the full model does, though its
# compiler derives it from geoms it leaves out: a rotational dof's length scale (read by
# MuJoCo's sleeping of trees) and the model's mean sizes.
_DERIVED_ARRAYS = ("dof_length",)
_DERIVED_STATS = ("meaninertia", "meanmass", "meansize", "extent", "center")


@dataclass
class _LeanScene:
    """A lean scene (scene.build_lean) and its pedestrians' geoms, by slot, with the count of
    the world's shape writes it last took the shapes at."""

    model: mujoco.MjModel
    data: mujoco.MjData
    ped_geoms: np.ndarray
    shapes: int = -1


@dataclass(frozen=True)
class WorldSnapshot:
    """A `World`'s state at one instant (`World.snapshot`)."""

    sizes: tuple[int, ...]  # the model's, see World._sizes
    data: mujoco.MjData
    geoms: tuple[np.ndarray, ...]  # the model's _SHAPE_FIELDS
    flyer_holder: int | None
    warnings: bytes  # the warning counts last accepted (World.check_warnings)
    ped_active: np.ndarray
    ped_height: np.ndarray


class World:
    """One scenario's compiled model and data, with named accessors.

    Arguments: `geometry` (walls, openings, obstacles), `n_pedestrians` (pool size, 0 to
    POOL_LIMIT), `scene` (an asset file name or path). Raises AssetError for a missing or
    uncompilable asset and UserError for a pool larger than POOL_LIMIT."""

    def __init__(
        self,
        geometry: Geometry = Geometry(),  # noqa: B008 (frozen)
        n_pedestrians: int = 30,
        scene: str = "mall_hall.xml",
    ) -> None:
        if not 0 <= int(n_pedestrians) <= POOL_LIMIT:
            raise UserError(
                f"{n_pedestrians} pedestrians requested; the pool holds 0 to {POOL_LIMIT}"
            )
        self.geometry = geometry
        self.n_pedestrians = int(n_pedestrians)
        self.scene_path: Path = asset(scene)
        self.model = build_model(geometry, self.n_pedestrians, self.scene_path)
        self.data = mujoco.MjData(self.model)
        self.dt = float(self.model.opt.timestep)
        self._index()
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self.reset()
        self.robot_height = self._measure_robot_height()

    def _index(self) -> None:
        m = self.model
        self._root_body = m.body("robovie").id
        root = m.joint("root")
        self._qpos_root = int(root.qposadr[0])
        self._qvel_root = int(root.dofadr[0])
        self._arm_qpos = np.array([m.joint(n).qposadr[0] for n in ARM_JOINTS])
        self._gaze_site = m.site("gaze").id
        self._clip_site = m.site("r_clip").id
        self._flyer_mocap = int(m.body_mocapid[m.body("flyer").id])
        self._ped_mocap = np.array(
            [m.body_mocapid[m.body(f"ped{k}").id] for k in range(self.n_pedestrians)], dtype=int
        )
        self._hand_mocap = np.array(
            [m.body_mocapid[m.body(f"ped{k}_hand_body").id] for k in range(self.n_pedestrians)],
            dtype=int,
        )
        self._ped_torso = np.array(
            [m.geom(f"ped{k}_torso").id for k in range(self.n_pedestrians)], dtype=int
        )
        self._ped_head = np.array(
            [m.geom(f"ped{k}_head").id for k in range(self.n_pedestrians)], dtype=int
        )
        self._warn_count = self.data.warning.number  # a view into mjData
        # Views into mjData (its buffers stay in place, mj_copyData included), read at every
        # physics step: a property lookup through the bindings costs as much as the read.
        self._qpos, self._qvel = self.data.qpos, self.data.qvel
        self._mocap_pos, self._site_xpos = self.data.mocap_pos, self.data.site_xpos
        self._mocap_quat, self._site_xmat = self.data.mocap_quat, self.data.site_xmat
        self._ctrl = self.data.ctrl
        self._warn_seen = b""  # the warning counts last accepted; set by reset
        # advance_scripted's buffers: one user-input vector per step (mj_getState's layout:
        # ctrl first, then the lower state bits in order), and the rollout runner (made on
        # first use: it holds no state between calls).
        self._user_size = mujoco.mj_stateSize(m, _USER)
        mocap_pos = int(mujoco.mjtState.mjSTATE_MOCAP_POS)
        self._user_mocap_pos = mujoco.mj_stateSize(m, _USER & (mocap_pos - 1))
        self._user_mocap_quat = self._user_mocap_pos + 3 * m.nmocap
        self._state0 = np.empty((1, mujoco.mj_stateSize(m, _FULLPHYSICS)))
        self._rollout: mujoco.rollout.Rollout | None = None
        self._clip_sensor = int(m.sensor_adr[m.sensor(FLYER_SITE_SENSOR).id])
        self._integration_size = mujoco.mj_stateSize(m, _INTEGRATION)
        self._ped_height = np.full(self.n_pedestrians, PED_DEFAULT_HEIGHT)
        self._ped_active = np.zeros(self.n_pedestrians, dtype=bool)
        # Which geoms belong to the robot (its subtree), and which slot owns a pedestrian geom.
        body_root = m.body_rootid[m.geom_bodyid]
        self._geom_is_robot = body_root == self._root_body
        geom_slot = np.full(m.ngeom, -1, dtype=int)
        geom_slot[self._ped_torso] = np.arange(self.n_pedestrians)
        geom_slot[self._ped_head] = np.arange(self.n_pedestrians)
        # Lists: robot_pedestrian_contacts looks them up per contact in plain Python.
        self._geom_slot_list: list[int] = geom_slot.tolist()
        self._geom_is_robot_list: list[bool] = self._geom_is_robot.tolist()
        self._chassis = m.geom("chassis").id
        # Read by everyone who looks at the giver, every control step; nothing resizes it.
        self._robot_radius = float(m.geom_size[self._chassis, 0])
        self._key_home = m.key("home").id
        self._flyer_holder: int | None = None
        self._q_holder, self._q_flyer, self._offset = np.zeros(4), np.zeros(4), np.zeros(3)
        self._up_mat = np.empty(9)  # robot_up_z's rotation matrix
        # The control steps run with nobody near the robot, remembered (advance_alone). Sound
        # only if no mocap geom but a pedestrian's torso or head can collide with anything.
        self.memo = StepMemo()
        self._memo_state = np.empty(mujoco.mj_stateSize(m, MEMO_SPEC))
        self._ped_geoms = np.concatenate([self._ped_torso, self._ped_head])
        mocap_geom = m.body_mocapid[m.geom_bodyid] >= 0
        mocap_geom[self._ped_geoms] = False
        self._memo_sound = not (m.geom_contype[mocap_geom] | m.geom_conaffinity[mocap_geom]).any()
        # The robot alone (the scene without pedestrian bodies, scene.build_robot_alone), for
        # the physics steps of those control steps that no step before it (advance_alone); the
        # lean scene (the whole pool, scene.build_lean) for advance_scripted's. Each without
        # what the robot cannot reach: one per set of walls and obstacles within its reach
        # (usually none), built on first use, and used only while the model is the one built
        # here (its fingerprint, now).
        self._alone: dict[frozenset[str], tuple[mujoco.MjModel, mujoco.MjData]] = {}
        self._lean: dict[frozenset[str], _LeanScene] = {}
        self._shapes = 0  # counts the writes of pedestrians' shapes (activate_pedestrian, restore)
        self._near: tuple[float, float, frozenset[str]] = (math.inf, math.inf, frozenset())
        self._lean_state = np.empty(mujoco.mj_stateSize(m, _INTEGRATION))
        self._statics = _static_boxes(m)
        self._built_as = model_fingerprint(m, self._ped_geoms)

    @property
    def memo_sound(self) -> bool:
        """Whether no mocap geom but a pedestrian's torso or head collides with anything (the
        hands and the flyer change nothing MuJoCo computes)."""
        return self._memo_sound

    @property
    def robot_body(self) -> int:
        """Body index of the robot's root (its free joint's body)."""
        return self._root_body

    def robot_geoms(self) -> np.ndarray:
        """Indices of the geoms in the robot's subtree."""
        return np.flatnonzero(self._geom_is_robot)

    @property
    def pedestrian_radius(self) -> float:
        """Horizontal extent (m) of a pedestrian's colliding body from its centre line."""
        return max(PED_TORSO_RADIUS, PED_HEAD_RADIUS)

    def actuator_ids(self, names: tuple[str, ...]) -> np.ndarray:
        """Actuator indices of `names` (for the actuator layer)."""
        return np.array([self.model.actuator(n).id for n in names], dtype=int)

    # ------------------------------------------------------------------ simulation
    @property
    def time(self) -> float:
        """Simulation time, s."""
        return float(self.data.time)

    def reset(self, robot_pose: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0)) -> None:
        """Keyframe `home` with the robot at (x, y, yaw); every pedestrian parked; flyer in the
        clip. The actuators' setpoints are the keyframe's until someone writes others
        (`write_ctrl`, then `forward`)."""
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self._key_home)
        x, y, yaw = (float(v) for v in robot_pose)
        a = self._qpos_root
        d.qpos[a : a + 3] = (x, y, 0.0)
        d.qpos[a + 3 : a + 7] = _yaw_quat(np.array(yaw))
        for k in range(self.n_pedestrians):
            self.deactivate_pedestrian(k)
        self._flyer_holder = None
        self.forward()
        self._warn_seen = self._warn_count.tobytes()
        self.memo.check_model(model_fingerprint(m, self._ped_geoms))

    def forward(self) -> None:
        """Recompute the derived quantities (positions of bodies and sites, contacts) from the
        state, and put the flyer in its holder (mj_forward: no time passes)."""
        mujoco.mj_forward(self.model, self.data)
        self.place_flyer()

    def snapshot(self) -> WorldSnapshot:
        """Everything a trial changes in this world: mjData, the pedestrian bodies' shapes and
        the flyer's holder. `restore` returns to it exactly."""
        m = self.model
        return WorldSnapshot(
            sizes=self._sizes(),
            data=copy.copy(self.data),
            geoms=tuple(getattr(m, name).copy() for name in _SHAPE_FIELDS),
            flyer_holder=self._flyer_holder,
            warnings=self._warn_seen,
            ped_active=self._ped_active.copy(),
            ped_height=self._ped_height.copy(),
        )

    def restore(self, snap: WorldSnapshot) -> None:
        """Return to `snap` (from `snapshot` of this world or of one built with the same
        arguments); stepping on from here is the same, bit for bit, as stepping on from there."""
        if snap.sizes != self._sizes():
            raise ValueError("world snapshot taken from a world of another model")
        m = self.model
        mujoco.mj_copyData(self.data, m, snap.data)
        self._shapes += 1
        for name, src in zip(_SHAPE_FIELDS, snap.geoms, strict=True):
            getattr(m, name)[:] = src
        self._flyer_holder = snap.flyer_holder
        self._warn_seen = snap.warnings
        self._ped_active[:] = snap.ped_active
        self._ped_height[:] = snap.ped_height
        self.memo.check_model(model_fingerprint(m, self._ped_geoms))

    def _sizes(self) -> tuple[int, ...]:
        m = self.model
        return (m.nq, m.nv, m.nu, m.na, m.nbody, m.ngeom, m.nsite, m.nmocap, m.nsensordata)

    def write_ctrl(self, ids: np.ndarray | slice, values: np.ndarray) -> None:
        """Set the actuator setpoints `ids` to `values` (held until written again)."""
        self._ctrl[ids] = values

    def ctrl(self, ids: np.ndarray | slice) -> np.ndarray:
        """The actuator setpoints `ids` now (a copy)."""
        return self._ctrl[ids].copy()

    def advance(self, n: int = 1) -> None:
        """`n` physics steps with the setpoints as they are, no checks (see `check`)."""
        mujoco.mj_step(self.model, self.data, n)

    def advance_alone(self, ctrl_ids: np.ndarray, plan: np.ndarray, starts: list[int]) -> bool:
        """One physics step per row of `plan` (setpoints of `ctrl_ids`; `starts`: where its
        runs of equal rows begin, `Actuators.plan_runs`), no checks, in a control step in which
        no pedestrian body can touch the robot (the caller's proof: `Stepper.watched_rows`).

        The same floats as writing each run's row and advancing through it; but when this
        world ran the same rows from the same state before (handing_sim.sim.memo), only the
        last step runs, from the state it started from then. Returns whether it did."""
        m, d, n = self.model, self.data, len(plan)
        memo = self.memo
        # count_nonzero: any() of a float array, without the reduction machinery (a third).
        if not (memo.enabled and self._memo_sound and n) or (
            np.count_nonzero(d.qfrc_applied) or np.count_nonzero(d.xfrc_applied)
        ):
            self.advance_runs(ctrl_ids, plan, starts)
            return False
        state = self._memo_state
        mujoco.mj_getState(m, d, state, MEMO_SPEC)
        key = b"".join((state.tobytes(), plan.tobytes(), np.asarray(ctrl_ids).tobytes()))
        last_start = memo.get(key)
        if last_start is not None:
            t, dt = float(d.time), float(m.opt.timestep)
            for _ in range(n - 1):  # the clock as MuJoCo's steps would have moved it
                t += dt
            mujoco.mj_setState(m, d, last_start, MEMO_SPEC)
            d.time = t
            mujoco.mj_step(m, d)
            return True
        seen = self._warn_count.tobytes()
        if not self._advance_robot_alone(ctrl_ids, plan, starts, state):
            self.advance_runs(ctrl_ids, plan, starts, n - 1)
        # The last row is written by the runs above if its run began earlier.
        if starts[-1] == n - 1:
            self._ctrl[ctrl_ids] = plan[n - 1]
        last_start = np.empty_like(state)
        mujoco.mj_getState(m, d, last_start, MEMO_SPEC)
        mujoco.mj_step(m, d)
        if self._warn_count.tobytes() == seen:  # a step that warned is never replayed
            memo.put(key, last_start)
        return False

    def _advance_robot_alone(
        self,
        ctrl_ids: np.ndarray,
        plan: np.ndarray,
        starts: list[int],
        state: np.ndarray,
    ) -> bool:
        """All but the last of `advance_alone`'s physics steps, from `state` (this world's
        MEMO_SPEC state now; overwritten), on the robot alone: the same scene without
        pedestrian bodies, which cost MuJoCo their kinematics and collision tests at every
        step. With nobody able to touch the robot they change nothing a step computes of it
        (handing_sim.sim.memo), so the robot alone ends in the same state, bit for bit
        (tests/test_step_memo.py): that state goes into this world, whose clock moves by the
        same additions. False, and nothing changed, where it cannot be used: a model edited
        since it was built, or a step that warned."""
        n = len(plan)
        if n < 2 or self.memo.fingerprint != self._built_as:
            return False
        x, y, _ = self._robot_xy_yaw()
        am, ad = self._robot_alone(self._reachable(x, y))
        mujoco.mj_setState(am, ad, state, MEMO_SPEC)
        ad.time = self.data.time
        seen = ad.warning.number.tobytes()
        ctrl = ad.ctrl
        for k, end in zip(starts, [*starts[1:], n], strict=True):
            if k >= n - 1:
                break
            ctrl[ctrl_ids] = plan[k]
            mujoco.mj_step(am, ad, min(end, n - 1) - k)
        if ad.warning.number.tobytes() != seen:
            return False
        root = self._qpos_root
        ax, ay = ad.qpos[root : root + 2].tolist()
        if math.hypot(ax - x, ay - y) >= STEP_TRAVEL:  # out of the walls' margin: not trusted
            return False
        mujoco.mj_getState(am, ad, state, MEMO_SPEC)
        mujoco.mj_setState(self.model, self.data, state, MEMO_SPEC)
        self.data.time = ad.time
        return True

    def _reachable(self, x: float, y: float) -> frozenset[str]:
        """The walls and obstacles the robot can reach in a control step from its base at
        (x, y), and perhaps some more: those within reach of where it was when they were last
        listed, with the distance it has moved since as a margin (a wall listed that it cannot
        reach only costs its narrow-phase tests)."""
        cx, cy, near = self._near
        if math.hypot(x - cx, y - cy) <= _REACH_MARGIN:
            return near
        reach = ROBOT_REACH + STEP_TRAVEL + _REACH_MARGIN
        near = frozenset(
            name
            for name, x0, y0, x1, y1 in self._statics
            if math.hypot(max(x0 - x, 0.0, x - x1), max(y0 - y, 0.0, y - y1)) <= reach
        )
        self._near = (x, y, near)
        return near

    def _lean_world(self, near: frozenset[str]) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """This world's lean scene with the walls and obstacles `near` (built on first use),
        its pedestrians shaped as this model's are now."""
        lean = self._lean.get(near)
        if lean is None:
            model = build_lean(self.geometry, self.n_pedestrians, self.scene_path, near)
            _copy_derived(model, self.model)
            names = [self.model.geom(int(g)).name for g in self._ped_geoms]
            ids = np.array([model.geom(name).id for name in names], dtype=int)
            lean = self._lean[near] = _LeanScene(model, mujoco.MjData(model), ids)
        if lean.shapes != self._shapes:
            for name in _SHAPE_FIELDS:
                shapes = getattr(self.model, name)[self._ped_geoms]
                getattr(lean.model, name)[lean.ped_geoms] = shapes
            lean.shapes = self._shapes
        return lean.model, lean.data

    def _robot_alone(self, near: frozenset[str]) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """The robot alone with the walls and obstacles `near` (built on first use)."""
        alone = self._alone.get(near)
        if alone is None:
            model = build_robot_alone(self.geometry, self.scene_path, near)
            _copy_derived(model, self.model)
            alone = self._alone[near] = (model, mujoco.MjData(model))
        return alone

    def advance_runs(
        self, ctrl_ids: np.ndarray, plan: np.ndarray, starts: list[int], n: int | None = None
    ) -> None:
        """The physics steps of the first `n` rows of `plan` (all by default), no checks: for
        each run of equal rows (`starts`: where they begin), its row written to the setpoints
        `ctrl_ids` and one mj_step call through it."""
        n = len(plan) if n is None else n
        ctrl = self._ctrl
        for k, end in zip(starts, [*starts[1:], len(plan)], strict=True):
            if k >= n:
                break
            ctrl[ctrl_ids] = plan[k]
            mujoco.mj_step(self.model, self.data, min(end, n) - k)

    def advance_scripted(
        self,
        ctrl_ids: np.ndarray,
        ctrl_rows: np.ndarray,
        mocap_ids: np.ndarray,
        points: np.ndarray,
        quat: np.ndarray,
        flyer_sites: bool = False,
    ) -> np.ndarray | None:
        """`len(ctrl_rows)` physics steps, no checks, in one call into MuJoCo: the same floats
        as, for each step k, `write_ctrl(ctrl_ids, ctrl_rows[k])`, `advance(1)` and then (but
        after the last) `place_pedestrian_points(mocap_ids, points[k], quat)`, with mjData
        left as they leave it (tests/test_scripted_steps.py). With `flyer_sites`, returns
        `hand_position()` as it was after each step (n, 3). MuJoCo's rollout sets each step's
        inputs and steps, without Python between the steps; it stops after a step that warns,
        as `check_warnings` would have raised there."""
        m, d, n = self.model, self.data, len(ctrl_rows)
        if n == 0:
            return np.empty((0, 3)) if flyer_sites else None
        if self._rollout is None:
            self._rollout = mujoco.rollout.Rollout(nthread=0)  # on the calling thread
        control = np.empty((1, n, self._user_size))
        rows = control[0]
        mujoco.mj_getState(m, d, rows[0], _USER)  # everything as it is now ...
        rows[1:] = rows[0]
        rows[:, ctrl_ids] = ctrl_rows  # ... but the setpoints of each step
        # ... and the pedestrians' poses from the second step on (views into `control`).
        nm, pos0, quat0 = m.nmocap, self._user_mocap_pos, self._user_mocap_quat
        rows[1:, pos0 : pos0 + 3 * nm].reshape(n - 1, nm, 3)[:, mocap_ids] = points
        rows[1:, quat0 : quat0 + 4 * nm].reshape(n - 1, nm, 4)[:, mocap_ids] = quat
        state0 = self._state0
        mujoco.mj_getState(m, d, state0[0], _FULLPHYSICS)
        sites = self._scripted_lean(control, state0, flyer_sites)
        if sites is not False:
            return sites
        sensors = np.empty((1, n, m.nsensordata)) if flyer_sites else None
        # The rollout restarts the warning counts from zero: add back those already accepted.
        seen = self._warn_count.copy()
        self._rollout.rollout(
            [m],
            [d],
            state0,
            control,
            control_spec=_USER,
            skip_checks=True,  # the shapes are right by construction
            nstep=n,
            initial_warmstart=d.qacc_warmstart.reshape(1, -1).copy(),
            sensordata=sensors,
        )
        self._warn_count += seen
        if sensors is None:
            return None
        # The sensor copies site_xpos as each step's kinematics (before its integration) left
        # it: what hand_position() reads after that step.
        return sensors[0, :, self._clip_sensor : self._clip_sensor + 3]

    def _scripted_lean(
        self, control: np.ndarray, state0: np.ndarray, flyer_sites: bool
    ) -> np.ndarray | bool | None:
        """`advance_scripted`'s steps but the last on the lean scene (`_lean_world`), whose
        state then goes into this world for the last: the same floats, since the geoms the
        lean scene leaves out make no contact and feed nothing back, and the last step here
        computes every derived quantity. False, with nothing changed, where it cannot be used
        (fewer than two steps, a model edited since it was built) or a lean step warned (this
        world then runs them, and warns where it would have)."""
        m, d, n = self.model, self.data, control.shape[1]
        if n < 2 or self.memo.fingerprint != self._built_as:
            return False
        x, y, _ = self._robot_xy_yaw()
        lm, ld = self._lean_world(self._reachable(x, y))
        sensors = np.empty((1, n - 1, lm.nsensordata)) if flyer_sites else None
        assert self._rollout is not None
        self._rollout.rollout(
            [lm],
            [ld],
            state0,
            control[:, : n - 1],
            control_spec=_USER,
            skip_checks=True,
            nstep=n - 1,
            initial_warmstart=d.qacc_warmstart.reshape(1, -1).copy(),
            sensordata=sensors,
        )
        if ld.warning.number.any():
            return False
        state = self._lean_state
        mujoco.mj_getState(lm, ld, state, _INTEGRATION)
        mujoco.mj_setState(m, d, state, _INTEGRATION)
        mujoco.mj_setState(m, d, control[0, n - 1], _USER)  # the last step's inputs
        mujoco.mj_step(m, d)
        if sensors is None:
            return None
        sites = np.empty((n, 3))
        sites[: n - 1] = sensors[0, :, :3]  # the lean scene's only sensor: the flyer site's
        sites[n - 1] = d.sensordata[self._clip_sensor : self._clip_sensor + 3]
        return sites

    def integration_state(self) -> tuple[np.ndarray, np.ndarray]:
        """What the next physics steps start from (MuJoCo's integration state: time, positions,
        velocities, warm start, every input) and the warning counts: `set_integration_state`
        returns to it, and stepping on from there is the same, bit for bit."""
        state = np.empty(self._integration_size)
        mujoco.mj_getState(self.model, self.data, state, _INTEGRATION)
        return state, self._warn_count.copy()

    def set_integration_state(self, saved: tuple[np.ndarray, np.ndarray]) -> None:
        """Return to an `integration_state()` of this world, taken since the last `reset` or
        `restore` (mjData's derived fields are recomputed at the next step, before anyone
        reads them)."""
        state, warnings = saved
        mujoco.mj_setState(self.model, self.data, state, _INTEGRATION)
        self._warn_count[:] = warnings

    def step(self, n: int = 1, flyer: bool = True) -> None:
        """`n` physics steps with the setpoints as they are, then `check`; `flyer`: move the
        (visual, non-colliding) flyer to its holder afterwards."""
        self.advance(n)
        self.check()
        if flyer:
            self.place_flyer()

    def check(self) -> None:
        """Raise PhysicsError on a NaN in qpos/qvel or a MuJoCo warning since the last check."""
        self.check_warnings()
        # A sum is NaN (or inf) exactly when some element is non-finite or the state blew up.
        if not math.isfinite(float(self._qpos.sum()) + float(self._qvel.sum())):
            raise PhysicsError(f"t = {self.data.time:.3f} s: NaN in the state")

    def check_warnings(self) -> None:
        """Raise PhysicsError on a MuJoCo warning since the last check (the per-step part of
        `check`: MuJoCo itself warns, at the next step, of a NaN in qpos or qvel)."""
        # The counts only grow between resets: any change is a new warning, reported once.
        seen = self._warn_count.tobytes()
        if seen != self._warn_seen:
            self._warn_seen = seen
            raise PhysicsError(f"t = {self.data.time:.3f} s: MuJoCo warning {self._warning_name()}")

    def _warning_name(self) -> str:
        numbers = self.data.warning.number
        hits = [_WARNING_NAMES.get(i, str(i)) for i in np.flatnonzero(numbers)]
        return ", ".join(hits) or "unknown"

    # ------------------------------------------------------------------ robot
    def robot_pose(self) -> np.ndarray:
        """(x, y, yaw) of the robot in the hall frame: m, m, rad."""
        return np.array(self._robot_xy_yaw())

    def _robot_xy_yaw(self) -> tuple[float, float, float]:
        """`robot_pose` as plain floats: the same double arithmetic as on numpy scalars, at a
        fraction of the cost (this runs several times per control step)."""
        x, y, _, w, qx, qy, qz = self._qpos[self._qpos_root : self._qpos_root + 7].tolist()
        return x, y, math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))

    def _robot_rot(self) -> np.ndarray:
        mat = np.empty(9)
        mujoco.mju_quat2Mat(mat, self._qpos[self._qpos_root + 3 : self._qpos_root + 7])
        return mat.reshape(3, 3)

    def robot_velocity(self) -> np.ndarray:
        """Planar velocity (vx, vy) of the robot's origin in the hall frame, m/s."""
        return self._qvel[self._qvel_root : self._qvel_root + 2].copy()

    def robot_twist(self) -> np.ndarray:
        """Measured (forward speed m/s, yaw rate rad/s)."""
        yaw = self._robot_xy_yaw()[2]
        v = self.robot_velocity() @ np.array([math.cos(yaw), math.sin(yaw)])
        # The free joint's angular velocity is in the body frame; rotate it to the world's z.
        omega_world = self._robot_rot() @ self._qvel[self._qvel_root + 3 : self._qvel_root + 6]
        return np.array([v, omega_world[2]])

    def robot_up(self) -> np.ndarray:
        """The robot's body z axis in the hall frame (1 in z when upright)."""
        return self._robot_rot()[:, 2].copy()

    def robot_up_z(self) -> float:
        """`robot_up()[2]` alone, the same float (read every control step)."""
        mat = self._up_mat
        mujoco.mju_quat2Mat(mat, self._qpos[self._qpos_root + 3 : self._qpos_root + 7])
        return float(mat[8])

    @property
    def robot_radius(self) -> float:
        """Radius of the base's footprint (the chassis cylinder), m."""
        return self._robot_radius

    def _measure_robot_height(self) -> float:
        """Highest point of the robot's collision geoms in the `home` pose, m above the floor."""
        m, d = self.model, self.data
        top = 0.0
        for g in np.flatnonzero(self._geom_is_robot):
            if m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0:
                continue
            z, rz, size = d.geom_xpos[g, 2], d.geom_xmat[g].reshape(3, 3)[2], m.geom_size[g]
            kind = m.geom_type[g]
            if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                ext = size[0]
            elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                ext = abs(rz[2]) * size[1] + size[0]
            elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
                ext = abs(rz[2]) * size[1] + math.sqrt(max(0.0, 1.0 - rz[2] ** 2)) * size[0]
            else:
                ext = float(np.abs(rz) @ size)
            top = max(top, z + ext)
        return float(top)

    def to_robot_frame(self, point: np.ndarray) -> np.ndarray:
        """A hall-frame point (3,) in the robot's frame (origin on the floor under the robot,
        x forward, z up): yaw only, as the robot's localisation reports it."""
        x, y, yaw = self._robot_xy_yaw()
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = float(point[0]) - x, float(point[1]) - y
        return np.array([c * dx + s * dy, -s * dx + c * dy, float(point[2])])

    def arm_joint_angles(self) -> np.ndarray:
        """Measured right-arm joint angles (4,), in ARM_JOINTS order, rad."""
        return self._qpos[self._arm_qpos]  # fancy indexing copies

    # ------------------------------------------------------------------ head
    def head_position(self) -> np.ndarray:
        """Position of the gaze site (between the eyes), m."""
        return self._site_xpos[self._gaze_site].copy()

    def gaze_direction(self) -> np.ndarray:
        """Unit vector along which the robot looks (the gaze site's x axis)."""
        return self._site_xmat[self._gaze_site, 0::3].copy()  # column 0 of the row-major 3x3

    # ------------------------------------------------------------------ arm and flyer
    def hand_position(self) -> np.ndarray:
        """Position of the clip's flyer site on the right hand, m."""
        return self._site_xpos[self._clip_site].copy()

    def hand_forward(self) -> float:
        """Horizontal distance of the flyer site ahead of the robot's vertical axis, m."""
        # to_robot_frame's x, alone, in the same plain floats.
        x, y, yaw = self._robot_xy_yaw()
        px, py, _ = self._site_xpos[self._clip_site].tolist()
        return math.cos(yaw) * (px - x) + math.sin(yaw) * (py - y)

    def hand_height(self) -> float:
        """Height of the flyer site above the floor, m."""
        return float(self.data.site_xpos[self._clip_site, 2])

    def flyer_holder(self) -> int | None:
        """None while the flyer is in the clip; k once pedestrian slot k holds it."""
        return self._flyer_holder

    def attach_flyer_to_clip(self) -> None:
        """Put a (new) flyer into the clip."""
        self._flyer_holder = None
        self.place_flyer()

    def give_flyer_to(self, k: int) -> None:
        """Pedestrian slot `k` takes the flyer: it follows that hand from now on."""
        self._check_slot(k)
        self._flyer_holder = int(k)
        self.place_flyer()

    def _flyer_centre(self) -> np.ndarray:
        """Centre of the flyer in its holder, leaving the holder's orientation in `_q_holder`
        (runs every control step: mju_ calls only)."""
        q_holder, offset = self._q_holder, self._offset
        if self._flyer_holder is None:
            pos = self._site_xpos[self._clip_site]
            mujoco.mju_mat2Quat(q_holder, self._site_xmat[self._clip_site])
        else:
            mid = self._hand_mocap[self._flyer_holder]
            pos = self._mocap_pos[mid]
            q_holder[:] = self._mocap_quat[mid]
        mujoco.mju_rotVecQuat(offset, FLYER_OFFSET, q_holder)
        return pos + offset

    def place_flyer(self) -> None:
        """Move the flyer (visual only, it collides with nothing) to its holder now."""
        pos = self._flyer_centre()
        mujoco.mju_mulQuat(self._q_flyer, self._q_holder, FLYER_QUAT)
        self._mocap_pos[self._flyer_mocap] = pos
        self._mocap_quat[self._flyer_mocap] = self._q_flyer

    def flyer_position(self) -> np.ndarray:
        """Centre of the flyer sheet, m."""
        return self._flyer_centre()

    # ------------------------------------------------------------------ pedestrians
    def _check_slot(self, k: int) -> None:
        if not 0 <= int(k) < self.n_pedestrians:
            raise IndexError(f"pedestrian slot {k} outside 0..{self.n_pedestrians - 1}")

    def set_pedestrians(
        self, slots: np.ndarray, xy: np.ndarray, yaw: np.ndarray, hand_xyz: np.ndarray
    ) -> None:
        """Place pedestrian slots (m,) at floor points xy (m, 2) facing yaw (m,) rad, with their
        hands at hand_xyz (m, 3)."""
        body, hand = self.pedestrian_mocap_ids(slots)
        quat = self.yaw_quaternions(yaw)
        points = np.zeros((2 * len(body), 3))
        points[: len(body), :2] = xy
        points[len(body) :] = hand_xyz
        self.place_pedestrian_points(
            np.concatenate([body, hand]), points, np.concatenate([quat, quat])
        )

    def pedestrian_mocap_ids(self, slots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(body, hand) mocap indices of pedestrian slots (m,), for `place_pedestrian_points`."""
        slots = np.asarray(slots, dtype=int)
        return self._ped_mocap[slots], self._hand_mocap[slots]

    @staticmethod
    def yaw_quaternions(yaw: np.ndarray) -> np.ndarray:
        """Quaternions (m, 4) of rotations by yaw (m,) rad about the vertical."""
        half = 0.5 * np.asarray(yaw, dtype=float)
        quat = np.zeros((len(half), 4))
        quat[:, 0] = np.cos(half)
        quat[:, 3] = np.sin(half)
        return quat

    def place_pedestrian_points(
        self, mocap_ids: np.ndarray, points: np.ndarray, quat: np.ndarray | None = None
    ) -> None:
        """Move pedestrian bodies and hands, by mocap index (`pedestrian_mocap_ids`), to
        `points` (m, 3; a body's point is on the floor, z 0) and, unless None, to orientations
        `quat` (m, 4). Runs at every physics step while someone is near the robot."""
        self._mocap_pos[mocap_ids] = points
        if quat is not None:
            self._mocap_quat[mocap_ids] = quat

    def activate_pedestrian(self, k: int, height_m: float) -> None:
        """Give slot `k` the body of a person `height_m` tall (capsule torso and head)."""
        self._check_slot(k)
        lo, hi = PED_HEIGHT_RANGE
        if not lo <= float(height_m) <= hi:
            raise ValueError(f"pedestrian height {height_m} m outside [{lo}, {hi}] m")
        m = self.model
        (zc, half), zh = ped_shapes(float(height_m))
        g = self._ped_torso[k]
        m.geom_size[g, 1] = half
        m.geom_pos[g, 2] = zc
        # rbound and aabb drive the broad phase: keep them consistent with the new size.
        m.geom_rbound[g] = half + PED_TORSO_RADIUS
        m.geom_aabb[g] = (
            0.0,
            0.0,
            0.0,
            PED_TORSO_RADIUS,
            PED_TORSO_RADIUS,
            half + PED_TORSO_RADIUS,
        )
        m.geom_pos[self._ped_head[k], 2] = zh
        self._shapes += 1
        self._ped_height[k] = float(height_m)
        self._ped_active[k] = True

    def deactivate_pedestrian(self, k: int) -> None:
        """Park slot `k` below the floor, away from everything."""
        self._check_slot(k)
        park_at = np.array(park(k))
        d = self.data
        for mid in (self._ped_mocap[k], self._hand_mocap[k]):
            d.mocap_pos[mid] = park_at
            d.mocap_quat[mid] = (1.0, 0.0, 0.0, 0.0)
        self._ped_active[k] = False
        if self._flyer_holder == k:
            self._flyer_holder = None

    def pedestrian_active(self, k: int) -> bool:
        """Whether slot `k` is walking in the scene (activated and not parked)."""
        self._check_slot(k)
        return bool(self._ped_active[k])

    def pedestrian_height(self, k: int) -> float:
        """Body height of slot `k`, m."""
        self._check_slot(k)
        return float(self._ped_height[k])

    def pedestrian_pose(self, k: int) -> np.ndarray:
        """(x, y, yaw) of slot `k`: m, m, rad."""
        self._check_slot(k)
        mid = self._ped_mocap[k]
        w, _, _, z = self.data.mocap_quat[mid]
        p = self.data.mocap_pos[mid]
        return np.array([p[0], p[1], 2.0 * math.atan2(z, w)])

    def ped_hand_position(self, k: int) -> np.ndarray:
        """Position of slot `k`'s hand site, m."""
        self._check_slot(k)
        return self.data.mocap_pos[self._hand_mocap[k]].copy()

    def ped_hand_positions(self) -> np.ndarray:
        """Hand positions of every slot (n, 3), m (parked slots are far below the floor)."""
        return self._mocap_pos[self._hand_mocap]  # fancy indexing copies

    def ped_hand_rows(self, slots: Iterable[int]) -> list[list[float]]:
        """Hand positions [x, y, z] (m) of the slots `slots`, as plain floats, for a caller that
        looks at a few hands at every physics step."""
        pos, mocap = self._mocap_pos, self._hand_mocap
        return [pos[mocap[k]].tolist() for k in slots]

    # ------------------------------------------------------------------ contacts
    def robot_pedestrian_contacts(self) -> list[int]:
        """Slots whose body touches any robot geom now (from the last physics step's contacts)."""
        d = self.data
        if d.ncon == 0:
            return []
        # A handful of contacts (the wheels on the floor, mostly): plain Python over their geom
        # pairs costs less than array operations at every physics step.
        slot, robot = self._geom_slot_list, self._geom_is_robot_list
        hit = set()
        for g1, g2 in d.contact.geom[: d.ncon].tolist():
            s1, s2 = slot[g1], slot[g2]
            if s2 >= 0 and robot[g1]:
                hit.add(s2)
            if s1 >= 0 and robot[g2]:
                hit.add(s1)
        return sorted(hit)

    # ------------------------------------------------------------------ rendering
    def render(self, camera: str, width: int = 640, height: int = 480) -> np.ndarray:
        """An RGB image (height, width, 3) from `camera`: top_down, tracking or robot_eye."""
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            names = [self.model.camera(i).name for i in range(self.model.ncam)]
            raise UserError(f"no camera named {camera!r}; the scene has {', '.join(names)}")
        key = (int(width), int(height))
        renderer = self._renderers.get(key)
        if renderer is None:
            try:
                renderer = mujoco.Renderer(self.model, height=key[1], width=key[0])
            except Exception as exc:
                raise UserError(
                    "offscreen rendering needs OpenGL: set MUJOCO_GL=egl (or osmesa with "
                    f"libosmesa6 installed); MuJoCo said: {one_line(exc)}"
                ) from None
            self._renderers[key] = renderer
        renderer.update_scene(self.data, camera=camera)
        return renderer.render()

    def close(self) -> None:
        """Release the renderers' GL contexts."""
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()


def _static_boxes(m: mujoco.MjModel) -> list[tuple[str, float, float, float, float]]:
    """The static geoms that collide, but the floor's planes (walls and obstacles): each one's
    name and the box it covers seen from above (x0, y0, x1, y1), from its bounding box turned
    into the world's axes."""
    boxes = []
    rot = np.empty(9)
    for g in range(m.ngeom):
        static = m.geom_bodyid[g] == 0 and m.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE
        if not static or not (m.geom_contype[g] or m.geom_conaffinity[g]):
            continue
        mujoco.mju_quat2Mat(rot, m.geom_quat[g])
        r = rot.reshape(3, 3)
        centre = m.geom_pos[g] + r @ m.geom_aabb[g, :3]
        half = np.abs(r) @ m.geom_aabb[g, 3:]
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
        lo, hi = centre[:2] - half[:2], centre[:2] + half[:2]
        boxes.append((name, float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])))
    return boxes


def _copy_derived(lean: mujoco.MjModel, full: mujoco.MjModel) -> None:
    """What a lean model's compiler derives from geoms it left out, as the full model has it."""
    for name in _DERIVED_ARRAYS:
        getattr(lean, name)[:] = getattr(full, name)
    for name in _DERIVED_STATS:
        setattr(lean.stat, name, getattr(full.stat, name))
