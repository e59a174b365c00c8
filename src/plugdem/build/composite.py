"""The plug composite: a root system in substrate, in a plug-tray cell.

Recipe (the study's §2, done by program):

1. the cell — a truncated square pyramid (32 mm top, 18 mm bottom, 43 mm deep), as a
   steel triangle mesh; for the loose fill it is extended upwards with the same wall
   slope;
2. the root (:mod:`plugdem.build.root`), crown at the cell's top, axis on the cell's
   axis, held fixed while the substrate settles around it;
3. substrate inserted around the root, settled (preparation damping), struck off level
   with the cell top (sphere centres above it removed), settled again;
4. bonds: root–root along the skeleton (the root's own list), substrate–substrate and
   root–substrate between particles whose contact spheres overlap, with the preset's
   pair parameters; every bond starts stress-free;
5. optionally the cell removed, leaving a free-standing plug on a steel floor plane
   (``"floor"``, z = 0). The returned simulation has not been run since the bonds were
   made (its time step is fixed at its first run).

**Preparation simulation.** Steps 2–3 run in a separate simulation in which the fixed
root spheres get a preparation density high enough that their Rayleigh time is not
below that of the smallest substrate sphere: the root does not move there, so its
density plays no part, but the time step (20 % of the smallest Rayleigh time) is then
set by the substrate instead of the light root spheres (162 kg/m³), 5–8× larger. The
composite is then assembled in a fresh simulation with the preset's real materials:
the root (with its bonds), the settled substrate (positions, radii and contact radii,
at rest), the bonds, the cell or the floor.

**Settling time.** The kinetic-energy criterion (``settle_ke_ratio`` 1e-4) is not
reached in practice: a few small spheres keep rattling (KE / Σ m g d̄ was still 5e-4 to
1e-3 in the quick bed after 0.4–0.5 s), so every build settles for
``settle_max_time_s`` (+ a quarter of it after the strike-off), and that time sets the
cost. Cundall local damping also brakes the fall
(a free sphere falls at (1 − α) g), so a strongly damped bed deposits *slowly*: with
α = 0.7 the quick bed's mean substrate height was 33.6 mm at 0.1 s and reached 31.8 mm
only at 0.4 s; with α = 0.3 it was 31.8 mm at 0.1 s and 31.4 mm at 0.2 s. Hence the
defaults α = 0.3 and 0.2 s. Measured on the 2-core development machine under a load
average of 5–6 (other simulations running), standard composite (seed 0):

=================================  =========  =====================  ================
preparation                        wall time  substrate spheres      solid fraction
                                              after the strike-off   in the cell
=================================  =========  =====================  ================
α = 0.7, 0.4 s (+ 0.1 s)           807 s      15,293                 0.460
α = 0.3, 0.2 s (+ 0.05 s; default) 464 s      15,806                 0.473
=================================  =========  =====================  ================

The shorter, less damped preparation gives a slightly *denser* fill in 58 % of the time.

``quick=True`` scales every particle up by ``quick_scale`` (default 2.5: about 1/15 of
the particles) for tests and demos: the substrate diameters, the root's packing sphere
diameter, and — so that the root's spheres grow too — its fibrous-root diameter
(× ``quick_scale``, at most the taproot's tip diameter d). The root's other dimensions
stay as given.

:class:`PlugSpecimen` takes a built composite apart (particles and bond pairs by id)
and puts it into another simulation, moved or rotated and with other bond parameters:
that is how the experiments place the plug in their rigs and apply the bond parameters
under calibration (a bond's parameters are copied from its material pair's
:class:`plugdem.BondSpec` when it is made).
"""

from __future__ import annotations

import copy
import math
import time
import warnings
from dataclasses import dataclass

import numpy as np

from plugdem.build.cache import cached
from plugdem.build.fill import fill
from plugdem.build.psd import substrate_psd
from plugdem.build.regions import Difference, truncated_pyramid_region
from plugdem.engine.integrate import rayleigh_time
from plugdem.engine.simulation import Simulation
from plugdem.presets import as_preset, contact_radius_scale, simulation_from

RECIPE_VERSION = 2  # bump when the recipe changes: cached specimens are then rebuilt

#: the preset's [root] keys (study symbols, m) → RootArchitecture fields
_ROOT_KEYS = {"taproot_top_diameter": "taproot_top_diameter_m",
              "taproot_tip_diameter": "taproot_tip_diameter_m",
              "node_depth": "node_depth_m",
              "taproot_below_node": "taproot_length_below_node_m",
              "spread_width": "spread_width_m",
              "fibrous_diameter": "fibrous_diameter_m",
              "fibrous_length": "fibrous_length_m"}

