"""The field experiment (docs/model.md section 7): N trials per condition over the time slots, with
common random numbers (trial k of every condition meets the same flow in slot k mod 3), then the
per-condition tallies and the tests between the first two conditions."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import subprocess
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from handing_sim import __version__
from handing_sim.analysis import stats
from handing_sim.analysis.stats import cohen_kappa, compare_proportions, wilson_interval
from handing_sim.core import background, results_folder
from handing_sim.core.errors import UserError
from handing_sim.core.reactions import REACTIONS, Reaction
from handing_sim.core.records import Status
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.sim.scenario import MAX_TRIALS_PER_CONDITION, LoadedScenario, Scenario
from handing_sim.studies.batch import ResultsFile, Task, WorkerPool, run_tasks, save_recording

PACKAGES = results_folder.PACKAGES
RUN_FILE = results_folder.RUN_FILE
# The caps of the scenario file's [experiment] table, which the command line and the Python
# API share, checked before anything is allocated.
MAX_TRIALS = MAX_TRIALS_PER_CONDITION
MAX_WORKERS = 256


def iter_tasks(conditions: Sequence[str], n: int) -> Iterator[Task]:
    """The run's tasks, made as they are needed. Interleaved so that an interrupted run has
    both conditions equally far along."""
    return (Task(c, k) for k in range(n) for c in conditions)


def tasks_for(conditions: Sequence[str], n: int) -> list[Task]:
    return list(iter_tasks(conditions, n))


def _git_sha() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=Path(__file__).resolve().parent,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def _packages() -> dict[str, str]:
    return results_folder.packages()


def condition_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in rows if r.get("status") == Status.OK]
    received = sum(bool(r["received"]) for r in ok)
    n = len(ok)
    # fsum: exactly rounded, so the figures do not depend on the order trials finished in.
    robot_time = math.fsum(float(r.get("robot_time_s") or 0.0) for r in rows)
    deviations = [
        r["bystander_deviation_m"]
        for r in ok
        if r.get("bystanders") and r.get("bystander_deviation_m") is not None
    ]
    contacts = sum(int(r.get("robot_contacts") or 0) for r in ok)
    mins = [r["min_distance_m"] for r in ok if r.get("min_distance_m") is not None]
    return {
        "trials": n,
        "received": received,
        "success_ratio": received / n if n else None,
        "ci95": list(wilson_interval(received, n)),
        "reactions": {c.value: sum(r["reaction"] == c.value for r in ok) for c in REACTIONS},
        "flyers_per_hour": received / robot_time * 3600.0 if robot_time > 0 else 0.0,
        "bystander_deviation_m": math.fsum(deviations) / len(deviations) if deviations else 0.0,
        "no_target": sum(r.get("status") == Status.NO_TARGET for r in rows),
        "failed": sum(r.get("status") == Status.FAILED for r in rows),
        "robot_contacts": contacts,
        "safety_violations": sum(int(r.get("safety_violations") or 0) for r in ok),
        "min_distance_m": min(mins) if mins else None,
        "received_by_other": sum(bool(r.get("received_by_other")) for r in ok),
    }


def coded_trials(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The trial records that both the coder and the ground-truth decisions labelled."""
    return [r for r in rows if r.get("status") == Status.OK and r.get("reaction_truth")]


def coder_kappa(rows: Sequence[dict[str, Any]]) -> float:
    """Cohen's kappa between the coder's reactions and the ground-truth decisions over the
    records of `rows` both labelled (nan when there are none): the summary's `coder_kappa`."""
    coded = coded_trials(rows)
    return cohen_kappa([r["reaction"] for r in coded], [r["reaction_truth"] for r in coded])


def summarize(
    rows: Sequence[dict[str, Any]],
    conditions: Sequence[str],
    loaded: LoadedScenario | None,
    seed: int,
) -> dict[str, Any]:
    """The summary of a batch of trial records (computed from the file, so a resumed run gives
    the same summary as an uninterrupted one)."""
    rows = sorted(rows, key=lambda r: (r["condition"], int(r["trial"])))
    by = {c: [r for r in rows if r["condition"] == c] for c in conditions}
    summary: dict[str, Any] = {"conditions": {c: condition_summary(by[c]) for c in conditions}}
    if len(conditions) >= 2:
        a, b = (summary["conditions"][c] for c in conditions[:2])
        summary["success_test"] = compare_proportions(
            a["received"], a["trials"], b["received"], b["trials"]
        ).as_dict()
        av = Reaction.AVOIDED.value
        summary["avoided_test"] = compare_proportions(
            a["reactions"][av], a["trials"], b["reactions"][av], b["trials"]
        ).as_dict()
        summary["tested"] = list(conditions[:2])
    coded = coded_trials(rows)
    summary["coder_kappa"] = coder_kappa(coded) if coded else None
    summary["coder_agreement"] = (
        sum(r["reaction"] == r["reaction_truth"] for r in coded) / len(coded) if coded else None
    )
    summary["scenario"] = loaded.scenario.name if loaded else None
    summary["scenario_path"] = loaded.path if loaded else None
    summary["scenario_sha256"] = loaded.sha256 if loaded else None
    summary["seed"] = seed
    summary["version"] = __version__
    summary["git_sha"] = _git_sha()
    summary["packages"] = _packages()
    return summary


