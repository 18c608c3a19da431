"""What a method returned on every call while a block ran, the method itself still running:
for tests that check a shortcut was taken (tests/test_step_memo.py, tests/test_stepping.py,
tests/test_scripted_steps.py). A context manager rather than a pytest fixture, so that
hypothesis examples can use it too."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


@contextmanager
def spied(cls: type, name: str) -> Iterator[list[Any]]:
    """Within the block, `cls.name` runs as before and each call's result is appended to the
    list yielded; the method is put back on leaving."""
    original = getattr(cls, name)
    returned: list[Any] = []

    def spy(self: object, *args: object, **kwargs: object) -> object:
        returned.append(original(self, *args, **kwargs))
        return returned[-1]

    setattr(cls, name, spy)
    try:
        yield returned
    finally:
        setattr(cls, name, original)
