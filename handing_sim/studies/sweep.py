"""Parameter sweeps: an experiment per point of a grid over scenario keys (dotted paths into the
validated scenario, e.g. `controller.d_frontal`) or pedestrian-model parameters (`model.` + a
dotted name of `PedestrianParams`, e.g. `model.decision.beta0`; every pedestrian parameter,
the mechanisms' on/off switches included, e.g. `model.anticipation.enabled=0,1`). Each point
is a full experiment in its own folder (so it resumes like one); `sweep.csv` has a row per
point and condition, `sweep.png` the success ratio against the first swept key."""

from __future__ import annotations

import csv
import io
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np

from handing_sim.core import results_folder
from handing_sim.core.errors import UserError
from handing_sim.core.reactions import REACTIONS
from handing_sim.pedestrians.calibrated import default_params
from handing_sim.sim.scenario import MODEL_PREFIX, LoadedScenario
from handing_sim.studies.batch import WorkerPool
from handing_sim.studies.experiment import check_count, run_experiment

# A sweep's caps, checked before anything is allocated: values per key and points in all.
MAX_VALUES = 1000
MAX_POINTS = 10000


def _number(text: str) -> Any:
    text = text.strip()
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            continue
    if text in ("true", "false"):
        return text == "true"
    return text


def parse_param(spec: str) -> tuple[str, list[Any]]:
    """`key=a,b,c` or `key=lo:hi:n` (n evenly spaced values) -> (key, values)."""
    key, sep, values = spec.partition("=")
    if not sep or not key.strip() or not values.strip():
        raise UserError(f"--param {spec!r}: expected KEY=a,b,c or KEY=lo:hi:n")
    key = key.strip()
    if values.count(":") == 2:
        lo, hi, n = values.split(":")
        try:
            start, stop, count = float(lo), float(hi), int(n)
        except ValueError:
            raise UserError(f"--param {spec!r}: lo:hi:n needs two numbers and a count") from None
        if not 1 <= count <= MAX_VALUES:  # before the grid is allocated
            raise UserError(f"--param {spec!r}: n must be in [1, {MAX_VALUES}]")
        if not (np.isfinite(start) and np.isfinite(stop)):
            raise UserError(f"--param {spec!r}: lo and hi must be finite numbers")
        grid = np.linspace(start, stop, count)
        return key, [round(float(v), 10) for v in grid]
    parts = values.split(",")
    if len(parts) > MAX_VALUES:
        raise UserError(f"--param {spec!r}: at most {MAX_VALUES} values")
    return key, [_number(v) for v in parts if v.strip()]


def check_keys(loaded: LoadedScenario, grid: list[tuple[str, list[Any]]]) -> None:
    """Every key and value of `grid` as a one-line ScenarioError (the key and what is allowed)
    before anything runs: `model.<mechanism>.<name>` for any pedestrian parameter (all of them,
    switches included, as a scenario's [model] table names them), else a dotted scenario key."""
    for key, values in grid:
        for value in values:
            loaded.scenario.override(key, value)


def point_scenario(
    loaded: LoadedScenario, keys: list[str], point: tuple[Any, ...]
) -> LoadedScenario:
    """The scenario with the point's keys set: scenario keys in their tables, pedestrian
    parameters (`model.`) in its [model] table, so the trials and the run's identity see them
    the way they see a scenario file's own."""
    scenario = loaded.scenario
    for key, value in zip(keys, point, strict=True):
        scenario = scenario.override(key, value)
    return LoadedScenario(scenario, loaded.path, loaded.sha256, loaded.text)


def check_grid(grid: list[tuple[str, list[Any]]]) -> int:
    """The number of points of `grid`, or a UserError when it exceeds MAX_POINTS (computed from
    the values' counts, before any point is made)."""
    points = math.prod(len(values) for _, values in grid)
    if not grid or points < 1:
        raise UserError("--param: give at least one key with at least one value")
    if points > MAX_POINTS:
        raise UserError(f"--param: the grid has {points} points, at most {MAX_POINTS} allowed")
    return points