#: the bonds made between contact spheres (root–root bonds come with the root's own list)
CONTACT_BOND_PAIRS = (("substrate", "substrate"), ("root", "substrate"))


def root_architecture(root: dict):
    """The :class:`~plugdem.build.root.RootArchitecture` of a preset's ``[root]`` table.

    Accepts the preset's names (``taproot_top_diameter``, ``taproot_tip_diameter``,
    ``node_depth``, ``taproot_below_node``, ``spread_width``, ``fibrous_diameter``, m)
    and the architecture's own field names (``*_m``, ``n_fibrous``,
    ``fibrous_inclination_deg``, …).
    """
    from plugdem.build.root import RootArchitecture

    return RootArchitecture(**{_ROOT_KEYS.get(k, k): v for k, v in root.items()})


def plug_settings(preset: str | dict = "broccoli", quick: bool = False, quick_scale: float = 2.5,
                  root_mode: str = "packed", root_sphere_diameter: float = 1e-3,
                  fill_excess: float = 0.15, fill_solid_fraction: float = 0.5,
                  remove_cell: bool = True,
                  settle_damping: float = 0.3, settle_ke_ratio: float = 1e-4,
                  settle_max_time_s: float = 0.2) -> dict:
    """The settings that define a composite (the specimen cache's key).

    Args:
        preset: preset name or dict (materials, interactions, bonds, root, cell, PSD).
        quick: scale the particles up by ``quick_scale`` (see the module docstring).
        root_mode: ``"packed"`` or ``"chain"`` (:func:`plugdem.build.root.build_root`).
        root_sphere_diameter: the root's packing sphere diameter (m), before scaling.
        fill_excess: substrate inserted beyond the estimated need (fraction); the excess
            is struck off.
        fill_solid_fraction: the settled solid fraction the need is estimated with (the
            broccoli substrate settles at ≈ 0.45 in the cell).
        remove_cell: take the cell away and stand the plug on a steel floor.
        settle_damping: Cundall local damping while the substrate settles (preparation
            only; the composite's own damping is the preset's, 0). 0.3 by default: local
            damping also brakes the fall (a sphere falls at (1 − α) g), so a high value
            slows the deposition (see "Settling time" in the module docstring).
        settle_ke_ratio: the settling criterion, kinetic energy / (Σ m g d̄)
            (:mod:`plugdem.build.settle`). Beds of this engine level off at about 1e-4
            (the smallest spheres keep rattling at a few cm/s), so the default is 1e-4.
        settle_max_time_s: the longest settling (simulated s) after insertion; after
            the strike-off a quarter of it. The criterion is not reached in practice
            (the bed levels off above it), so this sets the cost of a build.
    """
    pre = as_preset(preset)
    _check_preset(pre)
    keep = {k: pre[k] for k in ("materials", "interactions", "bonds", "contact_radius_scale",
                                "root", "cell", "substrate_psd") if k in pre}
    if root_mode not in ("packed", "chain"):
        raise ValueError(f"plug: root_mode must be 'packed' or 'chain', got {root_mode!r}")
    for name, val, lo, hi in (("quick_scale", quick_scale, 1.0, 10.0),
                              ("root_sphere_diameter", root_sphere_diameter, 1e-5, 0.05),
                              ("fill_excess", fill_excess, 0.0, 5.0),
                              ("fill_solid_fraction", fill_solid_fraction, 0.2, 0.74),
                              ("settle_damping", settle_damping, 0.0, 0.95),
                              ("settle_ke_ratio", settle_ke_ratio, 1e-12, 1e-2),
                              ("settle_max_time_s", settle_max_time_s, 1e-3, 10.0)):
        try:
            ok = isinstance(val, int | float) and not isinstance(val, bool) and lo <= val <= hi
        except TypeError:
            ok = False
        if not ok:
            raise ValueError(f"plug: {name} must be a number in [{lo:g}, {hi:g}], got {val!r}")
    return {"recipe": RECIPE_VERSION, "preset": keep, "quick": bool(quick),
            "quick_scale": float(quick_scale), "root_mode": root_mode,
            "root_sphere_diameter": float(root_sphere_diameter),
            "fill_excess": float(fill_excess), "fill_solid_fraction": float(fill_solid_fraction),
            "remove_cell": bool(remove_cell),
            "settle_damping": float(settle_damping), "settle_ke_ratio": float(settle_ke_ratio),
            "settle_max_time_s": float(settle_max_time_s)}


