"""VTK output of a running simulation reads back with meshio and plays as a series."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import meshio
import numpy as np

from plugdem import Simulation

from ..engine.test_mesh_contact import INTER, SPH, STEEL, coarse_floor


def test_run_writes_vtk_series(tmp_path):
    sim = Simulation([SPH, STEEL], INTER, dt=2e-7,
                     domain=((-0.02, -0.02, -0.01), (0.02, 0.02, 0.02)))
    sim.add_mesh(coarse_floor(), material="steel", name="floor")
    sim.add_particles([[0, 0, 0.002], [0.003, 0, 0.002]], 1e-3, "sph")
    sim.run(steps=1000, vtk=str(tmp_path), vtk_every=250)
    pvd = sorted(tmp_path.glob("*particles.pvd"))[0]
    frames = ET.parse(pvd).getroot().findall(".//DataSet")
    assert len(frames) == 5
    times = [float(f.get("timestep")) for f in frames]
    assert np.allclose(times, np.arange(5) * 250 * sim.dt)
    last = meshio.read(tmp_path / frames[-1].get("file"))
    np.testing.assert_allclose(last.points, sim.particles.positions, rtol=1e-12)
    np.testing.assert_allclose(last.point_data["velocity"], sim.particles.velocities)
    assert set(last.point_data) >= {"radius", "velocity", "angular_velocity", "id", "material"}
    mesh = meshio.read(sorted(tmp_path.glob("*wall_floor_*.vtu"))[-1])
    assert mesh.cells_dict["triangle"].shape == (32, 3)
