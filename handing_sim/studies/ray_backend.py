"""The Ray backend of the batch runner (optional extra `ray`): trials run on Ray actors, one
per worker, on a local Ray started here or on an existing cluster given by `--address`. The
batch module's scheduler gives each actor the conditions of a trial one after another, and
each actor process keeps its world and the shared prefix between trials, as a pool process
does."""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

from handing_sim.core.errors import UserError
from handing_sim.studies.workers import Worker, run_in_process, schedule, watch_process


def run_ray(
    tasks: list[Any], init: tuple, workers: int, attempt: int, address: str | None
) -> Iterator[tuple[Any, dict, Any]]:
    """Yield (task, record, arrays) as trials finish, on `workers` Ray actors (one process
    each, keeping its world and the shared prefix between tasks, as a pool process does)."""
    try:
        import ray
    except ImportError:
        raise UserError(
            "--backend ray needs the optional extra: pip install 'handing-sim[ray]'"
        ) from None
    started_here = not ray.is_initialized()
    if started_here:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            # Ray starts its workers at niceness 15 by default: beside any other busy process
            # (a second batch, a test runner) they then got a few percent of a core and ran
            # trials ~10x slower than the process pool. A local Ray here is ours to run.
            os.environ.setdefault("RAY_worker_niceness", "0")
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)

    # A local Ray's actors live on this host: each exits when this process ends, however it
    # ends (a cluster's actors are Ray's to reap when their owner dies).
    driver = None if address else os.getpid()

    @ray.remote(num_cpus=1, max_restarts=0)
    class Runner:
        def __init__(self, driver_pid: int | None) -> None:
            if driver_pid is not None:
                watch_process(driver_pid)

        def run(self, task: Any, attempt: int, init: Any) -> tuple:
            return run_in_process(task, attempt, init)

    class RayWorker(Worker):
        # A dead actor, or a task that raised outside the trial (which the trial never does).
        died = (Exception,)

        def start(self) -> None:
            self.actor = Runner.remote(driver)  # type: ignore[attr-defined]

        def submit(self, task: Any, attempt: int) -> Any:
            return self.actor.run.remote(task, attempt, init_ref).future()

        def stop(self, wait: bool = True) -> None:
            ray.kill(self.actor)

    try:
        init_ref = ray.put(init)
        pool = [RayWorker(init) for _ in range(max(1, workers))]
        yield from schedule(tasks, pool, attempt, steal=True)
    finally:
        if started_here:
            ray.shutdown()
