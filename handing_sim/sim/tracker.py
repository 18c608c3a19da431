"""The people tracker: what the robot sees of other people.

A model of the ATC shopping-centre tracking system that the field trial used (Brscic, Kanda,
Ikeda & Miyashita, "Person tracking in large public spaces using 3-D range sensors", IEEE
Trans. Human-Machine Systems 43(6), 2013): ceiling-mounted 3-D range sensors report each person's
position and height. Every 33 ms a sample is due; each person on the covered floor is detected
unless the sample drops out, with Gaussian position and height noise; people near the hall's
edges (sensor coverage ends at the walls and openings) are not detected; a track that got no
detection for `lost_timeout` is dropped and the person gets a new id when found again.

Velocity and position come from a least-squares straight-line fit to the track's detections in
the last `velocity_window` seconds (a constant-velocity fit, unbiased for straight walking; its
variance is sigma^2 / sum (t_i - t_mean)^2 per axis). `person_of` gives the ground-truth
association for the trial and the coder, never for the controllers."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import chain, groupby

import numpy as np

from handing_sim.core.config import bounded
from handing_sim.core.geometry import Geometry
from handing_sim.core.tracks import Track, TrackFrame


@dataclass(frozen=True)
class TrackerConfig:
    """Noise and coverage of the people tracker (scenario table `[tracker]`).

    Sources. The field trial's tracker (Shi et al. 2013, section III-A; Brscic et al. 2013,
    above) fused 49 ceiling-mounted 3-D range sensors (Panasonic D-Imager, ASUS Xtion, Velodyne
    HDL-32E) into a position and height per person every 33 ms. Its own evaluation tables were
    not available to us, so the noise is derived from the sensors' published noise instead:
    the PrimeSense depth sensor inside the ASUS Xtion has a random depth error from a few mm
    at close range to about 4 cm at its 5 m maximum (Khoshelham & Oude Elberink 2012, "Accuracy
    and resolution of Kinect depth data for indoor mapping applications", Sensors 12(2),
    1437-1454), and a ceiling sensor sees heads and shoulders from 1-3 m, where that error is
    1-2 cm per point. A person's position is the centre of hundreds of such points, so the
    point noise mostly averages out; what does not is the body itself: arm swing, torso sway
    and partial occlusion move the centre of the visible points by a few cm while walking.
    position_sigma = 0.05 m per axis covers both; height_sigma = 0.03 m is the point noise at
    head range plus head bobbing of walking (~2-3 cm). dropout = 3% per sample is an
    assumption (occlusion in the hall's moderate density), not a measured figure."""

    sample_period: float = bounded(1 / 30, 0.005, 1.0, "s", "one detection sample every 33 ms")
    position_sigma: float = bounded(0.05, 0.0, 1.0, "m", "Gaussian noise per axis")
    height_sigma: float = bounded(0.03, 0.0, 0.5, "m", "Gaussian noise of the measured height")
    dropout: float = bounded(0.03, 0.0, 0.99, "", "probability that a person is missed in a sample")
    lost_timeout: float = bounded(
        0.5, 0.0, 10.0, "s", "a track without detections this long is dropped"
    )
    edge_margin: float = bounded(0.3, 0.0, 5.0, "m", "no detections this close to the floor's edge")
    velocity_window: float = bounded(0.5, 0.05, 5.0, "s", "least-squares window for velocity")
    min_velocity_samples: int = bounded(3, 2, 100, "", "fewer detections give zero velocity")


class _Track:
    __slots__ = ("born", "height_n", "height_sum", "person", "samples", "track_id")

    def __init__(self, track_id: int, person: int, born: float) -> None:
        self.track_id, self.person, self.born = track_id, person, born
        self.samples: deque[tuple[float, float, float]] = deque()
        self.height_sum, self.height_n = 0.0, 0


class PeopleTracker:
    """Samples ground truth every `sample_period` into noisy tracks."""

    def __init__(self, config: TrackerConfig, geometry: Geometry, rng: np.random.Generator) -> None:
        self.config, self.geometry, self.rng = config, geometry, rng
        self._next_sample = -math.inf
        self._next_id = 1
        self._tracks: dict[int, _Track] = {}  # by person id
        self._owner: dict[int, int] = {}  # track id -> person id, kept after the track ends

    def due(self, t: float) -> bool:
        """Whether a sample is due at time `t` (cheap: call every physics step)."""
        return t >= self._next_sample - 1e-9

    def due_times(self, times: Sequence[float]) -> list[int]:
        """The indices of those of the ascending `times` at which a sample falls due, one
        after the other (as `observe` at each of them would take them)."""
        period, upcoming, due = self.config.sample_period, self._next_sample, []
        for k, t in enumerate(times):
            if t >= upcoming - 1e-9:
                due.append(k)
                upcoming = t + period if upcoming == -math.inf else max(upcoming + period, t)
        return due

    def observe(
        self, t: float, person_ids: np.ndarray, xy: np.ndarray, heights: np.ndarray
    ) -> None:
        """Feed the ground truth at `t`; detects only when a sample is due."""
        self.observe_many([t], person_ids, [xy], heights)

    def replay(self, inputs: Sequence[tuple[float, np.ndarray, np.ndarray, np.ndarray]]) -> None:
        """`observe(t, ids, xy, heights)` for each of `inputs` in turn (a run's ground truth, as
        `TrialSession` keeps it), consecutive samples of the same people in one `observe_many`
        call."""
        for _, group in groupby(inputs, key=_same_people):
            run = list(group)
            _, ids, _, heights = run[0]
            self.observe_many([t for t, *_ in run], ids, [xy for _, _, xy, _ in run], heights)

    def observe_many(
        self,
        times: Sequence[float],
        person_ids: np.ndarray,
        xy: Sequence[np.ndarray],
        heights: np.ndarray,
    ) -> None:
        """`observe` at each of the ascending `times` in turn, the same people at `xy[k]`
        (n, 2) at `times[k]`: the coverage of every due sample in one pass, then each sample's
        draws and detections in time order, so the tracks and the random stream are those of
        one `observe` per time."""
        due = [(times[k], xy[k]) for k in self.due_times(times)]
        if not due:
            return
        if not len(person_ids):
            # Nobody on the floor: each sample only moves the clock on and ends the tracks it
            # outlives (draws for no people take nothing from the random stream).
            for t, _ in due:
                self._sampled(t)
            return
        cfg = self.config
        ids = np.asarray(person_ids, dtype=np.int64)
        n = len(ids)
        points = np.concatenate([np.asarray(p, dtype=float).reshape(n, 2) for _, p in due])
        heights = np.asarray(heights, dtype=float)
        covered = self.geometry.walkable(points, cfg.edge_margin).reshape(len(due), n)
        id_list, height_list = ids.tolist(), heights.tolist()
        sigma, h_sigma, dropout = cfg.position_sigma, cfg.height_sigma, cfg.dropout
        window = cfg.velocity_window
        rng, tracks, owner = self.rng, self._tracks, self._owner
        measured = points.reshape(len(due), n, 2).tolist()
        for (t, _), xy_now, cover in zip(due, measured, covered.tolist(), strict=True):
            # Draw every random number for every person, detected or not, so that one person's
            # coverage never changes the noise another person gets.
            uniform = rng.random(n).tolist()
            noise = rng.normal(0.0, 1.0, size=(n, 3)).tolist()
            horizon = t - window - 1e-9
            # Plain floats: the same arithmetic and comparisons as on the arrays' elements,
            # without their overhead.
            rows = zip(id_list, xy_now, height_list, noise, cover, uniform, strict=True)
            for pid, (x, y), height, (nx, ny, nh), covered_now, u in rows:
                if not covered_now or u < dropout:  # off the covered floor, or missed
                    continue
                tr = tracks.get(pid)
                if tr is None:
                    tr = _Track(self._next_id, pid, t)
                    owner[self._next_id] = pid
                    self._next_id += 1
                    tracks[pid] = tr
                samples = tr.samples
                samples.append((t, x + sigma * nx, y + sigma * ny))
                tr.height_sum += height + h_sigma * nh
                tr.height_n += 1
                while samples and samples[0][0] < horizon:
                    samples.popleft()
            self._sampled(t)

    def _sampled(self, t: float) -> None:
        """After the sample at `t`: the next one's time, and the tracks it left without a
        detection for longer than `lost_timeout` dropped."""
        upcoming = self._next_sample
        period, timeout, tracks = self.config.sample_period, self.config.lost_timeout, self._tracks
        self._next_sample = t + period if upcoming == -math.inf else max(upcoming + period, t)
        for pid in [q for q, tr in tracks.items() if t - tr.samples[-1][0] > timeout]:
            del tracks[pid]

    def frame(self, t: float) -> TrackFrame:
        """The live tracks at time `t`, in ascending id order."""
        cfg = self.config
        live = [
            tr
            for tr in sorted(self._tracks.values(), key=_track_id)
            if t - tr.samples[-1][0] <= cfg.lost_timeout
        ]
        fits: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        by_count: dict[int, list[_Track]] = {}
        for tr in live:
            by_count.setdefault(len(tr.samples), []).append(tr)
        for count, group in by_count.items():
            if count >= cfg.min_velocity_samples:
                pos, vel = _line_fits(group, count)
                ids = [tr.track_id for tr in group]
                fits.update(zip(ids, zip(pos, vel, strict=True), strict=True))
            else:
                for tr in group:
                    fits[tr.track_id] = (np.array(tr.samples[-1][1:]), np.zeros(2))
        out = []
        for tr in live:
            pos, vel = fits[tr.track_id]
            # Track(track_id, position, velocity, height, t, age)
            height = tr.height_sum / tr.height_n
            out.append(Track(tr.track_id, pos, vel, height, tr.samples[-1][0], t - tr.born))
        return TrackFrame(t, tuple(out))

    def person_of(self, track_id: int) -> int | None:
        """Ground-truth person behind a track (for the trial and coder, never a controller)."""
        return self._owner.get(track_id)


def _same_people(sample: tuple[float, np.ndarray, np.ndarray, np.ndarray]) -> tuple[bytes, bytes]:
    """Who a kept sample is of: its ids and heights, by value."""
    _, ids, _, heights = sample
    return ids.tobytes(), heights.tobytes()


def _track_id(track: _Track) -> int:
    return track.track_id


def _line_fits(group: list[_Track], count: int) -> tuple[np.ndarray, np.ndarray]:
    """(positions (g, 2), velocities (g, 2)) at each track's latest sample, from the
    least-squares line through its `count` samples: the g tracks of one length at once. The
    sums run over each track's samples in the same order as for one track alone (the means
    through np.add.reduce, as np.mean does; the two dot products through np.matmul over the
    stack of tracks, which makes for each track the BLAS call of its own vector @ matrix and
    vector @ vector), so a track's fit does not depend on which others share its length."""
    g = len(group)
    # The samples' floats straight into one array (np.array of nested lists parses each
    # level; the values are the same).
    flat = chain.from_iterable(chain.from_iterable(tr.samples for tr in group))
    s = np.fromiter(flat, dtype=float, count=g * count * 3).reshape(g, count, 3)
    tt = s[:, :, 0] - s[:, -1:, 0]
    t_mean = np.add.reduce(tt, axis=1) / count
    tc = tt - t_mean[:, None]
    p = s[:, :, 1:]
    p_mean = np.add.reduce(p, axis=1) / count
    dev = p - p_mean[:, None, :]
    row = tc[:, None, :]  # (g, 1, count)
    vel = np.matmul(row, dev)[:, 0] / np.matmul(row, tc[:, :, None])[:, 0]
    return p_mean + vel * (0.0 - t_mean)[:, None], vel
