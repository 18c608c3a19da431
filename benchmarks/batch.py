"""Batch throughput on this machine, as ratios measured in one run:

- trials per second with 1 and 2 process workers (goal: 2 workers >= 1.8x of 1 worker),
- Ray on 2 CPUs against the 2-worker process pool (goal: within 10%), if ray is installed,
- startup cost: command start to the first trial finished,
- where the experiment command's own time goes (with --phases): imports until the first
  worker starts, the first and last records, the tail (one worker idle while the other
  finishes), the summary, the figures and the interpreter's exit,
- wall time of a 1,000-trial experiment (with --big).

    python benchmarks/batch.py [--trials 20] [--phases [--workers 2]] [--big]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from handing_sim.sim import scenario
from handing_sim.studies.batch import Task, run_tasks


def throughput(backend: str, workers: int, n: int) -> tuple[float, float]:
    """(trials/s over the whole call, trials/s from the first finished trial to the last).
    The second leaves out the start-up (process spawn, Ray's node start, a world per worker),
    which a long batch pays once; `startup()` reports that on its own."""
    loaded = scenario.load()
    tasks = [Task(c, k) for k in range(n // 2) for c in ("proposed", "frontal")]
    t0 = time.perf_counter()
    stamps = [
        time.perf_counter() for _ in run_tasks(tasks, loaded.scenario, 77, None, backend, workers)
    ]
    total = len(stamps) / (stamps[-1] - t0)
    steady = (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 1 else total
    return total, steady


def startup() -> float:
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "handing_sim.cli",
                "experiment",
                "--trials-per-condition",
                "50",
                "--quiet",
                "--out",
                out,
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        results = Path(out) / "trials.jsonl"
        while not (results.exists() and results.read_text().strip()):
            time.sleep(0.05)
        first = time.perf_counter() - t0
        proc.kill()
        proc.wait()
    return first


# Runs `handing-sim experiment` in this interpreter with time stamps: every fork, every record
# appended, the figures' start and end, and the command's end (the benchmark takes the exit).
_PHASES_SHIM = r"""
import json, os, sys, time
t0, log, argv = float(sys.argv[1]), sys.argv[2], sys.argv[3:]
stamps = []
def stamp(what, **kw):
    stamps.append({"what": what, "t": time.time() - t0, **kw})
os.register_at_fork(after_in_parent=lambda: stamp("fork"))
from handing_sim.core import results_folder
from handing_sim.analysis import report
append, figures = results_folder.append_record, report.write_figures
def append_record(out, record):
    append(out, record)
    stamp("record", worker=record["timing"].get("worker"))
def write_figures(*args):
    stamp("figures")
    figures(*args)
    stamp("figures done")
results_folder.append_record, report.write_figures = append_record, write_figures
from handing_sim.cli import main
sys.argv = ["handing-sim", *argv]  # as the script runs it
try:
    main()
finally:
    stamp("end")
    with open(log, "w") as fh:
        json.dump(stamps, fh)
"""


def phases(workers: int, trials: int, seed: int) -> list[tuple[str, float]]:
    """(phase, seconds) of one `handing-sim experiment` run, from the command's start."""
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "stamps.json"
        argv = [
            *("experiment", "--quiet", "--seed", str(seed), "--workers", str(workers)),
            *("--trials-per-condition", str(trials), "--out", str(Path(tmp) / "out")),
        ]
        t0 = time.time()
        subprocess.run(
            [sys.executable, "-c", _PHASES_SHIM, repr(t0), str(log), *argv],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        total = time.time() - t0
        stamps = json.loads(log.read_text())
    at = {s["what"]: s["t"] for s in reversed(stamps)}  # the first of each
    records = [s for s in stamps if s["what"] == "record"]
    last = {s["worker"]: s["t"] for s in records}
    end = next(s["t"] for s in stamps if s["what"] == "end")
    figures_done = next(s["t"] for s in stamps if s["what"] == "figures done")
    return [
        ("imports and set-up until the first worker starts", at["fork"]),
        ("first record", at["record"]),
        ("last record", records[-1]["t"]),
        ("  of which the tail: one worker idle", records[-1]["t"] - min(last.values())),
        ("summary, run files and trials re-read", at["figures"] - records[-1]["t"]),
        ("figures", figures_done - at["figures"]),
        ("trials.csv and the table", end - figures_done),
        ("interpreter exit", total - end),
        ("total", total),
    ]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--big", action="store_true", help="also time 500 + 500 trials")
    parser.add_argument(
        "--phases",
        action="store_true",
        help="only: where `handing-sim experiment` (30 + 30, seed 0) spends its time",
    )
    parser.add_argument("--workers", type=int, default=2, help="with --phases")
    args = parser.parse_args()
    if args.phases:
        print(f"handing-sim experiment, 30 + 30 trials, seed 0, {args.workers} worker(s):")
        for what, seconds in phases(args.workers, 30, 0):
            print(f"  {what:<52} {seconds:6.2f} s")
        return
    one, one_s = throughput("process", 1, args.trials)
    two, two_s = throughput("process", 2, args.trials)
    print(f"process, 1 worker : {one:.3f} trials/s overall, {one_s:.3f} steady")
    print(
        f"process, 2 workers: {two:.3f} trials/s overall, {two_s:.3f} steady "
        f"({two / one:.2f}x / {two_s / one_s:.2f}x of 1 worker)"
    )
    if importlib.util.find_spec("ray") is not None:
        ray, ray_s = throughput("ray", 2, args.trials)
        print(
            f"ray, 2 CPUs       : {ray:.3f} trials/s overall, {ray_s:.3f} steady "
            f"({ray / two:.2f}x / {ray_s / two_s:.2f}x of the process pool)"
        )
    print(f"startup: {startup():.1f} s from command start to the first trial finished")
    if args.big:
        from handing_sim.studies.experiment import run_experiment

        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            run_experiment(
                scenario.load(),
                ("proposed", "frontal"),
                500,
                0,
                Path(out),
                workers=2,
                save_trajectories=False,
                progress=False,
            )
            print(f"1,000-trial experiment, 2 workers: {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
