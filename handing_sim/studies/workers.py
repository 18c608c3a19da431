"""The work of one batch worker and the scheduler that feeds workers.

Each worker (a one-process pool, or a Ray actor) keeps one MuJoCo world (built once, reset per
trial) and the trial prefixes it has simulated. The conditions of one trial go to the same
worker as one job, one after another: they share the trial's flow seed, so the later ones
start from the first one's warm-up and pick-up (`sim.trial.PrefixCache`)."""

from __future__ import annotations

import ctypes
import itertools
import operator
import os
import signal
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

import numpy as np

from handing_sim.core import background
from handing_sim.core.records import Status
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.sim.scenario import Scenario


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
    _WORKER.update(
        scenario=scenario,
        seed=master_seed,
        params=params,
        world=None,
        full_world=None,
        crowded=None,  # the last trial that needed the full world
        prefixes=None,
    )


def _reinit_worker(scenario: Scenario, master_seed: int, params: PedestrianParams | None) -> None:
    """`_init_worker` for a worker kept from an earlier batch (`WorkerPool`): its worlds stay
    when the new scenario builds the same ones (hall, scene, pedestrian slots), so the next
    batch neither rebuilds them nor starts with an empty memo of robot-alone steps. A trial's
    record does not depend on what a world ran before (tests/test_step_memo.py); the prefixes
    start afresh (the cache matches scenario and parameters by identity, and these are new)."""
    old = _WORKER.get("scenario")
    worlds = (_WORKER.get("world"), _WORKER.get("full_world"))
    _init_worker(scenario, master_seed, params)
    if old is not None and _builds(old) == _builds(scenario):
        _WORKER["world"], _WORKER["full_world"] = worlds


def _builds(scenario: Scenario) -> tuple[Any, ...]:
    """What a worker's worlds are built from (`_world`)."""
    return (scenario.hall, scenario.scenario.scene, scenario.trial.pedestrian_slots)


def groups(tasks: Iterable[Task]) -> Iterator[list[Task]]:
    """Consecutive tasks of the same trial index, as one job each, taken as they are needed."""
    return (list(job) for _, job in itertools.groupby(tasks, key=operator.attrgetter("trial")))


# prctl(2) option: the signal a process gets when its parent dies (Linux).
PR_SET_PDEATHSIG = 1
_WATCH_INTERVAL_S = 0.5


def die_with_parent() -> None:
    """Make this worker exit when the process that started it dies, however it dies (SIGKILL
    included: nothing of the parent runs then). On Linux the kernel sends SIGKILL on the
    parent's death (PR_SET_PDEATHSIG, which fires when the thread that started the worker
    ends: the batch's scheduler thread, which outlives its workers); everywhere, a daemon
    thread checks the parent's pid twice a second (an orphan is re-parented, so its parent
    pid changes)."""
    parent = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the watchdog below still works
    if os.getppid() != parent:  # the parent died before the signal was set
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="parent-watch").start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(_WATCH_INTERVAL_S)
    os._exit(1)  # no cleanup: the parent that would use this worker's results is gone


def watch_process(pid: int) -> None:
    """Exit this process when process `pid` (on this host) has ended: for a Ray actor, whose
    parent is Ray's raylet, not the driver that uses it."""

    def watch() -> None:
        while True:
            time.sleep(_WATCH_INTERVAL_S)
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:
                continue  # alive, someone else's

    threading.Thread(target=watch, daemon=True, name="driver-watch").start()


def watched(initializer: Callable[..., None], *args: Any) -> None:
    """A pool initializer that first ties the worker's life to its parent's."""
    die_with_parent()
    initializer(*args)


# Pedestrian bodies of a worker's world. Every body, parked or not, costs MuJoCo its kinematics
# at every physics step (the scenarios' 40 slots: about a fifth of a step), and the field hall
# held at most 16 people at once in 60 trials, the givers' corridor 12. A trial that meets more
# people than that runs again on a second world with the scenario's whole pool, kept beside the
# first for the next such trial. Records depend on the crowd's capacity (the scenario's
# `pedestrian_slots`), not on the number of bodies (tests/test_worker_pool.py).
FIRST_POOL = 20


