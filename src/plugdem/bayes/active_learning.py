"""Where to run the simulation next: runs that most reduce the surrogate's uncertainty
over the posterior mass, measured against the targets' spreads.

Score of a candidate run at x (targeted responses r, target spreads s_r, posterior
samples θ_1…θ_P as the "mass"):

    a(x) = (1/P) Σ_p Σ_r [σ_r²(θ_p) − σ_r²(θ_p | run at x)] / s_r²
         = (1/P) Σ_p Σ_r c_r(θ_p, x)² / ((σ_r²(x) + σ_n,r²) s_r²)

with c_r the surrogate's posterior covariance of the mean response (R&W eq. 2.24) and
σ_n,r its run-to-run noise: the expected drop of the surrogate variance, averaged over
the posterior, in units of the measurement variance. The surrogate's variance enters the
likelihood as s_r² + σ_r²(θ), so a(x) says how much a run at x would sharpen the
likelihood where the posterior lives. It is an integrated-variance criterion in the
spirit of Sinsbeck & Nowak (2017, *SIAM/ASA J. Uncertain. Quantif.* 5:640,
doi:10.1137/15M1047659) and of Järvenpää et al. (2019, *Bayesian Anal.* 14:595,
doi:10.1214/18-BA1121); a(x) does not depend on the value the run will return, so it
can be computed before the run. Averaging over the posterior (rather than taking the
largest σ among the samples) keeps the proposals in the bulk of the posterior instead of
its tails.

Candidates are posterior samples (so only plausible θ are proposed). A batch is chosen
greedily: after each pick the surrogates are conditioned on a pseudo-run there at their
own mean ("kriging believer", Ginsbourger, Le Riche & Carraro 2010, in *Computational
Intelligence in Expensive Optimization Problems*, Springer, 131–162), which leaves the
mean unchanged and shrinks σ nearby, so the next pick goes elsewhere.
"""

from __future__ import annotations

import numpy as np

from plugdem.bayes._checks import single_thread_blas
from plugdem.bayes.errors import BayesInputError


def acquisition(candidates, pool, surrogates, spreads) -> np.ndarray:
    """a(x) of the module docstring for each row of ``candidates``, averaged over the rows
    of ``pool`` (both actual units)."""
    c = np.atleast_2d(np.asarray(candidates, dtype=float))
    p = np.atleast_2d(np.asarray(pool, dtype=float))
    s = np.asarray(spreads, dtype=float).ravel()
    out = np.zeros(c.shape[0])
    with single_thread_blas():
        for r, sur in enumerate(surrogates):
            cov = sur.latent_covariance(p, c)  # (P, C)
            _, sd = sur.predict(c, return_std=True)
            denom = (sd**2 + sur.noise_std_**2) * s[r] ** 2
            out += np.mean(cov**2, axis=0) / denom
    return out


def propose(n: int, log_posterior, samples, *, pool_size: int = 500,
            n_candidates: int = 200, seed: int = 0) -> list[dict[str, float]]:
    """``n`` new parameter sets to simulate (dicts {parameter: value}, actual units).

    ``log_posterior`` is the :class:`~plugdem.bayes.posterior.LogPosterior` that was
    sampled (its surrogates and spreads are used) and ``samples`` its posterior samples;
    ``pool_size`` distinct samples, drawn with ``seed``, stand for the posterior mass and
    ``n_candidates`` of them are the candidate runs.
    """
    n = int(n)
    if n < 1:
        raise BayesInputError(f"n must be ≥ 1, got {n}", field="n")
    pool = np.unique(np.asarray(samples, dtype=float), axis=0)
    if pool.ndim != 2 or pool.shape[1] != log_posterior.n_params or pool.shape[0] < n:
        raise BayesInputError(
            f"need at least {n} distinct posterior samples with {log_posterior.n_params} "
            f"columns, got shape {pool.shape}", field="samples")
    rng = np.random.default_rng(seed)
    if pool.shape[0] > pool_size:
        pool = pool[rng.choice(pool.shape[0], size=int(pool_size), replace=False)]
    n_cand = max(n, min(int(n_candidates), pool.shape[0]))
    cand = pool[rng.choice(pool.shape[0], size=n_cand, replace=False)]
    surrogates = list(log_posterior.surrogates)
    chosen: list[np.ndarray] = []
    available = np.ones(cand.shape[0], dtype=bool)
    for _ in range(n):
        score = acquisition(cand, pool, surrogates, log_posterior.spreads)
        score[~available] = -np.inf
        i = int(np.argmax(score))
        available[i] = False
        chosen.append(cand[i].copy())
        surrogates = [s.conditioned_on(cand[i][None, :]) for s in surrogates]
    names = log_posterior.param_names
    return [dict(zip(names, (float(v) for v in c), strict=True)) for c in chosen]
