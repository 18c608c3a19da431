"""The anticipation's plain-float pairs against its (n, n) arrays, on random walkers: shared by
tests/test_vectorised.py (below `SMALL` walkers) and tests/test_crowd_shortcuts.py (above)."""

from __future__ import annotations

import math

import numpy as np

from handing_sim.pedestrians.anticipation import _give_way_arrays, _give_way_pairs
from handing_sim.pedestrians.params import PedestrianParams


def assert_give_way_pairs_are_the_arrays(seed: int, n: int, spread: float) -> None:
    """The plain-float pairs equal the (n, n) arrays for `n` random walkers."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-spread, spread, (n, 2))
    vel = rng.normal(0.0, 1.0, (n, 2)) * rng.choice([0.0, 1.0], (n, 1), p=[0.15, 0.85])
    pref = vel + rng.normal(0.0, 0.3, (n, 2))
    speed = np.hypot(pref[:, 0], pref[:, 1])
    heading = pref / np.maximum(speed, 1e-9)[:, None]
    excluded = np.zeros((n, n), dtype=bool)
    if n >= 2 and rng.random() < 0.5:
        excluded[0, 1] = excluded[1, 0] = True
    args = (xy, vel, pref, heading, excluded, math.radians(100.0), PedestrianParams().anticipation)
    got, expected = _give_way_pairs(*args), _give_way_arrays(*args)
    assert (got is None) == (expected is None)
    if got is not None:
        assert np.array_equal(got, expected)
