"""The crowd step's shortcuts for large crowds give the same floats as what they replace: the
pair mechanisms over the pairs within range (a k-d tree's candidates) against all pairs (the
anticipation's `_give_way_neighbours` against its (n, n) arrays on random crowds with partners,
people standing and pairs exactly at the range; the candidate pairs against a brute-force
search; the row sums against numpy's sum over the (n, n, 2) axis, signed zeros included; social
influence's sight lines toward the standing only), the counterfactual ORCA solve that does not
write the preferred velocities again, and the percepts' constructor. Compared byte for byte
(np.array_equal takes -0.0 for 0.0)."""

from __future__ import annotations

import copy
import math
from dataclasses import FrozenInstanceError, replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handing_sim.core.geometry import Geometry
from handing_sim.pedestrians import social_compiled
from handing_sim.pedestrians.anticipation import (
    _give_way_arrays,
    _give_way_compiled,
    _give_way_neighbours,
)
from handing_sim.pedestrians.locomotion import Locomotion
from handing_sim.pedestrians.neighbours import pairs_within, row_sums
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.pedestrians.percept import Percept
from handing_sim.pedestrians.social import common_focus, seen_standing
from handing_sim.pedestrians.social_compiled import common_foci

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


# Random crowds for `_crowd`: sizes across SMALL and LARGE, dense to sparse, on grids that
# put pairs exactly at the range.
_CROWDS = given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 90),
    spread=st.sampled_from([1.0, 4.0, 9.0, 20.0]),
    grid=st.sampled_from([1.5, 2.0, 3.0, 6.0]),
)


@settings(max_examples=300, deadline=None)
@_CROWDS
def test_give_way_neighbours_are_the_arrays(seed: int, n: int, spread: float, grid: float) -> None:
    xy, vel, pref, heading, excluded = _crowd(seed, n, spread, grid)
    args = (xy, vel, pref, heading, excluded, FOV, PedestrianParams().anticipation)
    assert _same_bytes(_give_way_neighbours(*args), _give_way_arrays(*args))


@settings(max_examples=300, deadline=None)
@_CROWDS
def test_give_way_compiled_is_the_neighbours_pass(
    seed: int, n: int, spread: float, grid: float
) -> None:
    """The compiled pass over the pairs (numba) gives `_give_way_neighbours`' floats, on the
    same crowds as above: partners, people standing, pairs at the range and at distance 0."""
    xy, vel, pref, heading, excluded = _crowd(seed, n, spread, grid)
    args = (xy, vel, pref, heading, excluded, FOV, PedestrianParams().anticipation)
    assert _same_bytes(_give_way_compiled(*args), _give_way_neighbours(*args))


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
        assert _same_bytes(_give_way_compiled(*args), got)  # its grid too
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


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 30), compiled=st.booleans())
def test_the_counterfactual_solve_finds_the_preferred_velocities_in_place(
    seed: int, n: int, compiled: bool
) -> None:
    """An ORCA step leaves the preferred velocities as written, so `without_robot`, which does
    not write them again, answers what writing them again would (on a copy of the same sim),
    for any subset of the people, with either ORCA."""
    rng = np.random.default_rng(seed)
    loco = Locomotion(Geometry(), PedestrianParams().locomotion, compiled)
    xy = rng.uniform([-5.0, -3.0], [5.0, 3.0], (n, 2))
    agents = np.array([loco.add(p, 0.22, 1.8) for p in xy])
    vel, pref = rng.normal(0.0, 1.0, (n, 2)), rng.normal(0.0, 1.0, (n, 2))
    loco.set_robot(rng.uniform(-2.0, 2.0, 2), rng.normal(0.0, 0.5, 2), 0.3)
    loco.step(agents, xy, vel, pref)
    which = np.flatnonzero(rng.random(n) < 0.6)
    written = copy.deepcopy(loco)
    away = (-1.0e5, -1.0e5, 0.0, 0.0, -1.0)
    expected = written._sim.solve(agents, xy, vel, pref, written._robot, away)[which]
    assert _same_bytes(loco.without_robot(agents, xy, vel, which), expected)


