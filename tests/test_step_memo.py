"""A control step the world remembers (`World.advance_alone`, handing_sim.sim.memo) ends where
stepping it ends, bit for bit: the whole of mjData that the next steps and the readers use,
whether the step was run (on the robot alone, then in the world) and stored or replayed, and at
another time on the clock. A trial on
a world whose memo holds other trials' steps is the trial on a fresh world without the memo.
The memo forgets its steps when the model is edited, and never stores a step that warned or
that an applied force drove."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _mjdata import mjdata
from _spy import spied
from hypothesis import given, settings
from hypothesis import strategies as st

from handing_sim.robot.actuators import Actuators
from handing_sim.sim import scenario
from handing_sim.sim.trial import run_trial
from handing_sim.sim.world import World

_WORLD = World(n_pedestrians=3)
_BESIDE_WALLS = World(n_pedestrians=0)  # a model no test edits: the robot alone is trusted
# Besides what tests/_mjdata.py copies: what a replayed last step must also leave as it was.
_EXTRA = ("xquat", "geom_xpos", "qfrc_constraint", "actuator_force")


def _mjdata(world: World) -> dict[str, np.ndarray]:
    return mjdata(world, _EXTRA)


def _same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for name in a:
        assert a[name].tobytes() == b[name].tobytes(), name


def _plan(seed: int) -> tuple[World, np.ndarray, np.ndarray, list[int]]:
    """The robot driving and moving its arm, two people walking far from it: (world, the
    actuators' ids, a plan of 20 steps, its runs)."""
    rng = np.random.default_rng(seed)
    world = _WORLD
    world.memo.clear()  # forgotten; the reset's check of the model trusts it again
    world.reset((float(rng.uniform(-1, 1)), 0.0, float(rng.uniform(-3, 3))))
    for k in range(2):
        world.activate_pedestrian(k, float(rng.uniform(1.55, 1.85)))
    far = rng.uniform(3.0, 5.0, size=(2, 2))
    world.set_pedestrians(np.arange(2), far, rng.uniform(-3, 3, 2), np.c_[far, [0.8, 0.8]])
    world.forward()
    acts = Actuators(world)
    acts.base.command(float(rng.uniform(-0.7, 0.7)), float(rng.uniform(-0.8, 0.8)))
    acts.arm_target = acts.arm_target + rng.uniform(-0.5, 0.5, size=4)
    # A first step from another state, remembered under another key: the next one misses.
    world.advance_alone(acts.plan_ids, *acts.plan_runs(int(rng.integers(1, 40)), world.dt))
    plan, starts = acts.plan_runs(20, world.dt)
    return world, acts.plan_ids, plan, starts


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), later=st.floats(0.0, 500.0))
def test_remembered_step_is_the_step(seed: int, later: float) -> None:
    world, ids, plan, starts = _plan(seed)
    saved = world.integration_state()
    world.memo.enabled = False
    assert not world.advance_alone(ids, plan, starts)
    stepped = _mjdata(world)
    world.memo.enabled = True
    world.set_integration_state(saved)
    assert not world.advance_alone(ids, plan, starts)  # run, and stored
    _same(_mjdata(world), stepped)
    world.set_integration_state(saved)
    assert world.advance_alone(ids, plan, starts)  # replayed
    _same(_mjdata(world), stepped)
    # Another time on the clock: the same step, replayed, ends as stepping it then ends.
    world.set_integration_state(saved)
    world.data.time += later
    world.memo.enabled = False
    world.advance_alone(ids, plan, starts)
    stepped_later = _mjdata(world)
    world.memo.enabled = True
    world.set_integration_state(saved)
    world.data.time += later
    assert world.advance_alone(ids, plan, starts)
    _same(_mjdata(world), stepped_later)


def test_a_step_run_on_the_robot_alone_is_the_step() -> None:
    """A step the memo does not hold runs all but its last physics step on the robot alone
    (the scene without pedestrian bodies), and ends as stepping this world ends; after an edit
    of the model announced by `memo.clear()`, it runs here (the robot alone is the model as
    built), and ends as stepping the edited model ends."""
    for edited in (False, True):
        world, ids, plan, starts = _plan(17)
        if edited:
            world.model.dof_damping[-1] += 0.1
            world.memo.clear()
        saved = world.integration_state()
        world.memo.enabled = False
        world.advance_alone(ids, plan, starts)
        stepped = _mjdata(world)
        world.memo.enabled = True
        world.set_integration_state(saved)
        with spied(World, "_advance_robot_alone") as used:
            assert not world.advance_alone(ids, plan, starts)
        assert used == [not edited]
        _same(_mjdata(world), stepped)
        if edited:
            world.model.dof_damping[-1] -= 0.1
            world.reset()