def run_sweep(
    loaded: LoadedScenario,
    grid: list[tuple[str, list[Any]]],
    trials_per_condition: int,
    seed: int,
    out: Path,
    workers: int = 2,
    backend: str = "process",
    progress: bool = True,
) -> list[dict[str, Any]]:
    check_grid(grid)
    check_keys(loaded, grid)
    check_count("trials_per_condition", trials_per_condition)
    results_folder.prepare(out)
    keys = [k for k, _ in grid]
    rows: list[dict[str, Any]] = []
    conditions = loaded.scenario.experiment.conditions
    points = itertools.product(*(values for _, values in grid))
    # The points' batches run one after another on the same worker processes (WorkerPool).
    with WorkerPool(workers) as pool:
        for index, point in enumerate(points):
            point_loaded = point_scenario(loaded, keys, point)
            summary = run_experiment(
                point_loaded,
                conditions,
                trials_per_condition,
                seed,
                out / f"point_{index:03d}",
                workers=workers,
                backend=backend,
                save_trajectories=False,
                progress=progress,
                pool=pool,
            )
            for cond, s in summary["conditions"].items():
                row: dict[str, Any] = dict(zip(keys, point, strict=True))
                row.update(
                    point=index,
                    condition=cond,
                    trials=s["trials"],
                    received=s["received"],
                    success_ratio=s["success_ratio"],
                    ci_low=s["ci95"][0],
                    ci_high=s["ci95"][1],
                )
                for reaction in REACTIONS:
                    row[f"share_{reaction.value}"] = (
                        s["reactions"][reaction.value] / s["trials"] if s["trials"] else None
                    )
                rows.append(row)
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    results_folder.write_text(out, "sweep.csv", text.getvalue())
    _figure(rows, keys[0], conditions, out / "sweep.png", key_unit(loaded.scenario, keys[0]))
    return rows


def key_unit(scenario: Any, key: str) -> str:
    """The unit of a swept key: a pedestrian parameter's, or the scenario field's ("" if it
    has none or the key is unknown)."""
    import dataclasses

    if key.startswith(MODEL_PREFIX):  # a pedestrian parameter
        param = dict(default_params().items()).get(key.removeprefix(MODEL_PREFIX))
        return param.unit if param is not None else ""
    obj: Any = scenario
    parts = key.split(".")
    for i, part in enumerate(parts):
        if not dataclasses.is_dataclass(obj):
            return ""
        fields = {f.name: f for f in dataclasses.fields(obj)}
        if part not in fields:
            return ""
        if i == len(parts) - 1:
            return str(fields[part].metadata.get("unit", ""))
        obj = getattr(obj, part)
    return ""


def _figure(
    rows: list[dict[str, Any]], key: str, conditions: Any, path: Path, unit: str = ""
) -> None:
    """Success ratio against `key`, one series per condition; each condition's points are
    shifted sideways by a small step so that their error bars never overlap."""
    from handing_sim.analysis.report import _plt

    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4))
    values = list(dict.fromkeys(r[key] for r in rows))
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    if numeric:
        grid = sorted(values)
        spacing = min(np.diff(grid)) if len(grid) > 1 else 1.0
    else:  # booleans or names: evenly spaced categories
        grid = values
        spacing = 1.0
    conditions = list(conditions)
    width = 0.5 * spacing  # the share of the spacing one point's bars spread over
    step = width / max(1, len(conditions) - 1) if len(conditions) > 1 else 0.0
    for i, cond in enumerate(conditions):
        sel = [r for r in rows if r["condition"] == cond]
        sel.sort(key=lambda r: grid.index(r[key]))
        base = np.array([r[key] if numeric else grid.index(r[key]) for r in sel], dtype=float)
        x = base + (i - (len(conditions) - 1) / 2) * step
        y = np.array([r["success_ratio"] or 0.0 for r in sel])
        lo = y - np.array([r["ci_low"] for r in sel])
        hi = np.array([r["ci_high"] for r in sel]) - y
        ax.errorbar(x, y, yerr=[lo, hi], marker="o", capsize=3, label=cond)
    if not numeric:
        ax.set_xticks(range(len(grid)), [str(v) for v in grid])
    ax.set_xlabel(f"{key} ({unit})" if unit else key)
    ax.set_ylabel("success ratio (received / trials)")
    ax.set_ylim(0, 1)
    ax.legend(title="condition (bars: 95% Wilson)", fontsize=8, title_fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
