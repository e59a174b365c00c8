"""Drop test: the bond-graph pieces, settings validation, and quick runs (a higher drop
and weaker bonds break more bonds and lose more substrate, the plug hits the plate at
√(2gh), runs repeat bit for bit, results and plots are written)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from plugdem.experiments.base import get_experiment
from plugdem.experiments.drop import Drop, bond_components

#: the substrate network's bond strengths ÷ 4
WEAK = {"bonds.substrate-substrate.critical_normal_stress": 26.16e3 / 4,
        "bonds.substrate-substrate.critical_shear_stress": 11.59e3 / 4,
        "bonds.root-substrate.critical_normal_stress": 25.0e3 / 4,
        "bonds.root-substrate.critical_shear_stress": 25.0e3 / 4}


# ---------------------------------------------------------------- helpers
def test_main_body_is_the_heaviest_piece():
    # pieces {0, 1, 2} (mass 3), {3, 4} (mass 10), {5} (mass 1)
    labels, main = bond_components(6, np.array([[0, 1], [1, 2], [3, 4]]),
                                   np.array([1.0, 1.0, 1.0, 5.0, 5.0, 1.0]))
    assert labels[0] == labels[1] == labels[2] != labels[3] == labels[4] != labels[5]
    assert main == labels[3]
    labels, main = bond_components(3, np.zeros((0, 2), int), np.array([1.0, 3.0, 2.0]))
    assert len(set(labels.tolist())) == 3 and main == labels[1]


# ---------------------------------------------------------------- settings
def test_registered_and_settings_resolved():
    assert get_experiment("drop") is Drop
    q, s = Drop(quick=True), Drop()
    assert q.duration_s == 0.03 and s.duration_s == 0.06 and s.drop_height_m == 0.3
    assert Drop(drop_height_m=0.5).impact_speed_m_s == pytest.approx(math.sqrt(9.81))
    record = q.settings_record()
    assert "threads" not in record and "_threads" not in record


@pytest.mark.parametrize("kw, word", [
    ({"drop_height_m": 0}, "drop_height_m"),
    ({"drop_height_m": "high"}, "drop_height_m"),
    ({"orientation": "sideways"}, "orientation"),
    ({"start_gap_m": 0.05}, "start_gap_m"),
    ({"duration_s": 0}, "duration_s"),
    ({"intact_max_mass_loss_percent": 0}, "intact_max_mass_loss_percent"),
    ({"intact_min_root_fraction": 1.5}, "intact_min_root_fraction"),
    ({"plug_options": {"remove_cell": False}}, "plug_options"),
    ({"threads": -1}, "threads"),
])
def test_bad_settings(kw, word):
    with pytest.raises(ValueError, match=word):
        Drop(quick=True, **kw)


def test_unknown_parameter_path():
    with pytest.raises(ValueError, match="no table|unknown|not"):
        Drop(quick=True, duration_s=1e-4).run({"bonds.root-wood.critical_normal_stress": 1.0})


# ---------------------------------------------------------------- quick runs
@pytest.fixture(scope="module")
def base(tmp_path_factory):
    out = tmp_path_factory.mktemp("drop")
    return Drop(quick=True, threads=1, out_dir=str(out), plots=True).run({}, seed=0)


def test_quick_drop(base):
    r = base
    info = r.info
    assert info["impact_speed_m_s"] == pytest.approx(math.sqrt(2 * 9.81 * 0.3))
    # the plug hit the plate: bonds broke, the plate was pushed, energy was lost
    assert 0 < r["bonds_broken_percent"] < 50
    assert info["bonds_broken"] == len(r.curves["break_time_s"]) > 0
    assert info["max_plate_force_n"] > 0
    assert info["kinetic_energy_end_j"] < 0.5 * info["kinetic_energy_start_j"]
    assert 0 <= r["substrate_mass_lost_percent"] < 20
    assert sum(info["bonds_before_by_pair"].values()) == info["bonds_before"]
    assert set(info["bonds_before_by_pair"]) == {"root-root", "root-substrate",
                                                 "substrate-substrate"}
    assert r["root_bonds_broken"] == info["bonds_broken_by_pair"]["root-root"]
    assert r["intact"] in (0.0, 1.0)
    assert len(r.curves["final_positions"]) == info["particles"] - info["particles_left_domain"]
    saved = json.loads(open(r.files["json"]).read())
    assert saved["responses"]["bonds_broken_percent"]["unit"] == "%"
    assert r.files["json"].endswith("drop.json")
    png = r.files["json"].replace("drop.json", "drop_breaks.png")
    assert open(png, "rb").read(4) == b"\x89PNG"


def test_higher_drop_loses_more(base):
    high = Drop(quick=True, threads=1, drop_height_m=1.0).run({}, seed=0)
    assert high["bonds_broken_percent"] > 1.5 * base["bonds_broken_percent"]
    assert high["substrate_mass_lost_percent"] > base["substrate_mass_lost_percent"] + 5
    assert high.info["max_plate_force_n"] > base.info["max_plate_force_n"]
    assert high["intact"] == 0.0


def test_weaker_bonds_lose_more(base):
    weak = Drop(quick=True, threads=1).run(WEAK, seed=0)
    assert weak["bonds_broken_percent"] > 2 * base["bonds_broken_percent"]
    assert weak["substrate_mass_lost_percent"] > base["substrate_mass_lost_percent"] + 5
    assert weak["intact"] == 0.0


def test_same_inputs_same_result():
    def run():
        return Drop(quick=True, threads=1, duration_s=0.004, orientation="inverted").run(
            {"bonds.substrate-substrate.critical_shear_stress": 8e3}, seed=0)

    a, b = run(), run()
    np.testing.assert_equal(a.values(), b.values())
    assert a.info["bonds_broken"] > 0  # the impact has begun within the 4 ms
    for k, arr in a.curves.items():
        np.testing.assert_array_equal(b.curves[k], arr, err_msg=k)


def test_particles_that_leave_the_domain_count_as_lost(monkeypatch):
    """Spheres removed during the run (as when they leave the domain) are not in the main
    body afterwards; the measurement works on a snapshot of the particles taken before
    the run (``sim.particles`` is a live view)."""
    import plugdem.experiments.drop as drop_mod

    made = []

    def simulation_from(*a, **k):
        sim = drop_mod_simulation_from(*a, **k)
        run = sim.run

        def run_then_lose_ten(*ra, **rk):
            out = run(*ra, **rk)
            p = sim.particles
            sub = p.materials == "substrate"
            top = np.argsort(p.positions[sub, 2])[-10:]
            made.append(float(p.masses[sub][top].sum()))
            sim.remove_particles(p.ids[sub][top])
            return out

        sim.run = run_then_lose_ten
        return sim

    drop_mod_simulation_from = drop_mod.simulation_from
    monkeypatch.setattr(drop_mod, "simulation_from", simulation_from)
    r = Drop(quick=True, threads=1, drop_height_m=0.05, duration_s=0.002).run({}, seed=0)
    assert r.info["particles_left_domain"] == 10
    assert len(r.curves["final_in_main_body"]) == r.info["particles"] - 10
    assert r.info["substrate_mass_lost_kg"] >= made[0] * (1 - 1e-12)
    assert r["substrate_mass_lost_percent"] > 0
