"""One trial: scenario + condition + seed -> one record (docs/model.md section 7).

The hall fills with the scenario's flow during a warm-up (no robot activity), the robot prints
and picks up a flyer, waits for the decider to pick a target from the natural flow, and runs the
condition's controller through one interaction, until the pass test plus a post-roll, or a
timeout. Nobody is spawned, placed or steered for the trial. Data flows one way each 100 ms:
world -> crowd (perception, decisions, ORCA) and tracker -> controller -> actuators -> stepper
(20 physics steps, with the handover rule: handing_sim.sim.stepper) -> recording; the coder
reads the recording afterwards."""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from handing_sim.analysis import coding
from handing_sim.analysis.agreement import ground_truth_reaction
from handing_sim.analysis.recording import Recording, bystander_deviation, observation
from handing_sim.control.loop import Controller, HandingController
from handing_sim.control.registry import make_controller
from handing_sim.control.timeline import Timeline
from handing_sim.core.seeding import condition_seed, flow_seed, trial_seed_int
from handing_sim.core.tracks import TrackFrame
from handing_sim.core.vecmath import row_norms
from handing_sim.pedestrians import registry
from handing_sim.pedestrians.hall_in_use import WalkedPast, draw_walking
from handing_sim.pedestrians.model import CrowdState
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.robot.actuators import Actuators
from handing_sim.robot.arm import DEFAULT_POSE, PRINTER_POSE
from handing_sim.robot.command import RobotCommand, RobotState
from handing_sim.sim.appearance import giver_appearance
from handing_sim.sim.episode import Episode, StepOutcome
from handing_sim.sim.handover import HandoverMonitor
from handing_sim.sim.scenario import TIME_SLOTS, Scenario
from handing_sim.sim.stepper import (  # noqa: F401 (the bounds' old home)
    CONTACT_SLACK,
    ROBOT_ACCEL_BOUND,
    Stepper,
    StepperSnapshot,
)
from handing_sim.sim.tracker import PeopleTracker
from handing_sim.sim.world import World

CONTROL_DT = 0.1  # s: the paper's 10 Hz control loop (docs/model.md section 2)
# A robot that touches a person while driving faster than this is a safety violation: 0.3 m/s
# is about a quarter of walking speed, the speed at which a bump becomes a push.
SAFE_CONTACT_SPEED = 0.3  # m/s


def _json_float(x: float | None) -> float | None:
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), 4)


def with_pedestrian_model(scenario: Scenario, model: str | None) -> Scenario:
    """`scenario` with its trials' pedestrian model set to `model` (a registered name or, from
    the command line, "package.module:Factory"; None: unchanged). The model is part of the
    scenario's values, so a results folder is resumed only with the model it was run with.
    Raises UserError for a model that cannot be found."""
    if model is None:
        return scenario
    registry.resolve(model)
    return scenario.override("pedestrians.model", model)


