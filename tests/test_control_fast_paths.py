"""The controllers' shortcuts give the plain calls' arrays bit for bit: the decider's
NaN-filled arrays are np.full's (shape, dtype, bits, writability), the frontal controller's
path offsets np.outer's."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from handing_sim.control.frontal import path_offsets
from handing_sim.control.target_decider import _nan_array


@given(st.lists(st.integers(0, 6), min_size=1, max_size=3))
def test_nan_array_is_np_full(shape: list[int]) -> None:
    fast, plain = _nan_array(tuple(shape)), np.full(tuple(shape), np.nan)
    assert fast.shape == plain.shape and fast.dtype == plain.dtype
    assert fast.tobytes() == plain.tobytes()
    assert fast.flags.writeable and fast.flags.c_contiguous


finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@given(
    arrays(np.float64, st.integers(0, 60), elements=finite),
    finite,
    arrays(np.float64, 2, elements=finite),
)
def test_path_offsets_are_np_outer(times: np.ndarray, speed: float, u: np.ndarray) -> None:
    fast, plain = path_offsets(times, speed, u), np.outer(times * speed, u)
    assert fast.shape == plain.shape and np.array_equal(fast, plain)
