"""Work a batch's parent process does in a thread while its workers run trials.

The parent of a process batch waits for records most of the time, and what it needs only after
the last trial (scipy.stats for the summary's tests, matplotlib for the figures: together more
than a second of imports) would otherwise run after the trials, on the command's critical path.
`start` runs such loaders in a daemon thread of this process; whoever needs the module then
imports it as usual and, if the thread is still importing it, waits for that import (Python's
module locks) instead of repeating it (docs/performance.md).

A process must not fork while the thread runs: a child forked while another thread holds an
import lock would wait on that lock for ever. Whoever forks after `start` (a batch worker started
after a crash or for the retries, the figures' helper process) calls `wait` first. (Waiting in
an `os.register_at_fork` hook is not safe: other modules' hooks take locks, logging's among
them, that the thread may need before it can finish.)"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterable

_threads: list[threading.Thread] = []


def start(loaders: Iterable[Callable[[], object]]) -> None:
    """Call each of `loaders` in turn in a daemon thread of this process."""
    todo = list(loaders)
    if not todo:
        return

    def run() -> None:
        for load in todo:
            # A loader that fails here fails again, with its real traceback, where the
            # foreground imports the module; the thread only spares that import's time.
            with contextlib.suppress(Exception):
                load()

    thread = threading.Thread(target=run, daemon=True, name="background-imports")
    _threads.append(thread)
    thread.start()


def wait() -> None:
    """Return when every thread `start` made has finished."""
    while _threads:
        thread = _threads.pop()
        if thread is not threading.current_thread():
            thread.join()
