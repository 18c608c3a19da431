"""The crowd's 10 Hz step alone at field size: `Crowd.step` for a few people (about 4 at the
default rate) walking past a robot giver that walks across the hall holding out a flyer, by CPU
time, with nothing else running in the process. For comparing versions of the pedestrian model
at the size of the field trials, where a trial's own benchmark (benchmarks/trial_pair.py) sees
the crowd's share drowned in the physics' noise on a loaded machine.

    PYTHONPATH=TREE python benchmarks/field_crowd_step.py [--rate 9] [--seeds 3] [--repeats 3]

Per seed, one crowd of `--rate` groups arriving per minute (4 people placed at the start), 400 steps
(40 s); the line printed is the CPU seconds of all seeds' steps (min over `--repeats`), the
microseconds per step and the mean number of people in the hall. To compare two checkouts, run
it in each in turn several times (alternated) and compare the minima: the same seeds give both
the same people and the same work (the model is bit for bit the same)."""

from __future__ import annotations

import argparse
import time

import numpy as np

from handing_sim.core.geometry import Geometry
from handing_sim.pedestrians.crowd import Crowd
from handing_sim.pedestrians.flows import FlowConfig
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.pedestrians.percept import GiverAppearance

STEPS = 400


def _giver(t: float, xy: np.ndarray, v: np.ndarray) -> GiverAppearance:
    """A robot at `xy` moving at `v`, facing +x with the flyer held out to its right."""
    hand = np.array([xy[0] + 0.4, xy[1] - 0.2, 1.05])
    return GiverAppearance(
        t, xy.copy(), v.copy(), 0.0, 0.3, np.array([xy[0], xy[1], 1.1]),
        np.array([1.0, 0.0, 0.0]), hand, hand.copy(), True, 0.4, (t - 0.5,), True,
    )  # fmt: skip


def run(rate: float, seed: int) -> tuple[float, int]:
    """CPU seconds of one crowd's steps, and the person-steps taken."""
    crowd = Crowd(
        Geometry(approach=5.0),
        FlowConfig(rate_midday=rate, pair_share=0.4),
        PedestrianParams(),
        np.random.default_rng(seed),
        30,
        "midday",
    )
    crowd.populate(0.0, 4)
    robot, v = np.array([-3.0, -0.5]), np.array([0.3, 0.05])
    people = 0
    t0 = time.process_time()
    for k in range(STEPS):
        t = k * 0.1
        people += len(crowd.step(t, _giver(t, robot, v), robot, v))
        robot = robot + v * 0.1
    return time.process_time() - t0, people


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=9.0, help="groups arriving per minute")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    best, people = float("inf"), 0
    for _ in range(args.repeats):
        runs = [run(args.rate, seed) for seed in range(args.seeds)]
        best = min(best, sum(r[0] for r in runs))
        people = sum(r[1] for r in runs)
    steps = STEPS * args.seeds
    print(f"crowd step: {best:.4f} CPU s, {1e6 * best / steps:.1f} us per step, "
          f"{people / steps:.2f} people")  # fmt: skip


if __name__ == "__main__":
    main()
