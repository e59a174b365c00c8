"""Particle state: a structure of contiguous float64 arrays, in the engine's internal order.

The engine re-sorts particles in memory at every neighbour rebuild. ``ids`` holds each
slot's stable particle id (the order of insertion); :class:`ParticleView` presents
everything to users in ascending id order, so user code never sees the re-sorting.
"""

from __future__ import annotations

import numpy as np

from plugdem.engine.records import Particles

# bits of ParticleState.flags; plain ints, so the kernels of engine/integrate.py read
# them as compile-time constants (as the literals 1 and 2 they replace)
FIX_TRANSLATION = 1
FIX_ROTATION = 2

_VEC_FIELDS = ("x", "v", "w", "f", "t", "fext", "text")
_SCALAR_FIELDS = ("radius", "contact_radius", "mass", "inv_mass", "inv_inertia", "roll_s",
                  "gravity_scale")
_INT_FIELDS = {"material": np.int32, "flags": np.uint8, "ids": np.int64}


class ParticleState:
    """Arrays of N spheres (internal order).

    x, v, w (m, m/s, rad/s), f and t (contact force N and torque N·m of the last step),
    fext, text (constant external force and torque), radius, contact_radius (m; decides
    bonding), mass (kg: the inertial mass), inv_mass, inv_inertia (1/(2/5 m R²)),
    gravity_scale (the share of ``mass`` that gravity pulls: 1, or 1/s for a sphere whose
    inertia was scaled by s, :meth:`scale_inertia`), material (index),
    flags (bit 1: translation held, bit 2: rotation held), ids (stable ids).
    """

    def __init__(self):
        for name in _VEC_FIELDS:
            setattr(self, name, np.zeros((0, 3)))
        for name in _SCALAR_FIELDS:
            setattr(self, name, np.zeros(0))
        for name, dt in _INT_FIELDS.items():
            setattr(self, name, np.zeros(0, dtype=dt))
        self.next_id = 0

    def __len__(self) -> int:
        return self.x.shape[0]

    @property
    def inertia(self) -> np.ndarray:
        return 1.0 / self.inv_inertia

    def append(self, positions, radii, material_index, densities, velocities, angular_velocities,
               contact_radii, flags) -> np.ndarray:
        n = positions.shape[0]
        mass = densities * (4.0 / 3.0) * np.pi * radii**3
        new = {
            "x": positions, "v": velocities, "w": angular_velocities,
            "f": np.zeros((n, 3)), "t": np.zeros((n, 3)),
            "fext": np.zeros((n, 3)), "text": np.zeros((n, 3)),
            "radius": radii, "contact_radius": contact_radii, "mass": mass,
            "inv_mass": 1.0 / mass, "inv_inertia": 1.0 / (0.4 * mass * radii**2),
            "roll_s": np.zeros(n), "gravity_scale": np.ones(n),
            "material": np.full(n, material_index, dtype=np.int32),
            "flags": flags.astype(np.uint8),
            "ids": np.arange(self.next_id, self.next_id + n, dtype=np.int64),
        }
        for name, arr in new.items():
            cur = getattr(self, name)
            setattr(self, name, np.ascontiguousarray(np.concatenate([cur, arr.astype(cur.dtype)])))
        self.next_id += n
        return new["ids"]

    def take(self, index: np.ndarray) -> None:
        """Reorder (or subset) every array: slot k ← old slot index[k]."""
        for name in (*_VEC_FIELDS, *_SCALAR_FIELDS, *_INT_FIELDS):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[index]))

    def as_record(self) -> Particles:
        """The arrays as the kernels take them (the arrays themselves, not copies)."""
        return Particles(self.x, self.v, self.w, self.f, self.t, self.roll_s, self.radius,
                         self.mass, self.inv_mass, self.inv_inertia, self.material,
                         self.flags, self.fext, self.text, self.contact_radius,
                         self.gravity_scale)

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in (*_VEC_FIELDS, *_SCALAR_FIELDS, *_INT_FIELDS)}

    def scale_inertia(self, slots: np.ndarray, factor: float) -> None:
        """Multiply the inertial mass and moment of inertia of ``slots`` by ``factor``,
        keeping their weight: ``gravity_scale`` falls by the same factor, so that the
        kernels' m·g·gravity_scale stays the physical weight."""
        self.mass[slots] *= factor
        self.inv_mass[slots] = 1.0 / self.mass[slots]
        self.inv_inertia[slots] /= factor
        self.gravity_scale[slots] /= factor

    @property
    def physical_mass(self) -> np.ndarray:
        """The mass gravity pulls (kg): ``mass · gravity_scale``."""
        return self.mass * self.gravity_scale

    def load_arrays(self, data: dict[str, np.ndarray], next_id: int) -> None:
        if "gravity_scale" not in data:  # saved before inertia could be scaled
            data = {**data, "gravity_scale": np.ones(len(data["radius"]))}
        for name in (*_VEC_FIELDS, *_SCALAR_FIELDS, *_INT_FIELDS):
            setattr(self, name, np.ascontiguousarray(data[name]))
        self.next_id = int(next_id)


class ParticleView:
    """Read access to the particles in ascending id order (copies, SI units).

    Attributes: ``ids``, ``positions``, ``velocities``, ``angular_velocities``,
    ``forces`` (contact forces of the last step), ``torques``, ``radii``,
    ``contact_radii``, ``masses``, ``materials`` (material names). Writes go through
    ``Simulation.set_velocities`` and friends.
    """

    def __init__(self, sim):
        self._sim = sim

    def _order(self) -> np.ndarray:
        return self._sim._id_order()

    def __len__(self) -> int:
        return len(self._sim._state)

    def _get(self, name):
        return getattr(self._sim._state, name)[self._order()].copy()

    ids = property(lambda s: s._get("ids"))
    positions = property(lambda s: s._get("x"))
    velocities = property(lambda s: s._get("v"))
    angular_velocities = property(lambda s: s._get("w"))
    forces = property(lambda s: s._get("f"))
    torques = property(lambda s: s._get("t"))
    radii = property(lambda s: s._get("radius"))
    contact_radii = property(lambda s: s._get("contact_radius"))
    #: the physical masses (kg), which gravity pulls; :attr:`inertial_masses` differ from
    #: them where ``Simulation.scale_inertia`` scaled the inertia
    masses = property(lambda s: s._sim._state.physical_mass[s._order()])
    inertial_masses = property(lambda s: s._get("mass"))
    material_indices = property(lambda s: s._get("material"))

    @property
    def materials(self) -> np.ndarray:
        names = np.array(self._sim.material_names, dtype=object)
        return names[self.material_indices]
