"""The plug composite: a root system in substrate, in a plug-tray cell.

Recipe (the study's §2, done by program):

1. the cell — a truncated square pyramid (32 mm top, 18 mm bottom, 43 mm deep), as a
   steel triangle mesh extended upwards with the same wall slope so the loose fill fits;
2. the root (:mod:`plugdem.build.root`), crown at the cell's top, axis on the cell's
   axis, held fixed while the substrate settles around it;
3. substrate inserted around the root, settled (preparation damping), struck off level
   with the cell top, settled again;
4. bonds: root–root along the skeleton (the root's own list), substrate–substrate and
   root–substrate between particles whose contact spheres overlap, with the preset's
   pair parameters;
5. optionally the cell removed, leaving a free-standing plug on a steel floor.

``quick=True`` scales every particle (substrate and root spheres) up by
``quick_scale`` (default 2.5: about 1/15 of the particles) for tests and demos.
"""

from __future__ import annotations

import math
import time

import numpy as np

from plugdem.build.box import substrate_psd
from plugdem.build.cache import cached
from plugdem.build.fill import fill
from plugdem.build.psd import DiscretePSD
from plugdem.build.regions import Difference, truncated_pyramid_region
from plugdem.engine.simulation import Simulation
from plugdem.presets import contact_radius_scale, load_preset, simulation_from


RECIPE_VERSION = 1  # bump when the recipe changes: cached specimens are then rebuilt


def _scaled_psd(psd: DiscretePSD, scale: float) -> DiscretePSD:
    return DiscretePSD(np.asarray(psd.diameters_m) * scale, psd.target_mass_fractions)


#: the preset's [root] keys (study symbols in m) → RootArchitecture fields
_ROOT_KEYS = {"taproot_top_diameter": "taproot_top_diameter_m",
              "taproot_tip_diameter": "taproot_tip_diameter_m",
              "node_depth": "node_depth_m",
              "taproot_below_node": "taproot_length_below_node_m",
              "spread_width": "spread_width_m",
              "fibrous_diameter": "fibrous_diameter_m",
              "fibrous_length": "fibrous_length_m"}


def root_architecture(root: dict):
    """The :class:`~plugdem.build.root.RootArchitecture` of a preset's ``[root]`` table.

    Accepts the preset's names (``taproot_top_diameter``, ``node_depth``,
    ``taproot_below_node``, ``spread_width``, ``fibrous_diameter``, m) and the
    architecture's own field names (``*_m``, ``n_fibrous``, ``fibrous_inclination_deg``…).
    """
    from plugdem.build.root import RootArchitecture

    return RootArchitecture(**{_ROOT_KEYS.get(k, k): v for k, v in root.items()})


def plug_settings(preset: str | dict = "broccoli", quick: bool = False, quick_scale: float = 2.5,
                  root_mode: str = "packed", root_sphere_diameter: float = 1e-3,
                  fill_excess: float = 0.25, remove_cell: bool = True) -> dict:
    pre = load_preset(preset) if isinstance(preset, str) else preset
    keep = {k: pre[k] for k in ("materials", "interactions", "bonds", "contact_radius_scale",
                                "root", "cell", "substrate_psd") if k in pre}
    return {"recipe": RECIPE_VERSION, "preset": keep, "quick": bool(quick), "quick_scale": float(quick_scale),
            "root_mode": root_mode, "root_sphere_diameter": float(root_sphere_diameter),
            "fill_excess": float(fill_excess), "remove_cell": bool(remove_cell)}


