"""The `handing-sim` command. Exit status 0 on success, 2 on a user error (one line on stderr,
no traceback), 1 on an internal failure."""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from handing_sim.errors import UserError


def _out_dir(arg: str | None) -> Path:
    if arg:
        return Path(arg)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("results") / stamp


def _conditions(text: str) -> tuple[str, ...]:
    names = tuple(c.strip() for c in text.split(",") if c.strip())
    if not names:
        raise UserError("--conditions: give at least one controller name")
    for name in names:
        validate_name(name)
    return names


def validate_name(name: str) -> None:
    """A UserError naming the allowed controllers when `name` is not one."""
    from handing_sim.control.registry import make_controller

    make_controller(name)


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def cmd_experiment(args: argparse.Namespace) -> int:
    from handing_sim import report, scenario
    from handing_sim.experiment import format_table, run_experiment

    loaded = scenario.load(args.scenario)
    conditions = (
        _conditions(args.conditions) if args.conditions else loaded.scenario.experiment.conditions
    )
    n = args.trials_per_condition or loaded.scenario.experiment.trials_per_condition
    out = _out_dir(args.out)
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
    )
    rows = report.load_rows(out)
    report.write_figures(out, summary, rows, loaded.scenario.hall)
    print(format_table(summary))
    print(
        f"results in {out}/ (trials.jsonl, summary.json, success.png, reactions.png, "
        "trajectories.png)"
    )
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from handing_sim import report, scenario
    from handing_sim.experiment import format_table, summarize

    out = Path(args.dir)
    if not (out / "trials.jsonl").is_file():
        raise UserError(f"{out}: no trials.jsonl in this folder")
    loaded = scenario.load(out / "scenario.toml" if (out / "scenario.toml").is_file() else None)
    rows = report.load_rows(out)
    old = json.loads((out / "summary.json").read_text()) if (out / "summary.json").is_file() else {}
    # The tested pair first, in the order it was run (summary.json's keys are sorted).
    seen = list(dict.fromkeys(r["condition"] for r in rows))
    conditions = list(dict.fromkeys([*old.get("tested", []), *seen]))
    summary = summarize(rows, conditions, loaded, old.get("seed", 0))
    (out / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    report.write_figures(out, summary, rows, loaded.scenario.hall)
    print(format_table(summary))
    return 0


def cmd_recode(args: argparse.Namespace) -> int:
    from handing_sim.recode import recode_folder

    changed = recode_folder(Path(args.dir))
    print(f"recoded {args.dir}: {changed} reaction(s) changed")
    return cmd_report(args)


def cmd_trial(args: argparse.Namespace) -> int:
    from handing_sim import scenario
    from handing_sim.timeline_text import format_trial
    from handing_sim.trial import run_trial

    loaded = scenario.load(args.scenario)
    validate_name(args.condition)
    record, _ = run_trial(loaded.scenario, args.condition, args.trial, args.seed)
    if args.json:
        print(json.dumps(record, indent=2, sort_keys=True))
    else:
        print(format_trial(record))
    if args.video:
        from handing_sim.video import write_trial_video

        paths = write_trial_video(
            loaded.scenario, args.condition, args.trial, args.seed, Path(args.video)
        )
        print("video: " + ", ".join(str(p) for p in paths))
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from handing_sim.viewer import view

    return view(args.scenario)


def cmd_demo(args: argparse.Namespace) -> int:
    from handing_sim.demo import run_demo

    path = run_demo(Path(args.out))
    print(f"wrote {path}")
    return 0


def cmd_givers(args: argparse.Namespace) -> int:
    from handing_sim import scenario
    from handing_sim.givers import format_givers, run_givers

    loaded = scenario.load(args.scenario or "giver_study")
    out = _out_dir(args.out)
    summary = run_givers(
        loaded,
        args.trials_per_strategy,
        args.seed,
        out,
        workers=args.workers,
        progress=not args.quiet,
    )
    print(format_givers(summary))
    print(f"results in {out}/ (givers.json, givers.png, trials.jsonl)")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from handing_sim import scenario
    from handing_sim.calibration import calibrate, format_calibration

    loaded = scenario.load(args.scenario or "giver_study")
    out = _out_dir(args.out)
    result = calibrate(
        loaded,
        args.evaluations,
        args.trials_per_strategy,
        args.seed,
        out,
        workers=args.workers,
        progress=not args.quiet,
        sampler=args.sampler,
    )
    print(format_calibration(result))
    print(
        f"results in {out}/ (calibrated_params.json, calibration_history.json, "
        "calibration.db); re-run with the same --out to continue"
    )
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from handing_sim import scenario
    from handing_sim.sweep import parse_param, run_sweep

    loaded = scenario.load(args.scenario)
    grid = [parse_param(p) for p in args.param]
    out = _out_dir(args.out)
    run_sweep(
        loaded,
        grid,
        args.trials_per_condition,
        args.seed,
        out,
        workers=args.workers,
        backend=args.backend,
        progress=not args.quiet,
    )
    print(f"results in {out}/ (sweep.csv, sweep.png, one folder per point)")
    return 0


def cmd_sensitivity(args: argparse.Namespace) -> int:
    from handing_sim import scenario
    from handing_sim.pedestrians.calibrated import CALIBRATED_FILE
    from handing_sim.sensitivity import format_sensitivity, run_sensitivity

    loaded = scenario.load(args.scenario)
    calibrated = Path(args.calibrated) if args.calibrated else CALIBRATED_FILE
    if not calibrated.is_file():
        raise UserError(f"{calibrated}: no calibrated parameters (run handing-sim calibrate)")
    result = run_sensitivity(
        loaded,
        args.trials_per_condition,
        args.draws,
        args.seed,
        _out_dir(args.out),
        workers=args.workers,
        calibrated=calibrated,
    )
    print(format_sensitivity(result))
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from handing_sim import scenario

    loaded = scenario.load(args.scenario)
    s = loaded.scenario
    print(
        f"{loaded.path}: ok ({s.name}: {s.hall.length:g} m x {s.hall.width:g} m, "
        f"conditions {', '.join(s.experiment.conditions)}, sha256 {loaded.sha256[:12]})"
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="handing-sim",
        description="Simulate a robot handing flyers to walking pedestrians (Shi et al. 2013).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def scenario_arg(p: argparse.ArgumentParser, default: str = "field_experiment") -> None:
        p.add_argument(
            "--scenario",
            metavar="PATH",
            default=None,
            help=f"scenario TOML (default: the shipped {default}.toml)",
        )

    p = sub.add_parser("experiment", help="run the field experiment (both conditions)")
    scenario_arg(p)
    p.add_argument(
        "--conditions",
        default=None,
        help="comma-separated controllers (default: the scenario's, proposed,frontal)",
    )
    p.add_argument("--trials-per-condition", type=_positive, default=None, metavar="N")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=_positive, default=2)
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
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_experiment)

    p = sub.add_parser("trial", help="run one trial and print its timeline")
    scenario_arg(p)
    p.add_argument("--condition", required=True)
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--trial", type=int, default=0, help="trial index (sets the time slot)")
    p.add_argument("--video", metavar="OUT.mp4", default=None)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_trial)

    p = sub.add_parser("report", help="rebuild summary and figures of a results folder")
    p.add_argument("dir")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("recode", help="re-run the reaction coder on saved trajectories")
    p.add_argument("dir")
    p.set_defaults(func=cmd_recode)

    p = sub.add_parser("sensitivity", help="predictions across the calibration spread")
    scenario_arg(p)
    p.add_argument("--trials-per-condition", type=_positive, default=30, metavar="N")
    p.add_argument("--draws", type=int, default=8, help="parameter draws for the interval")
    p.add_argument("--calibrated", default=None, help="calibrated_params.json (default shipped)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=_positive, default=2)
    p.add_argument("--out", metavar="DIR", default=None)
    p.set_defaults(func=cmd_sensitivity)

    p = sub.add_parser("validate", help="check a scenario file and exit (2 with the error)")
    scenario_arg(p)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("view", help="open the scene in MuJoCo's viewer (needs a display)")
    scenario_arg(p)
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("demo", help="drive a short scripted path headless, write a top-down PNG")
    p.add_argument("--out", default="demo.png")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("givers", help="simulate the four human-giver strategies (Table 1)")
    scenario_arg(p, "giver_study")
    p.add_argument("--trials-per-strategy", type=_positive, default=100, metavar="N")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=_positive, default=2)
    p.add_argument("--out", metavar="DIR", default=None)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_givers)

    p = sub.add_parser("calibrate", help="fit the calibrated pedestrian parameters to Table 1")
    scenario_arg(p, "giver_study")
    p.add_argument("--evaluations", type=_positive, default=40, metavar="E")
    p.add_argument("--trials-per-strategy", type=_positive, default=40, metavar="N")
    p.add_argument(
        "--sampler",
        choices=("sobol", "tpe"),
        default="sobol",
        help="sobol: a space-filling design read through the emulator (default); tpe: optuna's "
        "sequential optimiser",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=_positive, default=2)
    p.add_argument("--out", metavar="DIR", default=None)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("sweep", help="an experiment per point of a parameter grid")
    scenario_arg(p)
    p.add_argument(
        "--param",
        action="append",
        required=True,
        metavar="KEY=SPEC",
        help="dotted scenario key and values: a,b,c or lo:hi:n (repeatable)",
    )
    p.add_argument("--trials-per-condition", type=_positive, default=30, metavar="N")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=_positive, default=2)
    p.add_argument("--backend", choices=("serial", "process", "ray"), default="process")
    p.add_argument("--out", metavar="DIR", default=None)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_sweep)

    from handing_sim import cli_extra

    cli_extra.add_commands(sub, scenario_arg)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"handing-sim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        out = getattr(args, "out", None)
        hint = f" re-run with --out {out} to resume" if out else ""
        print(f"handing-sim: interrupted; finished trials are kept.{hint}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
