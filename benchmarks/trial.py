"""Wall time of one field-experiment trial against the bare physics floor for the same simulated
duration (ratio measured in one run; goal <= 1.5x), and the paper-size experiment (30 + 30
trials) in wall seconds with 1 and 2 workers.

    python benchmarks/trial.py [--trials 4] [--skip-experiment] [--warmup drawn|simulated]

It first names the interpreter (version and installation: its build moves every figure). Per
trial it prints where the wall time went: the crowd-only warm-up (no physics), MuJoCo's
mj_step inside the trial (with the rollout calls that run some control steps' physics steps,
and the single steps that replay a remembered control step), and everything else (crowd,
tracker, controller, recording, coder); and how many control steps the world's memo replayed.
Three floors for the robot's simulated time: the trial's own mj_step time, the per-step cost of
benchmarks/physics.py's 30-pedestrian hall (measured right after each trial, since a shared
machine's speed drifts by a factor of two within minutes), and mj_step alone on a fresh, empty
world of the same scenario. Each is given for the whole trial (the warm-up counts as cost, not
as simulated time) and for the part after the warm-up. Then the same trials as the experiment
runs them, the two conditions of a trial sharing its warm-up and pick-up. `--warmup` sets the
scenario's `[trial] warmup` (default: the scenario's own). The last line is always
`trial cost: X.XXx own physics, Y.YYx hall floor` (the stopwatched trials' wall time over their
own mj_step time, and over physics.py's hall floor taken beside them), for scripts to read."""

from __future__ import annotations

import argparse
import dataclasses
import platform
import runpy
import sys
import tempfile
import time
from collections.abc import Callable, Hashable
from pathlib import Path
from typing import Any

import mujoco
import mujoco.rollout

from handing_sim.pedestrians.crowd import Crowd
from handing_sim.sim import scenario
from handing_sim.sim import trial as trial_module
from handing_sim.sim.stepper import PedestrianBodies
from handing_sim.sim.tracker import PeopleTracker
from handing_sim.sim.trial import PrefixCache, run_trial
from handing_sim.sim.world import World
from handing_sim.studies.experiment import run_experiment

# The floor of the sibling benchmark, loaded by path (benchmarks/ is not a package).
physics_floor = runpy.run_path(str(Path(__file__).with_name("physics.py")))["measure"]

_MJ_STEP = mujoco.mj_step  # unwrapped, for the floor
# The stepper runs some control steps' physics steps in one rollout call (World.advance_scripted):
# on the same stopwatch as mj_step (the call is mj_step's loop, with each step's inputs set).
_ROLLOUT = mujoco.rollout.Rollout.rollout


def hall_physics(seconds: float, loaded: scenario.LoadedScenario, dt: float) -> float:
    """benchmarks/physics.py's floor (the hall with 30 pedestrian bodies, the robot driving)
    for `seconds` of simulated time, measured now: on a shared machine the speed drifts by a
    factor of two within minutes, so each trial is compared with a floor taken beside it.
    `dt`: the physics step of the trials' world."""
    steps = max(1, round(seconds / dt))
    timed, mujoco.mj_step = mujoco.mj_step, _MJ_STEP  # off the trials' stopwatch
    try:
        us, _ = physics_floor(steps, loaded.scenario.trial.pedestrian_slots, repeats=2)
    finally:
        mujoco.mj_step = timed
    return us * 1e-6 * steps


def bare_physics(seconds: float, loaded: scenario.LoadedScenario, repeats: int = 3) -> float:
    """mj_step alone for `seconds` of simulated time: the fastest of `repeats` runs, since on
    a shared machine the slower runs measure the neighbours."""
    world = World(loaded.scenario.hall, n_pedestrians=loaded.scenario.trial.pedestrian_slots)
    steps = round(seconds / world.dt)
    best = float("inf")
    for _ in range(repeats):
        world.reset()
        t0 = time.perf_counter()
        for _ in range(steps):
            _MJ_STEP(world.model, world.data)
        best = min(best, time.perf_counter() - t0)
    return best


class Stopwatches:
    """Wall time spent inside wrapped callables, split by `phase` (here: whether the warm-up is
    running; benchmarks/trial_phases.py's phases of a trial)."""

    def __init__(self) -> None:
        self.seconds: dict[tuple[str, Hashable], float] = {}
        self.phase: Hashable = False

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                key = (name, self.phase)
                self.seconds[key] = self.seconds.get(key, 0.0) + time.perf_counter() - t0

        return timed

    def get(self, name: str, phase: Hashable = False) -> float:
        return self.seconds.get((name, phase), 0.0)