class TrialSession:
    """The simulated hall for one trial, stepped at the 10 Hz control rate by whoever acts for
    the robot (a registered controller in `run_trial`, a policy in the gym env)."""

    # What a prefix carries (`prefix`, `resume`): the state the warm-up and pick-up change,
    # besides the stepper's and the tracker's.
    _SHARED = (
        "crowd",
        "rec",
        "please",
        "step_index",
        "t",
        "handover_t",
        "handover_person",
        "min_dist",
        "contact_events",
        "_touching",
    )

    def __init__(
        self,
        scenario: Scenario,
        condition: str,
        trial: int,
        master_seed: int,
        giver_is_robot: bool,
        base_limits: Any,
        arm_speed_scale: float,
        params: PedestrianParams | None = None,
        world: World | None = None,
    ) -> None:
        self.wall0 = time.perf_counter()
        self.scenario = scenario
        # The scenario's [model] table over the parameters given (default: the calibration).
        self.params = scenario.pedestrian_params(params)
        flow_ss = flow_seed(scenario.name, trial, master_seed)
        cond_ss = condition_seed(flow_ss, condition)
        tracker_ss, self.controller_seed = cond_ss.spawn(2)
        self.time_slot = TIME_SLOTS[trial % len(TIME_SLOTS)]
        self.record: dict[str, Any] = {
            "condition": condition,
            "trial": trial,
            "seed": trial_seed_int(scenario.name, trial, master_seed),
            "master_seed": master_seed,
            "scenario": scenario.name,
            "time_slot": self.time_slot,
            "status": "ok",
            "attempts": 1,
        }
        if world is None:
            world = World(
                scenario.hall,
                n_pedestrians=scenario.trial.pedestrian_slots,
                scene=scenario.scenario.scene,
            )
        self.world = world
        self.actuators = Actuators(world, base_limits, arm_speed_scale)
        self.n_sub = max(1, round(CONTROL_DT / world.dt))
        self.stepper = Stepper(world, self.actuators, HandoverMonitor(), self.n_sub)
        cfg = scenario.trial
        self.home = np.array([cfg.home_x, cfg.home_y, cfg.home_yaw])
        self.stepper.reset(self.home)
        # The scenario's pedestrian model (see with_pedestrian_model). It gets the hall, the
        # flow and its own random stream, never the condition.
        model = getattr(scenario.pedestrians, "model", registry.DEFAULT_MODEL)
        # The flow's stream: the crowd's, and the drawn warm-up's before the crowd's first step.
        self.flow_rng = np.random.default_rng(flow_ss)
        self.crowd = registry.resolve(model)(
            geometry=scenario.hall,
            flow=scenario.pedestrians,
            params=self.params,
            rng=self.flow_rng,
            capacity=scenario.trial.pedestrian_slots,
            time_slot=self.time_slot,
        )
        self.tracker = PeopleTracker(
            scenario.tracker, scenario.hall, np.random.default_rng(tracker_ss)
        )
        self.rec = Recording()
        # False once nothing will read the tracker again (ControllerTask.before_step): its
        # samples then stop, which changes nothing else (its stream is its own).
        self.tracking = True
        self.please: list[float] = []
        self.is_robot = giver_is_robot
        self.step_index = 0
        self.t = 0.0
        self.handover_t: float | None = None
        self.handover_person: int | None = None
        self.min_dist = math.inf
        self.contact_events: list[tuple[float, int, float]] = []
        self._touching: frozenset[int] = frozenset()
        self._resumed = False  # started from another condition's prefix (`resume`)
        # The tracker's inputs, kept while a prefix is recorded (see `prefix`).
        self._tracker_inputs: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] | None = None

    @property
    def monitor(self) -> HandoverMonitor:
        """The handover rule's monitor (the stepper's)."""
        return self.stepper.monitor

    # -- phases ---------------------------------------------------------------------------
    def warm_up(self) -> None:
        """The crowd alone, at the control rate, with the robot standing at home (no physics:
        the bodies are placed at each step's end). In the drawn mode (`[trial] warmup`) only
        the last `settle_s` of it is simulated, from the crowd `draw_crowd` places."""
        world, crowd = self.world, self.crowd
        t = -self.scenario.trial.warmup_s
        if self.scenario.trial.warmup == "drawn" and hasattr(crowd, "enter_walking"):
            t = self.draw_crowd()
        while t < -1e-9:
            giver = giver_appearance(world, t, (), self.is_robot)
            state = crowd.step(t, giver, world.robot_pose()[:2], world.robot_velocity())
            self.stepper.place_crowd(state, t, t + CONTROL_DT)
            t += CONTROL_DT

    def draw_crowd(self) -> float:
        """Place the people a warm-up leaves in the hall `settle_s` before its end (drawn from
        the flow's stream, handing_sim.pedestrians.hall_in_use); returns that time."""
        cfg, flow, loco = self.scenario.trial, self.scenario.pedestrians, self.params.locomotion
        t0 = -min(cfg.settle_s, cfg.warmup_s)
        # The robot stood at home through the drawn part, as it does through a simulated one.
        seen = WalkedPast(giver_appearance(self.world, t0, (), self.is_robot), -cfg.warmup_s, t0)
        for walking in draw_walking(
            flow,
            self.scenario.hall,
            flow.rate(self.time_slot),
            t0,
            cfg.warmup_s + t0,
            self.flow_rng,
            spacing=self.params.pair.spacing.value,
            goal_radius=loco.goal_radius.value,
            capacity=self.scenario.trial.pedestrian_slots,
        ):
            self.crowd.enter_walking(walking.group, walking.xy, seen)  # type: ignore[attr-defined]
        return t0

    def pick_up(self, duration: float) -> None:
        """The print-and-pick-up gesture (paper IV-A, Fig. 8): the arm goes to the printer and
        back; the flyer is in the clip when it returns. Its duration counts as robot time."""
        while self.t < duration - 1e-9:
            target = PRINTER_POSE if self.t < duration / 2 else DEFAULT_POSE
            self.actuators.set_arm_target(target)
            self.step(RobotCommand(), arm=False)
        self.world.attach_flyer_to_clip()

    # -- the shared prefix ------------------------------------------------------------------
    def start(self, pickup_s: float, prefixes: PrefixCache | None = None) -> None:
        """Warm-up and pick-up: run them, or, when `prefixes` holds this trial's (another
        condition ran it with the same flow seed, pedestrian parameters, hall and giver),
        start from where that one ended."""
        if prefixes is None:
            self.warm_up()
            self.pick_up(pickup_s)
            self._renew_crowd()
            return
        world, actuators = self.world, self.actuators
        shared = (self.scenario, self.params, world.geometry)
        values = (
            world.n_pedestrians,
            str(world.scene_path),
            self.record["trial"],
            self.record["master_seed"],
            self.is_robot,
            actuators.base_limits,
            actuators.arm_speed_scale,
            float(pickup_s),
        )
        prefix = prefixes.get(shared, values)
        if prefix is not None:
            self.resume(prefix)
            self._renew_crowd()
            return
        self._tracker_inputs = []
        self.warm_up()
        self.pick_up(pickup_s)
        prefixes.put(shared, values, self.prefix())
        self._renew_crowd()

    def _renew_crowd(self) -> None:
        """The crowd's hidden solver state made what a copy of it would hold (`Crowd.renew`),
        at the end of the prefix whichever way the prefix was had: a trial then gives the same
        floats alone, from its own prefix or from another condition's, whoever ran it."""
        renew = getattr(self.crowd, "renew", None)  # models without hidden state have none
        if renew is not None:
            renew()

    def prefix(self) -> TrialPrefix:
        """The trial so far, for another condition of the same trial to start from (`resume`).
        Warm-up and pick-up depend on the flow seed, the giver's embodiment and kinematics and
        the pick-up's duration, never on the controller; only the tracker's noise (seeded per
        condition) differs, so the tracker keeps no state here: its inputs are replayed."""
        if self._tracker_inputs is None:
            raise RuntimeError("a prefix is taken by start(), which records the tracker's inputs")
        return TrialPrefix(
            self.stepper.snapshot(),
            self._copy_shared({name: getattr(self, name) for name in self._SHARED}),
            tuple(self._tracker_inputs),
        )

    def resume(self, prefix: TrialPrefix) -> None:
        """Continue from `prefix` (of the same trial, seed, pedestrian parameters, hall and
        robot configuration; the world may be another one built the same way) as if this
        session had run the warm-up and pick-up itself."""
        self.stepper.restore(prefix.world)
        for name, value in self._copy_shared(prefix.state).items():
            setattr(self, name, value)
        self.tracker.replay(prefix.tracker_inputs)
        self._resumed = True

    def _copy_shared(self, state: dict[str, Any]) -> dict[str, Any]:
        """A deep copy of the state a prefix carries (the scenario, its parts and the
        parameters stay shared: they are immutable)."""
        memo: dict[int, Any] = {id(obj): obj for obj in (self.scenario, self.params)}
        memo.update((id(v), v) for v in vars(self.scenario).values())
        return copy.deepcopy(state, memo)

    # -- one 10 Hz step ---------------------------------------------------------------------
    def robot_state(self) -> RobotState:
        world = self.world
        return RobotState(
            t=self.t,
            pose=world.robot_pose(),
            twist=world.robot_twist(),
            arm_extension=self.actuators.arm_extension(),
            hand_height=float(world.hand_position()[2]),
            holding_flyer=world.flyer_holder() is None,
        )

    def frame(self) -> TrackFrame:
        return self.tracker.frame(self.t)

    def step(self, command: RobotCommand, arm: bool = True) -> None:
        """Apply one control decision and advance the hall by 100 ms: the crowd's 10 Hz step,
        then the stepper's physics steps, the tracker's samples, the handover and contacts."""
        world, crowd, t = self.world, self.crowd, self.t
        if command.say_please:
            self.please.append(t)
        self.actuators.apply(command, arm=arm)
        # Read once for the appearance and the recording (the crowd's step between them does
        # not touch the world; each keeps its own copy).
        robot_pose, flyer = world.robot_pose(), world.flyer_position()
        giver = giver_appearance(
            world, t, tuple(self.please), self.is_robot, robot_pose, flyer.copy()
        )
        state = crowd.step(t, giver, robot_pose[:2], world.robot_velocity())
        ids, xy = state.ids, state.positions(t)
        self.rec.add(
            t,
            robot_pose,
            self.actuators.arm_extension(),
            ids,
            xy,
            flyer,
            world.hand_position(),
            self.handover_t is not None,
            command.say_please,
        )
        if len(ids):
            dist = float(row_norms(xy - robot_pose[:2], axis=1).min())
            self.min_dist = min(self.min_dist, dist)
        outcome = self.stepper.control_step(t, state)
        self._observe(outcome.times, state)
        bodies = self.stepper.bodies
        if outcome.handover is not None and self.handover_t is None:
            ts, slot = outcome.handover
            person = bodies.person_at(slot)
            self.handover_t, self.handover_person = ts, person
            if person is not None:
                crowd.on_handover(person, ts)
        began = outcome.touching - self._touching
        if began:  # the robot's speed only where a contact began (it is what the event keeps)
            speed = float(abs(world.robot_twist()[0]))
            for slot in began:
                self.contact_events.append((t, bodies.person_at(slot), speed))
        self._touching = outcome.touching
        self.step_index += 1
        self.t = self.step_index * CONTROL_DT

    def _observe(self, times: tuple[float, ...], state: CrowdState) -> None:
        """The tracker's samples due at the physics steps' `times`, in one call."""
        if not self.tracking:
            return
        due = [times[k] for k in self.tracker.due_times(times)]
        if not due:
            return
        ids, heights = state.ids, state.heights
        xy = [state.positions(ts) for ts in due]
        self.tracker.observe_many(due, ids, xy, heights)
        if self._tracker_inputs is not None:
            self._tracker_inputs.extend(
                (ts, ids, p, heights) for ts, p in zip(due, xy, strict=True)
            )

    # -- the record -------------------------------------------------------------------------
    def show(self, source: Any) -> None:
        """The recording reads the phase, target and planned points from `source` from now
        on (what came before was the pick-up)."""
        self.rec.follow(source, self.tracker.person_of)

    def finish(self, timeline: Timeline, target_track: int | None) -> dict[str, Any]:
        """Code the target `target_track` and complete the trial record with `timeline`."""
        timeline = timeline.as_dict()  # the record's times are the timeline's, to 1 ms
        record = self.record
        arrays = self.rec.arrays()
        target = self.tracker.person_of(target_track) if target_track is not None else None
        handover_t, handover_person = self.handover_t, self.handover_person
        contacts = self.contact_events
        record.update(
            {
                "t_gazestart": _json_float(timeline.get("t_gazestart")),
                "t_approachstart": _json_float(timeline.get("t_approachstart")),
                "t_armstart": _json_float(timeline.get("t_armstart")),
                "t_ready": _json_float(timeline.get("t_ready")),
                "t_end": _json_float(timeline.get("t_end")),
                "side": timeline.get("side"),
                "target_switches": len(timeline.get("target_switches") or ()),
                "target_track_id": target_track,
                "target_person": target,
                "t_handover": _json_float(handover_t),
                "received_by_other": handover_person is not None and handover_person != target,
                "min_distance_m": _json_float(self.min_dist),
                "robot_contacts": len(contacts),
                "contact_speeds_mps": [round(s, 3) for _, _, s in contacts],
                "safety_violations": sum(s > SAFE_CONTACT_SPEED for _, _, s in contacts),
                "robot_time_s": round(self.t, 3),
                "target_height_m": None,
                "received": False,
                "reaction": None,
                "reaction_truth": None,
            }
        )
        if record["status"] == "ok" and target is not None:
            record["target_height_m"] = _json_float(self.crowd.height_of(target))
            received = handover_person is not None and handover_person == target
            t0 = timeline.get("t_gazestart")
            t0 = 0.0 if t0 is None else float(t0)
            obs = observation(arrays, target, t0, handover_t if received else None)
            result = coding.code(obs)
            record["reaction"] = result.reaction.value
            record["received"] = result.reaction.received
            record["coder"] = coding.measures(result)
            record["reaction_truth"] = ground_truth_reaction(
                self.crowd.log, target, received, t0
            ).value
        elif record["status"] == "ok":
            record["status"] = "no_target"
        deviation, n_bystanders = bystander_deviation(arrays, target)
        record["bystander_deviation_m"] = round(deviation, 4)
        record["bystanders"] = n_bystanders
        record["events"] = {"please": [round(x, 2) for x in self.please]}
        record["timing"] = {
            "wall_s": round(time.perf_counter() - self.wall0, 3),
            # wall_s leaves out a warm-up and pick-up this trial took from another condition's.
            "shared_prefix": self._resumed,
        }
        self.arrays = arrays
        return record


