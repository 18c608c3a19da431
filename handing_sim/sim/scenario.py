"""Scenario files: one TOML file describes a place, its people and the protocol of a trial.

Each table maps onto the frozen configuration dataclass of the module that uses it, and is
validated against that declaration (`handing_sim.core.config`), so a wrong key or value is an error
naming the file, the dotted key and what is allowed:

    [scenario]    name, description, scene (MJCF scene file in assets/)
    [hall]        handing_sim.core.geometry.Geometry (floor, openings, [[hall.obstacles]])
    [pedestrians] handing_sim.pedestrians.flows.FlowConfig, and `model` (PedestrianTable)
    [tracker]     handing_sim.sim.tracker.TrackerConfig
    [controller]  handing_sim.control.params.ControllerParams
    [trial]       TrialConfig below
    [experiment]  ExperimentConfig below
    [model]       pedestrian-model parameters by mechanism, e.g. [model.anticipation]
                  enabled = 0 (handing_sim.pedestrians.params.PedestrianParams; the same
                  names as `--param model.<mechanism>.<name>`), over the calibrated defaults
"""

from __future__ import annotations

import dataclasses
import hashlib
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from handing_sim.control.params import ControllerParams
from handing_sim.core import paths
from handing_sim.core.config import bounded, from_mapping, replace_path
from handing_sim.core.errors import ScenarioError
from handing_sim.core.geometry import Geometry
from handing_sim.core.records import TimeSlot
from handing_sim.pedestrians import registry
from handing_sim.pedestrians.calibrated import default_params
from handing_sim.pedestrians.flows import FlowConfig
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.sim.tracker import TrackerConfig

TIME_SLOTS = tuple(slot.value for slot in TimeSlot)  # ("morning", "midday", "afternoon")
# The cap of [experiment] trials_per_condition, which the command line and the Python API share.
MAX_TRIALS_PER_CONDITION = 100000
WARMUP_MODES = ("drawn", "simulated")


@dataclass(frozen=True)
class TrialConfig:
    """The protocol of one trial (docs/model.md section 7)."""

    # The hall must hold a steady flow before the robot starts: two crossing times of the 12 m
    # hall at 1.3 m/s (~9 s each) plus margin, so arrivals and departures balance.
    warmup_s: float = bounded(25.0, 0.0, 600.0, "s")
    # How the hall gets its crowd: "simulated" runs the crowd alone for warmup_s; "drawn" draws
    # the people a warmup_s-long Poisson flow leaves on its routes (their number, places,
    # attributes and what their minds made of the robot on the way,
    # handing_sim.pedestrians.hall_in_use) and simulates only the last settle_s of it, for the
    # interactions to settle. Drawn is the default: benchmarks/warmup.py finds its crowd the
    # same as the simulated one's from 0 s of settle on, at a quarter of the wall time, and
    # benchmarks/equivalence.py its trials (docs/performance.md). A pedestrian model that
    # cannot take people already walking is warmed up by simulation.
    warmup: str = field(default="drawn", metadata={"choices": WARMUP_MODES})
    settle_s: float = bounded(4.0, 0.0, 600.0, "s", "drawn warm-up: simulated crowd time")
    # Wait for a target at most this long (then the trial is `no_target`).
    target_timeout_s: float = bounded(60.0, 1.0, 3600.0, "s")
    # One interaction (from the first target to the pass test) at most this long.
    interaction_timeout_s: float = bounded(45.0, 5.0, 600.0, "s")
    # After the pass test the reaction is still unfolding (a person who turns back does so
    # within a few steps): keep filming this long.
    post_roll_s: float = bounded(3.0, 0.0, 30.0, "s")
    home_x: float = bounded(0.0, -100.0, 100.0, "m")
    home_y: float = bounded(0.0, -50.0, 50.0, "m")
    home_yaw: float = bounded(1.5707963, -6.2832, 6.2832, "rad")
    pedestrian_slots: int = bounded(
        40,
        1,
        200,
        "",
        "the most people in the hall at once (MuJoCo's pool of pedestrian bodies); above 60 the "
        "crowd steps with the compiled ORCA and kernels (the same results, faster for large "
        "crowds; numba's start costs about 0.7 s a process, its first compilation on a machine "
        "about 35 s)",
    )