def _world(scenario: Scenario, bodies: int) -> Any:
    from handing_sim.sim.world import World  # MuJoCo loads once, on first use

    return World(scenario.hall, n_pedestrians=bodies, scene=scenario.scenario.scene)


def _run(task: Task, attempt: int) -> tuple[Task, dict[str, Any], dict[str, np.ndarray] | None]:
    from handing_sim.sim.stepper import PoolFull
    from handing_sim.sim.trial import PrefixCache, run_trial

    scenario: Scenario = _WORKER["scenario"]
    slots = scenario.trial.pedestrian_slots
    if _WORKER.get("prefixes") is None:
        _WORKER["prefixes"] = PrefixCache()
    if _WORKER["world"] is None:
        _WORKER["world"] = _world(scenario, min(FIRST_POOL, slots))
    # The conditions of a trial meet nearly the same crowd (the same arrivals): after one of
    # them needed the whole pool, the others start on it.
    crowded = _WORKER["crowded"] == task.trial and _WORKER["full_world"] is not None
    world = _WORKER["full_world"] if crowded else _WORKER["world"]
    try:
        while True:
            try:
                record, arrays = run_trial(
                    scenario,
                    task.condition,
                    task.trial,
                    _WORKER["seed"],
                    _WORKER["params"],
                    world=world,
                    prefixes=_WORKER["prefixes"],
                )
                break
            except PoolFull:
                if world.n_pedestrians >= slots:
                    raise
                if _WORKER["full_world"] is None:
                    _WORKER["full_world"] = _world(scenario, slots)
                world = _WORKER["full_world"]
                _WORKER["crowded"] = task.trial
    except Exception as exc:  # a broken trial must cost only itself
        _WORKER["world"] = _WORKER["full_world"] = None  # rebuilt: they may be in a bad state
        _WORKER["prefixes"] = None
        record = {
            "condition": task.condition,
            "trial": task.trial,
            "status": Status.FAILED.value,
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
    die_with_parent()
    _init_worker(scenario, master_seed, params)


def serial_batch(
    tasks: Iterable[Task], init: tuple, attempt: int
) -> Iterator[tuple[Task, dict, Any]]:
    """Run `tasks` one after another in this process."""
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
        # The pool forks at its first task: never beside a running import (`core.background`).
        background.wait()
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

    def reinit(self, init: tuple) -> None:
        """Give the worker a new batch's scenario, seed and parameters (it keeps its worlds
        where the scenario builds the same ones); a worker restarted later starts with them."""
        self.init = init
        try:
            self.pool.submit(_reinit_worker, *init).result()
        except self.died:
            self.restart()


def schedule(
    tasks: Iterable[Task],
    pool: list[Worker],
    attempt: int,
    steal: bool = False,
    keep: bool = False,
) -> Iterator[tuple[Task, dict, Any]]:
    """Run `tasks` on `pool`, yielding each trial's result as it finishes. Each job (the
    conditions of one trial) goes to one worker, which runs them one after another; a task is
    sent when the one before it has finished, and a worker gets its next job when it has
    finished one (a ms of waiting, against trials of a second; a task queued on a worker would
    leave the other idle at the end). With `steal`, a worker left without a job once every job
    is given takes the last task not yet started from another worker's job: that task then
    simulates its trial's prefix again (a fraction of a trial) instead of waiting for the one
    before it, which shortens the end of the batch, where one worker would idle (the records are
    the same either way: `sim.trial.PrefixCache`). When a worker dies, the trial it was running
    is reported failed (and retried by the caller); the ones queued behind it never started
    and go to the next free worker. With `keep`, the workers are left running when every task
    has finished (`WorkerPool`); otherwise they are stopped."""
    jobs = groups(tasks)
    requeued: deque[list[Task]] = deque()
    futures: dict[Future, tuple[Worker, Task]] = {}

    def send(worker: Worker) -> None:
        """Start the first of `worker`'s tasks."""
        task = worker.tasks[0]
        futures[worker.submit(task, attempt)] = (worker, task)

    def stolen(thief: Worker) -> list[Task]:
        """The last task not yet started of the worker with most of them, for `thief`."""
        if not steal:
            return []
        victim = max(pool, key=lambda w: len(w.tasks))
        if victim is thief or len(victim.tasks) < 2:
            return []
        return [victim.tasks.pop()]

    def feed(worker: Worker) -> None:
        """A job for `worker`, if it has none and any are left."""
        if worker.tasks:
            return
        job = requeued.popleft() if requeued else next(jobs, None)
        job = job if job is not None else stolen(worker)
        if not job:
            return
        worker.tasks.extend(job)
        send(worker)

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
                    requeued.extendleft(reversed(list(groups(queued))))
                    worker.restart()
                    for other in pool:
                        feed(other)
                    continue
                worker.tasks.remove(task)
                # The worker's next task before this result is handed on: writing the record
                # and its tracks takes the caller a few ms, which the worker would spend idle.
                if worker.tasks:
                    send(worker)
                else:
                    feed(worker)
                yield result
    except BaseException:
        # Ctrl-C or a closed generator: queued trials are dropped; the ones running finish
        # (their records are lost, they run again on resume).
        for worker in pool:
            worker.stop(wait=False)
        raise
    if not keep:
        for worker in pool:
            worker.stop()


def process_batch(
    tasks: Iterable[Task], init: tuple, workers: int, attempt: int
) -> Iterator[tuple[Task, dict, Any]]:
    return schedule(tasks, [Worker(init) for _ in range(max(1, workers))], attempt, steal=True)


class WorkerPool:
    """Worker processes kept from one batch to the next: for a study that runs many batches
    one after another (a calibration's evaluations, a sweep's points), each on its own
    scenario, seed or parameters. Starting a batch's workers costs about a quarter of a second
    (a fork, the worlds built, the first trial's cold caches and memo); a kept worker is given
    the next batch's settings instead (`Worker.reinit`). The records are those of fresh
    workers (tests/test_worker_pool.py). Use as a context manager; the workers stop on exit, or
    when a batch is abandoned (an error, Ctrl-C), after which the next batch starts new ones."""

    def __init__(self, workers: int) -> None:
        self.size = max(1, int(workers))
        self._workers: list[Worker] | None = None

    def batch(
        self, tasks: Iterable[Task], init: tuple, attempt: int
    ) -> Iterator[tuple[Task, dict, Any]]:
        """`process_batch` on the kept workers."""
        if self._workers is None:
            self._workers = [Worker(init) for _ in range(self.size)]
        else:
            for worker in self._workers:
                worker.reinit(init)
        try:
            yield from schedule(tasks, self._workers, attempt, steal=True, keep=True)
        except BaseException:
            self._workers = None  # `schedule` stopped them mid-trial
            raise

    def close(self) -> None:
        for worker in self._workers or ():
            worker.stop()
        self._workers = None

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def failed_record(task: Task, reason: str, attempt: int) -> tuple[Task, dict[str, Any], None]:
    """The result of a task whose worker died or raised outside the trial."""
    record = {
        "condition": task.condition,
        "trial": task.trial,
        "status": Status.FAILED.value,
        "reason": reason,
        "attempts": attempt,
        "timing": {},
    }
    return task, record, None


def run_in_process(task: Task, attempt: int, init: tuple) -> tuple[Task, dict, Any]:
    """Entry point for remote backends: initialise this process once, then run a trial."""
    if _WORKER.get("init") != init:
        _init_worker(*init)
        _WORKER["init"] = init
    return _run(task, attempt)
