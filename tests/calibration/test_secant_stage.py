"""The secant (Broyden) stage on the analytic stand-in:
y1 = 45 + 2a + 3b - 1.5a² - b² + 0.8ab + 0.5c, y2 = 24 + 1.5a - 2c + 0.5c²."""

from __future__ import annotations

import pytest

from plugdem.calibration import PlanError
from plugdem.experiments.standin import StandIn

from .test_stages import plan, run, seeds, stage


def _block(stages, factors=("x.c",), responses=(("y2", 23.0),), noise=0.0):
    ranges = {"x.a": (-0.6, 0.6), "x.b": (-0.6, 0.6), "x.c": (-0.5, 1.5)}
    return {"name": "s", "experiment": "standin", "settings": {"noise": noise},
            "responses": [{"name": n, "target": t, "spread": 0.2} for n, t in responses],
            "factors": [{"name": f, "low": ranges[f][0], "high": ranges[f][1]}
                        for f in factors],
            "stages": stages}


def test_one_factor_reaches_the_target_in_a_few_runs(tmp_path):
    """y2(c) at a = 0: 24 − 2c + 0.5c² = 23 at c = 2 − √2 ≈ 0.586; the secant method
    from the centre (c = 0.5) and a probe at 1.0 converges superlinearly."""
    p = plan([_block([{"type": "secant", "tolerance_percent": 0.01, "max_runs": 8},
                      {"type": "verify", "replicates": 1, "tolerance_percent": 1}])])
    result = run(p, tmp_path)
    assert result.exit_code == 0, result.message
    r = stage(tmp_path, "s", "secant")["result"]
    assert r["converged"] and "within" in r["stop"]
    assert len(r["history"]) <= 5
    assert [h["kind"] for h in r["history"][:2]] == ["start", "probe"]
    c = result.calibrated["x.c"].value
    assert c == pytest.approx(2 - 2 ** 0.5, abs=1e-3)
    assert StandIn.truth(0.0, 0.0, c)[1] == pytest.approx(23.0, rel=1e-4)
    assert result.calibrated["x.c"].stage == "secant"


def test_two_factors_two_responses(tmp_path):
    """(a, c) with y1 = 46 and y2 = 24 at b = 0: Broyden on the 2 × 2 system."""
    p = plan([_block([{"type": "secant", "tolerance_percent": 0.05, "max_runs": 10}],
                     factors=("x.a", "x.c"), responses=(("y1", 46.0), ("y2", 24.0)))])
    result = run(p, tmp_path)
    assert result.exit_code == 0, result.message
    r = stage(tmp_path, "s", "secant")["result"]
    assert r["converged"], r["stop"]
    a, c = result.calibrated["x.a"].value, result.calibrated["x.c"].value
    y1, y2 = StandIn.truth(a, 0.0, c)
    assert y1 == pytest.approx(46.0, rel=5e-4) and y2 == pytest.approx(24.0, rel=5e-4)
    assert len(r["history"]) < 10


def test_a_factor_that_does_not_move_the_response_is_refused(tmp_path):
    p = plan([_block([{"type": "secant"}], factors=("x.b",))])
    result = run(p, tmp_path)
    assert result.exit_code != 0
    assert "do not move" in result.message and "x.b" in result.message


def test_max_runs_stops_and_keeps_the_best_run(tmp_path):
    p = plan([_block([{"type": "secant", "tolerance_percent": 1e-6, "max_runs": 3}])])
    result = run(p, tmp_path)
    assert result.exit_code == 0, result.message
    r = stage(tmp_path, "s", "secant")["result"]
    assert len(r["history"]) == 3 and not r["converged"] and "max_runs" in r["stop"]
    errs = [max(abs(e) for e in h["error_percent"]) for h in r["history"]]
    assert r["best"] == errs.index(min(errs))


def test_resume_reruns_nothing(tmp_path):
    p = plan([_block([{"type": "secant", "tolerance_percent": 0.01, "max_runs": 8}])])
    first = run(p, tmp_path)
    again = run(p, tmp_path, resume=True)
    assert again.exit_code == 0 and again.executed == 0 and first.executed > 0
    assert again.calibrated["x.c"].value == first.calibrated["x.c"].value


@pytest.mark.parametrize("stages, factors, responses, word", [
    ([{"type": "secant"}], ("x.a", "x.c"), (("y2", 23.0),), "as many responses as factors"),
    ([{"type": "secant", "max_runs": 2}], ("x.a", "x.c"), (("y1", 46.0), ("y2", 24.0)),
     "max_runs"),
    ([{"type": "secant", "factors": ["x.q"]}], ("x.c",), (("y2", 23.0),), "x.q"),
    ([{"type": "secant", "start": {"x.a": 0.1}}], ("x.c",), (("y2", 23.0),), "start"),
])
def test_plan_check(stages, factors, responses, word):
    with pytest.raises(PlanError, match=word):
        plan([_block(stages, factors=factors, responses=responses)])


