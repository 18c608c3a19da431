"""The ground-truth decision log: what each pedestrian internally noticed, understood, decided
and did, with the percept values behind each decision. For analysis and for measuring the
reaction coder's agreement; never shown to controllers or to the coder."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

from handing_sim.core.frozen import quick_init


class Decision(Enum):
    """What a pedestrian decided about the giver."""

    TAKE = "take"
    AVOID = "avoid"
    OBSERVE = "observe"
    IGNORE = "ignore"


class TakeMode(Enum):
    """How a pedestrian who decided to take gets to the flyer."""

    WALK = "walk"  # drift and reach while walking on
    STOP = "stop"  # slow, stop and wait in front of the giver
    TURN_BACK = "turn_back"  # the giver is already behind: turn back to it


@dataclass(frozen=True)
class DecisionEvent:
    """One (re-)decision with the values that drove it."""

    t: float
    decision: Decision
    reason: str  # "offer", "re-evaluated", "obstruction", "curiosity", "gave up", "withdrawn"
    take_mode: TakeMode | None = None
    utility: float | None = None  # logit
    p_take: float | None = None
    lead_time_s: float | None = None
    effort_s: float | None = None
    detour_m: float | None = None
    distance_m: float | None = None


@dataclass(frozen=True)
class ContactEvent:
    """A pedestrian touching the robot (recorded at the onset of each contact)."""

    t: float
    person_id: int
    robot_speed: float  # m/s, forward speed of the robot at the contact


@quick_init
@dataclass(frozen=True)
class BehaviourStep:
    """One 10 Hz step of a person acting on a decision (ground truth)."""

    t: float
    mode: str  # behaviour.Mode value
    following: bool
    speed: float
    # Where the person was at this step, the velocity they walked into it with, and which side
    # of their walking direction is away from the giver (+1 left, -1 right): what a shift of
    # the walking line is measured from.
    x: float
    y: float
    prior_vx: float
    prior_vy: float
    away_left: float


@dataclass
class PersonRecord:
    """One pedestrian's ground-truth path through the hall."""

    person_id: int
    group_id: int
    partner_id: int | None
    entrance: str
    goal: str
    height: float
    free_speed: float
    willingness: float
    hurry: float
    curiosity: float
    spawned_t: float
    noticed_t: float | None = None
    understood_t: float | None = None
    watch_started_t: float | None = None
    decisions: list[DecisionEvent] = field(default_factory=list)
    took_t: float | None = None
    left_t: float | None = None
    # Largest sideways displacement (m) away from the giver that its presence caused through
    # collision avoidance (ORCA with the giver minus ORCA without it) within DEFLECTION_RANGE
    # of it: avoiding without a decision.
    giver_deflection_m: float = 0.0
    # (t, running deflection away from the giver, floored at 0) at each 10 Hz step it was
    # tracked, for windowed reading.
    deflection_trace: list[tuple[float, float]] = field(default_factory=list)
    # How each decision was carried out: a BehaviourStep at each 10 Hz step in a mode other
    # than walking on, where `following` means the mode is the partner's, copied by the pair's
    # follow mechanism.
    behaviour_trace: list[BehaviourStep] = field(default_factory=list)

    @property
    def final_decision(self) -> Decision | None:
        return self.decisions[-1].decision if self.decisions else None

    def decided(self, decision: Decision) -> bool:
        return any(d.decision is decision for d in self.decisions)
