"""The Ray backend of the batch runner (optional extra `ray`): trials run as Ray tasks on a
local Ray started here or on an existing cluster given by `--address`. Each Ray worker process
keeps its own world between tasks (the batch module's worker cache), as the process pool does."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from typing import Any

from handing_sim.errors import UserError


def run_ray(
    jobs: list[list[Any]],
    init: tuple,
    workers: int,
    attempt: int,
    address: str | None,
    run_remote: Callable[[list[Any], int, tuple], list[tuple]],
) -> Iterator[tuple[Any, dict, Any]]:
    """Yield (task, record, arrays) as Ray tasks (one job of tasks each) finish."""
    from handing_sim.batch import failed_record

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
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_remote)
        init_ref = ray.put(init)
        pending = {remote.remote(job, attempt, init_ref): job for job in jobs}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            ref = done[0]
            job = pending.pop(ref)
            try:
                results = ray.get(ref)
            except Exception as exc:  # the job's worker died or raised outside the trial
                reason = f"ray task failed: {type(exc).__name__}: {exc}"
                results = [failed_record(task, reason, attempt) for task in job]
            yield from results
    finally:
        if started_here:
            ray.shutdown()
