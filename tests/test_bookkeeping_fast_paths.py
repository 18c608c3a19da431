"""The trial's per-step shortcuts give what the plain computations they replace gave, bit for bit
(a trial is bitwise reproducible, and the regression baseline was recorded with the plain
versions): the tracker's detections on plain floats, a frame's arrays built once, the
recording's rows, and a finished controller that is not shown the hall."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handing_sim.analysis.recording import Recording
from handing_sim.control import make_controller
from handing_sim.core.geometry import Geometry
from handing_sim.core.tracks import Track, TrackFrame
from handing_sim.robot.command import RobotCommand
from handing_sim.sim.tracker import PeopleTracker, TrackerConfig, _Track
from handing_sim.sim.trial import ControllerTask


def _observe_many_reference(tracker: PeopleTracker, times, person_ids, xy, heights) -> None:
    """`PeopleTracker.observe_many` as it was written before its dropout test moved to plain
    floats: the misses, the coverage and the detections as numpy arrays, sample by sample."""
    due = [(times[k], xy[k]) for k in tracker.due_times(times)]
    if not due:
        return
    cfg = tracker.config
    ids = np.asarray(person_ids, dtype=np.int64)
    n = len(ids)
    points = [np.asarray(p, dtype=float).reshape(n, 2) for _, p in due]
    heights = np.asarray(heights, dtype=float)
    if n:
        covered = tracker.geometry.walkable(np.concatenate(points), cfg.edge_margin)
        covered = covered.reshape(len(due), n)
    else:
        covered = np.zeros((len(due), 0), dtype=bool)
    sigma, h_sigma = cfg.position_sigma, cfg.height_sigma
    for (t, _), p, cover in zip(due, points, covered, strict=True):
        tracker._next_sample = (
            t + cfg.sample_period
            if tracker._next_sample == -math.inf
            else max(tracker._next_sample + cfg.sample_period, t)
        )
        miss = tracker.rng.random(n) < cfg.dropout
        noise = tracker.rng.normal(0.0, 1.0, size=(n, 3))
        horizon = t - cfg.velocity_window - 1e-9
        seen = cover & ~miss
        for k in range(n):
            if not seen[k]:
                continue
            pid = int(ids[k])
            tr = tracker._tracks.get(pid)
            if tr is None:
                tr = _Track(tracker._next_id, pid, t)
                tracker._owner[tracker._next_id] = pid
                tracker._next_id += 1
                tracker._tracks[pid] = tr
            tr.samples.append(
                (t, float(p[k, 0] + sigma * noise[k, 0]), float(p[k, 1] + sigma * noise[k, 1]))
            )
            tr.height_sum += float(heights[k] + h_sigma * noise[k, 2])
            tr.height_n += 1
            while tr.samples and tr.samples[0][0] < horizon:
                tr.samples.popleft()
        for pid in [
            q for q, tr in tracker._tracks.items() if t - tr.samples[-1][0] > cfg.lost_timeout
        ]:
            del tracker._tracks[pid]


def _state(tracker: PeopleTracker) -> tuple:
    tracks = {
        pid: (tr.track_id, tr.born, tuple(tr.samples), tr.height_sum, tr.height_n)
        for pid, tr in tracker._tracks.items()
    }
    rng = tracker.rng.bit_generator.state["state"]
    return tracks, dict(tracker._owner), tracker._next_id, tracker._next_sample, rng


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    people=st.integers(0, 10),
    steps=st.integers(1, 40),
    dropout=st.sampled_from([0.0, 0.03, 0.5]),
    physics_dt=st.sampled_from([0.005, 0.01]),
)
def test_tracker_detections_are_the_array_versions(
    seed: int, people: int, steps: int, dropout: float, physics_dt: float
) -> None:
    """Walkers crossing the hall's edges (so tracks are lost and people re-found), observed in
    100 ms batches of physics steps: the same tracks, ids, heights and random stream."""
    cfg = TrackerConfig(dropout=dropout, lost_timeout=0.2)
    fast = PeopleTracker(cfg, Geometry(), np.random.default_rng(seed))
    plain = PeopleTracker(cfg, Geometry(), np.random.default_rng(seed))
    rng = np.random.default_rng(seed + 1)
    ids = np.arange(people, dtype=np.int64) + 3
    start, vel = rng.uniform(-7.0, 7.0, (people, 2)), rng.normal(0.0, 1.5, (people, 2))
    heights = rng.uniform(1.4, 2.0, people)
    n_sub = round(0.1 / physics_dt)
    for step in range(steps):
        times = [(step * n_sub + k + 1) * physics_dt for k in range(n_sub)]
        xy = [start + vel * ts for ts in times]
        fast.observe_many(times, ids, xy, heights)
        _observe_many_reference(plain, times, ids, xy, heights)
        assert _state(fast) == _state(plain)
    t = steps * 0.1
    a, b = fast.frame(t), plain.frame(t)
    assert [tr.track_id for tr in a.tracks] == [tr.track_id for tr in b.tracks]


def _track(tid: int, rng: np.random.Generator) -> Track:
    x, y, vx, vy = rng.normal(0.0, 2.0, 4).tolist()
    return Track(tid, np.array([x, y]), np.array([vx, vy]), 1.5 + rng.random(), 0.1, 2.0)


@given(n=st.integers(0, 8), seed=st.integers(0, 1000))
def test_a_frames_arrays_are_its_tracks_built_once_and_read_only(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    frame = TrackFrame(3.0, tuple(_track(tid, rng) for tid in range(1, n + 1)))
    ids, pos, vel, h = frame.arrays()
    assert ids.tolist() == [tr.track_id for tr in frame.tracks]
    assert pos.shape == vel.shape == (n, 2) and h.shape == (n,)
    for k, tr in enumerate(frame.tracks):
        assert np.array_equal(pos[k], tr.position) and np.array_equal(vel[k], tr.velocity)
        assert h[k] == tr.height
    assert all(a is b for a, b in zip(frame.arrays(), (ids, pos, vel, h), strict=True))
    with pytest.raises(ValueError):
        pos += 1.0  # shared by every reader of the frame: nobody may change them


@given(
    people=st.integers(0, 12),
    steps=st.integers(1, 5),
    seed=st.integers(0, 1000),
    with_flyer=st.booleans(),
)
def test_recording_rows_are_the_column_stack_versions(
    people: int, steps: int, seed: int, with_flyer: bool
) -> None:
    rng = np.random.default_rng(seed)
    rec = Recording()
    expected = []
    for step in range(steps):
        ids = rng.choice(1000, people, replace=False).astype(np.int64)
        xy = rng.normal(0.0, 3.0, (people, 2))
        robot, flyer = rng.normal(size=3), rng.normal(size=3) if with_flyer else None
        rec.add(0.1 * step, robot, 0.5, ids, xy, flyer, rng.normal(size=3))
        robot[:] = 0.0  # the recording keeps its own copy
        if people:
            expected.append(np.column_stack([np.full(people, step), ids, xy]))
    arrays = rec.arrays()
    want = np.concatenate(expected) if expected else np.zeros((0, 4))
    assert arrays["people"].dtype == want.dtype and np.array_equal(arrays["people"], want)
    assert not np.any(arrays["robot"] == 0.0)
    assert np.isnan(arrays["flyer"]).all() != with_flyer
    assert np.isnan(arrays["g_ready"]).all() and arrays["g_ready"].shape == (steps, 2)


class _Unseen:
    """A session whose robot state and frame must not be read."""

    def robot_state(self):
        raise AssertionError("a finished controller was shown the robot's state")

    def frame(self):
        raise AssertionError("a finished controller was shown the tracker's frame")


@pytest.mark.parametrize("name", ["proposed", "frontal", "wait_and_extend_arm_nearby"])
def test_a_finished_controller_stands_still_unshown(name: str) -> None:
    controller = make_controller(name)
    controller.reset(Geometry(), np.array([2.5, -2.0, math.pi]), np.random.default_rng(0))
    controller._finished = True  # as its end test leaves it
    task = ControllerTask(controller, _Unseen())  # type: ignore[arg-type]
    command = task.before_step(_Unseen())  # type: ignore[arg-type]
    assert command == RobotCommand()


def test_a_variant_with_its_own_step_is_still_shown_the_hall_when_finished() -> None:
    shown = []

    class Gazing(type(make_controller("proposed"))):  # type: ignore[misc]
        def step(self, state, frame):  # type: ignore[no-untyped-def]
            shown.append((state, frame))
            return RobotCommand()

    class Session:
        def robot_state(self) -> str:
            return "state"

    class Episode:
        def frame(self) -> str:
            return "frame"

    controller = Gazing()
    controller.reset(Geometry(), np.array([2.5, -2.0, math.pi]), np.random.default_rng(0))
    controller._finished = True
    ControllerTask(controller, Session()).before_step(Episode())  # type: ignore[arg-type]
    assert shown == [("state", "frame")]
