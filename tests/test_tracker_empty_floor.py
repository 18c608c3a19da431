"""The tracker's samples of an empty floor: they leave the random stream as the draws for no
people did, keep the sampling clock and end the tracks they outlive."""

from __future__ import annotations

import numpy as np
import pytest

from handing_sim.core.geometry import Geometry
from handing_sim.sim.tracker import PeopleTracker, TrackerConfig


def test_samples_of_an_empty_floor_draw_nothing_and_end_the_tracks() -> None:
    """Samples with nobody on the floor take no numbers from the random stream, keep the
    sampling clock and drop a track once it has gone `lost_timeout` without a detection."""
    cfg = TrackerConfig(dropout=0.0)
    tracker = PeopleTracker(cfg, Geometry(), np.random.default_rng(3))
    dt = cfg.sample_period
    for k in range(5):
        tracker.observe(k * dt, np.array([4]), np.array([[0.0, 0.0]]), np.array([1.7]))
    assert [tr.track_id for tr in tracker.frame(4 * dt).tracks] == [1]
    state = tracker.rng.bit_generator.state
    none, nowhere = np.zeros(0, dtype=np.int64), np.zeros((0, 2))
    times = [4 * dt + 0.005 * k for k in range(1, 200)]  # 1 s of 5 ms physics steps
    due = tracker.due_times(times)
    assert len(due) == pytest.approx(30, abs=1)
    last = 4 * dt
    for k in due:
        tracker.observe_many([times[k]], none, [nowhere], np.zeros(0))
        alive = bool(tracker.frame(times[k]).tracks)
        assert alive == (times[k] - last <= cfg.lost_timeout)
    assert tracker.rng.bit_generator.state == state
    assert tracker.due_times(times) == []  # every one of those samples was taken
