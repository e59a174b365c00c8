"""``Simulation``: owns the particle state, walls, neighbour lists and contact history.

Example:
    >>> from plugdem import Material, Interaction, Simulation
    >>> glass = Material(name="glass", density=2500, youngs_modulus=5e9, poisson=0.25)
    >>> sim = Simulation(materials=[glass],
    ...                  interactions={("glass", "glass"): Interaction(restitution=0.5,
    ...                                                                static_friction=0.3)})
    >>> ids = sim.add_particles([[0, 0, 0.01]], [0.001], material="glass")
    >>> sim.add_plane([0, 0, 0], [0, 0, 1], material="glass", name="floor")
    >>> sim.run(duration=0.05)
    >>> round(float(sim.walls["floor"].force[2]), 4)  # the sphere's weight, N
    -0.0001
"""

from __future__ import annotations

import copy
import itertools
import math
import os
import pickle
import sys
import tempfile
import time as _time
import warnings
from collections.abc import Callable, Mapping, Sequence

import numba
import numpy as np

from plugdem.engine import integrate as I
from plugdem.engine import neighbors as NB
from plugdem.engine.bonds import BondSet, spec_row
from plugdem.engine.laws.edem_standard import LIMIT_NONE, LIMIT_REVERSAL, LIMIT_STICK
from plugdem.engine.params import normalise_interactions, pair_key, pair_table
from plugdem.engine.state import FIX_ROTATION, FIX_TRANSLATION, ParticleState, ParticleView
from plugdem.engine.walls import (
    PRIM_TRI,
    PRIM_WIDTH,
    Wall,
    mesh_features,
    plane_primitive,
    rect_primitive,
    triangle_primitives,
)
from plugdem.materials import (
    ROLLING_MODEL_CODES,
    BondSpec,
    ContactOptions,
    Interaction,
    Material,
)


class SimulationError(RuntimeError):
    """A simulation stopped because its state became invalid.

    Attributes: ``step``, ``time``, ``particle_id``, ``cause`` (``nan``, ``escape``,
    ``speed``) and ``checkpoint``: the path of a checkpoint of the last good state (the
    start of the failing chunk, in the format of :meth:`Simulation.save`; restart or
    inspect it with ``Simulation.load(path)``), or None if it could not be written.
    """

    def __init__(self, message, *, step, time, particle_id, cause, checkpoint=None):
        super().__init__(message)
        self.step = step
        self.time = time
        self.particle_id = particle_id
        self.cause = cause
        self.checkpoint = checkpoint


SMALL_SYSTEM = 2000  # particles: below this a simulation with threads=None runs on one thread
#: without a user domain, the domain grows up to this factor × the initial domain's largest
#: side (per side); a particle going further stops the run
MAX_DOMAIN_GROWTH = 1000.0

_CAUSES = {I.STATUS_NAN: "nan", I.STATUS_ESCAPE: "escape", I.STATUS_SPEED: "speed"}

# particle, list and bond arrays the compiled step (or a rebuild) changes in place; the
# others are only ever replaced, so a snapshot keeps references to them
_PARTICLE_INPLACE = ("x", "v", "w", "f", "t", "roll_s")
_LIST_INPLACE = ("hist", "rhist", "pf", "pt", "pr", "pact", "whist", "wrhist", "wforce",
                 "wtorque", "sgeom", "sstate", "wdist0", "prims", "wall_center", "wall_rot",
                 "wall_disp", "wall_f", "wall_t")
_BOND_INPLACE = ("state", "status")
# the simulation's own attributes a chunk may change (kept by a snapshot)
_SIM_STATE = ("step_count", "rebuild_count", "_lists_valid", "_map_to_list", "_x_ref",
              "_blocks", "_lo", "_hi", "removed_ids", "domain_growths")
# the scalar attributes a state (a checkpoint) holds as they are
_STATE_SCALARS = ("_dt_user", "_dt", "_skin_user", "max_speed", "threads", "on_escape",
                  "wall_record_every", "failure_dir", "step_count", "_time0", "rebuild_count",
                  "_prepared", "_lists_valid", "_walls_dirty", "local_damping",
                  "domain_growths", "max_domain_growth")
_INPLACE = tuple([("particles", k) for k in _PARTICLE_INPLACE] + [("lists", k) for k in
                 _LIST_INPLACE] + [("bonds", k) for k in _BOND_INPLACE])
_failure_counter = itertools.count()


