"""`core.frozen.quick_init` builds the instances the dataclass's own `__init__` builds: the same
signature, defaults, default factories, fields left out of `__init__` and `__post_init__`, and
the class stays frozen."""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from handing_sim.core.frozen import quick_init
from handing_sim.core.tracks import Track, TrackFrame
from handing_sim.pedestrians.behaviour import Intent
from handing_sim.pedestrians.log import BehaviourStep
from handing_sim.pedestrians.model import CrowdState
from handing_sim.pedestrians.percept import GiverAppearance, Percept
from handing_sim.robot.command import RobotCommand, RobotState
from handing_sim.sim import episode, stepper

QUICK = (
    BehaviourStep,
    Track,
    TrackFrame,
    Intent,
    CrowdState,
    GiverAppearance,
    Percept,
    RobotCommand,
    RobotState,
    episode.StepOutcome,
    stepper.StepOutcome,
)


@pytest.mark.parametrize("cls", QUICK, ids=lambda c: c.__qualname__)
def test_the_project_classes_keep_their_signatures(cls: type) -> None:
    quick, own = cls.__init__, cls.__init__.__wrapped__  # type: ignore[misc]
    assert inspect.signature(quick, follow_wrapped=False) == inspect.signature(own)
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(object.__new__(cls), dataclasses.fields(cls)[0].name, 1)


def _example(post: list) -> tuple[type, type]:
    def make() -> type:
        @dataclasses.dataclass(frozen=True)
        class Example:
            a: int
            b: float = 2.5
            c: list = dataclasses.field(default_factory=list)
            d: str = dataclasses.field(default="hidden", init=False)
            e: tuple = dataclasses.field(default_factory=tuple, init=False)
            f: bool = dataclasses.field(default=False, kw_only=True)

            def __post_init__(self) -> None:
                post.append(vars(self).copy())

        return Example

    return quick_init(make()), make()


values = st.one_of(st.integers(), st.floats(allow_nan=False), st.text(max_size=3))


@given(a=values, b=st.one_of(st.none(), values), f=st.one_of(st.none(), st.booleans()))
def test_quick_instances_are_the_dataclass_instances(a: Any, b: Any, f: Any) -> None:
    post: list = []
    quick, plain = _example(post)
    kwargs = {k: v for k, v in (("b", b), ("f", f)) if v is not None}
    x, y = quick(a, **kwargs), plain(a, **kwargs)
    assert list(vars(x).items()) == list(vars(y).items())  # the same fields, in order
    assert post[0] == post[1]  # __post_init__ saw the same instance
    assert x.c is not y.c and x.c == []  # a new list each: the factory ran
    with pytest.raises(dataclasses.FrozenInstanceError):
        x.a = 1  # type: ignore[misc]


def test_quick_init_refuses_what_it_cannot_build() -> None:
    with pytest.raises(TypeError, match="frozen"):
        quick_init(dataclasses.dataclass(type("Open", (), {"__annotations__": {"a": int}})))
    with pytest.raises(TypeError, match="frozen"):
        quick_init(
            dataclasses.dataclass(frozen=True, slots=True)(
                type("Slotted", (), {"__annotations__": {"a": int}})
            )
        )
    quick, _ = _example([])
    with pytest.raises(TypeError):
        quick()  # a missing argument, as the dataclass's own __init__ refuses
    with pytest.raises(TypeError):
        quick(1, 2.0, [], True)  # f is keyword-only


@given(st.lists(st.floats(allow_nan=False), min_size=23, max_size=23), st.floats())
def test_a_percept_at_another_time_is_the_replaced_percept(values: list, t: float) -> None:
    percept = Percept(*values)
    moved, replaced = percept.at(t), dataclasses.replace(percept, t=t)
    assert list(vars(moved).items()) == list(vars(replaced).items())
    assert vars(percept)["t"] == values[0]  # the original is left as it was
