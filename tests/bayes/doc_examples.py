"""The worked examples of docs/bayes.md (not collected by pytest).

    .venv/bin/python tests/bayes/doc_examples.py OUTDIR

prints what the documentation shows and writes the figures to OUTDIR.
"""

from __future__ import annotations

import sys

import numpy as np
from scipy.stats import qmc

from plugdem.bayes import calibrate_bayes, sobol_indices
from plugdem.doe import plackett_burman, screening_effects
from plugdem.experiments.standin import StandIn


def example_identifiable(out: str) -> None:
    # 30 stand-in runs on a Latin hypercube over a, b in [-1, 1] (c held at 0)
    bounds = np.array([[-1.0, 1.0], [-1.0, 1.0]])
    X = qmc.scale(qmc.LatinHypercube(2, seed=1).random(30), bounds[:, 0], bounds[:, 1])
    lab = StandIn(noise=0.05)
    Y = np.array([[lab.run({"x.a": a, "x.b": b}, seed=i)[r] for r in ("y1", "y2")]
                  for i, (a, b) in enumerate(X)])

    # "measured" targets: the truth at theta* = (0.35, -0.25) plus the stand-in noise
    theta = np.array([0.35, -0.25])
    rng = np.random.default_rng(11)
    targets = np.array(StandIn.truth(*theta, 0.0)) + rng.normal(0, 0.05, 2)
    print("targets", targets.round(3))

    # a 12-run Plackett-Burman screening of a, b at ±0.5, for the side-by-side table
    pb = plackett_burman(["a", "b"])
    y_pb = [lab.run({"x.a": 0.5 * a, "x.b": 0.5 * b}, seed=100 + i)["y1"]
            for i, (a, b) in enumerate(pb.coded)]
    screen = screening_effects(pb.coded, y_pb, ["a", "b"])

    res = calibrate_bayes(X, Y, ["y1", "y2"], ["a", "b"], bounds, targets, [0.05, 0.05],
                          seed=0, n_walkers=32, n_steps=2000, screening={"y1": screen},
                          n_propose=3, truth=theta,
                          response_units={"y1": "deg", "y2": "deg"})
    print(res.summary())
    print(res.comparisons["y1"].table())
    print("correlation a-b:", round(float(res.posterior.correlation[0, 1]), 3))
    for p in res.proposals:
        print({k: round(v, 4) for k, v in p["parameters"].items()},
              "variance reduction", round(p["variance_reduction"], 4))
    print({r: round(v["predicted"], 3) for r, v in res.posterior_predictive["map"].items()})
    print(res.save(out, stem="identifiable"))


def example_ridge(out: str) -> None:
    bounds = np.array([[-1.0, 1.0]] * 3)
    X = qmc.scale(qmc.LatinHypercube(3, seed=3).random(40), bounds[:, 0], bounds[:, 1])
    lab = StandIn(noise=0.05)
    Y = np.array([[lab.run({"x.a": a, "x.b": b, "x.c": c}, seed=i)[r] for r in ("y1", "y2")]
                  for i, (a, b, c) in enumerate(X)])
    theta = np.array([0.3, -0.2, 0.4])
    rng = np.random.default_rng(5)
    targets = np.array(StandIn.truth(*theta)) + rng.normal(0, 0.05, 2)
    res = calibrate_bayes(X, Y, ["y1", "y2"], ["a", "b", "c"], bounds, targets,
                          [0.05, 0.05], seed=0, n_walkers=32, n_steps=4000, truth=theta)
    print(res.summary())
    for d in res.posterior.directions:
        print(round(d["contraction"], 3), {k: round(v, 3) for k, v in d["direction"].items()})
    print(res.save(out, stem="ridge"))
    # the same runs against y1 alone
    res1 = calibrate_bayes(X, Y, ["y1", "y2"], ["a", "b", "c"], bounds,
                           [targets[0], None], [0.05, None], seed=0, n_walkers=32,
                           n_steps=4000, sobol_n=0, truth=theta)
    print(res1.summary())


def example_sobol() -> None:
    bounds = np.array([[-1.0, 1.0]] * 3)
    for r, name in enumerate(("y1", "y2")):
        si = sobol_indices(lambda t, r=r: np.array([StandIn.truth(*row)[r] for row in t]),
                           bounds, ["a", "b", "c"], response=name, n_base=4096, seed=0,
                           source="exact stand-in function")
        print(si.table())


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "bayes_examples"
    example_identifiable(out)
    example_ridge(out)
    example_sobol()
