"""A batch worker's world starts with fewer pedestrian bodies than the scenario's pool
(`studies.workers.FIRST_POOL`): a trial's record does not depend on how many bodies the world
has, only on the crowd's capacity (the scenario's `pedestrian_slots`), and a trial that meets
more people than the world has bodies runs again on a second world with the whole pool."""

from __future__ import annotations

import numpy as np
import pytest

from handing_sim.sim import scenario
from handing_sim.sim.stepper import PoolFull
from handing_sim.sim.trial import PrefixCache, run_trial
from handing_sim.sim.world import World
from handing_sim.studies import workers
from handing_sim.studies.batch import Task


def _strip(record: dict) -> dict:
    return {k: v for k, v in record.items() if k not in ("timing", "attempts")}


def _world(sc: scenario.Scenario, bodies: int) -> World:
    return World(sc.hall, n_pedestrians=bodies, scene=sc.scenario.scene)


def test_the_record_does_not_depend_on_the_number_of_bodies() -> None:
    sc = scenario.load().scenario
    full, few = _world(sc, sc.trial.pedestrian_slots), _world(sc, 16)
    for trial in (0, 3):
        a, a_arrays = run_trial(sc, "proposed", trial, 21, world=full)
        b, b_arrays = run_trial(sc, "proposed", trial, 21, world=few)
        assert _strip(a) == _strip(b)
        for name in a_arrays:
            np.testing.assert_array_equal(a_arrays[name], b_arrays[name], err_msg=name)


def test_more_people_than_bodies_is_pool_full() -> None:
    sc = scenario.load().scenario
    with pytest.raises(PoolFull):
        run_trial(sc, "proposed", 0, 21, world=_world(sc, 1))


def test_a_worker_grows_its_world_and_gives_the_same_records(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    loaded = scenario.load()
    sc = loaded.scenario
    monkeypatch.setattr(workers, "FIRST_POOL", 2)  # every trial meets more people than this
    tasks = [Task(c, k) for k in (0, 1) for c in ("proposed", "frontal")]
    got = {(t.condition, t.trial): r for t, r, _ in workers.serial_batch(tasks, (sc, 21, None), 1)}
    assert workers._WORKER["world"].n_pedestrians == 2  # kept for the trials that fit
    assert workers._WORKER["full_world"].n_pedestrians == sc.trial.pedestrian_slots
    full, cache = _world(sc, sc.trial.pedestrian_slots), PrefixCache()
    for task in tasks:
        record, _ = run_trial(sc, task.condition, task.trial, 21, world=full, prefixes=cache)
        assert got[(task.condition, task.trial)]["status"] == "ok"
        assert _strip(got[(task.condition, task.trial)]) == _strip(record)


def _by_key(results) -> dict:
    return {(t.condition, t.trial): r for t, r, _ in results}


def test_a_kept_pool_gives_the_records_of_fresh_workers() -> None:
    # A calibration's evaluations run one batch after another on the same two workers, each
    # batch with its own seed and parameters: the records are those of workers started for it.
    from handing_sim.pedestrians.calibrated import PRIORS
    from handing_sim.pedestrians.params import PedestrianParams

    sc = scenario.load().scenario
    name = PedestrianParams().calibrated_names()[0]
    low, high = PRIORS[name]
    batches = [(21, None), (22, PedestrianParams().with_values({name: (low + high) / 2}))]
    tasks = [Task(c, k) for k in (0, 1) for c in ("proposed", "frontal")]
    pids = []
    with workers.WorkerPool(2) as pool:
        for seed, params in batches:
            got = _by_key(pool.batch(tasks, (sc, seed, params), 1))
            want = _by_key(workers.serial_batch(tasks, (sc, seed, params), 1))
            assert got.keys() == want.keys()
            for key, record in got.items():
                assert record["status"] == "ok"
                assert _strip(record) == _strip(want[key]), key
            pids.append({r["timing"]["worker"] for r in got.values()})
    assert pids[0] == pids[1] and len(pids[0]) == 2  # the same two processes, kept


def test_a_kept_pool_starts_new_workers_after_an_abandoned_batch() -> None:
    sc = scenario.load().scenario
    tasks = [Task(c, k) for k in (0, 1, 2) for c in ("proposed", "frontal")]
    with workers.WorkerPool(2) as pool:
        first = pool.batch(tasks, (sc, 21, None), 1)
        task, record, _ = next(first)
        first.close()  # as Ctrl-C or an error in the caller would leave it
        again = _by_key(pool.batch([task], (sc, 21, None), 1))
    assert all(r["status"] == "ok" for r in again.values())
    assert _strip(again[(task.condition, task.trial)]) == _strip(record)
    assert record["timing"]["worker"] not in {r["timing"]["worker"] for r in again.values()}
