"""The bodies' writes of a control step computed before its physics steps
(`PedestrianBodies.scripted`, for a control step run in one rollout call) against the same
syncs one at a time, bit for bit: the positions written at each step, and the hands, their
rest flags and the hand clock they leave behind; `rewind` returns to before; a hand reaching
for the flyer in the clip (its path follows the flyer site) is never scripted."""

from __future__ import annotations

import numpy as np
from _crowd_states import people_around_robot
from hypothesis import given, settings
from hypothesis import strategies as st

from handing_sim.pedestrians.model import CrowdState
from handing_sim.sim.stepper import PedestrianBodies
from handing_sim.sim.world import World

_WORLD = World(n_pedestrians=6)
DT = _WORLD.dt


def _state(seed: int, t: float, n: int, reaching: bool) -> CrowdState:
    """`n` people around the robot (the flyer site within their arms' reach), walking slowly;
    the same people and bodies for the same seed, reaching or not."""
    ids = np.arange(n) + 10
    return people_around_robot(np.random.default_rng(seed), t, ids, np.full(n, reaching))


def _times(t: float) -> tuple[float, ...]:
    return tuple(t + (k + 1) * DT for k in range(19))  # a control step's syncs but the last


def _after_reaching(seed: int, n: int, rows: np.ndarray) -> PedestrianBodies:
    """Bodies whose hands reached for the flyer site for one control step and now go back."""
    _WORLD.reset()
    bodies = PedestrianBodies(_WORLD)
    bodies.begin(_state(seed, 0.0, n, reaching=True), 0.0)
    for ts in _times(0.0):
        bodies.sync(ts)
    bodies.begin(_state(seed, 0.1, n, reaching=False), 0.1)
    return bodies


def _kept(bodies: PedestrianBodies) -> tuple[np.ndarray, list[bool], float]:
    pk = bodies._pack
    assert pk is not None
    return pk.hands.copy(), list(pk.at_rest), bodies._t_hand


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 6), data=st.data())
def test_scripted_writes_are_the_syncs_writes(seed: int, n: int, data: st.DataObject) -> None:
    picked = data.draw(st.lists(st.integers(0, n - 1), min_size=1, unique=True))
    rows = np.array(sorted(picked))
    # One at a time.
    bodies = _after_reaching(seed, n, rows)
    bodies.prepare(_times(0.1), rows)
    written = []
    for ts in _times(0.1):
        bodies.sync(ts, rows)
        written.append(_WORLD.data.mocap_pos.copy())
    plain = _kept(bodies)
    # Beforehand.
    bodies = _after_reaching(seed, n, rows)
    script = bodies.scripted(_times(0.1), rows)
    assert script is not None
    for k, mocap in enumerate(written):
        np.testing.assert_array_equal(script.points[k], mocap[script.ids])
    np.testing.assert_array_equal(script.quats, _WORLD.data.mocap_quat[script.ids])
    scripted = _kept(bodies)
    if script.mark is not None:  # some hand was on its way back: the syncs' state is kept
        np.testing.assert_array_equal(scripted[0], plain[0])
        assert scripted[1:] == plain[1:]
        # ... and undone by rewind, after which the syncs one at a time write the same.
        bodies.rewind(script)
        bodies.prepare(_times(0.1), rows)
        for ts, mocap in zip(_times(0.1), written, strict=True):
            bodies.sync(ts, rows)
            np.testing.assert_array_equal(_WORLD.data.mocap_pos[script.ids], mocap[script.ids])
        np.testing.assert_array_equal(_kept(bodies)[0], plain[0])


def test_some_hands_go_back_in_the_examples() -> None:
    """The examples above include hands on their way back (the scripted syncs run the arm
    model), not only hands at rest."""
    moving = 0
    for seed in range(10):
        bodies = _after_reaching(seed, 4, np.arange(4))
        script = bodies.scripted(_times(0.1), np.arange(4))
        assert script is not None
        moving += script.mark is not None
    assert moving >= 3


def test_a_hand_reaching_for_the_flyer_in_the_clip_is_not_scripted() -> None:
    _WORLD.reset()
    bodies = PedestrianBodies(_WORLD)
    bodies.begin(_state(1, 0.0, 3, reaching=True), 0.0)
    bodies.sync(0.0)  # the newcomers placed
    assert _WORLD.flyer_holder() is None
    assert bodies.scripted(_times(0.0), np.arange(3)) is None