def _check_preset(pre) -> None:
    """Refuse, naming the missing entry, a preset (a :class:`plugdem.presets.Preset`,
    its tables already validated) the composite cannot be built from."""
    for key in ("materials", "interactions", "bonds", "root", "cell", "substrate_psd"):
        if key not in pre:
            raise ValueError(f"plug: the preset has no [{key}] table")
    for mat in ("root", "substrate", "steel"):
        if mat not in pre["materials"]:
            raise ValueError(f"plug: the preset has no material {mat!r} ([materials.{mat}])")
    for a, b in (("substrate", "substrate"), ("root", "root"), ("root", "substrate")):
        if f"{a}-{b}" not in pre["bonds"] and f"{b}-{a}" not in pre["bonds"]:
            raise ValueError(f"plug: the preset has no bond parameters for {a}-{b} "
                             f"([bonds.\"{a}-{b}\"]); the composite bonds that pair")
    # the [cell] and [root] tables themselves were checked by plugdem.presets.Preset


def _quick_architecture(arch, scale: float):
    from plugdem.build.root import RootArchitecture

    if scale == 1.0:
        return arch
    d_f = min(arch.fibrous_diameter_m * scale, arch.taproot_tip_diameter_m)
    return RootArchitecture(**{**arch.model_dump(), "fibrous_diameter_m": d_f})


def contact_bond_pairs(positions, contact_radii, materials, pairs) -> np.ndarray:
    """Index pairs (i < j) whose contact spheres overlap, |x_i − x_j| < R_c,i + R_c,j,
    restricted to the material pairs ``pairs`` (e.g. ``[("root", "substrate")]``)."""
    from scipy.spatial import cKDTree

    x = np.asarray(positions, float)
    rc = np.asarray(contact_radii, float)
    mats = np.asarray(materials, dtype=object)
    if len(x) < 2:
        return np.zeros((0, 2), np.int64)
    cand = cKDTree(x).query_pairs(2.0 * float(rc.max()), output_type="ndarray")
    if len(cand) == 0:
        return np.zeros((0, 2), np.int64)
    a, b = cand[:, 0], cand[:, 1]
    close = np.linalg.norm(x[a] - x[b], axis=1) < rc[a] + rc[b]
    a, b = a[close], b[close]
    want = {tuple(sorted(p)) for p in pairs}
    ok = np.array([tuple(sorted((ma, mb))) in want for ma, mb in zip(mats[a], mats[b],
                                                                      strict=True)], bool)
    out = np.column_stack([a[ok], b[ok]]).astype(np.int64)
    return out[np.lexsort((out[:, 1], out[:, 0]))] if len(out) else out


def _prep_preset(pre: dict, root_r_min: float, sub_r_min: float) -> tuple[dict, float]:
    """The preset with the (fixed) root's density raised so that its Rayleigh time is
    not below the smallest substrate sphere's (preparation only)."""
    m = pre["materials"]
    root, sub = m["root"], m["substrate"]
    g_root = root.get("shear_modulus") or root["youngs_modulus"] / (2 * (1 + root["poisson"]))
    g_sub = sub.get("shear_modulus") or sub["youngs_modulus"] / (2 * (1 + sub["poisson"]))
    t_sub = rayleigh_time(sub_r_min, sub["density"], g_sub, sub["poisson"])
    t_root = rayleigh_time(root_r_min, root["density"], g_root, root["poisson"])
    factor = max(1.0, (t_sub / t_root) ** 2)
    out = copy.deepcopy(pre)
    out["materials"]["root"]["density"] = float(root["density"]) * factor
    return out, factor


