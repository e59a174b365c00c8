"""The posterior of the contact parameters given measured targets, by ensemble MCMC.

Model. For parameters θ (k of them) and targeted responses r = 1…m with measured value
t_r ± s_r (s_r the standard deviation of the laboratory measurement),

    log p(θ | t) = log π(θ) + Σ_r log N(t_r | μ_r(θ), s_r² + σ_r(θ)²) + const

with μ_r, σ_r the Gaussian-process surrogate's mean and latent standard deviation
(:mod:`plugdem.bayes.surrogate`). Adding σ_r² to the variance integrates the surrogate's
own uncertainty out of the likelihood (Kennedy & O'Hagan 2001, *J. R. Stat. Soc. B*
63:425, §4; for a GP this is exact for each response separately): where the surrogate
has not seen runs, the likelihood is wider, not falsely sharp. The responses' errors
are taken as independent; no model-discrepancy term is added (the simulation is taken
to be able to match the test exactly at the right θ).

Priors π are uniform on the bounds by default, or normal N(m_j, s_j²) truncated to the
bounds for parameters given a (mean, std).

Sampling. emcee's affine-invariant ensemble sampler (Foreman-Mackey et al. 2013,
*PASP* 125:306, doi:10.1086/670067), walkers drawn from the prior inside the bounds,
the random state seeded; moves: differential evolution (80 %) + DE snooker (20 %)
(ter Braak & Vrugt 2008, *Stat. Comput.* 18:435), the mixture emcee's documentation
suggests for ridges and several modes, or emcee's default stretch move.

Burn-in and thinning ("auto"). τ_j is the integrated autocorrelation time of parameter j
(emcee's estimator, Sokal's window with c = 5), estimated on the second half of the
chain; burn-in = max(⌈5 τ_max⌉, n_steps/4), at most n_steps/2; thin = max(1, ⌊τ_min/2⌋).
The chain is called converged when n_steps ≥ 50 τ_max (emcee's guideline for a reliable τ);
otherwise the result carries a warning. The effective sample size is
n_walkers (n_steps − burn-in) / τ_max.

Point estimates: mean, median, and the MAP — the kept sample with the highest
log posterior, polished by L-BFGS-B inside the bounds (kept only if it improves).
Intervals: equal-tailed 68 % and 95 % credible intervals (quantiles 16/84 and 2.5/97.5).

Identifiability (per parameter j). The contraction ratio
ρ_j = sd_post(θ_j) / sd_prior(θ_j). A posterior that is uniform over a fraction f of a
uniform prior's range has ρ = f, so ρ > ρ* (default ρ* = 0.7) means the targets exclude
less than about 30 % of the prior range: the parameter is reported **not identified**.
Jointly: the principal directions v_i of the posterior covariance in prior-standardised
coordinates (θ_j / sd_prior) have contractions √λ_i; a direction with √λ_i > ρ* is a
combination of parameters the targets leave free (a ridge), and a parameter loading on
it by |v_ij| ≥ 0.5 is also reported not identified ("only a combination is
identified"), even when its own marginal is a little narrower than ρ*. With m targeted
responses at most m directions can be constrained. Also reported: the
Kolmogorov-Smirnov distance D between the marginal posterior and the prior marginal
(0 = the same distribution; a non-identified parameter with a large D has a posterior of
a different *shape*, e.g. two separate modes), and each parameter's strongest posterior
correlation (|r| ≥ 0.9 is named as a trade-off).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats

from plugdem.bayes._checks import check_bounds, check_names, single_thread_blas
from plugdem.bayes.errors import BayesInputError

MOVES = ("de", "stretch")


@dataclass(frozen=True)
class Prior:
    """Prior of one parameter on [low, high]: uniform, or N(mean, std²) truncated to
    the bounds when ``mean`` and ``std`` are given."""

    name: str
    low: float
    high: float
    mean: float | None = None
    std: float | None = None

    def __post_init__(self) -> None:
        if not self.low < self.high:
            raise BayesInputError(f"prior of {self.name!r} needs low < high, got "
                                  f"({self.low}, {self.high})", field=self.name)
        if (self.mean is None) != (self.std is None):
            raise BayesInputError(f"normal prior of {self.name!r} needs both mean and std",
                                  field=self.name)
        if self.std is not None and not (math.isfinite(self.std) and self.std > 0):
            raise BayesInputError(f"prior std of {self.name!r} must be > 0, got {self.std}",
                                  field=self.name)
        if self.mean is not None and not math.isfinite(self.mean):
            raise BayesInputError(f"prior mean of {self.name!r} must be finite, got "
                                  f"{self.mean}", field=self.name)

    @property
    def kind(self) -> str:
        return "uniform" if self.mean is None else "normal"

    def _dist(self):
        if self.kind == "uniform":
            return stats.uniform(self.low, self.high - self.low)
        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        return stats.truncnorm(a, b, loc=self.mean, scale=self.std)

    def logpdf(self, x: np.ndarray) -> np.ndarray:
        """Log density up to a constant; −inf outside [low, high]."""
        x = np.asarray(x, dtype=float)
        inside = (x >= self.low) & (x <= self.high)
        if self.kind == "uniform":
            out = np.zeros_like(x)
        else:
            out = -0.5 * ((x - self.mean) / self.std) ** 2
        return np.where(inside, out, -np.inf)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return np.asarray(self._dist().rvs(size=n, random_state=rng), dtype=float)

    def cdf(self, x):
        return self._dist().cdf(x)

    @property
    def prior_std(self) -> float:
        return float(self._dist().std())

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "low": self.low, "high": self.high,
                "mean": self.mean, "std": self.std, "prior_std": self.prior_std}


def make_priors(bounds, param_names: Sequence[str],
                normal: Mapping[str, tuple[float, float]] | None = None) -> list[Prior]:
    """Uniform priors on ``bounds``; parameters named in ``normal`` get N(mean, std²)
    truncated to their bounds."""
    names = check_names(param_names, "parameter")
    b = check_bounds(bounds, names)
    normal = dict(normal or {})
    unknown = sorted(set(normal) - set(names))
    if unknown:
        raise BayesInputError(f"normal priors given for unknown parameters {unknown}; "
                              f"parameters are {names}", field="priors")
    out = []
    for name, (lo, hi) in zip(names, b, strict=True):
        if name in normal:
            try:
                m, s = (float(v) for v in normal[name])
            except (TypeError, ValueError):
                raise BayesInputError(
                    f"normal prior of {name!r} must be (mean, std), got {normal[name]!r}",
                    field=name) from None
            out.append(Prior(name, float(lo), float(hi), m, s))
        else:
            out.append(Prior(name, float(lo), float(hi)))
    return out


class LogPosterior:
    """log p(θ | t) of the module docstring, vectorised over rows of θ.

    Parameters
    ----------
    surrogates:
        Fitted :class:`~plugdem.bayes.surrogate.GPSurrogate`, one per targeted response.
    targets, spreads:
        Measured value t_r and its standard deviation s_r > 0 per surrogate.
    priors:
        One :class:`Prior` per parameter, in the surrogates' parameter order.
    include_surrogate_variance:
        Add σ_r(θ)² to the likelihood variance (default; switch off only to study its
        effect).
    """

    def __init__(self, surrogates: Sequence, targets: Sequence[float],
                 spreads: Sequence[float], priors: Sequence[Prior], *,
                 include_surrogate_variance: bool = True) -> None:
        self.surrogates = list(surrogates)
        if not self.surrogates:
            raise BayesInputError("at least one targeted response is needed", field="targets")
        self.targets = np.asarray(targets, dtype=float).ravel()
        self.spreads = np.asarray(spreads, dtype=float).ravel()
        m = len(self.surrogates)
        names = [s.response_name for s in self.surrogates]
        if self.targets.size != m or self.spreads.size != m:
            raise BayesInputError(
                f"{self.targets.size} targets and {self.spreads.size} spreads for {m} "
                f"targeted responses {names}; give one of each per response", field="targets")
        for r, name in enumerate(names):
            if not math.isfinite(self.targets[r]):
                raise BayesInputError(f"target of {name!r} must be finite, got "
                                      f"{self.targets[r]}", field=name)
            if not (math.isfinite(self.spreads[r]) and self.spreads[r] > 0):
                raise BayesInputError(
                    f"spread of {name!r} must be a standard deviation > 0, got "
                    f"{self.spreads[r]}", field=name)
        self.priors = list(priors)
        self.param_names = [p.name for p in self.priors]
        for s in self.surrogates:
            if list(s.param_names) != self.param_names:
                raise BayesInputError(
                    f"surrogate of {s.response_name!r} is over {s.param_names}, the priors "
                    f"over {self.param_names}", field=s.response_name)
        self.response_names = names
        self.include_surrogate_variance = bool(include_surrogate_variance)
        self.bounds = np.array([[p.low, p.high] for p in self.priors])

    @property
    def n_params(self) -> int:
        return len(self.priors)

    def log_prior(self, theta) -> np.ndarray:
        t = np.atleast_2d(np.asarray(theta, dtype=float))
        return np.sum([p.logpdf(t[:, j]) for j, p in enumerate(self.priors)], axis=0)

    def log_likelihood(self, theta) -> np.ndarray:
        t = np.atleast_2d(np.asarray(theta, dtype=float))
        out = np.zeros(t.shape[0])
        for r, s in enumerate(self.surrogates):
            mu, sd = s.predict(t, return_std=True)
            var = self.spreads[r] ** 2 + (sd**2 if self.include_surrogate_variance else 0.0)
            out += -0.5 * ((self.targets[r] - mu) ** 2 / var + np.log(2 * np.pi * var))
        return out

    def __call__(self, theta) -> np.ndarray:
        t = np.atleast_2d(np.asarray(theta, dtype=float))
        lp = self.log_prior(t)
        ok = np.isfinite(lp)
        out = np.full(t.shape[0], -np.inf)
        if ok.any():
            out[ok] = lp[ok] + self.log_likelihood(t[ok])
        return out


@dataclass
class Identifiability:
    """Whether the targets pin one parameter down (criterion in the module docstring)."""

    parameter: str
    prior_std: float
    posterior_std: float
    contraction: float
    ks_distance: float
    strongest_partner: str | None
    strongest_correlation: float
    identified: bool
    reason: str

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in self.__dict__.items()}


@dataclass
class McmcDiagnostics:
    sampler: str
    moves: str
    n_walkers: int
    n_steps: int
    burn_in: int
    burn_in_rule: str
    thin: int
    thin_rule: str
    n_samples: int
    acceptance_fraction_mean: float
    acceptance_fraction_min: float
    acceptance_fraction_max: float
    autocorr_time: dict[str, float]
    steps_per_autocorr_time: float
    effective_sample_size: float
    converged: bool
    seed: int
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class Posterior:
    """Samples of p(θ | t) and their summaries (actual units)."""

    param_names: list[str]
    priors: list[Prior]
    samples: np.ndarray  # (N, k), after burn-in and thinning
    log_prob: np.ndarray  # (N,)
    chain: np.ndarray  # (n_steps, n_walkers, k), everything, for trace plots
    chain_log_prob: np.ndarray  # (n_steps, n_walkers)
    mean: np.ndarray
    median: np.ndarray
    std: np.ndarray
    map: np.ndarray
    map_log_posterior: float
    map_method: str
    ci68: np.ndarray  # (k, 2)
    ci95: np.ndarray  # (k, 2)
    correlation: np.ndarray  # (k, k)
    identifiability: list[Identifiability]
    identifiability_threshold: float
    directions: list[dict]  # principal_contractions(): constrained combinations
    diagnostics: McmcDiagnostics

    def as_dict(self, values: np.ndarray) -> dict[str, float]:
        return dict(zip(self.param_names, (float(v) for v in values), strict=True))

    @property
    def not_identified(self) -> list[str]:
        return [i.parameter for i in self.identifiability if not i.identified]

    def covers(self, theta, level: int = 95) -> np.ndarray:
        """Whether each parameter of ``theta`` lies inside its credible interval."""
        if level not in (68, 95):
            raise BayesInputError(f"level must be 68 or 95, got {level}", field="level")
        ci = self.ci95 if level == 95 else self.ci68
        t = np.asarray(theta, dtype=float)
        return (t >= ci[:, 0]) & (t <= ci[:, 1])

    def summary_rows(self) -> list[dict]:
        rows = []
        for j, name in enumerate(self.param_names):
            ident = self.identifiability[j]
            rows.append({
                "parameter": name, "mean": float(self.mean[j]),
                "median": float(self.median[j]), "map": float(self.map[j]),
                "std": float(self.std[j]),
                "ci68": [float(v) for v in self.ci68[j]],
                "ci95": [float(v) for v in self.ci95[j]],
                "contraction": ident.contraction, "identified": ident.identified,
            })
        return rows

    def to_dict(self) -> dict:
        return {
            "parameters": self.param_names,
            "priors": [p.to_dict() for p in self.priors],
            "summary": self.summary_rows(),
            "mean": self.as_dict(self.mean),
            "median": self.as_dict(self.median),
            "std": self.as_dict(self.std),
            "map": self.as_dict(self.map),
            "map_log_posterior": self.map_log_posterior,
            "map_method": self.map_method,
            "ci68": {n: [float(v) for v in self.ci68[j]] for j, n in enumerate(self.param_names)},
            "ci95": {n: [float(v) for v in self.ci95[j]] for j, n in enumerate(self.param_names)},
            "correlation": self.correlation.tolist(),
            "identifiability": [i.to_dict() for i in self.identifiability],
            "identifiability_threshold": self.identifiability_threshold,
            "not_identified": self.not_identified,
            "principal_directions": self.directions,
            "n_constrained_directions": sum(bool(d["constrained"]) for d in self.directions),
            "mcmc": self.diagnostics.to_dict(),
        }


def check_sampler_settings(n_walkers: int, n_steps: int, k: int, moves: str,
                            threshold: float) -> None:
    if moves not in MOVES:
        raise BayesInputError(f"moves must be one of {MOVES}, got {moves!r}", field="moves")
    if int(n_walkers) < max(2 * k, 4) or int(n_walkers) % 2:
        raise BayesInputError(
            f"n_walkers must be even and ≥ max(2k, 4) = {max(2 * k, 4)} for {k} parameters, "
            f"got {n_walkers}", field="n_walkers")
    if int(n_steps) < 50:
        raise BayesInputError(f"n_steps must be ≥ 50 (burn-in and τ need a chain), got "
                              f"{n_steps}", field="n_steps")
    if not 0 < threshold <= 1.5:
        raise BayesInputError(f"identifiability threshold must be in (0, 1.5], got "
                              f"{threshold}", field="identifiability_threshold")


def sample_posterior(log_posterior: LogPosterior, *, n_walkers: int = 32,
                     n_steps: int = 2000, seed: int = 0, burn_in: int | str = "auto",
                     thin: int | str = "auto", moves: str = "de",
                     identifiability_threshold: float = 0.7,
                     polish_map: bool = True) -> Posterior:
    """Run emcee on ``log_posterior`` and summarise (see the module docstring).

    Same inputs and seed → the same samples, bit for bit.
    """
    import emcee

    k = log_posterior.n_params
    check_sampler_settings(n_walkers, n_steps, k, moves, identifiability_threshold)
    n_walkers, n_steps = int(n_walkers), int(n_steps)
    names = log_posterior.param_names
    priors = log_posterior.priors
    rng = np.random.default_rng(seed)
    p0 = np.column_stack([p.sample(rng, n_walkers) for p in priors])
    if moves == "de":
        move_list = [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]
        moves_label = "DEMove 0.8 + DESnookerMove 0.2"
    else:
        move_list = emcee.moves.StretchMove()
        moves_label = "StretchMove (a = 2)"
    sampler = emcee.EnsembleSampler(n_walkers, k, log_posterior, moves=move_list,
                                    vectorize=True)
    sampler.random_state = np.random.RandomState(int(seed) % 2**32).get_state()
    with single_thread_blas():
        sampler.run_mcmc(p0, n_steps, progress=False)
    chain = sampler.get_chain()  # (n_steps, n_walkers, k)
    chain_lp = sampler.get_log_prob()

    warn: list[str] = []
    tau = emcee.autocorr.integrated_time(chain[n_steps // 2:], c=5, tol=0, quiet=True)
    tau = np.where(np.isfinite(tau) & (tau > 0), tau, float(n_steps))
    tau_max, tau_min = float(np.max(tau)), float(np.min(tau))
    if burn_in == "auto":
        burn = int(min(max(math.ceil(5 * tau_max), n_steps // 4), n_steps // 2))
        burn_rule = "max(ceil(5 tau_max), n_steps/4), at most n_steps/2"
    else:
        burn = int(burn_in)
        burn_rule = "given"
        if not 0 <= burn < n_steps:
            raise BayesInputError(f"burn_in must be in [0, n_steps), got {burn_in}",
                                  field="burn_in")
    if thin == "auto":
        thin_n = max(1, int(tau_min // 2))
        thin_rule = "max(1, floor(tau_min/2))"
    else:
        thin_n = int(thin)
        thin_rule = "given"
        if thin_n < 1:
            raise BayesInputError(f"thin must be ≥ 1, got {thin}", field="thin")
    converged = bool(n_steps >= 50 * tau_max)
    if not converged:
        warn.append(f"chain of {n_steps} steps is shorter than 50 autocorrelation times "
                    f"(tau_max = {tau_max:.1f}): estimates may be unreliable; run longer")
    acc = np.asarray(sampler.acceptance_fraction, dtype=float)
    if acc.mean() < 0.05:
        warn.append(f"mean acceptance fraction {acc.mean():.3f} is below 0.05: the sampler "
                    "is barely moving")
    samples = chain[burn::thin_n].reshape(-1, k)
    lp = chain_lp[burn::thin_n].reshape(-1)

    mean = samples.mean(axis=0)
    median = np.median(samples, axis=0)
    std = samples.std(axis=0, ddof=1)
    ci68 = np.quantile(samples, [0.16, 0.84], axis=0).T
    ci95 = np.quantile(samples, [0.025, 0.975], axis=0).T
    corr = np.corrcoef(samples.T) if k > 1 else np.ones((1, 1))

    best = int(np.argmax(lp))
    theta_map, lp_map = samples[best].copy(), float(lp[best])
    map_method = "best kept sample"
    if polish_map:
        with single_thread_blas():
            theta_map, lp_map, map_method = _polish(log_posterior, theta_map, lp_map)

    ident = identifiability(samples, priors, corr, identifiability_threshold)
    diag = McmcDiagnostics(
        sampler=f"emcee {emcee.__version__} EnsembleSampler", moves=moves_label,
        n_walkers=n_walkers, n_steps=n_steps, burn_in=burn, burn_in_rule=burn_rule,
        thin=thin_n, thin_rule=thin_rule, n_samples=int(samples.shape[0]),
        acceptance_fraction_mean=float(acc.mean()),
        acceptance_fraction_min=float(acc.min()), acceptance_fraction_max=float(acc.max()),
        autocorr_time=dict(zip(names, (float(t) for t in tau), strict=True)),
        steps_per_autocorr_time=float(n_steps / tau_max),
        effective_sample_size=float(n_walkers * (n_steps - burn) / tau_max),
        converged=converged, seed=int(seed), warnings=warn)
    return Posterior(param_names=list(names), priors=list(priors), samples=samples,
                     log_prob=lp, chain=chain, chain_log_prob=chain_lp, mean=mean,
                     median=median, std=std, map=theta_map, map_log_posterior=lp_map,
                     map_method=map_method, ci68=ci68, ci95=ci95, correlation=corr,
                     identifiability=ident, identifiability_threshold=identifiability_threshold,
                     directions=principal_contractions(samples, priors,
                                                       identifiability_threshold),
                     diagnostics=diag)


def _polish(log_posterior: LogPosterior, theta0: np.ndarray,
            lp0: float) -> tuple[np.ndarray, float, str]:
    """L-BFGS-B on −log p inside the bounds from the best sample; kept if better."""

    def neg(t):
        v = float(log_posterior(t[None, :])[0])
        return -v if math.isfinite(v) else 1e300

    res = optimize.minimize(neg, theta0, method="L-BFGS-B",
                            bounds=[tuple(b) for b in log_posterior.bounds])
    if -float(res.fun) > lp0:
        return np.asarray(res.x, dtype=float), -float(res.fun), "best sample polished by L-BFGS-B"
    return theta0, lp0, "best kept sample (L-BFGS-B did not improve it)"


def principal_contractions(samples: np.ndarray, priors: Sequence[Prior],
                           threshold: float = 0.7) -> list[dict]:
    """Principal directions of the posterior in prior-standardised coordinates
    z_j = θ_j / sd_prior(θ_j): eigenvectors v_i of cov(z) with contraction √λ_i (1 = as
    wide as the prior along v_i). Directions with √λ_i > ``threshold`` are combinations
    of the parameters the targets do not constrain. A linearisation: a curved ridge
    shows as wide in more than one direction."""
    sd = np.array([p.prior_std for p in priors])
    z = samples / sd
    cov = np.atleast_2d(np.cov(z.T))
    lam, vec = np.linalg.eigh(cov)
    out = []
    for i in np.argsort(-lam):
        v = vec[:, i]
        v = v if v[np.argmax(np.abs(v))] > 0 else -v  # sign convention: largest loading +
        c = float(np.sqrt(max(lam[i], 0.0)))
        out.append({"contraction": c, "constrained": c <= threshold,
                    "direction": {p.name: float(x) for p, x in zip(priors, v, strict=True)}})
    return out


def _combination(direction: Mapping[str, float], cutoff: float = 0.2) -> str:
    terms = [(n, w) for n, w in direction.items() if abs(w) >= cutoff]
    return " ".join(f"{'+' if w >= 0 else '−'} {abs(w):.2f}·{n}" for n, w in terms).lstrip("+ ")


def identifiability(samples: np.ndarray, priors: Sequence[Prior], corr: np.ndarray,
                    threshold: float = 0.7, ridge_correlation: float = 0.9,
                    free_loading: float = 0.5) -> list[Identifiability]:
    """Per-parameter identifiability from posterior samples (module docstring).

    A parameter is *not identified* when its contraction ratio exceeds ``threshold``, or
    when it loads by |v_j| ≥ ``free_loading`` on a principal direction the targets do not
    constrain (:func:`principal_contractions`): then its value can move a long way along
    that direction without the targets noticing, even if its own marginal looks narrow.
    """
    k = samples.shape[1]
    free = [d for d in principal_contractions(samples, priors, threshold)
            if not d["constrained"]]
    out = []
    for j, p in enumerate(priors):
        x = samples[:, j]
        sd_post = float(np.std(x, ddof=1))
        sd_prior = p.prior_std
        rho = sd_post / sd_prior
        ks = float(stats.kstest(x, p.cdf).statistic)
        partner, r_best = None, 0.0
        if k > 1:
            others = [i for i in range(k) if i != j]
            i_best = max(others, key=lambda i: abs(corr[j, i]))
            partner, r_best = priors[i_best].name, float(corr[j, i_best])
        ridge = partner is not None and abs(r_best) >= ridge_correlation
        on_free = [d for d in free if abs(d["direction"][p.name]) >= free_loading
                   and any(abs(w) >= 0.2 for n, w in d["direction"].items() if n != p.name)]
        if rho > threshold:
            identified = False
            reason = (f"posterior std is {rho:.2f} of the prior std (> {threshold:g}): the "
                      f"targets do not pin {p.name} down")
            if ridge:
                reason += (f"; only a combination with {partner} is constrained (posterior "
                           f"correlation {r_best:+.2f}, a ridge)")
            elif ks < 0.1:
                reason += (f"; its marginal posterior is close to the prior (KS distance "
                           f"{ks:.2f}): the targets carry almost no information on it")
            else:
                reason += (f"; its marginal differs from the prior in shape (KS distance "
                           f"{ks:.2f}), e.g. several separate regions fit the targets")
        elif on_free:
            identified = False
            d = on_free[0]
            reason = (f"posterior std is {rho:.2f} of the prior std (≤ {threshold:g}), but "
                      f"{p.name} lies on a direction the targets do not constrain "
                      f"({_combination(d['direction'])} in prior-std units is "
                      f"{d['contraction']:.2f} as wide as the prior): only a combination "
                      "with the other parameters is identified")
        else:
            identified = True
            reason = (f"posterior std is {rho:.2f} of the prior std (≤ {threshold:g}): the "
                      f"targets constrain {p.name}")
            if ridge:
                reason += (f"; it trades off against {partner} (correlation {r_best:+.2f}), "
                           "so the two are best reported together")
        out.append(Identifiability(p.name, sd_prior, sd_post, rho, ks, partner, r_best,
                                   identified, reason))
    return out
