"""How squarely the frontal robot faces its target in a results folder's field trials: the
heading error (deg) from the robot's heading to its target's true position at the arm's start
and at the first step after it at which the base is at rest (under 0.03 m/s), per frontal
trial, from the saved trajectories (`handing-sim experiment --save-trajectories`).

    python benchmarks/frontal_heading.py FOLDER [BEFORE_FOLDER]

With a second folder of the same scenario and seed (another version's run), the trials are
paired by number and the change is tested with the Wilcoxon signed-rank test (scipy) on the
errors and McNemar's exact test on the share over 15 deg (the tolerance of
tests/test_frontal.py's head-on meetings)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
from scipy import stats

from handing_sim.analysis.replay import track_path
from handing_sim.analysis.report import load_recording
from handing_sim.core.results_folder import load_records

REST_SPEED = 0.03  # m/s, as tests/test_frontal.py judges the base at rest
TOLERANCE_DEG = 15.0


def _error_at(robot: np.ndarray, people: np.ndarray, target: np.ndarray, k: int) -> float | None:
    """The heading error (deg) at step k to the person the controller targets then."""
    pid = target[k]
    if pid < 0:
        return None
    rows = people[(people[:, 0] == k) & (people[:, 1] == pid)]
    if not len(rows):
        return None
    x, y, yaw = robot[k]
    bearing = math.atan2(rows[0, 3] - y, rows[0, 2] - x)
    return abs(math.degrees(math.remainder(bearing - yaw, 2 * math.pi)))


def heading_errors(folder: Path) -> dict[int, tuple[float | None, float | None]]:
    """Per frontal trial whose arm started: (error at the arm's start, error at first rest)."""
    out = {}
    for (condition, trial), record in load_records(folder).items():
        if condition != "frontal" or record.t_armstart is None:
            continue
        z = load_recording(track_path(folder, condition, trial))
        t, robot, people, target = z["t"], z["robot"], z["people"], z["target"]
        k = int(np.argmin(np.abs(t - record.t_armstart)))
        speed = np.r_[np.hypot(*np.diff(robot[:, :2], axis=0).T) / np.diff(t), 0.0]
        rest = next((j for j in range(k, len(t)) if speed[j] < REST_SPEED), None)
        out[trial] = (
            _error_at(robot, people, target, k),
            None if rest is None else _error_at(robot, people, target, rest),
        )
    return out


def _describe(errors: np.ndarray) -> str:
    return (
        f"median {np.median(errors):.1f} deg, 90th percentile {np.percentile(errors, 90):.1f}, "
        f"over {TOLERANCE_DEG:.0f} deg {np.mean(errors > TOLERANCE_DEG):.3f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("before", type=Path, nargs="?")
    args = parser.parse_args()
    after = heading_errors(args.folder)
    before = heading_errors(args.before) if args.before else None
    for i, moment in enumerate(("at the arm's start", "at the first rest after it")):
        if before is None:
            errors = np.array([e[i] for e in after.values() if e[i] is not None])
            print(f"{moment}: {len(errors)} trials, {_describe(errors)}")
            continue
        pairs = [
            (before[k][i], after[k][i])
            for k in sorted(set(before) & set(after))
            if before[k][i] is not None and after[k][i] is not None
        ]
        b, a = np.array(pairs).T
        over_b, over_a = b > TOLERANCE_DEG, a > TOLERANCE_DEG
        gained, lost = int(np.sum(~over_b & over_a)), int(np.sum(over_b & ~over_a))
        mcnemar = stats.binomtest(min(gained, lost), gained + lost).pvalue if gained + lost else 1.0
        print(
            f"{moment}: {len(pairs)} paired trials; before {_describe(b)}; after {_describe(a)}; "
            f"Wilcoxon p {stats.wilcoxon(a, b).pvalue:.2g}; over {TOLERANCE_DEG:.0f} deg "
            f"{lost} trials fewer and {gained} more (McNemar exact p {mcnemar:.2g})"
        )


if __name__ == "__main__":
    main()
