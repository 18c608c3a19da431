"""Why a trial's control steps watch people at every physics step, and which of those run the
physics in one rollout call (`Stepper._run_scripted`), all but the last step in one call with
the hands following the flyer site afterwards (`Stepper._run_reaching`), or one step at a time.

    python benchmarks/per_step_path.py [--trials 4] [--seed 0] [--scenario giver_study]

A control step in which `Stepper.watched_rows` names anyone moves those people at every
physics step; else MuJoCo runs its 20 steps alone in one call. That test is decided before the
step, from bounds: the robot's reach over every joint angle (`robot_reach_bound`), its motion
under ROBOT_ACCEL_BOUND, each person's travel in any direction. A watched control step runs
its physics in one rollout call too, the moves between steps given beforehand, unless a hand
reaches for the flyer in the clip (its path follows the flyer site) or a hand came near the
flyer site: then all but its last physics step run in one call, and the hands follow the
sites it recorded, step by step, as the handover rule does; only a control step in which
someone enters or leaves (the model changes after the first step) runs one step at a time.
A control step in which only hands in motion are watched, too far for them to reach anything
the robot can reach (`Stepper._hands_far`), runs MuJoCo alone as well, the hands moved on step
by step outside it. A control step nobody is watched in is replayed from the world's memo
(`World.advance_alone`) when the world ran it from the same state before. This counts, over
field-experiment trials of both conditions (or, with `--scenario giver_study`, the human
givers' trials of the four strategies) on one world (as a worker runs them), the watched
control steps and why they were watched:

- someone's body or hanging hand within the worst-case bound (what watched_rows tests);
- only hands in motion (reaching, or on their way back) of people outside that bound;
- someone's body or hand actually within the robot's reach of its root at one of the step's
  syncs (measured afterwards; the robot is then one 5 ms step on from where MuJoCo's collision
  test saw it, a few millimetres; in a step run in one rollout call, at its last sync only);

then how many ran in one rollout call and why the others ran one step at a time, how many of
the unwatched ones were replayed, and the wall time per control step on each path."""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from handing_sim.sim import scenario
from handing_sim.sim.stepper import (
    CONTACT_SLACK,
    ROBOT_ACCEL_BOUND,
    PedestrianBodies,
    Stepper,
    robot_within_tilt_bound,
)
from handing_sim.sim.trial import run_trial
from handing_sim.sim.world import World
from handing_sim.studies.giver_study import STRATEGIES