class _Snapshot:
    """The state at the start of a chunk, kept so a failure can save its last good state.

    Taken before every chunk of compiled steps. The arrays the steps change in place are
    copied, all float64 ones into one flat buffer and the one-byte ones into another,
    with one ``np.concatenate`` each (buffers reused from chunk to chunk, grown by a
    quarter when too small); everything else — only ever replaced, by rebuilds and
    removals, never changed in place — is kept by reference. The copy is memory
    bandwidth (about 0.05–0.1 of one step's time for thousands of particles), once per
    chunk; the few dozen Python operations around it cost some 20 µs.
    """

    def __init__(self):
        self._fbuf = np.empty(0)
        self._bbuf = np.empty(0, dtype=np.uint8)
        self._data: dict | None = None
        self._src: list = []  # the arrays of the last layout (kept alive: ids stay unique)
        self._ids: tuple = ()
        self._items: list = []
        self._floats: list = []
        self._raw: list = []

    def _layout(self, arrays: list) -> None:
        """Where each array goes in the buffers (redone when an array was replaced)."""
        items, floats, raw = [], [], []
        fo = bo = 0
        for (group, k), a in zip(_INPLACE, arrays, strict=True):
            if a is None or a.size == 0:
                continue
            if a.dtype == np.float64:
                floats.append(a.reshape(-1))
                items.append((group, k, a.shape, a.dtype, 0, fo))
                fo += a.size
            else:
                raw.append(a.reshape(-1).view(np.uint8))
                items.append((group, k, a.shape, a.dtype, 1, bo))
                bo += a.nbytes
        if self._fbuf.shape[0] < fo:
            self._fbuf = np.empty(fo + fo // 4 + 64)
        if self._bbuf.shape[0] < bo:
            self._bbuf = np.empty(bo + bo // 4 + 64, dtype=np.uint8)
        self._fview, self._bview = self._fbuf[:fo], self._bbuf[:bo]
        self._src, self._items, self._floats, self._raw = arrays, items, floats, raw

    def take(self, sim: Simulation) -> None:
        data = sim._capture()
        arrays = [data[g].get(k) for g, k in _INPLACE]
        ids = tuple(map(id, arrays))  # unique: the last layout keeps its arrays alive
        if ids != self._ids:
            self._layout(arrays)
            self._ids = ids
        if self._floats:
            np.concatenate(self._floats, out=self._fview)
        if self._raw:
            np.concatenate(self._raw, out=self._bview)
        self._data = data

    def state(self) -> dict | None:
        """The snapshot as a :meth:`Simulation._capture` (copied arrays as views of the
        buffers: valid until the next ``take``)."""
        if self._data is None:
            return None
        out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in self._data.items()}
        for group, k, shape, dtype, kind, off in self._items:
            if kind == 0:
                out[group][k] = self._fbuf[off:off + int(np.prod(shape))].reshape(shape)
            else:
                n = int(np.prod(shape)) * dtype.itemsize
                out[group][k] = self._bbuf[off:off + n].view(dtype).reshape(shape)
        return out


class Simulation:
    """A DEM simulation of spheres and walls with Hertz-Mindlin (no slip) contacts.

    Args:
        materials: the materials of particles and walls.
        interactions: contact parameters per material pair, ``{(a, b): Interaction}``;
            every pair that can touch needs one.
        gravity: acceleration (m/s²).
        dt: time step (s); ``None`` → 20 % of the Rayleigh time of the smallest
            particle and at most 0.1 of the stiffest bond's period (fixed when the
            simulation first runs; lowered if stiffer bonds are made later). A user Δt
            above 40 % of the Rayleigh time warns; above 100 % it is refused as unstable;
            above the bonds' stability limit 2/ω_max it is refused.
        options: global contact-law switches (:class:`plugdem.ContactOptions`).
        skin: Verlet skin (m); ``None`` → 0.4 × the smallest particle radius.
        domain: ``(lo, hi)`` corners (m). Particles leaving it stop the run (or are
            removed, ``on_escape="remove"``). ``None`` → the bounding box of particles
            and bounded walls at the first run, enlarged by half its size on each side,
            which grows when a particle leaves it (see :meth:`_grow_domain`; no particle
            is removed or stops the run for leaving it, up to ``max_domain_growth`` ×
            its initial largest side).
        max_speed: a particle faster than this (m/s) stops the run as unstable.
        threads: numba threads for this simulation (``None``: all cores, or one for fewer
            than ``SMALL_SYSTEM`` particles, where waking threads costs more than it saves).
        wall_record_every: steps between samples of each wall's history.
        failure_dir: where a checkpoint of the last good state is written when a run
            fails, one file per failure, ``failure-step{N}-{pid}-{k}.npz`` (default: a
            ``plugdem-failures`` folder in the system temp dir).
        bonds: bond parameters per bondable material pair, ``{(a, b): BondSpec}``
            (Hertz-Mindlin with Bonding); bonds are made by :meth:`create_bonds` or
            :meth:`add_bonds`.
        local_damping: Cundall's non-viscous local damping α ∈ [0, 1) for quasi-static
            relaxation (0 = off, the EDEM-parity default; PFC uses 0.7).
    """

    def __init__(
        self,
        materials: Sequence[Material],
        interactions: Mapping[tuple[str, str], Interaction],
        gravity=(0.0, 0.0, -9.81),
        dt: float | None = None,
        options: ContactOptions | None = None,
        skin: float | None = None,
        domain=None,
        max_speed: float = 100.0,
        threads: int | None = None,
        on_escape: str = "error",
        wall_record_every: int = 100,
        failure_dir: str | None = None,
        bonds: Mapping[tuple[str, str], BondSpec] | None = None,
        local_damping: float = 0.0,
    ):
        self.materials = [m if isinstance(m, Material) else Material.model_validate(m)
                          for m in materials]
        if not self.materials:
            raise ValueError("materials: give at least one Material")
        self.material_names = [m.name for m in self.materials]
        self.interactions = normalise_interactions(self.materials, interactions)
        self._table = pair_table(self.materials, self.interactions)
        self.options = options or ContactOptions()
        self.gravity = np.asarray(gravity, dtype=float).reshape(3)
        if dt is not None and not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive time step in seconds, got {dt}")
        self._dt_user = dt
        self._dt: float | None = None
        if skin is not None and not skin > 0:
            raise ValueError(f"skin must be > 0 (m), got {skin}")
        self._skin_user = skin
        self._domain_user = None if domain is None else (
            np.asarray(domain[0], float).reshape(3), np.asarray(domain[1], float).reshape(3))
        if not max_speed > 0:
            raise ValueError(f"max_speed must be > 0 (m/s), got {max_speed}")
        self.max_speed = float(max_speed)
        if on_escape not in ("error", "remove"):
            raise ValueError(f"on_escape must be 'error' or 'remove', got {on_escape!r}")
        self.on_escape = on_escape
        if threads is not None and not (1 <= threads <= numba.config.NUMBA_NUM_THREADS):
            raise ValueError(
                f"threads must be in 1..{numba.config.NUMBA_NUM_THREADS}, got {threads}")
        self.threads = threads
        self.wall_record_every = int(wall_record_every)
        self.failure_dir = failure_dir

        self._state = ParticleState()
        self.particles = ParticleView(self)
        self.walls: dict[str, Wall] = {}
        self._wall_list: list[Wall] = []
        self.step_count = 0
        self._time0 = 0.0
        self.rebuild_count = 0
        self.removed_ids: list[int] = []
        self._lists_valid = False
        self._map_to_list: np.ndarray | None = None  # current slot -> slot of the last list
        self._id_order_cache: np.ndarray | None = None
        self._prepared = False
        self._lists: dict[str, np.ndarray] = {}
        self._walls_dirty = True
        self._next_chunk_steps = 1
        self.bond_specs: dict[tuple[str, str], BondSpec] = {}
        for key, spec in (bonds or {}).items():
            if not (isinstance(key, tuple) and len(key) == 2):
                raise ValueError(f"bonds: keys must be (material, material), got {key!r}")
            for name in key:
                self.material_index(name)
            if not isinstance(spec, BondSpec):
                spec = BondSpec.model_validate(spec)
            self.bond_specs[pair_key(*key)] = spec
        if not 0.0 <= local_damping < 1.0:
            raise ValueError(f"local_damping must be in [0, 1), got {local_damping}")
        self.local_damping = float(local_damping)
        self._bonds = BondSet()
        self._bond_time: float | None = None  # next scheduled bond formation (s)
        self._bond_pairs: list[tuple[str, str]] | None = None
        self._bond_every: float | None = None  # repeated formation interval (s)
        self._bond_until: float | None = None
        self._snapshot = _Snapshot()  # the state at the start of the current chunk
        self.domain_growths = 0  # times the default domain grew to keep a particle
        self.max_domain_growth = MAX_DOMAIN_GROWTH
        self._domain0: np.ndarray | None = None  # size of the initial default domain
        self.rng: np.random.Generator | None = None

    # ------------------------------------------------------------------ building
    def material_index(self, name: str) -> int:
        try:
            return self.material_names.index(name)
        except ValueError:
            raise ValueError(
                f"unknown material {name!r}; known: {self.material_names}") from None

    def add_particles(self, positions, radii, material: str, velocities=None,
                      angular_velocities=None, contact_radii=None, fixed=None) -> np.ndarray:
        """Add spheres; returns their ids.

        Args:
            positions: (n, 3) centres, m.  radii: (n,) or scalar, m.
            material: material name.  velocities, angular_velocities: (n, 3), m/s, rad/s.
            contact_radii: (n,) or scalar ≥ radius (m): the range in which bonds form.
            fixed: None, "translation", "rotation", "all", or an (n,) array of flags; a
                held degree of freedom keeps its current velocity (zero unless set).
        """
        x = np.array(positions, dtype=float, ndmin=2)
        if x.ndim != 2 or x.shape[1] != 3:
            raise ValueError(f"positions must have shape (n, 3), got {np.shape(positions)}")
        n = x.shape[0]
        r = np.broadcast_to(np.asarray(radii, dtype=float), (n,)).copy()
        if not np.all(np.isfinite(x)):
            raise ValueError("positions contain NaN or infinite values")
        if not np.all(r > 0) or not np.all(np.isfinite(r)):
            bad = np.flatnonzero(~(r > 0) | ~np.isfinite(r))[:5]
            raise ValueError(f"radii must be finite and > 0; bad entries {bad.tolist()}: "
                             f"{r[bad].tolist()}")
        mi = self.material_index(material)
        v = self._vec(velocities, n, "velocities")
        w = self._vec(angular_velocities, n, "angular_velocities")
        rc = r.copy() if contact_radii is None else np.broadcast_to(
            np.asarray(contact_radii, dtype=float), (n,)).copy()
        if np.any(rc < r * (1 - 1e-12)):
            raise ValueError("contact_radii must be ≥ radii (the physical radius)")
        flags = self._flags(fixed, n)
        rho = np.full(n, self.materials[mi].density)
        if self._prepared and self._dt is not None:
            self._check_new_particle_dt(r, mi)
        ids = self._state.append(x, r, mi, rho, v, w, rc, flags)
        self._invalidate(appended=n)
        return ids

    @staticmethod
    def _vec(a, n, what):
        if a is None:
            return np.zeros((n, 3))
        out = np.array(np.broadcast_to(np.asarray(a, dtype=float), (n, 3)))
        if not np.all(np.isfinite(out)):
            raise ValueError(f"{what} contain NaN or infinite values")
        return out

    @staticmethod
    def _flags(fixed, n):
        named = {None: 0, "none": 0, "translation": FIX_TRANSLATION, "rotation": FIX_ROTATION,
                 "all": FIX_TRANSLATION | FIX_ROTATION}
        if isinstance(fixed, str) or fixed is None:
            if fixed not in named:
                raise ValueError(f"fixed must be one of {list(named)[1:]} or flags, got {fixed!r}")
            return np.full(n, named[fixed], dtype=np.uint8)
        return np.broadcast_to(np.asarray(fixed, dtype=np.uint8), (n,)).copy()

    def _invalidate(self, appended: int = 0) -> None:
        """Mark the lists stale; keep the map from current slots to the last list's slots."""
        if "row_ptr" in self._lists:
            n_old = len(self._state) - appended
            prev = self._map_to_list if self._map_to_list is not None else np.arange(
                n_old, dtype=np.int64)
            self._map_to_list = np.concatenate([prev[:n_old], np.full(appended, -1, np.int64)])
        self._lists_valid = False
        self._id_order_cache = None

    def add_plane(self, point, normal, material: str, name: str | None = None) -> Wall:
        """An infinite plane; particles live on the side its normal points to."""
        pt, row = plane_primitive(point, normal)
        return self._add_wall(name, material, "plane", [pt], [row], center=row[0:3])

    def add_rectangle(self, center, normal, width: float, length: float, material: str,
                      u_direction=None, name: str | None = None) -> Wall:
        """A bounded rectangular plate (two-sided), ``width`` along ``u_direction``."""
        n = np.asarray(normal, dtype=float)
        if u_direction is None:
            trial = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 * np.linalg.norm(n) else np.array(
                [0, 1.0, 0])
            u_direction = trial
        pt, row = rect_primitive(center, normal, u_direction, 0.5 * width, 0.5 * length)
        return self._add_wall(name, material, "rectangle", [pt], [row], center=row[0:3])

    def add_mesh(self, mesh, material: str, name: str | None = None, center=None) -> Wall:
        """A triangle-mesh wall (``TriangleMesh`` or an object with vertices and faces)."""
        verts = np.asarray(mesh.vertices, dtype=float)
        faces = np.asarray(mesh.faces, dtype=np.int64)
        rows = triangle_primitives(verts, faces)
        c = verts.mean(axis=0) if center is None else np.asarray(center, float)
        wall = self._add_wall(name, material, "mesh", [PRIM_TRI] * len(rows), rows, center=c)
        wall.mesh_vertices_ref = verts.copy()
        wall.mesh_faces = faces.copy()
        return wall

    def set_motion(self, wall: str, motion) -> None:
        """Attach a motion (``plugdem.engine.motion``) to a wall; ``None`` stops it."""
        if wall not in self.walls:
            raise ValueError(f"unknown wall {wall!r}; walls: {list(self.walls)}")
        w = self.walls[wall]
        w.motion = motion
        w._motion_applied = None  # updated at the start of the next run, then every `every`
        if motion is None:
            w.velocity = np.zeros(3)
            w.angular_velocity = np.zeros(3)
            if "wall_center" in self._lists:
                self._sync_walls_to_arrays()

    def remove_wall(self, name: str) -> None:
        """Take a wall out of the simulation (e.g. lift away a mould)."""
        if name not in self.walls:
            raise ValueError(f"unknown wall {name!r}; walls: {list(self.walls)}")
        wall = self.walls.pop(name)
        self._wall_list.remove(wall)
        self._walls_dirty = True
        # wall-slot history refers to primitive indices that shift: drop it with the list
        for key in ("wrow_ptr", "wprim", "whist", "wrhist"):
            self._lists.pop(key, None)
        self._invalidate()

    def _add_wall(self, name, material, kind, types, rows, center) -> Wall:
        self.material_index(material)
        if name is None:
            name = f"{kind}{len(self._wall_list)}"
        if name in self.walls:
            raise ValueError(f"a wall named {name!r} exists already")
        wall = Wall(name, material, kind, types, np.asarray(rows), center)
        self.walls[name] = wall
        self._wall_list.append(wall)
        self._walls_dirty = True
        self._invalidate()
        return wall

    def set_interaction(self, pair: tuple[str, str], interaction: Interaction) -> None:
        """Replace the contact parameters of a material pair (e.g. after loading a cached
        specimen, to run a test with the parameters under calibration)."""
        new = dict(self.interactions)
        new[pair_key(*pair)] = interaction
        self.interactions = normalise_interactions(self.materials, new)
        uses_epsd = self._uses_model("epsd")
        self._table = pair_table(self.materials, self.interactions)
        if self._uses_model("epsd") != uses_epsd:
            self._invalidate()

    def set_bond_spec(self, pair: tuple[str, str], spec: BondSpec) -> None:
        """Parameters for bonds created from now on between this material pair."""
        for name in pair:
            self.material_index(name)
        self.bond_specs[pair_key(*pair)] = spec

    # ------------------------------------------------------------------ bonds
    @property
    def bonds(self) -> BondSet:
        """The bonds: ``n_intact()``, ``breaks`` (log of failures), ``history()``
        (counts over time), and ``loads()`` for forces and stresses now."""
        return self._bonds

    def bond_loads(self) -> dict[str, np.ndarray]:
        """Intact bonds now: particle ids, disk radius (m), normal force (N, tension > 0),
        shear force, twisting and bending moments (N, N·m), σ_max and τ_max (Pa)."""
        return self._bonds.loads(self._state.x, self._state.ids)

    def create_bonds(self, at_time: float | None = None,
                     pairs: list[tuple[str, str]] | None = None, *,
                     every: float | None = None, until: float | None = None) -> int:
        """Bond every pair of bondable materials whose contact spheres overlap.

        ``pairs`` restricts this to some material pairs, e.g. ``[("substrate",
        "substrate"), ("root", "substrate")]`` when the root has its own bond list.

        Now (``at_time=None`` and no ``every``; returns the number of bonds made) or when
        the simulated time reaches ``at_time`` (s; returns 0 now) — EDEM's bond
        formation time. With ``every`` (s) the formation repeats at that interval from
        ``at_time`` (default: now) until ``until`` (s, default: for ever): a material
        that **bonds as it flows and settles**, each new contact bonded within ``every``
        of its making. A pair bonds at most once, ever: a broken bond never re-forms.
        Bonds start stress-free whether the pair overlaps or has a gap. A scheduled
        formation replaces the one before; ``stop_bond_formation()`` cancels it.
        """
        if not self.bond_specs:
            raise ValueError("create_bonds: no BondSpec given (Simulation(bonds=...))")
        if every is not None and not every > 0:
            raise ValueError(f"create_bonds: every must be > 0 s, got {every}")
        if until is not None and every is None:
            raise ValueError("create_bonds: until needs every (a repeated formation)")
        if at_time is None and every is not None:
            at_time = self.time
        if at_time is not None:
            if at_time < self.time - 1e-12:
                raise ValueError(f"create_bonds: at_time={at_time} s is in the past "
                                 f"(time is {self.time} s)")
            if until is not None and until < at_time:
                raise ValueError(f"create_bonds: until={until} s is before at_time="
                                 f"{at_time} s")
            self._bond_time = float(at_time)
            self._bond_pairs = None if pairs is None else [tuple(p) for p in pairs]
            self._bond_every = None if every is None else float(every)
            self._bond_until = None if until is None else float(until)
            return 0
        return self._form_bonds(pairs)

    def stop_bond_formation(self) -> None:
        """Cancel a scheduled (or repeating) bond formation; existing bonds stay."""
        self._bond_time = None
        self._bond_every = None
        self._bond_until = None

    def _form_bonds(self, pairs) -> int:
        from scipy.spatial import cKDTree

        st = self._state
        if len(st) < 2:
            return 0
        rc = st.contact_radius
        tree = cKDTree(st.x)
        cand = tree.query_pairs(2.0 * float(rc.max()), output_type="ndarray")
        if len(cand) == 0:
            return 0
        a, b = cand[:, 0], cand[:, 1]
        dist = np.linalg.norm(st.x[a] - st.x[b], axis=1)
        close = dist < rc[a] + rc[b]
        a, b = a[close], b[close]
        if pairs is not None:
            want = {pair_key(*p) for p in pairs}
            names = self.material_names
            ok = np.array([pair_key(names[st.material[i]], names[st.material[j]]) in want
                           for i, j in zip(a, b, strict=True)], dtype=bool)
            a, b = a[ok], b[ok]
        return self._bond_slots(a, b)

    def add_bonds(self, id_pairs, spec: BondSpec | None = None) -> int:
        """Bond explicit pairs of particle ids (e.g. a root skeleton's own bonds), with
        ``spec`` or else the pair's material BondSpec. Returns the number made."""
        pairs = np.asarray(id_pairs, dtype=np.int64).reshape(-1, 2)
        a = self._slots(pairs[:, 0])
        b = self._slots(pairs[:, 1])
        if np.any(a == b):
            raise ValueError("add_bonds: a particle cannot be bonded to itself")
        return self._bond_slots(a, b, spec)

    def _bond_slots(self, a, b, spec: BondSpec | None = None) -> int:
        st = self._state
        rows, keep = [], []
        for k, (i, j) in enumerate(zip(a, b, strict=True)):
            sp = spec
            if sp is None:
                sp = self.bond_specs.get(pair_key(self.material_names[st.material[i]],
                                                  self.material_names[st.material[j]]))
            if sp is None:
                continue
            rows.append(spec_row(sp, st.radius[i], st.radius[j]))
            keep.append(k)
        if not keep:
            return 0
        keep = np.asarray(keep)
        made = self._bonds.add(a[keep], b[keep], st.ids[a[keep]], st.ids[b[keep]],
                               np.asarray(rows))
        if made:
            self._check_bond_dt()
            self._invalidate()
        return made

    def _check_bond_dt(self) -> None:
        """Δt against the bonds' stability (after bonds were made).

        ``dt=None``: nothing to refuse — Δt is at most 0.1 of the stiffest bond's period
        (:meth:`_auto_dt`); if it was fixed already (the simulation has run), it is
        lowered to that guideline now, the clock running on continuously. A user Δt
        above the limit 2/ω_max is refused, above the guideline warned about.
        """
        st = self._state
        guide, limit = self._bonds.stable_dt(st.mass, 1.0 / st.inv_inertia)
        if self._dt_user is None:
            if self._dt is not None and self._dt > guide:
                self._set_dt(guide)
            return
        dt = float(self._dt_user)
        if dt > limit:
            raise ValueError(
                f"bonds: dt={dt:.3e} s exceeds the stability limit 2/ω_max={limit:.3e} s of the "
                f"stiffest bond; use dt ≤ {guide:.3e} s (0.1 of its period)")
        if dt > guide:
            warnings.warn(f"bonds: dt={dt:.3e} s is above 0.1 of the stiffest bond's period "
                          f"({guide:.3e} s)", stacklevel=3)

    # ------------------------------------------------------------------ set state
    def _slots(self, ids):
        if ids is None:
            return self._id_order()
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        pos = np.searchsorted(self._state.ids[self._id_order()], ids)
        order = self._id_order()
        ok = (pos < len(order)) & (self._state.ids[order[np.minimum(pos, len(order) - 1)]] == ids)
        if not np.all(ok):
            raise ValueError(f"unknown particle ids {ids[~ok][:5].tolist()}")
        return order[pos]

    def set_velocities(self, velocities, ids=None) -> None:
        s = self._slots(ids)
        self._state.v[s] = self._vec(velocities, len(s), "velocities")

    def set_angular_velocities(self, omegas, ids=None) -> None:
        s = self._slots(ids)
        self._state.w[s] = self._vec(omegas, len(s), "angular_velocities")

    def set_positions(self, positions, ids=None) -> None:
        s = self._slots(ids)
        self._state.x[s] = self._vec(positions, len(s), "positions")
        self._invalidate()

    def set_external_forces(self, forces, ids=None, torques=None) -> None:
        """Constant external force (N) and torque (N·m) on particles, added every step."""
        s = self._slots(ids)
        self._state.fext[s] = self._vec(forces, len(s), "forces")
        if torques is not None:
            self._state.text[s] = self._vec(torques, len(s), "torques")

    def set_fixed(self, fixed, ids=None) -> None:
        s = self._slots(ids)
        self._state.flags[s] = self._flags(fixed, len(s))

    def remove_particles(self, ids) -> None:
        s = self._slots(ids)
        keep = np.ones(len(self._state), dtype=bool)
        keep[s] = False
        self.removed_ids.extend(self._state.ids[s].tolist())
        self._keep(keep)

    def _keep(self, keep):
        idx = np.flatnonzero(keep)
        if "row_ptr" in self._lists:
            prev = self._map_to_list if self._map_to_list is not None else np.arange(
                len(self._state), dtype=np.int64)
            self._map_to_list = prev[idx]
        self._take_slots(idx)
        self._lists_valid = False
        self._id_order_cache = None

    def _take_slots(self, idx: np.ndarray) -> None:
        """Reorder/subset the particle slots; bonds follow their particles."""
        new_of_old = np.full(len(self._state), -1, dtype=np.int64)
        new_of_old[idx] = np.arange(len(idx))
        self._state.take(idx)
        self._bonds.remap(new_of_old)

    def _id_order(self) -> np.ndarray:
        if self._id_order_cache is None:
            self._id_order_cache = np.argsort(self._state.ids, kind="stable")
        return self._id_order_cache

    # ------------------------------------------------------------------ time step
    def rayleigh_time(self) -> float:
        """Smallest Rayleigh time T_R over the particles present (s)."""
        st = self._state
        if len(st) == 0:
            raise ValueError("rayleigh_time: no particles yet")
        best = math.inf
        for mi in np.unique(st.material):
            mat = self.materials[int(mi)]
            rmin = float(st.radius[st.material == mi].min())
            best = min(best, I.rayleigh_time(rmin, mat.density, mat.G, mat.poisson))
        return best

    @property
    def dt(self) -> float:
        """The time step (s)."""
        if self._dt is not None:
            return self._dt
        if self._dt_user is not None:
            return float(self._dt_user)
        return self._auto_dt()

    def _auto_dt(self) -> float:
        """The ``dt=None`` time step: 0.2 T_R, and at most 0.1 of the stiffest bond's
        period when bonds exist."""
        dt = 0.2 * self.rayleigh_time()
        if len(self._bonds):
            st = self._state
            dt = min(dt, self._bonds.stable_dt(st.mass, 1.0 / st.inv_inertia)[0])
        return dt

    def _set_dt(self, dt: float) -> None:
        """Change the fixed Δt keeping the simulated time: ``time`` stays where it is and
        advances by the new Δt per step from here on."""
        now = self.time
        self._dt = float(dt)
        self._time0 = now - self.step_count * self._dt

    def _fix_dt(self) -> None:
        tr = self.rayleigh_time()
        if self._dt_user is None:
            self._dt = self._auto_dt()
            return
        ratio = self._dt_user / tr
        if ratio > 1.0:
            raise ValueError(
                f"dt={self._dt_user:.3e} s is {ratio:.0%} of the Rayleigh time "
                f"T_R={tr:.3e} s of the smallest particle: unstable. Use dt ≤ 0.4 T_R "
                f"({0.4 * tr:.3e} s), or dt=None for 0.2 T_R")
        if ratio > 0.4:
            warnings.warn(
                f"dt={self._dt_user:.3e} s is {ratio:.0%} of the Rayleigh time "
                f"({tr:.3e} s); EDEM's stable range is 10–40 %", stacklevel=3)
        self._dt = float(self._dt_user)

    def _check_new_particle_dt(self, radii, mi) -> None:
        mat = self.materials[mi]
        tr = I.rayleigh_time(float(radii.min()), mat.density, mat.G, mat.poisson)
        if self._dt > tr:
            raise ValueError(
                f"new particles of radius {radii.min():.3e} m have a Rayleigh time "
                f"{tr:.3e} s below the running dt={self._dt:.3e} s: unstable")

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return self._time0 + self.step_count * (self._dt or 0.0)

    # ------------------------------------------------------------------ preparation
    def _prepare(self) -> None:
        st = self._state
        if len(st) == 0:
            if not self._prepared:
                raise ValueError("the simulation has no particles; call add_particles first")
            return
        if self._dt is None:
            self._fix_dt()
        used = set(np.unique(st.material).tolist())
        for a in used:
            for b in used:
                self._require_pair(a, b)
            for wall in self._wall_list:
                self._require_pair(a, self.material_index(wall.material))
        if self._walls_dirty:
            self._pack_walls()
        if not self._prepared:
            self._skin = (float(self._skin_user) if self._skin_user
                          else 0.4 * float(st.radius.min()))
            self._set_domain()
            self._prepared = True
        if not self._lists_valid:
            self._rebuild()

    def _require_pair(self, a, b):
        if np.isnan(self._table[a, b, 0]):
            raise ValueError(
                f"no Interaction given for materials ({self.material_names[a]!r}, "
                f"{self.material_names[b]!r}), which can touch")

    def _set_domain(self) -> None:
        if self._domain_user is not None:
            lo, hi = self._domain_user
            if np.any(hi <= lo):
                raise ValueError(f"domain: hi must exceed lo, got lo={lo}, hi={hi}")
            self._lo, self._hi = lo.copy(), hi.copy()
            return
        st = self._state
        pts = [st.x - st.radius[:, None], st.x + st.radius[:, None]]
        for wall in self._wall_list:
            if wall.kind != "plane":
                g = wall.current_primitives()
                pts.append(g[:, 0:3])
                if wall.kind == "mesh":
                    pts.append(g[:, 3:6])
                    pts.append(g[:, 6:9])
                else:
                    for su in (-1, 1):
                        for sv in (-1, 1):
                            pts.append(g[:, 0:3] + su * g[:, 12:13] * g[:, 6:9]
                                       + sv * g[:, 13:14] * g[:, 9:12])
        allp = np.concatenate(pts)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        size = np.maximum(hi - lo, 4 * float(st.radius.max()))
        self._lo = lo - 0.5 * size
        self._hi = hi + 0.5 * size
        self._domain0 = self._hi - self._lo

    def _grow_domain(self, culprit: int) -> None:
        """Enlarge the default domain (no user domain) to hold a particle that left it.

        On each side some particle crossed, the new bound lies beyond the outermost
        particle by half the domain's current size along that axis (so the size at
        least 1.5-folds where it grows and a steady drift needs few growths); the other
        sides stay. The neighbour lists are rebuilt over the new box before the next
        step. A side longer than ``max_domain_growth`` × the initial domain's largest
        side stops the run (``SimulationError``, cause ``escape``), so a runaway
        particle cannot grow it for ever; NaN and runaway speeds are caught before
        (causes ``nan``, ``speed``). The cell grid spans the whole domain (its cell
        count capped), so a domain grown far beyond a dense region makes rebuilds of
        that region slower.
        """
        st = self._state
        lo_p = (st.x - st.radius[:, None]).min(axis=0)
        hi_p = (st.x + st.radius[:, None]).max(axis=0)
        size = self._hi - self._lo
        out_lo = st.x.min(axis=0) < self._lo
        out_hi = st.x.max(axis=0) > self._hi
        lo = np.where(out_lo, lo_p - 0.5 * size, self._lo)
        hi = np.where(out_hi, hi_p + 0.5 * size, self._hi)
        d0 = self._domain0 if self._domain0 is not None else size
        cap = self.max_domain_growth * float(np.max(d0))
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
                and np.all(hi - lo <= cap)):
            self._fail(I.STATUS_ESCAPE, culprit, why=(
                f"it left the domain lo={self._lo.tolist()} hi={self._hi.tolist()}, and "
                f"keeping it would grow the domain beyond {self.max_domain_growth:g} × "
                f"its initial largest side ({cap:.6g} m, sim.max_domain_growth): a "
                f"runaway particle? Give Simulation(domain=...) to bound the run"))
        self._lo, self._hi = lo, hi
        self.domain_growths += 1
        self._lists_valid = False

    def _pack_walls(self) -> None:
        walls = self._wall_list
        nw = len(walls)
        types, refs, owner, start, feats = [], [], [], [0], []
        n_edges = n_verts = 0
        for k, wall in enumerate(walls):
            f = np.full((len(wall.prim_types), 6), -1, dtype=np.int64)
            if wall.kind == "mesh":
                f = mesh_features(wall.mesh_faces)
                f[:, 0:3] += n_edges
                f[:, 3:6] += n_verts
                n_edges = int(f[:, 0:3].max()) + 1
                n_verts = int(f[:, 3:6].max()) + 1
            feats.append(f)
            types.append(wall.prim_types)
            refs.append(wall.prim_ref)
            owner.append(np.full(len(wall.prim_types), k, dtype=np.int32))
            start.append(start[-1] + len(wall.prim_types))
        L = self._lists
        L["prim_types"] = np.concatenate(types).astype(np.int32) if nw else np.zeros(0, np.int32)
        L["prims_ref"] = np.ascontiguousarray(np.concatenate(refs)) if nw else np.zeros(
            (0, PRIM_WIDTH))
        L["prim_wall"] = np.concatenate(owner) if nw else np.zeros(0, np.int32)
        L["prim_feat"] = np.concatenate(feats) if nw else np.zeros((0, 6), np.int64)
        L["wall_prim_start"] = np.asarray(start, dtype=np.int64)
        L["wall_mat"] = np.array([self.material_index(w.material) for w in walls], dtype=np.int32)
        L["wall_center_ref"] = np.array([w.center_ref for w in walls]).reshape(nw, 3)
        L["wall_center"] = np.array([w.center for w in walls]).reshape(nw, 3)
        L["wall_rot"] = np.array([w.rotation for w in walls]).reshape(nw, 3, 3)
        L["wall_vel"] = np.array([w.velocity for w in walls]).reshape(nw, 3)
        L["wall_omega"] = np.array([w.angular_velocity for w in walls]).reshape(nw, 3)
        L["wall_moving"] = np.zeros(nw, dtype=np.bool_)
        L["wall_disp"] = np.zeros(nw)
        L["wall_f"] = np.zeros((nw, 3))
        L["wall_t"] = np.zeros((nw, 3))
        ext = []
        for w in walls:
            g = w.prim_ref
            if w.kind == "plane":
                ext.append(0.0)
            else:
                pts = np.concatenate([g[:, 0:3], g[:, 3:6], g[:, 6:9]]) if w.kind == "mesh" \
                    else g[:, 0:3]
                e = float(np.linalg.norm(pts - w.center_ref, axis=1).max())
                if w.kind == "rectangle":
                    e += float(np.hypot(g[:, 12], g[:, 13]).max())
                ext.append(e)
        L["wall_extent"] = np.asarray(ext, dtype=float)
        L["prims"] = L["prims_ref"].copy()
        self._sync_walls_to_arrays()
        self._walls_dirty = False

    def _sync_walls_to_arrays(self) -> None:
        """Push the Python-side wall poses and velocities into the kernel arrays."""
        L = self._lists
        for k, w in enumerate(self._wall_list):
            L["wall_center"][k] = w.center
            L["wall_center_ref"][k] = w.center_ref
            L["wall_rot"][k] = w.rotation
            L["wall_vel"][k] = w.velocity
            L["wall_omega"][k] = w.angular_velocity
            L["wall_moving"][k] = bool(np.any(w.velocity != 0) or np.any(w.angular_velocity != 0))
            I.update_primitives(k, L["wall_center"], L["wall_center_ref"], L["wall_rot"],
                                L["wall_prim_start"], L["prim_types"], L["prims_ref"], L["prims"])

    def _sync_walls_from_arrays(self) -> None:
        L = self._lists
        for k, w in enumerate(self._wall_list):
            w.center = L["wall_center"][k].copy()
            w.rotation = L["wall_rot"][k].copy()
            w.force = L["wall_f"][k].copy()
            w.torque = L["wall_t"][k].copy()

    # ------------------------------------------------------------------ neighbour lists
    def _rebuild(self) -> None:
        st = self._state
        L = self._lists
        n = len(st)
        # cells of about a typical contact distance; big particles search further
        r_typ = float(np.median(st.radius))
        grid = NB.GridSpec(self._lo, self._hi, 2.0 * r_typ + self._skin, max(8 * n, 4096))
        cells = NB.cell_indices(st.x, grid.lo, grid.inv_cell, grid.dims)
        order = np.argsort(cells, kind="stable")
        # slot map into the previous list (for history carry-over)
        if self._map_to_list is not None:
            prev_map = self._map_to_list
        elif "row_ptr" in L:
            prev_map = np.arange(n, dtype=np.int64)
        else:
            prev_map = np.full(n, -1, dtype=np.int64)
        perm = prev_map[order].astype(np.int64)
        self._take_slots(order)
        sorted_cells = cells[order]
        start = NB.cell_starts(sorted_cells, grid.n_cells)
        row_ptr, nbr = NB.build_half_list(st.x, st.radius, sorted_cells, start, grid.dims,
                                          self._skin, grid.inv_cell)
        # every bonded pair is listed (bonds are evaluated with their pair)
        row_ptr, nbr = self._bonds.index_into_list(n, row_ptr, nbr)
        use_rhist = self._uses_model("epsd")
        hist = np.zeros((len(nbr), 3))
        rhist = np.zeros((len(nbr), 3) if use_rhist else (0, 3))
        if "row_ptr" in L:
            NB.carry_pair_history(row_ptr, nbr, perm, L["row_ptr"], L["nbr"], L["hist"], hist)
            if use_rhist and L["rhist"].shape[0] == L["hist"].shape[0]:
                NB.carry_pair_history(row_ptr, nbr, perm, L["row_ptr"], L["nbr"], L["rhist"],
                                      rhist)
        col_ptr, col_k = NB.transpose_list(row_ptr, nbr, n)
        L.update(row_ptr=row_ptr, nbr=nbr, hist=hist, rhist=rhist, col_ptr=col_ptr, col_k=col_k,
                 pf=np.zeros((len(nbr), 3)), pt=np.zeros((len(nbr), 3)), pr=np.zeros(len(nbr)),
                 pact=np.ones(len(nbr), dtype=np.uint8))  # 1: clear on the first step
        # wall slots
        wrow_ptr, wprim, wdist0 = NB.build_wall_list(st.x, st.radius, self._skin, L["prim_types"],
                                             L["prims"], sorted_cells, grid)
        whist = np.zeros((len(wprim), 3))
        wrhist = np.zeros((len(wprim), 3) if use_rhist else (0, 3))
        if "wrow_ptr" in L and len(wprim):
            NB.carry_wall_history(wrow_ptr, wprim, perm, L["wrow_ptr"], L["wprim"], L["whist"],
                                  whist)
            if use_rhist and L["wrhist"].shape[0] == L["whist"].shape[0]:
                NB.carry_wall_history(wrow_ptr, wprim, perm, L["wrow_ptr"], L["wprim"],
                                      L["wrhist"], wrhist)
        L.update(wrow_ptr=wrow_ptr, wprim=wprim, wdist0=wdist0, whist=whist, wrhist=wrhist,
                 wforce=np.zeros((len(wprim), 3)), wtorque=np.zeros((len(wprim), 3)),
                 sgeom=np.zeros((len(wprim), 8)), sstate=np.zeros(len(wprim), dtype=np.int8))
        L["wall_disp"][:] = 0.0
        self._x_ref = st.x.copy()
        nb = (n + I.BLOCK - 1) // I.BLOCK
        self._blocks = (np.zeros(nb), np.zeros(nb, dtype=np.int64), np.zeros(nb, dtype=np.int64))
        self._map_to_list = None
        self._lists_valid = True
        self._id_order_cache = None
        self.rebuild_count += 1

    def _rolling_limit_mode(self) -> int:
        """The ``limit`` mode of :func:`plugdem.engine.laws.edem_standard.rolling_torque`
        that the options ask for."""
        opt = self.options
        return ((LIMIT_REVERSAL if opt.rolling_limit_reversal else LIMIT_NONE)
                | (LIMIT_STICK if opt.rolling_stick else LIMIT_NONE))

    def _uses_model(self, name: str) -> bool:
        code = ROLLING_MODEL_CODES[name]
        col = self._table[:, :, 5]
        return bool(np.any(col[~np.isnan(col)] == code))

    # ------------------------------------------------------------------ running
    def run(self, duration: float | None = None, steps: int | None = None,
            callback: Callable | None = None, every: int | None = None,
            progress: bool | None = None, until: Callable | None = None,
            check_every: int = 100, vtk=None, vtk_every: int | None = None) -> int:
        """Advance the simulation by ``duration`` seconds or ``steps`` steps.

        Args:
            callback: ``fn(sim)`` called every ``every`` steps (and at the end).
            progress: show a progress bar (default: when stderr is a terminal).
            until: ``fn(sim) -> bool`` checked every ``check_every`` steps; the run stops
                early when it returns True.
            vtk: a ``plugdem.io.vtk.VTKSeries`` (or a folder name) to write a frame into
                every ``vtk_every`` steps (default: 20 frames over the run), and at the end.

        The steps run in chunks of compiled steps cut at the multiples of ``every``,
        ``check_every``, ``vtk_every``, each motion's ``every`` and
        ``wall_record_every``; the results do not depend on the cuts (wall motions are
        updated at their own multiples only, see :meth:`_update_motions`), so a run
        split into several calls, or restarted from a checkpoint, is bit for bit the
        same.

        Returns the number of steps taken.
        """
        self._prepare()
        self._sync_walls_to_arrays()  # velocities set from Python since the last run
        dt = self._dt
        if (duration is None) == (steps is None):
            raise ValueError("run: give exactly one of duration (s) or steps")
        t_end = None
        if steps is None:
            if not duration >= 0:
                raise ValueError(f"run: duration must be ≥ 0 s, got {duration}")
            steps = int(round(duration / dt))
            t_end = self.time + duration
        if steps < 0:
            raise ValueError(f"run: steps must be ≥ 0, got {steps}")
        if every is not None and every < 1:
            raise ValueError(f"run: every must be ≥ 1 step, got {every}")
        if progress is None:
            progress = sys.stderr.isatty() and steps * max(len(self._state), 1) > 5e7
        if vtk is not None:
            if isinstance(vtk, str | os.PathLike):
                from plugdem.io.vtk import VTKSeries

                vtk = VTKSeries(vtk, "plugdem")
            vtk_every = vtk_every or max(1, steps // 20)
            if self.step_count == 0 or not vtk.frames("particles"):
                self.write_vtk(vtk)
        bar = _Progress(steps, enabled=progress)
        done = 0
        try:
            while done < steps:
                chunk = steps - done
                for period in (every, check_every if until else None, vtk_every if vtk else None,
                               *self._motion_periods(), self.wall_record_every, 2000):
                    if period:
                        chunk = min(chunk, period - (self.step_count % period))
                if self._bond_time is not None:
                    due = int(math.ceil((self._bond_time - self._time0) / dt - 1e-9)) \
                        - self.step_count
                    if due <= 0:
                        nxt = None
                        if self._bond_every is not None:
                            # at least one step on: an interval below Δt forms once a step
                            nxt = max(self._bond_time + self._bond_every, self.time + 0.5 * dt)
                            if self._bond_until is not None and nxt > self._bond_until + 1e-12:
                                nxt = None
                        self._bond_time = nxt
                        self._form_bonds(self._bond_pairs)
                        self._prepare()
                        if self._dt != dt:  # dt=None, lowered for stiff bonds
                            dt = self._dt
                            if t_end is not None:
                                steps = done + max(0, int(round((t_end - self.time) / dt)))
                        continue
                    else:
                        chunk = min(chunk, due)
                self._update_motions()
                k = self._advance(chunk)
                done += k
                bar.update(k)
                sc = self.step_count
                if self.wall_record_every and sc % self.wall_record_every == 0:
                    for wall in self._wall_list:
                        wall._record(self.time)
                    if self._bonds.created:
                        self._bonds.record(self.time)
                if callback is not None and every and sc % every == 0:
                    callback(self)
                if vtk is not None and sc % vtk_every == 0:
                    self.write_vtk(vtk)
                if until is not None and sc % check_every == 0 and until(self):
                    break
        finally:
            bar.close()
        return done

    def step(self, n: int = 1) -> None:
        """Advance exactly ``n`` steps."""
        self.run(steps=n, progress=False)

    def _motion_periods(self) -> list[int]:
        """Update period (steps) of every attached motion: chunks end at their multiples."""
        return [max(1, int(w.motion.every)) for w in self._wall_list if w.motion is not None]

    def _update_motions(self) -> None:
        """Update the wall motions due at this step count (and none other).

        A motion is updated at every step count that is a multiple of its ``every`` and,
        once, at the first chunk after it was attached (so a motion set between runs acts
        at once). Each update sets the wall's V and Ω for the interval up to the motion's
        next update; profiles are sampled at that interval's middle
        (``Motion._mid_time`` reads its length from ``_next_chunk_steps``). Updates thus
        depend on the step count only, never on how the run is cut into chunks by
        ``run()`` calls, callbacks, VTK frames, ``until`` checks or checkpoints; the
        step of each wall's last update is part of the checkpoint.
        """
        sc = self.step_count
        changed = False
        for wall in self._wall_list:
            motion = wall.motion
            if motion is None:
                continue
            every = max(1, int(motion.every))
            fresh = wall._motion_applied is not motion
            if not fresh and (sc % every != 0 or wall._motion_step == sc):
                continue
            self._next_chunk_steps = every - sc % every
            motion.apply(wall, self)
            wall._motion_applied = motion
            wall._motion_step = sc
            changed = True
        if changed:
            self._sync_walls_to_arrays()

    def _advance(self, n_steps: int) -> int:
        """Run up to n_steps compiled steps, handling rebuilds and failures."""
        if self.threads is not None:
            numba.set_num_threads(self.threads)
        else:
            # below a few thousand particles the cost of waking threads for every parallel
            # region exceeds the work shared (results are thread-count independent)
            numba.set_num_threads(1 if len(self._state) < SMALL_SYSTEM else
                                  numba.config.NUMBA_NUM_THREADS)
        if len(self._state):
            self._snapshot.take(self)
        done = 0
        while done < n_steps:
            if len(self._state) == 0:
                L = self._lists
                I.advance_walls_only(n_steps - done, L["wall_center"], L["wall_center_ref"],
                                     L["wall_rot"], L["wall_vel"], L["wall_omega"],
                                     L["wall_moving"], L["wall_prim_start"], L["wall_extent"],
                                     L["wall_disp"], L["prim_types"], L["prims_ref"],
                                     L["prims"], self._dt)
                L["wall_f"][:] = 0.0
                L["wall_t"][:] = 0.0
                self.step_count += n_steps - done
                self._sync_walls_from_arrays()
                return n_steps
            if not self._lists_valid:
                self._rebuild()
            st, L, B = self._state, self._lists, self._bonds
            k, status, culprit = I.advance(
                n_steps - done,
                st.x, st.v, st.w, st.f, st.t, st.roll_s, st.radius, st.mass, st.inv_mass,
                st.inv_inertia, st.material, st.flags, st.fext, st.text, self._x_ref,
                L["row_ptr"], L["nbr"], L["hist"], L["rhist"], L["pf"], L["pt"], L["pr"],
                L["pact"], L["col_ptr"], L["col_k"],
                L["wrow_ptr"], L["wprim"], L["whist"], L["wrhist"], L["wforce"], L["wtorque"],
                L["sgeom"], L["sstate"], L["wdist0"],
                L["prim_types"], L["prim_wall"], L["prim_feat"], L["prims"], L["prims_ref"],
                L["wall_mat"],
                L["wall_center"], L["wall_center_ref"], L["wall_rot"], L["wall_vel"],
                L["wall_omega"], L["wall_moving"], L["wall_prim_start"], L["wall_extent"],
                L["wall_disp"], L["wall_f"], L["wall_t"],
                st.contact_radius, B.pair_bond, B.spec_table, B.spec, B.radius, B.state,
                B.status,
                self._table, self.gravity, self._dt,
                self.options.history_rotation == "project_keep_norm",
                self.options.clamp_normal_force, self.options.friction_bound == "total",
                self._rolling_limit_mode(),
                math.cos(math.radians(self.options.mesh_merge_angle_deg)),
                self._skin, self._lo, self._hi, self.max_speed, *self._blocks,
                self.step_count, self.local_damping,
            )
            done += k
            self.step_count += k
            if len(B):
                B.collect_breaks(st.ids, self._dt, self._time0)
            self._sync_walls_from_arrays()
            if status == I.STATUS_REBUILD:
                self._lists_valid = False
            elif status != I.STATUS_DONE:
                if status == I.STATUS_ESCAPE and self._domain_user is None:
                    self._grow_domain(culprit)
                    continue
                if status == I.STATUS_ESCAPE and self.on_escape == "remove":
                    self._remove_escaped()
                    continue
                self._fail(status, culprit)
        return done

    def _remove_escaped(self) -> None:
        x = self._state.x
        out = np.any((x < self._lo) | (x > self._hi), axis=1)
        self.removed_ids.extend(self._state.ids[out].tolist())
        self._keep(~out)

    def _fail(self, status, culprit, why: str | None = None):
        st = self._state
        pid = int(st.ids[culprit])
        cause = _CAUSES.get(int(status), "unknown")
        pos = st.x[culprit].tolist()
        vel = st.v[culprit].tolist()
        why = why or {
            "nan": "its state became NaN/inf (unstable time step or invalid parameters)",
            "escape": f"it left the domain lo={self._lo.tolist()} hi={self._hi.tolist()}",
            "speed": f"its speed exceeded max_speed={self.max_speed} m/s (runaway energy: "
                     "time step too large for the stiffness, or overlapping insertion)",
        }[cause]
        path, good_step = self._write_failure_state()
        saved = (f"The last good state (step {good_step}, the start of the failing chunk) "
                 f"is saved in the checkpoint {path}; load it with Simulation.load(path)"
                 if path else "No checkpoint could be written (see failure_dir)")
        raise SimulationError(
            f"simulation stopped at step {self.step_count} (t={self.time:.6g} s): particle "
            f"id {pid} at {pos} with velocity {vel}: {why}. {saved}",
            step=self.step_count, time=self.time, particle_id=pid, cause=cause, checkpoint=path)

    def _write_failure_state(self) -> tuple[str | None, int | None]:
        """Save the state at the start of the failing chunk as a checkpoint.

        The file, ``failure-step{N}-{pid}-{k}.npz`` in ``failure_dir`` (N the failing
        step, k a counter of this process), is a checkpoint like :meth:`save`'s: load it
        with ``Simulation.load``. A name is never reused (claimed with an exclusive
        create). The simulation itself stays in its failed state. Returns (path, step
        of the saved state), or (None, None) when it cannot be written.
        """
        snap = self._snapshot.state()
        if snap is None:
            return None, None
        folder = self.failure_dir or os.path.join(tempfile.gettempdir(), "plugdem-failures")
        path = None
        try:
            os.makedirs(folder, exist_ok=True)
            while True:
                path = os.path.join(folder, f"failure-step{self.step_count}-{os.getpid()}-"
                                            f"{next(_failure_counter)}.npz")
                try:
                    os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
                    break
                except FileExistsError:
                    continue
            failed = self._capture()
            self._install(snap)
            try:
                self.save(path)
            finally:
                self._install(failed)
            return path, int(snap["sim"]["step_count"])
        except Exception as exc:  # never hide the simulation's own error behind this one
            warnings.warn(f"the failure checkpoint could not be written to {folder}: {exc!r}",
                          stacklevel=4)
            if path is not None and os.path.exists(path) and os.path.getsize(path) == 0:
                os.remove(path)
            return None, None

    def _capture(self) -> dict:
        """References to the mutable state of the simulation (see :class:`_Snapshot`)."""
        st, B = self._state, self._bonds
        d = self.__dict__
        return {"particles": st.__dict__.copy(), "lists": self._lists.copy(),
                "bonds": B.__dict__.copy(), "n_breaks": len(B.breaks),
                "walls": [(w.center, w.rotation, w.force, w.torque) for w in self._wall_list],
                "sim": {k: d.get(k) for k in _SIM_STATE}, "n_removed": len(self.removed_ids)}

    def _install(self, snap: dict) -> None:
        """Put a :meth:`_capture` back (the arrays themselves, not copies)."""
        self._state.__dict__.update(snap["particles"])
        self._lists = snap["lists"].copy()
        B = self._bonds
        B.__dict__.update(snap["bonds"])
        if len(B.breaks) != snap["n_breaks"]:
            B.breaks = B.breaks[:snap["n_breaks"]]
        for w, (c, r, f, t) in zip(self._wall_list, snap["walls"], strict=True):
            w.center, w.rotation, w.force, w.torque = c, r, f, t
        for k, v in snap["sim"].items():
            if v is not None or k == "_map_to_list":
                setattr(self, k, v)
        if len(self.removed_ids) != snap["n_removed"]:
            self.removed_ids = self.removed_ids[:snap["n_removed"]]
        self._id_order_cache = None

    # ------------------------------------------------------------------ checkpoints, output
    def state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """The whole simulation as plain data, ``(config, arrays)``: what a checkpoint holds.

        ``config`` is JSON-able (lists, dicts, numbers, strings; NumPy scalars where a
        setting is one): the materials, interactions, bond specs, options, gravity, the
        domain, the simulation's scalars (time step, step count, flags...), each wall's
        name, kind and motion bookkeeping, the bond set's counters and breaks, the bond
        formation schedule and the random generator's state. ``arrays`` holds every
        particle array (``particles/…``), the neighbour lists with their contact and
        bond history (``lists/…``), each wall's pose, primitives, recorded history and
        pickled motion (``walls/{k}/…``), the bonds (``bonds/…``), and ``x_ref`` /
        ``map_to_list`` when the lists have them. Both are copies: the simulation may run
        on. :meth:`from_state` rebuilds a simulation that continues bit for bit;
        :mod:`plugdem.io.checkpoint` writes them to a file.
        """
        arrays: dict[str, np.ndarray] = {}
        config = {
            "materials": [m.model_dump() for m in self.materials],
            "interactions": [[a, b, i.model_dump()] for (a, b), i in self.interactions.items()],
            "options": self.options.model_dump(),
            "gravity": self.gravity.tolist(),
            "domain_user": None if self._domain_user is None else [v.tolist() for v in
                                                                   self._domain_user],
            "scalars": {k: getattr(self, k) for k in _STATE_SCALARS},
            "removed_ids": list(map(int, self.removed_ids)),
            "next_id": int(self._state.next_id),
            "walls": [],
            "has_x_ref": hasattr(self, "_x_ref"),
            "has_map": self._map_to_list is not None,
            "skin": getattr(self, "_skin", None),
            "lo": self._lo.tolist() if hasattr(self, "_lo") else None,
            "hi": self._hi.tolist() if hasattr(self, "_hi") else None,
            "domain0": None if self._domain0 is None else self._domain0.tolist(),
            "bonds": self._bonds.config(),
            "bond_specs": [[a, b, sp.model_dump()] for (a, b), sp in self.bond_specs.items()],
            "bond_time": self._bond_time,
            "bond_pairs": self._bond_pairs,
            "bond_every": self._bond_every,
            "bond_until": self._bond_until,
        }
        for name, arr in self._state.arrays().items():
            arrays[f"particles/{name}"] = arr
        for name, arr in self._lists.items():
            arrays[f"lists/{name}"] = arr
        if hasattr(self, "_x_ref"):
            arrays["x_ref"] = self._x_ref
        if self._map_to_list is not None:
            arrays["map_to_list"] = self._map_to_list
        for k, w in enumerate(self._wall_list):
            cfg = {"name": w.name, "material": w.material, "kind": w.kind, "motion": None,
                   "history_len": len(w._history["time"]),
                   "motion_applied": w.motion is not None and w._motion_applied is w.motion,
                   "motion_step": w._motion_step}
            for field in ("prim_types", "prim_ref", "center_ref", "center", "rotation",
                          "velocity", "angular_velocity", "force", "torque"):
                arrays[f"walls/{k}/{field}"] = np.asarray(getattr(w, field))
            if w.mesh_faces is not None:
                arrays[f"walls/{k}/mesh_faces"] = w.mesh_faces
                arrays[f"walls/{k}/mesh_vertices_ref"] = w.mesh_vertices_ref
            for hk, hv in w._history.items():
                arrays[f"walls/{k}/history/{hk}"] = np.asarray(hv)
            if w.motion is not None:
                try:
                    arrays[f"walls/{k}/motion"] = np.frombuffer(pickle.dumps(w.motion),
                                                                dtype=np.uint8)
                    cfg["motion"] = "pickle"
                except Exception as exc:  # a lambda in a FunctionMotion, say
                    warnings.warn(f"checkpoint: the motion of wall {w.name!r} cannot be saved "
                                  f"({exc}); re-attach it after loading", stacklevel=3)
            config["walls"].append(cfg)
        for name, arr in self._bonds.arrays().items():
            arrays[f"bonds/{name}"] = arr
        if self.rng is not None:
            config["rng_state"] = self.rng.bit_generator.state
        return copy.deepcopy(config), {k: np.array(v) for k, v in arrays.items()}

    @classmethod
    def from_state(cls, config: Mapping, arrays: Mapping[str, np.ndarray]) -> Simulation:
        """The simulation of a :meth:`state` (in its current layout; a checkpoint of an
        earlier one is brought up to it by :mod:`plugdem.io.checkpoint`). It continues bit
        for bit as the one whose state it is; the inputs are copied, not kept."""
        config = copy.deepcopy(dict(config))
        arrays = {k: np.array(v) for k, v in arrays.items()}
        materials = [Material(**m) for m in config["materials"]]
        interactions = {(a, b): Interaction(**i) for a, b, i in config["interactions"]}
        dom = config["domain_user"]
        specs = {(a, b): BondSpec(**sp) for a, b, sp in config["bond_specs"]}
        sim = cls(materials, interactions, gravity=config["gravity"], bonds=specs,
                  options=ContactOptions(**config["options"]),
                  domain=None if dom is None else (np.array(dom[0]), np.array(dom[1])))
        for k, v in config["scalars"].items():
            setattr(sim, k, v)
        sim.removed_ids = list(config["removed_ids"])

        def group(prefix: str) -> dict[str, np.ndarray]:
            return {k.split("/", 1)[1]: v for k, v in arrays.items() if k.startswith(prefix)}

        sim._state.load_arrays(group("particles/"), config["next_id"])
        sim._lists = group("lists/")
        if config["has_x_ref"]:
            sim._x_ref = arrays["x_ref"]
        sim._map_to_list = arrays["map_to_list"] if config["has_map"] else None
        if config["skin"] is not None:
            sim._skin = config["skin"]
        if config["lo"] is not None:
            sim._lo, sim._hi = np.array(config["lo"]), np.array(config["hi"])
            if dom is None:  # the default domain; None: it has not grown yet
                d0 = config["domain0"]
                sim._domain0 = np.array(d0) if d0 is not None else sim._hi - sim._lo
        for k, cfg in enumerate(config["walls"]):
            g = lambda f, k=k: arrays[f"walls/{k}/{f}"]  # noqa: E731
            w = Wall(cfg["name"], cfg["material"], cfg["kind"], g("prim_types"), g("prim_ref"),
                     g("center_ref"))
            for field in ("center", "rotation", "velocity", "angular_velocity", "force",
                          "torque"):
                setattr(w, field, np.array(g(field)))
            if f"walls/{k}/mesh_faces" in arrays:
                w.mesh_faces = np.array(g("mesh_faces"))
                w.mesh_vertices_ref = np.array(g("mesh_vertices_ref"))
            for hk in w._history:
                arr = arrays[f"walls/{k}/history/{hk}"]
                w._history[hk] = [a.copy() if isinstance(a, np.ndarray) else a for a in arr] \
                    if cfg["history_len"] else []
                if hk in ("time", "rotation_angle"):
                    w._history[hk] = [float(a) for a in arr]
            if cfg["motion"] == "pickle":
                w.motion = pickle.loads(arrays[f"walls/{k}/motion"].tobytes())
                if cfg["motion_applied"]:
                    # already updated for the current interval: next update at its step
                    w._motion_applied = w.motion
                w._motion_step = cfg["motion_step"]
            sim.walls[w.name] = w
            sim._wall_list.append(w)
        sim._bonds = BondSet.from_saved(config["bonds"], group("bonds/"))
        sim._bond_time = config["bond_time"]
        pairs = config["bond_pairs"]
        sim._bond_pairs = None if pairs is None else [tuple(p) for p in pairs]
        sim._bond_every = config["bond_every"]
        sim._bond_until = config["bond_until"]
        if config.get("rng_state") is not None:
            sim.rng = np.random.default_rng()
            sim.rng.bit_generator.state = config["rng_state"]
        nb = (len(sim._state) + 63) // 64
        sim._blocks = (np.zeros(nb), np.zeros(nb, dtype=np.int64), np.zeros(nb, dtype=np.int64))
        sim._id_order_cache = None
        return sim

    def save(self, path) -> str:
        """Write a checkpoint (atomic); ``Simulation.load(path)`` restarts it bit for bit."""
        from plugdem.io.checkpoint import write_checkpoint

        return str(write_checkpoint(path, *self.state()))

    @staticmethod
    def load(path) -> Simulation:
        """The simulation saved by :meth:`save` in ``path`` (earlier layouts included)."""
        from plugdem.io.checkpoint import read_checkpoint

        return Simulation.from_state(*read_checkpoint(path))

    def write_vtk(self, series, fields: Mapping[str, np.ndarray] | None = None) -> None:
        """Write one frame (particles, walls, bonds) to a ``plugdem.io.vtk.VTKSeries``."""
        p = self.particles
        data = {"velocity": p.velocities, "angular_velocity": p.angular_velocities,
                "force": p.forces, "id": p.ids, "material": p.material_indices}
        if fields:
            data.update(fields)
        series.write_particles(self.time, p.positions, p.radii, data)
        for w in self._wall_list:
            g = w.current_primitives()
            if w.kind == "mesh":
                verts = (w.mesh_vertices_ref - w.center_ref) @ w.rotation.T + w.center
                series.write_mesh(f"wall_{w.name}", self.time, verts, w.mesh_faces)
            elif w.kind == "rectangle":
                c, u, v = g[0, 0:3], g[0, 6:9] * g[0, 12], g[0, 9:12] * g[0, 13]
                verts = np.array([c - u - v, c + u - v, c + u + v, c - u + v])
                series.write_mesh(f"wall_{w.name}", self.time, verts, np.array([[0, 1, 2],
                                                                               [0, 2, 3]]))
        if getattr(self, "_bonds", None) is not None and self._bonds.n_intact():
            pts, seg, cell = self._bonds.vtk_lines(self)
            series.write_lines("bonds", self.time, pts, seg, cell_data=cell)

    # ------------------------------------------------------------------ measurements
    def kinetic_energy(self) -> float:
        """Translational + rotational kinetic energy (J)."""
        st = self._state
        et = 0.5 * float(np.sum(st.mass * np.einsum("ij,ij->i", st.v, st.v)))
        er = 0.5 * float(np.sum(np.einsum("ij,ij->i", st.w, st.w) / st.inv_inertia))
        return et + er

    def contact_pairs(self) -> dict[str, np.ndarray]:
        """Particle–particle contacts now: ids, overlap (m) and unit normal from a to b."""
        self._prepare()
        st, L = self._state, self._lists
        rows = np.repeat(np.arange(len(st)), np.diff(L["row_ptr"]))
        cols = L["nbr"].astype(np.int64)
        d = st.x[cols] - st.x[rows]
        dist = np.linalg.norm(d, axis=1)
        overlap = st.radius[rows] + st.radius[cols] - dist
        c = overlap > 0
        return {"id_a": st.ids[rows[c]], "id_b": st.ids[cols[c]], "overlap": overlap[c],
                "normal": d[c] / dist[c, None]}

    def coordination_number(self, exclude_rattlers: bool = False) -> float:
        """Mean number of particle–particle contacts per particle (2 C / N).

        With ``exclude_rattlers``, particles with fewer than 2 contacts are left out
        (their contacts too), the usual mechanical coordination number.
        """
        pairs = self.contact_pairs()
        n = len(self._state)
        if not exclude_rattlers:
            return 2.0 * len(pairs["overlap"]) / n
        ids = np.concatenate([pairs["id_a"], pairs["id_b"]])
        u, cnt = np.unique(ids, return_counts=True)
        keep = set(u[cnt >= 2].tolist())
        sel = [a in keep and b in keep for a, b in zip(pairs["id_a"], pairs["id_b"],
                                                         strict=True)]
        return 2.0 * int(np.sum(sel)) / max(len(keep), 1)

    @property
    def n_pairs_listed(self) -> int:
        return int(self._lists["nbr"].shape[0]) if "nbr" in self._lists else 0

    def summary(self) -> dict:
        return {"particles": len(self._state), "walls": len(self._wall_list),
                "time_s": self.time, "steps": self.step_count, "dt_s": self.dt,
                "rebuilds": self.rebuild_count, "pairs_listed": self.n_pairs_listed}


class _Progress:
    def __init__(self, total, enabled):
        self._bar = None
        if enabled and total > 0:
            from rich.progress import (
                BarColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
            self._bar = Progress(TextColumn("simulating"), BarColumn(),
                                 TextColumn("{task.completed}/{task.total} steps"),
                                 TimeElapsedColumn(), TimeRemainingColumn(), transient=True)
            self._bar.start()
            self._task = self._bar.add_task("run", total=total)
        self._t0 = _time.perf_counter()

    def update(self, k):
        if self._bar is not None:
            self._bar.update(self._task, advance=k)

    def close(self):
        if self._bar is not None:
            self._bar.stop()
