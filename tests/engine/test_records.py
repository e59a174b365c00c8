"""The kernels' records (``engine/records.py``) and the checkpoint layout they keep.

The records replaced a dict of arrays under string keys; their fields carry those keys,
so a checkpoint still saves ``lists/<key>`` for each (the layout of files written before
the records, read and written unchanged).
"""

from __future__ import annotations

import numpy as np

from plugdem import Interaction, Material, Simulation
from plugdem.engine.records import PairList, WallList, Walls
from plugdem.geometry.primitives import rectangle_plate

#: the ``lists/`` arrays of a checkpoint, as written before the records
SAVED_LISTS = {
    "row_ptr", "nbr", "hist", "rhist", "pf", "pt", "pr", "pact", "col_ptr", "col_k",
    "wrow_ptr", "wprim", "whist", "wrhist", "wforce", "wtorque", "sgeom", "sstate", "wdist0",
    "prim_types", "prims_ref", "prim_wall", "prim_feat", "wall_prim_start", "wall_mat",
    "wall_center_ref", "wall_center", "wall_rot", "wall_vel", "wall_omega", "wall_moving",
    "wall_disp", "wall_f", "wall_t", "wall_extent", "prims",
}


def _sim():
    glass = Material(name="g", density=2500, youngs_modulus=5e7, poisson=0.25)
    sim = Simulation([glass], {("g", "g"): Interaction(restitution=0.5, static_friction=0.4,
                                                       rolling_friction=0.1)}, threads=1)
    rng = np.random.default_rng(0)
    sim.add_particles(rng.uniform(-2e-3, 2e-3, (20, 3)) + [0, 0, 4e-3], 5e-4, "g")
    sim.add_plane([0, 0, 0], [0, 0, 1], "g", name="floor")
    sim.add_mesh(rectangle_plate((3e-3, 0, 3e-3), (-1, 0, 0), 6e-3, 6e-3), "g", name="side")
    return sim


def test_checkpoint_lists_are_the_records_fields():
    sim = _sim()
    config, arrays = sim.state()
    assert not any(k.startswith("lists/") for k in arrays)  # nothing built yet
    sim.run(steps=5, progress=False)
    config, arrays = sim.state()
    lists = {k.split("/", 1)[1] for k in arrays if k.startswith("lists/")}
    assert lists == SAVED_LISTS
    fields = (set(PairList._fields) - {"x_ref"}) | set(WallList._fields) | set(Walls._fields)
    assert lists == fields
    assert config["has_x_ref"] and "x_ref" in arrays


def test_a_removed_wall_drops_the_wall_slots_but_keeps_the_pair_history():
    sim = _sim()
    sim.run(steps=5, progress=False)
    sim.remove_wall("side")
    _, arrays = sim.state()
    assert "lists/wprim" not in arrays and "lists/hist" in arrays
    restored = Simulation.from_state(*sim.state())
    sim.run(steps=20, progress=False)
    restored.run(steps=20, progress=False)
    assert np.array_equal(sim.particles.positions, restored.particles.positions)
