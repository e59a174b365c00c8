"""Simulation.state() / from_state(): the checkpoint's content without a file."""

from __future__ import annotations

import json

import numpy as np

from plugdem import Simulation
from plugdem.engine.motion import Rotate

from ..engine.test_bonds import bonded_box
from .test_checkpoint import _arrays


def test_state_round_trip_in_memory_bit_for_bit():
    """from_state(state()) continues as the uninterrupted run, bonds, a moving wall and
    the random generator included; the state is a copy, not the running arrays."""
    def make():
        sim = bonded_box(seed=3)
        sim.set_motion("wall5", Rotate(axis=(0, 0, 1), point=(0.004, 0.004, 0.0085),
                                       rate=1.0))
        sim.rng = np.random.default_rng(7)
        return sim

    a = make()
    a.run(steps=300)
    ref, n_intact = _arrays(a), a.bonds.n_intact()
    draw = a.rng.random()

    b = make()
    b.run(steps=150)
    config, arrays = b.state()
    json.loads(json.dumps(config, default=float))  # plain data (NumPy scalars aside)
    x_saved = arrays["particles/x"].copy()
    b.run(steps=10)  # the running simulation does not change the state taken
    assert np.array_equal(arrays["particles/x"], x_saved)

    c = Simulation.from_state(config, arrays)
    c.run(steps=150)
    got = _arrays(c)
    assert c.step_count == a.step_count and c.time == a.time
    for k in ref:
        assert np.array_equal(ref[k], got[k]), k
    assert c.bonds.n_intact() == n_intact
    assert c.rng.random() == draw
    # the arrays given are copied: the rebuilt simulation does not write into them
    assert np.array_equal(arrays["particles/x"], x_saved)


def test_the_checkpoint_is_the_state_on_file(tmp_path):
    """read_checkpoint(save(path)) gives back state(): the same config and arrays."""
    from plugdem.io.checkpoint import read_checkpoint

    sim = bonded_box(seed=4)
    sim.run(steps=50)
    config, arrays = sim.state()
    got_config, got_arrays = read_checkpoint(sim.save(tmp_path / "s.npz"))
    assert json.loads(json.dumps(config, default=float)) == got_config
    assert set(arrays) == set(got_arrays)
    for k, v in arrays.items():
        assert v.dtype == got_arrays[k].dtype and np.array_equal(v, got_arrays[k]), k
