"""What a pedestrian can perceive of the giver (robot or person).

`GiverAppearance` is what anyone could see or hear of the giver at time t; the simulation builds
it from the physical state and the utterance events only (handing_sim.sim.appearance), never
from a controller. A
pedestrian turns it into a `Percept`: continuous physical quantities with units, computed only
while the giver is inside its visual field and range. Nothing here names a condition, a
controller or a strategy."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from handing_sim.core.frozen import quick_init
from handing_sim.core.vecmath import norm
from handing_sim.pedestrians.params import BodyParams, ObstructionParams, PerceptionParams


class _once:
    """`functools.cached_property` without its lock (Python 3.11 takes one on every first read,
    several microseconds, and a giver's appearance is new at every 10 Hz step): the value is
    computed at the first read and stored in the instance's __dict__, which later reads find
    first (a non-data descriptor), as cached_property does."""

    def __init__(self, func: Callable[[Any], Any]) -> None:
        self.func, self.name, self.__doc__ = func, func.__name__, func.__doc__

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, objtype: type | None = None) -> Any:
        if obj is None:
            return self
        value = obj.__dict__[self.name] = self.func(obj)
        return value


@quick_init
@dataclass(frozen=True)
class GiverAppearance:
    """What any person could see or hear of the giver at time `t` (hall frame, m, m/s)."""

    t: float
    position: np.ndarray  # (2,)
    velocity: np.ndarray  # (2,)
    yaw: float  # rad, facing direction of the body
    radius: float  # m
    head_position: np.ndarray  # (3,)
    gaze_direction: np.ndarray  # (3,) unit vector where the head points
    hand_position: np.ndarray  # (3,)
    flyer_position: np.ndarray  # (3,)
    flyer_in_hand: bool  # the giver still holds a flyer
    hand_forward_m: float  # how far the flyer is ahead of the giver's vertical axis
    please_times: tuple[float, ...]  # utterance times so far, s
    is_robot: bool  # an embodiment fact anyone sees, not the experimental condition

    # What every onlooker reads off the giver the same way, computed once per appearance.
    @_once
    def speed(self) -> float:
        """The giver's walking speed, m/s (np.hypot of the two floats, as of the array's two
        elements: the same C library call)."""
        vx, vy = self.velocity.tolist()
        return float(np.hypot(vx, vy))

    @_once
    def gaze_norm(self) -> float:
        """Length of `gaze_direction` (1 up to rounding)."""
        return norm(self.gaze_direction)


@dataclass(frozen=True)
class Body:
    """A person's body dimensions from stature (Drillis & Contini ratios)."""

    height: float  # m
    radius: float  # m, for collision avoidance
    shoulder_half: float  # m, lateral offset of each shoulder from the body axis
    shoulder_height: float  # m
    arm_length: float  # m, shoulder to the middle of the hand
    reach: float  # m, comfortable reach from the shoulder
    wrist_height: float  # m, hand hanging at rest
    eye_height: float  # m
    comfortable_height: float  # m, 0.632 H (Shi et al. 2013)

    @classmethod
    def from_height(cls, height: float, p: BodyParams) -> Body:
        arm = (p.upper_arm.value + p.forearm.value + p.hand.value / 2) * height
        return cls(
            height=height,
            radius=p.body_radius.value * height,
            shoulder_half=p.shoulder_breadth.value * height / 2,
            shoulder_height=p.shoulder_height.value * height,
            arm_length=arm,
            reach=p.comfortable_reach.value * arm,
            wrist_height=p.wrist_height.value * height,
            # Drillis & Contini 1966: eye height 0.936 H.
            eye_height=0.936 * height,
            comfortable_height=p.comfortable_height.value * height,
        )

    def horizontal_reach(self, z: float) -> float:
        """Comfortable horizontal reach (m) from the shoulder to a point at height `z`."""
        dz = z - self.shoulder_height
        return math.sqrt(max(0.0, self.reach**2 - dz**2))


