"""A hall already in use: the people a Poisson flow leaves on its routes, drawn directly.

Groups arrive as a Poisson process and walk their routes (handing_sim.pedestrians.flows). In a
hall that has been in use for `window_s` seconds, the groups present at time `t` are those that
arrived in [t - window_s, t) and have not yet reached their goal. Marking each arrival of that
Poisson process with its route, size and traits (drawn as the flow draws them) and keeping the
groups still on their route is a thinning of the process, so the number of groups on each route
is Poisson with mean rate x min(walking time, window_s) and their arrival times, hence their
distances along the route, are uniform: the state a warm-up of `window_s` seconds leaves, apart
from what the interactions change (people slowing for each other, waiting at a crowded door,
stopping to watch). A short simulated settle after the draw brings those back
(benchmarks/warmup.py measures how short; docs/model.md section 7).

A group walks from its entry points towards its goal points at its free speed (a pair at the
pace of its slower member, side by side): that is where the free flow puts it. Three things of
the simulated flow are kept: a person who would have left the walkable floor on the way (the
crowd removes them there) or reached the goal is gone; nobody stands inside a static obstacle
(a walker held up by a barrier is placed beside it); and people keep the entry clearance from
each other: a group too close to one placed before it is held back along its route, as it
would have been slowed behind it, and one held back to its entry waits at the door (is not
placed). All draws come from the Generator passed in."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from handing_sim.core.geometry import Geometry
from handing_sim.pedestrians.flows import FlowConfig, GroupArrival, arrival_times, draw_group
from handing_sim.pedestrians.percept import GiverAppearance

# m: the clearance the crowd keeps at an entry (two body radii and a gap); a drawn person keeps
# it from the others, and this much from walls and boxes.
CLEARANCE = 0.6
BODY_CLEARANCE = 0.3
# m: the path is checked for leaving the floor at this spacing; a held-back group steps back by it.
PATH_STEP = 0.1
# m: the crowd removes a person this far beyond the walkable floor's edge (crowd._despawn).
LEAVE_MARGIN = -0.2


@dataclass(frozen=True)
class WalkedPast:
    """What people placed mid-walk have seen on the way (`Crowd.enter_walking`): the giver as
    it stood (`giver`: a robot standing at home through the warm-up) from time `since` (the
    warm-up's first 10 Hz step) to `now` (when they are placed)."""

    giver: GiverAppearance
    since: float
    now: float


@dataclass(frozen=True)
class WalkingGroup:
    """A group on its route: as it arrived (`group.t` its arrival time; only the members still
    present), and where its members are now."""

    group: GroupArrival
    xy: np.ndarray  # (k, 2) m


def draw_walking(
    flow: FlowConfig,
    geometry: Geometry,
    rate: float,
    t: float,
    window_s: float,
    rng: np.random.Generator,
    spacing: float,
    goal_radius: float,
    capacity: int,
) -> list[WalkingGroup]:
    """The groups on their routes at time `t` in a hall in use for `window_s` seconds with
    `rate` arrival events per second, oldest first, at most `capacity` people. `spacing`: a
    pair's distance (m); `goal_radius`: a person this close to its goal point has left (m)."""
    times = arrival_times(rate, t - window_s, t, rng)
    arrivals = [draw_group(flow, geometry, float(ta), rng, spacing=spacing) for ta in times]
    placed: list[np.ndarray] = []
    out: list[WalkingGroup] = []
    n = 0
    for g in arrivals:  # oldest first: the ones ahead are placed before those behind them
        walked = (t - g.t) * g.traits[0].free_speed  # the members share the group's pace
        members = _still_walking(geometry, g, walked, goal_radius)
        if not members:
            continue
        g = _members(g, members)
        xy = _held_back(geometry, g, walked, placed)
        if xy is None or n + len(members) > capacity:
            continue  # waiting at the door
        placed.extend(xy)
        n += len(members)
        out.append(WalkingGroup(g, xy))
    return out


def route_point(g: GroupArrival, k: int, walked: float | np.ndarray) -> np.ndarray:
    """Member `k` of `g` after walking `walked` m (a number, or an array of them: one row
    each) from its entry point straight towards its goal point."""
    d = g.goals[k] - g.starts[k]
    length = float(np.hypot(*d))
    s = np.minimum(np.asarray(walked, dtype=float), length) / max(length, 1e-9)
    return g.starts[k] + s[..., None] * d


def _still_walking(
    geometry: Geometry, g: GroupArrival, walked: float, goal_radius: float
) -> list[int]:
    """The members of `g` that have neither left the walkable floor on the way nor arrived."""
    keep = []
    for k in range(len(g.traits)):
        path = route_point(g, k, np.append(np.arange(0.0, walked, PATH_STEP), walked))
        on_floor = bool(geometry.walkable(path, LEAVE_MARGIN).all())
        if on_floor and float(np.hypot(*(path[-1] - g.goals[k]))) > goal_radius:
            keep.append(k)
    return keep


def _members(g: GroupArrival, keep: list[int]) -> GroupArrival:
    if len(keep) == len(g.traits):
        return g
    return replace(
        g,
        starts=g.starts[keep],
        goals=g.goals[keep],
        traits=tuple(g.traits[k] for k in keep),
    )


def _held_back(
    geometry: Geometry, g: GroupArrival, walked: float, placed: list[np.ndarray]
) -> np.ndarray | None:
    """Where the members of `g` stand: `walked` m along their routes, or as far as the people
    ahead (`placed`) leave room; None if that is not past the entry."""
    others = np.array(placed).reshape(-1, 2)
    while walked >= 0.0:
        xy = np.array(
            [_beside_boxes(geometry, route_point(g, k, walked)) for k in range(len(g.traits))]
        )
        gaps = np.linalg.norm(xy[:, None, :] - others[None, :, :], axis=2)
        # A pair on routes that draw together stands where it is still apart (nearer its
        # entry, where it walked in side by side at its spacing).
        inside = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2) + np.eye(len(xy)) * 9
        if bool((gaps >= CLEARANCE).all()) and bool((inside >= CLEARANCE).all()):
            return xy
        walked -= PATH_STEP
    return None


def _beside_boxes(geometry: Geometry, xy: np.ndarray) -> np.ndarray:
    """`xy`, or the nearest point BODY_CLEARANCE m outside a static box it falls in (a walker
    held up by a barrier slides along it)."""
    for box in geometry.obstacles:
        c, half = np.asarray(box.center, float), np.asarray(box.half_size, float) + BODY_CLEARANCE
        rel = xy - c
        if bool((np.abs(rel) < half).all()):
            axis = int(np.argmin(half - np.abs(rel)))
            xy = xy.copy()
            xy[axis] = c[axis] + (half[axis] if rel[axis] >= 0 else -half[axis])
    return xy
