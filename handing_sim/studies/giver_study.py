"""The human-giver study (paper section III, Table 1) in simulation: the four giver strategies
in the mall corridor where they were observed, with human kinematics, tallied against the
observed success ratios. This is what the pedestrian model is calibrated on."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from handing_sim.analysis.stats import wilson_interval
from handing_sim.core import results_folder
from handing_sim.pedestrians.params import PedestrianParams
from handing_sim.sim.scenario import LoadedScenario
from handing_sim.studies.batch import Task, WorkerPool, run_tasks
from handing_sim.studies.experiment import condition_summary

STRATEGIES = (
    "extend_arm_first_and_wait",
    "wait_and_extend_arm_nearby",
    "extend_arm_first_and_approach",
    "approach_and_extend_arm_nearby",
)


@dataclass(frozen=True)
class Observed:
    received: int
    trials: int

    @property
    def ratio(self) -> float:
        return self.received / self.trials


def observed_table() -> dict[str, Observed]:
    """Table 1's totals over the ten givers, from the shipped copy of the paper's data."""
    text = resources.files("handing_sim.data").joinpath("giver_types_table1.csv").read_text()
    totals: dict[str, list[int]] = {s: [0, 0] for s in STRATEGIES}
    for row in csv.DictReader(text.splitlines()):
        totals[row["type"]][0] += int(row["received"])
        totals[row["type"]][1] += int(row["trials"])
    return {s: Observed(*totals[s]) for s in STRATEGIES}


def simulate(
    loaded: LoadedScenario,
    trials_per_strategy: int,
    seed: int,
    params: PedestrianParams | None = None,
    workers: int = 2,
    backend: str = "process",
    strategies: Sequence[str] = STRATEGIES,
    on_record: Any = None,
    pool: WorkerPool | None = None,
) -> dict[str, list[dict[str, Any]]]:
    """Run the strategies on common seeds; returns the records per strategy. `pool`: worker
    processes kept across calls (the process backend)."""
    tasks = [Task(s, k) for k in range(trials_per_strategy) for s in strategies]
    rows: dict[str, list[dict[str, Any]]] = {s: [] for s in strategies}
    batch = run_tasks(tasks, loaded.scenario, seed, params, backend, workers, pool=pool)
    for task, record, _ in batch:
        rows[task.condition].append(record)
        if on_record is not None:
            on_record(record)
    return rows


def givers_summary(rows: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    observed = observed_table()
    out: dict[str, Any] = {}
    for strategy, recs in rows.items():
        s = condition_summary(recs)
        obs = observed[strategy]
        out[strategy] = {
            "trials": s["trials"],
            "received": s["received"],
            "success_ratio": s["success_ratio"],
            "ci95": s["ci95"],
            "reactions": s["reactions"],
            "no_target": s["no_target"],
            "failed": s["failed"],
            "observed": {
                "received": obs.received,
                "trials": obs.trials,
                "success_ratio": obs.ratio,
                "ci95": list(wilson_interval(obs.received, obs.trials)),
            },
        }
    for r in table1_check(out):
        if out[r.strategy]["trials"]:
            out[r.strategy]["observed"]["band95_at_simulated"] = list(r.band)
            out[r.strategy]["observed"]["reproduced"] = r.reproduced
    return out


@dataclass(frozen=True)
class Reproduction:
    """Whether one strategy's observed count is what the simulation predicts at its N."""

    strategy: str
    simulated: float  # success ratio
    observed: Observed
    band: tuple[int, int]  # central 95% binomial interval of the count at the observed N

    @property
    def reproduced(self) -> bool:
        return self.band[0] <= self.observed.received <= self.band[1]


def table1_check(summary: dict[str, Any]) -> list[Reproduction]:
    """Each strategy's observed Table 1 count against the binomial 95% band that the simulated
    ratio gives at the observed number of attempts (scipy's binomial quantiles)."""
    from scipy import stats

    observed = observed_table()
    out = []
    for strategy in STRATEGIES:
        if strategy not in summary:
            continue
        p = summary[strategy]["success_ratio"] or 0.0
        obs = observed[strategy]
        lo, hi = stats.binom.ppf([0.025, 0.975], obs.trials, p)
        out.append(Reproduction(strategy, p, obs, (int(lo), int(hi))))
    return out


def format_givers(summary: dict[str, Any]) -> str:
    lines = [
        f"{'strategy':34}{'simulated':>24}{'observed (Table 1)':>26}  observed inside the "
        "simulated ratio's 95% band at the observed N"
    ]
    for strategy, s in summary.items():
        sim = (
            f"{s['received']}/{s['trials']} {s['success_ratio']:.0%} "
            f"[{s['ci95'][0]:.0%},{s['ci95'][1]:.0%}]"
            if s["trials"]
            else "n/a"
        )
        o = s["observed"]
        obs = (
            f"{o['received']}/{o['trials']} {o['success_ratio']:.0%} "
            f"[{o['ci95'][0]:.0%},{o['ci95'][1]:.0%}]"
        )
        band = o.get("band95_at_simulated")
        verdict = "n/a" if band is None else f"{'yes' if o['reproduced'] else 'no'} {band}"
        lines.append(f"{strategy:34}{sim:>24}{obs:>26}  {verdict}")
    return "\n".join(lines)


def givers_figure(summary: dict[str, Any], path: Path) -> None:
    import numpy as np

    from handing_sim.analysis.report import _plt

    plt = _plt()
    names = list(summary)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(8, 4))
    for offset, key, label, color in (
        (-0.18, None, "simulated", "#4c72b0"),
        (0.18, "observed", "observed (Table 1)", "#dd8452"),
    ):
        vals = [(summary[n][key] if key else summary[n]) for n in names]
        ratio = np.array([v["success_ratio"] or 0.0 for v in vals])
        lo = ratio - np.array([v["ci95"][0] for v in vals])
        hi = np.array([v["ci95"][1] for v in vals]) - ratio
        ax.bar(x + offset, ratio, 0.36, yerr=[lo, hi], capsize=4, label=label, color=color)
    ax.set_xticks(x, [n.replace("_", " ").replace("and ", "and\n") for n in names], fontsize=7)
    ax.set_ylim(0, 1)
    ax.set_xlabel("giver strategy")
    ax.set_ylabel("success ratio (received / trials; bars: 95% Wilson)")
    ax.set_title("Human-giver strategies: simulated vs observed")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run_givers(
    loaded: LoadedScenario,
    trials_per_strategy: int,
    seed: int,
    out: Path,
    workers: int = 2,
    backend: str = "process",
    params: PedestrianParams | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    results_folder.prepare(out)
    with results_folder.locked(out):
        results_folder.check_links(out)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=trials_per_strategy * len(STRATEGIES), unit="trial", desc="givers")
        # A new study each time (no resume): the file starts empty, each record is appended
        # whole as it finishes.
        results_folder.write_text(out, results_folder.TRIALS_FILE, "")

        def write(record: dict[str, Any]) -> None:
            results_folder.append_record(out, record)
            if bar is not None:
                bar.update(1)

        try:
            rows = simulate(
                loaded, trials_per_strategy, seed, params, workers, backend, on_record=write
            )
        finally:
            if bar is not None:
                bar.close()
        summary = givers_summary(rows)
        results_folder.write_json(out, "givers.json", summary)
    givers_figure(summary, out / "givers.png")
    return summary
