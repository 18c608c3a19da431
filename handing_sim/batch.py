"""The batch runner behind the experiment, givers, calibrate and sweep commands.

Tasks are (condition, trial index); each worker process keeps one MuJoCo world (built once per
worker, reset per trial). The conditions of one trial go to the same worker as one job, one
after another: they share the trial's flow seed, so the later ones start from the first one's
warm-up and pick-up (`trial.PrefixCache`) instead of simulating them again. Records stream
back as jobs finish and are appended to `trials.jsonl` at once, so nothing finished is lost; a
re-run on the same folder skips trials already recorded. A trial that raises, or whose worker
dies, is retried once with the same seed; its single record then says `attempts` and, if it
failed again, `status: "failed"`."""

from __future__ import annotations

import itertools
import json
import os
import signal
import traceback
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.scenario import Scenario

BACKENDS = ("serial", "process", "ray")


@dataclass(frozen=True)
class Task:
    condition: str
    trial: int

    @property
    def key(self) -> tuple[str, int]:
        return (self.condition, self.trial)


_WORKER: dict[str, Any] = {}
T = TypeVar("T")


def _trial_of(task: Any) -> int:
    return int(task.trial)


def _init_worker(scenario: Scenario, master_seed: int, params: PedestrianParams | None) -> None:
    _WORKER.clear()
    _WORKER.update(scenario=scenario, seed=master_seed, params=params, world=None, prefixes=None)


def groups(tasks: Iterable[T], trial: Callable[[T], int] = _trial_of) -> list[list[T]]:
    """Consecutive tasks of the same trial index (`trial` of a task), as one job each."""
    return [list(job) for _, job in itertools.groupby(tasks, key=trial)]


def _run_group(group: list[Task], attempt: int) -> list[tuple[Task, dict, Any]]:
    return [_run(task, attempt) for task in group]


def _run(task: Task, attempt: int) -> tuple[Task, dict[str, Any], dict[str, np.ndarray] | None]:
    from handing_sim.trial import PrefixCache, run_trial  # MuJoCo loads once, on first use
    from handing_sim.world import World

    scenario: Scenario = _WORKER["scenario"]
    if _WORKER.get("prefixes") is None:
        _WORKER["prefixes"] = PrefixCache()
    if _WORKER["world"] is None:
        _WORKER["world"] = World(
            scenario.hall,
            n_pedestrians=scenario.trial.pedestrian_slots,
            scene=scenario.scenario.scene,
        )
    try:
        record, arrays = run_trial(
            scenario,
            task.condition,
            task.trial,
            _WORKER["seed"],
            _WORKER["params"],
            world=_WORKER["world"],
            prefixes=_WORKER["prefixes"],
        )
    except Exception as exc:  # a broken trial must cost only itself
        _WORKER["world"] = None  # rebuild: the world may be in a bad state
        _WORKER["prefixes"] = None
        record = {
            "condition": task.condition,
            "trial": task.trial,
            "status": "failed",
            "reason": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(limit=6),
        }
        arrays = None
    record["attempts"] = attempt
    record.setdefault("timing", {})["worker"] = os.getpid()
    return task, record, arrays


def _init_pool_worker(
    scenario: Scenario, master_seed: int, params: PedestrianParams | None
) -> None:
    # Ctrl-C reaches the whole process group: the parent alone handles it (keeps what finished,
    # says how to resume); a worker finishes its trial quietly instead of printing a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _init_worker(scenario, master_seed, params)


def _serial(tasks: list[Task], init: tuple, attempt: int) -> Iterator[tuple[Task, dict, Any]]:
    _init_worker(*init)
    for task in tasks:
        yield _run(task, attempt)


