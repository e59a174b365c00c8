"""The root builder: geometry against its inputs, bonds, validation, and the engine."""

from __future__ import annotations

import math

import meshio
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from plugdem import BondSpec, Interaction, Material, Simulation
from plugdem.build.root import (
    FIBROUS,
    INSIDE_TOLERANCE_REL,
    OVERLAP_TOLERANCE_REL,
    TAPROOT,
    RootArchitecture,
    build_root,
    build_skeleton,
)

from .conftest import max_overlap

S = 1e-3  # the default sphere diameter, m
DIMS = ("taproot_top_diameter_m", "taproot_tip_diameter_m", "node_depth_m",
        "taproot_length_below_node_m", "spread_width_m", "fibrous_diameter_m")

ROOT = Material(name="root", density=1000.0, shear_modulus=1e7, poisson=0.3)
INTER = {("root", "root"): Interaction(restitution=0.5, static_friction=0.5)}
STRONG = BondSpec(normal_stiffness_per_area=5e9, shear_stiffness_per_area=2.5e9,
                  critical_normal_stress=1e9, critical_shear_stress=1e9, disk_radius_scale=1.0)


def given_dims(model) -> dict[str, float]:
    a = model.architecture
    return {"taproot_top_diameter_m": a.taproot_top_diameter_m,
            "taproot_tip_diameter_m": a.taproot_tip_diameter_m,
            "node_depth_m": a.node_depth_m,
            "taproot_length_below_node_m": a.taproot_length_below_node_m,
            "spread_width_m": model.skeleton.spread_width_m,
            "fibrous_diameter_m": a.fibrous_diameter_m}


def n_pieces(model) -> int:
    b = model.bonds
    g = coo_matrix((np.ones(len(b)), (b[:, 0], b[:, 1])), shape=(model.n_spheres,) * 2)
    return connected_components(g, directed=False)[0]


def protrusion(model) -> np.ndarray:
    """How far each sphere reaches out of its own segment's volume (m; ≤ 0 inside):
    the taproot frustum, or a fibrous root's cylinder from the node closed by a
    half-sphere at its tip. Written independently of the builder."""
    a, sk = model.architecture, model.skeleton
    x = model.positions - sk.crown
    big_h = a.taproot_length_m
    k = (a.taproot_top_diameter_m - a.taproot_tip_diameter_m) / (2 * big_h)
    out = np.empty(model.n_spheres)
    for i, (p, r) in enumerate(zip(x, model.radii, strict=True)):
        if model.kind[i] == TAPROOT:
            t, rho = -p[2], math.hypot(p[0], p[1])
            lateral = (rho - (a.taproot_top_diameter_m / 2 - k * t)) / math.sqrt(1 + k * k)
            out[i] = max(-t, t - big_h, lateral) + r
        else:
            node = sk.growth_node - sk.crown
            tip = sk.nodes[sk.segments[model.segment[i], 1]] - sk.crown
            u = (tip - node) / np.linalg.norm(tip - node)
            w = p - node
            s = w @ u
            if s > sk.fibrous_length_m:
                d = np.linalg.norm(p - tip) - a.fibrous_diameter_m / 2
            else:
                d = max(-s, np.linalg.norm(w - s * u) - a.fibrous_diameter_m / 2)
            out[i] = d + r
    return out


def check_dimensions(model, tol):
    meas = model.measured_dimensions().as_dict()
    want = given_dims(model)
    bad = {k: (want[k], meas[k]) for k in DIMS if not abs(meas[k] - want[k]) <= tol}
    assert not bad, f"measured dimensions off by more than {tol} m: {bad}"


