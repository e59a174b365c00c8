"""Two-level orthogonal arrays for Plackett-Burman designs (N = 4 … 48 runs).

pyDOE3's ``pbdesign`` covers only N = 2^e, 12·2^e and 20·2^e runs, so N = 28, 36 and 44
(needed for 24–27, 32–35 and 40–43 factors) are built here, and for uniformity every
size is built the classical way:

* N − 1 prime (8, 12, 20, 24, 32, 44, 48): Paley's construction I. The first row is the
  quadratic-residue sequence of GF(N−1), the other rows its cyclic shifts, and a last
  row of −1. These are exactly the cyclic generators tabulated by Plackett & Burman
  (1946), *Biometrika* 33:305–325 (e.g. N = 12: ``+ + − + + + − − − + −``).
* N = 28, 36: Paley's construction II from GF(13) and GF(17).
* N = 16, 40: Sylvester doubling of the 8- and 20-run arrays, as Plackett & Burman did.

Each returned array has N rows and N − 1 columns of ±1, every column balanced and
every pair of columns orthogonal (``H.T @ H == N·I``); tests check this for every N.
"""

from __future__ import annotations

import numpy as np

PB_RUN_SIZES: tuple[int, ...] = (4, 8, 12, 16, 20, 24, 28, 32, 36, 40, 44, 48)


def _legendre(q: int) -> np.ndarray:
    """χ(i) for i = 0…q−1 over the prime q: +1 residue, −1 non-residue, 0 at i = 0."""
    chi = -np.ones(q, dtype=int)
    chi[0] = 0
    for i in range(1, q):
        chi[(i * i) % q] = 1
    return chi


def _is_prime(n: int) -> bool:
    return n >= 2 and all(n % d for d in range(2, int(n**0.5) + 1))


def _paley_one(n_runs: int) -> np.ndarray:
    """PB cyclic array for N with q = N − 1 prime, q ≡ 3 (mod 4)."""
    q = n_runs - 1
    generator = _legendre(q)
    generator[0] = 1
    rows = [np.roll(generator, shift) for shift in range(q)]
    rows.append(-np.ones(q, dtype=int))
    return np.array(rows, dtype=int)


def _paley_two(n_runs: int) -> np.ndarray:
    """Hadamard array of order N = 2(q + 1), q ≡ 1 (mod 4) prime, normalised."""
    q = n_runs // 2 - 1
    chi = _legendre(q)
    jacobsthal = np.array([[chi[(j - i) % q] for j in range(q)] for i in range(q)])
    conference = np.zeros((q + 1, q + 1), dtype=int)
    conference[0, 1:] = 1
    conference[1:, 0] = 1
    conference[1:, 1:] = jacobsthal
    h = np.kron(conference, np.array([[1, 1], [1, -1]])) + np.kron(
        np.eye(q + 1, dtype=int), np.array([[1, -1], [-1, -1]])
    )
    return _drop_unit_column(h)


def _drop_unit_column(h: np.ndarray) -> np.ndarray:
    """Make column 0 all +1 by flipping rows, then drop it: N − 1 balanced columns."""
    h = h * h[:, :1]
    return h[:, 1:]


def _with_unit_column(a: np.ndarray) -> np.ndarray:
    return np.column_stack([np.ones(a.shape[0], dtype=int), a])


def plackett_burman_array(n_runs: int) -> np.ndarray:
    """The N × (N − 1) Plackett-Burman array of ±1 (int) for ``n_runs`` in 4…48.

    Raises ``ValueError`` for sizes that are not a multiple of 4 in that range.
    """
    if n_runs not in PB_RUN_SIZES:
        raise ValueError(
            f"Plackett-Burman designs here have N in {PB_RUN_SIZES} runs, got {n_runs}"
        )
    if n_runs == 4:
        return np.array([[1, 1, -1], [-1, 1, 1], [1, -1, 1], [-1, -1, -1]], dtype=int)
    q = n_runs - 1
    if _is_prime(q) and q % 4 == 3:
        return _paley_one(n_runs)
    half = n_runs // 2 - 1
    if _is_prime(half) and half % 4 == 1:
        return _paley_two(n_runs)
    # Sylvester doubling of the half-size array (16 = 2·8, 40 = 2·20)
    h = _with_unit_column(plackett_burman_array(n_runs // 2))
    doubled = np.block([[h, h], [h, -h]])
    return _drop_unit_column(doubled)
