"""The records the compiled kernels take: a few named tuples of arrays instead of loose ones.

numba passes a ``collections.namedtuple`` of arrays and scalars to an ``@njit`` function
as one typed argument and resolves ``rec.field`` at compile time, so a record costs
nothing at run time. The kernels unpack the fields they use before their loops (the
loop bodies then read plain arrays, as before). Each record is built by the part of
:class:`plugdem.engine.simulation.Simulation` that owns its arrays:

* :class:`Particles` — ``engine/state.py`` (``ParticleState.as_record()``), per chunk;
* :class:`PairList`, :class:`WallList` — ``engine/pairlists.py``, at each rebuild;
* :class:`Walls` — ``engine/wallset.py``, when the walls are packed;
* :class:`BondArrays` — ``engine/bonds.py`` (``BondSet.as_record()``), per chunk;
* :class:`Options`, :class:`Blocks` — ``Simulation`` (settings, per-chunk scratch).

A kernel takes each field it uses in a statement of its own (``x = P.x``), never
by tuple assignment (``x, v = P.x, P.v``): inside a parallel function numba 0.68 loses
track of an array taken out of a record that way and dropped a store into it as dead
(``roll_s`` of the contact pass, found by comparing runs bit for bit).

Records are immutable: a part that replaces an array (a rebuild, a removal) builds a new
record; the kernels change the arrays' contents in place. The field names of
:class:`PairList`, :class:`WallList` and :class:`Walls` are the names under which a
checkpoint saves them (``lists/<field>``, see ``Simulation.state``), unchanged from the
layout before the records, so checkpoints read and write the same files.

Shapes: N particles, K listed pairs, Q wall slots, P wall primitives, W walls, M bonds,
n_mat materials, G = ⌈N / 64⌉ blocks of the reduction. Units SI.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

#: the particles, in the engine's internal (cell-sorted) order
Particles = namedtuple("Particles", [
    "x",               # (N, 3) float64, m: centres
    "v",               # (N, 3) float64, m/s: velocities
    "w",               # (N, 3) float64, rad/s: angular velocities
    "f",               # (N, 3) float64, N: contact (and bond) force of the last step
    "t",               # (N, 3) float64, N m: contact (and bond) torque of the last step
    "roll_s",          # (N,) float64, N m: Σ μ_r F_ne R_i of the EDEM standard rolling model
    "radius",          # (N,) float64, m
    "mass",            # (N,) float64, kg
    "inv_mass",        # (N,) float64, 1/kg
    "inv_inertia",     # (N,) float64, 1/(kg m²): 1 / (2/5 m R²)
    "material",        # (N,) int32: material index (row of the pair table)
    "flags",           # (N,) uint8: FIX_TRANSLATION | FIX_ROTATION (engine/state.py)
    "fext",            # (N, 3) float64, N: constant external force
    "text",            # (N, 3) float64, N m: constant external torque
    "contact_radius",  # (N,) float64, m: bonding range (a bond may break beyond it)
    "gravity_scale",   # (N,) float64: share of ``mass`` gravity pulls (1 unless the
                       # inertia was scaled: Simulation.scale_inertia)
])

#: the half neighbour list of particle pairs (CSR by owner) and its per-slot state
PairList = namedtuple("PairList", [
    "row_ptr",  # (N + 1,) int64: slots of row i are row_ptr[i]:row_ptr[i + 1]
    "nbr",      # (K,) int32: the other particle j of each slot
    "hist",     # (K, 3) float64, m: tangential spring ξ
    "rhist",    # (K, 3) float64, N m: EPSD rolling spring; shape (0, 3) without EPSD pairs
    "pf",       # (K, 3) float64, N: force of the slot on j (for the reduction)
    "pt",       # (K, 3) float64, N m: torque of the slot on j
    "pr",       # (K,) float64, N m: μ_r F_ne R_j of the slot (EDEM standard rolling)
    "pact",     # (K,) uint8: 1 while the slot holds a load or history (cleared once apart)
    "col_ptr",  # (N + 1,) int64: transpose, slots where j is the second member ...
    "col_k",    # (K,) int32: ... col_k[col_ptr[j]:col_ptr[j + 1]]
    "x_ref",    # (N, 3) float64, m: positions at the rebuild (saved as ``x_ref``)
])

#: the wall slots: per particle (CSR), the wall primitives near it and their state
WallList = namedtuple("WallList", [
    "wrow_ptr",  # (N + 1,) int64
    "wprim",     # (Q,) int32: primitive of each slot
    "whist",     # (Q, 3) float64, m: tangential spring ξ
    "wrhist",    # (Q, 3) float64, N m: EPSD rolling spring; (0, 3) without EPSD pairs
    "wforce",    # (Q, 3) float64, N: load of the slot on its wall
    "wtorque",   # (Q, 3) float64, N m: its torque about the wall's centre
    "sgeom",     # (Q, 8) float64: distance (m), normal, closest point (m), region code
    "sstate",    # (Q,) int8: SLOT_* state of the slot this step (forces.py)
    "wdist0",    # (Q,) float64, m: distance at the rebuild (signed for planes)
])

#: the walls: their primitives (rows of walls.PRIM_WIDTH) and their rigid-body state
Walls = namedtuple("Walls", [
    "prim_types",       # (P,) int32: PRIM_PLANE / PRIM_RECT / PRIM_TRI
    "prim_wall",        # (P,) int32: wall of each primitive
    "prim_feat",        # (P, 6) int64: a triangle's edge and vertex ids (−1: none)
    "prims",            # (P, PRIM_WIDTH) float64: primitives now (m)
    "prims_ref",        # (P, PRIM_WIDTH) float64: primitives in the reference pose (m)
    "wall_prim_start",  # (W + 1,) int64: primitives of wall k
    "wall_mat",         # (W,) int32: material index
    "wall_center",      # (W, 3) float64, m: reference point now
    "wall_center_ref",  # (W, 3) float64, m: reference point in the reference pose
    "wall_rot",         # (W, 3, 3) float64: rotation from the reference pose
    "wall_vel",         # (W, 3) float64, m/s
    "wall_omega",       # (W, 3) float64, rad/s, about wall_center
    "wall_moving",      # (W,) bool: velocity or angular velocity non-zero
    "wall_disp",        # (W,) float64, m: bound on how far a point moved since the rebuild
    "wall_f",           # (W, 3) float64, N: force of the particles on the wall
    "wall_t",           # (W, 3) float64, N m: their torque about wall_center
    "wall_extent",      # (W,) float64, m: farthest primitive point from wall_center
])

#: the bonds, in the order of their pairs' list slots (engine/bonds.py)
BondArrays = namedtuple("BondArrays", [
    "pair_bond",   # (K,) int32: bond of each pair slot, −1 for none
    "spec_table",  # (n_spec, laws.bond.N_BOND_PARAMS) float64: one row per BondSpec
    "spec",        # (M,) int32: row of spec_table of each bond
    "radius",      # (M,) float64, m: disk radius
    "state",       # (M, laws.bond.N_BOND_STATE) float64: loads on the first particle
    "status",      # (M,) int8: 1 intact, 0 broken this chunk, −1 broken and logged
])

#: settings of a run (scalars, and the pair table)
Options = namedtuple("Options", [
    "table",          # (n_mat, n_mat, laws.table.N_PARAMS) float64: the material-pair table
    "gravity",        # (3,) float64, m/s²
    "dt",             # float, s: time step
    "keep_norm",      # bool: ContactOptions.history_rotation == "project_keep_norm"
    "clamp",          # bool: ContactOptions.clamp_normal_force
    "bound_total",    # bool: ContactOptions.friction_bound == "total"
    "roll_limit",     # int flags: laws.edem_standard.LIMIT_REVERSAL | LIMIT_STICK (or LIMIT_NONE)
    "merge_cos",      # float: cos of ContactOptions.mesh_merge_angle_deg
    "skin",           # float, m: Verlet skin
    "lo",             # (3,) float64, m: domain's lower corner
    "hi",             # (3,) float64, m: domain's upper corner
    "max_speed",      # float, m/s: faster stops the run
    "local_damping",  # float: Cundall's α ∈ [0, 1)
])

#: per-block results of the reduction pass (scratch, reused from chunk to chunk)
Blocks = namedtuple("Blocks", [
    "disp",     # (G,) float64, m²: largest squared displacement since the rebuild
    "status",   # (G,) int64: integrate.STATUS_* of the block's first failure, else 0
    "culprit",  # (G,) int64: the particle of that failure, −1 for none
])


def blocks_for(n_particles: int, block: int = 64) -> Blocks:
    """Fresh scratch :class:`Blocks` for ``n_particles`` (blocks of ``block`` particles)."""
    nb = (n_particles + block - 1) // block
    return Blocks(np.zeros(nb), np.zeros(nb, dtype=np.int64), np.zeros(nb, dtype=np.int64))
