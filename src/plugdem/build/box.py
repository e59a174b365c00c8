"""A substrate bed in a rectangular box: the demo and the engine benchmark case ``pack``.

The box has a steel floor (z = 0) and four steel side walls, open at the top, as five
analytic planes or — ``walls="mesh"`` — one triangulated open box of ``mesh_triangles``
triangles (for the mesh-cost benchmark).
"""

from __future__ import annotations

import numpy as np

from plugdem.build.insertion import box_height_for, insert_spheres
from plugdem.build.psd import substrate_psd
from plugdem.build.regions import BoxRegion
from plugdem.engine.simulation import Simulation
from plugdem.presets import as_preset, interactions_from, materials_from

#: names of the four side planes of :func:`add_box_planes`: x = lo, x = hi, y = lo, y = hi
BOX_SIDE_NAMES = ("x_lo", "x_hi", "y_lo", "y_hi")


def add_box_planes(sim: Simulation, lo_xy, hi_xy, *, material: str = "steel",
                   floor: str | None = "floor", names=BOX_SIDE_NAMES) -> None:
    """The walls of the box [lo_x, hi_x] × [lo_y, hi_y] (m) as analytic planes facing
    inwards: a floor at z = 0 named ``floor`` (None: none), then the sides x = lo_x,
    x = hi_x, y = lo_y, y = hi_y named ``names``."""
    (x0, y0), (x1, y1) = lo_xy, hi_xy
    if floor is not None:
        sim.add_plane([0, 0, 0], [0, 0, 1], material=material, name=floor)
    sides = (([x0, 0, 0], [1, 0, 0]), ([x1, 0, 0], [-1, 0, 0]),
             ([0, y0, 0], [0, 1, 0]), ([0, y1, 0], [0, -1, 0]))
    for name, (point, normal) in zip(names, sides, strict=True):
        sim.add_plane(point, normal, material=material, name=name)


def add_box_walls(sim: Simulation, side_x: float, side_y: float, top: float, *,
                  walls: str = "planes", mesh_edge: float | None = None,
                  material: str = "steel") -> None:
    """The open-topped box [0, side_x] × [0, side_y] (m): five planes
    (:func:`add_box_planes`), or with ``walls="mesh"`` one triangulated open box
    ``box`` up to z = ``top`` with edges of at most ``mesh_edge`` (m)."""
    if walls == "planes":
        add_box_planes(sim, (0, 0), (side_x, side_y), material=material)
    else:
        from plugdem.geometry.primitives import box

        mesh = box((0.0, 0.0, 0.0), (side_x, side_y, top), open_top=True,
                   max_edge_length=mesh_edge)
        sim.add_mesh(mesh, material=material, name="box")


def box_bed(
    n_particles: int,
    *,
    side_x: float = 0.04,
    side_y: float = 0.04,
    preset: str | dict = "broccoli",
    seed: int = 0,
    dt: float | None = None,
    skin: float | None = None,
    walls: str = "planes",
    mesh_edge: float | None = None,
    insert_solid_fraction: float = 0.28,
    threads: int | None = None,
) -> tuple[Simulation, dict]:
    """A Simulation with ``n_particles`` substrate spheres inserted loosely above the floor.

    Returns (sim, info) with the insertion figures. Settle it with
    :func:`plugdem.build.settle.settle`.
    """
    if n_particles < 1:
        raise ValueError(f"n_particles must be ≥ 1, got {n_particles}")
    if walls not in ("planes", "mesh"):
        raise ValueError(f"walls must be 'planes' or 'mesh', got {walls!r}")
    pre = as_preset(preset)
    rng = np.random.default_rng(seed)
    psd = substrate_psd(pre)
    d = psd.sample(n_particles, rng)
    height = box_height_for(d, ((0.0, 0.0), (side_x, side_y)), insert_solid_fraction)
    # a few spheres fill less than one layer: the region must still fit the largest
    height = max(height, 2.0 * float(d.max()))
    region = BoxRegion((0.0, 0.0, 0.0), (side_x, side_y, height))
    ins = insert_spheres(region, d, rng, strict=True)
    top = float(height) * 1.05 + 0.01
    sim = Simulation(materials_from(pre), interactions_from(pre), dt=dt, skin=skin,
                     domain=((-0.005, -0.005, -0.005), (side_x + 0.005, side_y + 0.005, top)),
                     threads=threads)
    sim.add_particles(ins.positions, ins.radii, material="substrate")
    add_box_walls(sim, side_x, side_y, top, walls=walls, mesh_edge=mesh_edge)
    info = {"insert_height_m": float(height), "insert_solid_fraction": ins.solid_fraction_of_region,
            "realised_mass_fractions": psd.realised_mass_fractions(d).tolist()}
    return sim, info
