"""Fitting the pedestrian model's calibrated parameters to Table 1 (the human-giver data only;
the robot field-trial results are held out and never used).

Objective: the binomial log-likelihood of Table 1's four totals, sum_s log Binom(k_s | n_s, p_s),
where p_s is strategy s's success probability. Each evaluation runs the four strategies on the
same flows (common random numbers: the strategies differ only by what the giver does), and
every evaluation on flows of its own (`seeding.evaluation_seed`): the emulator's level is then
an average over all evaluations' people, not the luck of one set of flows that every
evaluation would share. Evaluations are placed by optuna: by default a scrambled Sobol design
over the prior box (QMCSampler; space-filling, so the emulator sees the whole box), or its TPE
optimiser (`--sampler tpe`). Optuna's SQLite storage records each evaluation as it finishes,
so a re-run with the same --out and settings continues where it stopped. The estimate reads all
evaluations through the emulator (`studies.emulator`): the fitted values maximise Table 1's
likelihood under it, and a bootstrap gives each parameter's spread. A single noisy evaluation
(40 trials per strategy has a standard error of ~7 points) never decides the fit on its own."""

from __future__ import annotations

import datetime as _dt
import json
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from handing_sim import __version__
from handing_sim.analysis.stats import binomial_log_likelihood
from handing_sim.core.errors import ScenarioError, require_same
from handing_sim.core.seeding import evaluation_seed
from handing_sim.pedestrians.calibrated import PRIORS
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.sim.scenario import LoadedScenario
from handing_sim.studies import emulator
from handing_sim.studies.batch import WorkerPool
from handing_sim.studies.giver_study import STRATEGIES, observed_table, simulate

# Bootstrap refits behind each parameter's spread: 200 put the 2.5 and 97.5 percentiles
# within about a percentile point of where more replicates would.
BOOTSTRAP_REPLICATES = 200

# An interval end within this share of the box's width from its edge counts as at the edge.
EDGE = 0.01

# How a design draws its evaluations' flows, stored with the study's settings: a study whose
# evaluations drew them otherwise (all on the master seed's flows, before this) is not resumed.
SEEDING = "per-evaluation flows (seeding.evaluation_seed)"


def log_likelihood(simulated: dict[str, tuple[int, int]]) -> float:
    """sum over strategies of log P(observed k | observed n, smoothed simulated ratio)."""
    observed = observed_table()
    total = 0.0
    for strategy, (k, n) in simulated.items():
        p = (k + 0.5) / (n + 1.0)
        total += binomial_log_likelihood(observed[strategy].received, observed[strategy].trials, p)
    return total


def received_counts(rows: dict[str, list[dict[str, Any]]]) -> dict[str, tuple[int, int]]:
    """Per strategy: (received, trials) over the records that ran (status "ok")."""
    out = {}
    for strategy, recs in rows.items():
        ok = [r for r in recs if r.get("status") == "ok"]
        out[strategy] = (sum(bool(r["received"]) for r in ok), len(ok))
    return out