def format_table(summary: dict[str, Any]) -> str:
    """The paper's Table 2 layout: reactions per condition, then success ratios and tests."""
    conds = list(summary["conditions"])
    width = max(22, *(len(c) + 2 for c in conds))
    lines = ["reaction".ljust(24) + "".join(c.rjust(width) for c in conds)]
    for reaction in REACTIONS:
        mark = "+" if reaction.received else "-"
        cells = "".join(
            str(summary["conditions"][c]["reactions"][reaction.value]).rjust(width) for c in conds
        )
        lines.append(f"{mark} {reaction.value}".ljust(24) + cells)
    lines.append("-" * (24 + width * len(conds)))

    def ratio(c: str) -> str:
        s = summary["conditions"][c]
        if not s["trials"]:
            return "n/a"
        lo, hi = s["ci95"]
        return f"{s['received']}/{s['trials']} {s['success_ratio']:.0%} [{lo:.0%},{hi:.0%}]"

    lines.append("success (95% Wilson)".ljust(24) + "".join(ratio(c).rjust(width) for c in conds))
    lines.append(
        "flyers per hour".ljust(24)
        + "".join(f"{summary['conditions'][c]['flyers_per_hour']:.1f}".rjust(width) for c in conds)
    )
    lines.append(
        "no target / failed".ljust(24)
        + "".join(
            f"{summary['conditions'][c]['no_target']} / {summary['conditions'][c]['failed']}".rjust(
                width
            )
            for c in conds
        )
    )
    for key, label in (("success_test", "success"), ("avoided_test", "avoided")):
        if key in summary:
            s = summary[key]
            # phi = sqrt(chi2_Yates / N), the corrected test's; phi_uncorrected = sqrt(chi2 / N)
            # (summaries from before it was recorded show phi only)
            raw = s.get("phi_uncorrected")
            extra = f", phi_uncorrected = {raw:.3f}" if raw is not None else ""
            lines.append(
                f"{label}: chi2(1, Yates) = {s['chi2']:.3f}, p = {s['p']:.4f}, "
                f"phi(Yates) = {s['phi']:.3f}{extra}  ({' vs '.join(summary['tested'])})"
            )
    if summary.get("coder_kappa") is not None:
        lines.append(f"coder vs ground-truth decisions: kappa = {summary['coder_kappa']:.3f}")
    return "\n".join(lines)


def run_identity(
    loaded: LoadedScenario, seed: int, params: PedestrianParams | None
) -> dict[str, Any]:
    """What every record of a run depends on besides the trial and the condition: the master
    seed, the scenario (its file, and its values after any override, as a sweep makes them),
    the pedestrian parameters (a hash of all their values: a new calibration changes it) and
    the package version."""
    values = {name: p.value for name, p in loaded.scenario.pedestrian_params(params).items()}

    def digest(text: str) -> str:
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    return {
        "seed": seed,
        "scenario_sha256": loaded.sha256,
        # Frozen dataclasses of plain values: their repr is the same in every process.
        "scenario_values_sha256": digest(repr(loaded.scenario)),
        "pedestrian_params_sha256": digest(json.dumps(values, sort_keys=True)),
        "version": __version__,
    }


def claim_folder(
    out: Path,
    identity: dict[str, Any],
    done: dict[tuple[str, int], Any],
    loaded: LoadedScenario | None = None,
) -> None:
    """Refuse to add records to a folder whose records another run made, or whose records have
    no RUN_FILE to say which run made them; then write RUN_FILE (`core.results_folder.claim`)."""
    results_folder.claim(out, identity, bool(done))


def check_conditions(conditions: Sequence[str], scenario: Scenario) -> tuple[str, ...]:
    """The conditions of a run, each built once as the trials will build it, so that an unknown
    name, a duplicate or a factory that fails is a one-line error before any trial runs."""
    from handing_sim.control.registry import make_controller

    names = tuple(conditions)
    if not names:
        raise UserError("conditions: give at least one condition")
    seen = set()
    for name in names:
        if not isinstance(name, str):
            raise UserError(f"conditions: {name!r} is not a controller name")
        if name in seen:
            raise UserError(f"conditions: {name!r} is given twice; name each condition once")
        seen.add(name)
        try:
            make_controller(name, scenario.controller)
        except UserError:
            raise
        except Exception as exc:  # a user's factory: its failure is theirs to fix, in one line
            first = str(exc).splitlines()[0] if str(exc) else ""
            raise UserError(
                f"condition {name!r}: building its controller raised {type(exc).__name__}: {first}"
            ) from None
    return names


