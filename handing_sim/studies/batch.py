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
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from handing_sim.core import results_folder
from handing_sim.core.errors import UserError
from handing_sim.core.records import Status, TrialRecord
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.sim.scenario import Scenario
from handing_sim.studies.workers import Task, WorkerPool, process_batch, serial_batch

__all__ = ["BACKENDS", "ResultsFile", "Task", "WorkerPool", "run_tasks", "save_recording"]

BACKENDS = ("serial", "process", "ray")


def run_tasks(
    tasks: Iterable[Task],
    scenario: Scenario,
    master_seed: int,
    params: PedestrianParams | None = None,
    backend: str = "process",
    workers: int = 2,
    address: str | None = None,
    pool: WorkerPool | None = None,
) -> Iterator[tuple[Task, dict[str, Any], dict[str, np.ndarray] | None]]:
    """Yield (task, record, recording arrays) as trials finish; failed ones retried once.
    `pool`: worker processes kept across batches (the process backend; its size replaces
    `workers`)."""
    # Tasks are taken as they are needed: memory grows with trials run, not requested.
    tasks = iter(tasks)
    head = list(itertools.islice(tasks, 2))
    tasks = itertools.chain(head, tasks)
    init = (scenario, master_seed, params)
    if backend not in BACKENDS:
        raise UserError(f"--backend: {backend!r} is not one of {', '.join(BACKENDS)}")
    runner: Callable[[Iterable[Task], int], Iterator]
    if backend == "serial" or (backend == "process" and workers <= 1 and len(head) <= 1):

        def runner(ts: Iterable[Task], attempt: int) -> Iterator:
            return serial_batch(ts, init, attempt)
    elif backend == "process" and pool is not None:

        def runner(ts: Iterable[Task], attempt: int) -> Iterator:
            return pool.batch(ts, init, attempt)
    elif backend == "process":

        def runner(ts: Iterable[Task], attempt: int) -> Iterator:
            return process_batch(ts, init, max(1, workers), attempt)
    else:
        from handing_sim.studies.ray_backend import run_ray

        def runner(ts: Iterable[Task], attempt: int) -> Iterator:
            return run_ray(ts, init, workers, attempt, address)

    retry: list[Task] = []
    for task, record, arrays in runner(tasks, 1):
        if record.get("status") == Status.FAILED:
            retry.append(task)
            continue
        yield task, record, arrays
    if retry:
        for task, record, arrays in runner(retry, 2):
            yield task, record, arrays


class ResultsFile:
    """`trials.jsonl` in an output folder: appended one line per finished trial (validated,
    flushed and fsynced), read back (validated) to resume. See `core.results_folder`."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.path = out / results_folder.TRIALS_FILE

    def records(self) -> dict[tuple[str, int], TrialRecord]:
        return results_folder.load_records(self.out)

    def done(self) -> dict[tuple[str, int], dict[str, Any]]:
        return {key: r.to_json() for key, r in self.records().items()}

    def append(self, record: dict[str, Any] | TrialRecord) -> None:
        results_folder.append_record(self.out, record)

    def rewrite_clean(self, rows: dict[tuple[str, int], dict[str, Any]]) -> None:
        """Rewrite the file as `rows` (its `done()`): cut lines left by a crash dropped, one
        record per (condition, trial)."""
        results_folder.rewrite_records(self.out, (TrialRecord.from_json(r) for r in rows.values()))


def save_recording(out: Path, task: Task, arrays: dict[str, np.ndarray]) -> None:
    """Write a trial's tracks to trajectories/, whole or not at all: into a uniquely named
    temporary file renamed into place, so a run killed mid-write (or a full disk) leaves no cut
    file for `report` to trip on. Call it before the trial's record is appended: a record then
    always has its tracks."""
    folder = out / results_folder.TRAJECTORIES
    if folder.is_symlink() and not folder.resolve().is_relative_to(out.resolve()):
        raise UserError(f"{folder}: a symbolic link leading out of the results folder")
    try:
        folder.mkdir(exist_ok=True)
    except OSError as exc:
        raise results_folder.os_problem(folder, exc, "cannot create") from None
    path = folder / f"{task.condition}_{task.trial:05d}.npz"
    results_folder.write_atomic(path, lambda fh: np.savez_compressed(fh, **arrays))
