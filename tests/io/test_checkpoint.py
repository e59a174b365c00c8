"""Checkpoints: save + load + continue equals an uninterrupted run, bit for bit."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from plugdem import Simulation
from plugdem.engine.motion import Rotate

from ..engine.test_neighbor_list import stirred_box


def _arrays(sim):
    p = sim.particles
    out = {"x": p.positions, "v": p.velocities, "w": p.angular_velocities, "f": p.forces}
    for name, w in sim.walls.items():
        out[f"wall_{name}"] = w.force
        out[f"wallc_{name}"] = w.center
    return out


def test_checkpoint_round_trip_bit_for_bit(tmp_path):
    a = stirred_box(seed=5)
    a.set_motion("wall5", Rotate(axis=(0, 0, 1), point=(0.004, 0.004, 0.0085), rate=1.0))
    a.run(steps=600)
    ref = _arrays(a)

    b = stirred_box(seed=5)
    b.set_motion("wall5", Rotate(axis=(0, 0, 1), point=(0.004, 0.004, 0.0085), rate=1.0))
    b.run(steps=300)
    path = b.save(tmp_path / "mid.npz")
    c = Simulation.load(path)
    c.run(steps=300)
    got = _arrays(c)
    assert c.step_count == a.step_count and c.time == a.time
    for k in ref:
        assert np.array_equal(ref[k], got[k]), k
    # the wall histories continue too
    assert np.array_equal(c.walls["wall0"].history["force"], a.walls["wall0"].history["force"])


def test_checkpoint_never_half_written(tmp_path):
    """A process killed while writing leaves the previous checkpoint intact."""
    sim = stirred_box(seed=1)
    path = tmp_path / "ck.npz"
    sim.save(path)
    before = path.read_bytes()
    code = f"""
import sys, time
sys.path.insert(0, {str(os.getcwd())!r})
from tests.engine.test_neighbor_list import stirred_box
import plugdem.io.checkpoint as ck
import numpy as np
real = np.savez
def slow(fh, **kw):
    real(fh, **kw); print("written", flush=True); time.sleep(30)
ck.np.savez = slow
s = stirred_box(seed=1)
s.run(steps=10)
s.save({str(path)!r})
"""
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "written"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert path.read_bytes() == before
    Simulation.load(path)  # still readable


def test_bad_checkpoint_gives_clear_error(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a readable plugdem checkpoint"):
        Simulation.load(bad)
    with pytest.raises(FileNotFoundError):
        Simulation.load(tmp_path / "missing.npz")