def build_plug(settings: dict, seed: int = 0, progress: bool | None = None,
               threads: int | None = None) -> tuple[Simulation, dict]:
    """Build the composite from ``plug_settings(...)``; returns (sim, info).

    ``threads``: numba threads of the preparation (None: the engine's choice); the
    result does not depend on it, so it is not part of the settings."""
    from plugdem.build.root import build_root
    from plugdem.geometry.primitives import truncated_pyramid

    t0 = time.perf_counter()
    pre = settings["preset"]
    scale = settings["quick_scale"] if settings["quick"] else 1.0
    cell = pre["cell"]
    top, bottom, depth = cell["top_side"], cell["bottom_side"], cell["depth"]
    rng = np.random.default_rng(seed)
    psd = substrate_psd(pre, scale)

    # root, crown at the cell top, on the axis
    arch = _quick_architecture(root_architecture(pre["root"]), scale)
    root = build_root(arch, mode=settings["root_mode"],
                      sphere_diameter=settings["root_sphere_diameter"] * scale, seed=seed,
                      origin=(0.0, 0.0, depth))

    # container: the cell's walls extended upwards, enough for the loose fill
    v_cell = depth / 3 * (top**2 + bottom**2 + top * bottom)
    v_root = float(np.sum(4 / 3 * math.pi * root.radii**3))
    solid_needed = (v_cell * settings["fill_solid_fraction"] - v_root) * (
        1 + settings["fill_excess"])
    slope = (top - bottom) / (2 * depth)  # half-width growth per metre of height
    h = depth
    while True:
        side_h = bottom + 2 * slope * h
        v_h = h / 3 * (side_h**2 + bottom**2 + side_h * bottom)
        if 0.3 * (v_h - v_root) >= solid_needed or h > 20 * depth:
            break
        h *= 1.1
    side_h = bottom + 2 * slope * h
    dom_half = side_h / 2 + 0.01
    domain = ((-dom_half, -dom_half, -0.02), (dom_half, dom_half, h + 0.02))

    # 1. preparation: substrate settled around the fixed root (see the module docstring)
    prep_pre, density_factor = _prep_preset(pre, float(root.radii.min()),
                                            0.5 * float(np.min(psd.diameters_m)))
    prep = simulation_from(prep_pre, domain=domain, threads=threads)
    prep.add_mesh(truncated_pyramid(top_side=side_h, bottom_side=bottom, depth=h,
                                    open_top=True), material="steel", name="cell")
    prep.add_particles(root.positions, root.radii, material="root", fixed="all")
    region = Difference(truncated_pyramid_region(side_h, bottom, h),
                        obstacle_spheres=(root.positions, root.radii))
    rep = fill(prep, region, psd, material="substrate", rng=rng,
               solid_volume_m3=solid_needed, strike_off_z=depth,
               contact_radius_scale=contact_radius_scale(pre, "substrate"),
               settle_damping=settings["settle_damping"], ke_ratio=settings["settle_ke_ratio"],
               max_settle_time_s=settings["settle_max_time_s"], progress=progress)
    pp = prep.particles
    sub = pp.materials == "substrate"
    prep_dt = prep.dt

    # 2. the composite with the real materials: root + bonds, settled substrate, bonds
    sim = simulation_from(pre, domain=domain)
    sim.add_mesh(truncated_pyramid(top_side=top, bottom_side=bottom, depth=depth,
                                   open_top=True), material="steel", name="cell")
    with warnings.catch_warnings():
        # add_bonds compares the bonds with the provisional Rayleigh step; the time step
        # fixed at the first run takes the bonds into account (engine.timestep.TimeStep.fix)
        warnings.filterwarnings("ignore", message="bonds: dt=")
        root_ids = root.add_to(sim, material="root",
                               contact_radius_scale=contact_radius_scale(pre, "root"))
        sim.add_particles(pp.positions[sub], pp.radii[sub], material="substrate",
                          contact_radii=pp.contact_radii[sub])
        n_root_bonds = sim.bonds.n_intact()
        p = sim.particles
        pairs = contact_bond_pairs(p.positions, p.contact_radii, p.materials,
                                   CONTACT_BOND_PAIRS)
        sim.add_bonds(p.ids[pairs])
    info = {"fill": rep.as_dict(), "root_particles": int(len(root_ids)),
            "root_bonds": n_root_bonds,
            "bonds_total": sim.bonds.n_intact(),
            "substrate_particles": int(np.sum(sim.particles.materials == "substrate")),
            "scale": scale, "extended_mould_height_m": h,
            "root_fibrous_diameter_m": arch.fibrous_diameter_m,
            "prep_root_density_factor": density_factor, "prep_dt_s": prep_dt,
            "root_report": root.report()}
    if settings["remove_cell"]:
        sim.remove_wall("cell")
        sim.add_plane([0, 0, 0], [0, 0, 1], material="steel", name="floor")
    info["build_wall_time_s"] = time.perf_counter() - t0
    info["bonds_by_pair"] = _bond_counts(sim)
    return sim, info


