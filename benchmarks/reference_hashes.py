"""Reference hashes for checking a refactor bit for bit: the records (without their
machine-dependent `timing`), tracks and summaries of 3 scenarios x 16 trials, run through the
CLI, and 4 gym-env episodes (observations, rewards, final info) through the public API.

    python benchmarks/reference_hashes.py [--env-only] [--all-compiled] > before.json
    # ... change the code ...
    python benchmarks/reference_hashes.py [--env-only] [--all-compiled] | diff before.json -

About 30 s on 2 cores. Equal hashes mean the same simulation output, byte for byte.
`--all-compiled` puts every crowd on the compiled crowd (the ORCA and the kernels that a crowd
of capacity above `locomotion.COMPILED_ABOVE` steps with), whose output must be pyrvo's and
Python's: the same hashes with and without it."""

import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def h(b):
    return hashlib.sha256(b).hexdigest()[:16]


# Every crowd on the compiled crowd (the crowd module reads the name it imported).
_ALL_COMPILED = "import handing_sim.pedestrians.crowd as crowd; crowd.COMPILED_ABOVE = -1"


def _all_compiled():
    import handing_sim.pedestrians.crowd as crowd

    crowd.COMPILED_ABOVE = -1


def experiment_hashes(tmp, all_compiled=False):
    out = {}
    cli = ["handing-sim"]
    if all_compiled:
        run_cli = "; import sys; from handing_sim.cli import main; sys.exit(main())"
        cli = [sys.executable, "-c", _ALL_COMPILED + run_cli]
    for sc, seed in (
        ("scenarios/field_experiment.toml", 11),
        ("scenarios/busy_afternoon.toml", 12),
        ("scenarios/narrow_gate.toml", 13),
    ):
        d = Path(tmp) / Path(sc).stem
        subprocess.run(
            [
                *cli,
                "experiment",
                "--scenario",
                sc,
                "--trials-per-condition",
                "8",
                "--seed",
                str(seed),
                "--workers",
                "2",
                "--out",
                str(d),
                "--quiet",
            ],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        rows = [json.loads(line) for line in open(d / "trials.jsonl") if line.strip()]
        for r in rows:
            r.pop("timing", None)
        rows.sort(key=lambda r: (r["condition"], r["trial"]))
        out[sc + ":records"] = h(json.dumps(rows, sort_keys=True).encode())
        th = hashlib.sha256()
        for f in sorted((d / "trajectories").glob("*.npz")):
            z = np.load(f)
            for k in sorted(z.files):
                th.update(k.encode())
                th.update(np.ascontiguousarray(z[k]).tobytes())
        out[sc + ":tracks"] = th.hexdigest()[:16]
        s = json.load(open(d / "summary.json"))
        s.pop("git_sha", None)
        s.pop("timing", None)
        s.pop("wall_s", None)
        out[sc + ":summary"] = h(json.dumps(s, sort_keys=True, default=str).encode())
    return out


def env_hashes():
    import gymnasium as gym
    from handing_sim.policies import load

    out = {}
    for name in ("proposed", "random"):
        for seed in (0, 1):
            env = gym.make("handing_sim/Handing-v0")
            pol = (
                load(name)
                if name != "random"
                else load("random", action_space=env.action_space, seed=seed)
            )
            obs, info = env.reset(seed=seed)
            pol.reset(info)
            hh = hashlib.sha256()
            done = False
            steps = 0
            while not done and steps < 900:
                a = pol.act(obs)
                obs, r, term, trunc, info = env.step(a)
                for k in sorted(obs):
                    hh.update(np.ascontiguousarray(obs[k]).tobytes())
                hh.update(np.float64(r).tobytes())
                done = term or trunc
                steps += 1
            info = dict(info)
            rec = dict(info.get("record") or {})
            rec.pop("timing", None)
            info["record"] = rec
            hh.update(json.dumps(info, sort_keys=True, default=str).encode())
            out[f"env:{name}:{seed}"] = f"{hh.hexdigest()[:16]} steps={steps}"
            env.close()
    return out


if __name__ == "__main__":
    res = {}
    all_compiled = "--all-compiled" in sys.argv
    if all_compiled:
        _all_compiled()
    if "--env-only" not in sys.argv:
        with tempfile.TemporaryDirectory() as tmp:
            res.update(experiment_hashes(tmp, all_compiled))
    res.update(env_hashes())
    print(json.dumps(res, indent=1, sort_keys=True))
