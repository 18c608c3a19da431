"""The reaction coder: labels the target pedestrian of a trial into one of the six categories of
the paper's section V-C from what a video shows: the target's and the robot's trajectories, the
robot's arm, and whether the flyer moved to the target's hand. It never reads the pedestrian
model (an import-linter contract forbids it), so its agreement with the model's own decision log
(Cohen's kappa) measures how well observable behaviour reveals the decisions, as for the paper's
human coders.

Thresholds are fixed from the category definitions and body dimensions, each with its reason
below; they are never tuned to move a condition's numbers."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from handing_sim.core.reactions import Reaction

# "Stopped": walking speed under 0.2 m/s (a sixth of a slow 1.2 m/s walk, above the ~0.05 m/s
# jitter that 33 ms tracking noise leaves after smoothing) held for at least 0.5 s (a walking
# person's single stance phase is ~0.4 s, so a slower moment inside one step does not count).
STOP_SPEED = 0.2  # m/s
STOP_DWELL = 0.5  # s
# Speed from positions smoothed over 0.3 s: about one step, what a coder sees frame to frame.
SPEED_WINDOW = 0.3  # s
# "Changed direction to avoid": a lateral shift of the path away from the robot of 0.3 m,
# about two thirds of a shoulder width (AIST anthropometric data: ~0.40 m for Japanese men) and
# three times the natural lateral sway of walking (~0.05 m peak to peak), so visible on video.
AVOID_SHIFT = 0.3  # m
# "Turned back": after an avoiding shift (or passing), the person came back toward the robot by
# at least a step length (~0.25 m is half a typical 0.7 m step: clearly deliberate), or turned
# their walking direction by more than 100 deg (a reversal, not a swerve).
RETURN_SHIFT = 0.25  # m
REVERSAL = np.radians(100.0)
# Walking direction is judged over half a second (about one step) and only where the person
# covered at least 0.15 m in it (0.3 m/s, the slowest walk): a shuffle or a small step back
# while giving way is not a change of walking direction.
TURN_WINDOW = 0.5  # s
TURN_MIN_STEP = 0.15  # m
# Observing means stopping where the robot is the obvious focus: within 5 m, inside the close
# phase of Hall's public distance (3.7-7.6 m; Hall 1966, The Hidden Dimension), at which one
# person is still watched as an individual.
OBSERVE_RANGE = 5.0  # m
# "Stopped in front of the robot" (stopped and received): the stop came within 3.6 m of the
# robot, the outer limit of Hall's social distance (12 ft; Hall 1966), the range at which people
# stand to deal with someone; a stop farther away was not made in front of the robot.
FRONT_RANGE = 3.6  # m
# "When it extended arm" (turned back) and "when the robot ... handed the flyer" (stopped and
# observed): the arm counts as extending once it has moved a tenth of the way out (about 6 cm of
# hand travel on a 0.6 m arm, the first frame a coder sees it move).
ARM_VISIBLE = 0.1
# "Without changing ... speed" (passed by): a change of speed is a fall of the smoothed speed
# below 80% of the person's own speed in the baseline window, held for STOP_DWELL. A fifth of
# the speed is several times what steady walking varies by from stride to stride (stride-time
# coefficient of variation usually below 3% in healthy adults; Beauchet et al. 2009, J
# NeuroEng Rehabil 6:32) and several times the tracking jitter left after smoothing (~0.05 m/s
# of a 1.2 m/s walk). docs/paper_readings.md says which category a trajectory gets that fits
# no definition cleanly; a slowed non-receiver is one.
SPEED_CHANGE = 0.2
# The coder looks at the approach from when the robot picked the target, and judges the walking
# line from the first half second of that window (about one step): before the person could
# react to an offer, and before most of a detour begun on seeing the robot bends the line. A
# person who notices the robot may start to give way within the first second, so a line judged
# over a whole second already leans into the detour and hides part of its shift.
BASELINE_WINDOW = 0.5  # s
# After walking past the robot, one more second of path is judged (a step or two).
PASS_MARGIN = 1.0  # s
# A stop counts toward "stopped and received" when it ended within 3 s before the handover.
STOP_BEFORE_HANDOVER = 3.0  # s


@dataclass(frozen=True)
class Observation:
    """What a video of one trial shows, sampled regularly (10 Hz in trials).

    target_xy is NaN where the target is out of view (not yet in, or gone from, the hall)."""

    t: np.ndarray  # (T,) s
    target_xy: np.ndarray  # (T, 2) m
    robot_xy: np.ndarray  # (T, 2) m
    arm_extension: np.ndarray  # (T,) 0..1
    t_start: float  # s, when the robot started gazing at the target
    t_handover: float | None  # s, the flyer moved to the target's hand (None: never)


@dataclass(frozen=True)
class Coding:
    reaction: Reaction
    stopped: bool
    avoid_shift_m: float  # largest lateral shift away from the robot
    return_shift_m: float  # largest come-back toward the robot after that shift
    turn_rad: float  # largest change of walking direction
    # largest fall of the smoothed speed below the baseline speed, as a share of it (0..1)
    slowdown: float = 0.0
    # whether the trajectory meets every quantity of its category's definition; False: it fits
    # no definition cleanly and has the nearest category (docs/paper_readings.md)
    fits: bool = True


def _frame_dt(t: np.ndarray) -> float:
    """The video's frame interval (s)."""
    return float(np.median(np.diff(t))) if len(t) > 1 else 0.1


