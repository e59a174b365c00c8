"""The plug composite (quick, particles × 2.5): everything inside the cell before its
removal, bit-for-bit repeatable builds, the specimen cache (a second call loads the
same specimen without building), a root bond graph in one connected piece, bonds of
all three material pairs, the cell removed onto a floor, PlugSpecimen round trips, and
settings errors that name the setting."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from plugdem.build import composite
from plugdem.build.composite import PlugSpecimen, build_plug, plug, plug_settings
from plugdem.presets import load_preset, simulation_from

TOP, BOTTOM, DEPTH = 0.032, 0.018, 0.043  # the broccoli preset's 128-cell tray cell (m)


@pytest.fixture(scope="module", autouse=True)
def specimen_cache(tmp_path_factory):
    """A cache folder of this module's own: the first quick build is really built."""
    mp = pytest.MonkeyPatch()
    mp.setenv("PLUGDEM_CACHE", str(tmp_path_factory.mktemp("plug-cache")))
    yield
    mp.undo()


@pytest.fixture(scope="module")
def in_cell():
    """The quick composite, cell kept (built, then stored in the cache)."""
    return plug(quick=True, seed=0, remove_cell=False, threads=1)


def _spec_arrays(sim):
    s = PlugSpecimen.from_simulation(sim)
    return {"ids": s.ids, "positions": s.positions, "radii": s.radii,
            "contact_radii": s.contact_radii, "materials": s.materials, "bonds": s.bonds}


