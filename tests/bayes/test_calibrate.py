"""calibrate_bayes end to end: the result, its files, determinism, proposals, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from plugdem.bayes import BayesInputError, calibrate_bayes

from .conftest import NOISE, standin_runs, targets_at


def test_result_is_jsonable_and_complete(ab_result):
    res, theta = ab_result
    d = res.to_dict()
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert back["parameters"] == ["a", "b"]
    assert set(back["posterior"]) >= {"mean", "median", "map", "ci68", "ci95", "correlation",
                                      "identifiability", "mcmc", "principal_directions"}
    assert back["truth_in_ci95"] == {"a": True, "b": True}
    mc = back["posterior"]["mcmc"]
    assert mc["burn_in"] >= 250 and mc["thin"] >= 1 and mc["autocorr_time"]["a"] > 0
    for r in ("y1", "y2"):
        cv = back["surrogates"][r]["cross_validation"]
        assert cv["rmse"] < 2 * NOISE and len(cv["predicted"]) == 30
        assert len(back["sobol"][r]["rows"]) == 2
    # at the MAP the surrogate reproduces the targets within their spreads
    for r in ("y1", "y2"):
        pp = back["posterior_predictive"]["map"][r]
        assert abs(pp["predicted"] - pp["target"]) < 2 * pp["spread"]
    assert "| a (-) |" in res.summary()


def test_proposals_lie_in_the_posterior_mass_and_differ(ab_result):
    res, _ = ab_result
    assert len(res.proposals) == 3
    pts = np.array([[p["parameters"]["a"], p["parameters"]["b"]] for p in res.proposals])
    p = res.posterior
    assert np.all((pts >= p.ci95[:, 0] - 3 * p.std) & (pts <= p.ci95[:, 1] + 3 * p.std))
    assert len({tuple(r) for r in pts.round(12)}) == 3
    again = res.propose(3, seed=0)
    assert [list(q.values()) for q in again] == [list(q["parameters"].values())
                                                  for q in res.proposals]


def test_save_writes_json_npz_and_figures(ab_result, tmp_path):
    res, _ = ab_result
    paths = res.save(tmp_path)
    assert set(paths) == {"json", "npz", "corner", "loo", "sobol", "traces"}
    for kind in ("corner", "loo", "sobol", "traces"):
        with open(paths[kind], "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    z = np.load(paths["npz"])
    assert np.array_equal(z["samples"], res.posterior.samples)
    assert z["chain"].shape == (1000, 16, 2)
    meta = json.loads((tmp_path / "bayes.json").read_text())
    assert meta["files"]["corner"] == "bayes_corner.png"


def test_same_inputs_and_seed_give_the_same_result():
    x, y, bounds = standin_runs("ab", 16, seed=31)
    tgt = targets_at((0.1, 0.2, 0.0), seed=32)
    kw = dict(seed=0, n_walkers=8, n_steps=200, n_restarts=1, sobol_n=64, n_propose=1)
    a = calibrate_bayes(x, y, ["y1", "y2"], ["a", "b"], bounds, tgt, [0.1, 0.1], **kw)
    b = calibrate_bayes(x, y, ["y1", "y2"], ["a", "b"], bounds, tgt, [0.1, 0.1], **kw)
    da, db = a.to_dict(), b.to_dict()
    da.pop("versions"), db.pop("versions")
    assert json.dumps(da) == json.dumps(db)
    assert np.array_equal(a.posterior.chain, b.posterior.chain)


def test_targets_by_name_and_failed_runs():
    """A mapping targets a subset; a NaN response (failed run) leaves that response's
    surrogate only."""
    x, y, bounds = standin_runs("ab", 16, seed=33)
    y[2, 1] = np.nan
    res = calibrate_bayes(x, y, ["y1", "y2"], ["a", "b"], bounds, {"y2": 24.3}, {"y2": 0.1},
                          seed=0, n_walkers=8, n_steps=200, n_restarts=0, sobol_n=0)
    assert res.targeted == ["y2"]
    assert res.dropped_runs == {"y1": [], "y2": [3]}
    assert res.surrogates["y1"].n_runs_ == 16 and res.surrogates["y2"].n_runs_ == 15
    # y2 does not depend on b: b cannot be identified from y2 alone
    assert res.not_identified == ["b"]
    assert any("runs without a finite value" in w for w in res.warnings)


def test_bad_input_is_stated():
    x, y, bounds = standin_runs("ab", 16, seed=34)
    names, resp = ["a", "b"], ["y1", "y2"]
    kw = dict(n_walkers=8, n_steps=100, n_restarts=0, sobol_n=0)
    with pytest.raises(BayesInputError, match="bounds of 'b' need low < high, got low = 1"):
        calibrate_bayes(x, y, resp, names, [[-1, 1], [1, -1]], [45, 24], [0.1, 0.1], **kw)
    with pytest.raises(BayesInputError, match="1 targets for 2 responses"):
        calibrate_bayes(x, y, resp, names, bounds, [45], [0.1, 0.1], **kw)
    with pytest.raises(BayesInputError, match="unknown responses \\['y3'\\]"):
        calibrate_bayes(x, y, resp, names, bounds, {"y3": 1.0}, {"y3": 0.1}, **kw)
    with pytest.raises(BayesInputError, match="4 finite runs; a GP over 2 parameters needs "
                                              "at least 5"):
        calibrate_bayes(x[:4], y[:4], resp, names, bounds, [45, 24], [0.1, 0.1], **kw)
    with pytest.raises(BayesInputError, match="one column per response"):
        calibrate_bayes(x, y[:, :1], resp, names, bounds, [45, 24], [0.1, 0.1], **kw)
    with pytest.raises(BayesInputError, match="no response has a target"):
        calibrate_bayes(x, y, resp, names, bounds, [None, None], [0.1, 0.1], **kw)
    with pytest.raises(BayesInputError, match="has a target but no spread"):
        calibrate_bayes(x, y, resp, names, bounds, [45, 24], [0.1, None], **kw)
    with pytest.raises(BayesInputError, match="duplicate parameter"):
        calibrate_bayes(x, y, resp, ["a", "a"], bounds, [45, 24], [0.1, 0.1], **kw)


def test_proposed_runs_sharpen_the_surrogate_where_the_posterior_is():
    """From a sparse start (12 runs), 4 proposed runs reduce the surrogate variance over
    the posterior clearly more than 4 space-filling runs over the box do (measured over 6
    starting designs x 3 alternatives: 0.09–0.63 of their variance, median 0.37)."""
    from scipy.stats import qmc

    from plugdem.bayes import GPSurrogate
    from plugdem.experiments.standin import StandIn

    x, y, bounds = standin_runs("ab", 12, seed=41)
    tgt = targets_at((0.3, -0.3, 0.0), seed=42)
    res = calibrate_bayes(x, y, ["y1", "y2"], ["a", "b"], bounds, tgt, [NOISE, NOISE],
                          seed=0, n_walkers=16, n_steps=600, n_restarts=1, sobol_n=0,
                          n_propose=4)
    st = StandIn(noise=NOISE)
    post = res.posterior.samples[::10]

    def mean_var_after(new):
        xn = np.vstack([x, new])
        yn = np.vstack([y, [[st.run({"x.a": a, "x.b": b}, 500 + i)[r] for r in ("y1", "y2")]
                            for i, (a, b) in enumerate(new)]])
        out = 0.0
        for j, name in enumerate(("y1", "y2")):
            g = GPSurrogate(bounds, response_name=name, cv=None, n_restarts=1, seed=0)
            out += float(np.mean(g.fit(xn, yn[:, j]).predict(post, return_std=True)[1] ** 2))
        return out

    proposed = np.array([[p["parameters"]["a"], p["parameters"]["b"]] for p in res.proposals])
    spread = qmc.scale(qmc.LatinHypercube(2, seed=43).random(4), bounds[:, 0], bounds[:, 1])
    after_proposed, after_spread = mean_var_after(proposed), mean_var_after(spread)
    assert after_proposed < 0.75 * after_spread, (after_proposed, after_spread)


def test_one_parameter_problem_runs_and_plots(tmp_path):
    x = np.linspace(-1.0, 1.0, 10)[:, None]
    y = 24 + 1.5 * x[:, 0] + np.random.default_rng(0).normal(0, NOISE, 10)
    res = calibrate_bayes(x, y, ["y2"], ["a"], [[-1, 1]], [24.45], [NOISE], n_walkers=8,
                          n_steps=200, n_restarts=0, sobol_n=64)
    assert res.posterior.mean[0] == pytest.approx(0.3, abs=0.1)
    assert set(res.save(tmp_path)) == {"json", "npz", "corner", "loo", "sobol", "traces"}
