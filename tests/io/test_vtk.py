"""VTK writer: files read back with meshio; .pvd collections parse and list every frame."""

import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from plugdem.io.vtk import VTKSeries, write_lines_vtu, write_mesh_vtu, write_particles_vtu


@pytest.fixture
def particles():
    rng = np.random.default_rng(3)
    n = 50
    return {
        "positions": rng.uniform(0, 0.04, size=(n, 3)),
        "radius": rng.choice([0.5e-3, 1e-3, 1.5e-3], size=n),
        "fields": {
            "velocity": rng.normal(size=(n, 3)),
            "angular_velocity": rng.normal(size=(n, 3)),
            "material": rng.integers(0, 3, size=n).astype(np.int32),
            "id": np.arange(n, dtype=np.int64),
            "in_contact": rng.random(n) > 0.5,
            "kinetic_energy_j": rng.random(n),
        },
    }


def test_particles_round_trip(tmp_path, particles):
    path = write_particles_vtu(tmp_path / "p.vtu", **particles)
    m = meshio.read(path)
    np.testing.assert_array_equal(m.points, particles["positions"])
    assert m.cells[0].type == "vertex"
    np.testing.assert_array_equal(m.cells[0].data.ravel(), np.arange(50))
    np.testing.assert_array_equal(m.point_data["radius"], particles["radius"])
    for name, value in particles["fields"].items():
        np.testing.assert_array_equal(m.point_data[name], value, err_msg=name)
    assert m.point_data["velocity"].shape == (50, 3)
    assert m.point_data["material"].dtype == np.int32
    assert not list(tmp_path.glob(".*"))  # no temporary files left


def test_particles_scalar_radius_and_errors(tmp_path):
    x = np.zeros((4, 3))
    m = meshio.read(write_particles_vtu(tmp_path / "p.vtu", x, 1e-3))
    np.testing.assert_array_equal(m.point_data["radius"], np.full(4, 1e-3))
    with pytest.raises(ValueError, match=r"field 'velocity' must have shape \(4,\)"):
        write_particles_vtu(tmp_path / "q.vtu", x, 1e-3, {"velocity": np.zeros((3, 3))})
    with pytest.raises(ValueError, match=r"positions must have shape \(N, 3\)"):
        write_particles_vtu(tmp_path / "q.vtu", np.zeros((4, 2)), 1e-3)
    with pytest.raises(ValueError, match="numeric"):
        write_particles_vtu(tmp_path / "q.vtu", x, 1e-3, {"name": np.array(["a"] * 4)})
    with pytest.raises(ValueError, match="radius"):
        write_particles_vtu(tmp_path / "q.vtu", x, 1e-3, {"radius": np.ones(4)})


def test_empty_particles_and_bonds_are_valid_files(tmp_path):
    for path in (
        write_particles_vtu(
            tmp_path / "p.vtu", np.zeros((0, 3)), np.zeros(0), {"velocity": np.zeros((0, 3))}
        ),
        write_lines_vtu(
            tmp_path / "b.vtu",
            np.zeros((5, 3)),
            np.zeros((0, 2), int),
            {"normal_stress_pa": np.zeros(0)},
        ),
    ):
        piece = ET.parse(path).getroot().find("UnstructuredGrid/Piece")
        assert piece.get("NumberOfCells") == "0"


def test_mesh_with_cell_data(tmp_path):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    pressure = np.array([1.0, 2.0, 3.0, 4.0])
    path = write_mesh_vtu(
        tmp_path / "w.vtu",
        v,
        f,
        cell_data={"pressure_pa": pressure, "normal": np.eye(4)[:, :3]},
        point_data={"z": v[:, 2]},
    )
    m = meshio.read(path)
    np.testing.assert_array_equal(m.points, v)
    assert m.cells[0].type == "triangle"
    np.testing.assert_array_equal(m.cells[0].data, f)
    np.testing.assert_array_equal(m.cell_data["pressure_pa"][0], pressure)
    assert m.cell_data["normal"][0].shape == (4, 3)
    np.testing.assert_array_equal(m.point_data["z"], v[:, 2])
    with pytest.raises(ValueError, match="outside"):
        write_mesh_vtu(tmp_path / "bad.vtu", v, f + 1)
    with pytest.raises(ValueError, match=r"\(M, 3\)"):
        write_mesh_vtu(tmp_path / "bad.vtu", v, f[:, :2])


