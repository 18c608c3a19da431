"""Calibration: the objective on a hand-checked case, the pipeline end to end with resumption,
the design's seeding, and the calibrated-parameters file's validation."""

import json
import math

import pytest

from handing_sim.core.errors import UserError
from handing_sim.core.seeding import evaluation_seed
from handing_sim.pedestrians.calibrated import PRIORS, load_calibrated
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.sim import scenario
from handing_sim.studies.calibration import calibrate, log_likelihood
from handing_sim.studies.giver_study import STRATEGIES, observed_table


def test_observed_table_is_table_1():
    obs = observed_table()
    assert [(obs[s].received, obs[s].trials) for s in STRATEGIES] == [
        (21, 99),
        (58, 176),
        (5, 20),
        (76, 105),
    ]


def test_objective_hand_checked():
    # Simulated 1/1 in every strategy: p = (1 + 0.5) / (1 + 1) = 0.75 for all four.
    p = 0.75
    expected = sum(
        math.log(math.comb(n, k)) + k * math.log(p) + (n - k) * math.log(1 - p)
        for k, n in [(21, 99), (58, 176), (5, 20), (76, 105)]
    )
    assert log_likelihood({s: (1, 1) for s in STRATEGIES}) == pytest.approx(expected)


def test_objective_prefers_the_observed_ratios():
    obs = observed_table()
    exact = log_likelihood({s: (obs[s].received, obs[s].trials) for s in STRATEGIES})
    flat = log_likelihood({s: (40, 100) for s in STRATEGIES})
    assert exact > flat


def test_calibrated_names_have_priors():
    assert set(PedestrianParams().calibrated_names()) == set(PRIORS)
    assert len(PRIORS) <= 4


@pytest.mark.slow
def test_pipeline_runs_and_resumes(tmp_path):
    loaded = scenario.load("giver_study")
    first = calibrate(loaded, 1, 1, 3, tmp_path, workers=2, progress=False)
    assert first["evaluations"] == 1
    second = calibrate(loaded, 2, 1, 3, tmp_path, workers=2, progress=False)
    assert second["evaluations"] == 2  # one new evaluation, the first read from storage
    written = json.loads((tmp_path / "calibrated_params.json").read_text())
    assert set(written["values"]) == set(PRIORS)
    params, _ = load_calibrated(tmp_path / "calibrated_params.json")
    for name, value in written["values"].items():
        assert params.value(name) == pytest.approx(value)
    # Each evaluation met its own flows, and the history says which.
    history = json.loads((tmp_path / "calibration_history.json").read_text())
    assert [h["seed"] for h in history] == [evaluation_seed(3, 0), evaluation_seed(3, 1)]
    # Continuing under another master seed would mix two designs' flows: refused, by name.
    with pytest.raises(UserError, match="design seed is 3, this run's is 4"):
        calibrate(loaded, 3, 1, 4, tmp_path, workers=2, progress=False)


def write(tmp_path, data):
    path = tmp_path / "c.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ("{not json", "not valid JSON"),
        ({"x": 1}, "values: missing"),
        ({"values": {"decision.nonsense": 1.0}}, "not a calibrated parameter"),
        ({"values": {"decision.beta0": "high"}}, "expected a finite number"),
        ({"values": {"decision.beta0": 99.0}}, "expected a value in [-3.0, 3.0]"),
    ],
)
def test_bad_calibrated_files_are_clear_errors(tmp_path, data, needle):
    path = write(tmp_path, data)
    with pytest.raises(UserError) as err:
        load_calibrated(path)
    assert str(path) in str(err.value) and needle in str(err.value)


def test_sensitivity_reads_the_bootstrap_columns_by_name(tmp_path):
    from handing_sim.studies.sensitivity import _spread

    data = {
        "values": {"decision.beta0": 1.0, "decision.beta_effort": 0.5},  # sorted keys
        "spread": {"decision.beta0": [0.5, 1.5], "decision.beta_effort": [0.1, 0.9]},
        "bootstrap_names": ["decision.beta_effort", "decision.beta0"],
        "bootstrap_draws": [[0.2, 1.1], [0.3, 1.2]],
    }
    spread, draws = _spread(write(tmp_path, data))
    assert spread["decision.beta0"] == (0.5, 1.5)
    assert draws[1] == {"decision.beta_effort": 0.3, "decision.beta0": 1.2}
    with pytest.raises(UserError, match="spread: missing"):
        _spread(write(tmp_path, {"values": {}, "spread": None}))


