"""Soak: 500 trials in one worker process, resident memory after every 50 (no growth beyond a
few MB but the world's memo of control steps, which stops at 4,096 steps, about 12 MB: nothing
else is kept per trial in memory).

    python benchmarks/soak.py [--trials 500]
"""

from __future__ import annotations

import argparse
import resource

from handing_sim.sim import scenario
from handing_sim.sim.trial import run_trial
from handing_sim.sim.world import World


def rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", type=int, default=500)
    args = parser.parse_args()
    loaded = scenario.load()
    world = World(loaded.scenario.hall, n_pedestrians=loaded.scenario.trial.pedestrian_slots)
    first = None
    for k in range(args.trials):
        run_trial(loaded.scenario, ("proposed", "frontal")[k % 2], k // 2, 5, world=world)
        if (k + 1) % 50 == 0:
            now = rss_mb()
            first = first if first is not None else now
            print(f"after {k + 1:4d} trials: RSS {now:7.1f} MB ({now - first:+.1f} MB since 50)")


if __name__ == "__main__":
    main()