def _process(
    tasks: list[Task], init: tuple, workers: int, attempt: int
) -> Iterator[tuple[Task, dict, Any]]:
    pending = list(tasks)
    while pending:
        with ProcessPoolExecutor(workers, initializer=_init_pool_worker, initargs=init) as pool:
            futures: dict[Future, list[Task]] = {}
            it = iter(groups(pending))
            # Keep twice as many jobs in flight as workers: the pool stays busy, and a broken
            # pool loses only what was in flight.
            for group in it:
                futures[pool.submit(_run_group, group, attempt)] = group
                if len(futures) >= 2 * workers:
                    break
            done_keys: set[tuple[str, int]] = set()
            try:
                while futures:
                    done, _ = wait(futures, return_when=FIRST_COMPLETED)
                    for fut in done:
                        group = futures.pop(fut)
                        yield from fut.result()
                        done_keys.update(task.key for task in group)
                        nxt = next(it, None)
                        if nxt is not None:
                            futures[pool.submit(_run_group, nxt, attempt)] = nxt
                pending = []
            except KeyboardInterrupt:
                # Queued trials are dropped; the ones running finish (their records are lost,
                # they run again on resume).
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            except BrokenProcessPool as exc:
                lost = [t for group in futures.values() for t in group]
                for task in lost:
                    yield failed_record(task, f"worker process died: {exc}", attempt)
                    done_keys.add(task.key)
                pending = [t for t in pending if t.key not in done_keys]


def failed_record(task: Task, reason: str, attempt: int) -> tuple[Task, dict[str, Any], None]:
    """The result of a task whose worker died or raised outside the trial."""
    record = {
        "condition": task.condition,
        "trial": task.trial,
        "status": "failed",
        "reason": reason,
        "attempts": attempt,
        "timing": {},
    }
    return task, record, None


def run_tasks(
    tasks: Iterable[Task],
    scenario: Scenario,
    master_seed: int,
    params: PedestrianParams | None = None,
    backend: str = "process",
    workers: int = 2,
    address: str | None = None,
) -> Iterator[tuple[Task, dict[str, Any], dict[str, np.ndarray] | None]]:
    """Yield (task, record, recording arrays) as trials finish; failed ones retried once."""
    tasks = list(tasks)
    init = (scenario, master_seed, params)
    if backend not in BACKENDS:
        from handing_sim.errors import UserError

        raise UserError(f"--backend: {backend!r} is not one of {', '.join(BACKENDS)}")
    runner: Callable[[list[Task], int], Iterator]
    if backend == "serial" or (backend == "process" and workers <= 1 and len(tasks) <= 1):

        def runner(ts: list[Task], attempt: int) -> Iterator:
            return _serial(ts, init, attempt)
    elif backend == "process":

        def runner(ts: list[Task], attempt: int) -> Iterator:
            return _process(ts, init, max(1, workers), attempt)
    else:
        from handing_sim.ray_backend import run_ray

        def runner(ts: list[Task], attempt: int) -> Iterator:
            return run_ray(groups(ts), init, workers, attempt, address, _run_remote)

    retry: list[Task] = []
    for task, record, arrays in runner(tasks, 1):
        if record.get("status") == "failed":
            retry.append(task)
            continue
        yield task, record, arrays
    if retry:
        for task, record, arrays in runner(retry, 2):
            yield task, record, arrays


def _run_remote(group: list[Task], attempt: int, init: tuple) -> list[tuple[Task, dict, Any]]:
    """Entry point for remote backends: initialise this process once, then run a job."""
    if _WORKER.get("init") != init:
        _init_worker(*init)
        _WORKER["init"] = init
    return _run_group(group, attempt)


class ResultsFile:
    """`trials.jsonl` in an output folder: appended one line per finished trial (flushed and
    fsynced), read back to resume."""

    def __init__(self, out: Path) -> None:
        self.path = out / "trials.jsonl"

    def done(self) -> dict[tuple[str, int], dict[str, Any]]:
        rows: dict[tuple[str, int], dict[str, Any]] = {}
        if not self.path.exists():
            return rows
        for line in self.path.read_text(encoding="utf-8").splitlines():
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut by a crash mid-write: that trial simply runs again
            rows[(row["condition"], int(row["trial"]))] = row
        return rows

    def append(self, record: dict[str, Any]) -> None:
        with self.path.open("a", encoding="utf-8") as fh:
            fh.write(json.dumps(record, sort_keys=True) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def rewrite_clean(self) -> None:
        """Drop cut lines left by a crash, keeping one record per (condition, trial)."""
        rows = self.done()
        tmp = self.path.with_suffix(".tmp")
        with tmp.open("w", encoding="utf-8") as fh:
            for key in sorted(rows):
                fh.write(json.dumps(rows[key], sort_keys=True) + "\n")
        tmp.replace(self.path)


def save_recording(out: Path, task: Task, arrays: dict[str, np.ndarray]) -> None:
    folder = out / "trajectories"
    folder.mkdir(exist_ok=True)
    np.savez_compressed(folder / f"{task.condition}_{task.trial:05d}.npz", **arrays)
