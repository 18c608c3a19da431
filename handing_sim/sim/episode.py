"""One episode of a trial: the loop that `run_trial` (a registered controller acting for the
giver) and the gym env (a policy acting for it) both run, in the manner of dm_control's
Environment and Task. The `Episode` owns the session and the trial protocol; a `Task` acts
for the giver through three hooks:

- `initialize_episode(episode)`: ready itself for a new trial; the episode then runs the
  warm-up and pick-up (or starts from another condition's shared prefix);
- `before_step(episode)`: the giver's command for the next 100 ms, from what the robot and
  its tracker see (`episode.session.robot_state()`, `episode.frame()`);
- `after_step(episode, outcome)`: what the 100 ms brought (the handover, new contacts; the
  session has recorded it), for rewards, video frames or anything else a task keeps.

After each step the trial protocol (scenario table `[trial]`) says whether the episode ends:
the interaction is done (plus a post-roll), its target never came, or it ran too long
(docs/model.md section 7). A physics failure ends it too, recorded as status "failed"."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Any, Protocol

from handing_sim.control.timeline import Timeline
from handing_sim.core.errors import PhysicsError
from handing_sim.core.frozen import quick_init
from handing_sim.core.tracks import TrackFrame
from handing_sim.robot.command import RobotCommand, RobotState


class Termination(Enum):
    """Why an episode ended."""

    DONE = "done"  # the interaction ended and the post-roll ran
    TARGET_TIMEOUT = "target_timeout"  # the arm did not start within target_timeout_s
    INTERACTION_TIMEOUT = "interaction_timeout"  # the arm was out longer than allowed
    FAILED = "failed"  # the physics became invalid (PhysicsError)


class TrialProtocol:
    """The end rules of one interaction (scenario table `[trial]`): the interaction is
    committed once the arm starts (t_armstart); before that the giver may pick, drop and
    switch targets for up to `target_timeout_s`; once committed it has
    `interaction_timeout_s`; a finished interaction runs `post_roll_s` more."""

    def __init__(self, cfg: Any, t_begin: float) -> None:
        self.cfg, self.t_begin = cfg, float(t_begin)
        self.armed_t: float | None = None
        self.finished_t: float | None = None

    def update(self, t: float, armed: bool, finished: bool) -> Termination | None:
        """After the step that started at `t`: why the episode ends, or None to go on."""
        cfg = self.cfg
        if self.armed_t is None and armed:
            self.armed_t = t
        if finished and self.finished_t is None:
            self.finished_t = t
        if self.finished_t is not None and t - self.finished_t >= cfg.post_roll_s:
            return Termination.DONE
        if self.armed_t is None and t - self.t_begin >= cfg.target_timeout_s:
            return Termination.TARGET_TIMEOUT
        if self.armed_t is not None and t - self.armed_t >= cfg.interaction_timeout_s:
            return Termination.INTERACTION_TIMEOUT
        return None

    @staticmethod
    def mark(record: dict[str, Any], end: Termination, has_target: bool) -> None:
        """Write a timeout into the trial record (no target ever chosen: `no_target`)."""
        if end is Termination.DONE or end is Termination.FAILED:
            return
        if end is Termination.TARGET_TIMEOUT and not has_target:
            record["status"] = "no_target"
        record["timed_out"] = True

    @staticmethod
    def longest(cfg: Any, pickup_s: float, control_dt: float) -> float:
        """An upper bound on the trial clock (s) at any step of an episode under `cfg` whose
        pick-up takes `pickup_s`: the arm starts within target_timeout_s of the pick-up's end
        or the episode ends, and it ends within interaction_timeout_s of the arm's start. A
        step of slack each for the pick-up's rounding up to whole steps, for each timeout's
        comparison of float clocks (a sum can fall short of the limit by a rounding error) and
        for the last step."""
        return pickup_s + cfg.target_timeout_s + cfg.interaction_timeout_s + 4 * control_dt


class Session(Protocol):
    """What an episode needs of the simulated hall (`handing_sim.sim.trial.TrialSession`)."""

    t: float
    record: dict[str, Any]
    handover_t: float | None
    contact_events: list[tuple[float, int, float]]

    def start(self, pickup_s: float, prefixes: Any = None) -> None: ...

    def step(self, command: RobotCommand) -> None: ...

    def robot_state(self) -> RobotState: ...

    def frame(self) -> TrackFrame: ...

    def finish(self, timeline: Timeline, target_track: int | None) -> dict[str, Any]: ...

    def show(self, source: Any) -> None:
        """Record from now on the phase, target and planned points that `source` shows."""
        ...


@quick_init
@dataclass(frozen=True)
class StepOutcome:
    """What one 100 ms step brought, beside what the session records."""

    t: float  # s, the step's start
    handed_over: bool  # a pedestrian took the flyer in this step
    new_contacts: int  # contacts of the robot with a person that began in this step


class Task(Protocol):
    """Who acts for the giver in an episode (see the module docstring)."""

    @property
    def timeline(self) -> Timeline: ...

    @property
    def target_track_id(self) -> int | None: ...

    @property
    def finished(self) -> bool:
        """The interaction with the target is over (the post-roll may still run)."""
        ...

    @property
    def shown(self) -> Any:
        """What the recording reads the phase, target and planned points from."""
        ...

    def initialize_episode(self, episode: Episode) -> None: ...

    def before_step(self, episode: Episode) -> RobotCommand: ...

    def after_step(self, episode: Episode, outcome: StepOutcome) -> None: ...


class Episode:
    """One trial run by `task` in `session`, whose giver's pick-up takes `pickup_s`; with
    `prefixes` (a `trial.PrefixCache`), a trial whose warm-up and pick-up another condition
    just ran starts from where that one's ended."""

    def __init__(
        self, session: Session, task: Task, cfg: Any, pickup_s: float, prefixes: Any = None
    ) -> None:
        self.session, self.task, self.cfg = session, task, cfg
        self.pickup_s = float(pickup_s)
        self.prefixes = prefixes
        self.protocol: TrialProtocol | None = None
        self.end: Termination | None = None
        self._frame: TrackFrame | None = None

    def initialize_episode(self) -> None:
        """The task's reset, then the warm-up and pick-up (or the shared prefix)."""
        self.task.initialize_episode(self)
        self.session.start(self.pickup_s, self.prefixes)
        # After the start: a shared prefix must not carry this task's controller.
        self.session.show(self.task.shown)
        self.protocol = TrialProtocol(self.cfg, self.session.t)

    def frame(self) -> TrackFrame:
        """The tracker's frame now (computed once per step)."""
        if self._frame is None:
            self._frame = self.session.frame()
        return self._frame

    def step(self) -> Termination | None:
        """One 100 ms step: the task's command, the physics, the task's after-step hook and
        the protocol's verdict (None: go on)."""
        session, task, protocol = self.session, self.task, self.protocol
        if protocol is None or self.end is not None:
            raise RuntimeError("step() after the episode ended or before initialize_episode()")
        t = session.t
        had_flyer = session.handover_t is None
        contacts = len(session.contact_events)
        try:
            session.step(task.before_step(self))
        except PhysicsError as exc:
            self.fail(exc)
            return self.end
        self._frame = None
        outcome = StepOutcome(
            t, had_flyer and session.handover_t is not None, len(session.contact_events) - contacts
        )
        task.after_step(self, outcome)
        end = protocol.update(t, task.timeline.t_armstart is not None, task.finished)
        if end is not None:
            protocol.mark(session.record, end, task.target_track_id is not None)
            self.end = end
        return end

    def fail(self, exc: PhysicsError) -> None:
        """End the episode on a physics failure: the record says "failed" and why."""
        self.session.record["status"] = "failed"
        self.session.record["reason"] = str(exc)
        self.end = Termination.FAILED

    def run(self) -> dict[str, Any]:
        """The whole episode, start to record (physics failures recorded, never raised)."""
        try:
            self.initialize_episode()
        except PhysicsError as exc:
            self.fail(exc)
        while self.end is None:
            self.step()
        return self.finish()

    def finish(self) -> dict[str, Any]:
        """Code the target and complete the trial record."""
        timeline = self.task.timeline
        return self.session.finish(timeline, timeline.coded_target(self.task.target_track_id))
