"""Input checks shared by the Bayesian modules (messages for people, one error type)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from plugdem.bayes.errors import BayesInputError


def check_bounds(bounds, names: Sequence[str] | None = None) -> np.ndarray:
    """``bounds`` as a (k, 2) float array of finite (low, high) with low < high."""
    try:
        b = np.asarray(bounds, dtype=float)
    except (TypeError, ValueError) as exc:
        raise BayesInputError(f"bounds must be numbers (low, high) per parameter: {exc}",
                              field="bounds") from None
    if b.ndim == 1 and b.size == 2:
        b = b[None, :]
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] == 0:
        raise BayesInputError(
            f"bounds must be one (low, high) pair per parameter, shape (k, 2); got shape "
            f"{b.shape}", field="bounds")
    names = list(names) if names is not None else [f"x{j + 1}" for j in range(b.shape[0])]
    if len(names) != b.shape[0]:
        raise BayesInputError(
            f"{len(names)} parameter names but {b.shape[0]} (low, high) bounds",
            field="bounds")
    for j, (lo, hi) in enumerate(b):
        if not (np.isfinite(lo) and np.isfinite(hi)):
            raise BayesInputError(f"bounds of {names[j]!r} must be finite, got ({lo}, {hi})",
                                  field=names[j])
        if not lo < hi:
            raise BayesInputError(
                f"bounds of {names[j]!r} need low < high, got low = {lo}, high = {hi}",
                field=names[j])
    return b


def check_names(names: Sequence[str], what: str) -> list[str]:
    names = [str(n) for n in names]
    if not names:
        raise BayesInputError(f"at least one {what} name is needed", field=what)
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise BayesInputError(f"duplicate {what} names: {dup}", field=what)
    return names


def check_runs(X, k: int, names: Sequence[str]) -> np.ndarray:
    """``X`` as an (n, k) finite float array (one row per run, actual units)."""
    try:
        x = np.asarray(X, dtype=float)
    except (TypeError, ValueError) as exc:
        raise BayesInputError(f"X must be numeric, one row per run: {exc}", field="X") from None
    if x.ndim == 1 and k == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[1] != k:
        raise BayesInputError(
            f"X must have one column per parameter ({k}: {list(names)}); got shape {x.shape}",
            field="X")
    bad = np.flatnonzero(~np.all(np.isfinite(x), axis=1))
    if bad.size:
        raise BayesInputError(
            f"X has non-finite parameter values in rows {(bad + 1).tolist()[:12]} (1-based); "
            "every run must state its parameters", field="X")
    return x


def min_runs(k: int) -> int:
    """The fewest runs a k-parameter GP is fitted from: k + 3.

    The anisotropic kernel has k + 2 hyperparameters (k length scales, amplitude,
    noise); with fewer than k + 3 runs they are not determined at all. Loeppky, Sacks &
    Welch (2009, *Technometrics* 51:366) recommend about 10 k runs; fewer is allowed but
    reported as a warning.
    """
    return k + 3


def single_thread_blas():
    """A context in which BLAS runs on one thread.

    The matrices here are small (tens to hundreds of runs); OpenBLAS's threads cost more
    than they save on them and, on a loaded machine, spin against each other: one GP
    log-likelihood evaluation over 36 runs was measured at 32 ms with 2 BLAS threads and
    2.9 ms with one (2-core machine under load).
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")
