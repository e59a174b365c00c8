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
import math
import os
import sys
import time as _time
from collections.abc import Callable, Mapping, Sequence

import numba
import numpy as np

from plugdem.engine import integrate as I
from plugdem.engine.bonds import BondSet, spec_row
from plugdem.engine.failures import FailureGuard, SimulationError
from plugdem.engine.laws.edem_standard import LIMIT_NONE, LIMIT_REVERSAL, LIMIT_STICK
from plugdem.engine.pairlists import PairLists
from plugdem.engine.params import normalise_interactions, pair_key, pair_table
from plugdem.engine.records import Options, Walls
from plugdem.engine.state import FIX_ROTATION, FIX_TRANSLATION, ParticleState, ParticleView
from plugdem.engine.timestep import TimeStep
from plugdem.engine.walls import Wall
from plugdem.engine.wallset import WallSet
from plugdem.materials import (
    ROLLING_MODEL_CODES,
    BondSpec,
    ContactOptions,
    Interaction,
    Material,
)

__all__ = ["Simulation", "SimulationError", "SMALL_SYSTEM", "MAX_DOMAIN_GROWTH"]

SMALL_SYSTEM = 2000  # particles: below this a simulation with threads=None runs on one thread
#: without a user domain, the domain grows up to this factor × the initial domain's largest
#: side (per side); a particle going further stops the run
MAX_DOMAIN_GROWTH = 1000.0

