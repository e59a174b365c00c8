"""Layout of the material-pair table the contact laws read, and the model codes.

``plugdem.engine.params.pair_table`` fills one row per material pair (a
``(n_mat, n_mat, N_PAIR_PARAMS)`` float64 array; NaN rows: pairs without an
interaction); the contact pass reads the columns below. Adding a material adds rows,
never a branch in a kernel.
"""

from __future__ import annotations

from numba import njit

#: E* (Pa), G* (Pa), β (≤ 0), μ_s, μ_r, rolling model code, EPSD η_r, EPSD k_r prefactor
P_ESTAR, P_GSTAR, P_BETA, P_MU_S, P_MU_R, P_ROLL_MODEL, P_ETA_R, P_KR_FACTOR = range(8)
#: cohesion (:mod:`plugdem.engine.laws.cohesion`): model code, its parameter (JKR γ J/m²,
#: SJKR k J/m³) and, for JKR, the cut-off overlap per R*^{1/3}: δ_c = P_COH_CUT · R*^{1/3}
P_COH_MODEL, P_COH_PARAM, P_COH_CUT = 8, 9, 10
N_PAIR_PARAMS = 11

#: rolling model codes (column ``P_ROLL_MODEL``; the names are those of
#: ``materials.ROLLING_MODEL_CODES``): none, EDEM standard (:mod:`.edem_standard`),
#: LIGGGHTS ``cdt`` (:mod:`.cdt`), elastic–plastic spring–dashpot (:mod:`.epsd`)
ROLL_NONE, ROLL_EDEM, ROLL_CDT, ROLL_EPSD = 0, 1, 2, 3


@njit(cache=True, inline="always")
def pair_params(table, a, b):
    """The parameters of material pair (a, b) as the tuple the laws take: (E*, G*, β,
    μ_s, rolling model code, μ_r, η_r, k_r prefactor, cohesion model code, its γ or k).
    A tuple, so a call stays short (CPython passes a call of more than 30 arguments as
    ``*args``, which numba cannot inline)."""
    return (table[a, b, P_ESTAR], table[a, b, P_GSTAR], table[a, b, P_BETA],
            table[a, b, P_MU_S], table[a, b, P_ROLL_MODEL], table[a, b, P_MU_R],
            table[a, b, P_ETA_R], table[a, b, P_KR_FACTOR], table[a, b, P_COH_MODEL],
            table[a, b, P_COH_PARAM])
