"""The shared trial prefix changes no result: the conditions of one trial share its flow seed,
so a later condition may start from the first one's warm-up and pick-up. Each piece that makes
this possible (copying the ORCA simulator, a world snapshot, replaying the tracker's inputs) is
checked against simulating again, bit for bit."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from handing_sim.core.geometry import Geometry
from handing_sim.envs import HandingEnv, policies
from handing_sim.envs.compare import run_episode
from handing_sim.pedestrians.crowd import Crowd
from handing_sim.pedestrians.flows import FlowConfig
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.robot.command import RobotCommand
from handing_sim.sim import scenario
from handing_sim.sim.stepper import Stepper
from handing_sim.sim.trial import PrefixCache, run_trial
from handing_sim.sim.world import World
from handing_sim.studies.workers import Task, groups


def _walk(crowd: Crowd, t0: float, steps: int) -> list[np.ndarray]:
    out = []
    for k in range(steps):
        t = t0 + 0.1 * k
        # A robot driving through the crowd, so that ORCA has something to avoid.
        robot = np.array([-4.0 + 0.05 * k, 0.5])
        crowd.step(t, None, robot, np.array([0.5, 0.0]))
        ids, xy, vel, _ = crowd.ground_truth()
        out.append(np.concatenate([ids.astype(float), xy.ravel(), vel.ravel()]))
    return out


@pytest.mark.parametrize(("seed", "capacity"), [(3, 30), (17, 30), (3, 70)])
def test_a_copied_crowd_walks_on_like_the_original(seed: int, capacity: int) -> None:
    """copy.deepcopy rebuilds pyrvo's simulator (which cannot be copied) agent by agent, or
    copies the compiled ORCA's arrays (a crowd of capacity 70); the copy and the original then
    walk the same, bit for bit, parked agents and all."""
    rng = np.random.default_rng(seed)
    crowd = Crowd(Geometry(), FlowConfig(), PedestrianParams(), rng, capacity, "midday")
    assert crowd._loco.compiled is (capacity > 60)
    crowd.populate(0.0, 12)
    _walk(crowd, 0.0, 150)  # long enough for people to leave and their agents to be parked
    twin = copy.deepcopy(crowd)
    a, b = _walk(crowd, 15.0, 150), _walk(twin, 15.0, 150)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert len({len(x) for x in a}) > 1, "people should come and go during the comparison"


def test_a_restored_world_steps_on_like_the_original() -> None:
    world = World(n_pedestrians=4)
    robot_world = Stepper(world)
    robot_world.reset()
    world.activate_pedestrian(1, 1.62)
    world.set_pedestrians(np.array([1]), np.array([[0.9, 0.1]]), np.array([3.0]), np.zeros((1, 3)))
    robot_world.actuators.apply(RobotCommand(v=0.4, omega=0.3, arm_extension=0.6))
    robot_world.drive(60)
    snap = robot_world.snapshot()

    def on() -> np.ndarray:
        robot_world.actuators.apply(RobotCommand(v=0.2, omega=-0.2, arm_extension=1.0))
        robot_world.drive(80)
        d = world.data
        return np.concatenate([d.qpos, d.qvel, d.ctrl, d.mocap_pos.ravel()])

    first = on()
    world.activate_pedestrian(2, 1.9)  # changes the model: restore must undo it
    size = world.model.geom_size.copy()
    world.give_flyer_to(1)
    moved_on = on()
    robot_world.restore(snap)
    assert not world.pedestrian_active(2) and world.flyer_holder() is None
    assert not np.array_equal(world.model.geom_size, size)
    second = on()
    assert np.array_equal(first, second)
    assert not np.array_equal(first, moved_on)


@pytest.fixture(scope="module")
def field() -> tuple[scenario.Scenario, World]:
    loaded = scenario.load()
    sc = loaded.scenario
    return sc, World(sc.hall, n_pedestrians=sc.trial.pedestrian_slots)


def _strip(record: dict) -> dict:
    return {k: v for k, v in record.items() if k != "timing"}


@pytest.mark.parametrize("trial", [0, 4])
def test_a_trial_from_the_shared_prefix_is_the_trial(field, trial: int) -> None:
    """frontal after proposed, from the cache, gives the record and recording of frontal run
    on its own."""
    sc, world = field
    cache = PrefixCache()
    run_trial(sc, "proposed", trial, 11, world=world, prefixes=cache)
    shared, shared_arrays = run_trial(sc, "frontal", trial, 11, world=world, prefixes=cache)
    assert cache.hits == 1 and shared["timing"]["shared_prefix"]
    alone, alone_arrays = run_trial(sc, "frontal", trial, 11, world=world)
    assert not alone["timing"]["shared_prefix"]
    assert _strip(shared) == _strip(alone)
    assert shared_arrays.keys() == alone_arrays.keys()
    for name in alone_arrays:
        a, b = shared_arrays[name], alone_arrays[name]
        # NaN marks a step without a planned point (G_ready, WayPoint): equal where both lack it.
        same_nan = a.dtype.kind == "f" and b.dtype.kind == "f"
        assert np.array_equal(a, b, equal_nan=same_nan), name


def test_the_prefix_is_not_shared_across_trials_or_seeds(field) -> None:
    sc, world = field
    cache = PrefixCache()
    run_trial(sc, "frontal", 1, 11, world=world, prefixes=cache)
    run_trial(sc, "frontal", 2, 11, world=world, prefixes=cache)
    run_trial(sc, "frontal", 2, 12, world=world, prefixes=cache)
    assert cache.hits == 0


def test_batch_jobs_group_the_conditions_of_a_trial() -> None:
    tasks = [Task(c, k) for k in (0, 1, 3) for c in ("proposed", "frontal")] + [Task("x", 3)]
    jobs = list(groups(tasks))  # lazy: taken as the workers need them
    assert [[t.key for t in job] for job in jobs] == [
        [("proposed", 0), ("frontal", 0)],
        [("proposed", 1), ("frontal", 1)],
        [("proposed", 3), ("frontal", 3), ("x", 3)],
    ]
    assert [t for job in jobs for t in job] == tasks


def test_a_snapshot_restores_into_another_world_built_the_same_way() -> None:
    a, b = World(n_pedestrians=3), World(n_pedestrians=3)
    robot_a = Stepper(a)
    for w in (a, b):
        w.reset()
    a.activate_pedestrian(0, 1.7)
    a.set_pedestrians(np.array([0]), np.array([[0.8, 0.0]]), np.array([3.1]), np.zeros((1, 3)))
    robot_a.actuators.apply(RobotCommand(v=0.5, omega=0.2, arm_extension=0.8))
    robot_a.drive(50)
    b.restore(a.snapshot())

    def on(w: World) -> np.ndarray:
        w.step(60)
        return np.concatenate([w.data.qpos, w.data.qvel, w.data.mocap_pos.ravel()])

    assert b.pedestrian_active(0) and b.pedestrian_height(0) == 1.7
    assert np.array_equal(on(a), on(b))
    with pytest.raises(ValueError, match="another model"):
        World(n_pedestrians=4).restore(a.snapshot())


def test_envs_sharing_a_cache_give_the_episodes_of_envs_alone() -> None:
    """`handing-sim compare`'s workers: the policies of an episode reset their envs to the same
    trial one after another, and the second starts from the first one's prefix."""
    loaded = scenario.load()
    cache = PrefixCache()

    def episodes(prefixes: PrefixCache | None) -> list[dict]:
        out = []
        for spec in ("proposed", "frontal"):
            env = HandingEnv(scenario=loaded, condition=spec, prefixes=prefixes)
            policy = policies.load(spec, loaded, env.action_space, seed=5)
            out.append(_strip(run_episode(env, policy, 2, 5)))
            env.close()
        return out

    shared = episodes(cache)
    assert cache.hits == 1
    assert shared == episodes(None)


def test_the_tracker_stops_once_nothing_reads_it_and_the_trial_is_the_same(field, monkeypatch):
    """After a HandingController has finished (the post-roll), the trial stops sampling its
    tracker; the record and recording are those of a trial whose tracker samples to the end
    (an `on_step` hook keeps it sampling)."""
    from handing_sim.sim import trial as trial_module

    sc, world = field
    samples: list[int] = []
    observe_many = trial_module.PeopleTracker.observe_many

    def counted(self, times, *args):
        samples.append(len(times))
        return observe_many(self, times, *args)

    monkeypatch.setattr(trial_module.PeopleTracker, "observe_many", counted)
    stopped, stopped_arrays = run_trial(sc, "proposed", 2, 11, world=world)
    n_stopped = sum(samples)
    samples.clear()
    sampling, sampling_arrays = run_trial(
        sc, "proposed", 2, 11, world=world, on_step=lambda s: None
    )
    assert sum(samples) > n_stopped  # the post-roll's samples were skipped
    assert stopped["t_end"] is not None and stopped["status"] == "ok"
    assert _strip(stopped) == _strip(sampling)
    for name in sampling_arrays:
        assert stopped_arrays[name].tobytes() == sampling_arrays[name].tobytes(), name