@quick_init
@dataclass(frozen=True)
class Percept:
    """One pedestrian's perception of the giver at time `t` (only when in view and range).

    "Path" is the pedestrian's current walking direction; lateral offsets are positive to its
    left; "closest approach" assumes both keep their current velocities."""

    t: float
    distance_m: float  # centre to centre
    bearing_rad: float  # |angle| between my walking direction and the giver, [0, pi]
    my_speed_mps: float
    giver_speed_mps: float
    closing_speed_mps: float  # rate at which the distance shrinks (negative: receding)
    giver_approach_mps: float  # the giver's own speed toward me
    time_to_reach_s: float  # distance / my walking speed
    gaze_angle_rad: float  # angle between the giver's gaze and the line to my eyes
    closest_approach_m: float
    closest_approach_s: float  # in [0, horizon]
    giver_ahead_m: float  # giver's centre along my path now (negative: behind me)
    giver_lateral_m: float  # giver's centre off my path at closest approach
    flyer_ahead_m: float  # flyer along my path now
    flyer_lateral_m: float  # flyer off my path at closest approach
    flyer_height_m: float  # above the floor
    flyer_height_rel_m: float  # flyer height minus my comfortable height 0.632 H
    flyer_distance_m: float  # 3-D distance from my nearer shoulder to the flyer now
    arm_forward_m: float  # how far the giver's hand is held out
    flyer_offered: bool  # the giver holds a flyer
    since_please_s: float  # time since I last heard "Please" (inf: never)
    giver_radius_m: float
    giver_is_robot: bool

    def at(self, t: float) -> Percept:
        """This percept as of time `t`: `dataclasses.replace(self, t=t)` without its work per
        field (a percept's __dict__ holds its fields and nothing else)."""
        percept = object.__new__(Percept)
        values = percept.__dict__
        values.update(self.__dict__)
        values["t"] = t
        return percept


def heading_of(
    velocity: np.ndarray, yaw: float, min_speed: float = 0.2, speed: float | None = None
) -> np.ndarray:
    """Unit walking direction: from the velocity when moving, else from the facing yaw.
    `speed`: the velocity's length, when the caller has it already."""
    if speed is None:
        speed = float(np.hypot(velocity[0], velocity[1]))
    if speed >= min_speed:
        return np.asarray(velocity, dtype=float) / speed
    return np.array([math.cos(yaw), math.sin(yaw)])


def hear(
    t_prev: float, t: float, xy: np.ndarray, giver: GiverAppearance, earshot: float
) -> float | None:
    """Latest utterance in (t_prev, t] said within earshot of `xy`, or None."""
    heard = [p for p in giver.please_times if t_prev < p <= t]
    if not heard or float(np.hypot(*(giver.position - xy))) > earshot:
        return None
    return max(heard)


def perceive(
    t: float,
    xy: np.ndarray,
    velocity: np.ndarray,
    yaw: float,
    body: Body,
    walk_speed: float,
    last_please: float | None,
    giver: GiverAppearance,
    perception: PerceptionParams,
    obstruction: ObstructionParams,
) -> Percept | None:
    """The percept of a person at `xy`, or None when the giver is out of view or range."""
    r = giver.position - xy
    distance = float(np.hypot(r[0], r[1]))
    my_speed = float(np.hypot(velocity[0], velocity[1]))
    u = heading_of(velocity, yaw, speed=my_speed)
    n = np.array([-u[1], u[0]])
    cos_b = float(np.dot(r, u)) / distance if distance > 1e-9 else 1.0
    bearing = math.acos(max(-1.0, min(1.0, cos_b)))
    if distance > perception.view_range.value or bearing > perception.fov_half_angle.value:
        return None
    w = giver.velocity - velocity
    ww = float(np.dot(w, w))
    horizon = obstruction.horizon.value
    t_star = 0.0 if ww < 1e-9 else min(max(-float(np.dot(r, w)) / ww, 0.0), horizon)
    rel = r + w * t_star
    eye = np.array([xy[0], xy[1], body.eye_height])
    to_me = eye - giver.head_position
    g = giver.gaze_direction
    denom = norm(to_me) * giver.gaze_norm
    gaze_angle = (
        math.acos(max(-1.0, min(1.0, float(np.dot(to_me, g)) / denom))) if denom else math.pi
    )
    f_now = giver.flyer_position[:2] - xy
    f_rel = f_now + w * t_star
    side = 1.0 if float(np.dot(f_now, n)) >= 0 else -1.0
    shoulder = np.array(
        [
            xy[0] + side * n[0] * body.shoulder_half,
            xy[1] + side * n[1] * body.shoulder_half,
            body.shoulder_height,
        ]
    )
    since = math.inf if last_please is None else t - last_please
    return Percept(
        t=t,
        distance_m=distance,
        bearing_rad=bearing,
        my_speed_mps=my_speed,
        giver_speed_mps=giver.speed,
        closing_speed_mps=-float(np.dot(r, w)) / distance if distance > 1e-9 else 0.0,
        giver_approach_mps=-float(np.dot(r, giver.velocity)) / distance if distance > 1e-9 else 0.0,
        time_to_reach_s=distance / max(walk_speed, 1e-3),
        gaze_angle_rad=gaze_angle,
        closest_approach_m=float(np.hypot(rel[0], rel[1])),
        closest_approach_s=t_star,
        giver_ahead_m=float(np.dot(r, u)),
        giver_lateral_m=float(np.dot(rel, n)),
        flyer_ahead_m=float(np.dot(f_now, u)),
        flyer_lateral_m=float(np.dot(f_rel, n)),
        flyer_height_m=float(giver.flyer_position[2]),
        flyer_height_rel_m=float(giver.flyer_position[2]) - body.comfortable_height,
        flyer_distance_m=norm(giver.flyer_position - shoulder),
        arm_forward_m=float(giver.hand_forward_m),
        flyer_offered=bool(giver.flyer_in_hand),
        since_please_s=since,
        giver_radius_m=float(giver.radius),
        giver_is_robot=bool(giver.is_robot),
    )


