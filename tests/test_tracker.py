"""The people tracker: sampling period, noise statistics, dropouts, edges and lost tracks."""

from __future__ import annotations

import numpy as np
import pytest

from handing_sim.core.geometry import Geometry
from handing_sim.sim.tracker import PeopleTracker, TrackerConfig

G = Geometry()


def _walk(cfg: TrackerConfig, seed: int, v=(1.2, 0.3), span=60.0, dt=0.005, x0=(-5.0, -2.0)):
    """One person walking at constant velocity; frames every 0.5 s (non-overlapping windows)."""
    tr = PeopleTracker(cfg, Geometry(length=200.0, width=100.0), np.random.default_rng(seed))
    vel_err, pos_err = [], []
    steps = int(span / dt)
    for k in range(1, steps + 1):
        t = k * dt
        xy = np.array(x0) + np.array(v) * t
        tr.observe(t, np.array([7]), xy[None], np.array([1.7]))
        if k % int(cfg.velocity_window / dt) == 0 and t > 1.0:
            f = tr.frame(t)
            (track,) = f.tracks
            vel_err.append(track.velocity - np.array(v))
            pos_err.append(track.position - (np.array(x0) + np.array(v) * track.t))
    return tr, np.array(vel_err), np.array(pos_err)


def test_samples_only_every_33_ms():
    cfg = TrackerConfig()
    tr = PeopleTracker(cfg, G, np.random.default_rng(0))
    n = 0
    for k in range(200):  # 1 s of 5 ms physics steps
        t = k * 0.005
        if tr.due(t):
            n += 1
        tr.observe(t, np.array([1]), np.array([[0.0, 0.0]]), np.array([1.7]))
    assert n == pytest.approx(30, abs=1)


def test_velocity_error_matches_least_squares_theory():
    cfg = TrackerConfig(dropout=0.0)
    _, ve, pe = _walk(cfg, 1)
    # Samples at 1/30 s over a 0.5 s window: sigma_v = sigma / sqrt(sum (t - mean)^2).
    t = np.arange(0, cfg.velocity_window + 1e-9, cfg.sample_period)
    t = t[t <= cfg.velocity_window]
    expected = cfg.position_sigma / np.sqrt(np.sum((t - t.mean()) ** 2))
    assert abs(ve.mean(axis=0)).max() < 4 * expected / np.sqrt(len(ve))
    measured = ve.std(axis=0)
    assert np.all(np.abs(measured / expected - 1) < 0.25)
    # The fitted position is better than a single detection.
    assert pe.std() < cfg.position_sigma


def test_velocity_is_exact_without_noise():
    cfg = TrackerConfig(position_sigma=0.0, height_sigma=0.0, dropout=0.0)
    _, ve, pe = _walk(cfg, 2, span=5.0)
    assert np.abs(ve).max() < 1e-6 and np.abs(pe).max() < 1e-6


def test_height_noise_and_dropouts():
    cfg = TrackerConfig(dropout=0.3)
    tr = PeopleTracker(cfg, G, np.random.default_rng(3))
    hits = 0
    for k in range(3000):
        t = k * cfg.sample_period
        tr.observe(t, np.array([1]), np.array([[0.0, 0.0]]), np.array([1.70]))
        f = tr.frame(t)
        hits += bool(f.tracks) and f.tracks[0].t == t
    assert abs(hits / 3000 - 0.7) < 0.03
    (track,) = tr.frame(3000 * cfg.sample_period).tracks
    assert abs(track.height - 1.70) < 4 * cfg.height_sigma / np.sqrt(0.7 * 3000)


def test_edges_lose_tracks_and_refound_people_get_new_ids():
    cfg = TrackerConfig(dropout=0.0)
    tr = PeopleTracker(cfg, G, np.random.default_rng(4))
    ids = []
    # Walk across the west opening's edge: out of coverage for 1 s, then back in.
    path = [(-5.0, 0.0)] * 30 + [(-5.9, 0.0)] * 30 + [(-5.0, 0.0)] * 30
    for k, xy in enumerate(path):
        t = k * cfg.sample_period
        tr.observe(t, np.array([9]), np.array([xy]), np.array([1.6]))
        ids.append(tuple(x.track_id for x in tr.frame(t).tracks))
    first, last = ids[10], ids[-1]
    assert first and last and first != last
    assert () in ids  # lost while at the edge
    assert tr.person_of(first[0]) == 9 and tr.person_of(last[0]) == 9
    assert tr.person_of(12345) is None


def _frame_state(tracker: PeopleTracker, t: float) -> list:
    return [
        (k.track_id, k.position.tobytes(), k.velocity.tobytes(), k.height)
        for k in tracker.frame(t).tracks
    ]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_replaying_inputs_is_observing_them_one_by_one(seed: int) -> None:
    """`replay` (a shared prefix's tracker inputs, consecutive samples of the same people in
    one call) leaves the tracks and the random stream as one `observe` per input."""
    rng = np.random.default_rng(seed)
    geometry, cfg = Geometry(), TrackerConfig()
    inputs, ids = [], np.array([3, 5, 8])
    for k in range(240):
        if k % 50 == 49:  # people leave and arrive now and then, or the floor empties
            ids = np.sort(rng.choice(20, size=int(rng.integers(0, 5)), replace=False))
        elif k % 30 == 29:  # as many people, but others
            ids = np.sort(rng.choice(np.setdiff1d(np.arange(40), ids), len(ids), replace=False))
        heights = 1.5 + 0.01 * ids.astype(float)
        xy = rng.uniform([-6.5, -4.5], [6.5, 4.5], size=(len(ids), 2))
        inputs.append((k / 30, ids, xy, heights))
    one, many = (PeopleTracker(cfg, geometry, np.random.default_rng(seed)) for _ in range(2))
    for t, i, xy, h in inputs:
        one.observe(t, i, xy, h)
    many.replay(inputs)
    t_end = inputs[-1][0]
    assert _frame_state(one, t_end) == _frame_state(many, t_end)
    assert one.rng.random() == many.rng.random()