# What the wall time after the warm-up is spent on, besides mj_step (names for the printout).
_PARTS = {
    "pedestrian model (10 Hz)": (Crowd, "step"),
    "moving MuJoCo's pedestrians": (PedestrianBodies, "sync"),
    "tracker": (PeopleTracker, "observe_many"),  # a control step's samples in one call
    "tracker frames": (PeopleTracker, "frame"),
    "coder and record": (trial_module.TrialSession, "finish"),
}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", type=int, default=4)
    parser.add_argument("--skip-experiment", action="store_true")
    parser.add_argument("--warmup", choices=scenario.WARMUP_MODES)
    args = parser.parse_args()
    loaded = scenario.load()
    if args.warmup is not None:
        loaded = dataclasses.replace(
            loaded, scenario=loaded.scenario.override("trial.warmup", args.warmup)
        )
    print(f"warm-up: {loaded.scenario.trial.warmup}")
    # Most of a trial outside physics is the interpreter's: its build moves every figure
    # (docs/performance.md, the interpreter's row).
    print(f"python: {platform.python_version()} from {sys.base_prefix}")
    world = World(loaded.scenario.hall, n_pedestrians=loaded.scenario.trial.pedestrian_slots)
    watch = Stopwatches()
    originals = {name: getattr(owner, attr) for name, (owner, attr) in _PARTS.items()}
    warm_up = trial_module.TrialSession.warm_up

    def warming(session: trial_module.TrialSession) -> None:
        watch.phase = True
        try:
            warm_up(session)
        finally:
            watch.phase = False

    mujoco.mj_step = watch.wrap("mj_step", _MJ_STEP)
    mujoco.rollout.Rollout.rollout = watch.wrap("mj_step", _ROLLOUT)  # type: ignore[method-assign]
    trial_module.TrialSession.warm_up = watch.wrap("warm-up", warming)
    for name, (owner, attr) in _PARTS.items():
        setattr(owner, attr, watch.wrap(name, originals[name]))
    totals = {"sim": 0.0, "wall": 0.0, "floor": 0.0, "hall": 0.0}
    try:
        for k in range(args.trials):
            for cond in ("proposed", "frontal"):
                before = dict(watch.seconds)
                t0 = time.perf_counter()
                record, _ = run_trial(loaded.scenario, cond, k, 1, world=world)
                wall = time.perf_counter() - t0
                warm = watch.get("warm-up") - before.get(("warm-up", False), 0.0)
                phys = watch.get("mj_step") - before.get(("mj_step", False), 0.0)
                sim = record["robot_time_s"]
                floor = bare_physics(sim, loaded)
                hall = hall_physics(sim, loaded, world.dt)
                for key, value in zip(totals, (sim, wall, floor, hall), strict=True):
                    totals[key] += value
                print(
                    f"{cond:9} trial {k}: {sim:5.1f} s simulated (+{loaded.scenario.trial.warmup_s}"
                    f" s warm-up); wall {wall:5.2f} s = warm-up {warm:4.2f} + mj_step "
                    f"{phys:4.2f} + rest {wall - warm - phys:4.2f}; floors: empty hall {floor:4.2f}"
                    f" s, physics.py's hall {hall:4.2f} s; ratio {wall / hall:4.2f}x over the "
                    f"hall, {wall / floor:4.2f}x over the empty hall, {(wall - warm) / floor:4.2f}x"
                    f" after warm-up; {sim / wall:4.1f} sim s per wall s"
                )
    finally:
        mujoco.mj_step = _MJ_STEP
        mujoco.rollout.Rollout.rollout = _ROLLOUT  # type: ignore[method-assign]
        trial_module.TrialSession.warm_up = warm_up
        for name, (owner, attr) in _PARTS.items():
            setattr(owner, attr, originals[name])
    wall, floor, warm = totals["wall"], totals["floor"], watch.get("warm-up")
    phys = watch.get("mj_step")
    hall = totals["hall"]
    hall_us = hall / (totals["sim"] / world.dt) * 1e6
    print(
        f"all {2 * args.trials} trials: {totals['sim']:.1f} s simulated in {wall:.2f} s wall "
        f"({totals['sim'] / wall:.1f} sim s per wall s). Wall time over physics (goal 1.5x): "
        f"{wall / phys:.2f}x over the trial's own mj_step ({phys:.2f} s), "
        f"{wall / hall:.2f}x over benchmarks/physics.py's hall ({hall_us:.1f} us per step on "
        f"average, each trial's taken beside it: {hall:.2f} s), {wall / floor:.2f}x over an empty "
        f"hall ({floor:.2f} s); "
        f"after the warm-up: {(wall - warm) / phys:.2f}x, {(wall - warm) / hall:.2f}x, "
        f"{(wall - warm) / floor:.2f}x"
    )
    print(f"  {'warm-up (crowd only)':30} {warm:6.2f} s  {warm / wall:4.0%}")
    shown = watch.get("mj_step")
    print(f"  {'mj_step':30} {shown:6.2f} s  {shown / wall:4.0%}")
    for name in _PARTS:
        part = watch.get(name)
        shown += part
        print(f"  {name:30} {part:6.2f} s  {part / wall:4.0%}")
    rest = wall - warm - shown
    print(f"  {'controller, actuators, loop':30} {rest:6.2f} s  {rest / wall:4.0%}")
    memo = world.memo
    print(
        f"  the world's memo replayed {memo.hits} of the {memo.hits + memo.misses} control "
        "steps nobody was watched in (World.advance_alone)"
    )
    shared_pairs(loaded, world, args.trials, {**totals, "phys": phys})
    if not args.skip_experiment:
        paper_size(loaded)
    print(f"trial cost: {wall / phys:.2f}x own physics, {wall / hall:.2f}x hall floor")


