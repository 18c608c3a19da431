"""Where a field trial's wall time goes, phase by phase: the warm-up and pick-up (the prefix),
the steps while the robot waits for a target (its controller has none), and the steps of the
interaction (from the target's choice to the end of the post-roll); in each, the share of the
crowd's step, of the stepper with MuJoCo, of the tracker (its samples and frames) and of the
controller (with the frame it is shown).

    python benchmarks/trial_phases.py [--trials 12] [--seed 0]

Trials 1..k of both conditions, each on its own (no shared prefix), on one world after a
trial that warms the caches; the parts are timed by wrapping their methods (the wrappers' own
cost is in the figures, a few microseconds per call; the frames the controller is shown count
in both the tracker's share and the controller's). Since the conditions of a trial share
the prefix in a batch (`trial.PrefixCache`), a batch spends about half the prefix time shown
here per trial."""

from __future__ import annotations

import argparse
import collections
import runpy
from pathlib import Path
from typing import Any

from handing_sim.pedestrians.crowd import Crowd
from handing_sim.sim import episode, scenario
from handing_sim.sim import trial as trial_module
from handing_sim.sim.stepper import Stepper
from handing_sim.sim.tracker import PeopleTracker
from handing_sim.sim.world import World
from handing_sim.studies.workers import FIRST_POOL

Stopwatches = runpy.run_path(str(Path(__file__).with_name("trial.py")))["Stopwatches"]

PARTS = (
    (Crowd, "step", "crowd"),
    (Stepper, "control_step", "stepper and MuJoCo"),
    (PeopleTracker, "observe_many", "tracker"),
    (PeopleTracker, "frame", "tracker"),
    (trial_module.ControllerTask, "before_step", "controller (with its frame)"),
)
PHASES = (("prefix", "trial"), ("waiting", "step"), ("interaction", "step"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=12)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    sc = scenario.load().scenario
    world = World(sc.hall, n_pedestrians=min(FIRST_POOL, sc.trial.pedestrian_slots))
    trial_module.run_trial(sc, sc.experiment.conditions[0], 0, args.seed, world=world)
    watch = Stopwatches()
    count: collections.Counter[str] = collections.Counter()
    for cls, name, label in PARTS:
        setattr(cls, name, watch.wrap(label, getattr(cls, name)))
    step = watch.wrap("all", episode.Episode.step)
    start = watch.wrap("all", trial_module.TrialSession.start)

    def phased_step(self: episode.Episode, *a: Any, **k: Any) -> Any:
        controller = self.task.controller  # type: ignore[attr-defined]
        waiting = controller.target_track_id is None and not controller.finished
        watch.phase = "waiting" if waiting else "interaction"
        count[watch.phase] += 1
        return step(self, *a, **k)

    def phased_start(self: trial_module.TrialSession, *a: Any, **k: Any) -> Any:
        watch.phase = "prefix"
        count["prefix"] += 1
        return start(self, *a, **k)

    episode.Episode.step = phased_step  # type: ignore[method-assign]
    trial_module.TrialSession.start = phased_start  # type: ignore[method-assign]
    for k in range(1, args.trials + 1):
        for condition in sc.experiment.conditions:
            trial_module.run_trial(sc, condition, k, args.seed, world=world)
    total = sum(watch.get("all", p) for p, _ in PHASES)
    print(f"{2 * args.trials} field trials (seed {args.seed}), {total:.2f} s in all")
    for p, unit in PHASES:
        all_ = watch.get("all", p)
        print(
            f"  {p}: {all_:.2f} s ({all_ / total:.0%}), {count[p]} {unit}s, "
            f"{all_ / max(count[p], 1) * 1e3:.2f} ms per {unit}"
        )
        for label in dict.fromkeys(label for _, _, label in PARTS):
            if (label, p) in watch.seconds:
                print(f"    {label:28s} {watch.get(label, p) / all_:4.0%}")


if __name__ == "__main__":
    main()
