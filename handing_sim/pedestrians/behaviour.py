"""Perception-driven decisions of one pedestrian, as a few documented mechanisms.

Mechanisms (docs/model.md section 5), each a function of a typed `Percept` and its parameters:
  a. noticing: a hazard rate while the giver is in view (`notice_hazard`);
  b. understanding the offer: arm held out and gaze at me or "Please" heard, after a latency
     (`offer_cue`);
  c. lead time: time to reach the giver at the moment the offer is understood;
  d. obstruction: the detour a collision course forces (`forced_detour`);
  e. effort: expected time lost to take the flyer (`take_option`);
  f. decision: take with probability sigmoid(U) (`utility`);
  g. curiosity (robot only): stop at a distance and watch;
  h. acting: the `Intent` handed to the locomotion layer and the hand;
  j. anticipation of crossings with other walkers (handing_sim.pedestrians.anticipation, run by
     the crowd on the preferred velocities, before ORCA);
  k. social influence: stop to look where a group stands and looks (`Mind.look`; the count
     and the hazard are in handing_sim.pedestrians.social).
`Mind` runs them for one person. Nothing here sees a condition, controller or plan: the only
input about the giver is the Percept."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from handing_sim.core.frozen import quick_init
from handing_sim.core.vecmath import norm
from handing_sim.pedestrians.flows import Traits
from handing_sim.pedestrians.log import Decision, DecisionEvent, PersonRecord, TakeMode
from handing_sim.pedestrians.params import (
    DecisionParams,
    EffortParams,
    NoticingParams,
    ObstructionParams,
    PedestrianParams,
    PerceptionParams,
    UnderstandingParams,
)
from handing_sim.pedestrians.percept import Body, Percept, PerceptTable


class Mode(Enum):
    """What the locomotion layer should do for this person."""

    WALK = "walk"  # to the goal at the free speed
    DETOUR = "detour"  # step aside around the giver, then resume
    OBSERVE = "observe"  # stopped, watching the giver
    REACH_WALK = "reach_walk"  # walk on with a lateral drift, reach for the flyer
    STOP_TAKE = "stop_take"  # walk to a stand point in front of the flyer, stop, take
    TURN_BACK = "turn_back"  # turn back to the giver's flyer, stop, take


@quick_init
@dataclass(frozen=True)
class Intent:
    """The mind's request to the body: a motion mode and its geometry."""

    mode: Mode = Mode.WALK
    side: float = 1.0  # +1: giver/flyer on my left (detour to the right), -1: the opposite
    shift_m: float = 0.0  # lateral drift of my path toward +left (REACH_WALK)
    reach: bool = False  # the hand should go for the flyer when it is within reach


@dataclass(frozen=True)
class TakeOption:
    """The cheapest way to take the flyer and its expected time lost (s)."""

    mode: TakeMode
    cost_s: float
    shift_m: float  # lateral drift toward +left for TakeMode.WALK


def sigmoid(x: float) -> float:
    """Logistic function, stable for large |x|."""
    if x >= 0:
        return 1.0 / (1.0 + math.exp(-x))
    e = math.exp(x)
    return e / (1.0 + e)


def gaze_at_me(p: Percept, perception: PerceptionParams) -> bool:
    """The giver's head points at my eyes within the gaze-judgement tolerance."""
    return p.gaze_angle_rad <= perception.gaze_at_me_angle.value


def notice_hazard(p: Percept, noticing: NoticingParams, perception: PerceptionParams) -> float:
    """Mechanism a: hazard (1/s) of noticing the giver in view."""
    h = noticing.base_rate.value
    if gaze_at_me(p, perception):
        h *= noticing.gaze_factor.value
    h *= 1.0 + noticing.approach_gain.value * max(0.0, p.giver_approach_mps)
    if p.giver_is_robot:
        h *= noticing.robot_novelty.value
    return h


def offer_cue(p: Percept, understanding: UnderstandingParams, perception: PerceptionParams) -> bool:
    """Mechanism b: the giver visibly offers a flyer (arm out, and gaze at me or Please heard)."""
    arm_out = p.flyer_offered and p.arm_forward_m >= understanding.arm_forward_min.value
    addressed = gaze_at_me(p, perception) or p.since_please_s <= understanding.please_memory.value
    return arm_out and addressed