def _speed(t: np.ndarray, xy: np.ndarray) -> np.ndarray:
    k = max(1, round(SPEED_WINDOW / _frame_dt(t)))
    v = np.full(len(t), np.nan)
    if len(t) > k:
        d = np.linalg.norm(xy[k:] - xy[:-k], axis=1) / (t[k:] - t[:-k])
        v[k // 2 : k // 2 + len(d)] = d
    return v


def _stop_intervals(t: np.ndarray, speed: np.ndarray) -> list[tuple[float, float]]:
    slow = np.nan_to_num(speed, nan=np.inf) < STOP_SPEED
    out, start = [], None
    for i, s in enumerate(slow):
        if s and start is None:
            start = i
        if (not s or i == len(slow) - 1) and start is not None:
            end = i if s else i - 1
            if t[end] - t[start] >= STOP_DWELL:
                out.append((float(t[start]), float(t[end])))
            start = None
    return out


def _held(t: np.ndarray, mask: np.ndarray, dwell: float) -> bool:
    """Whether `mask` holds over a run of samples spanning at least `dwell` s."""
    start = None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        if not m:
            start = None
        elif t[i] - t[start] >= dwell - 1e-9:
            return True
    return False


def code(obs: Observation) -> Coding:
    """Label the target's reaction from the observation (the rules are in this module's
    constants)."""
    sel = (obs.t >= obs.t_start) & np.isfinite(obs.target_xy[:, 0])
    t, xy, rxy = obs.t[sel], obs.target_xy[sel], obs.robot_xy[sel]
    received = obs.t_handover is not None
    if len(t) < 3:
        return Coding(Reaction.KEPT_WALKING if received else Reaction.PASSED_BY, False, 0, 0, 0)
    speed = _speed(t, xy)
    stops = _stop_intervals(t, speed)

    base = t <= t[0] + BASELINE_WINDOW
    heading = xy[base][-1] - xy[base][0]
    if np.linalg.norm(heading) < 0.1:  # standing at the start: use the overall direction
        heading = xy[-1] - xy[0]
    norm = float(np.linalg.norm(heading))
    u = heading / norm if norm > 1e-9 else np.array([1.0, 0.0])
    normal = np.array([-u[1], u[0]])
    # Signed lateral offset from the walking line, positive away from the robot: "away" is
    # the side of the robot the person is on at that moment, so going round the robot on its
    # far side counts as avoiding it, and a robot that crosses the line changes what "away"
    # means, as it would for a coder watching the video.
    offset = (xy - xy[0]) @ normal
    robot_offset = (rxy - xy[0]) @ normal
    person_side = np.sign(offset - robot_offset)
    person_side[person_side == 0] = 1.0
    lateral = person_side * offset
    # Judge the path up to the handover, or until the target has walked past the robot (plus
    # one second to see the step after passing): a turn toward a goal far beyond the robot is
    # not a reaction to it.
    ahead = ((rxy - xy) @ u) > 0
    passed = np.flatnonzero(~ahead & (t > t[0]))
    end = len(t)
    if passed.size:
        end = int(np.searchsorted(t, t[passed[0]] + PASS_MARGIN)) + 1
    if obs.t_handover is not None:
        end = min(end, int(np.searchsorted(t, obs.t_handover)) + 1)
    lat = lateral[:end]
    avoid_shift = float(lat.max(initial=0.0))
    lag = max(1, round(TURN_WINDOW / _frame_dt(t)))
    path = xy[:end]
    steps = path[lag:] - path[:-lag] if len(path) > lag else np.empty((0, 2))
    moving = np.linalg.norm(steps, axis=1) >= TURN_MIN_STEP
    turns = np.zeros(len(steps))
    if moving.any():
        dirs = steps[moving] / np.linalg.norm(steps[moving], axis=1, keepdims=True)
        turns[moving] = np.arccos(np.clip(dirs @ u, -1.0, 1.0))
    turn = float(turns.max(initial=0.0))
    # A reversal that avoids the robot takes the person away from it; one toward it (a taker
    # who walked past the flyer and turns round for it) is not avoiding.
    # (A path no longer than the lag has no steps, and these slices are empty with them.)
    away = np.einsum("ij,ij->i", steps, path[:-lag] - rxy[:end][:-lag]) > 0.0
    turn_away = float(turns[away].max(initial=0.0))

    # The arm as the video shows it: when it started extending (None: it never did).
    arm = obs.arm_extension[sel]
    extending = np.flatnonzero(arm >= ARM_VISIBLE)
    i_arm = int(extending[0]) if extending.size else None
    # "Turned back to the robot when it extended arm": the come-back toward the robot walked
    # from the arm's start on (from the highest lateral shift since then, the position at the
    # start included), or a reversal seen from then on.
    if i_arm is not None and i_arm < len(lat):
        since = lat[i_arm:]
        return_after_arm = float((np.maximum.accumulate(since) - since).max(initial=0.0))
        # a step window ending after the arm started (step j spans samples j .. j + lag)
        reversal_after_arm = float(turns[max(i_arm - lag, 0) :].max(initial=0.0))
    else:
        return_after_arm, reversal_after_arm = 0.0, 0.0
    # Speed against the person's own speed in the baseline window ("without changing ...
    # speed"), over the judged path.
    base_speed = float(np.nanmedian(speed[base])) if np.isfinite(speed[base]).any() else np.nan
    judged = np.nan_to_num(speed[:end], nan=base_speed)
    slowdown = 0.0
    if np.isfinite(base_speed) and base_speed > STOP_SPEED:
        slowdown = float(np.clip(1.0 - judged.min(initial=base_speed) / base_speed, 0.0, 1.0))
    slowed = bool(
        np.isfinite(base_speed)
        and base_speed > STOP_SPEED
        and _held(t[:end], judged < (1.0 - SPEED_CHANGE) * base_speed, STOP_DWELL)
    )

    fits = True
    if received:
        if (avoid_shift >= AVOID_SHIFT and return_after_arm >= RETURN_SHIFT) or (
            reversal_after_arm > REVERSAL
        ):
            reaction = Reaction.TURNED_BACK
        elif any(
            s1 >= obs.t_handover - STOP_BEFORE_HANDOVER
            and s0 <= obs.t_handover
            and _min_distance(t, xy, rxy, s0, s1) <= FRONT_RANGE
            for s0, s1 in stops
        ):
            reaction = Reaction.STOPPED_AND_RECEIVED
        else:
            # Received on the move. A stop before it (not a wait for the flyer in front of the
            # robot) is outside "did not stop their motion": kept walking, not cleanly.
            reaction = Reaction.KEPT_WALKING
            fits = not any(s0 <= obs.t_handover for s0, _ in stops)
        stopped = bool(stops)
    else:
        near_stops = [
            (s0, s1) for s0, s1 in stops if _min_distance(t, xy, rxy, s0, s1) <= OBSERVE_RANGE
        ]
        stopped = bool(near_stops)
        # A visible move out of the robot's way is avoiding, even with a halt while giving way;
        # a stop without it is stopping to look.
        if avoid_shift >= AVOID_SHIFT or turn_away > REVERSAL:
            reaction = Reaction.AVOIDED
        elif stopped:
            reaction = Reaction.STOPPED_AND_OBSERVED
            # "when the robot approached and handed the flyer, they did not receive it": an
            # offer the robot never made leaves the stop to look, not cleanly.
            fits = i_arm is not None
        else:
            # Passed by "without changing their moving direction and speed": a slowing short of
            # a stop fits no category cleanly and stays passed by (docs/paper_readings.md).
            reaction = Reaction.PASSED_BY
            fits = not slowed
    return Coding(reaction, stopped, avoid_shift, return_after_arm, turn, slowdown, fits)


def _min_distance(t: np.ndarray, xy: np.ndarray, rxy: np.ndarray, s0: float, s1: float) -> float:
    """Closest the person came to the robot during the stop [s0, s1] (inf: no samples)."""
    mid = (t >= s0) & (t <= s1)
    dist = np.linalg.norm(xy[mid] - rxy[mid], axis=1)
    return float(dist.min()) if dist.size else float("inf")


def measures(result: Coding) -> dict[str, Any]:
    """What a record keeps of a coding (its `coder` field, docs/records.md)."""
    return {
        "avoid_shift_m": round(result.avoid_shift_m, 3),
        "return_shift_m": round(result.return_shift_m, 3),
        "turn_deg": round(math.degrees(result.turn_rad), 1),
        "stopped": result.stopped,
        "slowdown": round(result.slowdown, 3),
        "fits": result.fits,
    }