def check_count(name: str, value: int, hi: int = MAX_TRIALS) -> int:
    """A count of the Python API checked as the command line checks it, before allocation."""
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= hi:
        raise UserError(f"{name}: got {value!r}, expected an integer in [1, {hi}]")
    return value


def run_experiment(
    loaded: LoadedScenario,
    conditions: Sequence[str],
    trials_per_condition: int,
    seed: int,
    out: Path,
    workers: int = 2,
    backend: str = "process",
    address: str | None = None,
    save_trajectories: bool | None = None,
    params: PedestrianParams | None = None,
    progress: bool = True,
    pedestrian_model: str | None = None,
    preload: Sequence[Callable[[], object]] = (),
    pool: WorkerPool | None = None,
) -> dict[str, Any]:
    """Run (or resume) the experiment into `out`; returns the summary (also written). The
    folder is locked while the run writes into it, and its records are validated first
    (`core.results_folder`). `pedestrian_model`: a registered name or "package.module:Factory"
    in place of the scenario's [pedestrians] model (docs/pedestrian_models.md). `preload`:
    what the caller needs after the run (imports, such as `analysis.report.preload`), done in
    a thread of this process while worker processes run the trials. `pool`: worker processes
    kept across runs (a sweep's points; the process backend)."""
    if pedestrian_model is not None:
        from handing_sim.sim.trial import with_pedestrian_model  # MuJoCo loads on first use

        model_scenario = with_pedestrian_model(loaded.scenario, pedestrian_model)
        loaded = dataclasses.replace(loaded, scenario=model_scenario)
    conditions = check_conditions(conditions, loaded.scenario)
    check_count("trials_per_condition", trials_per_condition)
    check_count("workers", workers, MAX_WORKERS)
    results_folder.prepare(out)
    with results_folder.locked(out):
        return _run_locked(
            loaded,
            conditions,
            trials_per_condition,
            seed,
            out,
            workers,
            backend,
            address,
            save_trajectories,
            params,
            progress,
            preload,
            pool,
        )


def _run_locked(
    loaded: LoadedScenario,
    conditions: Sequence[str],
    trials_per_condition: int,
    seed: int,
    out: Path,
    workers: int,
    backend: str,
    address: str | None,
    save_trajectories: bool | None,
    params: PedestrianParams | None,
    progress: bool,
    preload: Sequence[Callable[[], object]],
    pool: WorkerPool | None,
) -> dict[str, Any]:
    results_folder.check_links(out)
    results = ResultsFile(out)
    done = results.done()
    claim_folder(out, run_identity(loaded, seed, params), done, loaded)
    if results.path.exists():
        results.rewrite_clean(done)
    n = trials_per_condition
    wanted = set(conditions)

    def in_run(key: tuple[str, int]) -> bool:
        return key[0] in wanted and 0 <= key[1] < n

    todo = (t for t in iter_tasks(conditions, n) if t.key not in done)
    if save_trajectories is None:
        save_trajectories = trials_per_condition <= 100
    bar = None
    if progress:
        from tqdm import tqdm

        total = n * len(conditions)
        bar = tqdm(
            total=total,
            initial=sum(1 for key in done if in_run(key)),
            unit="trial",
            desc="experiment",
            dynamic_ncols=True,
        )
    # The summary's and the caller's imports, in a thread once the first record is in: by then
    # the workers have been forked (never fork beside a running import: `core.background`).
    # In the serial backend the trials run in this process, which has no time to spare.
    loaders = [] if backend == "serial" else [stats.preload, *preload]
    try:
        for task, record, arrays in run_tasks(
            todo, loaded.scenario, seed, params, backend, workers, address, pool
        ):
            background.start(loaders)
            loaders = []
            if save_trajectories and arrays is not None:
                save_recording(out, task, arrays)
            results.append(record)
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(
                    f"{task.condition} #{task.trial}: "
                    f"{record.get('reaction') or record.get('status')}"
                )
    finally:
        if bar is not None:
            bar.close()
    rows = [r for key, r in results.done().items() if in_run(key)]
    summary = summarize(rows, conditions, loaded, seed)
    results_folder.write_json(out, "summary.json", summary)
    results_folder.write_text(out, "scenario.toml", loaded.text)
    return summary