# ---------------------------------------------------------------------- geometry
@pytest.mark.parametrize("mode", ["packed", "chain"])
def test_default_root_has_the_studys_dimensions(mode):
    model = build_root(mode=mode)
    tol = S if mode == "packed" else 2 * model.radii.max()
    check_dimensions(model, tol)
    meas = model.measured_dimensions()
    # depths and spread are exact by construction (cross-sections touch both ends)
    assert meas.node_depth_m == pytest.approx(10e-3, abs=1e-9)
    assert meas.taproot_length_below_node_m == pytest.approx(16e-3, abs=1e-9)
    assert meas.spread_width_m == pytest.approx(23e-3, abs=0.05e-3)
    assert set(np.unique(model.kind)) == {TAPROOT, FIBROUS}
    assert n_pieces(model) == 1


def test_default_packed_root_figures():
    model = build_root()
    assert (model.n_spheres, model.n_bonds) == (285, 690)
    assert int(np.sum(model.kind == FIBROUS)) == 72
    meas = model.measured_dimensions()
    assert meas.taproot_top_diameter_m == pytest.approx(4.555e-3, abs=1e-6)
    assert meas.taproot_tip_diameter_m == pytest.approx(1.978e-3, abs=1e-6)
    assert 0.97e-3 < model.info["taproot_sphere_diameter_m"] <= 1e-3
    assert max(model.info["fibrous_junction_gaps_m"]) < 1e-12


def test_packed_spheres_do_not_overlap_and_stay_inside():
    for arch in (RootArchitecture(), RootArchitecture.from_mm(D=6, d=1.5, L1=6, L2=20, L3=28,
                                                               fibrous_diameter=1.6,
                                                               n_fibrous=5)):
        model = build_root(arch)
        assert max_overlap(model.positions, model.radii) <= OVERLAP_TOLERANCE_REL * S
        assert protrusion(model).max() <= INSIDE_TOLERANCE_REL * S


def test_chain_mode_is_a_touching_chain():
    model = build_root(mode="chain")
    assert max_overlap(model.positions, model.radii) <= 1e-12
    tap = np.flatnonzero(model.kind == TAPROOT)
    assert np.allclose(model.positions[tap, :2], 0.0)
    # spheres of the local diameter (scaled by λ ≤ 1 so both ends fit)
    lam = model.info["taproot_diameter_scale"]
    assert 0.95 < lam <= 1.0
    local = model.architecture.taproot_radius_at(-model.positions[tap, 2])
    assert np.allclose(model.radii[tap], lam * local, rtol=1e-12)
    # consecutive spheres of the chain are bonded and touch
    b = model.bonds
    gap = np.linalg.norm(model.positions[b[:, 0]] - model.positions[b[:, 1]], axis=1) - (
        model.radii[b[:, 0]] + model.radii[b[:, 1]])
    assert np.abs(gap).max() < 1e-12
    assert model.n_bonds == model.n_spheres - 1  # a tree: chains joined at the junctions


def test_bonds_are_exactly_the_pairs_within_the_gap():
    model = build_root()
    x, r = model.positions, model.radii
    i, j = np.triu_indices(model.n_spheres, 1)
    gap = np.linalg.norm(x[i] - x[j], axis=1) - r[i] - r[j]
    near = {(a, b) for a, b, g in zip(i, j, gap, strict=True)
            if g <= 0.05 * 2 * min(r[a], r[b])}
    assert {tuple(p) for p in model.bonds.tolist()} == near
    # along and across the skeleton: most spheres have several partners
    assert np.bincount(model.bonds.ravel()).mean() > 4


@pytest.mark.filterwarnings("ignore:fibrous root .* meets fibrous root")
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(D=st.floats(3.0, 7.0), d_frac=st.floats(0.3, 1.0), L1=st.floats(4.0, 15.0),
       L2=st.floats(6.0, 25.0), df=st.floats(0.5, 1.5), n=st.integers(2, 8),
       incl=st.floats(0.0, 60.0), extra=st.floats(6.0, 14.0), jitter=st.floats(0.0, 10.0),
       mode=st.sampled_from(["packed", "chain"]), seed=st.integers(0, 1000))
