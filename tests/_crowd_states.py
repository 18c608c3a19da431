"""Crowd states for the tests of the pedestrian bodies' writes (tests/test_body_writes.py,
tests/test_scripted_bodies.py)."""

from __future__ import annotations

import math

import numpy as np

from handing_sim.pedestrians.model import CrowdState


def people_around_robot(
    rng: np.random.Generator, t: float, ids: np.ndarray, reaching: np.ndarray
) -> CrowdState:
    """People around the robot (the flyer site is within their arms' reach), walking slowly."""
    n = len(ids)
    return CrowdState(
        t=t,
        horizon=0.1,
        ids=ids.astype(np.int64),
        xy=rng.uniform(-0.9, 0.9, (n, 2)),
        vel=rng.uniform(-1.2, 1.2, (n, 2)),
        yaw=rng.uniform(-math.pi, math.pi, n),
        heights=rng.uniform(1.5, 1.9, n),
        shoulder_half=rng.uniform(0.15, 0.22, n),
        shoulder_height=rng.uniform(1.2, 1.5, n),
        arm_length=rng.uniform(0.55, 0.75, n),
        wrist_height=rng.uniform(0.7, 0.9, n),
        reaching=reaching,
        hand_speed=float(rng.uniform(0.5, 2.0)),
        reach_onset_s=float(rng.uniform(0.0, 0.6)),
    )