def forced_detour(p: Percept, obstruction: ObstructionParams) -> float:
    """Mechanism d: lateral detour (m) needed to pass the giver at a comfortable clearance."""
    if p.giver_ahead_m <= 0.0 or p.closest_approach_s <= 0.0:
        return 0.0
    clearance = p.giver_radius_m + obstruction.personal_space.value
    return max(0.0, clearance - abs(p.giver_lateral_m))


def offer_cues(
    table: PerceptTable, understanding: UnderstandingParams, perception: PerceptionParams
) -> np.ndarray:
    """`offer_cue` for every row of `table` at once (bool, (m,)): the same comparisons."""
    arm_out = table.flyer_offered and table.arm_forward_m >= understanding.arm_forward_min.value
    if not arm_out:
        return np.zeros(len(table), dtype=bool)
    gaze = table.column("gaze_angle_rad") <= perception.gaze_at_me_angle.value
    return gaze | (table.column("since_please_s") <= understanding.please_memory.value)


def forced_detours(table: PerceptTable, obstruction: ObstructionParams) -> np.ndarray:
    """`forced_detour` for every row of `table` at once ((m,) m): the same floats (Python's
    `max(0.0, x)` is x only where x > 0.0)."""
    clearance = table.giver_radius_m + obstruction.personal_space.value
    x = clearance - np.abs(table.column("giver_lateral_m"))
    behind = (table.column("giver_ahead_m") <= 0.0) | (table.column("closest_approach_s") <= 0.0)
    return np.where(behind | ~(x > 0.0), 0.0, x)


def stirs(table: PerceptTable, walking: np.ndarray, params: PedestrianParams) -> np.ndarray:
    """Whether each row's percept would change a calm mind (`Mind.calm`; `walking` (m,): the
    mind walks on, else it detours): an offer cue, or for a walker a forced detour of at least
    `avoid_detour_min` (mechanism d starts a detour), for a detourer the giver behind it (the
    detour ends)."""
    cue = offer_cues(table, params.understanding, params.perception)
    walker = forced_detours(table, params.obstruction) >= params.decision.avoid_detour_min.value
    return cue | np.where(walking, walker, table.column("giver_ahead_m") < 0.0)


def take_option(p: Percept, body: Body, walk_speed: float, effort: EffortParams) -> TakeOption:
    """Mechanism e: the cheapest way to take the flyer and the time it costs (s).

    Walking on costs 2 d / v for a lateral drift d that brings the flyer within comfortable
    reach of the near shoulder while keeping the bodies apart (possible only with enough path
    ahead to drift at a comfortable lateral speed); stopping costs the deceleration
    and acceleration (v / a in all) plus the dwell; turning back adds the walk back and forth."""
    v = max(walk_speed, 0.3)
    stop = v / effort.deceleration.value + effort.dwell.value
    r_h = body.horizontal_reach(p.flyer_height_m)
    if p.flyer_ahead_m < -body.shoulder_half:
        back = max(0.0, p.flyer_distance_m - body.reach)
        return TakeOption(TakeMode.TURN_BACK, stop + effort.turn_time.value + 2 * back / v, 0.0)
    # Work in a frame where the giver passes on my +left side.
    s = (
        1.0
        if (p.giver_lateral_m > 0 or (p.giver_lateral_m == 0 and p.flyer_lateral_m >= 0))
        else -1.0
    )
    c, o = s * p.giver_lateral_m, s * p.flyer_lateral_m
    clear = body.radius + p.giver_radius_m + effort.min_pass.value
    lo = o - body.shoulder_half - r_h
    hi = min(o - body.shoulder_half + r_h, c - clear)
    stop += 2 * max(0.0, abs(o) - body.shoulder_half - r_h) / v
    if r_h > 0 and lo <= hi:
        shift = min(max(0.0, lo), hi)
        walk = 2 * abs(shift) / v
        room = shift == 0.0 or p.flyer_ahead_m >= abs(shift) * v / effort.lateral_speed.value
        if room and walk <= stop:
            return TakeOption(TakeMode.WALK, walk, s * shift)
    return TakeOption(TakeMode.STOP, stop, 0.0)


