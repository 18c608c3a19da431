"""How much the coder's kappa moves from one batch to another of the same model: batches the
size of the regression guard's (500 trials per condition, tests/regression.py) drawn with
replacement from a larger results folder's trials, each batch's Cohen's kappa between the
coder's reactions and the ground-truth decisions, their mean, standard deviation and central
95%, and how often a batch falls under the guard's floor of 0.8 (docs/testing.md). Also the
kappa over consecutive blocks of the folder's trials.

    handing-sim experiment --trials-per-condition 1000 --seed 2013 --out DIR
    python benchmarks/kappa_spread.py DIR [--draws 2000] [--batch 500] [--block 250]

About 5 s for 2,000 draws."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from handing_sim.studies.experiment import coder_kappa

FLOOR = 0.8  # tests/test_regression.py


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("folder", type=Path, help="a results folder (its trials.jsonl)")
    parser.add_argument("--draws", type=int, default=2000)
    parser.add_argument("--batch", type=int, default=500, help="trials per condition")
    parser.add_argument("--block", type=int, default=250, help="trials per condition")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    with open(args.folder / "trials.jsonl", encoding="utf-8") as f:
        rows = [json.loads(line) for line in f]
    conditions = sorted({r["condition"] for r in rows})
    by = {
        c: sorted((r for r in rows if r["condition"] == c), key=lambda r: r["trial"])
        for c in conditions
    }
    n = min(len(v) for v in by.values())
    print(
        f"{args.folder}: {n} trials per condition ({', '.join(conditions)}), "
        f"kappa {coder_kappa(rows):.3f}"
    )
    blocks = [
        coder_kappa(
            [r for c in conditions for r in by[c] if start <= r["trial"] < start + args.block]
        )
        for start in range(0, n - args.block + 1, args.block)
    ]
    print(f"blocks of {args.block} trials per condition: " + ", ".join(f"{k:.3f}" for k in blocks))
    rng = np.random.default_rng(args.seed)
    draws = np.array(
        [
            coder_kappa(
                [by[c][i] for c in conditions for i in rng.integers(0, len(by[c]), args.batch)]
            )
            for _ in range(args.draws)
        ]
    )
    lo, hi = np.percentile(draws, [2.5, 97.5])
    print(
        f"{args.draws} batches of {args.batch} per condition drawn with replacement: kappa "
        f"{draws.mean():.3f}, standard deviation {draws.std():.3f}, central 95% {lo:.3f} to "
        f"{hi:.3f}; under {FLOOR} in {np.mean(draws < FLOOR):.1%}"
    )


if __name__ == "__main__":
    main()
