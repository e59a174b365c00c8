"""A Gaussian-process surrogate of one response over the calibrated parameters.

Model (Rasmussen & Williams, *Gaussian Processes for Machine Learning*, MIT Press 2006,
ch. 2 and 4; http://gaussianprocess.org/gpml/):

    u = (θ − low)/(high − low)                   (inputs scaled to the unit box)
    z = (y − ȳ)/s_y                              (outputs standardised)
    z(u) = f(u) + ε,  f ~ GP(0, σ_f² k_ν(u, u′; ℓ)),  ε ~ N(0, σ_n²)

with k_ν the anisotropic (one length scale ℓ_j per parameter, "ARD") Matérn kernel,
ν = 5/2 by default (R&W eq. 4.17), ν = 3/2 or the squared exponential (ν → ∞) on request.
σ_f², ℓ and σ_n² maximise the log marginal likelihood (R&W eq. 5.8) from several seeded
restarts (scikit-learn's ``GaussianProcessRegressor``). The white-noise term absorbs the
seed-to-seed scatter of the runs, so the surrogate's mean is a smoothed response and
``noise_std_`` estimates that scatter in response units.

Predictions (R&W Alg. 2.1): mean μ(θ) and the *latent* standard deviation σ(θ) — the
uncertainty about the mean response at θ, without the run-to-run noise; ``include_noise``
adds σ_n² back (the spread of a new run).

Cross-validation is the surrogate's own error. ``cv="loo"`` uses the closed form of
leave-one-out for fixed hyperparameters (R&W eq. 5.12):

    μ₋ᵢ = zᵢ − [K⁻¹z]ᵢ / [K⁻¹]ᵢᵢ,   σ²₋ᵢ = 1/[K⁻¹]ᵢᵢ,   K = σ_f² k(U, U) + σ_n² I,

the prediction of run i from the others and its predictive variance as a new noisy run;
``cv=<int>`` is k-fold cross-validation with the hyperparameters re-fitted in each fold
(slower, and honest about hyperparameter uncertainty). Standardised residuals
(yᵢ − μ₋ᵢ)/σ₋ᵢ should look like N(0, 1) when the GP's error bars are right.
"""

from __future__ import annotations

import copy
import math
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_solve, solve_triangular

from plugdem.bayes._checks import (
    check_bounds,
    check_names,
    check_runs,
    min_runs,
    single_thread_blas,
)
from plugdem.bayes.errors import BayesInputError

KERNELS = ("matern52", "matern32", "rbf")

# jitter added to the kernel diagonal (standardised units) for a stable Cholesky factor
_JITTER = 1e-10