def headings_of(
    velocity: np.ndarray, yaw: np.ndarray, speed: np.ndarray, min_speed: float = 0.2
) -> np.ndarray:
    """`heading_of` for every row: (n, 2) unit walking directions from the velocities (n, 2)
    of length `speed` (n,) where at least `min_speed`, else from the facing `yaw` (n,)."""
    moving = speed >= min_speed
    if moving.all():  # nobody's facing is read (the same quotients as below)
        return velocity / speed[:, None]
    facing = np.array([np.cos(yaw), np.sin(yaw)]).T.copy()  # as np.stack(axis=1), C order
    return np.where(moving[:, None], velocity / np.where(moving, speed, 1.0)[:, None], facing)


def perceive_all(
    t: float,
    xy: np.ndarray,
    velocity: np.ndarray,
    yaw: list[float],
    bodies: list[Body],
    walk_speed: list[float],
    last_please: list[float | None],
    giver: GiverAppearance,
    perception: PerceptionParams,
    obstruction: ObstructionParams,
    wanted: list[bool] | None = None,
) -> list[Percept | None]:
    """`perceive` for everyone at once: the percepts of the people at `xy` (n, 2) moving at
    `velocity` (n, 2) and facing `yaw`, with their `bodies`, free speeds `walk_speed` and the
    times they last heard "Please" (None where `wanted` is False, or out of view or range).

    The same operations as `perceive` in the same order, so the same floats: the lengths
    through one `np.hypot` call for all rows (the C library's, which `math.hypot` is not), the
    rest in plain floats (elementwise + - * / and sqrt are IEEE-exact, `math.acos`, `cos` and
    `sin` are the C library's as numpy's are, and a 2- or 3-vector dot is the left-to-right
    sum). With a few people in the hall, plain floats cost a tenth of numpy's per-call
    overhead on such short arrays."""
    n = len(xy)
    r = giver.position - xy
    both = np.concatenate([r, velocity])
    lengths = np.hypot(both[:, 0], both[:, 1]).tolist()
    view_range, fov = perception.view_range.value, perception.fov_half_angle.value
    horizon = obstruction.horizon.value
    gvx, gvy = giver.velocity.tolist()
    hx, hy, hz = giver.head_position.tolist()
    gx, gy, gz = giver.gaze_direction.tolist()
    fx, fy, fz = giver.flyer_position.tolist()
    gaze_norm = giver.gaze_norm
    # What every onlooker reads of the giver the same way.
    giver_speed, arm_forward = giver.speed, float(giver.hand_forward_m)
    offered, giver_radius = bool(giver.flyer_in_hand), float(giver.radius)
    is_robot = bool(giver.is_robot)
    rows = []
    rel: list[tuple[float, float]] = []
    for k, ((x, y), (rx, ry), (vx, vy)) in enumerate(
        zip(xy.tolist(), r.tolist(), velocity.tolist(), strict=True)
    ):
        if wanted is not None and not wanted[k]:
            continue
        distance, my_speed = lengths[k], lengths[n + k]
        if distance > view_range:  # out of range whatever the bearing (tested first: cheaper)
            continue
        if my_speed >= 0.2:  # heading_of
            ux, uy = vx / my_speed, vy / my_speed
        else:
            ux, uy = math.cos(yaw[k]), math.sin(yaw[k])
        nx, ny = -uy, ux
        r_u = rx * ux + ry * uy
        cos_b = r_u / distance if distance > 1e-9 else 1.0
        bearing = math.acos(max(-1.0, min(1.0, cos_b)))
        if bearing > fov:
            continue
        wx, wy = gvx - vx, gvy - vy
        ww = wx * wx + wy * wy
        r_w = rx * wx + ry * wy
        t_star = 0.0 if ww < 1e-9 else min(max(-r_w / ww, 0.0), horizon)
        relx, rely = rx + wx * t_star, ry + wy * t_star
        body = bodies[k]
        mx, my, mz = x - hx, y - hy, body.eye_height - hz
        denom = math.sqrt((mx * mx + my * my) + mz * mz) * gaze_norm
        gaze_angle = (
            math.acos(max(-1.0, min(1.0, ((mx * gx + my * gy) + mz * gz) / denom)))
            if denom
            else math.pi
        )
        f_nowx, f_nowy = fx - x, fy - y
        f_relx, f_rely = f_nowx + wx * t_star, f_nowy + wy * t_star
        side = 1.0 if f_nowx * nx + f_nowy * ny >= 0 else -1.0
        dx = fx - (x + side * nx * body.shoulder_half)
        dy = fy - (y + side * ny * body.shoulder_half)
        dz = fz - body.shoulder_height
        heard = last_please[k]
        # Percept's fields in their order, around closest_approach_m (filled in below).
        rows.append(
            (
                k,
                (
                    distance,
                    bearing,
                    my_speed,
                    giver_speed,
                    -r_w / distance if distance > 1e-9 else 0.0,  # closing_speed_mps
                    -(rx * gvx + ry * gvy) / distance if distance > 1e-9 else 0.0,  # approach
                    distance / max(walk_speed[k], 1e-3),  # time_to_reach_s
                    gaze_angle,
                ),
                (
                    t_star,
                    r_u,  # giver_ahead_m
                    relx * nx + rely * ny,  # giver_lateral_m
                    f_nowx * ux + f_nowy * uy,  # flyer_ahead_m
                    f_relx * nx + f_rely * ny,  # flyer_lateral_m
                    fz,
                    fz - body.comfortable_height,
                    math.sqrt((dx * dx + dy * dy) + dz * dz),  # flyer_distance_m
                    arm_forward,
                    offered,
                    math.inf if heard is None else t - heard,  # since_please_s
                    giver_radius,
                    is_robot,
                ),
            )
        )
        rel.append((relx, rely))
    out: list[Percept | None] = [None] * n
    if not rows:
        return out
    closest = np.hypot(*np.array(rel).T).tolist()
    for (k, before, after), c in zip(rows, closest, strict=True):
        out[k] = Percept(t, *before, c, *after)
    return out


