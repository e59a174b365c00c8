"""The posterior on the stand-in: recovery of a known θ*, coverage, identifiability."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plugdem.bayes import (
    BayesInputError,
    GPSurrogate,
    LogPosterior,
    calibrate_bayes,
    make_priors,
    sample_posterior,
)

from .conftest import NOISE, standin_runs, targets_at


def _fit(names, n, seed):
    x, y, bounds = standin_runs(names, n, seed)
    surs = [GPSurrogate(bounds, param_names=list(names), response_name=r, n_restarts=1,
                        seed=0).fit(x, y[:, j]) for j, r in enumerate(("y1", "y2"))]
    return surs, bounds


def test_posterior_recovers_theta_and_intervals_cover_it(ab_result):
    res, theta = ab_result
    p = res.posterior
    assert np.all(p.covers(theta, 95))
    assert np.all(np.abs(p.mean - theta) < 4 * p.std)
    # the targets pin both down: a is set by y2 alone (slope 1.5), sd ≈ noise/1.5
    assert p.std[0] == pytest.approx(NOISE / 1.5, rel=0.5)
    assert p.not_identified == []
    assert all(d["constrained"] for d in p.directions)
    assert p.diagnostics.converged
    assert 0.1 < p.diagnostics.acceptance_fraction_mean < 0.9
    # MAP is the polished best sample: at least as probable as every kept sample
    assert p.map_log_posterior >= p.log_prob.max() - 1e-9
    assert np.all(p.ci95[:, 0] < p.ci68[:, 0]) and np.all(p.ci68[:, 1] < p.ci95[:, 1])
    assert p.correlation.shape == (2, 2) and np.allclose(np.diag(p.correlation), 1)


@pytest.mark.parametrize("rep", range(4))
def test_coverage_over_seeds(rep):
    """Four independent replications (new design, runs, θ* and target noise): every
    95 % interval covers θ* (8 of 8 here; the 50-replication study in docs/bayes.md
    gives the rate)."""
    x, y, bounds = standin_runs("ab", 30, seed=100 + rep)
    rng = np.random.default_rng(200 + rep)
    theta = rng.uniform(-0.7, 0.7, 2)
    tgt = targets_at((*theta, 0.0), seed=300 + rep)
    res = calibrate_bayes(x, y, ["y1", "y2"], ["a", "b"], bounds, tgt, [NOISE, NOISE],
                          seed=rep, n_walkers=16, n_steps=800, n_restarts=1, sobol_n=0)
    p = res.posterior
    assert np.all(p.covers(theta, 95)), (theta, p.ci95)
    assert np.all(np.abs(p.mean - theta) < 0.15)


def test_parameter_without_any_effect_is_not_identified():
    """d is a parameter the experiment does not have: its posterior is its prior."""
    surs, bounds = _fit("abd", 36, seed=7)
    theta = (0.2, 0.3, 0.0)
    lp = LogPosterior(surs, targets_at(theta, seed=8), [NOISE, NOISE],
                      make_priors(bounds, list("abd")))
    p = sample_posterior(lp, n_walkers=16, n_steps=1000, seed=1)
    ident = {i.parameter: i for i in p.identifiability}
    assert not ident["d"].identified
    assert ident["d"].contraction > 0.85
    assert ident["d"].ks_distance < 0.1
    assert "almost no information" in ident["d"].reason
    assert ident["a"].identified and ident["b"].identified
    assert ident["a"].contraction < 0.2 and ident["b"].contraction < 0.2
    assert sum(d["constrained"] for d in p.directions) == 2


def test_weak_parameter_is_flagged_when_calibrating_against_y1_alone():
    """y1 depends on c only by 0.5 c, which a and b can always make up: c is flagged."""
    surs, bounds = _fit("abc", 36, seed=9)
    lp = LogPosterior(surs[:1], targets_at((0.3, -0.2, 0.4), seed=10)[:1], [NOISE],
                      make_priors(bounds, list("abc")))
    p = sample_posterior(lp, n_walkers=24, n_steps=1000, seed=2)
    ident = {i.parameter: i for i in p.identifiability}
    assert not ident["c"].identified
    assert ident["c"].contraction > 0.8
    # one target constrains at most one direction
    assert sum(d["constrained"] for d in p.directions) <= 1


def test_three_parameters_against_two_targets_leave_a_ridge():
    """Two responses cannot pin three parameters: a free direction is reported."""
    surs, bounds = _fit("abc", 36, seed=12)
    lp = LogPosterior(surs, targets_at((0.3, -0.2, 0.4), seed=13), [NOISE, NOISE],
                      make_priors(bounds, list("abc")))
    p = sample_posterior(lp, n_walkers=32, n_steps=1000, seed=3)
    free = [d for d in p.directions if not d["constrained"]]
    assert len(free) >= 1
    assert len(p.not_identified) >= 2


def test_log_posterior_is_the_stated_formula():
    surs, bounds = _fit("ab", 20, seed=14)
    priors = make_priors(bounds, ["a", "b"], normal={"b": (0.1, 0.4)})
    t, s = np.array([46.0, 24.5]), np.array([0.1, 0.2])
    lp = LogPosterior(surs, t, s, priors)
    theta = np.array([0.2, -0.1])
    expect = -0.5 * ((theta[1] - 0.1) / 0.4) ** 2
    for r, sur in enumerate(surs):
        mu, sd = sur.predict(theta[None, :], return_std=True)
        var = s[r] ** 2 + sd[0] ** 2
        expect += -0.5 * ((t[r] - mu[0]) ** 2 / var + math.log(2 * math.pi * var))
    assert lp(theta)[0] == pytest.approx(expect, rel=1e-12)
    assert lp(np.array([1.5, 0.0]))[0] == -np.inf
    no_var = LogPosterior(surs, t, s, priors, include_surrogate_variance=False)
    assert no_var(theta)[0] != lp(theta)[0]


def test_normal_prior_pulls_a_weakly_informed_parameter():
    surs, bounds = _fit("abd", 30, seed=15)
    priors = make_priors(bounds, list("abd"), normal={"d": (0.5, 0.1)})
    lp = LogPosterior(surs, targets_at((0.2, 0.3, 0.0), seed=16), [NOISE, NOISE], priors)
    p = sample_posterior(lp, n_walkers=16, n_steps=600, seed=4)
    j = 2
    assert p.mean[j] == pytest.approx(0.5, abs=0.05)
    assert p.std[j] == pytest.approx(0.1, rel=0.3)
    # the prior std is the truncated normal's, so d counts as (not) contracted vs it
    assert p.identifiability[j].prior_std == pytest.approx(0.1, rel=0.01)


def test_same_seed_same_samples_bit_for_bit():
    surs, bounds = _fit("ab", 20, seed=17)
    lp = LogPosterior(surs, [46.0, 24.5], [0.1, 0.1], make_priors(bounds, ["a", "b"]))
    a = sample_posterior(lp, n_walkers=8, n_steps=200, seed=5)
    b = sample_posterior(lp, n_walkers=8, n_steps=200, seed=5)
    c = sample_posterior(lp, n_walkers=8, n_steps=200, seed=6)
    assert np.array_equal(a.chain, b.chain) and np.array_equal(a.map, b.map)
    assert not np.array_equal(a.chain, c.chain)


def test_bad_sampler_and_target_input_is_stated():
    surs, bounds = _fit("ab", 20, seed=18)
    priors = make_priors(bounds, ["a", "b"])
    with pytest.raises(BayesInputError, match="1 targets and 2 spreads for 2"):
        LogPosterior(surs, [46.0], [0.1, 0.1], priors)
    with pytest.raises(BayesInputError, match="spread of 'y2' must be a standard deviation"):
        LogPosterior(surs, [46.0, 24.0], [0.1, 0.0], priors)
    lp = LogPosterior(surs, [46.0, 24.0], [0.1, 0.1], priors)
    with pytest.raises(BayesInputError, match="n_walkers must be even"):
        sample_posterior(lp, n_walkers=7, n_steps=100)
    with pytest.raises(BayesInputError, match="n_steps"):
        sample_posterior(lp, n_walkers=8, n_steps=10)
    with pytest.raises(BayesInputError, match="unknown parameters"):
        make_priors(bounds, ["a", "b"], normal={"z": (0, 1)})
    with pytest.raises(BayesInputError, match="std of 'a' must be > 0"):
        make_priors(bounds, ["a", "b"], normal={"a": (0, 0)})
