"""Material-pair tables: the only place where parameter records become kernel arrays."""

from __future__ import annotations

import difflib
from collections.abc import Mapping, Sequence

import numpy as np

from plugdem.engine.laws import cohesion as J
from plugdem.engine.laws import table as C
from plugdem.engine.laws.effective import (
    damping_ratio,
    effective_shear_modulus,
    effective_youngs_modulus,
)
from plugdem.materials import ROLLING_MODEL_CODES, Interaction, Material


def pair_key(a: str, b: str) -> tuple[str, str]:
    """Order-independent key of a material pair."""
    return (a, b) if a <= b else (b, a)


def normalise_interactions(
    materials: Sequence[Material], interactions: Mapping[tuple[str, str], Interaction]
) -> dict[tuple[str, str], Interaction]:
    """Check names and return the interactions keyed by ordered pair names."""
    names = [m.name for m in materials]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"materials: names must be unique; repeated: {dup}")
    out: dict[tuple[str, str], Interaction] = {}
    for key, inter in interactions.items():
        if not (isinstance(key, tuple) and len(key) == 2):
            raise ValueError(f"interactions: keys must be (material, material) pairs, got {key!r}")
        for name in key:
            if name not in names:
                close = difflib.get_close_matches(str(name), names, n=1, cutoff=0.55)
                raise ValueError(
                    f"interactions: unknown material {name!r} in pair {key!r}; known: {names}"
                    + (f"; did you mean {close[0]!r}?" if close else "")
                )
        if not isinstance(inter, Interaction):
            inter = Interaction.model_validate(inter)
        k = pair_key(*key)
        if k in out and out[k] != inter:
            raise ValueError(f"interactions: pair {k} given twice with different values")
        out[k] = inter
    return out


def pair_table(
    materials: Sequence[Material], interactions: Mapping[tuple[str, str], Interaction]
) -> np.ndarray:
    """(n_mat, n_mat, N_PAIR_PARAMS) float64 table; NaN rows mark pairs without interaction.

    Columns (``engine.laws.table``): E*, G*, β (``engine.laws.effective``), μ_s, μ_r,
    rolling model code, η_r, k_r prefactor, cohesion model code, its parameter (γ or k),
    the JKR cut-off per R*^{1/3}.
    """
    n = len(materials)
    table = np.full((n, n, C.N_PAIR_PARAMS), np.nan)
    for a in range(n):
        for b in range(n):
            inter = interactions.get(pair_key(materials[a].name, materials[b].name))
            if inter is None:
                continue
            row = table[a, b]
            ma, mb = materials[a], materials[b]
            row[C.P_ESTAR] = effective_youngs_modulus(ma.E, ma.poisson, mb.E, mb.poisson)
            row[C.P_GSTAR] = effective_shear_modulus(ma.G, ma.poisson, mb.G, mb.poisson)
            row[C.P_BETA] = damping_ratio(inter.restitution)
            row[C.P_MU_S] = inter.static_friction
            row[C.P_MU_R] = inter.rolling_friction
            model = inter.rolling_model if inter.rolling_friction > 0 else "none"
            row[C.P_ROLL_MODEL] = ROLLING_MODEL_CODES[model]
            row[C.P_ETA_R] = inter.rolling_damping
            row[C.P_KR_FACTOR] = inter.rolling_stiffness_factor
            coh = inter.cohesion
            row[C.P_COH_MODEL] = J.COHESION_MODEL_CODES[coh]
            row[C.P_COH_PARAM] = (inter.surface_energy if coh == "jkr"
                                  else inter.cohesion_energy_density)
            # δ_c scales as R*^{1/3}: store δ_c(R* = 1 m), so the kernel takes one cbrt
            row[C.P_COH_CUT] = (J.jkr_cutoff_overlap(1.0, row[C.P_ESTAR], inter.surface_energy)
                                if coh == "jkr" else 0.0)
    return table
