"""Validated parameter records: materials, pair interactions, bonds and contact options.

All quantities are SI (kg/m³, Pa, m, N/m³). Derived quantities (Young's modulus from the
shear modulus, the damping ratio β from the restitution coefficient, bond cross-section
properties) are computed here, once, and read by the engine; the pair quantities E*, G*
and β are those of :mod:`plugdem.engine.laws.effective` (``damping_ratio`` re-exported,
``effective_*_modulus`` taking two :class:`Material` records).

Formulas follow ``spec/CONTACT_MODELS.md`` (EDEM-compatible Hertz-Mindlin):

* E = 2 G (1 + ν)                                  (isotropic elasticity)
* β = ln e / sqrt(ln² e + π²),  β = −1 for e = 0    (Tsuji, Tanaka & Ishida 1992)
* 1/E* = (1 − ν_i²)/E_i + (1 − ν_j²)/E_j
* 1/G* = (2 − ν_i)/G_i + (2 − ν_j)/G_j
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import annotated_types
from pydantic import BaseModel, ConfigDict, Field, model_validator

from plugdem.engine.laws import effective
from plugdem.engine.laws.effective import damping_ratio  # re-exported: Interaction.beta

RollingModel = Literal["edem_standard", "cdt", "epsd", "none"]

#: integer codes of the rolling models used inside the compiled kernels
ROLLING_MODEL_CODES: dict[str, int] = {"none": 0, "edem_standard": 1, "cdt": 2, "epsd": 3}


def _finite(x) -> bool:
    """A real number (not a bool) that is neither inf nor nan."""
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


@dataclass(frozen=True)
class Bounds:
    """The values a parameter may take: ``low`` to ``high``, each end open or closed.

    The physical bounds of the records' fields are their pydantic ``Field`` metadata
    (``gt``/``ge``/``lt``/``le``), read by :func:`field_bounds`; everything else (the
    plan's factor bounds, ``--set``, :meth:`plugdem.presets.Preset.with_params`)
    derives from it.

    Example:
        >>> b = field_bounds(Material, "poisson")
        >>> str(b), 0.3 in b, 0.5 in b
        ('[0, 0.5)', True, False)
    """

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False

    def __contains__(self, value: object) -> bool:
        if not _finite(value):
            return False
        v = float(value)  # type: ignore[arg-type]
        above = v > self.low if self.low_open else v >= self.low
        below = v < self.high if self.high_open else v <= self.high
        return above and below

    def contains_range(self, low: float, high: float) -> bool:
        """Whether the closed interval [low, high] lies within these bounds."""
        return low in self and high in self

    def as_tuple(self) -> tuple[float, float]:
        return (self.low, self.high)

    def __str__(self) -> str:
        left = "(" if self.low_open or self.low == -math.inf else "["
        right = ")" if self.high_open or self.high == math.inf else "]"
        return f"{left}{self.low:g}, {self.high:g}{right}"


def field_bounds(record: type[BaseModel], name: str) -> Bounds:
    """The physical bounds of a record's field, from its ``Field`` metadata."""
    low, high, low_open, high_open = -math.inf, math.inf, False, False
    for m in record.model_fields[name].metadata:
        if isinstance(m, annotated_types.Gt):
            low, low_open = float(m.gt), True
        elif isinstance(m, annotated_types.Ge):
            low, low_open = float(m.ge), False
        elif isinstance(m, annotated_types.Lt):
            high, high_open = float(m.lt), True
        elif isinstance(m, annotated_types.Le):
            high, high_open = float(m.le), False
    return Bounds(low, high, low_open, high_open)


def numeric_fields(record: type[BaseModel]) -> list[str]:
    """The record's number fields (``float``, ``int`` or either ``| None``: the ones a
    parameter path may set), in order."""
    out = []
    for name, info in record.model_fields.items():
        ann = info.annotation
        args = getattr(ann, "__args__", None) or (ann,)
        kinds = [a for a in args if a is not type(None)]
        if len(kinds) == 1 and kinds[0] in (float, int):
            out.append(name)
    return out


def integer_fields(record: type[BaseModel]) -> list[str]:
    """The record's ``int`` fields (a parameter setting one must be a whole number)."""
    return [n for n in numeric_fields(record)
            if int in (getattr(record.model_fields[n].annotation, "__args__", None)
                       or (record.model_fields[n].annotation,))]


class _Record(BaseModel):
    # allow_inf_nan=False: inf and nan are refused by every float field (a ValueError
    # naming the field), not carried into the kernels as a ZeroDivisionError or NaN state
    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True,
                              allow_inf_nan=False)


