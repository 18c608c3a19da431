"""What a longer physics step would do to the robot's base: for each (time step, wheel-servo kv),
the base's acceleration over 0.25 s windows while it ramps to 0.7 m/s and while it turns up to
45 deg/s (the paper's limits, 0.6 m/s^2 and 30 deg/s^2, with the 5% tests/test_robot_base.py
allows), how far it runs ahead of (+) or behind (-) the commanded ramp, how far a 15 s scripted
drive with turns, arm and head motion ends from the same drive at 2 ms with the shipped servo
(the physics the shipped model converges to), and mj_step's cost per simulated second.

    python benchmarks/physics_step.py [--configs 0.005:8,0.002:8,0.01:4.5]

Each configuration runs on a copy of assets/ with the time step and the wheels' kv edited, so
nothing of the shipped model changes. A step longer than 5 ms changes every trial's floats;
adopting one needs the equivalence study (benchmarks/equivalence.py) and the regression guard
(docs/performance.md, "Explored and dropped")."""

from __future__ import annotations

import argparse
import math
import re
import shutil
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from handing_sim.core.paths import assets_dir
from handing_sim.robot.base import BaseLimits
from handing_sim.robot.command import RobotCommand
from handing_sim.sim.stepper import Stepper
from handing_sim.sim.trial import CONTROL_DT
from handing_sim.sim.world import World

SHIPPED = "0.005:8"
REFERENCE = (0.002, 8.0)  # the converged physics of the shipped servo
LIMITS = BaseLimits()
# m/s^2, deg/s^2: the 5% over the paper's limits that tests/test_robot_base.py allows.
A_LIMIT, ALPHA_LIMIT = LIMITS.a_max * 1.05, math.degrees(LIMITS.alpha_max) * 1.05
WINDOW = 0.25  # s
# The scripted drive: (seconds, command), from (-4, -2) facing +x.
DRIVE = (
    (2.0, RobotCommand(v=0.7)),
    (2.0, RobotCommand(v=0.5, omega=math.radians(30), arm_extension=1.0, hand_height=0.9)),
    (
        2.0,
        RobotCommand(
            v=0.3,
            omega=-math.radians(40),
            arm_extension=1.0,
            gaze_target=np.array([2.0, 2.0, 1.5]),
        ),
    ),
    (3.0, RobotCommand(omega=math.radians(45), arm_extension=0.3)),
    (3.0, RobotCommand(v=0.7, gaze_target=np.array([-3.0, 1.0, 1.0]))),
    (3.0, RobotCommand()),
)


def world_with(folder: Path, dt: float, kv: float) -> World:
    """An empty hall whose robot steps at `dt` with wheel servos of gain `kv` (a copy of
    assets/ in `folder`)."""
    if folder.exists():
        shutil.rmtree(folder)
    shutil.copytree(assets_dir(), folder)
    robot = folder / "robovie.xml"
    text = robot.read_text()
    text, n_dt = re.subn(r'timestep="[0-9.e-]+"', f'timestep="{dt!r}"', text)
    text, n_kv = re.subn(
        r'(<velocity name="wheel_\w+" joint="wheel_\w+") kv="[0-9.]+"', rf'\1 kv="{kv!r}"', text
    )
    if (n_dt, n_kv) != (1, 2):
        raise RuntimeError(
            f"{robot}: expected one timestep and two wheel servos, found {n_dt}, {n_kv}"
        )
    robot.write_text(text)
    return World(n_pedestrians=0, scene=str(folder / "mall_hall.xml"))


def ramps(world: World) -> tuple[float, float, float]:
    """(max forward acceleration m/s^2, mean lead over the ramp's middle m/s, max rotational
    acceleration deg/s^2), each acceleration over WINDOW-second windows from rest."""
    out = []
    for pose, cmd, column in (
        ((-5.0, 0.0, 0.0), RobotCommand(v=1.0), 0),
        ((0.0, 0.0, 0.0), RobotCommand(omega=math.radians(90)), 1),
    ):
        world.reset(robot_pose=pose)
        robot = Stepper(world)
        robot.actuators.apply(cmd)
        rows = []
        for _ in range(round(3.0 / world.dt)):
            robot.drive()
            rows.append([world.time, *world.robot_twist()])
        log = np.array(rows)
        w = round(WINDOW / world.dt)
        out.append(((log[w:, column + 1] - log[:-w, column + 1]) / WINDOW).max())
        if column == 0:
            middle = (log[:, 0] > 0.5) & (log[:, 0] < 1.0)
            out.append(float(np.mean(log[middle, 1] - LIMITS.a_max * log[middle, 0])))
    return out[0], out[1], math.degrees(out[2])


def drive(world: World) -> list[tuple[float, float, float]]:
    """The robot's pose at the end of each segment of DRIVE, control step by control step."""
    world.reset(robot_pose=(-4.0, -2.0, 0.0))
    robot = Stepper(world)
    n = max(1, round(CONTROL_DT / world.dt))
    poses = []
    for seconds, cmd in DRIVE:
        robot.actuators.apply(cmd)
        for _ in range(round(seconds / CONTROL_DT)):
            robot.drive(n)
        poses.append(tuple(float(v) for v in world.robot_pose()))
    return poses


def step_cost(world: World, seconds: float = 5.0) -> float:
    """Wall seconds of mj_step per simulated second, the robot driving and turning (fastest of
    three runs: the machine is shared)."""
    best = math.inf
    for _ in range(3):
        world.reset()
        Stepper(world).actuators.apply(RobotCommand(v=0.5, omega=0.3))
        steps = round(seconds / world.dt)
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(world.model, world.data)
        best = min(best, time.perf_counter() - t0)
    return best / seconds


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--configs", default=f"{SHIPPED},0.002:8,0.01:8,0.01:4.5,0.01:5")
    args = parser.parse_args()
    configs = [tuple(float(x) for x in c.split(":")) for c in args.configs.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        reference = drive(world_with(Path(tmp) / "reference", *REFERENCE))
        print(
            f"limits over {WINDOW} s windows: {A_LIMIT:.3f} m/s^2, {ALPHA_LIMIT:.2f} deg/s^2; "
            f"drive errors against dt {REFERENCE[0]} s, kv {REFERENCE[1]:g}"
        )
        for dt, kv in configs:
            world = world_with(Path(tmp) / "config", dt, kv)
            accel, lead, alpha = ramps(world)
            errors = [
                (
                    math.hypot(a[0] - b[0], a[1] - b[1]) * 1e3,
                    abs(math.degrees(math.remainder(a[2] - b[2], 2 * math.pi))),
                )
                for a, b in zip(drive(world), reference, strict=True)
            ]
            ok = "within" if accel <= A_LIMIT and alpha <= ALPHA_LIMIT else "OVER"
            print(
                f"dt {dt:g} s, kv {kv:g}: accel max {accel:.4f} m/s^2, alpha max {alpha:.2f} "
                f"deg/s^2 ({ok} the limits); lead over the ramp {lead:+.4f} m/s; drive error "
                f"max {max(e for e, _ in errors):.0f} mm, {max(d for _, d in errors):.2f} deg; "
                f"mj_step {step_cost(world) * 1e3:.2f} ms per simulated s"
            )


if __name__ == "__main__":
    main()
