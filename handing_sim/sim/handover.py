"""The physical handover rule (docs/model.md section 5): the flyer leaves the clip only after a
pedestrian's hand and the clip's flyer site have stayed within 3 cm of each other for at least
0.1 s. The first hand to meet the rule takes the flyer.

`HandoverMonitor.update(world, t)` is the plain rule over every hand; the stepper
(handing_sim.sim.stepper) measures only the few hands that can be near and hands the monitor
which are inside (`decide`), beside this plain version that it must equal."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from handing_sim.core.config import bounded
from handing_sim.core.vecmath import row_norms


class HandsAndFlyer(Protocol):
    """What the rule reads of the world (handing_sim.sim.world.World implements it)."""

    n_pedestrians: int

    def flyer_holder(self) -> int | None: ...

    def hand_position(self) -> np.ndarray: ...

    def ped_hand_positions(self) -> np.ndarray: ...

    def give_flyer_to(self, k: int) -> None: ...


@dataclass(frozen=True)
class HandoverConfig:
    """Dwell and radius of the handover rule (docs/model.md section 5)."""

    dwell_s: float = bounded(0.1, 0.0, 2.0, "s", "hand within radius this long before release")
    radius_m: float = bounded(0.03, 0.005, 0.2, "m", "hand-to-flyer-site distance")


class HandoverMonitor:
    """Releases the flyer to the pedestrian whose hand dwelt at the flyer site.

    `update(world, t)` is called after each physics step (or at any finer rate than the dwell)
    at which some hand could be within the radius; a caller that knows none can be skips those
    steps and calls `reset`, which leaves the same state. It returns the slot that took the
    flyer at this call, else None. A hand that leaves the radius restarts its dwell. Several
    hands qualifying at once: the longest dwell wins."""

    def __init__(self, dwell_s: float = 0.1, radius_m: float = 0.03) -> None:
        if dwell_s < 0.0 or radius_m <= 0.0:
            raise ValueError("dwell_s must be >= 0 and radius_m > 0")
        self.dwell_s = float(dwell_s)
        self.radius_m = float(radius_m)
        self._since: np.ndarray | None = None  # per slot: time the hand entered, NaN if outside

    @classmethod
    def from_config(cls, config: HandoverConfig) -> HandoverMonitor:
        return cls(config.dwell_s, config.radius_m)

    def reset(self) -> None:
        """Forget every dwell (a new flyer, a new trial)."""
        self._since = None

    def inside(self, hands: np.ndarray, site: np.ndarray) -> np.ndarray:
        """Which hands (n, 3) are within the radius of the flyer site (3,) (m)."""
        return row_norms(hands - site, axis=1) <= self.radius_m

    def update(self, world: HandsAndFlyer, t: float) -> int | None:
        """Check the rule at time `t` (s) over every hand; on success call
        world.give_flyer_to(k) and return k."""
        free = world.flyer_holder() is None and world.n_pedestrians > 0
        inside = self.inside(world.ped_hand_positions(), world.hand_position()) if free else None
        k = self.decide(t, world.n_pedestrians, inside)
        if k is not None:
            world.give_flyer_to(k)
        return k

    def decide(self, t: float, n: int, inside: np.ndarray | None) -> int | None:
        """The dwell part of the rule at time `t` for `n` slots: `inside` (n,) says whose hands
        are within the radius (None: the flyer is not in the clip). Returns the slot that takes
        the flyer now, else None; the caller hands it over."""
        # count_nonzero is any() without the reduction's overhead (this runs at every step).
        if inside is None or not np.count_nonzero(inside):  # the common case: no hand at it
            self._since = None  # every dwell forgotten (the next hand inside starts afresh)
            return None
        if self._since is None or self._since.shape[0] != n:
            self._since = np.full(n, np.nan)
        self._since[~inside] = np.nan
        entering = inside & np.isnan(self._since)
        self._since[entering] = t
        dwell = t - self._since
        # A small tolerance absorbs float error in t accumulated over many 5 ms steps.
        ready = inside & (dwell >= self.dwell_s - 1e-9)
        if not np.count_nonzero(ready):
            return None
        k = int(np.nanargmax(np.where(ready, dwell, -np.inf)))
        self._since[:] = np.nan
        return k
