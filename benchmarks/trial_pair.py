"""Two checkouts' field-experiment trials by CPU time, trial by trial in lockstep: for comparing
versions on a loaded machine, where runs of benchmarks/trial_cpu.py minutes apart drift by
10-15% with the neighbours' load while a change is worth a few per cent. Each checkout runs
in its own worker process (its own tree first on the path); the workers take the same trial
in turn, the order swapped every trial, so both see the same load.

    python benchmarks/trial_pair.py BEFORE_TREE AFTER_TREE [--trials 12] [--scenario PATH]
        [--python-before PYTHON] [--python-after PYTHON]

The same tree twice with two interpreters (`--python-after`: another environment's python,
with the project's dependencies installed) compares the interpreters' builds instead.

Trials 0..k-1 of every condition of the scenario (default the field experiment; the human
givers' trials with `--scenario scenarios/giver_study.toml`), after trial k to warm the caches, on
one world per worker. Per checkout: the trials' CPU seconds, those of their physics (mj_step
calls and the rollout calls that run some control steps' physics steps in one go) and the
rest; whether the two ran the same trials bit for bit (every record, timing aside, and every
recorded array); then the line `pair: rest X.XXX, total Y.YYY (after over before)`."""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

_WORKER = r"""
import hashlib, json, sys, time
import mujoco
import mujoco.rollout
from handing_sim.sim import scenario
from handing_sim.sim.trial import run_trial
from handing_sim.sim.world import World

physics = [0.0]
mj_step, rollout = mujoco.mj_step, mujoco.rollout.Rollout.rollout

def timed_step(*args):
    t0 = time.process_time()
    try:
        return mj_step(*args)
    finally:
        physics[0] += time.process_time() - t0

def timed_rollout(*args, **kwargs):
    t0 = time.process_time()
    try:
        return rollout(*args, **kwargs)
    finally:
        physics[0] += time.process_time() - t0

mujoco.mj_step, mujoco.rollout.Rollout.rollout = timed_step, timed_rollout
loaded = scenario.load(sys.argv[1] or None)
sc = loaded.scenario
world = World(sc.hall, n_pedestrians=sc.trial.pedestrian_slots, scene=sc.scenario.scene)
# Caches warm on a trial not measured (argv[2]): a world that ran a trial replays from its memo
# the steps it remembers when it runs the same trial again.
run_trial(sc, sc.experiment.conditions[0], int(sys.argv[2]), 1, world=world)
print("ready", flush=True)
for line in sys.stdin:
    trial, condition = line.split()
    p0, t0 = physics[0], time.process_time()
    record, arrays = run_trial(loaded.scenario, condition, int(trial), 1, world=world)
    cpu, phys = time.process_time() - t0, physics[0] - p0
    # What the trial gave, bit for bit: the record (its wall and CPU timing aside), the arrays.
    record.pop("timing", None)
    digest = hashlib.sha256(json.dumps(record, sort_keys=True, default=str).encode())
    for key in sorted(arrays):
        digest.update(key.encode() + arrays[key].tobytes())
    print(json.dumps([cpu, phys, digest.hexdigest()]), flush=True)
"""


def start_worker(
    tree: Path, code: str, *args: str, python: str = sys.executable
) -> subprocess.Popen[str]:
    """A worker process running `code` (with `args`) on the interpreter `python` in checkout
    `tree`, its tree first on the path, once it has said "ready"; it reads one task per line
    and answers one per line."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    worker = subprocess.Popen(
        [python, "-c", code, *args],
        cwd=tree,
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert worker.stdout is not None
    if worker.stdout.readline().strip() != "ready":
        raise RuntimeError(f"{tree}: the worker did not start")
    return worker


def ask(worker: subprocess.Popen[str], task: str) -> object:
    """Give `worker` one task line; its one-line JSON answer."""
    assert worker.stdin is not None and worker.stdout is not None
    worker.stdin.write(task + "\n")
    worker.stdin.flush()
    return json.loads(worker.stdout.readline())


def stop(workers: list[subprocess.Popen[str]]) -> None:
    """Close the workers' input (each then ends) and wait for them."""
    for worker in workers:
        if worker.stdin is not None:
            worker.stdin.close()
        worker.wait()


def add_interpreters(parser: argparse.ArgumentParser) -> None:
    """The pair's interpreter options: each worker's python (default: this one)."""
    for side in ("before", "after"):
        parser.add_argument(
            f"--python-{side}",
            default=sys.executable,
            help=f"the interpreter of the {side} worker (default: this one)",
        )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--trials", type=int, default=12)
    parser.add_argument("--scenario", default="", help="scenario TOML (default: the field's)")
    add_interpreters(parser)
    args = parser.parse_args()
    trees = [args.before.resolve(), args.after.resolve()]
    pythons = [args.python_before, args.python_after]
    scenario_path = str(Path(args.scenario).resolve()) if args.scenario else ""
    workers = [
        start_worker(tree, _WORKER, scenario_path, str(args.trials), python=python)
        for tree, python in zip(trees, pythons, strict=True)
    ]
    from handing_sim.sim import scenario

    conditions = scenario.load(scenario_path or None).scenario.experiment.conditions
    totals = [[0.0, 0.0], [0.0, 0.0]]  # per checkout: CPU s, physics CPU s
    digests = [hashlib.sha256(), hashlib.sha256()]
    try:
        for k in range(args.trials):
            for condition in conditions:
                for i in (0, 1) if k % 2 == 0 else (1, 0):
                    cpu, physics, digest = ask(workers[i], f"{k} {condition}")
                    totals[i][0] += cpu
                    totals[i][1] += physics
                    digests[i].update(digest.encode())
    finally:
        stop(workers)
    for tree, python, (cpu, physics) in zip(trees, pythons, totals, strict=True):
        print(
            f"{tree} ({python}): {len(conditions) * args.trials} trials, {cpu:.2f} CPU s = "
            f"physics {physics:.2f} + rest {cpu - physics:.2f}; {cpu / physics:.2f}x own physics"
        )
    same = digests[0].digest() == digests[1].digest()
    print(f"the same trials, bit for bit: {'yes' if same else 'NO'}")
    (cpu0, phys0), (cpu1, phys1) = totals
    rest, total = (cpu1 - phys1) / (cpu0 - phys0), cpu1 / cpu0
    print(f"pair: rest {rest:.3f}, total {total:.3f} (after over before)")


if __name__ == "__main__":
    main()