@dataclass(frozen=True)
class TrialPrefix:
    """A trial after its warm-up and pick-up (`TrialSession.prefix`)."""

    world: StepperSnapshot  # the world's, the actuators', the bodies' and the handover monitor's
    state: dict[str, Any]  # the session's shared fields, deep-copied
    tracker_inputs: tuple[tuple[float, np.ndarray, np.ndarray, np.ndarray], ...]


class PrefixCache:
    """The last trial's prefix, for the next condition of the same trial (common random
    numbers: every condition of trial k shares its flow seed, so its warm-up and pick-up too).
    A batch worker keeps one and runs the conditions of a trial one after another; so does a
    `compare` worker for the policies' envs."""

    def __init__(self) -> None:
        self._shared: tuple[Any, ...] = ()
        self._values: tuple[Any, ...] = ()
        self._prefix: TrialPrefix | None = None
        self.hits = 0

    def get(self, shared: tuple[Any, ...], values: tuple[Any, ...]) -> TrialPrefix | None:
        """The prefix stored for the same `shared` objects (by identity: scenario, parameters,
        hall) and equal `values` (trial, seed, giver, ...), else None."""
        same = len(shared) == len(self._shared) and all(
            a is b for a, b in zip(shared, self._shared, strict=True)
        )
        if self._prefix is not None and same and values == self._values:
            self.hits += 1
            return self._prefix
        return None

    def put(self, shared: tuple[Any, ...], values: tuple[Any, ...], prefix: TrialPrefix) -> None:
        self._shared, self._values, self._prefix = shared, values, prefix


