"""Are two versions of the simulator the same model, statistically? For a change that alters
the floats (a vectorised step, a drawn warm-up), run both versions on the same seeds, paired
trial by trial, and test:

- each condition's success ratio: equivalence within +-7 points (TOST on the paired
  differences), and McNemar's exact test of the paired successes;
- each reaction category per condition: Fisher's exact test (the sparse categories included);
- the pedestrians' walking speed and path deviation over all people filmed: two-sample KS;
- Holm's correction across the family of difference tests, and across the two TOSTs.

It also reports, outside the verdict, the coder's agreement with the ground truth (Cohen's
kappa) in each version over the paired trials, with a paired bootstrap interval of the
difference, and over the regression batch's trials: tests/test_regression.py asks for 0.8
there, on one sample, which a change that keeps the model can miss by chance (docs/testing.md).

    python benchmarks/equivalence.py --old REF --trials 1000 --out DIR [--new REF] [--seed 2013]

`--old`/`--new` name git revisions (the new default: the working tree); each is checked out
into a temporary worktree and run through its own CLI (`python -m handing_sim.cli experiment`),
so each version runs its own code. A version's results folder under DIR resumes like any
experiment. The Table 1 check (`python benchmarks/givers_table1.py --trials 100`) and the
validation suite (`handing-sim validation`) are run on the new version separately.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy import stats
from statsmodels.stats.contingency_tables import mcnemar
from statsmodels.stats.multitest import multipletests
from statsmodels.stats.weightstats import ttost_paired

from handing_sim.core.reactions import REACTIONS
from handing_sim.studies.experiment import coder_kappa

ROOT = Path(__file__).resolve().parents[1]
MARGIN = 0.07  # points of success ratio, each condition
# tests/regression.py's batch: the first 500 trials of each condition at seed 2013, on which the
# regression guard requires the coder's kappa to be at least 0.8.
REGRESSION_TRIALS, REGRESSION_SEED, KAPPA_FLOOR = 500, 2013, 0.8
BOOTSTRAP = 2000  # resamples of the paired trials for the kappa difference's interval


def run_version(rev: str | None, out: Path, trials: int, seed: int, workers: int) -> Path:
    """Run (or resume) the experiment of revision `rev` (None: the working tree) into `out`."""
    with tempfile.TemporaryDirectory(prefix="equivalence-") as tmp:
        tree = ROOT
        if rev is not None:
            tree = Path(tmp) / "tree"
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), rev],
                check=True,
                capture_output=True,
            )
        try:
            env = {**os.environ, "PYTHONPATH": str(tree)}
            cmd = [
                sys.executable,
                "-m",
                "handing_sim.cli",
                "experiment",
                "--trials-per-condition",
                str(trials),
                "--seed",
                str(seed),
                "--workers",
                str(workers),
                "--save-trajectories",
                "--quiet",
                "--out",
                str(out),
            ]
            subprocess.run(cmd, check=True, env=env, cwd=tree, stdout=subprocess.DEVNULL)
        finally:
            if rev is not None:
                subprocess.run(
                    ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)],
                    check=False,
                    capture_output=True,
                )
    return out


def records(folder: Path) -> dict[tuple[str, int], dict]:
    out = {}
    with open(folder / "trials.jsonl", encoding="utf-8") as f:
        for line in f:
            r = json.loads(line)
            if r.get("status") == "ok":
                out[(r["condition"], r["trial"])] = r
    return out


def walker_measures(folder: Path, keys: list[tuple[str, int]]) -> tuple[np.ndarray, np.ndarray]:
    """Per person filmed for at least 2 s: mean speed (path length over time) and path
    deviation (the largest distance from the chord joining the first and last positions)."""
    speeds, deviations = [], []
    for cond, trial in keys:
        path = folder / "trajectories" / f"{cond}_{trial:05d}.npz"
        if not path.exists():
            continue
        with np.load(path, allow_pickle=False) as z:
            people, t = z["people"], z["t"]
        dt = float(t[1] - t[0]) if len(t) > 1 else 0.1
        for pid in np.unique(people[:, 1]):
            xy = people[people[:, 1] == pid][:, 2:4]
            if len(xy) * dt < 2.0:
                continue
            steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
            speeds.append(steps.sum() / ((len(xy) - 1) * dt))
            chord = xy[-1] - xy[0]
            length = np.linalg.norm(chord)
            if length > 1e-6:
                rel = xy - xy[0]
                deviations.append(
                    np.abs(rel[:, 0] * chord[1] - rel[:, 1] * chord[0]).max() / length
                )
    return np.asarray(speeds), np.asarray(deviations)


def coder_agreement(
    a: dict[tuple[str, int], dict], b: dict[tuple[str, int], dict], keys: list
) -> list[str]:
    """The coder's agreement with the ground-truth decisions (Cohen's kappa) in each version,
    over the paired trials both coded, with a paired bootstrap interval for the difference; and
    over the regression batch's trials, where tests/test_regression.py asks for 0.8. Reported,
    not tested: the family above is the issue's, and the regression guard applies its floor."""
    coded = [k for k in keys if a[k].get("reaction_truth") and b[k].get("reaction_truth")]
    if not coded:
        return []
    old = [a[k] for k in coded]
    new = [b[k] for k in coded]
    k_old, k_new = coder_kappa(old), coder_kappa(new)
    rng = np.random.default_rng(0)
    diffs = []
    for _ in range(BOOTSTRAP):
        pick = rng.integers(0, len(coded), len(coded))
        diffs.append(coder_kappa([new[i] for i in pick]) - coder_kappa([old[i] for i in pick]))
    lo, hi = np.percentile(diffs, [2.5, 97.5])
    lines = [
        f"coder kappa (not part of the verdict): old {k_old:.3f}, new {k_new:.3f} over "
        f"{len(coded)} paired coded trials; new - old {k_new - k_old:+.3f} (paired bootstrap "
        f"95% {lo:+.3f} to {hi:+.3f})"
    ]
    batch = [k for k in coded if k[1] < REGRESSION_TRIALS]
    rest = [k for k in coded if k[1] >= REGRESSION_TRIALS]
    if batch and rest:
        on_batch = [coder_kappa([v[k] for k in batch]) for v in (a, b)]
        on_rest = [coder_kappa([v[k] for k in rest]) for v in (a, b)]
        lines.append(
            f"  on the regression batch's trials (0-{REGRESSION_TRIALS - 1}; its floor "
            f"{KAPPA_FLOOR} at seed {REGRESSION_SEED}): old {on_batch[0]:.3f}, new "
            f"{on_batch[1]:.3f}; on the others: old {on_rest[0]:.3f}, new {on_rest[1]:.3f}"
        )
    return lines


