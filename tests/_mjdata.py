"""What the next physics steps and the world's readers use of mjData, copied for comparisons
bit for bit (tests/test_scripted_steps.py, tests/test_step_memo.py)."""

from __future__ import annotations

import numpy as np

from handing_sim.sim.world import World

FIELDS = (
    "time",
    "qpos",
    "qvel",
    "act",
    "qacc_warmstart",
    "ctrl",
    "mocap_pos",
    "mocap_quat",
    "xpos",
    "site_xpos",
    "site_xmat",
    "sensordata",
    "qacc",
)


def mjdata(world: World, extra: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Copies of `FIELDS` and `extra`, the contacts' geoms and distances and the warning
    counts."""
    d = world.data
    out = {name: np.array(getattr(d, name)).copy() for name in (*FIELDS, *extra)}
    out["contacts"] = d.contact.geom[: d.ncon].copy()
    out["contact_dist"] = d.contact.dist[: d.ncon].copy()
    out["warnings"] = d.warning.number.copy()
    return out
