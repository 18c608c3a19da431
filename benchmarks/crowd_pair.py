"""Two checkouts' crowd steps in lockstep, at 0.3 people per m^2 (`benchmarks/pedestrians.py`'s
open area, walkers crossing to the far side and back, the robot standing in it): what
`benchmarks/trial_pair.py` is for trials, for the pedestrian model alone. Each checkout runs in
its own worker process (its own tree first on the path); the workers take the same crowd in
turn, the order swapped every round, and the fastest of the rounds counts for each, so both
see the same load. Each worker first steps a crowd untimed, so that imports and the compiled
ORCA's kernels are loaded.

    python benchmarks/crowd_pair.py BEFORE_TREE AFTER_TREE [--sizes 30,100,300] [--rounds 4]
        [--python-before PYTHON] [--python-after PYTHON]

Per size: ms per 0.1 s step for each checkout, whether the two walked the same crowd bit for
bit (where everyone ended and every record: a change that keeps the floats must print yes),
then the line `N people: after / before X.XXX`."""

from __future__ import annotations

import argparse
import runpy
from pathlib import Path

_WORKER = r"""
import hashlib, json, sys
sys.path.insert(0, "benchmarks")
import pedestrians

made = []


class Kept(pedestrians.Crowd):  # the crowd a run stepped, to fingerprint afterwards
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        made.append(self)


pedestrians.Crowd = Kept


def fingerprint(crowd):
    # Where everyone ended and every record of the run (the behaviour and deflection logs,
    # decisions and times): the same crowd, bit for bit, prints the same.
    state = crowd.state()
    digest = hashlib.sha256(state.xy.tobytes() + state.vel.tobytes())
    digest.update(repr(sorted(crowd.log.items())).encode())
    return digest.hexdigest()


pedestrians.STEPS = 60
area = pedestrians._open_area(30)
pedestrians._bench(area, 30, rate=30 * 60 / (area.length / 1.3))  # untimed: loads everything
print("ready", flush=True)
for line in sys.stdin:
    n = int(line)
    area = pedestrians._open_area(n)
    ms, _ = pedestrians._bench(area, n, rate=n * 60 / (area.length / 1.3))
    print(json.dumps([ms, fingerprint(made.pop())]), flush=True)
"""
# The workers are started, asked and stopped as benchmarks/trial_pair.py does it.
_pair = runpy.run_path(str(Path(__file__).with_name("trial_pair.py")))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--sizes", default="30,100,300")
    parser.add_argument("--rounds", type=int, default=4)
    _pair["add_interpreters"](parser)
    args = parser.parse_args()
    trees = [args.before.resolve(), args.after.resolve()]
    sizes = [int(s) for s in args.sizes.split(",")]
    pythons = [args.python_before, args.python_after]
    workers = [
        _pair["start_worker"](tree, _WORKER, python=python)
        for tree, python in zip(trees, pythons, strict=True)
    ]
    best: dict[tuple[int, int], float] = {}
    prints: dict[tuple[int, int], set[str]] = {}
    try:
        for r in range(args.rounds):
            for n in sizes:
                for i in (0, 1) if r % 2 == 0 else (1, 0):
                    ms, digest = _pair["ask"](workers[i], str(n))
                    best[i, n] = min(best.get((i, n), ms), ms)
                    prints.setdefault((i, n), set()).add(digest)
    finally:
        _pair["stop"](workers)
    for n in sizes:
        before, after = best[0, n], best[1, n]
        print(f"{n} people: before {before:.2f}, after {after:.2f} ms per step")
        same = prints[0, n] == prints[1, n] and len(prints[0, n]) == 1
        print(f"{n} people: the same crowd, bit for bit: {'yes' if same else 'NO'}")
        print(f"{n} people: after / before {after / before:.3f}")


if __name__ == "__main__":
    main()
