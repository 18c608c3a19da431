"""A quicker constructor for the frozen dataclasses built at every 10 Hz step.

The `__init__` that `dataclasses` writes for a frozen class sets each field through
`object.__setattr__` (the class's own `__setattr__` refuses), a call per field: for the giver's
appearance, with 13 fields, that is two thirds of its construction. `quick_init` gives such a
class an `__init__` with the same signature, defaults, default factories and `__post_init__`
that fills the instance's `__dict__` in one update; the class stays frozen for everyone else,
and its instances are the same (tests/test_frozen.py)."""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

C = TypeVar("C", bound=type)


def quick_init(cls: C) -> C:
    """Decorate a frozen dataclass (no slots, no InitVar) with the one-update `__init__`
    (fields left out of `__init__` as dataclasses leaves them: a factory's value set, a plain
    default read from the class)."""
    params = getattr(cls, "__dataclass_params__", None)
    if params is None or not params.frozen or "__slots__" in vars(cls):
        raise TypeError(f"{cls.__name__}: quick_init is for frozen dataclasses without slots")
    namespace: dict[str, Any] = {"_MISSING": dataclasses.MISSING}
    positional: list[str] = []
    keyword: list[str] = []
    body: list[str] = []
    values: list[str] = []  # name=expression, in the fields' order
    for f in dataclasses.fields(cls):
        has_default = f.default is not dataclasses.MISSING
        has_factory = f.default_factory is not dataclasses.MISSING
        if has_default:
            namespace[f"_default_{f.name}"] = f.default
        if has_factory:
            namespace[f"_factory_{f.name}"] = f.default_factory
        if not f.init:
            # As dataclasses' __init__: a factory's value is set, a plain default is left to
            # the class attribute.
            if has_factory:
                values.append(f"{f.name}=_factory_{f.name}()")
            continue
        if has_default:
            param = f"{f.name}=_default_{f.name}"
        elif has_factory:
            param = f"{f.name}=_MISSING"
            body.append(f"if {f.name} is _MISSING: {f.name} = _factory_{f.name}()")
        else:
            param = f.name
        (keyword if f.kw_only else positional).append(param)
        values.append(f"{f.name}={f.name}")
    signature = ", ".join(["self", *positional, *(["*", *keyword] if keyword else [])])
    body.append(f"self.__dict__.update({', '.join(values)})")
    if hasattr(cls, "__post_init__"):
        body.append("self.__post_init__()")
    source = f"def __init__({signature}):\n    " + "\n    ".join(body)
    exec(source, namespace)  # as dataclasses writes its own __init__
    init = namespace["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__doc__ = cls.__init__.__doc__
    init.__annotations__ = dict(cls.__init__.__annotations__)
    init.__wrapped__ = cls.__init__  # dataclasses' own, for the tests that compare the two
    cls.__init__ = init  # type: ignore[misc]
    return cls
