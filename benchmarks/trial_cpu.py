"""A field-experiment trial's process CPU time against the CPU time of its own mj_step calls,
for comparing versions on a loaded machine: wall clocks there measure the neighbours as much as
the trial (benchmarks/trial.py gave 3.12x and 3.42x in two runs of the same version on the
project's shared 2-core machine), CPU time much less. Run it for each version alternately
and compare the minima.

    python benchmarks/trial_cpu.py [--trials 6] [--parts] [--shared]

`--trials` k runs trials 0..k-1 of both conditions (after trial k to warm the caches), on one
world. `--parts` also times the stepper's per-step parts (each
wrapper costs about 1 us a call, so the total grows a little). `--shared` lets the two
conditions of a trial share its warm-up and pick-up (trial.PrefixCache), as an experiment runs
them; compare it with a run without it. The last line is always
`trial cpu cost: X.XXx own physics` (CPU seconds of the trials over those of their mj_step and
of the rollout calls that run some control steps' physics steps in one go)."""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import mujoco
import mujoco.rollout

from handing_sim.sim import scenario
from handing_sim.sim import trial as trial_module
from handing_sim.sim.stepper import PedestrianBodies, Stepper
from handing_sim.sim.trial import PrefixCache, run_trial
from handing_sim.sim.world import World

_PARTS = {
    "sync (moving the pedestrians)": (PedestrianBodies, "sync"),
    "begin (a new crowd state)": (PedestrianBodies, "begin"),
    "watched_rows": (Stepper, "watched_rows"),
    "handover rule": (Stepper, "_handover_near"),
}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", type=int, default=6)
    parser.add_argument("--parts", action="store_true")
    parser.add_argument("--shared", action="store_true")
    args = parser.parse_args()
    seconds: dict[str, float] = {}

    def wrap(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*a: Any, **k: Any) -> Any:
            t0 = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                seconds[name] = seconds.get(name, 0.0) + time.process_time() - t0

        return timed

    loaded = scenario.load()
    world = World(loaded.scenario.hall, n_pedestrians=loaded.scenario.trial.pedestrian_slots)
    # Caches warm on a trial not measured: a world that ran a trial replays from its memo the
    # steps it remembers when it runs the same trial again (World.advance_alone).
    run_trial(loaded.scenario, "proposed", args.trials, 1, world=world)
    mj_step, appearance = mujoco.mj_step, trial_module.giver_appearance
    # Some control steps run their physics steps in one rollout call (World.advance_scripted):
    # mj_step's loop, with each step's inputs set; timed as mj_step.
    rollout = mujoco.rollout.Rollout.rollout
    mujoco.rollout.Rollout.rollout = wrap("mj_step", rollout)  # type: ignore[method-assign]
    originals = {name: getattr(owner, attr) for name, (owner, attr) in _PARTS.items()}
    mujoco.mj_step = wrap("mj_step", mj_step)
    if args.parts:
        trial_module.giver_appearance = wrap("giver_appearance", appearance)
        for name, (owner, attr) in _PARTS.items():
            setattr(owner, attr, wrap(name, originals[name]))
    try:
        prefixes = PrefixCache() if args.shared else None
        t0 = time.process_time()
        for k in range(args.trials):
            for condition in ("proposed", "frontal"):
                run_trial(loaded.scenario, condition, k, 1, world=world, prefixes=prefixes)
        cpu = time.process_time() - t0
    finally:
        mujoco.mj_step, trial_module.giver_appearance = mj_step, appearance
        mujoco.rollout.Rollout.rollout = rollout  # type: ignore[method-assign]
        for name, (owner, attr) in _PARTS.items():
            setattr(owner, attr, originals[name])
    phys = seconds.pop("mj_step")
    print(f"{2 * args.trials} trials: {cpu:.2f} CPU s, mj_step {phys:.2f} CPU s")
    for name, value in seconds.items():
        print(f"  {name:32} {value:6.2f} s  {value / cpu:4.0%}")
    print(f"trial cpu cost: {cpu / phys:.2f}x own physics")


if __name__ == "__main__":
    main()