def test_report_has_the_secant_section_and_figure(tmp_path):
    from plugdem.report.build import build_report

    p = plan([_block([{"type": "secant", "tolerance_percent": 0.01, "max_runs": 8},
                      {"type": "verify", "replicates": 1, "tolerance_percent": 1}])])
    assert run(p, tmp_path).exit_code == 0
    rep = build_report(tmp_path / "out", svg=False)
    assert rep.warnings == []
    html = rep.html.read_text()
    assert "Runs of the root finder" in html and "root finding" in html
    assert any("secant" in str(f) for f in rep.figures)


def test_a_batch_brackets_the_newton_point_and_needs_fewer_rounds(tmp_path):
    """batch = 2: each round runs the Newton point and 1.25 of its step together; the
    root is found in no more rounds than with one point per round."""
    def rounds(batch, out):
        p = plan([_block([{"type": "secant", "tolerance_percent": 0.01, "max_runs": 12,
                           "batch": batch}])])
        result = run(p, out)
        assert result.exit_code == 0, result.message
        r = stage(out, "s", "secant")["result"]
        assert r["converged"]
        assert result.calibrated["x.c"].value == pytest.approx(2 - 2 ** 0.5, abs=1e-3)
        return r

    one, two = rounds(1, tmp_path / "one"), rounds(2, tmp_path / "two")
    newton_two = [h for h in two["history"] if h["kind"] == "newton"]
    assert len(newton_two) % 2 == 0 and len(newton_two) >= 2
    first, second = newton_two[0]["coded"][0], newton_two[1]["coded"][0]
    start = two["history"][0]["coded"][0]
    assert (second - start) / (first - start) == pytest.approx(1.25)
    n_one = len([h for h in one["history"] if h["kind"] == "newton"])
    assert len(newton_two) // 2 <= n_one


def test_broyden_update_refuses_a_slope_of_the_wrong_sign():
    """The standard pile: 44.17° at μr 0.14, 50.62° at 0.185 (slope > 0), then 44.10° at
    0.147 (scatter): the secant through the last two points has the wrong sign."""
    import numpy as np

    from plugdem.calibration.stages.secant import broyden_update

    jac = np.array([[(50.62 - 44.17) / 45.19 / 0.5]])  # per coded unit (probe 0.5)
    same, kept = broyden_update(jac, np.array([0.08]), np.array([(44.10 - 44.17) / 45.19]))
    assert not kept and same is jac
    new, kept = broyden_update(jac, np.array([0.08]), np.array([(44.60 - 44.17) / 45.19]))
    assert kept and 0 < new[0, 0] < jac[0, 0]
    two = np.array([[1.0, 0.2], [0.1, 1.0]])
    upd, kept = broyden_update(two, np.array([0.1, 0.0]), np.array([0.09, 0.012]))
    assert kept and np.allclose(upd @ [0.1, 0.0], [0.09, 0.012])  # the secant condition


def test_the_calibrated_preset_carries_the_plans_fixed_values(tmp_path):
    """Every run used the plan's [fixed] x.a = 0.3: a preset without it would not give the
    verified response. y2 = 24 + 1.5a − 2c + 0.5c² = 23 at a = 0.3: c = 2 − √1.1."""
    from plugdem.presets import load_preset

    p = plan([_block([{"type": "secant", "tolerance_percent": 0.01, "max_runs": 8},
                      {"type": "verify", "replicates": 1, "tolerance_percent": 1}])],
             fixed={"x.a": 0.3})
    result = run(p, tmp_path)
    assert result.exit_code == 0, result.message
    c = result.calibrated["x.c"].value
    assert c == pytest.approx(2 - 1.1 ** 0.5, abs=1e-3)
    preset = load_preset(result.preset_path)
    assert preset["x"]["a"] == 0.3 and preset["x"]["c"] == c
    assert preset["calibration"]["fixed"] == {"x.a": 0.3}
    y2 = StandIn.truth(preset["x"]["a"], preset["x"]["b"], preset["x"]["c"])[1]
    assert y2 == pytest.approx(23.0, rel=1e-4)


def test_common_seed_runs_every_point_on_one_seed_and_verify_on_fresh_ones(tmp_path):
    """Common random numbers: with noise, every secant point shares one seed (the
    stand-in's noise is then the same offset at every point, so the slope is exact);
    the verify replicates each get their own."""
    p = plan([_block([{"type": "secant", "tolerance_percent": 0.01, "max_runs": 8,
                       "common_seed": True},
                      {"type": "verify", "replicates": 2, "tolerance_percent": 2}],
                     noise=0.05)])
    result = run(p, tmp_path)
    assert result.exit_code == 0, result.message
    secant, verify = seeds(tmp_path, "secant"), seeds(tmp_path, "verify")
    assert len(secant) >= 3 and len(set(secant)) == 1
    assert len(set(verify)) == 2 and secant[0] not in verify
    # the same draw at every point: y2 + offset = 23 is solved as if noise-free
    r = stage(tmp_path, "s", "secant")["result"]
    assert r["converged"]
    offsets = [h["responses"]["y2"] - StandIn.truth(0.0, 0.0, h["actual"][0])[1]
               for h in r["history"]]
    assert max(offsets) - min(offsets) < 1e-12 and abs(offsets[0]) > 1e-4
    c = result.calibrated["x.c"].value
    assert StandIn.truth(0.0, 0.0, c)[1] + offsets[0] == pytest.approx(23.0, rel=1e-4)
