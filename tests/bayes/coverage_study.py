"""Frequentist coverage of the posterior's credible intervals on the stand-in.

Not a test (pytest does not collect it); the figures in docs/bayes.md come from

    .venv/bin/python tests/bayes/coverage_study.py --reps 50 --noise 0.05

Each replication: a fresh Latin hypercube of ``--runs`` points over (a, b) ∈ [−1, 1]²
(c = 0), stand-in runs with noise ``--noise``, a true θ* uniform in [−0.8, 0.8]², targets
= truth(θ*) + N(0, noise²), spreads = noise; then ``calibrate_bayes`` and whether θ* lies
in the 68 % and 95 % intervals. Prints a JSON summary. ``--no-surrogate-variance``
leaves the surrogate's variance out of the likelihood, to measure what it is for.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.stats import qmc

from plugdem.bayes import calibrate_bayes
from plugdem.experiments.standin import StandIn


def replicate(rep: int, noise: float, n_runs: int, n_walkers: int, n_steps: int,
              surrogate_variance: bool = True) -> dict:
    st = StandIn(noise=noise)
    bounds = np.array([[-1.0, 1.0], [-1.0, 1.0]])
    x = qmc.scale(qmc.LatinHypercube(2, seed=10_000 + rep).random(n_runs),
                  bounds[:, 0], bounds[:, 1])
    y = np.array([[st.run({"x.a": a, "x.b": b}, 100_000 * rep + i).values()[r]
                   for r in ("y1", "y2")] for i, (a, b) in enumerate(x)])
    rng = np.random.default_rng(20_000 + rep)
    theta = rng.uniform(-0.8, 0.8, 2)
    targets = np.array(StandIn.truth(theta[0], theta[1], 0.0)) + rng.normal(0, noise, 2)
    res = calibrate_bayes(x, y, ["y1", "y2"], ["a", "b"], bounds, targets, [noise, noise],
                          seed=rep, n_walkers=n_walkers, n_steps=n_steps, sobol_n=0,
                          n_restarts=2, truth=theta,
                          include_surrogate_variance=surrogate_variance)
    p = res.posterior
    return {"theta": theta.tolist(), "mean": p.mean.tolist(), "std": p.std.tolist(),
            "in95": p.covers(theta, 95).tolist(), "in68": p.covers(theta, 68).tolist(),
            "z": ((p.mean - theta) / p.std).tolist(),
            "loo_rmse": [res.surrogates[r].cv_.rmse for r in ("y1", "y2")],
            "converged": p.diagnostics.converged}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=50)
    ap.add_argument("--noise", type=float, default=0.05)
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--walkers", type=int, default=16)
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--no-surrogate-variance", action="store_true",
                    help="leave σ_r(θ)² out of the likelihood (to see what it does)")
    a = ap.parse_args()
    t0 = time.time()
    reps = [replicate(i, a.noise, a.runs, a.walkers, a.steps, not a.no_surrogate_variance)
            for i in range(a.reps)]
    in95 = np.array([r["in95"] for r in reps])
    in68 = np.array([r["in68"] for r in reps])
    z = np.array([r["z"] for r in reps])
    print(json.dumps({
        "settings": vars(a),
        "coverage95_per_parameter": in95.mean(axis=0).tolist(),
        "coverage68_per_parameter": in68.mean(axis=0).tolist(),
        "coverage95_all": float(in95.mean()), "coverage68_all": float(in68.mean()),
        "n_intervals": int(in95.size),
        "z_mean": z.mean(axis=0).tolist(), "z_std": z.std(axis=0, ddof=1).tolist(),
        "posterior_std_median": np.median([r["std"] for r in reps], axis=0).tolist(),
        "loo_rmse_median": np.median([r["loo_rmse"] for r in reps], axis=0).tolist(),
        "converged": int(sum(r["converged"] for r in reps)),
        "wall_s": time.time() - t0,
    }, indent=1))


if __name__ == "__main__":
    main()
