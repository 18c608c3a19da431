"""How the field experiment's predictions move with the pedestrian model's uncertain parameters.

For each calibrated parameter, the experiment is rerun with that parameter at the low and the
high end of its calibration spread (the others at their fitted values); then the prediction
interval of each condition's success ratio is taken over `draws` parameter vectors drawn from
the calibration's bootstrap (joint draws, so correlated parameters move together), each run as
a full experiment, so it includes the calibration spread and not only binomial noise. Common
random numbers: every run uses the same seeds. `--param KEY=VALUE` holds any pedestrian
parameter (`model.<mechanism>.<name>`, the mechanisms' switches included) or scenario key at one
value in every run, e.g. for the predictions of an ablation."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from handing_sim.core import results_folder
from handing_sim.core.errors import UserError
from handing_sim.core.reactions import REACTIONS
from handing_sim.pedestrians.calibrated import CALIBRATED_FILE, default_params
from handing_sim.sim.scenario import LoadedScenario
from handing_sim.studies.batch import WorkerPool
from handing_sim.studies.experiment import check_count, run_experiment
from handing_sim.studies.sweep import check_keys, point_scenario

MAX_DRAWS = 1000


def _spread(path: Path) -> tuple[dict[str, tuple[float, float]], list[dict[str, float]]]:
    """(per-parameter 95% spread, the bootstrap's joint parameter draws) of a calibration."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise UserError(f"{path}: not a readable calibration ({exc})") from None
    if not isinstance(data, dict) or not data.get("spread"):
        raise UserError(
            f"{path}: spread: missing (a calibration with too few evaluations for the emulator "
            "has no spread to propagate)"
        )
    spread = {k: (float(v[0]), float(v[1])) for k, v in data["spread"].items()}
    names = list(data.get("bootstrap_names") or ())  # the draws' column order
    draws = [dict(zip(names, row, strict=True)) for row in data.get("bootstrap_draws") or ()]
    return spread, draws


def run_sensitivity(
    loaded: LoadedScenario,
    trials_per_condition: int,
    draws: int,
    seed: int,
    out: Path,
    workers: int = 2,
    calibrated: Path = CALIBRATED_FILE,
    progress: bool = False,
    fixed: Sequence[tuple[str, list[Any]]] = (),
) -> dict[str, Any]:
    """`fixed`: (key, [value]) pairs held at one value in every run, as `sweep --param` names
    them (`model.<mechanism>.<name>` for any pedestrian parameter, else a scenario key), e.g.
    `model.anticipation.enabled=0` for the predictions without a mechanism. A fixed calibrated
    parameter overrides the calibration's draws of it."""
    check_count("draws", draws, MAX_DRAWS)  # before anything is allocated
    for key, values in fixed:
        if len(values) != 1:
            raise UserError(f"--param {key}: sensitivity holds a key at one value, got {values}")
    check_keys(loaded, list(fixed))
    # Held keys go into the scenario (pedestrian parameters into its [model] table), which
    # every trial applies over the parameters it is given: over the calibration's draws too.
    loaded = point_scenario(loaded, [k for k, _ in fixed], tuple(v[0] for _, v in fixed))
    results_folder.prepare(out)
    spread, joint = _spread(calibrated)
    base = default_params()
    conditions = loaded.scenario.experiment.conditions
    rng = np.random.default_rng(seed)

    def outcome(values: dict[str, float], name: str) -> dict[str, Any]:
        summary = run_experiment(
            loaded,
            conditions,
            trials_per_condition,
            seed,
            out / name,
            workers=workers,
            save_trajectories=False,
            params=base.with_values(values),
            progress=progress,
            pool=pool,
        )
        by_condition = summary["conditions"].items()
        return {
            "success": {c: s["success_ratio"] for c, s in by_condition},
            "reactions": {
                c: {r: n / s["trials"] for r, n in s["reactions"].items()} if s["trials"] else {}
                for c, s in by_condition
            },
        }

    result: dict[str, Any] = {
        "fixed": {k: v[0] for k, v in fixed},
        "one_at_a_time": {},
        "draws": [],
    }
    # Every run's batch on the same worker processes (WorkerPool).
    with WorkerPool(workers) as pool:
        for name, (lo, hi) in spread.items():
            result["one_at_a_time"][name] = {
                "low": {"value": lo, **outcome({name: lo}, f"{name}_low")},
                "high": {"value": hi, **outcome({name: hi}, f"{name}_high")},
            }
        for k in range(draws):
            # Joint draws keep the parameters' correlations (a high intercept with a strong effort
            # weight, say); without them, independent uniform draws over the spread box.
            if joint:
                values = {n: float(v) for n, v in joint[int(rng.integers(len(joint)))].items()}
            else:
                values = {n: float(rng.uniform(lo, hi)) for n, (lo, hi) in spread.items()}
            result["draws"].append({"values": values, **outcome(values, f"draw_{k:03d}")})
    result["prediction_interval95"] = {}
    result["reaction_prediction_interval95"] = {}
    for cond in conditions:
        vals = [d["success"][cond] for d in result["draws"] if d["success"][cond] is not None]
        if vals:
            # Each draw's ratio carries binomial noise too: widen by its sampling draw.
            sims = rng.binomial(trials_per_condition, np.clip(vals, 0, 1), size=(200, len(vals)))
            result["prediction_interval95"][cond] = _percentiles(sims / trials_per_condition)
        shares = [d["reactions"][cond] for d in result["draws"] if d["reactions"][cond]]
        if shares:
            result["reaction_prediction_interval95"][cond] = _reaction_intervals(
                shares, trials_per_condition, rng
            )
    results_folder.write_json(out, "sensitivity.json", result)
    return result


def _percentiles(values: np.ndarray) -> list[float]:
    return [float(np.percentile(values, 2.5)), float(np.percentile(values, 97.5))]


def _reaction_intervals(
    shares: list[dict[str, float]], trials: int, rng: np.random.Generator
) -> dict[str, list[float]]:
    """95% prediction intervals of each reaction's share in an experiment of `trials` trials:
    the draws' shares (the calibration's spread) each resampled as a multinomial count (the
    experiment's own sampling noise), the categories kept summing to one."""
    names = [r.value for r in REACTIONS]
    p = np.array([[d.get(n, 0.0) for n in names] for d in shares])
    p = p / p.sum(axis=1, keepdims=True)
    counts = np.stack([rng.multinomial(trials, row, size=200) for row in p])  # (draws, 200, k)
    pooled = counts.reshape(-1, len(names)) / trials
    return {n: _percentiles(pooled[:, i]) for i, n in enumerate(names)}


def format_sensitivity(result: dict[str, Any]) -> str:
    lines = []
    for name, r in result["one_at_a_time"].items():
        lo, hi = r["low"], r["high"]
        cells = ", ".join(
            f"{c}: {lo['success'][c] or 0:.2f} -> {hi['success'][c] or 0:.2f}"
            for c in lo["success"]
        )
        lines.append(f"{name} {lo['value']:.3f} -> {hi['value']:.3f}: {cells}")
    for cond, (a, b) in result["prediction_interval95"].items():
        lines.append(f"{cond}: 95% prediction interval of the success ratio [{a:.2f}, {b:.2f}]")
    for cond, intervals in result.get("reaction_prediction_interval95", {}).items():
        cells = ", ".join(f"{r} [{a:.2f}, {b:.2f}]" for r, (a, b) in intervals.items())
        lines.append(f"{cond}: 95% prediction intervals of the reaction shares: {cells}")
    return "\n".join(lines)