def _seen_standing_all_pairs(xy, speed, heading, fov_half_angle, params):  # type: ignore[no-untyped-def]
    """Social influence's sight lines as the (n, n) matrix over all pairs (what `seen_standing`
    computes for the standing people's columns only)."""
    d = xy[None, :, :] - xy[:, None, :]
    dist = np.hypot(d[:, :, 0], d[:, :, 1])
    cos_b = np.sum(d * heading[:, None, :], axis=2) / np.maximum(dist, 1e-9)
    return (
        (speed < params.standing_speed.value)[None, :]
        & (dist <= params.range.value)
        & (dist > 1e-9)
        & (cos_b >= math.cos(fov_half_angle))
    )


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 60),
    spread=st.sampled_from([2.0, 8.0, 20.0]),
)
def test_seen_standing_is_the_all_pairs_matrix_on_the_standing_columns(
    seed: int, n: int, spread: float
) -> None:
    rng = np.random.default_rng(seed)
    xy = np.round(rng.uniform(-spread, spread, (n, 2)) * 2.0) / 2.0  # ties at the 10 m range
    speed = rng.choice([0.0, 0.1, 0.2, 1.0], n)
    angle = rng.uniform(-math.pi, math.pi, n)
    heading = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    params = PedestrianParams().social
    full = _seen_standing_all_pairs(xy, speed, heading, FOV, params)
    viewers = np.flatnonzero(rng.random(n) < 0.7)
    standing, seen = seen_standing(xy, speed, heading, FOV, params, viewers)
    assert np.array_equal(standing, np.flatnonzero(speed < params.standing_speed.value))
    assert np.array_equal(seen, full[np.ix_(viewers, standing)])
    assert not full[:, speed >= params.standing_speed.value].any()
    # The compiled crowd's twin (social_compiled.seen_standing): the same standing, the same
    # matrix.
    twin = social_compiled.seen_standing(
        xy, speed, heading, viewers, params.standing_speed.value, params.range.value, math.cos(FOV)
    )
    assert np.array_equal(twin[0], standing)
    assert twin[1].shape == seen.shape and np.array_equal(twin[1], seen)


def _built_by_dataclasses(cls: type, *args: object) -> object:
    """An instance of `cls` built by the `__init__` dataclasses wrote for it (quick_init keeps
    it as `__wrapped__`)."""
    obj = object.__new__(cls)
    cls.__init__.__wrapped__(obj, *args)  # type: ignore[misc]
    return obj


@settings(max_examples=50, deadline=None)
@given(values=st.tuples(*[st.floats(allow_nan=False)] * 23))
def test_a_percept_is_the_one_dataclasses_builds(values: tuple) -> None:
    """Percept's constructor (core.frozen.quick_init, without the frozen per-field calls)
    builds the percept dataclasses' own would: equal, the same attributes in the same order,
    still frozen."""
    fast, plain = Percept(*values), _built_by_dataclasses(Percept, *values)
    assert fast == plain and hash(fast) == hash(plain)
    assert list(vars(fast).items()) == list(vars(plain).items())
    assert replace(fast, t=1.0) == replace(plain, t=1.0)
    with pytest.raises(FrozenInstanceError):
        fast.t = 0.0  # type: ignore[misc]


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(1, 12))
def test_common_foci_are_common_focus_set_by_set(seed: int, k: int) -> None:
    """The compiled batch of foci gives each set's `common_focus`, bit for bit: single
    lookers, sets looking every which way, about parallel (the point far along their mean),
    exactly opposite (no common point), and pairs whose normal matrix's smaller eigenvalue
    lies at the parallel threshold to the last bits (where numpy's eigvalsh decides)."""
    rng = np.random.default_rng(seed)
    n = 40
    xy = rng.uniform(-6.0, 6.0, (n, 2))
    xy[rng.random(n) < 0.2] = 0.0
    yaw = rng.uniform(-np.pi, np.pi, n)
    yaw[: n // 4] = 0.7 + rng.normal(0.0, 1e-3, n // 4)  # about parallel
    yaw[n // 4 : n // 4 + 2] = (0.0, np.pi)  # exactly opposite (cos pi: not quite -1)
    # Two lookers whose smaller eigenvalue 1 - |cos(angle)| is the threshold 0.03 * 2.
    yaw[n // 4 + 2], yaw[n // 4 + 3] = 0.0, math.acos(0.94) + rng.choice([0.0, 1e-16, -1e-16])
    facing = np.array([np.cos(yaw), np.sin(yaw)]).T.copy()
    sets = [np.sort(rng.choice(n, int(rng.integers(1, 9)), replace=False)) for _ in range(k)]
    sets += [np.array([n // 4, n // 4 + 1]), np.array([n // 4 + 2, n // 4 + 3])]
    sets += [np.arange(n // 4)]
    offsets = np.concatenate([[0], np.cumsum([len(m) for m in sets])])
    tolerance = PedestrianParams().social.gaze_tolerance.value
    got = common_foci(np.concatenate(sets), offsets, xy, facing, tolerance)
    for members, (count, point) in zip(sets, got, strict=True):
        want_count, want_point = common_focus(xy[members], facing[members], tolerance)
        assert count == want_count
        assert _same_bytes(point, want_point)