def calibrate(
    loaded: LoadedScenario,
    evaluations: int,
    trials_per_strategy: int,
    seed: int,
    out: Path,
    workers: int = 2,
    backend: str = "process",
    progress: bool = True,
    sampler: str = "sobol",
    refine: int = 0,
) -> dict[str, Any]:
    """Run (or resume) the fit; writes calibrated_params.json and calibration_history.json.

    `refine`: after the design, this many evaluations more at points the fit finds plausible
    (bootstrap refits of the emulator), on flows of their own, before the final fit. A
    quadratic surface fitted to a space-filling design is least sure near the box's edges, where
    a fit may land; evaluations there let the data correct it."""
    import optuna

    for name, _ in loaded.scenario.model:  # before anything is written
        if name in PedestrianParams().calibrated_names():
            raise ScenarioError(
                loaded.path, f"model.{name}", "is what the calibration fits; set it elsewhere"
            )
    out.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    base = PedestrianParams()
    names = base.calibrated_names()
    if sampler == "sobol":
        # A space-filling design: every evaluation informs the emulator everywhere in the box,
        # where a sequential optimiser piles its evaluations around one noisy best.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            chosen: Any = optuna.samplers.QMCSampler(qmc_type="sobol", scramble=True, seed=seed)
    elif sampler == "tpe":
        chosen = optuna.samplers.TPESampler(
            seed=seed, multivariate=True, n_startup_trials=max(2, min(10, evaluations // 3))
        )
    else:
        raise ValueError(f"sampler {sampler!r}: expected 'sobol' or 'tpe'")
    study = optuna.create_study(
        study_name="calibration",
        storage=f"sqlite:///{out / 'calibration.db'}",
        direction="maximize",
        sampler=chosen,
        load_if_exists=True,
    )
    design = {
        "seeding": SEEDING,
        "seed": seed,
        "trials_per_strategy": trials_per_strategy,
        "scenario_sha256": loaded.sha256,
    }
    if study.trials:
        require_same(
            str(out / "calibration.db"),
            study.user_attrs.get("design", {}),
            design,
            "design ",
            "; continue with the same settings or use a new --out",
        )
    study.set_user_attr("sampler", sampler)
    study.set_user_attr("design", design)

    # One set of worker processes for every evaluation: each evaluation's batch would
    # otherwise fork its workers and build their worlds anew (WorkerPool; the process
    # backend's, unused by the others).
    pool = WorkerPool(workers)

    def objective(trial: optuna.Trial) -> float:
        values = {name: trial.suggest_float(name, *PRIORS[name]) for name in names}
        flows = evaluation_seed(seed, trial.number)
        params = base.with_values(values)
        rows = simulate(loaded, trials_per_strategy, flows, params, workers, backend, pool=pool)
        counts = received_counts(rows)
        trial.set_user_attr("counts", {s: list(c) for s, c in counts.items()})
        trial.set_user_attr("seed", flows)
        ll = log_likelihood(counts)
        if progress:
            ratios = " ".join(f"{k}/{n}" for k, n in counts.values())
            print(f"evaluation {trial.number}: loglik {ll:.2f} ({ratios})", file=sys.stderr)
        return ll

    def stage(name: str) -> list[Any]:
        return [t for t in _completed(study) if t.user_attrs.get("stage", "design") == name]

    with pool:
        done = len(stage("design"))
        if done < evaluations:
            study.optimize(objective, n_trials=evaluations - done)
        todo = refine - len(stage("refine"))
        if todo > 0:
            table = observed_table()
            observed = {s: (table[s].received, table[s].trials) for s in STRATEGIES}
            # Its own stream: the points do not depend on how many refinements came before.
            rng = np.random.default_rng([seed, REFINE_STREAM, len(stage("refine"))])
            evaluated = evaluations_of(study)
            points = emulator.bootstrap(evaluated, list(names), PRIORS, observed, todo, rng)
            for row in points:
                point = {n: float(np.clip(v, *PRIORS[n])) for n, v in zip(names, row, strict=True)}
                study.enqueue_trial(point, user_attrs={"stage": "refine"})
            study.optimize(objective, n_trials=todo)
    return write_results(study, loaded, trials_per_strategy, seed, out, refine)


REFINE_STREAM = 0x5EF1  # a seed word of its own for the refinement points


def _completed(study: Any) -> list[Any]:
    import optuna

    return [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]


def evaluations_of(study: Any) -> list[emulator.Evaluation]:
    """The study's completed evaluations as emulator inputs."""
    return [
        emulator.Evaluation(
            dict(t.params), {s: (int(c[0]), int(c[1])) for s, c in t.user_attrs["counts"].items()}
        )
        for t in _completed(study)
    ]


def estimate(
    evaluations: list[emulator.Evaluation],
    names: list[str],
    observed: dict[str, tuple[int, int]],
    seed: int,
    replicates: int = BOOTSTRAP_REPLICATES,
) -> dict[str, Any]:
    """The fitted values, spread and fit quality from the emulator over all evaluations (or,
    with too few evaluations for it, the best single evaluation and no spread)."""
    best = max(evaluations, key=lambda e: log_likelihood(dict(e.counts)))
    best_eval = {
        "values": {k: float(v) for k, v in best.values.items()},
        "log_likelihood": log_likelihood(dict(best.counts)),
        "counts": {s: list(c) for s, c in best.counts.items()},
    }
    if len(evaluations) < 2 * (1 + 2 * len(names)):
        return {
            "method": "best evaluation (too few evaluations for the emulator)",
            "values": best_eval["values"],
            "log_likelihood": best_eval["log_likelihood"],
            "spread": None,
            "predicted": {s: (k + 0.5) / (n + 1.0) for s, (k, n) in best.counts.items()},
            "best_evaluation": best_eval,
        }
    rng = np.random.default_rng(seed)
    em = emulator.fit(evaluations, names, PRIORS)
    theta, ll = em.best(observed, rng)
    draws = emulator.bootstrap(evaluations, names, PRIORS, observed, replicates, rng)
    spread, constrained, edges = {}, {}, {}
    for i, name in enumerate(names):
        lo, hi = np.percentile(draws[:, i], [2.5, 97.5])
        spread[name] = [float(lo), float(hi)]
        plo, phi = PRIORS[name]
        constrained[name] = bool((hi - lo) <= 0.5 * (phi - plo))
        # An interval that reaches an end of the box is cut there by the prior, not the data.
        edges[name] = [bool(lo <= plo + EDGE * (phi - plo)), bool(hi >= phi - EDGE * (phi - plo))]
    return {
        "method": "quadratic-logit emulator over all evaluations (handing_sim.studies.emulator)",
        "values": {n: float(v) for n, v in zip(names, theta, strict=True)},
        "log_likelihood": ll,
        "spread": spread,
        "spread_rule": (
            f"2.5-97.5 percentiles of {replicates} bootstrap refits (Table 1 counts redrawn, "
            "evaluations resampled)"
        ),
        "well_constrained": constrained,
        "interval_at_box_edge": edges,
        "bootstrap_draws": draws.round(4).tolist(),
        "predicted": em.predict(theta),
        "emulator_deviance": {s: [round(d, 2), dof] for s, (d, dof) in em.deviance.items()},
        "emulator_fit_p": em.fit_p(),
        "best_evaluation": best_eval,
    }


def write_results(
    study: Any,
    loaded: LoadedScenario,
    trials_per_strategy: int,
    seed: int,
    out: Path,
    refine: int = 0,
) -> dict[str, Any]:
    evaluations = evaluations_of(study)
    names = list(PedestrianParams().calibrated_names())
    table = observed_table()
    observed = {s: (table[s].received, table[s].trials) for s in STRATEGIES}
    est = estimate(evaluations, names, observed, seed)
    fitted = {
        s: {
            "predicted_ratio": round(float(est["predicted"][s]), 4),
            "best_evaluation": est["best_evaluation"]["counts"][s],
            "observed": list(observed[s]),
        }
        for s in STRATEGIES
    }
    result = {
        "values": est["values"],
        "log_likelihood": float(est["log_likelihood"]),
        "method": est["method"],
        "spread": est["spread"],
        "spread_rule": est.get("spread_rule"),
        "well_constrained": est.get("well_constrained"),
        "interval_at_box_edge": est.get("interval_at_box_edge"),
        "emulator_deviance": est.get("emulator_deviance"),
        "emulator_fit_p": est.get("emulator_fit_p"),
        "best_evaluation": est["best_evaluation"],
        "bootstrap_names": names,
        "bootstrap_draws": est.get("bootstrap_draws"),
        "priors": {k: list(v) for k, v in PRIORS.items()},
        "fitted_vs_observed": fitted,
        "evaluations": len(evaluations),
        "trials_per_strategy": trials_per_strategy,
        "simulated_trials": len(evaluations) * trials_per_strategy * len(STRATEGIES),
        "provenance": {
            "command": (
                f"handing-sim calibrate --evaluations {len(evaluations) - refine} "
                f"--trials-per-strategy {trials_per_strategy} --seed {seed} "
                f"--sampler {study.user_attrs.get('sampler', 'sobol')}"
                + (f" --refine {refine}" if refine else "")
            ),
            "seed": seed,
            "seeding": SEEDING,
            "scenario": loaded.scenario.name,
            "scenario_sha256": loaded.sha256,
            "date": _dt.date.today().isoformat(),
            "version": __version__,
        },
    }
    (out / "calibrated_params.json").write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    history = [
        {"params": dict(t.params), "counts": t.user_attrs["counts"], "seed": t.user_attrs["seed"]}
        for t in _completed(study)
    ]
    (out / "calibration_history.json").write_text(json.dumps(history, indent=2) + "\n")
    return result


def format_calibration(result: dict[str, Any]) -> str:
    lines = [
        f"log-likelihood {result['log_likelihood']:.2f} at the fit, from "
        f"{result['evaluations']} evaluations ({result['simulated_trials']} trials)"
    ]
    lines.append(f"  method: {result['method']}")
    for name, value in result["values"].items():
        plo, phi = result["priors"][name]
        if result.get("spread"):
            lo, hi = result["spread"][name]
            well = "well" if result["well_constrained"][name] else "poorly"
            at_edge = (result.get("interval_at_box_edge") or {}).get(name, (False, False))
            cut = [side for side, at in zip(("below", "above"), at_edge, strict=True) if at]
            edge = f"; cut by the box {' and '.join(cut)}" if cut else ""
            cell = f"95% [{lo:.3f}, {hi:.3f}] ({well} constrained{edge})"
        else:
            cell = "no spread"
        lines.append(f"  {name:28} {value:7.3f}  {cell}  prior [{plo}, {phi}]")
    deviance = result.get("emulator_deviance") or {}
    fit_p = result.get("emulator_fit_p") or {}
    for s, v in result["fitted_vs_observed"].items():
        k, n = v["best_evaluation"]
        ko, no = v["observed"]
        emulated = ""
        if s in deviance and s in fit_p:
            emulated = f"  emulator deviance {deviance[s][0]:.1f} on {deviance[s][1]} dof"
            emulated += f" (p {fit_p[s]:.2f})"
        lines.append(
            f"  {s:34} predicted {v['predicted_ratio']:.0%}  best evaluation {k}/{n}  "
            f"observed {ko}/{no} ({ko / no:.0%}){emulated}"
        )
    return "\n".join(lines)