def build_plug(settings: dict, seed: int = 0, progress: bool | None = None
               ) -> tuple[Simulation, dict]:
    """Build the composite from ``plug_settings(...)``; returns (sim, info)."""
    from plugdem.build.root import build_root
    from plugdem.geometry.primitives import truncated_pyramid

    t0 = time.perf_counter()
    pre = settings["preset"]
    scale = settings["quick_scale"] if settings["quick"] else 1.0
    cell = pre["cell"]
    top, bottom, depth = cell["top_side"], cell["bottom_side"], cell["depth"]
    rng = np.random.default_rng(seed)
    psd = _scaled_psd(substrate_psd(pre), scale)

    # root, crown at the cell top, on the axis
    arch = root_architecture(pre["root"])
    root = build_root(arch, mode=settings["root_mode"],
                      sphere_diameter=settings["root_sphere_diameter"] * scale, seed=seed,
                      origin=(0.0, 0.0, depth))

    # container: the cell's walls extended upwards, enough for the loose fill
    v_cell = depth / 3 * (top**2 + bottom**2 + top * bottom)
    v_root = float(np.sum(4 / 3 * math.pi * root.radii**3))
    solid_needed = (v_cell * 0.58 - v_root) * (1 + settings["fill_excess"])
    slope = (top - bottom) / (2 * depth)  # half-width growth per metre of height
    h = depth
    while True:
        side_h = bottom + 2 * slope * h
        v_h = h / 3 * (side_h**2 + bottom**2 + side_h * bottom)
        if 0.3 * (v_h - v_root) >= solid_needed or h > 20 * depth:
            break
        h *= 1.1
    side_h = bottom + 2 * slope * h
    mould = truncated_pyramid(top_side=side_h, bottom_side=bottom, depth=h, open_top=True)
    dom_half = side_h / 2 + 0.01
    sim = simulation_from(pre, domain=((-dom_half, -dom_half, -0.02), (dom_half, dom_half,
                                                                       h + 0.02)))
    sim.add_mesh(mould, material="steel", name="cell")
    root_ids = root.add_to(sim, material="root",
                           contact_radius_scale=contact_radius_scale(pre, "root"))
    sim.set_fixed("all", ids=root_ids)

    region = Difference(truncated_pyramid_region(side_h, bottom, h),
                        obstacle_spheres=(root.positions, root.radii))
    rep = fill(sim, region, psd, material="substrate", rng=rng,
               solid_volume_m3=solid_needed, strike_off_z=depth,
               contact_radius_scale=contact_radius_scale(pre, "substrate"), progress=progress)

    # bonds between contact spheres (root-root came with the root's own list)
    n_root_bonds = sim.bonds.n_intact()
    sim.create_bonds(pairs=[("substrate", "substrate"), ("root", "substrate")])
    sim.set_fixed("none", ids=root_ids)
    info = {"fill": rep.as_dict(), "root_particles": int(len(root_ids)),
            "root_bonds": n_root_bonds,
            "bonds_total": sim.bonds.n_intact(),
            "substrate_particles": int(np.sum(sim.particles.materials == "substrate")),
            "scale": scale, "extended_mould_height_m": h}
    if settings["remove_cell"]:
        sim.remove_wall("cell")
        sim.add_plane([0, 0, 0], [0, 0, 1], material="steel", name="floor")
    info["build_wall_time_s"] = time.perf_counter() - t0
    counts = _bond_counts(sim)
    info["bonds_by_pair"] = counts
    return sim, info


def _bond_counts(sim: Simulation) -> dict[str, int]:
    b = sim.bonds
    st = sim._state
    mats = np.array(sim.material_names)
    ma = mats[st.material[b.bi]]
    mb = mats[st.material[b.bj]]
    names = ["-".join(sorted((a, c))) for a, c in zip(ma, mb, strict=True)]
    out: dict[str, int] = {}
    for n in names:
        out[n] = out.get(n, 0) + 1
    return out


def plug(preset: str | dict = "broccoli", *, quick: bool = False, seed: int = 0,
         use_cache: bool = True, progress: bool | None = None, **kw) -> tuple[Simulation, dict]:
    """The plug composite, from the specimen cache when it was built before."""
    settings = plug_settings(preset, quick=quick, **kw)
    sim, info, hit = cached("plug", settings, seed, lambda: build_plug(settings, seed, progress),
                            use_cache=use_cache)
    info = dict(info)
    info["from_cache"] = hit
    return sim, info