class Material(_Record):
    """A solid's intrinsic properties (EDEM "bulk/equipment material").

    Give exactly one of ``shear_modulus`` (G, Pa — what EDEM papers tabulate) and
    ``youngs_modulus`` (E, Pa); the other follows from E = 2G(1 + ν).

    Example:
        >>> m = Material(name="substrate", density=541.87, shear_modulus=1e6, poisson=0.37)
        >>> m.youngs_modulus
        2740000.0
    """

    name: str = Field(min_length=1, description="unique material name")
    density: float = Field(gt=0, lt=1e5, description="solid density ρ, kg/m³")
    poisson: float = Field(ge=0.0, lt=0.5, description="Poisson's ratio ν, 0 ≤ ν < 0.5")
    shear_modulus: float | None = Field(default=None, gt=0, description="shear modulus G, Pa")
    youngs_modulus: float | None = Field(default=None, gt=0, description="Young's modulus E, Pa")

    @model_validator(mode="before")
    @classmethod
    def _one_modulus(cls, data):
        if not isinstance(data, dict):
            return data
        g, e, nu = data.get("shear_modulus"), data.get("youngs_modulus"), data.get("poisson")
        if g is None and e is None:
            raise ValueError(
                f"material {data.get('name')!r}: give shear_modulus (G, Pa) or youngs_modulus "
                "(E, Pa); neither was given"
            )
        if not _finite(nu) or not 0.0 <= nu < 0.5:
            return data  # the field validator reports the bad Poisson ratio
        data = dict(data)
        if g is not None and e is not None:
            if not _finite(g) or not _finite(e):
                return data  # the field validators report them
            if abs(e - 2.0 * g * (1.0 + nu)) > 1e-9 * abs(e):
                raise ValueError(
                    f"material {data.get('name')!r}: shear_modulus={g} and youngs_modulus={e} "
                    f"contradict E = 2G(1+ν) with poisson={nu}; give only one of them"
                )
        elif g is not None and _finite(g):
            data["youngs_modulus"] = 2.0 * g * (1.0 + nu)
        elif e is not None and _finite(e):
            data["shear_modulus"] = e / (2.0 * (1.0 + nu))
        return data

    @property
    def E(self) -> float:  # noqa: N802 - physics symbol
        return float(self.youngs_modulus)

    @property
    def G(self) -> float:  # noqa: N802
        return float(self.shear_modulus)


class Interaction(_Record):
    """Contact parameters of one material pair (EDEM "interaction").

    Pair values are given per pair, never mixed from per-material values.

    * ``restitution`` e ∈ [0, 1]: normal coefficient of restitution; sets the damping
      ratio β = ln e / sqrt(ln² e + π²) of the Tsuji-type dashpot (β = −1 for e = 0).
    * ``static_friction`` μ_s ≥ 0: Coulomb limit |F_t| ≤ μ_s F_ne.
    * ``rolling_friction`` μ_r ≥ 0 (dimensionless, as in EDEM): rolling torque
      magnitude μ_r F_ne R.
    * ``rolling_model``: ``edem_standard`` (EDEM standard / Sakaguchi et al. 1993 —
      torque against each particle's own ω, lever arm = centre-to-contact distance),
      ``cdt`` (LIGGGHTS ``cdt``: relative ω, R*), ``epsd`` (Ai et al. 2011 type C
      elastic–plastic spring–dashpot) or ``none``.
    * ``rolling_damping`` η_r (EPSD only): dashpot ratio of the rolling spring.
    * ``rolling_stiffness_factor`` (EPSD only): k_r = factor · k_n μ_r² R*², 2.25 in
      Ai et al. (2011) 3-D.
    * Cohesion (``plugdem.engine.laws.cohesion``), at most one of:
      ``surface_energy`` γ (J/m²) > 0 — JKR as EDEM's "Hertz-Mindlin with JKR Cohesion"
      (pull-off 3πγR*, attraction across gaps up to EDEM's cut-off);
      ``cohesion_energy_density`` k (J/m³) > 0 — simplified JKR as LIGGGHTS
      ``cohesion sjkr`` (−k × the spheres' intersection area, in contact only).
    """

    restitution: float = Field(ge=0.0, le=1.0, description="coefficient of restitution e")
    static_friction: float = Field(ge=0.0, le=10.0, description="static friction μ_s")
    rolling_friction: float = Field(default=0.0, ge=0.0, le=10.0,
                                    description="rolling friction μ_r")
    rolling_model: RollingModel = "edem_standard"
    rolling_damping: float = Field(default=0.3, ge=0.0, le=10.0, description="EPSD η_r")
    rolling_stiffness_factor: float = Field(default=2.25, gt=0.0, description="EPSD k_r prefactor")
    surface_energy: float = Field(default=0.0, ge=0.0, le=100.0,
                                  description="JKR surface energy γ, J/m² (0: no JKR)")
    cohesion_energy_density: float = Field(default=0.0, ge=0.0, le=1e9,
                                           description="SJKR cohesion energy density k, "
                                                       "J/m³ (0: none)")

    @model_validator(mode="after")
    def _one_cohesion(self) -> Interaction:
        if self.surface_energy > 0 and self.cohesion_energy_density > 0:
            raise ValueError(
                f"give at most one cohesion law: surface_energy={self.surface_energy} (JKR) "
                f"and cohesion_energy_density={self.cohesion_energy_density} (SJKR) are both "
                "> 0")
        return self

    @property
    def cohesion(self) -> str:
        """``"jkr"``, ``"sjkr"`` or ``"none"``."""
        if self.surface_energy > 0:
            return "jkr"
        return "sjkr" if self.cohesion_energy_density > 0 else "none"

    @property
    def beta(self) -> float:
        """Damping ratio β ≤ 0 from the restitution coefficient."""
        return damping_ratio(self.restitution)


