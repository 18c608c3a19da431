"""The pair mechanisms over the pairs within range (a k-d tree's candidates) give the same floats
as over all pairs: the anticipation's `_give_way_neighbours` against its (n, n) arrays on random
crowds (partners, people standing, pairs exactly at the range), the candidate pairs against a
brute-force search, and the row sums against numpy's sum over the (n, n, 2) axis, signed zeros
included. Compared byte for byte (np.array_equal takes -0.0 for 0.0)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from handing_sim.pedestrians.anticipation import _give_way_arrays, _give_way_neighbours
from handing_sim.pedestrians.neighbours import pairs_within, row_sums
from handing_sim.pedestrians.params import PedestrianParams

FOV = math.radians(100.0)


def _same_bytes(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _crowd(seed: int, n: int, spread: float, grid: float) -> tuple[np.ndarray, ...]:
    """`n` random walkers in a square of half-side `spread`: a share of them on a grid of
    `grid` m (so that pairs lie exactly at the 6 m range, and at distance 0), some standing
    (no velocity, or no preferred velocity), some in pairs of partners."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-spread, spread, (n, 2))
    on_grid = rng.random(n) < 0.5
    xy[on_grid] = np.round(xy[on_grid] / grid) * grid
    vel = rng.normal(0.0, 1.0, (n, 2)) * rng.choice([0.0, 1.0], (n, 1), p=[0.15, 0.85])
    pref = (vel + rng.normal(0.0, 0.3, (n, 2))) * rng.choice([0.0, 1.0], (n, 1), p=[0.1, 0.9])
    # Head-on along the grid's rows for some, so that pairs at the range are in conflict.
    head_on = rng.random(n) < 0.3
    vel[head_on] = np.where(rng.random((int(head_on.sum()), 1)) < 0.5, 1.0, -1.0) * [1.0, 0.0]
    pref[head_on] = vel[head_on]
    speed = np.hypot(pref[:, 0], pref[:, 1])
    heading = np.where(
        (speed > 1e-9)[:, None], pref / np.maximum(speed, 1e-9)[:, None], [[1.0, 0.0]]
    )
    excluded = np.zeros((n, n), dtype=bool)
    order = rng.permutation(n)
    for a, b in zip(order[0 : n // 3 : 2], order[1 : n // 3 : 2], strict=False):
        excluded[a, b] = excluded[b, a] = True
    return xy, vel, pref, heading, excluded


@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 90),
    spread=st.sampled_from([1.0, 4.0, 9.0, 20.0]),
    grid=st.sampled_from([1.5, 2.0, 3.0, 6.0]),
)
def test_give_way_neighbours_are_the_arrays(seed: int, n: int, spread: float, grid: float) -> None:
    xy, vel, pref, heading, excluded = _crowd(seed, n, spread, grid)
    args = (xy, vel, pref, heading, excluded, FOV, PedestrianParams().anticipation)
    assert _same_bytes(_give_way_neighbours(*args), _give_way_arrays(*args))


def test_a_pair_exactly_at_the_range_anticipates_and_one_a_hair_beyond_does_not() -> None:
    """Two walkers closing head-on, 0.6 m apart sideways at the closest approach (2.97 s
    ahead), 6 m apart (the range: `<=`, in view) and then the next float beyond."""
    params = PedestrianParams().anticipation
    assert params.range.value == 6.0
    vel = np.array([[1.0, 0.0], [-1.0, 0.2]])
    heading = vel / np.hypot(vel[:, 0], vel[:, 1])[:, None]
    none = np.zeros((2, 2), dtype=bool)
    for x, expect_conflict in ((6.0, True), (float(np.nextafter(6.0, 7.0)), False)):
        xy = np.array([[0.0, 0.0], [x, 0.0]])
        args = (xy, vel, vel, heading, none, FOV, params)
        got = _give_way_neighbours(*args)
        assert _same_bytes(got, _give_way_arrays(*args))
        assert (got is not None) == expect_conflict
        if got is not None:
            assert got[0, 0] < 0.0 and got[1, 0] > 0.0  # both ease off: the first slows most


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(0, 120),
    spread=st.sampled_from([0.5, 5.0, 30.0]),
    reach=st.sampled_from([0.0, 1.5, 6.0, 10.0]),
)
def test_pairs_within_holds_every_pair_within_reach(
    seed: int, n: int, spread: float, reach: float
) -> None:
    rng = np.random.default_rng(seed)
    xy = np.round(rng.uniform(-spread, spread, (n, 2)) * 2.0) / 2.0  # ties at the reach
    i, j = pairs_within(xy, reach)
    found = set(zip(i.tolist(), j.tolist(), strict=True))
    d = np.linalg.norm(xy[None, :, :] - xy[:, None, :], axis=2)
    within = {(a, b) for a in range(n) for b in range(n) if a != b and d[a, b] <= reach}
    assert within <= found
    assert all(a != b and d[a, b] <= reach * (1.0 + 1e-6) for a, b in found)
    assert len(found) == len(i)  # each pair once


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 40))
def test_row_sums_are_numpys_sums_over_the_pairs_axis(seed: int, n: int) -> None:
    """Including -0.0 terms (dropped +0.0 terms beside them must not change a sign)."""
    rng = np.random.default_rng(seed)
    terms = rng.standard_normal((n, n, 2)) * 10.0 ** rng.integers(-8, 8, (n, n, 2))
    terms = np.where(rng.random((n, n, 2)) < 0.3, -0.0, terms)
    kept = (rng.random((n, n)) < 0.4) & ~np.eye(n, dtype=bool)  # never a pair with itself
    expected = np.sum(np.where(kept[:, :, None], terms, 0.0), axis=1)
    rows, cols = np.nonzero(kept)
    shuffle = rng.permutation(len(rows))  # in any order: row_sums puts them in column order
    rows, cols = rows[shuffle], cols[shuffle]
    assert _same_bytes(row_sums(rows, cols, terms[rows, cols], n), expected)