def test_other_setpoints_or_state_miss() -> None:
    world, ids, plan, starts = _plan(7)
    saved = world.integration_state()
    world.advance_alone(ids, plan, starts)
    other = plan.copy()
    other[:, 0] += 1e-12  # every row: the runs stay where they were
    world.set_integration_state(saved)
    assert not world.advance_alone(ids, other, starts)
    world.set_integration_state(saved)
    world.data.qvel[0] += 1e-15
    assert not world.advance_alone(ids, plan, starts)


def _record(world: World, trial: int) -> tuple[dict, dict[str, bytes]]:
    """The trial's record (its wall time left out) and its recording's arrays, as bytes."""
    loaded = scenario.load()
    record, arrays = run_trial(loaded.scenario, "proposed", trial, 5, world=world)
    record.pop("timing")
    return record, {name: a.tobytes() for name, a in arrays.items()}


def test_trial_on_a_remembering_world_is_the_plain_trial() -> None:
    loaded = scenario.load()
    slots = loaded.scenario.trial.pedestrian_slots
    plain = World(loaded.scenario.hall, n_pedestrians=slots)
    plain.memo.enabled = False
    expected = [_record(plain, k) for k in (0, 1)]
    assert plain.memo.hits == plain.memo.misses == 0
    warm = World(loaded.scenario.hall, n_pedestrians=slots)
    _record(warm, 2)  # steps of another trial: its pick-up is every trial's
    got = [_record(warm, k) for k in (0, 1)]
    assert warm.memo.hits > 0
    assert got == expected


def test_an_edited_model_is_forgotten() -> None:
    world, ids, plan, starts = _plan(3)
    world.advance_alone(ids, plan, starts)
    assert len(world.memo) > 0
    world.reset()
    world.activate_pedestrian(0, 1.9)  # the pedestrians' shapes: kept
    world.reset()
    assert len(world.memo) > 0
    world.model.geom_friction[world.robot_geoms()[0], 0] *= 1.5
    world.reset()
    assert len(world.memo) == 0
    snap = world.snapshot()
    world.advance_alone(ids, plan, starts)
    world.model.dof_damping[-1] += 0.1
    world.restore(snap)  # restore puts the shapes back, not this: forgotten
    assert len(world.memo) == 0
    world.model.dof_damping[-1] -= 0.1
    world.model.geom_friction[world.robot_geoms()[0], 0] /= 1.5


def test_warned_or_pushed_steps_are_not_stored(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    world, ids, plan, starts = _plan(11)
    held = len(world.memo)  # _plan's first step
    world.data.xfrc_applied[world.robot_body, 0] = 5.0
    assert not world.advance_alone(ids, plan, starts)
    assert len(world.memo) == held
    world.data.xfrc_applied[:] = 0.0
    # MuJoCo warns and resets the state: on the robot alone first, then here, where the step
    # warns as it did before.
    world.data.qvel[0] = np.nan
    warnings = world.data.warning.number.copy()
    assert not world.advance_alone(ids, plan, starts)
    assert len(world.memo) == held
    assert (world.data.warning.number > warnings).any()
    world.reset()


def test_capacity_drops_the_least_recent() -> None:
    world, ids, plan, starts = _plan(5)
    memo = world.memo
    memo.capacity = 3
    saved = world.integration_state()
    for k in range(5):
        world.set_integration_state(saved)
        world.data.qvel[0] = 1e-3 * k
        world.advance_alone(ids, plan, starts)
    assert len(memo) == 3
    world.set_integration_state(saved)
    world.data.qvel[0] = 0.0
    assert not world.advance_alone(ids, plan, starts)  # the first went out
    world.set_integration_state(saved)
    world.data.qvel[0] = 4e-3
    assert world.advance_alone(ids, plan, starts)
    memo.capacity = 4096


def _physics_arrays(m: object) -> dict[str, bytes]:
    """The model arrays that enter a step of the robot's physics: bodies, joints, dofs,
    actuators, options and the model's statistics (the geoms' addresses left out: the robot
    alone has fewer geoms)."""
    skip = ("body_geomadr", "body_geomnum", "body_bvhadr", "body_bvhnum")
    out = {
        name: np.asarray(getattr(m, name)).tobytes()
        for name in dir(m)
        if name.startswith(("body_", "jnt_", "dof_", "actuator_"))
        and name not in skip
        and isinstance(getattr(m, name), np.ndarray)
    }
    opt, stat = m.opt, m.stat  # type: ignore[attr-defined]
    out["opt"] = repr([getattr(opt, f) for f in dir(opt) if not f.startswith("_")]).encode()
    out["stat"] = repr([getattr(stat, f) for f in dir(stat) if not f.startswith("_")]).encode()
    return out


def test_the_robot_alone_has_the_worlds_physics() -> None:
    world = World(n_pedestrians=0)  # the same bodies and dofs as the robot alone
    full = _physics_arrays(world.model)
    assert world._reachable(0.0, 0.0) == frozenset()
    corner = world._reachable(-5.5, -3.5)
    assert corner == frozenset({"wall0_south", "wall6_west"})
    for statics in (frozenset(), corner):
        model, _ = world._robot_alone(statics)
        assert _physics_arrays(model) == full
        names = [model.geom(g).name for g in range(model.ngeom) if model.geom_bodyid[g] == 0]
        assert names == ["floor", *sorted(statics)]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=32, max_size=32))