# The columns of `PerceptTable.rows`: the fields of `Percept` that differ from one onlooker
# to the next, in the order of `Percept`'s fields.
ROW_FIELDS = (
    "distance_m",
    "bearing_rad",
    "my_speed_mps",
    "closing_speed_mps",
    "giver_approach_mps",
    "time_to_reach_s",
    "gaze_angle_rad",
    "closest_approach_m",
    "closest_approach_s",
    "giver_ahead_m",
    "giver_lateral_m",
    "flyer_ahead_m",
    "flyer_lateral_m",
    "flyer_height_rel_m",
    "flyer_distance_m",
    "since_please_s",
)
_COLUMN = {name: k for k, name in enumerate(ROW_FIELDS)}


@dataclass(frozen=True, eq=False)
class PerceptTable:
    """The percepts of the people `who` (indices into the crowd's arrays, those with the
    giver in view and range) as a struct of arrays: `rows` (m, 16) holds the fields that differ
    from one onlooker to the next (`ROW_FIELDS`), the rest are the giver's, the same for all.
    A mechanism over arrays reads a field as a column (`column`); `percepts` builds the
    `Percept`s of the rows wanted, the same values as `perceive_all`'s."""

    t: float
    who: np.ndarray  # (m,) int
    rows: np.ndarray  # (m, 16)
    giver_speed_mps: float
    flyer_height_m: float
    arm_forward_m: float
    flyer_offered: bool
    giver_radius_m: float
    giver_is_robot: bool

    def __len__(self) -> int:
        return len(self.who)

    def column(self, name: str) -> np.ndarray:
        """The field `name` (one of ROW_FIELDS) of every row."""
        return self.rows[:, _COLUMN[name]]

    def percepts(self, n: int, skip: np.ndarray | None = None) -> list[Percept | None]:
        """Everyone's percept (n people): None for those out of view and range, and for the
        rows of `who` that `skip` (m,) marks."""
        out: list[Percept | None] = [None] * n
        if not len(self.who):
            return out
        who, rows = self.who, self.rows
        if skip is not None:
            keep = ~skip
            who, rows = who[keep], rows[keep]
        t, giver_speed, fz = self.t, self.giver_speed_mps, self.flyer_height_m
        arm_forward, offered = self.arm_forward_m, self.flyer_offered
        giver_radius, is_robot = self.giver_radius_m, self.giver_is_robot
        for k, (d, b, ms, cl, ap, ttr, ga, c, ts, ru, lat, fa, fl, fzc, fd, since) in zip(
            who.tolist(), rows.tolist(), strict=True
        ):
            out[k] = Percept(
                t,
                d,
                b,
                ms,
                giver_speed,
                cl,
                ap,
                ttr,
                ga,
                c,
                ts,
                ru,
                lat,
                fa,
                fl,
                fz,
                fzc,
                fd,
                arm_forward,
                offered,
                since,
                giver_radius,
                is_robot,
            )
        return out