@dataclass(frozen=True)
class PedestrianTable(FlowConfig):
    """The `[pedestrians]` table: the flow of people, and the registered pedestrian model that
    moves them (handing_sim.pedestrians.registry; docs/pedestrian_models.md)."""

    model: str = registry.DEFAULT_MODEL


@dataclass(frozen=True)
class ExperimentConfig:
    conditions: tuple[str, ...] = ("proposed", "frontal")
    trials_per_condition: int = bounded(30, 1, MAX_TRIALS_PER_CONDITION)


@dataclass(frozen=True)
class ScenarioMeta:
    name: str = "field_experiment"
    description: str = ""
    scene: str = "mall_hall.xml"


@dataclass(frozen=True)
class Scenario:
    scenario: ScenarioMeta = field(default_factory=ScenarioMeta)
    hall: Geometry = field(default_factory=Geometry)
    pedestrians: PedestrianTable = field(default_factory=PedestrianTable)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    controller: ControllerParams = field(default_factory=ControllerParams)
    trial: TrialConfig = field(default_factory=TrialConfig)
    experiment: ExperimentConfig = field(default_factory=ExperimentConfig)
    # The [model] table flattened: ("mechanism.name", value) pairs in file order, each a
    # validated pedestrian parameter. A tuple, so the scenario stays frozen and hashable.
    model: tuple[tuple[str, float], ...] = ()

    @property
    def name(self) -> str:
        return self.scenario.name

    def override(self, dotted: str, value: Any) -> Scenario:
        """A copy with one dotted key (e.g. `controller.d_frontal`, or
        `model.anticipation.enabled` for a pedestrian parameter) set and validated."""
        if dotted.startswith(MODEL_PREFIX):
            name = dotted.removeprefix(MODEL_PREFIX)
            v = PedestrianParams().check_value(name, value, "<override>", MODEL_PREFIX)
            kept = tuple((k, x) for k, x in self.model if k != name)
            return dataclasses.replace(self, model=(*kept, (name, v)))
        return check(replace_path(self, dotted, value), "<override>")

    def pedestrian_params(self, base: PedestrianParams | None = None) -> PedestrianParams:
        """The pedestrian parameters this scenario's trials use: `base` (default: the shipped
        calibration) with the [model] table's values over it."""
        params = base if base is not None else default_params()
        if not self.model:
            return params
        return params.with_values(dict(self.model), "<scenario>", MODEL_PREFIX)


@dataclass(frozen=True)
class LoadedScenario:
    scenario: Scenario
    path: str
    sha256: str
    text: str


WALLS = ("west", "east", "south", "north")
MODEL_PREFIX = "model."  # the [model] table's keys, as `--param model.<mechanism>.<name>`


def model_table(table: Any, file: str) -> tuple[tuple[str, float], ...]:
    """The [model] table as validated ("mechanism.name", value) pairs: a table per mechanism
    of PedestrianParams, each key one of its parameters, each value a finite number (0 or 1
    for a mechanism's `enabled` switch); errors name the file and the dotted key."""
    params = PedestrianParams()
    if not isinstance(table, dict):
        raise ScenarioError(file, "model", f"got {table!r}, expected a table of mechanisms")
    out = []
    groups = list(dict.fromkeys(n.partition(".")[0] for n, _ in params.items()))
    for group, values in table.items():
        if group not in groups:
            allowed = ", ".join(f"[model.{g}]" for g in groups)
            raise ScenarioError(file, f"model.{group}", f"unknown mechanism; allowed: {allowed}")
        if not isinstance(values, dict):
            raise ScenarioError(
                file, f"model.{group}", f"got {values!r}, expected a table of its parameters"
            )
        for name, value in values.items():
            dotted = f"{group}.{name}"
            out.append((dotted, params.check_value(dotted, value, file, MODEL_PREFIX)))
    return tuple(out)


