"""Wall motion: prescribed translation and rotation move exactly as prescribed; the servo
holds its target force."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plugdem import Interaction, Material, Simulation
from plugdem.engine.motion import FunctionMotion, Rotate, Servo, Translate, trapezoid
from plugdem.geometry.primitives import rectangle_plate

SOIL = Material(name="soil", density=1500, shear_modulus=5e6, poisson=0.3)
STEEL = Material(name="steel", density=7850, shear_modulus=8e10, poisson=0.3)
INTER = {("soil", "soil"): Interaction(restitution=0.3, static_friction=0.5),
         ("soil", "steel"): Interaction(restitution=0.3, static_friction=0.5)}


def lone_wall_sim(kind="mesh"):
    sim = Simulation([SOIL, STEEL], INTER, gravity=(0, 0, 0), dt=1e-5,
                     domain=((-1, -1, -1), (1, 1, 1)))
    sim.add_particles([[0.5, 0.5, 0.5]], 1e-3, "soil")  # far away: keeps the engine busy
    if kind == "mesh":
        sim.add_mesh(rectangle_plate((0, 0, 0), (0, 0, 1), 0.1, 0.1), material="steel",
                     name="w")
    else:
        sim.add_rectangle((0, 0, 0), (0, 0, 1), 0.1, 0.1, material="steel", name="w")
    return sim


@pytest.mark.parametrize("kind", ["mesh", "rect"])
def test_translation_profile_is_integrated_exactly(kind):
    sim = lone_wall_sim(kind)
    sim.set_motion("w", Translate((0.01, 0, -0.02), start=0.01, ramp=0.02, distance=0.001))
    sim.run(duration=0.2)
    c = sim.walls["w"].center
    d = np.array([0.01, 0, -0.02]) / np.linalg.norm([0.01, 0, -0.02]) * 0.001
    np.testing.assert_allclose(c, d, atol=1e-12)
    h = sim.walls["w"].history
    assert h["velocity"][0] == pytest.approx(np.zeros(3))  # before start
    assert np.max(np.linalg.norm(h["velocity"], axis=1)) == pytest.approx(
        np.linalg.norm([0.01, 0, -0.02]), rel=1e-12)


def test_trapezoid():
    assert trapezoid(0.5, 0.0, 2.0, 1.0) == 0.5
    assert trapezoid(1.5, 0.0, 2.0, 1.0) == 0.5
    assert trapezoid(3.0, 0.0, 2.0, 1.0) == 0.0


def test_rotation_about_a_hinge():
    """Tilt a plate at 5°/s about a hinge line (y axis through x = −0.05): after 3 s it
    has turned 15° about the hinge, and its points moved on circles about it."""
    sim = lone_wall_sim("mesh")
    hinge = np.array([-0.05, 0.0, 0.0])
    sim.set_motion("w", Rotate(axis=(0, -1, 0), point=hinge, rate_deg_s=5.0))
    sim.run(duration=3.0)
    w = sim.walls["w"]
    assert w.rotation_angle == pytest.approx(math.radians(15.0), rel=1e-9)
    # the far edge (x = +0.05) rose by 0.1 sin 15°
    verts = (w.mesh_vertices_ref - w.center_ref) @ w.rotation.T + w.center
    far = verts[np.argmax(w.mesh_vertices_ref[:, 0])]
    assert far[2] == pytest.approx(0.1 * math.sin(math.radians(15)), rel=1e-9)
    assert np.linalg.norm(far - hinge - [0, far[1], 0]) == pytest.approx(0.1, rel=1e-12)
    assert w.history["rotation_angle"][-1] == pytest.approx(math.radians(15.0), rel=1e-6)


def test_function_motion():
    sim = lone_wall_sim("rect")
    sim.set_motion("w", FunctionMotion(lambda t: ((0, 0, 0.01 * math.cos(t)), (0, 0, 0)),
                                       every=1))
    sim.run(duration=0.5)
    assert sim.walls["w"].center[2] == pytest.approx(0.01 * math.sin(0.5), rel=1e-6)


def test_servo_holds_target_force_on_a_bed():
    """A plate presses a bed of spheres (in a rigid box) to a target force; after the
    transient the tracking error stays within 2 % on average and 5 % at worst."""
    rng = np.random.default_rng(0)
    sim = Simulation([SOIL, STEEL], INTER, gravity=(0, 0, -9.81),
                     domain=((-0.01, -0.01, -0.01), (0.03, 0.03, 0.05)))
    side = 0.02
    n = 6
    g = (np.arange(n) + 0.5) * side / n
    pts = np.array([[x, y, z] for x in g for y in g for z in g[:4]])
    pts += rng.uniform(-1e-4, 1e-4, pts.shape)
    sim.add_particles(pts, 1.5e-3, "soil")
    for p, nrm in [((0, 0, 0), (0, 0, 1)), ((0, 0, 0), (1, 0, 0)), ((side, 0, 0), (-1, 0, 0)),
                   ((0, 0, 0), (0, 1, 0)), ((0, side, 0), (0, -1, 0))]:
        sim.add_plane(p, nrm, material="steel")
    plate = sim.add_rectangle((side / 2, side / 2, 0.0135), (0, 0, -1), side, side,
                              material="steel", name="plate")
    target = 5.0
    # bed stiffness k ≈ 1e4 N/m, update interval 10 Δt ≈ 1.8e-4 s: gain 1e-2 m/(s·N) gives
    # a response time 1/(gain k) ≈ 0.01 s, well inside the stability limit 0.1/(k Δt_upd)
    servo = Servo(direction=(0, 0, -1), force=target, gain=1e-2, max_speed=0.05, every=10)
    sim.set_motion("plate", servo)
    sim.run(duration=0.15)
    err = servo.tracking_error(since=0.1)
    # the bed keeps compacting slowly: a proportional servo lags a little behind it
    assert err["mean_rel"] < 0.02
    assert err["max_abs_N"] < 0.05 * target
    assert plate.force[2] == pytest.approx(target, rel=0.02)  # the bed pushes the plate up