class BondSpec(_Record):
    """Bonded-particle parameters of one material pair (EDEM "Hertz-Mindlin with Bonding").

    After Potyondy & Cundall (2004), doi:10.1016/j.ijrmms.2004.09.011. The bond is a
    cylinder of radius R_B between the two particles; its cross-section has
    A = π R_B², J = π R_B⁴ / 2 (twist) and I = J/2 (bending).

    Give the bonded-disk radius either as a length (``disk_radius``, m; EDEM legacy) or
    as a multiple of the smaller particle radius (``disk_radius_scale``; EDEM V2).
    """

    normal_stiffness_per_area: float = Field(gt=0, description="S_n, N/m³")
    shear_stiffness_per_area: float = Field(gt=0, description="S_t, N/m³")
    critical_normal_stress: float = Field(gt=0, description="σ_c, Pa")
    critical_shear_stress: float = Field(gt=0, description="τ_c, Pa")
    disk_radius: float | None = Field(default=None, gt=0, description="R_B, m")
    disk_radius_scale: float | None = Field(default=None, gt=0, description="R_B / min(R_i, R_j)")
    rotation_rate: Literal["relative", "liggghts_weighted"] = "relative"
    normal_stress: Literal["signed", "abs"] = "signed"
    break_on_contact_loss: bool = True
    damping_ratio: float = Field(default=0.0, ge=0.0, le=10.0, description="bond dashpot ratio")

    @model_validator(mode="after")
    def _one_radius(self):
        if (self.disk_radius is None) == (self.disk_radius_scale is None):
            raise ValueError(
                "BondSpec: give exactly one of disk_radius (m) or disk_radius_scale "
                f"(× smaller particle radius); got disk_radius={self.disk_radius}, "
                f"disk_radius_scale={self.disk_radius_scale}"
            )
        return self


class ContactOptions(_Record):
    """Global switches of the contact laws (defaults: EDEM parity, see the spec's table).

    * ``clamp_normal_force``: forbid a net attractive normal force (raises the effective
      restitution; default off so the input e is reproduced exactly).
    * ``friction_bound``: ``elastic`` bounds friction and rolling with μ F_ne; ``total``
      with μ |F_ne + F_nd|.
    * ``history_rotation``: ``project_keep_norm`` (project ξ onto the tangent plane and
      keep its length, MUSEN) or ``project`` (plain projection, LIGGGHTS).
    * ``rolling_limit_reversal``: a constant-torque rolling model may not reverse a
      particle's spin within one step (|τ| ≤ I|ω|/Δt); removes the chatter of nearly
      static particles. Not documented by EDEM; on by default.
    * ``rolling_stick``: the EDEM-standard rolling torque is integrated with a static
      (stick) branch: it acts against the spin the step's other torques would give and
      at most stops it, so a particle whose other torques stay below Σ μ_r F_ne R_i does
      not turn (``engine/laws/edem_standard.py``, ``LIMIT_STICK``). Without it packings
      creep at a rate ∝ Δt (``docs/experiments/repose.md`` §9). Off by default (the
      plain explicit law, as EDEM documents it: the bonded specimens' quick responses
      change with it, ``docs/experiments/repose.md`` §10); the standard repose and slide
      tests switch it on (their ``rolling_stick`` setting). For the EDEM-standard model
      it includes the reversal cap (``cdt`` reads only ``rolling_limit_reversal``).
    * ``mesh_merge_angle_deg``: two contacts of one particle with the same triangle mesh
      whose normals differ by less than this are one contact (the deeper is kept), so a
      gently curved, triangulated surface acts like the smooth one.
    """

    clamp_normal_force: bool = False
    friction_bound: Literal["elastic", "total"] = "elastic"
    history_rotation: Literal["project_keep_norm", "project"] = "project_keep_norm"
    rolling_limit_reversal: bool = True
    rolling_stick: bool = False
    mesh_merge_angle_deg: float = Field(default=20.0, ge=0.0, le=90.0)


def effective_youngs_modulus(a: Material, b: Material) -> float:
    """E* (Pa) of two materials: :func:`plugdem.engine.laws.effective.effective_youngs_modulus`
    of their E and ν, 1/E* = (1 − ν_a²)/E_a + (1 − ν_b²)/E_b."""
    return effective.effective_youngs_modulus(a.E, a.poisson, b.E, b.poisson)


def effective_shear_modulus(a: Material, b: Material) -> float:
    """G* (Pa) of two materials: :func:`plugdem.engine.laws.effective.effective_shear_modulus`
    of their G and ν, 1/G* = (2 − ν_a)/G_a + (2 − ν_b)/G_b."""
    return effective.effective_shear_modulus(a.G, a.poisson, b.G, b.poisson)