def check(scenario: Scenario, file: str) -> Scenario:
    """What the tables' own declarations cannot say: the conditions are registered controllers
    (a data file never names code to import: `package.module:callable` is for the command line
    and the Python API), each once; every opening lies on a wall of the floor; some route of
    positive weight joins two openings; the scene is a file of the shipped assets."""
    from handing_sim.control.registry import CONTROLLERS, make_controller

    conditions = scenario.experiment.conditions
    if not conditions:
        raise ScenarioError(file, "experiment.conditions", "empty; name at least one condition")
    for i, name in enumerate(conditions):
        if name not in CONTROLLERS:
            raise ScenarioError(
                file,
                f"experiment.conditions[{i}]",
                f"got {name!r}, expected one of {', '.join(CONTROLLERS)} (a scenario file names "
                "registered controllers only; give package.module:callable with --conditions)",
            )
        if name in conditions[:i]:
            raise ScenarioError(file, f"experiment.conditions[{i}]", f"{name!r} is given twice")
        try:  # as each trial builds it, with the scenario's [controller] parameters
            make_controller(name, scenario.controller)
        except (TypeError, ValueError) as exc:
            raise ScenarioError(file, f"experiment.conditions[{i}]", f"{name!r}: {exc}") from None
    hall = scenario.hall
    if not hall.openings:
        raise ScenarioError(file, "hall.openings", "empty; people enter and leave by openings")
    names: set[str] = set()
    for i, op in enumerate(hall.openings):
        key = f"hall.openings[{i}]"
        if op.wall not in WALLS:
            raise ScenarioError(file, f"{key}.wall", f"got {op.wall!r}, expected one of {WALLS}")
        half = hall.width / 2 if op.wall in ("west", "east") else hall.length / 2
        if abs(op.center) + op.width / 2 > half + 1e-9:
            raise ScenarioError(
                file,
                key,
                f"{op.name!r} spans {op.center - op.width / 2:g} to {op.center + op.width / 2:g} m "
                f"along the {op.wall} wall, which runs from {-half:g} to {half:g} m",
            )
        if op.name in names:
            raise ScenarioError(file, f"{key}.name", f"{op.name!r} is given twice")
        names.add(op.name)
    routes = [(a, b) for a, b, w in scenario.pedestrians.routes() if w > 0]
    if not any(a in names and b in names for a, b in routes):
        raise ScenarioError(
            file,
            "hall.openings",
            f"no route of positive weight joins two of the openings {sorted(names)} (routes "
            f"join {', '.join(sorted({n for r in routes for n in r}))})",
        )
    _check_scene(scenario.scenario.scene, file)
    return scenario


def _check_scene(scene: str, file: str) -> None:
    assets = paths.assets_dir().resolve()
    path = (assets / scene).resolve()
    if not path.is_relative_to(assets):
        raise ScenarioError(file, "scenario.scene", f"got {scene!r}, expected a file in {assets}")
    if not path.is_file():
        shipped = sorted(p.name for p in assets.glob("*.xml") if p.name != "robovie.xml")
        raise ScenarioError(
            file, "scenario.scene", f"{scene!r} is not in {assets}; shipped: {', '.join(shipped)}"
        )


def load(path: str | Path | None = None) -> LoadedScenario:
    """Read and validate a scenario file (default: the shipped field experiment)."""
    if path is not None and Path(path).is_dir():
        raise ScenarioError(str(path), None, "is a folder, expected a scenario TOML file")
    file = paths.scenario(path if path is not None else "field_experiment")
    name = str(file)
    try:
        raw = file.read_bytes()
    except OSError as exc:
        raise ScenarioError(name, None, f"cannot read: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(name, None, f"not UTF-8 text (byte {exc.start})") from None
    text = text.removeprefix("\ufeff")  # a byte-order mark some editors write
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(name, None, f"not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(name, None, "not valid TOML: nested too deeply") from None
    model = model_table(data.pop("model", {}), name)
    scenario = dataclasses.replace(from_mapping(Scenario, data, name), model=model)
    if scenario.trial.pedestrian_slots < 1:
        raise ScenarioError(name, "trial.pedestrian_slots", "must be at least 1")
    chosen = scenario.pedestrians.model
    if chosen not in registry.names():
        raise ScenarioError(
            name,
            "pedestrians.model",
            f"got {chosen!r}, expected a registered model: {', '.join(registry.names())}",
        )
    check(scenario, name)
    return LoadedScenario(scenario, name, hashlib.sha256(raw).hexdigest(), text)