# the simulation's own attributes a chunk may change (kept by a snapshot)
_SIM_STATE = ("step_count", "_lo", "_hi", "removed_ids", "domain_growths")
# the scalars a state (a checkpoint) holds as they are, by their names in it: the
# simulation's attributes, and those of its parts named in Simulation._saved_scalars
_STATE_SCALARS = ("_dt_user", "_dt", "_skin_user", "max_speed", "threads", "on_escape",
                  "wall_record_every", "failure_dir", "step_count", "_time0", "rebuild_count",
                  "_prepared", "_lists_valid", "_walls_dirty", "local_damping",
                  "domain_growths", "max_domain_growth")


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
        self._clock = TimeStep(self.materials, dt)  # Δt and the clock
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
        self._walls = WallSet()  # the walls, their motions and the kernels' wall arrays
        self._lists = PairLists()  # the neighbour lists and the contact history
        self._guard = FailureGuard()  # the last good state, kept for a failure
        self.step_count = 0
        self.removed_ids: list[int] = []
        self._id_order_cache: np.ndarray | None = None
        self._prepared = False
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
        self.domain_growths = 0  # times the default domain grew to keep a particle
        self.max_domain_growth = MAX_DOMAIN_GROWTH
        self._domain0: np.ndarray | None = None  # size of the initial default domain
        self.rng: np.random.Generator | None = None

    # ------------------------------------------------------------------ parts
    @property
    def walls(self) -> dict:
        """The walls by name (``Wall``: pose, velocity, ``force``, ``history``, motion)."""
        return self._walls.by_name

    @property
    def _wall_list(self) -> list:
        return self._walls.ordered

    @property
    def _next_chunk_steps(self) -> int:
        """Steps to the next update of the motion being applied (``Motion._mid_time``)."""
        return self._walls.next_chunk_steps

    @property
    def rebuild_count(self) -> int:
        """Neighbour-list rebuilds so far."""
        return self._lists.rebuild_count

    @rebuild_count.setter
    def rebuild_count(self, value: int) -> None:
        self._lists.rebuild_count = int(value)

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
        if self._prepared and self._clock.dt is not None:
            self._clock.check_new_particles(r, mi)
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
        self._lists.invalidate(len(self._state), appended)
        self._id_order_cache = None

    def add_plane(self, point, normal, material: str, name: str | None = None) -> Wall:
        """An infinite plane; particles live on the side its normal points to."""
        return self._add_wall(name, material, *WallSet.plane(point, normal))

    def add_rectangle(self, center, normal, width: float, length: float, material: str,
                      u_direction=None, name: str | None = None) -> Wall:
        """A bounded rectangular plate (two-sided), ``width`` along ``u_direction``."""
        return self._add_wall(name, material, *WallSet.rectangle(center, normal, width, length,
                                                                 u_direction))

    def add_mesh(self, mesh, material: str, name: str | None = None, center=None) -> Wall:
        """A triangle-mesh wall (``TriangleMesh`` or an object with vertices and faces)."""
        self.material_index(material)
        wall = self._walls.add_mesh(mesh, material, name, center)
        self._invalidate()
        return wall

    def set_motion(self, wall: str, motion) -> None:
        """Attach a motion (``plugdem.engine.motion``) to a wall; ``None`` stops it."""
        self._walls.set_motion(wall, motion)

    def remove_wall(self, name: str) -> None:
        """Take a wall out of the simulation (e.g. lift away a mould)."""
        self._walls.remove(name)
        # wall-slot history refers to primitive indices that shift: drop it with the list
        self._lists.drop_wall_slots()
        self._invalidate()

    def _add_wall(self, name, material, kind, types, rows, center) -> Wall:
        self.material_index(material)
        wall = self._walls.add(name, material, kind, types, rows, center)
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
            # Δt against the bonds' stability (lowered, refused or warned about)
            self._clock.check_bonds(st, self._bonds, self.step_count)
            self._invalidate()
        return made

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

    def scale_inertia(self, factor: float, ids=None) -> None:
        """Multiply the inertial mass and moment of inertia of particles by ``factor``
        (≥ 1), keeping their weight (what gravity pulls stays the physical mass).

        Inertia (mass) scaling, for quasi-static loading only: a few light, stiff
        spheres (a bonded root) that alone set Δt can be made to answer as slowly as the
        rest, and Δt (``dt=None``) rises to what the rest allows. Their accelerations
        under a given force fall by ``factor``: use it where inertia does not matter,
        and show it does not (the same run with and without). ``ids``: the particles
        (None: all). Call it before the first run for a larger Δt; afterwards the fixed
        Δt stays (still stable: heavier particles only lower the frequencies).
        :meth:`inertia_scale_for` gives the factor that lifts their limit to the rest's.
        """
        f = float(factor)
        if not (math.isfinite(f) and f >= 1.0):
            raise ValueError(f"scale_inertia: factor must be a finite number ≥ 1 (it only "
                             f"makes particles heavier), got {factor!r}")
        if f == 1.0:
            return
        self._state.scale_inertia(self._slots(ids), f)

    def inertia_scale_for(self, ids, dt_fraction: float = 1.0) -> float:
        """The smallest :meth:`scale_inertia` factor (≥ 1) for ``ids`` at which their
        own limit on the automatic Δt reaches ``dt_fraction`` (0, 1] of the limit of the
        other particles and bonds: with 1 they no longer set Δt at all; with 0.5 Δt
        rises to half of what the others allow, for a quarter of the factor (1 when
        they are not below that now)."""
        if not (0.0 < float(dt_fraction) <= 1.0):
            raise ValueError(f"inertia_scale_for: dt_fraction must be in (0, 1], "
                             f"got {dt_fraction!r}")
        slots = self._slots(ids)
        st = self._state
        if len(np.unique(slots)) == len(st):
            raise ValueError("inertia_scale_for: ids are every particle; the factor is "
                             "found against the others' limit, so give a subset")

        def auto_dt(factor: float) -> float:  # Δt with ``slots`` scaled, on copies
            trial = copy.copy(st)
            trial.mass, trial.inv_mass = st.mass.copy(), st.inv_mass.copy()
            trial.inv_inertia = st.inv_inertia.copy()
            trial.gravity_scale = st.gravity_scale.copy()
            trial.scale_inertia(slots, factor)
            return self._clock.auto(trial, self._bonds)

        other = auto_dt(1e12)  # as if infinitely heavy: what the others allow
        target = float(dt_fraction) * other
        factor = 1.0
        for _ in range(8):  # Rayleigh time and root-root bonds go as √factor; a bond to
            dt = auto_dt(factor)  # a lighter neighbour a little slower: iterate
            if dt >= 0.999 * target:
                break
            factor *= (target / dt) ** 2
        return factor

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
        self._lists.keep(idx, len(self._state))
        self._take_slots(idx)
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
        return self._clock.rayleigh_time(self._state)

    @property
    def dt(self) -> float:
        """The time step (s)."""
        return self._clock.current(self._state, self._bonds)

    def change_time_step(self, dt: float) -> None:
        """Run on with the time step ``dt`` (s) from here: the simulated time continues,
        the state is kept. Refused above the Rayleigh time of the smallest particle or
        above the bonds' stability limit 2/ω_max (the checks of a user Δt). For a Δt
        series on one prepared specimen (a cached one included)."""
        dt = float(dt)
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"change_time_step: dt must be a positive time in seconds, "
                             f"got {dt!r}")
        st = self._state
        tr = self._clock.rayleigh_time(st)
        if dt > tr:
            raise ValueError(f"change_time_step: dt={dt:.3e} s is above the Rayleigh time "
                             f"T_R={tr:.3e} s of the smallest particle: unstable")
        if len(self._bonds):
            limit = self._bonds.stable_dt(st.mass, 1.0 / st.inv_inertia)[1]
            if dt > limit:
                raise ValueError(f"change_time_step: dt={dt:.3e} s exceeds the bonds' "
                                 f"stability limit 2/ω_max={limit:.3e} s")
        self._set_dt(dt)

    def _set_dt(self, dt: float) -> None:
        """Change the fixed Δt keeping the simulated time (:meth:`TimeStep.set`)."""
        self._clock.set(dt, self.step_count)

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return self._clock.time(self.step_count)

    # ------------------------------------------------------------------ preparation
    def _prepare(self) -> None:
        st = self._state
        if len(st) == 0:
            if not self._prepared:
                raise ValueError("the simulation has no particles; call add_particles first")
            return
        if self._clock.dt is None:
            self._clock.fix(st, self._bonds)
        used = set(np.unique(st.material).tolist())
        for a in used:
            for b in used:
                self._require_pair(a, b)
            for wall in self._wall_list:
                self._require_pair(a, self.material_index(wall.material))
        if self._walls.dirty:
            self._walls.pack(self.material_index)
        if not self._prepared:
            self._skin = (float(self._skin_user) if self._skin_user
                          else 0.4 * float(st.radius.min()))
            self._set_domain()
            self._prepared = True
        if not self._lists.valid:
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
        pts = [st.x - st.radius[:, None], st.x + st.radius[:, None], *self._walls.bound_points()]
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
            self._guard.fail(self, I.STATUS_ESCAPE, culprit, why=(
                f"it left the domain lo={self._lo.tolist()} hi={self._hi.tolist()}, and "
                f"keeping it would grow the domain beyond {self.max_domain_growth:g} × "
                f"its initial largest side ({cap:.6g} m, sim.max_domain_growth): a "
                f"runaway particle? Give Simulation(domain=...) to bound the run"))
        self._lo, self._hi = lo, hi
        self.domain_growths += 1
        self._lists.valid = False

    def _rebuild(self) -> None:
        """Re-sort the particles and rebuild the lists (:meth:`PairLists.rebuild`)."""
        self._lists.rebuild(self._state, self._bonds, self._walls.arrays, self._lo, self._hi,
                            self._skin, self._uses_model("epsd"), self._take_slots)
        self._id_order_cache = None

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
        updated at their own multiples only, see :meth:`WallSet.update_motions`), so a run
        split into several calls, or restarted from a checkpoint, is bit for bit the
        same.

        Returns the number of steps taken.
        """
        self._prepare()
        self._walls.sync_to_arrays()  # velocities set from Python since the last run
        dt = self._clock.dt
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
                               *self._walls.motion_periods(), self.wall_record_every, 2000):
                    if period:
                        chunk = min(chunk, period - (self.step_count % period))
                if self._bond_time is not None:
                    due = int(math.ceil((self._bond_time - self._clock.time0) / dt - 1e-9)) \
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
                        if self._clock.dt != dt:  # dt=None, lowered for stiff bonds
                            dt = self._clock.dt
                            if t_end is not None:
                                steps = done + max(0, int(round((t_end - self.time) / dt)))
                        continue
                    else:
                        chunk = min(chunk, due)
                self._walls.update_motions(self, self.step_count)
                k = self._advance(chunk)
                done += k
                bar.update(k)
                sc = self.step_count
                if self.wall_record_every and sc % self.wall_record_every == 0:
                    self._walls.record(self.time)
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

    def _options(self) -> Options:
        """The run's settings as the kernels take them."""
        o = self.options
        return Options(
            table=self._table, gravity=self.gravity, dt=float(self._clock.dt),
            keep_norm=o.history_rotation == "project_keep_norm",
            clamp=bool(o.clamp_normal_force), bound_total=o.friction_bound == "total",
            roll_limit=self._rolling_limit_mode(),
            merge_cos=math.cos(math.radians(o.mesh_merge_angle_deg)),
            skin=float(self._skin), lo=self._lo, hi=self._hi, max_speed=self.max_speed,
            local_damping=self.local_damping)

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
            self._guard.take(self)
        done = 0
        walls = self._walls
        while done < n_steps:
            if len(self._state) == 0:
                W = walls.arrays
                I.advance_walls_only(n_steps - done, W, self._clock.dt)
                W.wall_f[:] = 0.0
                W.wall_t[:] = 0.0
                self.step_count += n_steps - done
                walls.sync_from_arrays()
                return n_steps
            if not self._lists.valid:
                self._rebuild()
            st, lists, B = self._state, self._lists, self._bonds
            k, status, culprit = I.advance(
                n_steps - done, st.as_record(), lists.pairs, lists.wall_slots, walls.arrays,
                B.as_record(), self._options(), lists.blocks, self.step_count)
            done += k
            self.step_count += k
            if len(B):
                B.collect_breaks(st.ids, self._clock.dt, self._clock.time0)
            walls.sync_from_arrays()
            if status == I.STATUS_REBUILD:
                lists.valid = False
            elif status != I.STATUS_DONE:
                if status == I.STATUS_ESCAPE and self._domain_user is None:
                    self._grow_domain(culprit)
                    continue
                if status == I.STATUS_ESCAPE and self.on_escape == "remove":
                    self._remove_escaped()
                    continue
                self._guard.fail(self, status, culprit)
        return done

    def _remove_escaped(self) -> None:
        x = self._state.x
        out = np.any((x < self._lo) | (x > self._hi), axis=1)
        self.removed_ids.extend(self._state.ids[out].tolist())
        self._keep(~out)

    def _capture(self) -> dict:
        """References to the mutable state of the simulation (see
        :class:`plugdem.engine.failures.Snapshot`): dicts of the particle and bond
        arrays, the records of the lists and the walls, the lists' bookkeeping, each
        wall's pose and load, and the simulation's own attributes a chunk changes."""
        st, B, lists = self._state, self._bonds, self._lists
        d = self.__dict__
        return {"particles": st.__dict__.copy(), "pairs": lists.pairs,
                "wall_slots": lists.wall_slots, "wall_arrays": self._walls.arrays,
                "lists": {"valid": lists.valid, "map_to_list": lists.map_to_list,
                          "rebuild_count": lists.rebuild_count, "blocks": lists.blocks},
                "bonds": B.__dict__.copy(), "n_breaks": len(B.breaks),
                "walls": [(w.center, w.rotation, w.force, w.torque) for w in self._wall_list],
                "sim": {k: d.get(k) for k in _SIM_STATE}, "n_removed": len(self.removed_ids)}

    def _install(self, snap: dict) -> None:
        """Put a :meth:`_capture` back (the arrays themselves, not copies)."""
        self._state.__dict__.update(snap["particles"])
        lists = self._lists
        lists.pairs, lists.wall_slots = snap["pairs"], snap["wall_slots"]
        lists.__dict__.update(snap["lists"])
        self._walls.arrays = snap["wall_arrays"]
        B = self._bonds
        B.__dict__.update(snap["bonds"])
        if len(B.breaks) != snap["n_breaks"]:
            B.breaks = B.breaks[:snap["n_breaks"]]
        for w, (c, r, f, t) in zip(self._wall_list, snap["walls"], strict=True):
            w.center, w.rotation, w.force, w.torque = c, r, f, t
        for k, v in snap["sim"].items():
            if v is not None:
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
            "scalars": {k: getattr(o, a) for k, (o, a) in self._saved_scalars().items()},
            "removed_ids": list(map(int, self.removed_ids)),
            "next_id": int(self._state.next_id),
            "walls": [],
            "has_x_ref": self._lists.pairs is not None,
            "has_map": self._lists.map_to_list is not None,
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
        # the kernels' records under their fields' names (the layout of the dict of
        # arrays they replaced): lists/row_ptr, lists/wprim, lists/wall_center, ...
        lists = self._lists.saved()
        if self._walls.arrays is not None:
            lists.update(self._walls.arrays._asdict())
        for name, arr in lists.items():
            arrays[f"lists/{name}"] = arr
        if self._lists.pairs is not None:
            arrays["x_ref"] = self._lists.pairs.x_ref
        if self._lists.map_to_list is not None:
            arrays["map_to_list"] = self._lists.map_to_list
        config["walls"], wall_arrays = self._walls.saved()
        arrays.update(wall_arrays)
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
        slots = sim._saved_scalars()
        for k, v in config["scalars"].items():
            setattr(*slots.get(k, (sim, k)), v)
        sim.removed_ids = list(config["removed_ids"])

        def group(prefix: str) -> dict[str, np.ndarray]:
            return {k.split("/", 1)[1]: v for k, v in arrays.items() if k.startswith(prefix)}

        sim._state.load_arrays(group("particles/"), config["next_id"])
        lists = group("lists/")
        sim._lists.load_saved(lists, arrays["x_ref"] if config["has_x_ref"] else None,
                              arrays["map_to_list"] if config["has_map"] else None,
                              len(sim._state))
        if all(k in lists for k in Walls._fields):
            sim._walls.arrays = Walls(**{k: lists[k] for k in Walls._fields})
        elif lists:  # written before a field of the walls' arrays existed: pack afresh
            sim._walls.dirty = True
        if config["skin"] is not None:
            sim._skin = config["skin"]
        if config["lo"] is not None:
            sim._lo, sim._hi = np.array(config["lo"]), np.array(config["hi"])
            if dom is None:  # the default domain; None: it has not grown yet
                d0 = config["domain0"]
                sim._domain0 = np.array(d0) if d0 is not None else sim._hi - sim._lo
        sim._walls.load_saved(config["walls"], arrays)
        sim._bonds = BondSet.from_saved(config["bonds"], group("bonds/"))
        sim._bond_time = config["bond_time"]
        pairs = config["bond_pairs"]
        sim._bond_pairs = None if pairs is None else [tuple(p) for p in pairs]
        sim._bond_every = config["bond_every"]
        sim._bond_until = config["bond_until"]
        if config.get("rng_state") is not None:
            sim.rng = np.random.default_rng()
            sim.rng.bit_generator.state = config["rng_state"]
        sim._id_order_cache = None
        return sim

    def _saved_scalars(self) -> dict[str, tuple[object, str]]:
        """Where each scalar of a state lives: name in the state → (object, attribute)."""
        parts = {"_dt_user": (self._clock, "dt_user"), "_dt": (self._clock, "dt"),
                 "_time0": (self._clock, "time0"), "rebuild_count": (self._lists, "rebuild_count"),
                 "_lists_valid": (self._lists, "valid"), "_walls_dirty": (self._walls, "dirty")}
        return {k: parts.get(k, (self, k)) for k in _STATE_SCALARS}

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
        return self._lists.contact_pairs(self._state)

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
        return self._lists.n_pairs_listed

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