def test_lines_with_cell_data(tmp_path):
    pts = np.random.default_rng(0).random((6, 3))
    seg = np.array([[0, 1], [1, 2], [3, 5]])
    stress = np.array([10.0, -5.0, 2.5])
    m = meshio.read(write_lines_vtu(tmp_path / "b.vtu", pts, seg, {"shear_stress_pa": stress}))
    assert m.cells[0].type == "line"
    np.testing.assert_array_equal(m.cells[0].data, seg)
    np.testing.assert_array_equal(m.cell_data["shear_stress_pa"][0], stress)


def read_pvd(path):
    root = ET.parse(path).getroot()
    assert root.get("type") == "Collection"
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


def test_series_writes_frames_and_collections(tmp_path, particles):
    series = VTKSeries(tmp_path / "vtk", "repose")
    times = [0.0, 1e-3, 2.5e-3]
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float) * 0.01
    for k, t in enumerate(times):
        x = particles["positions"] + k * 1e-3
        series.write_particles(t, x, particles["radius"], particles["fields"])
        if k % 2 == 0:
            series.write_mesh("walls", t, v + k, [[0, 1, 2]], cell_data={"force_n": [1.0 * k]})
        series.write_lines(
            "bonds",
            t,
            x,
            np.array([[0, 1], [2, 3]]),
            {"normal_stress_pa": np.array([1.0, 2.0]) * k},
        )
    assert series.groups == ["bonds", "particles", "walls"]
    expected = {"particles": times, "bonds": times, "walls": [0.0, 2.5e-3]}
    for group, ts in expected.items():
        frames = read_pvd(series.pvd_path(group))
        assert [t for t, _ in frames] == ts
        assert frames == series.frames(group)
        for k, (_, fname) in enumerate(frames):
            assert fname == f"repose_{group}_{k:06d}.vtu"
            assert (tmp_path / "vtk" / fname).exists()
    last = meshio.read(tmp_path / "vtk" / "repose_particles_000002.vtu")
    np.testing.assert_allclose(last.points, particles["positions"] + 2e-3)
    walls = meshio.read(tmp_path / "vtk" / "repose_walls_000001.vtu")
    np.testing.assert_array_equal(walls.cell_data["force_n"][0], [2.0])
    assert not list((tmp_path / "vtk").glob(".*"))  # temp files all replaced


def test_series_times_must_increase_and_resume(tmp_path):
    x = np.zeros((2, 3))
    s = VTKSeries(tmp_path, "run")
    for t in (0.0, 0.1, 0.2, 0.3):
        s.write_particles(t, x, 1e-3)
    with pytest.raises(ValueError, match="must be later"):
        s.write_particles(0.3, x, 1e-3)
    with pytest.raises(ValueError, match="finite"):
        s.write_particles(float("nan"), x, 1e-3)
    # restart from a checkpoint at t = 0.2: frames at 0.2 and later are replaced
    r = VTKSeries(tmp_path, "run", resume=True)
    path = r.write_particles(0.2, x + 1, 1e-3)
    assert path.name == "run_particles_000002.vtu"
    r.write_particles(0.25, x + 2, 1e-3)
    assert [t for t, _ in read_pvd(r.pvd_path("particles"))] == [0.0, 0.1, 0.2, 0.25]
    with pytest.raises(ValueError, match="must be later"):
        r.write_particles(0.21, x, 1e-3)
    # without resume, an existing collection is started afresh
    fresh = VTKSeries(tmp_path, "run")
    fresh.write_particles(5.0, x, 1e-3)
    assert read_pvd(fresh.pvd_path("particles")) == [(5.0, "run_particles_000000.vtu")]


def test_series_rejects_bad_names(tmp_path):
    with pytest.raises(ValueError, match="file-name"):
        VTKSeries(tmp_path, "a/b")
    s = VTKSeries(tmp_path, "ok")
    with pytest.raises(ValueError, match="group name"):
        s.write_mesh("walls/x", 0.0, np.zeros((3, 3)), [[0, 1, 2]])
