"""CI guard on the success ratios (tests/regression.py, docs/testing.md): the field experiment
at seed 2013 with 500 trials per condition, against tests/regression_baseline.json.

On the platform the baseline was made on (CI installs it from tests/constraints.txt) the records
must hash the same as the baseline's: any change to what the simulation produces fails. On any
other platform the floats, and so the trials, differ, and the new batch is checked as an
independent sample: each success ratio, each reaction's share and the difference between the
conditions (in success and in avoidance) against the baseline's, with bands from both batches'
sampling error (Jeffreys intervals combined by MOVER, tests/bands.py).

What the bands detect there: at 500 + 500 trials a condition's success ratio that moved by 8.2
points or more from the baseline's fails its 99% band (7.0 points for a ratio near 0.2; at the
baseline's own ratios, proposed 266/495 and frontal 231/500, 8.3 and 8.2 points, recorded as
`detectable_shift` and recomputed by a test below), and so does a difference between the
conditions that moved by 11.3 points or more. Smaller moves pass there; on the baseline's
platform every move fails. Off it, a batch of the unchanged model trips some band in about 4%
of runs, and falls under the coder's kappa floor of 0.8 rarely (docs/testing.md). The
simulation is free to disagree with the paper's prediction: the test compares the simulation
with itself, never with the paper."""

import json

import pytest
from bands import combination, detectable_shift
from regression import (
    BASELINE,
    CONDITIONS,
    CONFIDENCE,
    SEED,
    TRIALS,
    check,
    platform_signature,
    records_digest,
    run,
)

from handing_sim.core.reactions import REACTIONS


def baseline() -> dict:
    return json.loads(BASELINE.read_text())


def summary_of(counts: dict[str, tuple[int, dict[str, int]]], n: int = TRIALS) -> dict:
    """A run summary holding only what `check` reads: per condition (received, reactions)."""
    return {
        "conditions": {
            c: {"trials": n, "received": k, "reactions": reactions, "no_target": 0}
            for c, (k, reactions) in counts.items()
        }
    }


def test_the_baseline_is_the_batch_this_guard_runs():
    base = baseline()
    assert (base["seed"], base["trials_per_condition"]) == (SEED, TRIALS)
    assert tuple(base["conditions"]) == tuple(sorted(CONDITIONS))
    for c, s in base["conditions"].items():
        assert s["trials"] + s["no_target"] == TRIALS, c
        assert sum(s["reactions"].values()) == s["trials"], c


def test_the_stated_detectable_shift_is_what_the_bands_give():
    # The module docstring's figures. By hand (normal approximation): one ratio p at 500 + 500
    # fails its 99% band when it moved by 2.576 * sqrt(2 p (1 - p) / 500), 8.15 points at
    # p = 0.5 and 6.5 at p = 0.2; a difference of two such ratios moves sqrt(2) times as far,
    # 11.3 points at p = 0.4. The Jeffreys/MOVER bands, in whole trials of 500:
    assert detectable_shift(250, 500, 500, CONFIDENCE) == pytest.approx(41 / 500)
    assert detectable_shift(100, 500, 500, CONFIDENCE) == pytest.approx(35 / 500)
    gap = combination([(1, 200, 500), (-1, 200, 500), (-1, 200, 500), (1, 200, 500)], CONFIDENCE)
    assert gap.hi == pytest.approx(0.1125, abs=5e-4)
    # The baseline records the figure at its own ratios; it is the bands' figure.
    base = baseline()
    for c, s in base["conditions"].items():
        assert base["detectable_shift"][c] == pytest.approx(
            detectable_shift(s["received"], s["trials"], s["trials"], CONFIDENCE), abs=1e-4
        )
        assert 0.07 <= base["detectable_shift"][c] <= 0.085, c


def test_the_bands_pass_the_baseline_itself_and_fail_a_shift_of_ten_points():
    base = baseline()
    same = {"conditions": base["conditions"]}
    assert check(base, same) == []

    def moved(proposed: int, frontal: int) -> dict:
        """The baseline's counts with that many more received per condition, moved over from
        "passed_by" to "kept_walking"."""
        out = json.loads(json.dumps(same))
        for cond, k in (("proposed", proposed), ("frontal", frontal)):
            s = out["conditions"][cond]
            s["received"] += k
            s["reactions"]["passed_by"] -= k
            s["reactions"]["kept_walking"] += k
        return out

    # 50 more of about 500 received in the proposed condition (+10 points): its ratio fails.
    problems = check(base, moved(50, 0))
    assert any(line.startswith("proposed success") for line in problems), problems
    assert not any(line.startswith("frontal") for line in problems), problems
    # 30 more in one condition and 30 fewer in the other: each ratio moved 6 points, inside its
    # band, but the difference between them moved 12 points and fails.
    problems = check(base, moved(30, -30))
    assert [line.split(":")[0] for line in problems] == [
        "proposed - frontal difference in success"
    ], problems


def test_an_empty_category_has_a_real_band():
    # A reaction nobody showed in the baseline: 3 of 500 in a new batch pass, 12 of 500 fail (a
    # band of binomial quantiles around 0/500 is [0, 0] and would fail on the first one).
    reactions = {r.value: 0 for r in REACTIONS}
    half = TRIALS // 2
    base = summary_of({"proposed": (half, {**reactions, "kept_walking": half, "passed_by": half})})

    def with_turned_back(k: int) -> dict:
        shares = {**reactions, "kept_walking": half, "passed_by": half - k, "turned_back": k}
        return summary_of({"proposed": (half + k, shares)})

    assert check(base, with_turned_back(3)) == []
    problems = check(base, with_turned_back(12))
    assert [line.split(" ")[1] for line in problems] == ["turned_back"], problems


@pytest.mark.slow
def test_success_ratios_stay_within_the_baseline_band(tmp_path):
    base = baseline()
    summary = run(tmp_path)
    for cond, s in summary["conditions"].items():
        assert s["failed"] == 0, f"{cond}: {s['failed']} trial(s) failed"
        assert s["trials"] + s["no_target"] == TRIALS, (cond, s["trials"], s["no_target"])
    problems = check(base, summary)
    assert not problems, "\n".join(problems)
    # The coder's agreement with the ground-truth decisions: Cohen's kappa of at least 0.8
    # (docs/model.md section 6; the paper's human coders reached 0.869).
    assert summary["coder_kappa"] >= 0.8, summary["coder_kappa"]
    here = platform_signature(summary["packages"])
    if here == base["made_on"]:
        assert records_digest(tmp_path) == base["records_sha256"], (
            "the records differ from the baseline's on the platform it was made on: the "
            f"simulation changed (regenerate with `{base['how_to_regenerate']}` if on purpose)"
        )
    else:
        print(f"\nnot the baseline's platform (bands only): {here} vs {base['made_on']}")