def test_random_architectures(D, d_frac, L1, L2, df, n, incl, extra, jitter, mode, seed):
    arch = RootArchitecture.from_mm(D=D, d=max(1.0, d_frac * D), L1=L1, L2=L2,
                                    L3=D + 2 * df + extra, fibrous_diameter=df, n_fibrous=n,
                                    fibrous_inclination_deg=incl, azimuth_jitter_deg=jitter)
    model = build_root(arch, mode=mode, seed=seed)
    assert n_pieces(model) == 1
    assert max_overlap(model.positions, model.radii) <= OVERLAP_TOLERANCE_REL * S
    if mode == "packed":
        check_dimensions(model, S)
        assert protrusion(model).max() <= INSIDE_TOLERANCE_REL * S
    else:
        check_dimensions(model, 2 * model.radii.max())


def test_same_seed_same_arrays_bit_for_bit():
    arch = RootArchitecture(azimuth_jitter_deg=8.0)
    for mode in ("packed", "chain"):
        a, b = build_root(arch, mode=mode, seed=7), build_root(arch, mode=mode, seed=7)
        for name in ("positions", "radii", "bonds", "kind", "segment", "layer"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        c = build_root(arch, mode=mode, seed=8)
        assert not np.array_equal(a.skeleton.fibrous_azimuths_deg,
                                  c.skeleton.fibrous_azimuths_deg)
        # the jittered root still spreads L3: its fibrous length follows the azimuths
        assert c.measured_dimensions().spread_width_m == pytest.approx(23e-3, abs=0.1e-3)


def test_origin_moves_the_root():
    a = build_root()
    b = build_root(origin=(0.01, -0.02, 0.043))
    assert np.allclose(b.positions - a.positions, [0.01, -0.02, 0.043], atol=1e-15)
    assert np.allclose(b.skeleton.crown, [0.01, -0.02, 0.043])
    for k in DIMS:
        assert getattr(b.measured_dimensions(), k) == pytest.approx(
            getattr(a.measured_dimensions(), k), abs=1e-12)


def test_fibrous_length_instead_of_spread():
    arch = RootArchitecture(fibrous_length_m=10e-3, n_fibrous=3)  # L3 then follows
    sk = build_skeleton(arch)
    # three roots 120° apart: L3 = 2 ℓ cos θ sin 60° + d_f
    assert sk.spread_width_m == pytest.approx(2 * 10e-3 * math.cos(math.radians(30))
                                              * math.sin(math.radians(60)) + 1e-3)
    assert build_root(arch).measured_dimensions().spread_width_m == pytest.approx(
        sk.spread_width_m, abs=0.1e-3)


def test_skeleton():
    sk = build_skeleton()
    assert np.allclose(sk.nodes[:3], [[0, 0, 0], [0, 0, -0.010], [0, 0, -0.026]])
    assert sk.segments.shape == (8, 2) and sk.segment_kind.tolist() == [0, 0] + [1] * 6
    assert sk.fibrous_length_m == pytest.approx(11e-3 / math.cos(math.radians(30)))
    assert np.allclose(np.linalg.norm(sk.fibrous_directions, axis=1), 1.0)
    assert np.allclose(sk.fibrous_directions[:, 2], -0.5)  # 30° below the horizontal
    assert sk.node_radius[:3] == pytest.approx([2.5e-3, 2.5e-3 - 1.5e-3 * 10 / 26, 1e-3])


# ---------------------------------------------------------------------- validation
@pytest.mark.parametrize("kwargs,words", [
    (dict(taproot_top_diameter_m=2e-3, taproot_tip_diameter_m=3e-3), ["taproot_tip_diameter_m",
                                                                        "0.003", "d ≤ D"]),
    (dict(node_depth_m=-0.01), ["node_depth_m", "-0.01", "greater than 0"]),
    (dict(taproot_length_below_node_m=-1e-3), ["taproot_length_below_node_m", "greater than"]),
    (dict(spread_width_m=4e-3), ["spread_width_m", "0.004", "L3 > D + 2 d_f = 0.007"]),
    (dict(taproot_top_diameter_m=5.0), ["taproot_top_diameter_m", "less than or equal to 0.05"]),
    (dict(n_fibrous=1), ["n_fibrous", "greater than or equal to 2"]),
    (dict(fibrous_inclination_deg=95), ["fibrous_inclination_deg", "80"]),
    (dict(fibrous_azimuths_deg=(0, 90)), ["fibrous_azimuths_deg", "n_fibrous = 6"]),
    (dict(spread_width_m=0.02, fibrous_length_m=0.01), ["spread_width_m", "not both"]),
    (dict(fibrous_diameter_m=6e-3), ["fibrous_diameter_m", "D = 0.005"]),
    (dict(colour="red"), ["colour", "Extra inputs"]),
])
def test_validation_errors_name_the_parameter_value_and_range(kwargs, words):
    with pytest.raises(ValidationError) as err:
        RootArchitecture(**kwargs)
    for w in words:
        assert w in str(err.value), (w, str(err.value))


def test_build_errors():
    with pytest.raises(ValueError, match="mode must be"):
        build_root(mode="cad")
    with pytest.raises(ValueError, match="metres, not mm"):
        build_root(sphere_diameter=1.0)
    with pytest.raises(ValueError, match="span only 40°"):
        build_skeleton(RootArchitecture(n_fibrous=3, fibrous_azimuths_deg=(0, 20, 40)))
    # five roots 10° apart: each meets its neighbour before the taproot
    crowded = RootArchitecture(fibrous_length_m=12e-3, n_fibrous=5, fibrous_inclination_deg=0,
                               fibrous_azimuths_deg=(0, 10, 20, 30, 40))
    with pytest.warns(UserWarning) as caught:
        model = build_root(crowded)
    said = [str(w.message) for w in caught]
    assert "fibrous root 1 meets fibrous root 0 before the taproot" in said[0], said
    assert n_pieces(model) == 1
    # two roots on one line: no room for the second
    twins = RootArchitecture(fibrous_length_m=12e-3, n_fibrous=2, fibrous_azimuths_deg=(0, 0))
    with pytest.raises(ValueError, match="room for fewer than two layers"):
        build_root(twins)


# ---------------------------------------------------------------------- output
def test_vtk_files_read_back(tmp_path):
    model = build_root()
    path = model.to_vtk(tmp_path / "root.vtu", bonds_path=tmp_path / "bonds.vtu")
    m = meshio.read(path)
    assert np.allclose(m.points, model.positions)
    assert np.array_equal(m.point_data["kind"], model.kind)
    assert np.allclose(m.point_data["radius"], model.radii)
    b = meshio.read(tmp_path / "bonds.vtu")
    assert np.array_equal(b.cells_dict["line"], model.bonds)
    s = meshio.read(model.skeleton.to_vtk(tmp_path / "skeleton.vtu"))
    assert np.array_equal(s.cells_dict["line"], model.skeleton.segments)
    assert np.allclose(s.point_data["radius"], model.skeleton.node_radius)
    assert np.array_equal(s.cell_data["kind"][0], model.skeleton.segment_kind)


# ---------------------------------------------------------------------- in the engine
def root_sim(gravity, damping=0.0):
    return Simulation([ROOT], INTER, gravity=gravity, bonds={("root", "root"): STRONG},
                      domain=((-0.05,) * 3, (0.05,) * 3), local_damping=damping)


@pytest.mark.parametrize("mode", ["packed", "chain"])
def test_add_to_bonds_every_pair_and_starts_at_rest(mode):
    model = build_root(mode=mode)
    sim = root_sim((0.0, 0.0, 0.0))
    ids = model.add_to(sim)
    assert len(ids) == model.n_spheres and sim.bonds.n_intact() == model.n_bonds
    x0 = sim.particles.positions.copy()
    sim.run(steps=300)
    assert sim.bonds.n_intact() == model.n_bonds
    assert np.abs(sim.particles.positions - x0).max() < 1e-12  # stress-free, no overlaps


def test_add_to_needs_a_bond_spec():
    sim = Simulation([ROOT], INTER, gravity=(0, 0, 0))
    with pytest.raises(ValueError, match="no BondSpec"):
        build_root().add_to(sim)
    ids = build_root(mode="chain").add_to(sim, spec=STRONG, contact_radius_scale=1.2)
    assert sim.bonds.n_intact() == 79
    assert np.all(sim.particles.contact_radii >= 1.2 * sim.particles.radii - 1e-15)
    assert len(ids) == 80


def cantilever_sag(model, spec, g=9.81, density=1000.0):
    """Vertical tip sag of each fibrous chain as a cantilever clamped at its junction:
    bond k is a spring in bending (S_n I), shear (S_t A) and tension (S_n A) at the
    contact point c_k; loads are the weights of the spheres beyond it. The junction's
    n_j bonds to the taproot act as n_j such springs side by side."""
    sk = model.skeleton
    b = model.bonds
    to_taproot = b[(model.kind[b[:, 0]] == TAPROOT) != (model.kind[b[:, 1]] == TAPROOT)]
    theta = math.radians(sk.fibrous_inclination_deg)
    out = []
    for f, u in enumerate(sk.fibrous_directions):
        sel = model.segment == 2 + f
        t = (model.positions[sel] - sk.growth_node) @ u
        r = model.radii[sel]
        o = np.argsort(t)
        t, r = t[o], r[o]
        w = density * 4 / 3 * np.pi * r**3 * g
        c = np.concatenate([[t[0] - r[0]], 0.5 * (t[:-1] + r[:-1] + t[1:] - r[1:])])
        rb = np.concatenate([[r[0]], np.minimum(r[:-1], r[1:])])
        n_j = int(np.sum(model.segment[to_taproot] == 2 + f))
        trans = axial = 0.0
        for k in range(len(t)):
            n_b = n_j if k == 0 else 1
            area, inertia = n_b * math.pi * rb[k] ** 2, n_b * math.pi * rb[k] ** 4 / 4
            moment = np.sum(w[k:] * (t[k:] - c[k])) * math.cos(theta)
            trans += moment / (spec.normal_stiffness_per_area * inertia) * (t[-1] - c[k])
            trans += w[k:].sum() * math.cos(theta) / (spec.shear_stiffness_per_area * area)
            axial += w[k:].sum() * math.sin(theta) / (spec.normal_stiffness_per_area * area)
        out.append(trans * math.cos(theta) + axial * math.sin(theta))
    return np.asarray(out)


def test_clamped_root_sags_a_little_under_gravity():
    """The default root held at the crown: the bonds hold, the taproot hangs still and
    each fibrous root bends like a bonded cantilever (within 10 % of the estimate)."""
    model = build_root()
    sim = root_sim((0.0, 0.0, -9.81), damping=0.7)
    ids = model.add_to(sim)
    sim.set_fixed("all", ids=ids[model.crown_indices()])
    x0 = sim.particles.positions.copy()
    sim.run(steps=20000)
    x1 = sim.particles.positions
    assert sim.bonds.n_intact() == model.n_bonds and not sim.bonds.breaks
    tips = model.fibrous_tip_indices()
    sag = x0[tips, 2] - x1[tips, 2]
    expect = cantilever_sag(model, STRONG)
    assert np.all(sag > 0)
    assert sag == pytest.approx(expect, rel=0.10)
    assert sag.max() < 1e-3 * model.skeleton.fibrous_length_m * 10  # tens of µm
    tip = np.argmin(x0[:, 2])
    assert abs(x1[tip, 2] - x0[tip, 2]) < 1e-6  # the taproot barely stretches
