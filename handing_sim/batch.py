"""The batch runner behind the experiment, givers, calibrate and sweep commands.

Tasks are (condition, trial index); each worker (a process, or a Ray actor) keeps one MuJoCo
world (built once per worker, reset per trial). The conditions of one trial go to the same
worker as one job, one after another: they share the trial's flow seed, so the later ones start
from the first one's warm-up and pick-up (`trial.PrefixCache`) instead of simulating them
again. Each trial's record streams back as it finishes and is appended to `trials.jsonl` at
once, so nothing finished is lost; a re-run on the same folder skips trials already recorded. A
trial that raises, or whose worker dies under it, is retried once with the same seed; its
single record then says `attempts` and, if it failed again, `status: "failed"`."""

from __future__ import annotations

import itertools
import json
import operator
import os
import signal
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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


def _init_worker(scenario: Scenario, master_seed: int, params: PedestrianParams | None) -> None:
    _WORKER.clear()
    _WORKER.update(scenario=scenario, seed=master_seed, params=params, world=None, prefixes=None)


def groups(tasks: Iterable[Task]) -> list[list[Task]]:
    """Consecutive tasks of the same trial index, as one job each."""
    return [list(job) for _, job in itertools.groupby(tasks, key=operator.attrgetter("trial"))]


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


class Worker:
    """Where a batch runs trials one after another, in the order given (which lets the
    conditions of a trial share its prefix): a one-process pool, or a Ray actor. The scheduler
    keeps the tasks given and not finished, in order (the first is the one running)."""

    # What a future raises when the worker died under it.
    died: tuple[type[BaseException], ...] = (BrokenProcessPool,)

    def __init__(self, init: tuple) -> None:
        self.init = init
        self.tasks: deque[Task] = deque()
        self.start()

    def start(self) -> None:
        self.pool = ProcessPoolExecutor(1, initializer=_init_pool_worker, initargs=self.init)

    def submit(self, task: Task, attempt: int) -> Future:
        return self.pool.submit(_run, task, attempt)

    def stop(self, wait: bool = True) -> None:
        self.pool.shutdown(wait=wait, cancel_futures=not wait)

    def restart(self) -> None:
        """A new worker in place of one that died."""
        self.stop(wait=False)
        self.tasks.clear()
        self.start()


def schedule(
    tasks: list[Task], pool: list[Worker], attempt: int
) -> Iterator[tuple[Task, dict, Any]]:
    """Run `tasks` on `pool`, yielding each trial's result as it finishes. Each job (the
    conditions of one trial) goes to one worker, and a worker gets its next job when it has
    finished one (a few ms of waiting, against jobs of seconds; a second job queued on a worker
    would leave the other idle at the end). When a worker dies, the trial it was running is
    reported failed (and retried by the caller); the ones queued behind it never started and go
    to the next free worker."""
    jobs = iter(groups(tasks))
    requeued: deque[list[Task]] = deque()
    futures: dict[Future, tuple[Worker, Task]] = {}

    def feed(worker: Worker) -> None:
        """A job for `worker`, if it has none and any are left."""
        if worker.tasks:
            return
        job = requeued.popleft() if requeued else next(jobs, None)
        if job is None:
            return
        for task in job:
            futures[worker.submit(task, attempt)] = (worker, task)
            worker.tasks.append(task)

    try:
        for worker in pool:
            feed(worker)
        while futures:
            done, _ = wait(futures, return_when=FIRST_COMPLETED)
            for fut in done:
                if fut not in futures:  # dropped with its dead worker's other tasks
                    continue
                worker, task = futures.pop(fut)
                try:
                    result = fut.result()
                except worker.died as exc:
                    running, *queued = worker.tasks
                    for f in [f for f, (w, _) in futures.items() if w is worker]:
                        del futures[f]
                    yield failed_record(running, f"worker process died: {exc}", attempt)
                    requeued.extendleft(reversed(groups(queued)))
                    worker.restart()
                    for other in pool:
                        feed(other)
                    continue
                worker.tasks.remove(task)
                yield result
                feed(worker)
    except BaseException:
        # Ctrl-C or a closed generator: queued trials are dropped; the ones running finish
        # (their records are lost, they run again on resume).
        for worker in pool:
            worker.stop(wait=False)
        raise
    for worker in pool:
        worker.stop()


def _process(
    tasks: list[Task], init: tuple, workers: int, attempt: int
) -> Iterator[tuple[Task, dict, Any]]:
    return schedule(tasks, [Worker(init) for _ in range(max(1, workers))], attempt)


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
            return run_ray(ts, init, workers, attempt, address)

    retry: list[Task] = []
    for task, record, arrays in runner(tasks, 1):
        if record.get("status") == "failed":
            retry.append(task)
            continue
        yield task, record, arrays
    if retry:
        for task, record, arrays in runner(retry, 2):
            yield task, record, arrays


def run_in_process(task: Task, attempt: int, init: tuple) -> tuple[Task, dict, Any]:
    """Entry point for remote backends: initialise this process once, then run a trial."""
    if _WORKER.get("init") != init:
        _init_worker(*init)
        _WORKER["init"] = init
    return _run(task, attempt)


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

    def rewrite_clean(self, rows: dict[tuple[str, int], dict[str, Any]]) -> None:
        """Rewrite the file as `rows` (its `done()`): cut lines left by a crash dropped, one
        record per (condition, trial)."""
        tmp = self.path.with_suffix(".tmp")
        with tmp.open("w", encoding="utf-8") as fh:
            for key in sorted(rows):
                fh.write(json.dumps(rows[key], sort_keys=True) + "\n")
        tmp.replace(self.path)


def save_recording(out: Path, task: Task, arrays: dict[str, np.ndarray]) -> None:
    """Write a trial's tracks to trajectories/, whole or not at all: into a temporary file
    renamed into place, so a run killed mid-write leaves no cut file for `report` to trip on.
    Call it before the trial's record is appended: a record then always has its tracks."""
    folder = out / "trajectories"
    folder.mkdir(exist_ok=True)
    path = folder / f"{task.condition}_{task.trial:05d}.npz"
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as fh:
        np.savez_compressed(fh, **arrays)
    tmp.replace(path)