def _nan_to_none(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


@dataclass
class CrossValidation:
    """Held-out predictions of every run and their summary (response units)."""

    method: str
    actual: np.ndarray
    predicted: np.ndarray
    std: np.ndarray  # predictive std of the held-out run (latent + noise)

    @property
    def residual(self) -> np.ndarray:
        return self.actual - self.predicted

    @property
    def standardized_residual(self) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.residual / self.std

    @property
    def rmse(self) -> float:
        return float(np.sqrt(np.mean(self.residual**2)))

    @property
    def max_abs_error(self) -> float:
        return float(np.max(np.abs(self.residual)))

    @property
    def nrmse(self) -> float:
        """RMSE over the standard deviation of the responses (0 = perfect, 1 = no better
        than the mean)."""
        sd = float(np.std(self.actual))
        return self.rmse / sd if sd > 0 else math.nan

    @property
    def q2(self) -> float:
        """Predictive coefficient 1 − PRESS/SS_tot (the GP analogue of predicted R²)."""
        ss = float(np.sum((self.actual - self.actual.mean()) ** 2))
        return 1.0 - float(np.sum(self.residual**2)) / ss if ss > 0 else math.nan

    @property
    def coverage_95(self) -> float:
        """Fraction of runs inside their held-out 95 % predictive interval (≈ 0.95 when
        the surrogate's error bars are right)."""
        return float(np.mean(np.abs(self.standardized_residual) <= 1.959964))

    def to_dict(self) -> dict:
        z = self.standardized_residual
        return {
            "method": self.method,
            "n_runs": int(self.actual.size),
            "rmse": self.rmse,
            "max_abs_error": self.max_abs_error,
            "nrmse": _nan_to_none(self.nrmse),
            "q2": _nan_to_none(self.q2),
            "standardized_residual_mean": float(np.mean(z)),
            "standardized_residual_std": float(np.std(z, ddof=1)) if z.size > 1 else None,
            "coverage_95": self.coverage_95,
            "actual": self.actual.tolist(),
            "predicted": self.predicted.tolist(),
            "std": self.std.tolist(),
            "standardized_residual": z.tolist(),
        }


class GPSurrogate:
    """Gaussian-process surrogate of one response (see the module docstring).

    Parameters
    ----------
    bounds:
        (k, 2) lower and upper values of the parameters (actual units); they define the
        unit box the inputs are scaled to (runs outside the box are allowed).
    param_names, response_name:
        Names used in reports.
    kernel:
        ``"matern52"`` (default), ``"matern32"`` or ``"rbf"``.
    n_restarts:
        Extra seeded starts of the hyperparameter optimisation.
    cv:
        ``"loo"`` (closed-form leave-one-out, default), an int ≥ 2 (k-fold with
        re-fitted hyperparameters) or ``None`` (skip).
    seed:
        Seeds the optimiser restarts and the fold assignment: same data and seed → the
        same surrogate, bit for bit.
    """

    def __init__(self, bounds, *, param_names: Sequence[str] | None = None,
                 response_name: str = "y", kernel: str = "matern52", n_restarts: int = 4,
                 cv: str | int | None = "loo", seed: int = 0) -> None:
        if kernel not in KERNELS:
            raise BayesInputError(f"kernel must be one of {KERNELS}, got {kernel!r}",
                                  field="kernel")
        if cv is not None and cv != "loo" and not (isinstance(cv, int) and cv >= 2):
            raise BayesInputError(f"cv must be 'loo', an int ≥ 2 (k-fold) or None, got {cv!r}",
                                  field="cv")
        if int(n_restarts) < 0:
            raise BayesInputError(f"n_restarts must be ≥ 0, got {n_restarts}",
                                  field="n_restarts")
        self.bounds = check_bounds(bounds, param_names)
        k = self.bounds.shape[0]
        self.param_names = check_names(
            [f"x{j + 1}" for j in range(k)] if param_names is None else list(param_names),
            "parameter")
        self.response_name = str(response_name)
        self.kernel = kernel
        self.n_restarts = int(n_restarts)
        self.cv = cv
        self.seed = int(seed)

    # -- transforms -----------------------------------------------------------------
    def to_unit(self, X) -> np.ndarray:
        x = np.atleast_2d(np.asarray(X, dtype=float))
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        return (x - lo) / (hi - lo)

    def _make_kernel(self, k: int):
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Matern, WhiteKernel

        ls = np.full(k, 0.5)
        ls_bounds = (1e-2, 1e3)
        if self.kernel == "rbf":
            base = RBF(length_scale=ls, length_scale_bounds=ls_bounds)
        else:
            nu = 2.5 if self.kernel == "matern52" else 1.5
            base = Matern(length_scale=ls, length_scale_bounds=ls_bounds, nu=nu)
        return (ConstantKernel(1.0, (1e-2, 1e5)) * base
                + WhiteKernel(1e-2, noise_level_bounds=(1e-10, 1.0)))

    def _fit_gp(self, u: np.ndarray, z: np.ndarray, seed: int):
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor

        gp = GaussianProcessRegressor(kernel=self._make_kernel(u.shape[1]), alpha=_JITTER,
                                      normalize_y=False, n_restarts_optimizer=self.n_restarts,
                                      random_state=seed)
        with warnings.catch_warnings(record=True) as caught, single_thread_blas():
            warnings.simplefilter("always", ConvergenceWarning)
            gp.fit(u, z)
        # only the bound notes are kept: a restart that stops early ("lbfgs failed to
        # converge") is harmless, the best of all starts is used
        notes = sorted({str(w.message) for w in caught
                        if issubclass(w.category, ConvergenceWarning)
                        and "bound" in str(w.message)})
        return gp, notes

    def _explain(self, notes: list[str]) -> list[str]:
        """sklearn's bound warnings, said in the domain: a length scale at its upper bound
        means the response does not vary with that parameter over the box."""
        out = []
        for msg in notes:
            m = re.search(r"dimension (\d+) of parameter k1__k2__length_scale is close to "
                          r"the specified upper bound", msg)
            if m:
                name = self.param_names[int(m.group(1))]
                out.append(f"{self.response_name}: the length scale of {name!r} reached its "
                           "upper bound (1000 box widths): the response does not vary with "
                           f"{name!r} over the box (expected for an inactive parameter)")
            else:
                out.append(f"{self.response_name}: {msg}")
        return out

    # -- fitting --------------------------------------------------------------------
    def fit(self, X, y) -> GPSurrogate:
        """Fit to runs ``X`` (n × k, actual units) and responses ``y`` (n,)."""
        k = self.bounds.shape[0]
        x = check_runs(X, k, self.param_names)
        yv = np.asarray(y, dtype=float).ravel()
        if yv.size != x.shape[0]:
            raise BayesInputError(
                f"{self.response_name}: {yv.size} responses for {x.shape[0]} runs",
                field=self.response_name)
        if not np.all(np.isfinite(yv)):
            bad = (np.flatnonzero(~np.isfinite(yv)) + 1).tolist()
            raise BayesInputError(
                f"{self.response_name}: non-finite responses in rows {bad[:12]} (1-based); "
                "drop failed runs before fitting", field=self.response_name)
        if x.shape[0] < min_runs(k):
            raise BayesInputError(
                f"{self.response_name}: {x.shape[0]} runs are too few for a GP over {k} "
                f"parameters; at least {min_runs(k)} are needed (about {10 * k} recommended)",
                field=self.response_name)
        self.X_ = x
        self.y_ = yv
        self.n_runs_ = x.shape[0]
        self.y_mean_ = float(yv.mean())
        sd = float(yv.std())
        self.y_scale_ = sd if sd > 0 else 1.0
        u = self.to_unit(x)
        z = (yv - self.y_mean_) / self.y_scale_
        self.gp_, notes = self._fit_gp(u, z, self.seed)
        self._l_inv = _inverse_factor(self.gp_)
        self.warnings_ = self._explain(notes)
        if self.n_runs_ < 10 * k:
            self.warnings_.append(
                f"{self.n_runs_} runs for {k} parameters: fewer than the ~{10 * k} (10 per "
                "parameter) that Loeppky, Sacks & Welch (2009) recommend")
        kern = self.gp_.kernel_
        self.signal_std_ = float(np.sqrt(kern.k1.k1.constant_value)) * self.y_scale_
        self.length_scales_unit_ = np.atleast_1d(kern.k1.k2.length_scale).astype(float)
        self.length_scales_ = self.length_scales_unit_ * (self.bounds[:, 1] - self.bounds[:, 0])
        self.noise_std_ = float(np.sqrt(kern.k2.noise_level)) * self.y_scale_
        self.log_marginal_likelihood_ = float(self.gp_.log_marginal_likelihood_value_)
        self.cv_ = self._cross_validate(u, z) if self.cv is not None else None
        return self

    def _cross_validate(self, u: np.ndarray, z: np.ndarray) -> CrossValidation:
        if self.cv == "loo":
            kinv = cho_solve((self.gp_.L_, True), np.eye(u.shape[0]))
            d = np.diag(kinv)
            mu = z - self.gp_.alpha_ / d
            sd = np.sqrt(1.0 / d)
            method = "leave-one-out (closed form, R&W eq. 5.12, hyperparameters fixed)"
        else:
            n_folds = min(int(self.cv), u.shape[0])
            rng = np.random.default_rng(self.seed)
            fold = rng.permutation(np.arange(u.shape[0]) % n_folds)
            mu = np.empty_like(z)
            sd = np.empty_like(z)
            for f in range(n_folds):
                test = fold == f
                gp, _ = self._fit_gp(u[~test], z[~test], self.seed + 1 + f)
                m, s_lat = _latent_predict(gp, u[test])
                mu[test] = m
                sd[test] = np.sqrt(s_lat**2 + gp.kernel_.k2.noise_level)
            method = f"{n_folds}-fold (hyperparameters re-fitted per fold)"
        return CrossValidation(method=method, actual=self.y_.copy(),
                               predicted=self.y_mean_ + self.y_scale_ * mu,
                               std=self.y_scale_ * sd)

    # -- prediction -----------------------------------------------------------------
    def _check_fitted(self) -> None:
        if not hasattr(self, "gp_"):
            raise BayesInputError(f"surrogate of {self.response_name!r} is not fitted; "
                                  "call fit(X, y) first")

    def predict(self, X, return_std: bool = False, include_noise: bool = False):
        """Mean response at ``X`` (m × k, actual units); with ``return_std`` also its
        latent standard deviation σ(θ) (``include_noise`` adds the run-to-run noise)."""
        self._check_fitted()
        u = self.to_unit(X)
        if u.shape[1] != self.bounds.shape[0]:
            raise BayesInputError(
                f"X must have {self.bounds.shape[0]} columns ({self.param_names}), "
                f"got {u.shape[1]}", field="X")
        if not return_std:
            mean = self.gp_.kernel_.k1(u, self.gp_.X_train_) @ self.gp_.alpha_
            return self.y_mean_ + self.y_scale_ * mean
        m, s = _latent_predict(self.gp_, u, self._l_inv)
        if include_noise:
            s = np.sqrt(s**2 + self.gp_.kernel_.k2.noise_level)
        return self.y_mean_ + self.y_scale_ * m, self.y_scale_ * s

    def latent_covariance(self, A, B) -> np.ndarray:
        """Posterior covariance of the mean response between the rows of ``A`` and ``B``
        (actual units; R&W eq. 2.24 without the noise): k(A, B) − k(A, X) K⁻¹ k(X, B),
        in response units squared."""
        self._check_fitted()
        ua, ub = self.to_unit(A), self.to_unit(B)
        k_lat = self.gp_.kernel_.k1
        xt = self.gp_.X_train_
        va = self._l_inv @ k_lat(xt, ua)
        vb = self._l_inv @ k_lat(xt, ub)
        return self.y_scale_**2 * (k_lat(ua, ub) - va.T @ vb)

    def conditioned_on(self, X_new) -> GPSurrogate:
        """A copy conditioned on pseudo-runs at ``X_new`` whose responses equal the current
        mean ("kriging believer"), hyperparameters fixed: the mean is unchanged and σ(θ)
        shrinks near ``X_new`` as if those runs had been made. Used to spread a batch of
        active-learning proposals."""
        from sklearn.gaussian_process import GaussianProcessRegressor

        self._check_fitted()
        u_new = self.to_unit(X_new)
        z_new = (self.predict(X_new) - self.y_mean_) / self.y_scale_
        gp = GaussianProcessRegressor(kernel=self.gp_.kernel_, alpha=_JITTER, optimizer=None,
                                      normalize_y=False)
        gp.fit(np.vstack([self.gp_.X_train_, u_new]),
               np.concatenate([self.gp_.y_train_, z_new]))
        out = copy.copy(self)
        out.gp_ = gp
        out._l_inv = _inverse_factor(gp)
        return out

    def to_dict(self) -> dict:
        self._check_fitted()
        return {
            "response": self.response_name,
            "kernel": self.kernel,
            "kernel_fitted": str(self.gp_.kernel_),
            "n_runs": self.n_runs_,
            "parameters": self.param_names,
            "bounds": self.bounds.tolist(),
            "length_scales": dict(zip(self.param_names, self.length_scales_.tolist(),
                                      strict=True)),
            "length_scales_unit_box": dict(zip(self.param_names,
                                               self.length_scales_unit_.tolist(), strict=True)),
            "signal_std": self.signal_std_,
            "noise_std": self.noise_std_,
            "log_marginal_likelihood": self.log_marginal_likelihood_,
            "response_mean": self.y_mean_,
            "response_std": self.y_scale_,
            "cross_validation": self.cv_.to_dict() if self.cv_ is not None else None,
            "warnings": self.warnings_,
            "seed": self.seed,
        }


def _inverse_factor(gp) -> np.ndarray:
    n = gp.L_.shape[0]
    return solve_triangular(gp.L_, np.eye(n), lower=True, check_finite=False)


def _latent_predict(gp, u: np.ndarray, l_inv: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Mean and latent std (no white noise) of a fitted sklearn GP whose kernel is
    ``signal + WhiteKernel``, in its own (standardised) units (R&W Alg. 2.1).

    ``l_inv`` = L⁻¹ precomputed turns the triangular solve per call into a product (the
    sampler calls this thousands of times with a few points each)."""
    k_lat = gp.kernel_.k1
    k_star = k_lat(u, gp.X_train_)
    mean = k_star @ gp.alpha_
    if l_inv is None:
        v = solve_triangular(gp.L_, k_star.T, lower=True, check_finite=False)
    else:
        v = l_inv @ k_star.T
    var = k_lat.diag(u) - np.einsum("ij,ij->j", v, v)
    return mean, np.sqrt(np.clip(var, 0.0, None))
