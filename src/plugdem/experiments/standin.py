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
from pydantic import Field

from plugdem.experiments.base import (
    DIMENSIONLESS,
    Curve,
    Experiment,
    ExperimentSettings,
    Response,
    Result,
    number_as_given,
    register,
)


class StandInSettings(ExperimentSettings):
    """The settings of :class:`StandIn` (see the module docstring)."""

    noise_deg: float = Field(0.05, ge=0.0, alias="noise", description="standard deviation "
                             "of the Gaussian noise on y1 and y2, deg")
    fail_above: float | None = Field(None, json_schema_extra=DIMENSIONLESS, description=(
        "a run fails where x.a, a pure number, is above it; None: none fails"))
    sleep_s: float = Field(0.0, ge=0.0, description="how long each run takes, s")


@register("standin")
class StandIn(Experiment):
    responses = {"y1": "deg", "y2": "deg"}
    curves = {"t": Curve("s", "sample times (0 … 1)"),
              "y": Curve("deg", "a constant signal equal to y1")}
    parameters_used = ("x.a", "x.b", "x.c")
    settings = StandInSettings

    def __init__(self, *, noise: float = 0.05, fail_above: float | None = None,
                 sleep_s: float = 0.0, **kw):
        super().__init__(**kw)
        self._keep_settings(self.validate_settings(
            {"noise": noise, "fail_above": fail_above, "sleep_s": sleep_s}))
        self.fail_above = number_as_given(fail_above, self._cfg.fail_above)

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
