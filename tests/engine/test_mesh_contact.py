"""Particle–triangle contact: a triangulated surface acts like the analytic one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plugdem import Interaction, Material, Simulation
from plugdem.geometry.mesh import TriangleMesh
from plugdem.geometry.primitives import box, cylinder, funnel

SPH = Material(name="sph", density=2500, shear_modulus=2e8, poisson=0.3)
STEEL = Material(name="steel", density=7850, shear_modulus=8e10, poisson=0.3)
INTER = {("sph", "sph"): Interaction(restitution=0.5, static_friction=0.5, rolling_friction=0.05),
         ("sph", "steel"): Interaction(restitution=0.5, static_friction=0.4,
                                       rolling_friction=0.05)}
R = 1e-3


def coarse_floor(side=0.02, n=4, z=0.0):
    """A flat square of 2 n² triangles in the plane z (normals +z), with diagonals."""
    xs = np.linspace(-side / 2, side / 2, n + 1)
    vx, vy = np.meshgrid(xs, xs, indexing="ij")
    verts = np.column_stack([vx.ravel(), vy.ravel(), np.full(vx.size, z)])
    faces = []
    for i in range(n):
        for j in range(n):
            a, b = i * (n + 1) + j, (i + 1) * (n + 1) + j
            c, d = b + 1, a + 1
            faces += [[a, b, c], [a, c, d]]
    return TriangleMesh(verts, np.array(faces))


def pair_of_sims(setup):
    """The same set-up twice: once on an analytic plane, once on a triangulated floor."""
    sims = []
    for kind in ("plane", "mesh"):
        sim = Simulation([SPH, STEEL], INTER, dt=2e-7, wall_record_every=1,
                         domain=((-0.02, -0.02, -0.01), (0.02, 0.02, 0.02)))
        if kind == "plane":
            sim.add_plane([0, 0, 0], [0, 0, 1], material="steel", name="floor")
        else:
            sim.add_mesh(coarse_floor(), material="steel", name="floor")
        setup(sim)
        sims.append(sim)
    return sims


# points of the coarse floor: a face interior, an edge (grid line), a diagonal edge, a vertex
SPOTS = {"face": (0.0012, 0.0031), "grid_edge": (0.0, 0.0021), "diagonal": (0.0017, 0.0017),
         "vertex": (0.005, 0.005)}


@pytest.mark.parametrize("spot", list(SPOTS))
def test_resting_sphere_feels_the_plane_force(spot):
    x0, y0 = SPOTS[spot]

    def setup(sim):
        sim.add_particles([[x0, y0, R * 1.02]], R, "sph")

    plane, mesh = pair_of_sims(setup)
    for sim in (plane, mesh):
        sim.run(duration=0.01)
    zp, zm = plane.particles.positions[0, 2], mesh.particles.positions[0, 2]
    assert abs(zm - zp) < 1e-12
    weight = plane.particles.masses[0] * 9.81
    fm = mesh.walls["floor"].history["force"][:, 2]
    fp = plane.walls["floor"].history["force"][:, 2]
    np.testing.assert_allclose(fm, fp, rtol=0, atol=1e-9 * weight)
    assert mesh.walls["floor"].force[2] == pytest.approx(-weight, rel=1e-4)


def test_sliding_and_rolling_across_edges_does_not_jolt():
    """A sphere launched sliding and spinning over edges and vertices of a coarse mesh
    follows exactly the trajectory it has on the analytic plane (forces continuous)."""

    def setup(sim):
        sim.add_particles([[-0.006, -0.0049, R * 0.9999]], R, "sph",
                          velocities=[[0.3, 0.3, 0]], angular_velocities=[[0, 50, 0]])

    plane, mesh = pair_of_sims(setup)
    for sim in (plane, mesh):
        sim.run(duration=0.03)
    xp, xm = plane.particles.positions[0], mesh.particles.positions[0]
    assert np.linalg.norm(xp[:2] - [-0.006, -0.0049]) > 5e-3  # it crossed several triangles
    np.testing.assert_allclose(xm, xp, rtol=0, atol=1e-10)
    np.testing.assert_allclose(mesh.particles.angular_velocities,
                               plane.particles.angular_velocities,
                               rtol=0, atol=1e-6)
    fh_m = mesh.walls["floor"].history["force"]
    fh_p = plane.walls["floor"].history["force"]
    np.testing.assert_allclose(fh_m, fh_p, rtol=0, atol=1e-8)


def test_moving_mesh_meets_spheres_on_the_step_the_plane_does():
    """The contact pass skips listed triangles that are provably out of reach (their
    distance at the last rebuild less the particle's and the wall's travel since); a
    floor rising into hovering spheres, one of them drifting across edges, must still
    feel every contact from its first step, exactly as the analytic plane does."""
    from plugdem.engine.motion import Translate

    shifts = {"face": (-0.005, -0.005), "grid_edge": (0.0, -0.005), "diagonal": (0.0, 0.0),
              "vertex": (0.0, 0.0)}  # one period (5 mm) apart: no sphere touches another
    spots = [(x + shifts[k][0], y + shifts[k][1]) for k, (x, y) in SPOTS.items()]

    def setup(sim):
        sim.gravity = np.zeros(3)
        pos = [[x, y, R + 1.5e-4] for x, y in spots]
        vel = [[0.0, 0.0, 0.0]] * (len(spots) - 1) + [[0.5, 0.3, 0.0]]
        sim.add_particles(pos, R, "sph", velocities=vel)
        sim.set_motion("floor", Translate((0, 0, 0.2), start=0.0, distance=4e-4))

    plane, mesh = pair_of_sims(setup)
    for sim in (plane, mesh):
        sim.run(duration=3e-3)
    fp = plane.walls["floor"].history["force"][:, 2]
    fm = mesh.walls["floor"].history["force"][:, 2]
    first = np.flatnonzero(fp != 0.0)
    assert first.size and first[0] > 100  # contact came after many steps of approach
    assert np.flatnonzero(fm != 0.0)[0] == first[0]
    np.testing.assert_allclose(fm, fp, rtol=0, atol=1e-9 * np.abs(fp).max())
    np.testing.assert_allclose(mesh.particles.positions, plane.particles.positions,
                               rtol=0, atol=1e-12)
    assert mesh.rebuild_count > 1  # the lists were rebuilt while the floor moved


@pytest.mark.parametrize("e_in", [0.3, 0.8])
def test_rebound_on_mesh_vertex_equals_input_restitution(e_in):
    inter = dict(INTER)
    inter[("sph", "steel")] = Interaction(restitution=e_in, static_friction=0.0)
    sim = Simulation([SPH, STEEL], inter, gravity=(0, 0, 0), dt=1e-8,
                     domain=((-0.02, -0.02, -0.01), (0.02, 0.02, 0.02)))
    sim.add_mesh(coarse_floor(), material="steel")
    sim.add_particles([[0.005, 0.005, R * 1.001]], R, "sph", velocities=[[0, 0, -1.0]])
    sim.run(duration=1.5e-4)  # the contact lasts about 5e-5 s
    v = sim.particles.velocities[0]
    assert v[2] == pytest.approx(e_in, abs=2e-3)
    assert abs(v[0]) < 1e-9 and abs(v[1]) < 1e-9


def test_sphere_in_box_corner_touches_three_faces_once_each():
    """In the corner of a triangulated box a sphere pressed diagonally has three contacts
    (not merged: their normals are 90° apart) and the same overlaps as three planes."""
    g = np.array([-1.0, -1.0, -1.0]) * 9.81 / math.sqrt(3)
    rest = []
    for kind in ("planes", "mesh"):
        sim = Simulation([SPH, STEEL], INTER, gravity=g, dt=2e-7,
                         domain=((-0.01, -0.01, -0.01), (0.03, 0.03, 0.03)))
        if kind == "planes":
            for nrm in np.eye(3):
                sim.add_plane([0, 0, 0], nrm, material="steel")
        else:
            sim.add_mesh(box((0, 0, 0), (0.02, 0.02, 0.02), open_top=True), material="steel")
        sim.add_particles([[R * 1.01, R * 1.01, R * 1.01]], R, "sph")
        sim.run(duration=0.01)
        rest.append(sim.particles.positions[0])
    np.testing.assert_allclose(rest[1], rest[0], rtol=0, atol=1e-12)


def test_concave_facets_count_once():
    """A sphere pushed (sideways gravity) into the concave corner between two facets of a
    24-sided tube touches both facet faces (normals 15° apart). They merge into one
    contact along the bisector — as on the smooth tube the mesh stands for — so at rest
    the overlap is the single-contact Hertz value for the weight; counted twice it would
    be smaller."""
    half = math.pi / 24  # half the angle between facet normals (7.5°)
    tube = cylinder((0, 0, -0.01), 0.01, 0.02, n_segments=24)
    sim = Simulation([SPH, STEEL], INTER, gravity=(9.81, 0, 0), dt=2e-7,
                     domain=((-0.02, -0.02, -0.02), (0.02, 0.02, 0.02)))
    sim.add_mesh(tube, material="steel", name="tube")
    # start just clear of both facet planes, on the bisector of the vertex column at x = +R_t
    sim.add_particles([[0.01 - R * 1.0001 / math.cos(half), 0.0, 0.0]], R, "sph")
    sim.run(duration=0.02)
    x = sim.particles.positions[0]
    dists = [0.01 * math.cos(half) - (x[0] * math.cos(half) + s * x[1] * math.sin(half))
             for s in (1, -1)]
    delta = R - min(dists)
    m = sim.particles.masses[0]
    e_star = 1 / ((1 - 0.09) / SPH.E + (1 - 0.09) / STEEL.E)
    load = m * 9.81
    delta_hertz = (3 * load / (4 * e_star * math.sqrt(R))) ** (2 / 3)
    assert abs(x[1]) < 1e-7  # at rest on the bisector
    assert delta == pytest.approx(delta_hertz, rel=1e-3)
    assert np.linalg.norm(sim.walls["tube"].force) == pytest.approx(m * 9.81, rel=1e-4)


def test_spheres_drain_from_a_triangulated_funnel():
    hopper = funnel(top_radius=0.01, outlet_radius=0.003, height=0.012, n_segments=24)
    rng = np.random.default_rng(1)
    sim = Simulation([SPH, STEEL], INTER, dt=5e-7,
                     domain=((-0.03, -0.03, -0.06), (0.03, 0.03, 0.04)), on_escape="remove")
    sim.add_mesh(hopper, material="steel", name="funnel")
    pts = []
    while len(pts) < 30:
        p = np.array([rng.uniform(-0.006, 0.006), rng.uniform(-0.006, 0.006),
                      rng.uniform(0.009, 0.02)])
        if math.hypot(p[0], p[1]) < 0.006 and all(np.linalg.norm(p - q) > 2.1 * R for q in pts):
            pts.append(p)
    sim.add_particles(np.array(pts), R, "sph")
    sim.run(duration=0.25)
    z = sim.particles.positions[:, 2] if len(sim.particles) else np.zeros(0)
    below = int(np.sum(z < 0.0)) + len(sim.removed_ids)
    assert below == 30, f"only {below} of 30 spheres passed the outlet"


def test_checkpoint_without_the_newer_slot_arrays_restarts_bit_for_bit(tmp_path):
    """A checkpoint written before wall slots kept their rebuild distance and list slots
    their bond (before 18 Dec 2026) restarts exactly: the missing arrays are filled so
    that the triangle shortcut stays off until the next rebuild and no pair is bonded."""
    from plugdem.engine.motion import Translate

    def make():
        _, sim = pair_of_sims(lambda s: s.add_particles(
            [[0.0012, 0.0031, R * 0.999], [0.005, 0.005, R * 1.2]], R, "sph",
            velocities=[[0.2, 0.1, 0.0], [0.0, 0.0, -0.1]]))
        sim.set_motion("floor", Translate((0, 0, 0.05), start=0.0, distance=1e-4))
        return sim

    a = make()
    a.run(steps=4000)
    b = make()
    b.run(steps=2000)
    path = b.save(tmp_path / "new.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k not in ("lists/wdist0", "bonds/pair_bond")}
    old = tmp_path / "old.npz"
    np.savez(old, **arrays)
    c = Simulation.load(old)
    c.run(steps=2000)
    np.testing.assert_array_equal(c.particles.positions, a.particles.positions)
    np.testing.assert_array_equal(c.walls["floor"].history["force"],
                                  a.walls["floor"].history["force"])
