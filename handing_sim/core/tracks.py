"""What the people tracker reports: the only view of other people that a controller gets.

Positions are in the hall frame (m, x along the hall's 12 m length, y across its 8 m width,
origin at the hall's centre); velocities in m/s; heights in m (top of head, as a 3-D range
sensor measures it)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from handing_sim.core.frozen import quick_init


@quick_init
@dataclass(frozen=True)
class Track:
    """One tracked person as the tracker estimates them at time `t`."""

    track_id: int  # stable while the track lives; a lost and re-found person gets a new id
    position: np.ndarray  # shape (2,), m
    velocity: np.ndarray  # shape (2,), m/s, estimated from the recent track
    height: float  # m, measured (noisy)
    t: float  # s, time of the latest sample that updated this track
    age: float  # s, time since the track was created


@quick_init
@dataclass(frozen=True)
class TrackFrame:
    """All live tracks at simulation time `t`, in ascending `track_id` order."""

    t: float
    tracks: tuple[Track, ...]
    # `arrays()`, built on its first call: the decider, the safety layer and the env read the
    # same frame's arrays several times per control step.
    _arrays: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = field(
        default=None, init=False, repr=False, compare=False
    )

    def by_id(self, track_id: int) -> Track | None:
        for track in self.tracks:
            if track.track_id == track_id:
                return track
        return None

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(ids (n,), positions (n, 2), velocities (n, 2), heights (n,)) for vectorised use;
        read-only (one set per frame, shared by every caller)."""
        if self._arrays is None:
            object.__setattr__(self, "_arrays", _arrays_of(self.tracks))
        assert self._arrays is not None
        return self._arrays


def _arrays_of(tracks: tuple[Track, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n = len(tracks)
    ids = np.fromiter((tr.track_id for tr in tracks), dtype=np.int64, count=n)
    pos = np.array([tr.position for tr in tracks], dtype=float).reshape(n, 2)
    vel = np.array([tr.velocity for tr in tracks], dtype=float).reshape(n, 2)
    h = np.fromiter((tr.height for tr in tracks), dtype=float, count=n)
    for a in (ids, pos, vel, h):
        a.flags.writeable = False
    return ids, pos, vel, h
