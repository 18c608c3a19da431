"""The test of the regression guard (tests/regression.py, docs/testing.md): does its band check
fail a deliberately shifted model? The proposed condition of the regression batch (seed 2013,
500 trials) with `decision.beta0` moved off the calibrated value, checked against the recorded
baseline with the same bands tests/test_regression.py applies off the baseline's platform.

    nice -n 10 python benchmarks/regression_power.py [--beta0 1.5] [--out DIR]

Prints the shifted ratio, its move from the baseline, the detectable shift, and the check's
verdict; exits 1 if the shifted model passes the band check (the guard would be blind to it).
About 3.4 minutes on this 2-core machine (500 trials). The shipped model's side is the
regression test itself, which passes the same check.

Measured: --beta0 1.5 moves proposed from the baseline's 266/495 to 223/495 (-8.7 points; the
bands detect 8.3) and fails the band; --beta0 1.0 gives 193/495 (-14.7 points) and fails;
--beta0 2.0 gives 246/495 (-4.0 points) and passes, as a move below the detectable shift must
off the baseline's platform (on it, the records' hash fails it)."""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import tempfile
from pathlib import Path

from handing_sim.pedestrians.calibrated import default_params

# The guard's own modules, from tests/ (test code, not dependencies of the package).
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
bands = importlib.import_module("bands")
regression = importlib.import_module("regression")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--beta0", type=float, default=1.5, help="the shifted intercept")
    parser.add_argument("--out", type=Path, default=None, help="keep (or resume) the run here")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    baseline = json.loads(regression.BASELINE.read_text(encoding="utf-8"))
    shipped = default_params()
    params = shipped.with_values({"decision.beta0": args.beta0})
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out if args.out is not None else Path(tmp)
        summary = regression.run(out, args.workers, ("proposed",), params)
    base = baseline["conditions"]["proposed"]
    new = summary["conditions"]["proposed"]
    move = new["received"] / new["trials"] - base["received"] / base["trials"]
    detects = bands.detectable_shift(
        base["received"], base["trials"], new["trials"], regression.CONFIDENCE
    )
    problems = regression.check({"conditions": {"proposed": base}}, summary)
    print(
        f"decision.beta0 {shipped.value('decision.beta0'):.2f} -> {args.beta0:.2f}: proposed "
        f"{new['received']}/{new['trials']} against the baseline's "
        f"{base['received']}/{base['trials']}, a move of {move:+.1%} (the bands detect "
        f"{detects:.1%})"
    )
    for line in problems:
        print("  outside the band:", line)
    if not problems:
        print("the shifted model PASSES the band check: the guard is blind to it")
        raise SystemExit(1)
    print("the shifted model fails the band check, as it should")


if __name__ == "__main__":
    main()
