"""Transplant test: the rig's geometry and kinematics, settings refused before any
simulation, and quick runs (``plugdem run transplant --quick --json``; no needles lift
nothing; the extraction force carries the lifted weight; deeper needles and stronger
bonds hold more substrate; the same seed repeats bit for bit)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

import plugdem.experiments.transplant as tp
from plugdem.experiments.base import get_experiment
from plugdem.experiments.transplant import Transplant, TransplantSettings, carried_set
from plugdem.experiments.transplant_rig import (
    GripperPath,
    NeedleAxis,
    PrescribedPose,
    Trapezoid,
    needle_mesh,
    segment_distance,
    tray,
)
from plugdem.presets import load_preset

pytestmark = pytest.mark.slow

CELL = {"top_side": 0.032, "bottom_side": 0.018, "depth": 0.043}

#: a cohesionless plug: the substrate's bonds (to itself and to the root) break at once,
#: the root's own bonds stay
LOOSE = {f"bonds.{pair}.{k}": 1.0 for pair in ("substrate-substrate", "root-substrate")
         for k in ("critical_normal_stress", "critical_shear_stress")}


# ---------------------------------------------------------------- geometry, kinematics
def test_tray_cell_has_its_drain_hole_and_neighbours():
    walls = tray(CELL, 6e-3, "tray", 0.034)
    cell = walls["cell"]
    lo, hi = cell.bounds
    assert np.allclose(lo, [-0.016, -0.016, 0.0]) and np.allclose(hi, [0.016, 0.016, 0.043])
    # the hole: its centre is a (inscribed) hole radius from the bottom, a point on the
    # bottom outside it lies on the mesh
    d = cell.distance(np.array([[0.0, 0.0, 0.0], [7e-3, 7e-3, 0.0], [0.0, 0.0, 0.02]]))
    assert d[0] == pytest.approx(3e-3 * math.cos(math.pi / 32), rel=1e-9)
    assert d[1] == pytest.approx(0.0, abs=1e-12)
    # normals point into the cell: the bottom's up, the sides' towards the axis
    n, c = cell.normals, cell.centroids
    assert np.all(n[c[:, 2] < 1e-9][:, 2] > 0.99)
    side = c[:, 2] > 1e-9
    assert np.all(np.einsum("ij,ij->i", n[side, :2], c[side, :2]) < 0)
    assert walls["neighbours"].n_faces == 8 * cell.n_faces
    sheet = walls["sheet"]
    assert sheet.area == pytest.approx((3 * 0.034) ** 2 - 9 * 0.032**2, rel=1e-9)
    with pytest.raises(ValueError, match="drain_hole_diameter_m"):
        tray(CELL, 0.02)


def test_needle_mesh():
    for tip in ("pointed", "rounded"):
        m = needle_mesh(2e-3, 0.05, tip)
        assert m.is_watertight and m.signed_volume > 0
        lo, hi = m.bounds
        assert lo[2] == pytest.approx(0.0) and hi[2] == pytest.approx(0.05)
        assert np.max(np.hypot(m.vertices[:, 0], m.vertices[:, 1])) == pytest.approx(1e-3)


def test_trapezoid_profile():
    tr = Trapezoid(0.05, 0.5, 10.0)  # ramps of 50 ms over 12.5 mm each, 50 ms cruise
    assert tr.ramp_s == pytest.approx(0.05) and tr.duration_s == pytest.approx(0.15)
    assert tr.displacement(0.05) == pytest.approx(0.0125)
    assert tr.displacement(0.075) == pytest.approx(0.025)
    assert tr.displacement(1.0) == 0.05 and tr.displacement(-1.0) == 0.0
    tri = Trapezoid(0.01, 1.0, 10.0)  # too short to reach 1 m/s: a triangle
    assert tri.peak_speed == pytest.approx(math.sqrt(0.1))
    assert tri.displacement(tri.duration_s / 2) == pytest.approx(0.005)


def test_needle_path_reaches_depth_and_clamps():
    s = TransplantSettings()
    axes = tp.needle_axes(s, CELL)
    assert len(axes) == 4
    path = tp.gripper_path(s, 0.0, CELL, plug_top_z=0.045, plug_bottom_z=0.0)
    for nd in axes:
        c, rot = path.needle_pose(nd, path.ends["insertion"])
        tip = c + nd.length_in * (rot @ nd.direction)
        assert tip[2] == pytest.approx(CELL["depth"] - s.insertion_depth_m)
        c, rot = path.needle_pose(nd, path.ends["clamp"])
        tip_c = c + nd.length_in * (rot @ nd.direction)
        assert np.hypot(*tip[:2]) - np.hypot(*tip_c[:2]) == pytest.approx(
            s.clamp_distance_m, rel=1e-9)
        c, _ = path.needle_pose(nd, path.ends["hold"])
        assert c[2] - nd.pivot[2] == pytest.approx(CELL["depth"] + s.extraction_clearance_m)
    assert segment_distance([0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, 1, 1]) == 1.0


def test_prescribed_pose_drives_a_wall_exactly():
    from plugdem.presets import simulation_from

    pre = load_preset("broccoli")
    sim = simulation_from(pre, domain=((-0.1, -0.1, -0.1), (0.1, 0.1, 0.2)), threads=1)
    sim.add_particles([[0.09, 0.09, 0.19]], 1e-3, "substrate", fixed="all")
    nd = NeedleAxis(pivot=np.array([0.01, 0.0, 0.043]), direction=np.array([-0.2, 0, -1.0])
                    / math.hypot(0.2, 1.0), length_in=0.03, clamp_axis=np.array([0, 1.0, 0]))
    zero = Trapezoid(0.0, 1.0, 1.0)
    path = GripperPath(0.0, Trapezoid(0.01, 1.0, 500.0), Trapezoid(0.05, 2.0, 500.0), zero,
                       Trapezoid(0.01, 1.0, 500.0), 0.0, zero, zero)
    m = needle_mesh(2e-3, 0.05)
    c0, _ = path.needle_pose(nd, 0.0)
    sim.add_mesh(m, "steel", name="n", center=c0)
    sim.set_motion("n", PrescribedPose(lambda t: path.needle_pose(nd, t), every=7))
    # at every motion update (each 7 steps) the wall is exactly at its pose
    for t_end in (path.ends["insertion"] * 0.6, path.ends["clamp"], path.ends["extraction"]):
        sim.run(steps=7 * max(1, int(round((t_end - sim.time) / sim.dt / 7))))
        c, rot = path.needle_pose(nd, sim.time)
        np.testing.assert_allclose(sim.walls["n"].center, c, atol=1e-12)
        np.testing.assert_allclose(sim.walls["n"].rotation, rot, atol=1e-12)


def test_carried_body_follows_bonds_contacts_and_the_gripper():
    # 0-1 bonded, 1-2 touching, 3 on the gripper, 4 alone; the crown is particle 0
    body = carried_set(5, [[0, 1]], [[1, 2]], [3], crown=0)
    assert body.tolist() == [True, True, True, False, False]
    body = carried_set(5, [[0, 1]], [[1, 2]], [2, 3], crown=0)  # 2 and 3 share the gripper
    assert body.tolist() == [True, True, True, True, False]


# ---------------------------------------------------------------- settings
def test_registered_and_settings_resolved():
    assert get_experiment("transplant") is Transplant
    q, s = Transplant(quick=True), Transplant()
    assert q.hold_s < s.hold_s and q.relax_s < s.relax_s
    pre = load_preset("broccoli")
    assert q.insertion_angle_deg == pre["transplant"]["insertion_angle_deg"]
    assert Transplant(quick=True, insertion_angle_deg=12).insertion_angle_deg == 12
    # the run's parameters, transplant.<setting> included, go through Preset.with_params
    settings, run_preset = q._configured({"transplant.insertion_depth_m": 0.02,
                                          "transplant.n_needles": 2.0,
                                          "bonds.root-root.disk_radius": 5e-4})
    assert settings.insertion_depth_m == 0.02 and settings.n_needles == 2
    assert run_preset.bonds["root-root"].disk_radius == 5e-4
    assert q._configured({})[0] == q._cfg
    record = q.settings_record()
    assert "threads" not in record and record["insertion_depth_m"] == 0.03


@pytest.mark.parametrize("kw, word", [
    ({"entry_radius_m": 0.0158}, "leaves the cell"),
    ({"insertion_angle_deg": 0, "entry_radius_m": 0.0145, "insertion_depth_m": 0.035},
     "leaves the cell"),
    ({"insertion_depth_m": 0.045}, "below the cell"),
    ({"insertion_depth_m": 0.0425}, "below the cell"),
    ({"insertion_angle_deg": 25}, "overlap"),
    ({"n_needles": 2, "entry_radius_m": 0.008, "insertion_angle_deg": 20}, "overlap"),
    ({"n_needles": 5}, "n_needles"),
    ({"tip": "blunt"}, "tip"),
    ({"insertion_speed_m_s": 0}, "insertion_speed_m_s"),
    ({"ejector": "before", "ejector_diameter_m": 6e-3}, "drain hole"),
    ({"clamp_distance_m": 0.009, "insertion_depth_m": 0.01, "insertion_angle_deg": 30},
     "60°"),
    ({"plug_options": {"remove_cell": False}}, "plug_options"),
    ({"threads": 0}, "threads"),
])
def test_bad_settings_are_refused(kw, word):
    with pytest.raises(ValueError, match=word):
        Transplant(quick=True, **kw)


def test_unknown_setting_is_refused():
    with pytest.raises(TypeError, match="unknown setting"):
        Transplant(quick=True, needle_count=3)


def test_bad_inputs_fail_before_any_simulation(monkeypatch):
    def no_build(*a, **k):
        raise AssertionError("the composite was built")

    monkeypatch.setattr(tp, "plug", no_build)
    exp = Transplant(quick=True)
    with pytest.raises(ValueError, match="root-wood|no table|did you mean"):
        exp.run({"bonds.root-wood.critical_normal_stress": 1e4})
    with pytest.raises(ValueError, match="has no parameter 'needle_colour'"):
        exp.run({"transplant.needle_colour": 1.0})
    with pytest.raises(ValueError, match="below the cell"):
        exp.run({"transplant.insertion_depth_m": 0.05})
    with pytest.raises(ValueError, match="whole number"):
        exp.run({"transplant.n_needles": 2.5})
    pre = load_preset("broccoli")
    no_tray = {k: v for k, v in pre.items() if k != "materials"}
    no_tray["materials"] = {k: v for k, v in pre["materials"].items() if k != "tray"}
    with pytest.raises(ValueError, match="no material 'tray'"):
        Transplant(quick=True, preset=no_tray)
    bad_table = dict(pre)
    bad_table["transplant"] = {**pre["transplant"], "needles": 3}
    # the typed preset refuses it, naming the key and the settings
    with pytest.raises(ValueError, match=r"\[transplant\] unknown key 'needles'; did you "
                                         r"mean 'n_needles'"):
        Transplant(quick=True, preset=bad_table)


# ---------------------------------------------------------------- quick runs
@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """``plugdem run transplant --quick --json --out … --vtk`` (the quick defaults)."""
    from plugdem.cli import app

    out = tmp_path_factory.mktemp("transplant") / "run"
    res = CliRunner().invoke(app, ["run", "transplant", "--quick", "--json", "--vtk",
                                   "--out", str(out)])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    return doc, out


def test_quick_run_from_the_command_line(base):
    doc, out = base
    r = {k: v["value"] for k, v in doc["responses"].items()}
    assert set(r) == set(Transplant.responses)
    info = doc["info"]
    assert r["peak_insertion_force_n"] > 0
    assert r["integrity_percent"] + r["substrate_left_in_cell_percent"] + \
        r["substrate_lost_percent"] == pytest.approx(100.0)
    assert sum(info["bonds_broken_by_pair"].values()) == info["bonds_broken"]
    assert r["root_bonds_broken"] == info["bonds_broken_by_pair"].get("root-root", 0)
    assert len(info["root_damage"]) == r["root_bonds_broken"]
    assert r["success"] in (0.0, 1.0)
    assert list(info["phases"]) == ["insertion", "clamp", "push", "extraction", "hold",
                                    "release"]
    assert (out / "transplant.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "transplant.json").exists() and (out / "transplant.npz").exists()
    pvd = sorted(p.name for p in (out / "vtk").glob("*.pvd"))
    assert "transplant_particles.pvd" in pvd and "transplant_wall_needle1.pvd" in pvd


def test_extraction_force_carries_the_lifted_weight(base):
    doc, _ = base
    info = doc["info"]
    weight = info["carried_weight_n"]
    assert weight > 0.1 * 9.81 * info["substrate_mass_kg"]  # something was lifted
    assert doc["responses"]["peak_extraction_force_n"]["value"] >= weight
    # held still, the needles carry the weight (the mean over the hold)
    assert info["hold_force_mean_n"] == pytest.approx(weight, rel=0.3)


def test_without_needles_nothing_leaves_the_cell():
    r = Transplant(quick=True, threads=1, n_needles=0, extraction_acceleration_m_s2=100.0,
                   extraction_speed_m_s=1.0).run({}, seed=0)
    assert r["integrity_percent"] == 0.0 and r["success"] == 0.0
    assert r["substrate_left_in_cell_percent"] > 99.0
    assert r.info["root_clear_fraction"] == 0.0
    assert r["peak_insertion_force_n"] == 0.0 and r["peak_extraction_force_n"] == 0.0


@pytest.fixture(scope="module")
def loose():
    """The cohesionless plug picked at 18 and 30 mm (no release: it comes after the
    measurement)."""
    return {d: Transplant(quick=True, threads=1, insertion_depth_m=d, release=False).run(
        LOOSE, seed=0) for d in (0.018, 0.030)}


def test_deeper_insertion_holds_more(loose):
    """Without cohesion the substrate carried is what the needles cage: a deeper cage
    holds more. (With the preset's bonds the plug hangs together below the needles and
    the needles' damage decides: docs/experiments/transplant.md.)"""
    shallow, deep = loose[0.018], loose[0.030]
    assert deep["integrity_percent"] > shallow["integrity_percent"] + 1.0
    assert deep.info["root_clear_fraction"] > shallow.info["root_clear_fraction"]


def test_stronger_bonds_raise_integrity(base, loose):
    doc, _ = base
    bonded = doc["responses"]["integrity_percent"]["value"]
    assert bonded > loose[0.030]["integrity_percent"] + 10


def test_ejector_pushes_the_plug_up_through_the_drain_hole():
    """A short run with the other options: the ejector before extraction, the cell alone,
    rounded tips."""
    r = Transplant(quick=True, threads=1, insertion_depth_m=0.010, release=False,
                   insertion_speed_m_s=1.0, hold_s=0.0, extraction_height_m=0.003,
                   extraction_acceleration_m_s2=100.0, ejector="before", ejector_speed_m_s=0.5,
                   tray_layout="cell", tip="rounded").run({}, seed=0)
    ph = r.info["phases"]
    assert ph["push"][1] > ph["push"][0]  # the push ran between clamping and extraction
    assert float(r.curves["snap_extracted_ejector_lift_m"]) == pytest.approx(9e-3)
    assert r.info["peak_ejector_force_n"] > 0.5  # it pushed the plug against the needles
    assert r["substrate_lost_percent"] >= 0.0


def test_same_seed_same_result():
    def run():
        return Transplant(quick=True, threads=1, insertion_depth_m=0.010, release=False,
                          insertion_speed_m_s=1.0,
                          hold_s=0.0, extraction_height_m=0.003,
                          extraction_acceleration_m_s2=100.0).run(
            {"bonds.substrate-substrate.critical_shear_stress": 9e3}, seed=0)

    a, b = run(), run()
    np.testing.assert_equal(a.values(), b.values())
    assert a.info["bonds_broken"] > 0
    for k, arr in a.curves.items():
        np.testing.assert_array_equal(b.curves[k], arr, err_msg=k)