class _Census:
    """Per control step: the path taken, why, and the closest actual approach."""

    def __init__(self) -> None:
        self.steps: list[dict[str, Any]] = []
        self.current: dict[str, Any] | None = None

    def rows(self, fn: Callable[..., np.ndarray | None]) -> Callable[..., np.ndarray | None]:
        def wrapped(stepper: Stepper) -> np.ndarray | None:
            rows = fn(stepper)
            bodies, world = stepper.bodies, stepper.world
            pk = bodies._pack
            if self.current is None:
                return rows
            if rows is not None and len(rows) and pk is not None and not bodies._leaving:
                # watched_rows' distance test alone; the rest of its rows are hands in motion.
                speed = float(np.hypot(*world.robot_velocity()))
                horizon = stepper.n_sub * world.dt
                radius = (
                    stepper.reach
                    + speed * horizon
                    + 0.5 * ROBOT_ACCEL_BOUND * horizon**2
                    + CONTACT_SLACK
                )
                c = np.asarray(world.robot_pose(), dtype=float)[:2]
                near = bodies.within_bound(
                    c, radius, world.pedestrian_radius, stepper.monitor.radius_m, horizon
                )
                self.current["bound"] = bool(near.any())
            else:
                self.current["bound"] = rows is None or len(rows) > 0
            self.current["tilted"] = not robot_within_tilt_bound(world)
            if rows is not None and len(rows) and pk is not None:
                in_clip = world.flyer_holder() is None
                self.current["reaching"] = in_clip and any(pk.reaching[k] for k in rows.tolist())
                self.current["coming_going"] = bool(bodies._leaving or bodies._entering)
            return rows

        return wrapped

    def sync(self, fn: Callable[..., None]) -> Callable[..., None]:
        def wrapped(bodies: PedestrianBodies, t: float, rows: Any = None, site: Any = None) -> None:
            fn(bodies, t, rows, site)
            world = bodies.world
            cur = self.current
            if cur is None:
                return
            cur["syncs"] += 1
            active = world._ped_active
            if not active.any():
                return
            x, y, _ = world.robot_pose()
            pos = world.data.mocap_pos
            body = pos[world._ped_mocap[active], :2]
            hand = pos[world._hand_mocap[active], :2]
            gap = min(
                float(np.hypot(body[:, 0] - x, body[:, 1] - y).min()) - world.pedestrian_radius,
                float(np.hypot(hand[:, 0] - x, hand[:, 1] - y).min()) - cur["hand_radius"],
            )
            cur["gap"] = min(cur["gap"], gap)

        return wrapped

    def flag(self, key: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        """`fn` (a method answering whether its shortcut ran, alone or first in a tuple), its
        answer kept as `key`."""

        def wrapped(owner: Any, *args: Any) -> Any:
            out = fn(owner, *args)
            if self.current is not None:
                self.current[key] = bool(out[0] if isinstance(out, tuple) else out)
            return out

        return wrapped

    def advance(self, fn: Callable[..., None]) -> Callable[..., None]:
        def wrapped(stepper: Stepper, t: float, state: Any) -> Any:
            self.current = {
                "syncs": 0,
                "bound": False,
                "gap": math.inf,
                "hand_radius": stepper.monitor.radius_m,
                "reach": stepper.reach,
                "scripted": False,
                "following": False,
                "far_hands": False,
                "reaching": False,
                "coming_going": False,
                "replayed": False,
            }
            try:
                return fn(stepper, t, state)
            finally:
                self.steps.append(self.current)
                self.current = None

        return wrapped


def _run(
    loaded: scenario.LoadedScenario, trials: int, seed: int, conditions: tuple[str, ...]
) -> float:
    """The trials on one new world (its memo empty at the start)."""
    sc = loaded.scenario
    world = World(sc.hall, n_pedestrians=sc.trial.pedestrian_slots, scene=sc.scenario.scene)
    wall = 0.0
    for k in range(trials):
        for cond in conditions:
            t0 = time.perf_counter()
            run_trial(loaded.scenario, cond, k, seed, world=world)
            wall += time.perf_counter() - t0
    return wall


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenario", default=None, help="a shipped scenario or a TOML path")
    args = parser.parse_args()
    loaded = scenario.load(args.scenario)
    conditions: tuple[str, ...] = ("proposed", "frontal")
    if loaded.scenario.name == "giver_study":
        conditions = tuple(STRATEGIES)
    census = _Census()
    saved = (Stepper.watched_rows, PedestrianBodies.sync, Stepper.control_step)
    run_scripted, advance_alone = Stepper._run_scripted, World.advance_alone
    run_reaching, hands_far = Stepper._run_reaching, Stepper._hands_far
    Stepper.watched_rows = census.rows(saved[0])  # type: ignore[method-assign]
    PedestrianBodies.sync = census.sync(saved[1])  # type: ignore[method-assign]
    Stepper.control_step = census.advance(saved[2])  # type: ignore[method-assign]
    Stepper._run_scripted = census.flag("scripted", run_scripted)  # type: ignore[method-assign]
    Stepper._run_reaching = census.flag("following", run_reaching)  # type: ignore[method-assign]
    Stepper._hands_far = census.flag("far_hands", hands_far)  # type: ignore[method-assign]
    World.advance_alone = census.flag("replayed", advance_alone)  # type: ignore[method-assign]
    try:
        _run(loaded, args.trials, args.seed, conditions)
    finally:
        Stepper.watched_rows, PedestrianBodies.sync, Stepper.control_step = saved
        Stepper._run_scripted = run_scripted  # type: ignore[method-assign]
        Stepper._run_reaching = run_reaching  # type: ignore[method-assign]
        Stepper._hands_far = hands_far  # type: ignore[method-assign]
        World.advance_alone = advance_alone  # type: ignore[method-assign]
    # The same trials again (the same control steps, in the same order), timed without the
    # census's own work at every sync.
    walls: list[float] = []

    def timed(stepper: Stepper, t: float, state: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return saved[2](stepper, t, state)
        finally:
            walls.append(time.perf_counter() - t0)

    Stepper.control_step = timed  # type: ignore[method-assign]
    try:
        wall = _run(loaded, args.trials, args.seed, conditions)
    finally:
        Stepper.control_step = saved[2]  # type: ignore[method-assign]
    steps = census.steps
    if len(walls) != len(steps):
        raise RuntimeError("the timed run took other control steps than the census")
    n = len(steps)
    following = [k for k, s in enumerate(steps) if s["following"]]
    per_step = [k for k, s in enumerate(steps) if s["syncs"] > 1 and not s["following"]]
    scripted = [k for k, s in enumerate(steps) if s["scripted"]]
    alone = [
        k
        for k, s in enumerate(steps)
        if s["syncs"] <= 1 and not s["scripted"] and not s["following"]
    ]
    replayed = [k for k in alone if steps[k]["replayed"]]
    far_hands = [k for k in alone if steps[k]["far_hands"]]
    run_alone = [k for k in alone if not steps[k]["replayed"]]
    watched = per_step + scripted + following
    bound = sum(steps[k]["bound"] for k in watched)
    hands_only = len(watched) - bound
    near = sum(steps[k]["gap"] <= steps[k]["reach"] for k in watched)
    reaching = sum(steps[k]["reaching"] for k in per_step)
    coming = sum(steps[k]["coming_going"] and not steps[k]["reaching"] for k in per_step)
    fallback = len(per_step) - reaching - coming
    print(f"{len(conditions) * args.trials} trials, {n} control steps after the warm-up")
    print(f"  someone watched at every physics step {len(watched):5d}  {len(watched) / n:6.1%}")
    print(f"    someone within the worst-case bound {bound:5d}  {bound / n:6.1%}")
    print(f"    only hands in motion, farther       {hands_only:5d}  {hands_only / n:6.1%}")
    print(f"    someone actually within reach       {near:5d}  {near / n:6.1%}")
    print(f"  of those, in one rollout call         {len(scripted):5d}  {len(scripted) / n:6.1%}")
    print(f"  all but the last in one call, hands   {len(following):5d}  {len(following) / n:6.1%}")
    print("    following the flyer site afterwards")
    print(f"  and on the per-step path              {len(per_step):5d}  {len(per_step) / n:6.1%}")
    print(f"    a hand reaching for the flyer       {reaching:5d}  {reaching / n:6.1%}")
    print(f"    someone entering or leaving         {coming:5d}  {coming / n:6.1%}")
    print(f"    other (a hand near the flyer site)  {fallback:5d}  {fallback / n:6.1%}")
    print(f"  nobody watched, MuJoCo alone          {len(alone):5d}  {len(alone) / n:6.1%}")
    print(f"    hands in motion far from the robot  {len(far_hands):5d}  {len(far_hands) / n:6.1%}")
    print(f"    replayed from the world's memo      {len(replayed):5d}  {len(replayed) / n:6.1%}")

    def mean_ms(ks: list[int]) -> float:
        return float(np.mean([walls[k] for k in ks])) * 1e3 if ks else 0.0

    print(
        f"physics steps of a control step (wall, mean, timed in a second run): "
        f"{mean_ms(per_step):.2f} ms on the per-step path, {mean_ms(scripted):.2f} ms in one "
        f"rollout call with the watched people moved between steps, {mean_ms(following):.2f} ms "
        f"with the hands following the flyer site after it, {mean_ms(run_alone):.2f} ms "
        f"for MuJoCo alone, {mean_ms(replayed):.2f} ms replayed; the trials' wall {wall:.2f} s"
    )


if __name__ == "__main__":
    main()