def paper_size(loaded: scenario.LoadedScenario) -> None:
    """The paper-size experiment (30 + 30 trials) in wall seconds with 1 and 2 workers."""
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            run_experiment(
                loaded,
                ("proposed", "frontal"),
                30,
                0,
                Path(out),
                workers=workers,
                save_trajectories=False,
                progress=False,
            )
            print(f"30 + 30 trials with {workers} worker(s): {time.perf_counter() - t0:.1f} s")


def shared_pairs(
    loaded: scenario.LoadedScenario, world: World, trials: int, solo: dict[str, float]
) -> None:
    """The same trials as an experiment runs them: both conditions of a trial back to back,
    the second starting from the first's warm-up and pick-up (trial.PrefixCache; the records
    are the same), against each trial on its own, without the stopwatches, alternating, each
    trial's pair followed by its physics.py floor. Each way runs on a world of its own, which
    has run one other trial first (as a batch worker's has, after its first): a world that ran
    the same trial before would replay from its memo the steps it remembers (World.advance_alone)
    and flatter the second run. The floor is the bare physics of every condition's robot time,
    so the shared pick-up's physics, run once, counts twice there. `world`: the stopwatched
    trials' world, whose kind both are."""
    walls = {"alone": 0.0, "shared": 0.0, "hall": 0.0}
    cache = PrefixCache()
    worlds = {}
    for mode in ("alone", "shared"):
        worlds[mode] = World(loaded.scenario.hall, n_pedestrians=world.n_pedestrians)
        for cond in ("proposed", "frontal"):  # a trial none of the measured ones is
            run_trial(loaded.scenario, cond, trials, 1, world=worlds[mode])
    for k in range(trials):
        sim = 0.0
        for mode, prefixes in (("alone", None), ("shared", cache)):
            for cond in ("proposed", "frontal"):
                t0 = time.perf_counter()
                record, _ = run_trial(
                    loaded.scenario, cond, k, 1, world=worlds[mode], prefixes=prefixes
                )
                walls[mode] += time.perf_counter() - t0
                sim += record["robot_time_s"] / 2
        walls["hall"] += hall_physics(sim, loaded, world.dt)
    alone, shared, hall = walls["alone"], walls["shared"], walls["hall"]
    print(
        f"the same {2 * trials} trials without stopwatches, each way on a world of its own: "
        f"{alone:.2f} s wall alone, {shared:.2f} s as pairs sharing their warm-up and pick-up "
        f"({cache.hits} shared, {1 - shared / alone:.0%} less); {solo['sim'] / shared:.1f} sim s "
        f"per wall s; over benchmarks/physics.py's hall taken beside them ({hall:.2f} s): "
        f"{alone / hall:.2f}x alone, {shared / hall:.2f}x shared"
    )


if __name__ == "__main__":
    main()
