"""The batch parent's background imports: the process's fork sites wait for them, and a loader
that fails costs nothing but its own time (the foreground import then raises the real error)."""

from __future__ import annotations

import sys
import threading
import time

import pytest

from handing_sim.analysis import report
from handing_sim.core import background


def _slow_loader(flag: threading.Event):
    def load() -> None:
        time.sleep(0.3)  # a long import, still under way when the caller goes on
        flag.set()

    return load


def test_wait_returns_when_the_loaders_have_run() -> None:
    flag = threading.Event()
    background.start([_slow_loader(flag)])
    assert not flag.is_set()
    background.wait()
    assert flag.is_set()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forks")
def test_the_figures_helper_is_forked_only_after_the_background_imports() -> None:
    flag = threading.Event()
    background.start([_slow_loader(flag)])
    helper = report._figure_helper()
    assert helper is not None
    with helper:
        assert flag.is_set()  # waited before the pool that forks was made
        assert helper.submit(sum, [1, 2]).result(timeout=30) == 3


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
