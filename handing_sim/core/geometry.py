"""The walkable geometry of a scene in the plane: inner floor, walls with openings, and static
box obstacles. Shared by the world builder (which turns it into MJCF), the pedestrians (walls
for ORCA, entrances and goals) and the target decider (G_ready must lie on free floor).

Frame: origin at the floor's centre, x along the length, y across the width, metres."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from handing_sim.core.config import bounded

# Up to this many points, `Geometry.walkable` tests them one by one in plain floats.
FEW_POINTS = 16


@dataclass(frozen=True)
class Opening:
    """A gap in a wall through which people enter and leave."""

    name: str = "station"  # station, event_hall, shop, ... (used by flows as entrance/goal)
    wall: str = "west"  # west (x = -L/2), east (x = +L/2), south (y = -W/2), north (y = +W/2)
    center: float = bounded(0.0, -50.0, 50.0, "m", "coordinate along the wall")
    width: float = bounded(3.0, 0.5, 50.0, "m")


@dataclass(frozen=True)
class Box:
    """A static obstacle (barrier, gate post, pillar): an axis-aligned box on the floor."""

    name: str = "obstacle"
    center: tuple[float, float] = (0.0, 0.0)  # m
    half_size: tuple[float, float] = (0.5, 0.5)  # m
    height: float = bounded(1.0, 0.1, 5.0, "m")


@dataclass(frozen=True)
class Geometry:
    """Inner floor L x W with walls, openings and boxes."""

    length: float = bounded(12.0, 2.0, 200.0, "m", "inner floor along x")
    width: float = bounded(8.0, 2.0, 100.0, "m", "inner floor along y")
    wall_height: float = bounded(2.5, 0.5, 10.0, "m")
    openings: tuple[Opening, ...] = (
        Opening("station", "west", 0.0, 6.0),
        Opening("event_hall", "east", 0.0, 6.0),
        Opening("shop", "north", 2.0, 2.0),
    )
    obstacles: tuple[Box, ...] = ()
    # People are already walking (and tracked) on a walkway this deep beyond each opening: the
    # hall of the paper's trial joins a corridor and a station concourse that the same
    # tracking system covered (paper Fig. 2), so the robot sees people before they enter.
    approach: float = bounded(0.0, 0.0, 30.0, "m", "tracked walkway beyond each opening")

    def opening(self, name: str) -> Opening:
        for op in self.openings:
            if op.name == name:
                return op
        raise KeyError(name)

    def opening_point(self, op: Opening, offset: float = 0.0, depth: float = 0.0) -> np.ndarray:
        """A point in `op`'s gap: `offset` m along the wall from its centre, `depth` m inside."""
        hl, hw = self.length / 2, self.width / 2
        if op.wall == "west":
            return np.array([-hl + depth, op.center + offset])
        if op.wall == "east":
            return np.array([hl - depth, op.center + offset])
        if op.wall == "south":
            return np.array([op.center + offset, -hw + depth])
        return np.array([op.center + offset, hw - depth])

    def wall_segments(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The walls as segments (start, end), with the openings cut out."""
        hl, hw = self.length / 2, self.width / 2
        sides = {
            "south": (np.array([-hl, -hw]), np.array([hl, -hw])),
            "east": (np.array([hl, -hw]), np.array([hl, hw])),
            "north": (np.array([hl, hw]), np.array([-hl, hw])),
            "west": (np.array([-hl, hw]), np.array([-hl, -hw])),
        }
        segments = []
        for wall, (a, b) in sides.items():
            span = float(np.linalg.norm(b - a))
            direction = (b - a) / span
            # coordinate along the wall as Opening uses it (x on south/north, y on east/west)
            axis = 0 if wall in ("south", "north") else 1
            gaps = []
            for op in self.openings:
                if op.wall != wall:
                    continue
                c = op.center
                s_c = (c - a[axis]) / direction[axis]
                gaps.append((s_c - op.width / 2, s_c + op.width / 2))
            cuts = [0.0]
            for g0, g1 in sorted(gaps):
                cuts += [max(0.0, g0), min(span, g1)]
            cuts.append(span)
            for s0, s1 in zip(cuts[0::2], cuts[1::2], strict=True):
                if s1 - s0 > 1e-6:
                    segments.append((a + direction * s0, a + direction * s1))
        return segments

    def has_walkway(self, op: Opening) -> bool:
        """Walkways continue the hall's ends (station, event hall); a door on a long side leads
        into a shop, where nobody is tracked."""
        return self.approach > 0.0 and op.wall in ("west", "east")

    def walkable(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Boolean mask: on the floor (`free`) or on the walkway beyond an end opening (a strip
        as wide as the opening and `approach` m deep), `margin` m inside its edges."""
        p = np.asarray(points, dtype=float)
        if p.ndim == 2 and p.shape[1] == 2 and len(p) <= FEW_POINTS:
            return np.array([self._walkable_point(x, y, margin) for x, y in p.tolist()], dtype=bool)
        return self._walkable_arrays(p, margin)

    def _walkable_arrays(self, p: np.ndarray, margin: float) -> np.ndarray:
        """`walkable` for any number of points (..., 2) at once."""
        ok = self.free(p, margin)
        walkways = self._walkways
        if walkways is None:  # no walkway (approach 0, or no opening at an end)
            return ok
        # Every walkway at once (this runs at the tracker's rate): along the hall's length,
        # depth is -x - L/2 beyond the west wall and x - L/2 beyond the east.
        sign, centre, half_width = walkways
        depth = sign * p[..., 0, None] - self.length / 2
        across = np.abs(p[..., 1, None] - centre)
        on = (
            (depth >= -margin) & (depth <= self.approach - margin) & (across <= half_width - margin)
        )
        return ok | on.any(axis=-1)

    def _walkable_point(self, x: float, y: float, margin: float) -> bool:
        """`walkable` for one point in plain floats: the same comparisons of the same float
        expressions (elementwise - and abs are exact in numpy and in Python alike), so the same
        answer, at a tenth of the cost of the array test's dozen numpy calls on a few points
        (the crowd tests everyone at every 10 Hz step)."""
        if abs(x) <= self.length / 2 - margin and abs(y) <= self.width / 2 - margin:
            for box in self.obstacles:
                if (
                    abs(x - box.center[0]) < box.half_size[0] + margin
                    and abs(y - box.center[1]) < box.half_size[1] + margin
                ):
                    break
            else:
                return True
        for sign, centre, half_width in self._walkway_rows:
            depth = sign * x - self.length / 2
            if (
                depth >= -margin
                and depth <= self.approach - margin
                and abs(y - centre) <= half_width - margin
            ):
                return True
        return False

    @cached_property
    def _walkway_rows(self) -> tuple[tuple[float, float, float], ...]:
        """`_walkways` row by row, as Python floats."""
        walkways = self._walkways
        return () if walkways is None else tuple(zip(*(a.tolist() for a in walkways), strict=True))

    @cached_property
    def _walkways(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(sign of x outward, centre in y, half width) of each opening with a walkway."""
        ops = [op for op in self.openings if self.has_walkway(op)]
        if not ops:
            return None
        return (
            np.array([-1.0 if op.wall == "west" else 1.0 for op in ops]),
            np.array([op.center for op in ops]),
            np.array([op.width / 2 for op in ops]),
        )

    def free(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Mask of the points (..., 2) on the floor, `margin` m clear of walls and boxes."""
        p = np.asarray(points, dtype=float)
        x, y = p[..., 0], p[..., 1]
        ok = (np.abs(x) <= self.length / 2 - margin) & (np.abs(y) <= self.width / 2 - margin)
        for box in self.obstacles:
            inside = (np.abs(x - box.center[0]) < box.half_size[0] + margin) & (
                np.abs(y - box.center[1]) < box.half_size[1] + margin
            )
            ok &= ~inside
        return ok
