"""The decider's shortcut for NaN-filled arrays gives np.full's array: same shape, dtype,
bits (NaN) and writability, so the headings and candidate times built on it are unchanged."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from handing_sim.control.target_decider import _nan_array


@given(st.lists(st.integers(0, 6), min_size=1, max_size=3))
def test_nan_array_is_np_full(shape: list[int]) -> None:
    fast, plain = _nan_array(tuple(shape)), np.full(tuple(shape), np.nan)
    assert fast.shape == plain.shape and fast.dtype == plain.dtype
    assert fast.tobytes() == plain.tobytes()
    assert fast.flags.writeable and fast.flags.c_contiguous
