"""The batch scheduler's order of work, on workers that only sleep (threads, no simulation):
the conditions of a trial run one after another on one worker, each task exactly once, and at
the end of a batch an idle worker takes a task not yet started from a busy one."""

from __future__ import annotations

import time
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import pytest

from handing_sim.studies.workers import Task, Worker, schedule

# Trial 0's first condition runs long; trial 1 is quick, so its worker is idle long before the
# other reaches trial 0's second condition.
SECONDS = {
    Task("a", 0): 1.0,
    Task("b", 0): 0.05,
    Task("a", 1): 0.05,
    Task("b", 1): 0.05,
}


class SleepingWorker(Worker):
    """A worker that sleeps for its task's time and says who ran it and when."""

    names = iter(range(1000))

    def start(self) -> None:
        self.name = next(self.names)
        self.pool = ThreadPoolExecutor(1)

    def submit(self, task: Task, attempt: int) -> Future:
        return self.pool.submit(self._run, task)

    def _run(self, task: Task) -> tuple[Task, dict[str, Any], None]:
        start = time.perf_counter()
        time.sleep(SECONDS[task])
        return task, {"worker": self.name, "start": start, "end": time.perf_counter()}, None


def _run(steal: bool) -> dict[Task, dict[str, Any]]:
    pool = [SleepingWorker(()) for _ in range(2)]
    done = [(task, record) for task, record, _ in schedule(list(SECONDS), pool, 1, steal)]
    assert sorted(t.key for t, _ in done) == sorted(t.key for t in SECONDS), "each task once"
    return dict(done)


@pytest.mark.parametrize("steal", [False, True])
def test_a_trials_conditions_run_in_order_and_each_once(steal: bool) -> None:
    ran = _run(steal)
    # Trial 1 ran on one worker, its first condition before its second.
    assert ran[Task("a", 1)]["worker"] == ran[Task("b", 1)]["worker"]
    assert ran[Task("a", 1)]["end"] <= ran[Task("b", 1)]["start"]


def test_without_stealing_a_trials_conditions_share_their_worker() -> None:
    ran = _run(steal=False)
    assert ran[Task("a", 0)]["worker"] == ran[Task("b", 0)]["worker"]
    assert ran[Task("b", 0)]["start"] >= ran[Task("a", 0)]["end"]


def test_an_idle_worker_takes_a_task_not_yet_started_at_the_end() -> None:
    ran = _run(steal=True)
    # Trial 0's second condition went to the worker that ran trial 1, and started before its
    # first condition (a second long) ended.
    assert ran[Task("b", 0)]["worker"] == ran[Task("a", 1)]["worker"]
    assert ran[Task("b", 0)]["worker"] != ran[Task("a", 0)]["worker"]
    assert ran[Task("b", 0)]["start"] < ran[Task("a", 0)]["end"]