def utility(
    traits: Traits, lead_time_s: float, effort_s: float, detour_m: float, d: DecisionParams
) -> float:
    """Mechanism f: U = b0 + w - b_lead max(0, T_lead - T0) - b_eff (1 + hurry) E - b_obs d."""
    return (
        d.beta0.value
        + traits.willingness
        - d.beta_lead.value * max(0.0, lead_time_s - d.lead_free.value)
        - d.beta_effort.value * (1.0 + traits.hurry) * effort_s
        - d.beta_obstruct.value * detour_m
    )


_TAKE_MODES = {
    TakeMode.WALK: Mode.REACH_WALK,
    TakeMode.STOP: Mode.STOP_TAKE,
    TakeMode.TURN_BACK: Mode.TURN_BACK,
}


class Mind:
    """One pedestrian's perception-decision state machine.

    Call `update(t, dt, percept)` at the crowd's rate with the current Percept (None when the
    giver is out of view); it returns the Intent. The take decision compares sigmoid(U) with a
    uniform number the person draws once, so re-evaluating an unchanged percept never flips the
    decision and a changed one flips it only when U crosses that person's threshold."""

    def __init__(
        self,
        record: PersonRecord,
        traits: Traits,
        body: Body,
        params: PedestrianParams,
        rng: np.random.Generator,
    ) -> None:
        self.record, self.traits, self.body, self.params, self.rng = (
            record,
            traits,
            body,
            params,
            rng,
        )
        self.u_take = float(rng.random())
        self.wants_watch: bool | None = None
        self.last_please: float | None = None
        self.intent = Intent()
        self.holding = False
        self._cue_since: float | None = None
        self._lead: float | None = None
        self._last_eval: tuple[float, float] | None = None
        self._take_t: float | None = None
        self._withdrawn_since: float | None = None
        self._watch_until: float | None = None
        self._watched = False
        self.look_point: np.ndarray | None = None  # where I stopped to look with others
        self._looked = False
        self._done = False  # after giving up, the interaction is over for this person

    @property
    def taking(self) -> bool:
        return self.intent.mode in (Mode.REACH_WALK, Mode.STOP_TAKE, Mode.TURN_BACK)

    @property
    def settled(self) -> bool:
        """Holding a flyer or given up: `update` keeps the intent as it is."""
        return self.holding or self._done

    @property
    def idle(self) -> bool:
        """Walking on: `update` without a percept then changes nothing (no mechanism runs
        without one but taking, watching and detouring, none of which a walker is doing), so
        a crowd may leave it out."""
        return self.intent.mode is Mode.WALK

    @property
    def calm(self) -> bool:
        """`update` with a percept that does not stir this mind (`stirs`) changes nothing: it
        has noticed the giver (no draw), understood no offer and sees no cue pending (nothing
        to evaluate or time), and walks on without a wish to stop and watch left (mechanism d
        alone could change that) or detours (until the giver is behind it)."""
        mode = self.intent.mode
        if mode is Mode.WALK:
            if self.wants_watch and not self._watched:
                return False
        elif mode is not Mode.DETOUR:
            return False
        record = self.record
        return (
            record.noticed_t is not None
            and record.understood_t is None
            and self._cue_since is None
            and not self.holding
            and not self._done
        )

    def hear(self, t_please: float | None) -> None:
        """Remember a 'Please' heard at `t_please` (hearing needs no line of sight)."""
        if t_please is not None:
            self.last_please = t_please

    def on_handover(self, t: float) -> None:
        """The flyer is in my hand: walk on."""
        self.holding = True
        self.record.took_t = t
        self.intent = Intent(Mode.WALK)

    def update(self, t: float, dt: float, p: Percept | None) -> Intent:
        """Advance the mechanisms by `dt` with the current percept and return the intent."""
        if self.settled:
            return self.intent
        if p is not None:
            self._notice(t, dt, p)
            if self.record.noticed_t is not None:
                self._understand(t, p)
        if self.taking:
            self._keep_taking(t, p)
        elif self.record.understood_t is not None and p is not None:
            self._evaluate(t, p)
        elif self.record.noticed_t is not None and p is not None:
            self._pre_offer(t, p)
        self._watch(t, p)
        if self.intent.mode is Mode.DETOUR and (p is None or p.giver_ahead_m < 0.0):
            self.intent = Intent(Mode.WALK)
        return self.intent

    def _notice(self, t: float, dt: float, p: Percept) -> None:
        if self.record.noticed_t is not None:
            return
        pp = self.params
        h = notice_hazard(p, pp.noticing, pp.perception)
        if self.rng.random() < 1.0 - math.exp(-h * dt):
            self.record.noticed_t = t
            # Mechanism g: curiosity is about robots only; a human giver is no spectacle.
            self.wants_watch = p.giver_is_robot and self.rng.random() < self.traits.curiosity

    def _understand(self, t: float, p: Percept) -> None:
        pp = self.params
        if not offer_cue(p, pp.understanding, pp.perception):
            self._cue_since = None
            return
        if self._cue_since is None:
            self._cue_since = t
        if (
            self.record.understood_t is None
            and t - self._cue_since >= pp.understanding.latency.value - 1e-9
        ):
            self.record.understood_t = t
            # Mechanism c: lead time is fixed when the offer is understood.
            self._lead = p.time_to_reach_s
            self._last_eval = None

    def _evaluate(self, t: float, p: Percept) -> None:
        pp = self.params
        detour = forced_detour(p, pp.obstruction)
        option = take_option(p, self.body, self.traits.free_speed, pp.effort)
        if self._last_eval is not None:
            e0, d0 = self._last_eval
            if (
                abs(option.cost_s - e0) < pp.decision.reeval_effort.value
                and abs(detour - d0) < pp.decision.reeval_detour.value
            ):
                return
        reason = "offer" if self._last_eval is None else "re-evaluated"
        self._last_eval = (option.cost_s, detour)
        lead = self._lead if self._lead is not None else p.time_to_reach_s
        u = utility(self.traits, lead, option.cost_s, detour, pp.decision)
        p_take = sigmoid(u)
        if self.u_take < p_take:
            decision = Decision.TAKE
            self.intent = Intent(_TAKE_MODES[option.mode], _side(p), option.shift_m, reach=True)
            self._take_t = t
            self._withdrawn_since = None
        elif self.intent.mode is Mode.OBSERVE:
            decision = Decision.OBSERVE
        elif detour >= pp.decision.avoid_detour_min.value:
            decision = Decision.AVOID
            self.intent = Intent(Mode.DETOUR, _side(p))
        elif self.intent.mode is Mode.DETOUR:
            decision = Decision.AVOID
        else:
            decision = Decision.IGNORE
        prev = self.record.decisions[-1] if self.record.decisions else None
        take_mode = option.mode if decision is Decision.TAKE else None
        if prev is None or prev.decision is not decision or prev.take_mode is not take_mode:
            self.record.decisions.append(
                DecisionEvent(
                    t,
                    decision,
                    reason,
                    take_mode,
                    u,
                    p_take,
                    lead,
                    option.cost_s,
                    detour,
                    p.distance_m,
                )
            )

    def _pre_offer(self, t: float, p: Percept) -> None:
        if self.intent.mode is not Mode.WALK:
            return
        detour = forced_detour(p, self.params.obstruction)
        if detour >= self.params.decision.avoid_detour_min.value:
            self.intent = Intent(Mode.DETOUR, _side(p))
            self.record.decisions.append(
                DecisionEvent(
                    t, Decision.AVOID, "obstruction", detour_m=detour, distance_m=p.distance_m
                )
            )

    def _keep_taking(self, t: float, p: Percept | None) -> None:
        pp = self.params
        if p is not None:
            offered = p.flyer_offered and p.arm_forward_m >= pp.understanding.arm_forward_min.value
            if not offered:
                if self._withdrawn_since is None:
                    self._withdrawn_since = t
            else:
                self._withdrawn_since = None
            if self.intent.mode is Mode.REACH_WALK and p.flyer_distance_m > self.body.arm_length:
                option = take_option(p, self.body, self.traits.free_speed, pp.effort)
                if option.mode is not TakeMode.WALK:
                    self.intent = Intent(_TAKE_MODES[option.mode], _side(p), 0.0, reach=True)
                else:
                    self.intent = Intent(Mode.REACH_WALK, _side(p), option.shift_m, reach=True)
        withdrawn = self._withdrawn_since is not None and t - self._withdrawn_since >= 1.0
        timed_out = self._take_t is not None and t - self._take_t >= pp.decision.give_up.value
        if withdrawn or timed_out:
            self.intent = Intent(Mode.WALK)
            self.record.decisions.append(
                DecisionEvent(t, Decision.IGNORE, "withdrawn" if withdrawn else "gave up")
            )
            self._done = True

    @property
    def may_look(self) -> bool:
        """Social influence can still stop me: walking on my own way, never stopped yet."""
        return (
            not self._looked
            and not self._watched
            and not self.holding
            and not self._done
            and self.intent.mode is Mode.WALK
        )

    def look(self, t: float, point: np.ndarray, duration: float) -> Intent:
        """Mechanism k: stop to look at `point`, where others stand and look, for `duration`."""
        self._looked = self._watched = True
        self.look_point = np.asarray(point, dtype=float).copy()
        self._watch_until = t + duration
        if self.record.watch_started_t is None:
            self.record.watch_started_t = t
        self.intent = Intent(Mode.OBSERVE, self.intent.side)
        return self.intent

    def look_over(self, t: float) -> None:
        """End a look of mechanism k once its time is up (with or without a giver in view)."""
        if (
            self.look_point is not None
            and self.intent.mode is Mode.OBSERVE
            and self._watch_until is not None
            and t >= self._watch_until
        ):
            self.intent = Intent(Mode.WALK)
            self.look_point = None

    def _watch(self, t: float, p: Percept | None) -> None:
        cp = self.params.curiosity
        if self.intent.mode is Mode.OBSERVE:
            if self._watch_until is not None and t >= self._watch_until:
                self.intent = Intent(Mode.WALK)
                self.look_point = None
            return
        if (
            self.wants_watch
            and not self._watched
            and self.intent.mode is Mode.WALK
            and p is not None
            and cp.watch_min_distance.value <= p.distance_m <= cp.watch_max_distance.value
        ):
            self._watched = True
            self._watch_until = t + float(self.rng.exponential(cp.watch_mean.value))
            self.record.watch_started_t = t
            self.intent = Intent(Mode.OBSERVE, _side(p))