def compare(old: Path, new: Path) -> dict:
    a, b = records(old), records(new)
    keys = sorted(set(a) & set(b))
    conditions = sorted({c for c, _ in keys})
    tests: list[tuple[str, float]] = []
    tost: list[tuple[str, float, float, float]] = []
    lines = [f"paired trials (both versions ran them): {len(keys)}"]
    for cond in conditions:
        ks = [k for k in keys if k[0] == cond]
        x_old = np.array([bool(a[k]["received"]) for k in ks], dtype=float)
        x_new = np.array([bool(b[k]["received"]) for k in ks], dtype=float)
        diff = float(x_new.mean() - x_old.mean())
        if np.ptp(x_new - x_old) == 0:  # every pair differs alike (bit for bit: not at all)
            p_tost = 0.0 if abs(diff) < MARGIN else 1.0
        else:
            p_tost = ttost_paired(x_new, x_old, -MARGIN, MARGIN)[0]
        tost.append((cond, diff, float(p_tost), len(ks)))
        table = [
            [int(((x_old == 1) & (x_new == 1)).sum()), int(((x_old == 1) & (x_new == 0)).sum())],
            [int(((x_old == 0) & (x_new == 1)).sum()), int(((x_old == 0) & (x_new == 0)).sum())],
        ]
        tests.append(
            (
                f"{cond}: success, McNemar exact (discordant {table[0][1]}/{table[1][0]})",
                float(mcnemar(table, exact=True).pvalue),
            )
        )
        lines.append(
            f"{cond}: success old {x_old.mean():.3f}, new {x_new.mean():.3f} (n {len(ks)})"
        )
        for reaction in (r.value for r in REACTIONS):
            n_old = sum(a[k]["reaction"] == reaction for k in ks)
            n_new = sum(b[k]["reaction"] == reaction for k in ks)
            p = stats.fisher_exact([[n_old, len(ks) - n_old], [n_new, len(ks) - n_new]])[1]
            tests.append((f"{cond}: {reaction} {n_old} -> {n_new}, Fisher exact", float(p)))
    s_old, d_old = walker_measures(old, keys)
    s_new, d_new = walker_measures(new, keys)
    for name, x, y in (("walking speed", s_old, s_new), ("path deviation", d_old, d_new)):
        if len(x) and len(y):
            p = float(stats.ks_2samp(x, y).pvalue)
            tests.append(
                (
                    f"{name}: median {np.median(x):.3f} -> {np.median(y):.3f} "
                    f"({len(x)} / {len(y)} people), KS",
                    p,
                )
            )
    lines.extend(coder_agreement(a, b, keys))
    reject, p_holm, _, _ = multipletests([p for _, p in tests], method="holm")
    eq_reject, eq_holm, _, _ = multipletests([t[2] for t in tost], method="holm")
    lines.append(f"equivalence (TOST, margin +-{MARGIN:.2f}, Holm over {len(tost)}):")
    for (cond, diff, p, _n), ok, ph in zip(tost, eq_reject, eq_holm, strict=True):
        verdict = "equivalent" if ok else "NOT shown equivalent"
        lines.append(f"  {cond}: new - old {diff:+.3f}, p {p:.2g} (Holm {ph:.2g}): {verdict}")
    lines.append(f"differences (Holm over {len(tests)} tests; a difference at p_Holm < 0.05):")
    for (label, p), rej, ph in zip(tests, reject, p_holm, strict=True):
        lines.append(f"  {label}: p {p:.3g}, Holm {ph:.3g}{'  DIFFERENT' if rej else ''}")
    same = bool(all(eq_reject) and not any(reject))
    lines.append(f"verdict: {'the same model' if same else 'NOT shown to be the same model'}")
    return {"text": "\n".join(lines), "same": same}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--old", required=True, help="git revision of the old version")
    parser.add_argument("--new", default=None, help="git revision (default: the working tree)")
    parser.add_argument("--old-folder", type=Path, help="use this results folder for --old")
    parser.add_argument("--trials", type=int, default=1000, help="per condition")
    parser.add_argument("--seed", type=int, default=2013)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    old = args.old_folder or run_version(
        args.old, args.out / "old", args.trials, args.seed, args.workers
    )
    new = run_version(args.new, args.out / "new", args.trials, args.seed, args.workers)
    result = compare(old, new)
    print(
        f"python benchmarks/equivalence.py --old {args.old} --trials {args.trials} "
        f"--seed {args.seed}"
    )
    print(result["text"])
    return 0 if result["same"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
