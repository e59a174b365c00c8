"""The Bayesian calibration in one call: surrogate → posterior → sensitivity → figures.

:func:`calibrate_bayes` is what a campaign's ``bayes`` stage calls with the runs from
its store: X (parameters of each finished run, actual units), Y (their responses), the
measured targets with their spreads, and the prior bounds. It fits one
:class:`~plugdem.bayes.surrogate.GPSurrogate` per response, samples the posterior of
:mod:`plugdem.bayes.posterior` against the targeted responses, computes Sobol' indices
of every surrogate (:mod:`plugdem.bayes.sensitivity`), optionally proposes new runs
(:mod:`plugdem.bayes.active_learning`), and returns a :class:`BayesResult` that writes
JSON, NPZ and PNG files.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

from plugdem.bayes._checks import check_bounds, check_names, check_runs, min_runs
from plugdem.bayes.active_learning import acquisition, propose
from plugdem.bayes.errors import BayesInputError
from plugdem.bayes.posterior import (
    LogPosterior,
    Posterior,
    check_sampler_settings,
    make_priors,
    sample_posterior,
)
from plugdem.bayes.sensitivity import (
    SensitivityComparison,
    SobolIndices,
    check_n_base,
    compare_with_screening,
    surrogate_sobol,
)
from plugdem.bayes.surrogate import GPSurrogate


def _versions() -> dict[str, str]:
    out = {}
    for pkg in ("plugdem", "scikit-learn", "emcee", "SALib", "corner", "numpy", "scipy"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def _jsonable(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        f = float(v)
        return f if math.isfinite(f) else None
    return v


@dataclass
class BayesResult:
    """Everything the Bayesian calibration found (see :func:`calibrate_bayes`)."""

    param_names: list[str]
    response_names: list[str]
    targeted: list[str]
    bounds: np.ndarray
    targets: dict[str, float]
    spreads: dict[str, float]
    surrogates: dict[str, GPSurrogate]
    log_posterior: LogPosterior
    posterior: Posterior
    sobol: dict[str, SobolIndices]
    comparisons: dict[str, SensitivityComparison]
    posterior_predictive: dict[str, dict[str, dict[str, float]]]
    # {"parameters": {...}, "variance_reduction": a(x) before any of the batch is run}
    proposals: list[dict[str, Any]]
    dropped_runs: dict[str, list[int]]
    settings: dict[str, Any]
    param_units: dict[str, str] = field(default_factory=dict)
    response_units: dict[str, str] = field(default_factory=dict)
    truth: list[float] | None = None
    warnings: list[str] = field(default_factory=list)
    versions: dict[str, str] = field(default_factory=_versions)

    @property
    def not_identified(self) -> list[str]:
        return self.posterior.not_identified

    def propose(self, n: int, seed: int = 0, pool_size: int = 500) -> list[dict[str, float]]:
        """``n`` new parameter sets to simulate (:func:`plugdem.bayes.active_learning.propose`)."""
        return propose(n, self.log_posterior, self.posterior.samples, pool_size=pool_size,
                       seed=seed)

    def to_dict(self) -> dict:
        d = {
            "method": "GP surrogate + emcee posterior (plugdem.bayes)",
            "parameters": self.param_names,
            "param_units": self.param_units,
            "responses": self.response_names,
            "response_units": self.response_units,
            "targeted": self.targeted,
            "bounds": {n: list(b) for n, b in zip(self.param_names, self.bounds.tolist(),
                                                   strict=True)},
            "targets": self.targets,
            "spreads": self.spreads,
            "surrogates": {n: s.to_dict() for n, s in self.surrogates.items()},
            "posterior": self.posterior.to_dict(),
            "posterior_predictive": self.posterior_predictive,
            "sobol": {n: s.to_dict() for n, s in self.sobol.items()},
            "comparison_with_screening": {n: c.to_dict() for n, c in self.comparisons.items()},
            "proposals": self.proposals,
            "dropped_runs": self.dropped_runs,
            "truth": (dict(zip(self.param_names, self.truth, strict=True))
                      if self.truth is not None else None),
            "truth_in_ci95": (dict(zip(self.param_names,
                                       self.posterior.covers(self.truth).tolist(),
                                       strict=True))
                              if self.truth is not None else None),
            "settings": self.settings,
            "warnings": self.warnings,
            "versions": self.versions,
        }
        return _jsonable(d)

    def summary(self) -> str:
        """A short plain-text report (Markdown tables)."""
        p = self.posterior
        lines = ["| parameter | mean | median | MAP | 68 % CI | 95 % CI | sd/prior sd | "
                 "identified |", "|---|---|---|---|---|---|---|---|"]
        for r in p.summary_rows():
            unit = self.param_units.get(r["parameter"], "")
            name = f"{r['parameter']} ({unit})" if unit else r["parameter"]
            lines.append(
                f"| {name} | {r['mean']:.4g} | {r['median']:.4g} | {r['map']:.4g} | "
                f"{r['ci68'][0]:.4g} – {r['ci68'][1]:.4g} | "
                f"{r['ci95'][0]:.4g} – {r['ci95'][1]:.4g} | {r['contraction']:.2f} | "
                f"{'yes' if r['identified'] else 'NO'} |")
        for i in p.identifiability:
            if not i.identified:
                lines.append(f"- {i.parameter}: {i.reason}")
        n_con = sum(bool(d["constrained"]) for d in p.directions)
        lines.append(f"\nconstrained principal directions: {n_con} of {len(p.directions)} "
                     "(contraction "
                     + ", ".join(f"{d['contraction']:.2f}" for d in p.directions) + ")")
        d = p.diagnostics
        lines.append(
            f"\nMCMC: {d.n_walkers} walkers × {d.n_steps} steps ({d.moves}), burn-in "
            f"{d.burn_in}, thin {d.thin} → {d.n_samples} samples; acceptance "
            f"{d.acceptance_fraction_mean:.2f}; τ_max "
            f"{max(d.autocorr_time.values()):.1f} ({d.steps_per_autocorr_time:.0f} τ); "
            f"ESS ≈ {d.effective_sample_size:.0f}; converged: {d.converged}")
        for name, s in self.surrogates.items():
            cv = s.cv_
            if cv is not None:
                lines.append(f"surrogate {name}: {cv.method.split(' (')[0]} RMSE "
                             f"{cv.rmse:.3g}, max |e| {cv.max_abs_error:.3g}, Q² {cv.q2:.4f}, "
                             f"noise sd {s.noise_std_:.3g}")
        for w in self.warnings:
            if " is not identified: " not in w:  # already listed under the table
                lines.append(f"warning: {w}")
        return "\n".join(lines)

    def save(self, directory: str | os.PathLike, stem: str = "bayes",
             plots: bool = True) -> dict[str, str]:
        """Write ``<stem>.json`` (everything in :meth:`to_dict`), ``<stem>_samples.npz``
        (samples, log posterior, full chain) and, with ``plots``, the corner, LOO, Sobol
        and trace figures as PNG. Returns {kind: path}."""
        from plugdem.bayes import plots as bp

        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        paths: dict[str, str] = {}
        npz = d / f"{stem}_samples.npz"
        tmp = d / f".{stem}_samples.npz.tmp"
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, samples=self.posterior.samples,
                                log_posterior=self.posterior.log_prob,
                                chain=self.posterior.chain,
                                chain_log_posterior=self.posterior.chain_log_prob,
                                param_names=np.array(self.param_names))
        os.replace(tmp, npz)
        paths["npz"] = str(npz)
        if plots:
            paths["corner"] = str(bp.plot_corner(self.posterior, d / f"{stem}_corner.png",
                                                 truths=self.truth,
                                                 param_units=self.param_units))
            paths["loo"] = str(bp.plot_loo(list(self.surrogates.values()),
                                           d / f"{stem}_loo.png",
                                           response_units=self.response_units))
            names = list(self.sobol)
            comps = [self.comparisons.get(n) for n in names]
            paths["sobol"] = str(bp.plot_sobol([self.sobol[n] for n in names],
                                               d / f"{stem}_sobol.png",
                                               comparisons=comps if any(comps) else None))
            paths["traces"] = str(bp.plot_traces(self.posterior, d / f"{stem}_traces.png",
                                                 param_units=self.param_units))
        js = d / f"{stem}.json"
        data = self.to_dict()
        data["files"] = {k: Path(v).name for k, v in paths.items()}
        tmp = d / f".{stem}.json.tmp"
        tmp.write_text(json.dumps(data, indent=2, ensure_ascii=False))
        os.replace(tmp, js)
        paths["json"] = str(js)
        return paths


def _per_response(values, response_names: list[str], what: str) -> dict[str, float | None]:
    """A sequence (one per response, None = not targeted) or a mapping {response: value}."""
    if values is None:
        raise BayesInputError(f"{what} are required", field=what)
    if isinstance(values, Mapping):
        unknown = sorted(set(values) - set(response_names))
        if unknown:
            raise BayesInputError(f"{what} name unknown responses {unknown}; responses are "
                                  f"{response_names}", field=what)
        return {n: (None if values.get(n) is None else float(values[n]))
                for n in response_names}
    vals = list(np.atleast_1d(np.asarray(values, dtype=object)))
    if len(vals) != len(response_names):
        raise BayesInputError(
            f"{len(vals)} {what} for {len(response_names)} responses {response_names}; give "
            f"one per response (None for a response without a target) or a mapping "
            f"{{response: value}}", field=what)
    return {n: (None if v is None else float(v)) for n, v in zip(response_names, vals,
                                                                 strict=True)}


def _screenings(screening, response_names: list[str]) -> dict[str, Any]:
    if screening is None:
        return {}
    if isinstance(screening, Mapping) and screening and all(
            k in response_names for k in screening) and not all(
            isinstance(v, int | float) for v in screening.values()):
        return dict(screening)
    return {n: screening for n in response_names}


def calibrate_bayes(X, Y, response_names: Sequence[str], param_names: Sequence[str], bounds,
                    targets, spreads, seed: int = 0, n_walkers: int = 32,
                    n_steps: int = 2000, *,
                    priors: Mapping[str, tuple[float, float]] | None = None,
                    kernel: str = "matern52", cv: str | int = "loo", n_restarts: int = 4,
                    moves: str = "de", burn_in: int | str = "auto", thin: int | str = "auto",
                    identifiability_threshold: float = 0.7,
                    include_surrogate_variance: bool = True, sobol_n: int = 4096,
                    screening=None, n_propose: int = 0, truth: Sequence[float] | None = None,
                    param_units: Mapping[str, str] | None = None,
                    response_units: Mapping[str, str] | None = None) -> BayesResult:
    """Bayesian calibration of ``param_names`` against measured ``targets``.

    Parameters
    ----------
    X:
        (n, k) parameter values of the runs, actual units, columns in ``param_names``
        order.
    Y:
        (n, m) responses of the runs, columns in ``response_names`` order; a non-finite
        value (failed run) drops that run from that response's surrogate only.
    bounds:
        (k, 2) prior bounds (low < high); the unit box of the surrogates and the support
        of the priors.
    targets, spreads:
        Measured value and its standard deviation (> 0) per response: sequences of length
        m (None for responses without a target: they get a surrogate and Sobol' indices
        but stay out of the likelihood) or mappings {response: value}.
    seed:
        Seeds the GP restarts, the walkers, the sampler, Sobol' sampling and proposals:
        same inputs and seed → the same result, bit for bit.
    n_walkers, n_steps, moves, burn_in, thin, identifiability_threshold:
        See :func:`plugdem.bayes.posterior.sample_posterior`.
    priors:
        {parameter: (mean, std)} for normal priors truncated to the bounds; others uniform.
    kernel, cv, n_restarts:
        See :class:`plugdem.bayes.surrogate.GPSurrogate`.
    sobol_n:
        Sobol' base sample size N (power of two); 0 skips the sensitivity analysis.
    screening:
        A screening ranking (a ``plugdem.doe`` ``ScreeningTable`` or {parameter: %}) to
        set beside the Sobol' indices of every response, or {response: ranking}.
    n_propose:
        Number of new runs to propose (:mod:`plugdem.bayes.active_learning`).
    truth:
        Known true parameters (tests, synthetic studies): drawn in the corner plot and
        checked against the 95 % intervals.
    """
    pnames = check_names(param_names, "parameter")
    rnames = check_names(response_names, "response")
    b = check_bounds(bounds, pnames)
    k, m = len(pnames), len(rnames)
    x = check_runs(X, k, pnames)
    try:
        y = np.asarray(Y, dtype=float)
    except (TypeError, ValueError) as exc:
        raise BayesInputError(f"Y must be numeric: {exc}", field="Y") from None
    if y.ndim == 1 and m == 1:
        y = y[:, None]
    if y.ndim != 2 or y.shape != (x.shape[0], m):
        raise BayesInputError(
            f"Y must have one row per run ({x.shape[0]}) and one column per response "
            f"({m}: {rnames}); got shape {y.shape}", field="Y")
    tgt = _per_response(targets, rnames, "targets")
    spr = _per_response(spreads, rnames, "spreads")
    targeted = [n for n in rnames if tgt[n] is not None]
    if not targeted:
        raise BayesInputError("no response has a target; give at least one", field="targets")
    for n in targeted:
        if spr[n] is None:
            raise BayesInputError(f"response {n!r} has a target but no spread", field=n)
    if truth is not None:
        truth = [float(v) for v in truth]
        if len(truth) != k:
            raise BayesInputError(f"truth needs {k} values ({pnames}), got {len(truth)}",
                                  field="truth")
    prior_list = make_priors(b, pnames, priors)
    # settings checked before the (slower) fits
    check_sampler_settings(n_walkers, n_steps, k, moves, identifiability_threshold)
    if sobol_n:
        check_n_base(sobol_n)
    if int(n_propose) < 0:
        raise BayesInputError(f"n_propose must be ≥ 0, got {n_propose}", field="n_propose")
    warnings: list[str] = []

    surrogates: dict[str, GPSurrogate] = {}
    dropped: dict[str, list[int]] = {}
    for r, name in enumerate(rnames):
        ok = np.isfinite(y[:, r])
        dropped[name] = (np.flatnonzero(~ok) + 1).tolist()
        if int(ok.sum()) < min_runs(k):
            raise BayesInputError(
                f"response {name!r} has {int(ok.sum())} finite runs; a GP over {k} "
                f"parameters needs at least {min_runs(k)} (about {10 * k} recommended)",
                field=name)
        if dropped[name]:
            warnings.append(f"{name}: {len(dropped[name])} runs without a finite value "
                            f"dropped (rows {dropped[name][:12]})")
        s = GPSurrogate(b, param_names=pnames, response_name=name, kernel=kernel,
                        n_restarts=n_restarts, cv=cv, seed=seed).fit(x[ok], y[ok, r])
        warnings.extend(s.warnings_)
        surrogates[name] = s

    lp = LogPosterior([surrogates[n] for n in targeted], [tgt[n] for n in targeted],
                      [spr[n] for n in targeted], prior_list,
                      include_surrogate_variance=include_surrogate_variance)
    post = sample_posterior(lp, n_walkers=n_walkers, n_steps=n_steps, seed=seed,
                            burn_in=burn_in, thin=thin, moves=moves,
                            identifiability_threshold=identifiability_threshold)
    warnings.extend(post.diagnostics.warnings)
    for i in post.identifiability:
        if not i.identified:
            warnings.append(f"{i.parameter} is not identified: {i.reason}")
    if len(targeted) < k:
        m_t = len(targeted)
        warnings.append(f"{m_t} targeted response{'s' if m_t > 1 else ''} for {k} "
                        f"parameters: at most {m_t} combination{'s' if m_t > 1 else ''} of "
                        "the parameters can be pinned down")

    predictive: dict[str, dict[str, dict[str, float]]] = {}
    for label, theta in (("map", post.map), ("mean", post.mean), ("median", post.median)):
        predictive[label] = {}
        for n in rnames:
            mu, sd = surrogates[n].predict(theta[None, :], return_std=True)
            predictive[label][n] = {"predicted": float(mu[0]), "surrogate_std": float(sd[0]),
                                    "target": tgt[n], "spread": spr[n]}

    sobol: dict[str, SobolIndices] = {}
    comparisons: dict[str, SensitivityComparison] = {}
    if sobol_n:
        screens = _screenings(screening, rnames)
        for n in rnames:
            sobol[n] = surrogate_sobol(surrogates[n], n_base=sobol_n, seed=seed)
            if n in screens:
                comparisons[n] = compare_with_screening(sobol[n], screens[n])

    proposals: list[dict[str, Any]] = []
    if n_propose:
        picked = propose(n_propose, lp, post.samples, seed=seed)
        pool = post.samples[np.random.default_rng(seed).choice(
            post.samples.shape[0], size=min(500, post.samples.shape[0]), replace=False)]
        scores = acquisition(np.array([[q[v] for v in pnames] for q in picked]), pool,
                             lp.surrogates, lp.spreads)
        proposals = [{"parameters": q, "variance_reduction": float(a)}
                     for q, a in zip(picked, scores, strict=True)]

    settings = {"seed": int(seed), "n_walkers": int(n_walkers), "n_steps": int(n_steps),
                "kernel": kernel, "cv": cv, "n_restarts": int(n_restarts), "moves": moves,
                "burn_in": burn_in, "thin": thin,
                "identifiability_threshold": identifiability_threshold,
                "include_surrogate_variance": bool(include_surrogate_variance),
                "sobol_n": int(sobol_n), "n_propose": int(n_propose), "n_runs": int(x.shape[0]),
                "priors": {p.name: p.to_dict() for p in prior_list}}
    return BayesResult(
        param_names=pnames, response_names=rnames, targeted=targeted, bounds=b,
        targets={n: tgt[n] for n in targeted}, spreads={n: spr[n] for n in targeted},
        surrogates=surrogates, log_posterior=lp, posterior=post, sobol=sobol,
        comparisons=comparisons, posterior_predictive=predictive, proposals=proposals,
        dropped_runs=dropped, settings=settings, param_units=dict(param_units or {}),
        response_units=dict(response_units or {}), truth=truth, warnings=warnings)