def test_evaluations_draw_distinct_flows():
    """Evaluations of one design meet different people; the same evaluation of the same design
    always the same ones; another master seed, other people again."""
    seeds = [evaluation_seed(1, j) for j in range(200)]
    assert len(set(seeds)) == 200
    assert seeds == [evaluation_seed(1, j) for j in range(200)]
    assert not set(seeds) & {evaluation_seed(2, j) for j in range(200)}


def test_reaction_prediction_intervals_follow_the_shares():
    import numpy as np

    from handing_sim.core.reactions import REACTIONS
    from handing_sim.studies.sensitivity import _reaction_intervals

    names = [r.value for r in REACTIONS]
    rng = np.random.default_rng(0)
    # Certain outcome: every experiment of 30 trials has all of them in the first category.
    sure = _reaction_intervals([{names[0]: 1.0}], 30, rng)
    assert sure[names[0]] == [1.0, 1.0]
    assert all(sure[n] == [0.0, 0.0] for n in names[1:])
    # Two draws at 0.2 and 0.6 for one category: the interval spans both, with binomial noise
    # at n=40 (sd about 0.06-0.08) beyond them.
    shares = [{names[0]: 0.2, names[1]: 0.8}, {names[0]: 0.6, names[1]: 0.4}]
    got = _reaction_intervals(shares, 40, rng)
    lo, hi = got[names[0]]
    assert 0.05 <= lo < 0.2 and 0.6 < hi <= 0.8
    assert got[names[2]] == [0.0, 0.0]


def test_refinement_evaluates_where_the_fit_lands(tmp_path, monkeypatch):
    # A stand-in for the giver study with a known response, so that the design, the emulator
    # and the refinement run in a second: success logit = beta0 - offset of the strategy.
    import numpy as np

    from handing_sim.studies import calibration
    from handing_sim.studies.giver_study import STRATEGIES

    offsets = dict(zip(STRATEGIES, (1.2, 0.7, 1.1, -1.0), strict=True))

    def fake(loaded, n, flows, params, workers, backend, pool=None):
        rng = np.random.default_rng(flows)
        p = {s: 1 / (1 + np.exp(-(params.value("decision.beta0") - o))) for s, o in offsets.items()}
        return {
            s: [{"status": "ok", "received": bool(rng.random() < p[s])} for _ in range(n)]
            for s in STRATEGIES
        }

    monkeypatch.setattr(calibration, "simulate", fake)
    full = calibration.estimate  # the final fit's 200 bootstrap refits: 10 are enough here
    monkeypatch.setattr(
        calibration, "estimate", lambda *a, **k: full(*a, **{**k, "replicates": 10})
    )
    loaded = scenario.load("giver_study")
    result = calibrate(loaded, 20, 30, 5, tmp_path, progress=False, refine=4)
    assert result["evaluations"] == 24
    assert result["provenance"]["command"].endswith("--seed 5 --sampler sobol --refine 4")
    history = json.loads((tmp_path / "calibration_history.json").read_text())
    refined = [h["params"] for h in history[20:]]
    # The refinement points are bootstrap refits: inside the box, and near the intercept the
    # observed ratios imply (about 0.0 to 0.4 for this stand-in), not spread over [-3, 3].
    for point in refined:
        for name, value in point.items():
            lo, hi = PRIORS[name]
            assert lo <= value <= hi
    b0 = [p["decision.beta0"] for p in refined]
    assert max(b0) - min(b0) < 2.0 and -1.0 < float(np.mean(b0)) < 1.5
    # Resuming with the same settings evaluates nothing more.
    again = calibrate(loaded, 20, 30, 5, tmp_path, progress=False, refine=4)
    assert again["evaluations"] == 24
