"""Results do not depend on how a run is split: wall motions and servos are updated at
step counts only (multiples of each motion's ``every``), never at the extra chunk
boundaries that ``run()`` calls, callbacks, VTK frames, ``until`` checks or checkpoints
make, and a checkpoint written at any step restarts bit for bit."""

from __future__ import annotations

import numpy as np

from plugdem import Interaction, Material, Simulation
from plugdem.engine.motion import FunctionMotion, Servo, Translate

SOIL = Material(name="soil", density=1500, shear_modulus=5e6, poisson=0.3)
STEEL = Material(name="steel", density=7850, shear_modulus=8e10, poisson=0.3)
INTER = {("soil", "soil"): Interaction(restitution=0.3, static_friction=0.5),
         ("soil", "steel"): Interaction(restitution=0.3, static_friction=0.5)}
R = 1e-3
SIDE = 0.014
STEPS = 1500


def _sink_and_spin(t):
    """A wall velocity that changes with time (a module function: it pickles)."""
    return (0.0, 0.0, -30.0 * t), (0.0, 0.0, 50.0 * t)


def paddle_pile(seed=0) -> Simulation:
    """216 spheres in a box, pushed by a paddle on a speed ramp, a second paddle that
    starts late at constant speed, a servo-controlled lid and a user-function wall."""
    rng = np.random.default_rng(seed)
    sim = Simulation([SOIL, STEEL], INTER, gravity=(0, 0, -9.81), threads=1,
                     domain=((-0.01, -0.01, -0.01), (0.03, 0.03, 0.04)))
    g = R * 1.05 + np.arange(6) * 2.02 * R + 1.5e-3
    pts = np.array([[x, y, z - 1.5e-3] for x in g for y in g for z in g])
    pts += rng.uniform(-5e-5, 5e-5, pts.shape)
    sim.add_particles(pts, R, "soil", velocities=rng.normal(0, 0.05, pts.shape))
    for p, nrm in [((0, 0, 0), (0, 0, 1)), ((0, 0, 0), (0, 1, 0)),
                   ((0, SIDE + 0.004, 0), (0, -1, 0)), ((SIDE + 0.004, 0, 0), (-1, 0, 0))]:
        sim.add_plane(p, nrm, material="steel")
    c = SIDE / 2 + 0.002
    sim.add_rectangle((1e-4, c, c), (1, 0, 0), 2 * c, 2 * c, material="steel", name="paddle")
    sim.add_rectangle((c, 1e-4, 0.004), (0, 1, 0), 2 * c, 0.008, material="steel",
                      name="late")
    sim.add_rectangle((c, c, 0.0122), (0, 0, -1), 2 * c, 2 * c, material="steel", name="lid")
    sim.add_rectangle((c, c, 0.03), (0, 0, -1), 0.004, 0.004, material="steel", name="fn")
    # accelerating all run long: the speed read at each update depends on its time
    sim.set_motion("paddle", Translate((0.2, 0, 0), start=0.0, ramp=1.0, every=10))
    # constant speed from a delay that is not on an update boundary
    sim.set_motion("late", Translate((0, 0.05, 0), start=37.3 * sim.dt, every=25))
    sim.set_motion("lid", Servo(direction=(0, 0, -1), force=0.05, gain=2.0, max_speed=0.2,
                                every=4))
    sim.set_motion("fn", FunctionMotion(_sink_and_spin, every=6))
    return sim


def _state(sim):
    p = sim.particles
    out = {"x": p.positions, "v": p.velocities, "w": p.angular_velocities, "f": p.forces}
    for name, w in sim.walls.items():
        out[f"center_{name}"] = w.center
        out[f"rot_{name}"] = w.rotation
        out[f"force_{name}"] = w.force
        out[f"vel_{name}"] = w.velocity
    for k, arr in sim.walls["lid"].motion.history.items():
        out[f"servo_{k}"] = arr
    return out


def _assert_same(ref, got):
    assert ref.keys() == got.keys()
    for k in ref:
        assert np.array_equal(ref[k], got[k]), (k, np.max(np.abs(ref[k] - got[k])))


def _reference():
    sim = paddle_pile()
    sim.run(steps=STEPS)
    return sim


def test_split_runs_match_the_uninterrupted_run(tmp_path):
    ref = _reference()
    assert ref.walls["paddle"].center[0] > 1e-4 + 2e-5  # the paddle did move (and pushed)
    assert ref.walls["late"].center[1] > 1e-4 + 1e-5

    sim = paddle_pile()
    calls = []
    sim.run(steps=137)
    sim.run(steps=211, callback=lambda s: calls.append(s.step_count), every=7)
    sim.run(steps=3)
    sim.run(steps=389, callback=lambda s: None, every=13,
            until=lambda s: False, check_every=17)
    sim.run(steps=260, vtk=str(tmp_path / "vtk"), vtk_every=53)
    for _ in range(5):
        sim.step(1)
    sim.run(steps=STEPS - sim.step_count, until=lambda s: False, check_every=11)
    assert calls and sim.step_count == STEPS
    _assert_same(_state(ref), _state(sim))
    # the servo was updated exactly at the multiples of its period, once each
    steps = np.rint(sim.walls["lid"].motion.history["time"] / sim.dt).astype(int)
    assert np.array_equal(steps, np.arange(0, STEPS, 4))


def test_restart_at_an_odd_step_is_bit_identical(tmp_path):
    ref = _reference()
    sim = paddle_pile()
    sim.run(steps=403, callback=lambda s: None, every=7)
    path = sim.save(tmp_path / "odd.npz")
    back = Simulation.load(path)
    assert back.step_count == 403
    back.run(steps=STEPS - 403)
    _assert_same(_state(ref), _state(back))
    # and the saved simulation itself goes on identically
    sim.run(steps=STEPS - 403)
    _assert_same(_state(ref), _state(sim))