class ControllerTask:
    """A registered controller as the episode's task (`episode.Task`): it decides every
    100 ms from the robot's state and the tracker's frame, as on the robot. `on_step` is
    called with the session after every step of the interaction phase."""

    def __init__(
        self,
        controller: Controller,
        session: TrialSession,
        on_step: Callable[[TrialSession], None] | None = None,
    ) -> None:
        self.controller, self.session, self.on_step = controller, session, on_step

    @property
    def timeline(self) -> Timeline:
        return self.controller.timeline

    @property
    def target_track_id(self) -> int | None:
        return self.controller.target_track_id

    @property
    def finished(self) -> bool:
        return self.controller.finished

    @property
    def shown(self) -> Controller:
        return self.controller

    def initialize_episode(self, episode: Episode) -> None:
        session = self.session
        rng = np.random.default_rng(session.controller_seed)
        self.controller.reset(session.scenario.hall, session.home, rng)

    def before_step(self, episode: Episode) -> RobotCommand:
        controller = self.controller
        if controller.finished and type(controller).step is HandingController.step:
            # A finished HandingController stands still whatever it is shown (the first rule
            # of its step, unless a variant overrides it): the robot's state and the tracker's
            # frame are not built for it. Its target track stays the person it was (the
            # tracker keeps every track's owner), so, unless a hook may look at the tracks,
            # nothing reads the tracker again and its samples stop.
            if self.on_step is None:
                self.session.tracking = False
            return RobotCommand()
        return controller.step(self.session.robot_state(), episode.frame())

    def after_step(self, episode: Episode, outcome: StepOutcome) -> None:
        if self.on_step is not None:
            self.on_step(self.session)


def run_trial(
    scenario: Scenario,
    condition: str,
    trial: int,
    master_seed: int,
    params: PedestrianParams | None = None,
    world: World | None = None,
    on_step: Callable[[TrialSession], None] | None = None,
    prefixes: PrefixCache | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Run one trial; returns (record, recording arrays). Physics trouble gives a record with
    status "failed" and its reason; it never raises for it. `on_step` is called after every
    10 Hz step of the interaction phase (e.g. to render video frames). With `prefixes`, a trial
    whose warm-up and pick-up the previous call already ran starts from where that one's ended
    (`TrialSession.start`): the same record, bit for bit, at less cost."""
    controller = make_controller(condition, scenario.controller)
    session = TrialSession(
        scenario,
        condition,
        trial,
        master_seed,
        controller.giver_is_robot,
        controller.base_limits,
        controller.arm_speed_scale,
        params,
        world,
    )
    task = ControllerTask(controller, session, on_step)
    pickup_s = float(controller.pickup_duration_s)
    record = Episode(session, task, scenario.trial, pickup_s, prefixes).run()
    return record, session.arrays
