"""The batch parent's background imports: a fork waits for them, and a loader that fails costs
nothing but its own time (the foreground import then raises the real error)."""

from __future__ import annotations

import multiprocessing
import sys
import threading
import time

import pytest

from handing_sim.studies import background


def _child_reports(flag: threading.Event, queue: multiprocessing.Queue) -> None:
    queue.put(flag.is_set())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forks")
def test_a_fork_waits_for_the_background_thread() -> None:
    flag = threading.Event()

    def slow_import() -> None:
        time.sleep(0.3)  # a long import, still under way when the fork is asked for
        flag.set()

    background.start([slow_import])
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_child_reports, args=(flag, queue))
    child.start()  # forks: the registered hook waits for the thread first
    assert queue.get(timeout=10) is True
    child.join(timeout=10)
    assert child.exitcode == 0


def test_a_failing_loader_is_left_to_the_foreground() -> None:
    done: list[str] = []

    def broken() -> None:
        raise ImportError("no such module")

    background.start([broken, lambda: done.append("next")])
    background.wait()
    assert done == ["next"]


def test_nothing_to_load_starts_no_thread() -> None:
    before = threading.active_count()
    background.start([])
    assert threading.active_count() == before
