"""An analytic stand-in experiment: a known smooth response plus seeded noise.

It is registered like any virtual test (name ``standin``) so that campaigns, runners,
reports and the Bayesian stage can be tested end to end in milliseconds against a known
truth. Responses:

    y1 = 45 + 2 a + 3 b − 1.5 a² − b² + 0.8 a b + 0.5 c          (the "angle")
    y2 = 24 + 1.5 a − 2 c + 0.5 c²                               (the "sliding angle")

with a, b, c the parameters ``x.a``, ``x.b``, ``x.c`` (default 0), plus Gaussian noise of
standard deviation ``noise`` drawn from the seed. ``fail_above`` makes runs with a > it
raise (to test failure handling); ``sleep_s`` makes each run take that long.
"""

from __future__ import annotations

import time

import numpy as np

from plugdem.experiments.base import Curve, Experiment, Response, Result, register


@register("standin")
class StandIn(Experiment):
    responses = {"y1": "deg", "y2": "deg"}
    curves = {"t": Curve("s", "sample times (0 … 1)"),
              "y": Curve("deg", "a constant signal equal to y1")}
    parameters_used = ("x.a", "x.b", "x.c")

    def __init__(self, *, noise: float = 0.05, fail_above: float | None = None,
                 sleep_s: float = 0.0, **kw):
        super().__init__(**kw)
        if noise < 0:
            raise ValueError(f"noise must be ≥ 0, got {noise}")
        self.noise = float(noise)
        self.fail_above = fail_above
        self.sleep_s = float(sleep_s)

    @staticmethod
    def truth(a: float, b: float, c: float) -> tuple[float, float]:
        y1 = 45 + 2 * a + 3 * b - 1.5 * a**2 - b**2 + 0.8 * a * b + 0.5 * c
        y2 = 24 + 1.5 * a - 2 * c + 0.5 * c**2
        return y1, y2

    def _run(self, params, seed):
        unknown = set(params) - {"x.a", "x.b", "x.c"}
        if unknown:
            raise ValueError(f"standin: unknown parameters {sorted(unknown)}; "
                             "valid: x.a, x.b, x.c")
        a, b, c = (float(params.get(k, 0.0)) for k in ("x.a", "x.b", "x.c"))
        if self.fail_above is not None and a > self.fail_above:
            raise RuntimeError(f"standin: a={a} above fail_above={self.fail_above}")
        if self.sleep_s:
            time.sleep(self.sleep_s)
        rng = np.random.default_rng(seed)
        y1, y2 = self.truth(a, b, c)
        y1 += rng.normal(0, self.noise)
        y2 += rng.normal(0, self.noise)
        return Result(self.name, {"y1": Response(y1, "deg", "stand-in angle"),
                                  "y2": Response(y2, "deg", "stand-in sliding angle")},
                      curves={"t": np.linspace(0, 1, 5), "y": np.full(5, y1)})