def _bond_counts(sim: Simulation) -> dict[str, int]:
    b = sim.bonds
    st = sim._state
    intact = b.status == b.STATUS_INTACT
    mats = np.array(sim.material_names)
    ma = mats[st.material[b.bi[intact]]]
    mb = mats[st.material[b.bj[intact]]]
    out: dict[str, int] = {}
    for a, c in zip(ma, mb, strict=True):
        n = "-".join(sorted((str(a), str(c))))
        out[n] = out.get(n, 0) + 1
    return dict(sorted(out.items()))


def plug(preset: str | dict = "broccoli", *, quick: bool = False, seed: int = 0,
         use_cache: bool = True, progress: bool | None = None, threads: int | None = None,
         **kw) -> tuple[Simulation, dict]:
    """The plug composite, from the specimen cache when it was built before.

    ``kw`` goes to :func:`plug_settings` (``quick_scale``, ``root_mode``,
    ``remove_cell``, …). ``info["from_cache"]`` says whether it was loaded. ``threads``
    (numba threads of a build) is not part of the cache key: the specimen does not
    depend on it.
    """
    settings = plug_settings(preset, quick=quick, **kw)
    sim, info, hit = cached("plug", settings, seed,
                            lambda: build_plug(settings, seed, progress, threads),
                            use_cache=use_cache)
    info = dict(info)
    info["from_cache"] = hit
    return sim, info


#: the preset parameters a composite rebuilt by :meth:`PlugSpecimen.add_to` takes from
#: the simulation it is added to (the run's): its particles' materials, their
#: interactions and bonds. Its geometry, sizes and contact radii stay those of the
#: preset :func:`plug` built it from.
SPECIMEN_PARAMETERS = (
    "materials.root.*", "materials.substrate.*",
    "interactions.root-root.*", "interactions.root-substrate.*",
    "interactions.substrate-substrate.*",
    "bonds.root-root.*", "bonds.root-substrate.*", "bonds.substrate-substrate.*")


@dataclass
class PlugSpecimen:
    """A composite taken apart: particles (by id) and the pairs of ids of its bonds.

    ``positions`` (N, 3) m, ``radii``, ``contact_radii`` (N,) m, ``materials`` (N,)
    names, ``ids`` (N,) the ids in the source simulation, ``bonds`` (M, 2) ids of the
    intact bonds' particles.
    """

    ids: np.ndarray
    positions: np.ndarray
    radii: np.ndarray
    contact_radii: np.ndarray
    materials: np.ndarray
    bonds: np.ndarray

    @classmethod
    def from_simulation(cls, sim: Simulation) -> PlugSpecimen:
        p = sim.particles
        b = sim.bonds
        st = sim._state
        intact = b.status == b.STATUS_INTACT
        pairs = np.column_stack([st.ids[b.bi[intact]], st.ids[b.bj[intact]]]).astype(np.int64)
        pairs = np.sort(pairs, axis=1)
        pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))] if len(pairs) else pairs
        return cls(ids=p.ids, positions=p.positions, radii=p.radii,
                   contact_radii=p.contact_radii, materials=np.asarray(p.materials, dtype=str),
                   bonds=pairs.reshape(-1, 2))

    def __len__(self) -> int:
        return int(len(self.ids))

    def transformed(self, rotation=None, translation=(0.0, 0.0, 0.0)) -> PlugSpecimen:
        """A copy with positions x → R x + t (R a 3×3 rotation matrix)."""
        x = self.positions
        if rotation is not None:
            x = x @ np.asarray(rotation, float).T
        x = x + np.asarray(translation, float).reshape(3)
        return PlugSpecimen(self.ids.copy(), x, self.radii.copy(), self.contact_radii.copy(),
                            self.materials.copy(), self.bonds.copy())

    def add_to(self, sim: Simulation, velocity=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Add the particles to ``sim`` (in the order of ``ids``) and bond the same pairs
        with ``sim``'s BondSpec of each material pair; returns the new ids."""
        new = np.empty(len(self), np.int64)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="bonds: dt=")
            for mat in dict.fromkeys(self.materials.tolist()):  # first-seen order
                sel = np.flatnonzero(self.materials == mat)
                new[sel] = sim.add_particles(self.positions[sel], self.radii[sel], str(mat),
                                             velocities=velocity,
                                             contact_radii=self.contact_radii[sel])
            if len(self.bonds):
                order = np.argsort(self.ids)
                pos = np.searchsorted(self.ids[order], self.bonds)
                made = sim.add_bonds(new[order[pos]])
                if made != len(self.bonds):
                    raise RuntimeError(f"PlugSpecimen.add_to: made {made} of "
                                       f"{len(self.bonds)} bonds (no BondSpec for some pair?)")
        return new
