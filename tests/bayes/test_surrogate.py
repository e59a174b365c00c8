"""The GP surrogate on the stand-in: accuracy, its own error estimates, determinism."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import qmc
from sklearn.gaussian_process import GaussianProcessRegressor

from plugdem.bayes import BayesInputError, GPSurrogate
from plugdem.experiments.standin import StandIn

from .conftest import NOISE, standin_runs


@pytest.fixture(scope="module")
def fitted():
    x, y, bounds = standin_runs("abc", 40, seed=2)
    surs = [GPSurrogate(bounds, param_names=list("abc"), response_name=r, n_restarts=2,
                        seed=0).fit(x, y[:, j]) for j, r in enumerate(("y1", "y2"))]
    return x, y, bounds, surs


def test_loo_error_is_small_for_the_smooth_truth(fitted):
    """40 runs with noise 0.05 over a ±6 deg response: held-out RMSE near the noise."""
    _, _, _, surs = fitted
    for s in surs:
        cv = s.cv_
        assert cv.rmse < 2.0 * NOISE
        assert cv.max_abs_error < 6.0 * NOISE
        assert cv.q2 > 0.99
        z = cv.standardized_residual
        assert abs(z.mean()) < 0.4 and 0.6 < z.std(ddof=1) < 1.5
        assert cv.coverage_95 >= 0.85


def test_mean_matches_the_truth_off_the_design_and_std_is_honest(fitted):
    _, _, bounds, surs = fitted
    t = qmc.scale(qmc.LatinHypercube(3, seed=99).random(300), bounds[:, 0], bounds[:, 1])
    truth = np.array([StandIn.truth(*row) for row in t])
    for j, s in enumerate(surs):
        m, sd = s.predict(t, return_std=True)
        err = m - truth[:, j]
        assert np.sqrt(np.mean(err**2)) < NOISE
        # latent std is the error about the mean response: the right order of magnitude
        assert 0.3 < np.std(err / sd) < 3.0


def test_noise_estimate_is_the_standin_noise(fitted):
    _, _, _, surs = fitted
    for s in surs:
        assert 0.5 * NOISE < s.noise_std_ < 1.5 * NOISE


def test_inactive_parameter_gets_a_long_length_scale_and_a_note(fitted):
    """y2 does not depend on b."""
    _, _, _, surs = fitted
    y2 = surs[1]
    assert y2.length_scales_unit_[1] > 900  # at the bound of 1000 box widths
    assert any("'b'" in w and "does not vary" in w for w in y2.warnings_)


def test_closed_form_loo_equals_refitting_without_each_run(fitted):
    """R&W eq. 5.12 against brute force (hyperparameters fixed, as the formula assumes)."""
    _, _, _, surs = fitted
    s = surs[0]
    gp = s.gp_
    u, z = gp.X_train_, gp.y_train_
    for i in (0, 7, 23):
        keep = np.arange(u.shape[0]) != i
        g = GaussianProcessRegressor(kernel=gp.kernel_, alpha=1e-10, optimizer=None,
                                     normalize_y=False).fit(u[keep], z[keep])
        m, sd = g.predict(u[i:i + 1], return_std=True)  # includes the white noise
        assert s.cv_.predicted[i] == pytest.approx(s.y_mean_ + s.y_scale_ * m[0], abs=1e-8)
        assert s.cv_.std[i] == pytest.approx(s.y_scale_ * sd[0], rel=1e-6)


def test_kfold_cross_validation():
    x, y, bounds = standin_runs("ab", 25, seed=4)
    s = GPSurrogate(bounds, param_names=["a", "b"], cv=5, n_restarts=1, seed=0).fit(x, y[:, 0])
    assert s.cv_.method.startswith("5-fold")
    assert s.cv_.predicted.shape == (25,)
    assert s.cv_.rmse < 3 * NOISE


def test_include_noise_adds_the_white_noise(fitted):
    _, _, _, surs = fitted
    s = surs[0]
    t = np.array([[0.1, 0.2, 0.3]])
    _, lat = s.predict(t, return_std=True)
    _, tot = s.predict(t, return_std=True, include_noise=True)
    assert tot[0] ** 2 == pytest.approx(lat[0] ** 2 + s.noise_std_**2, rel=1e-9)


def test_conditioning_keeps_the_mean_and_shrinks_std_nearby(fitted):
    _, _, _, surs = fitted
    s = surs[0]
    p = np.array([[0.95, -0.95, 0.95]])
    near = np.array([[0.9, -0.9, 0.9]])
    c = s.conditioned_on(p)
    m0, s0 = s.predict(near, return_std=True)
    m1, s1 = c.predict(near, return_std=True)
    assert m1[0] == pytest.approx(m0[0], abs=1e-6)
    assert s1[0] < s0[0]


def test_same_seed_same_surrogate_bit_for_bit():
    x, y, bounds = standin_runs("ab", 20, seed=5)
    t = np.array([[0.1, -0.3], [0.7, 0.2]])
    a = GPSurrogate(bounds, n_restarts=2, seed=3).fit(x, y[:, 0])
    b = GPSurrogate(bounds, n_restarts=2, seed=3).fit(x, y[:, 0])
    assert np.array_equal(np.concatenate(a.predict(t, return_std=True)),
                          np.concatenate(b.predict(t, return_std=True)))
    assert np.array_equal(a.cv_.predicted, b.cv_.predicted)


def test_bad_input_is_stated():
    x, y, bounds = standin_runs("ab", 20, seed=5)
    with pytest.raises(BayesInputError, match="low < high"):
        GPSurrogate([[-1, 1], [1, 1]], param_names=["a", "b"])
    with pytest.raises(BayesInputError, match="too few"):
        GPSurrogate(bounds).fit(x[:4], y[:4, 0])
    with pytest.raises(BayesInputError, match="one column per parameter"):
        GPSurrogate(bounds).fit(x[:, :1], y[:, 0])
    bad = y[:, 0].copy()
    bad[3] = np.nan
    with pytest.raises(BayesInputError, match="non-finite responses in rows \\[4\\]"):
        GPSurrogate(bounds).fit(x, bad)
    with pytest.raises(BayesInputError, match="kernel"):
        GPSurrogate(bounds, kernel="linear")
    with pytest.raises(BayesInputError, match="not fitted"):
        GPSurrogate(bounds).predict(x)