def _assert_same(a, b):
    a, b = _spec_arrays(a), _spec_arrays(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        assert a[k].dtype == b[k].dtype, k


def _face_distances(x):
    """Signed distances (m, > 0 outside) of points to the four slanted faces and the
    bottom of the cell (its top is open)."""
    half = 0.5 * (TOP - BOTTOM)  # the faces lean out by this over the depth
    norm = math.hypot(DEPTH, half)
    out = [-x[:, 2]]
    for axis in (0, 1):
        for sign in (1.0, -1.0):
            out.append((sign * x[:, axis] * DEPTH - 0.5 * BOTTOM * DEPTH - x[:, 2] * half)
                       / norm)
    return np.column_stack(out)


def test_every_particle_lies_inside_the_cell(in_cell):
    sim, info = in_cell
    assert not info["from_cache"] and "cell" in sim.walls and "floor" not in sim.walls
    p = sim.particles
    x, r = p.positions, p.radii
    assert len(r) == info["root_particles"] + info["substrate_particles"] > 500
    # every sphere wholly on the inner side of the walls and bottom, up to the contact
    # overlaps with them (here a few µm; 2 % of the smallest radius allowed) ...
    reach = _face_distances(x) + r[:, None]
    assert reach.max() < 0.02 * r.min(), reach.max()
    # ... and every centre at or below the cell top: struck off there (substrate), the
    # crown's top at it (root)
    assert x[:, 2].max() <= DEPTH + 1e-12
    root = p.materials == "root"
    assert float(np.max(x[root, 2] + r[root])) == pytest.approx(DEPTH, abs=1e-9)
    # the fill reached the top: the highest substrate sphere within one diameter of it
    sub = p.materials == "substrate"
    assert DEPTH - float(np.max(x[sub, 2])) < 2 * r[sub].max()
    # the composite starts at rest
    assert sim.kinetic_energy() == 0.0 and sim.step_count == 0


def test_root_bond_graph_is_one_piece(in_cell):
    sim, info = in_cell
    spec = PlugSpecimen.from_simulation(sim)
    root_ids = spec.ids[spec.materials == "root"]
    pos = {int(i): k for k, i in enumerate(root_ids)}
    rr = [(pos[int(a)], pos[int(b)]) for a, b in spec.bonds
          if int(a) in pos and int(b) in pos]
    assert len(rr) == info["root_bonds"] > 0
    rr = np.asarray(rr)
    n = len(root_ids)
    g = coo_matrix((np.ones(len(rr)), (rr[:, 0], rr[:, 1])), shape=(n, n))
    n_pieces, _ = connected_components(g, directed=False)
    assert n_pieces == 1


def test_bonds_of_all_three_material_pairs(in_cell):
    sim, info = in_cell
    by_pair = info["bonds_by_pair"]
    assert set(by_pair) == {"root-root", "root-substrate", "substrate-substrate"}
    assert min(by_pair.values()) > 0
    assert sum(by_pair.values()) == info["bonds_total"] == sim.bonds.n_intact()
    # root–substrate and substrate–substrate bonds join exactly the pairs whose contact
    # spheres overlap
    p = sim.particles
    pairs = composite.contact_bond_pairs(p.positions, p.contact_radii, p.materials,
                                         composite.CONTACT_BOND_PAIRS)
    assert len(pairs) == by_pair["root-substrate"] + by_pair["substrate-substrate"]
    # every bond starts stress-free and intact
    loads = sim.bond_loads()
    assert np.all(loads["normal_force"] == 0.0) and np.all(loads["shear_force"] == 0.0)


def test_same_seed_same_specimen_bit_for_bit(in_cell):
    settings = plug_settings(quick=True, remove_cell=False)
    again, info = build_plug(settings, seed=0, threads=1)
    _assert_same(in_cell[0], again)
    assert info["bonds_by_pair"] == in_cell[1]["bonds_by_pair"]


def test_cache_returns_the_same_specimen_without_building(in_cell, monkeypatch):
    def no_build(*a, **k):
        raise AssertionError("the builder was called although the specimen is cached")

    monkeypatch.setattr(composite, "build_plug", no_build)
    sim, info = plug(quick=True, seed=0, remove_cell=False, threads=1)
    assert info["from_cache"] is True
    _assert_same(in_cell[0], sim)
    assert info["bonds_by_pair"] == in_cell[1]["bonds_by_pair"]
    assert "cell" in sim.walls
    # another seed is another key: the builder would be needed
    with pytest.raises(AssertionError, match="builder was called"):
        plug(quick=True, seed=1, remove_cell=False)


def test_cell_removed_leaves_the_same_plug_on_a_floor(in_cell):
    sim, info = plug(quick=True, seed=0, threads=1)  # remove_cell=True (the default)
    assert not info["from_cache"]
    assert "cell" not in sim.walls and "floor" in sim.walls
    _assert_same(in_cell[0], sim)  # the same particles and bonds


def test_specimen_moves_and_rebonds_with_other_parameters(in_cell):
    spec = PlugSpecimen.from_simulation(in_cell[0])
    assert len(spec) == len(in_cell[0].particles)
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    moved = spec.transformed(rot, (0.0, 0.0, 0.01))
    np.testing.assert_allclose(moved.positions[:, 0], -spec.positions[:, 1])
    np.testing.assert_allclose(moved.positions[:, 2], spec.positions[:, 2] + 0.01)
    pre = load_preset("broccoli")
    pre["bonds"]["root-substrate"]["critical_normal_stress"] = 5e3
    sim = simulation_from(pre, domain=((-0.05, -0.05, -0.02), (0.05, 0.05, 0.08)))
    new = moved.add_to(sim)
    assert len(new) == len(spec) and sim.bonds.n_intact() == len(spec.bonds)
    np.testing.assert_array_equal(PlugSpecimen.from_simulation(sim).bonds.shape,
                                  spec.bonds.shape)


@pytest.mark.parametrize("kw, word", [
    ({"quick_scale": 0.5}, "quick_scale"),
    ({"quick_scale": "big"}, "quick_scale"),
    ({"root_mode": "braided"}, "root_mode"),
    ({"root_sphere_diameter": 0.0}, "root_sphere_diameter"),
    ({"fill_excess": -0.1}, "fill_excess"),
    ({"fill_solid_fraction": 0.9}, "fill_solid_fraction"),
    ({"settle_damping": 1.0}, "settle_damping"),
    ({"settle_ke_ratio": 0.5}, "settle_ke_ratio"),
    ({"settle_max_time_s": 0.0}, "settle_max_time_s"),
])
def test_bad_settings(kw, word):
    with pytest.raises(ValueError, match=word):
        plug_settings(quick=True, **kw)
    with pytest.raises(ValueError, match=word):
        plug(quick=True, **kw)


def test_bad_presets_name_what_is_wrong():
    pre = load_preset("broccoli")
    del pre["bonds"]["root-substrate"]
    with pytest.raises(ValueError, match="root-substrate"):
        plug_settings(pre)
    pre = load_preset("broccoli")
    pre["cell"]["top_side"] = 0.01
    with pytest.raises(ValueError, match="top_side"):
        plug_settings(pre)
    pre = load_preset("broccoli")
    del pre["cell"]
    with pytest.raises(ValueError, match=r"\[cell\]"):
        plug_settings(pre)
    pre = load_preset("broccoli")
    pre["root"]["spread_width_m"] = -1.0
    with pytest.raises(ValueError, match="spread_width"):
        plug_settings(pre)
    with pytest.raises(TypeError):
        plug_settings(quick=True, settle_time=1.0)
