"""Shared stand-in data for the Bayesian tests.

The stand-in (plugdem.experiments.standin) has an exact truth, so the surrogate, the
posterior and the Sobol' indices can be checked against known answers. Fits are
session-scoped: several tests read the same result.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest
from scipy.stats import qmc

from plugdem.bayes import calibrate_bayes
from plugdem.experiments.standin import StandIn

NOISE = 0.05


def standin_runs(names: Sequence[str], n: int, seed: int, noise: float = NOISE):
    """Latin-hypercube runs of the stand-in over [−1, 1] per named parameter.

    Names among a, b, c are passed to the stand-in; any other name is a parameter the
    experiment does not have (it has no effect at all). Returns X, Y (columns y1, y2),
    bounds.
    """
    k = len(names)
    bounds = np.array([[-1.0, 1.0]] * k)
    x = qmc.scale(qmc.LatinHypercube(k, seed=seed).random(n), bounds[:, 0], bounds[:, 1])
    st = StandIn(noise=noise)
    y = np.array([[st.run({f"x.{p}": v for p, v in zip(names, row, strict=True)
                           if p in "abc"}, 1000 * seed + i).values()[r]
                   for r in ("y1", "y2")] for i, row in enumerate(x)])
    return x, y, bounds


def targets_at(theta_abc, seed: int, noise: float = NOISE) -> np.ndarray:
    """truth(θ*) + stand-in noise: what a laboratory would have measured."""
    rng = np.random.default_rng(seed)
    return np.array(StandIn.truth(*theta_abc)) + rng.normal(0.0, noise, 2)


@pytest.fixture(scope="session")
def ab_result():
    """(a, b) calibrated against (y1, y2) with c = 0: an identifiable problem."""
    x, y, bounds = standin_runs("ab", 30, seed=1)
    theta = np.array([0.35, -0.25])
    tgt = targets_at((*theta, 0.0), seed=11)
    res = calibrate_bayes(x, y, ["y1", "y2"], ["a", "b"], bounds, tgt, [NOISE, NOISE],
                          seed=0, n_walkers=16, n_steps=1000, n_restarts=2, sobol_n=256,
                          n_propose=3, truth=theta,
                          param_units={"a": "-", "b": "-"},
                          response_units={"y1": "deg", "y2": "deg"})
    return res, theta
