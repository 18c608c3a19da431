"""The field experiment and its results folder: `experiment`, `report`, `recode`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from handing_sim.cli.common import (
    out_dir,
    parse_conditions,
    pedestrian_model_arg,
    positive,
    scenario_arg,
)
from handing_sim.core.errors import UserError


def cmd_experiment(args: argparse.Namespace) -> int:
    from handing_sim.analysis import report
    from handing_sim.analysis.export import write_trials_csv
    from handing_sim.sim import scenario
    from handing_sim.studies.experiment import format_table, run_experiment

    loaded = scenario.load(args.scenario)
    conditions = (
        parse_conditions(args.conditions)
        if args.conditions
        else loaded.scenario.experiment.conditions
    )
    n = args.trials_per_condition or loaded.scenario.experiment.trials_per_condition
    out = out_dir(args.out)
    args.out = str(out)  # so an interruption can say where to resume
    save = None if args.save_trajectories is None else args.save_trajectories
    summary = run_experiment(
        loaded,
        conditions,
        n,
        args.seed,
        out,
        workers=args.workers,
        backend=args.backend,
        address=args.address,
        save_trajectories=save,
        progress=not args.quiet,
        pedestrian_model=args.pedestrian_model,
        preload=(report.preload,),
    )
    rows = report.load_rows(out)
    report.write_figures(out, summary, rows, loaded.scenario.hall)
    write_trials_csv(out, rows, report.condition_order(summary, rows))
    print(format_table(summary))
    print(
        f"results in {out}/ (trials.jsonl, trials.csv, summary.json, success.png, "
        "reactions.png, trajectories.png; `handing-sim report` adds report.html and replays)"
    )
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from handing_sim.analysis import report
    from handing_sim.analysis.export import write_trials_csv
    from handing_sim.analysis.replay import write_replays
    from handing_sim.core import results_folder
    from handing_sim.sim import scenario
    from handing_sim.studies.experiment import format_table, summarize

    out = Path(args.dir)
    if not (out / "trials.jsonl").is_file():
        raise UserError(f"{out}: no trials.jsonl in this folder")
    # Read and check everything before writing anything.
    loaded = scenario.load(out / "scenario.toml" if (out / "scenario.toml").is_file() else None)
    rows = report.load_rows(out)
    old = _old_summary(out / "summary.json")
    # The tested pair first, in the order it was run (summary.json's keys are sorted).
    seen = list(dict.fromkeys(r["condition"] for r in rows))
    tested = [c for c in old.get("tested", []) if isinstance(c, str)]
    conditions = list(dict.fromkeys([*tested, *seen]))
    seed = old.get("seed", 0)
    summary = summarize(rows, conditions, loaded, seed if isinstance(seed, int) else 0)
    with results_folder.locked(out):
        results_folder.check_links(out)
        results_folder.write_json(out, "summary.json", summary)
        report.write_figures(out, summary, rows, loaded.scenario.hall)
        write_trials_csv(out, rows, report.condition_order(summary, rows))
        pages, _ = write_replays(out, rows, loaded.scenario.hall, report.load_recording)
        page = report.write_report_html(out, summary, rows, pages)
    print(format_table(summary))
    print(f"wrote {page} (table, figures, {len(pages)} trial replays), trials.csv")
    return 0


def _old_summary(path: Path) -> dict[str, Any]:
    """The summary.json a report rebuilds (for the tested pair and the seed), if readable."""
    if not path.is_file():
        return {}
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise UserError(f"{path}: not readable JSON ({exc}); delete it to rebuild it") from None
    return old if isinstance(old, dict) else {}


def cmd_recode(args: argparse.Namespace) -> int:
    from handing_sim.analysis.recode import recode_folder

    changed = recode_folder(Path(args.dir))
    print(f"recoded {args.dir}: {changed} reaction(s) changed")
    return cmd_report(args)


def register(sub: Any) -> None:
    """Add this module's subcommands to the `handing-sim` parser."""
    p = sub.add_parser("experiment", help="run the field experiment (both conditions)")
    scenario_arg(p)
    p.add_argument(
        "--conditions",
        default=None,
        help="comma-separated controllers (default: the scenario's, proposed,frontal)",
    )
    p.add_argument("--trials-per-condition", type=positive, default=None, metavar="N")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=positive, default=2)
    p.add_argument("--backend", choices=("serial", "process", "ray"), default="process")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="output folder (default results/<timestamp>/); re-run on it to resume",
    )
    p.add_argument(
        "--save-trajectories",
        dest="save_trajectories",
        action="store_true",
        default=None,
        help="keep each trial's tracks (default: on for N <= 100)",
    )
    p.add_argument("--no-save-trajectories", dest="save_trajectories", action="store_false")
    pedestrian_model_arg(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_experiment)

    p = sub.add_parser(
        "report",
        help="rebuild summary, figures and trials.csv of a results folder; write report.html "
        "with a replay page per trial",
    )
    p.add_argument("dir")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("recode", help="re-run the reaction coder on saved trajectories")
    p.add_argument("dir")
    p.set_defaults(func=cmd_recode)