def test_every_robot_geom_lies_within_its_reach(unit: list[float]) -> None:
    # ROBOT_REACH bounds, seen from above, every robot geom that collides, in any posture
    # within the joints' ranges (a hinge without a range: a whole turn).
    import mujoco

    from handing_sim.sim.world import ROBOT_REACH

    world = _WORLD
    m, d = world.model, mujoco.MjData(world.model)
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            lo, hi = m.jnt_range[j] if m.jnt_limited[j] else (-np.pi, np.pi)
            d.qpos[m.jnt_qposadr[j]] = lo + (hi - lo) * (unit[j % len(unit)] + 1.0) / 2.0
    mujoco.mj_kinematics(m, d)
    base = d.xpos[world.robot_body, :2]
    for g in world.robot_geoms():
        if m.geom_contype[g] or m.geom_conaffinity[g]:
            assert np.hypot(*(d.geom_xpos[g, :2] - base)) + m.geom_rbound[g] < ROBOT_REACH


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    spot=st.sampled_from(["middle", "south", "east", "corner", "north_door"]),
)
def test_a_step_beside_a_wall_on_the_robot_alone_is_the_step(seed: int, spot: str) -> None:
    """The robot alone holds the walls the robot can reach in the control step, and no others:
    driving into a wall, along one or in a corner, its steps are the world's, bit for bit."""
    rng = np.random.default_rng(seed)
    gap = float(rng.uniform(0.27, 0.4))  # from the base's centre to the wall: its chassis is 0.3
    x, y = {
        "middle": (0.0, 0.0),
        "south": (float(rng.uniform(-5, 5)), -4.0 + gap),
        "east": (6.0 - gap, float(rng.uniform(-2.5, 2.5))),
        "corner": (-6.0 + gap, -4.0 + gap),
        "north_door": (float(rng.uniform(0.5, 3.5)), 4.0 - gap),
    }[spot]
    world = _BESIDE_WALLS
    world.memo.clear()
    world.reset((x, y, float(rng.uniform(-np.pi, np.pi))))  # trusts the model again
    world.forward()
    acts = Actuators(world)
    with spied(World, "_advance_robot_alone") as used:
        for _ in range(4):  # control steps from rest, toward a wall or along it
            acts.base.command(float(rng.uniform(-0.7, 0.7)), float(rng.uniform(-0.8, 0.8)))
            acts.arm_target = acts.arm_target + rng.uniform(-0.5, 0.5, size=4)
            plan, starts = acts.plan_runs(20, world.dt)
            saved = world.integration_state()
            world.memo.enabled = False
            world.advance_alone(acts.plan_ids, plan, starts)
            stepped = _mjdata(world)
            world.memo.enabled = True
            world.set_integration_state(saved)
            assert not world.advance_alone(acts.plan_ids, plan, starts)  # not held: run
            _same(_mjdata(world), stepped)
    assert used == [True] * 4