def body_columns(bodies: list[Body]) -> np.ndarray:
    """What `perceive_table_compiled` reads of each body (n, 4): eye height, shoulder
    half-breadth, shoulder height, comfortable height."""
    return np.array(
        [(b.eye_height, b.shoulder_half, b.shoulder_height, b.comfortable_height) for b in bodies],
        dtype=float,
    ).reshape(len(bodies), 4)


def perceive_table_compiled(
    t: float,
    xy: np.ndarray,
    velocity: np.ndarray,
    yaw: list[float] | np.ndarray,
    bodies: list[Body] | np.ndarray,
    walk_speed: list[float] | np.ndarray,
    last_please: list[float | None],
    giver: GiverAppearance,
    perception: PerceptionParams,
    obstruction: ObstructionParams,
    wanted: list[bool] | None = None,
) -> PerceptTable:
    """`perceive_all`'s percepts as a table, their arithmetic in one compiled call
    (`percept_compiled.fields`), so the same values: for a crowd on the compiled ORCA, where
    numba is loaded anyway. `bodies` may be given as their `body_columns`, and `yaw` and
    `walk_speed` as arrays."""
    from handing_sim.pedestrians.percept_compiled import fields

    n = len(xy)
    body = bodies if isinstance(bodies, np.ndarray) else body_columns(bodies)
    heard = np.array([math.nan if h is None else h for h in last_please], dtype=float)
    described = np.concatenate(
        [
            giver.position,
            giver.velocity,
            giver.head_position,
            giver.gaze_direction,
            giver.flyer_position,
            [giver.gaze_norm],
        ]
    ).astype(float)
    who, rows = fields(
        float(t),
        np.ascontiguousarray(xy, dtype=float),
        np.ascontiguousarray(velocity, dtype=float),
        np.ascontiguousarray(yaw, dtype=float),
        np.ascontiguousarray(body, dtype=float),
        np.ascontiguousarray(walk_speed, dtype=float),
        heard,
        np.ones(n, dtype=np.bool_) if wanted is None else np.array(wanted, dtype=np.bool_),
        described,
        perception.view_range.value,
        perception.fov_half_angle.value,
        obstruction.horizon.value,
    )
    return PerceptTable(
        float(t),
        np.asarray(who),
        rows,
        giver.speed,
        float(giver.flyer_position[2]),
        float(giver.hand_forward_m),
        bool(giver.flyer_in_hand),
        float(giver.radius),
        bool(giver.is_robot),
    )