def _side(p: Percept) -> float:
    """+1 when the giver passes on my left, -1 on my right."""
    lat = p.giver_lateral_m if abs(p.giver_lateral_m) > 1e-6 else p.flyer_lateral_m
    return 1.0 if lat >= 0 else -1.0


def step_hand(
    hand: np.ndarray,
    shoulder: np.ndarray,
    target: np.ndarray,
    speed: float,
    arm_length: float,
    dt: float,
) -> np.ndarray:
    """Mechanism i: move the hand toward `target` at most `speed` m/s relative to the shoulder,
    never farther than `arm_length` from it. Returns the new hand position (3,)."""
    rel = hand - shoulder
    goal = target - shoulder
    g = norm(goal)
    if g > arm_length:
        goal = goal * (arm_length / g)
    delta = goal - rel
    dist = norm(delta)
    step = speed * dt
    rel = goal if dist <= step else rel + delta * (step / dist)
    r = norm(rel)
    if r > arm_length:
        rel = rel * (arm_length / r)
    return shoulder + rel


def step_hand_floats(
    hand: Sequence[float],
    shoulder: Sequence[float],
    target: Sequence[float],
    speed: float,
    arm_length: float,
    dt: float,
) -> tuple[float, float, float]:
    """`step_hand` in plain floats, for the hands the stepper moves at every physics step: the
    same operations in the same order, coordinate by coordinate, each length the square root of
    the left-to-right sum of squares that numpy's dot of a 3-vector is (the same floats,
    tests/test_body_writes.py), at a fraction of the cost of a dozen numpy calls on 3-vectors."""
    hx, hy, hz = hand
    sx, sy, sz = shoulder
    tx, ty, tz = target
    rx, ry, rz = hx - sx, hy - sy, hz - sz
    gx, gy, gz = tx - sx, ty - sy, tz - sz
    g = math.sqrt((gx * gx + gy * gy) + gz * gz)
    if g > arm_length:
        f = arm_length / g
        gx, gy, gz = gx * f, gy * f, gz * f
    dx, dy, dz = gx - rx, gy - ry, gz - rz
    dist = math.sqrt((dx * dx + dy * dy) + dz * dz)
    step = speed * dt
    if dist <= step:
        rx, ry, rz = gx, gy, gz
    else:
        f = step / dist
        rx, ry, rz = rx + dx * f, ry + dy * f, rz + dz * f
    r = math.sqrt((rx * rx + ry * ry) + rz * rz)
    if r > arm_length:
        f = arm_length / r
        rx, ry, rz = rx * f, ry * f, rz * f
    return sx + rx, sy + ry, sz + rz
