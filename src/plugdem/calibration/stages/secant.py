"""The ``secant`` stage: solve "responses = targets" for as many factors as responses by
Broyden's method (the secant method when there is one factor), where a response surface
would spend a whole design on the same answer.

For a block whose responses move smoothly and monotonically with its factors (the
sliding angle with the substrate–steel friction, the pile with the rolling friction, a
shear test's friction angle and cohesion with the bonds' stiffness and strength) a
root finder reaches the target in a few runs: one at the start point and one probe per
factor (run together: they are independent), then one Newton step per round from the
best point so far with the Jacobian updated by Broyden's rank-one rule, until every
response is within ``tolerance_percent`` of its target or ``max_runs`` have run. With
``batch`` = n > 1 a round also runs n − 1 points further along the Newton step (1.25,
0.75, 1.5 … of it), which keeps n workers busy and updates the slope near the root.

The stage works in the factors' coded units (log factors in log space); the residual of
a response is its relative error (y − target) / |target|. A Newton step is capped at
``max_step`` coded units (its direction kept) and clipped to the factors' physical
bounds; a step whose run fails is halved back towards the best point. Its point is the
best run (the smallest largest |relative error|): a simulated point, not a prediction,
which a ``verify`` stage after it replicates.

``common_seed = true`` runs every point of the stage with one seed (common random
numbers: Law & Kelton, *Simulation Modeling and Analysis*, ch. 11): where a seed draws
the specimen (a pile's or a bed's packing, a shear specimen), every point is then the
same specimen with other parameters, so a secant's slope is the response's and not the
specimens' scatter, and a specimen cached by its seed is built once for the stage. The
``verify`` stage after it runs fresh seeds: the calibration is then shown on specimens
it was not found on.

Broyden's update (Broyden 1965, Math. Comp. 19:577; Dennis & Schnabel, *Numerical
Methods for Unconstrained Optimization and Nonlinear Equations*, 1983, §8.1): with the
step s = x₊ − x and the change of the residuals y = r(x₊) − r(x),
J₊ = J + (y − J s) sᵀ / (sᵀ s), the smallest change of J (Frobenius norm) for which
J₊ s = y; the Newton step from x is −J⁻¹ r(x). An update that flips the sign of det J
is refused (:func:`broyden_update`).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from plugdem import doe
from plugdem.calibration.specs import StageSpec
from plugdem.calibration.stages.common import (
    POINT_CALIBRATED,
    Region,
    StageCheck,
    StageContext,
    StageError,
    StageOutput,
    StageType,
    centre_hold,
    runs_json,
)


class SecantStage(StageSpec):
    type: Literal["secant"]
    factors: list[str] | None = None
    responses: list[str] | None = None
    start: dict[str, float] | None = None
    probe: float = Field(0.5, gt=0, le=2.0)
    max_step: float = Field(1.0, gt=0)
    tolerance_percent: float = Field(1.0, gt=0)
    max_runs: int = Field(6, ge=2, le=50)
    batch: int = Field(1, ge=1, le=8)
    common_seed: bool = False

    def names(self, block) -> list[str]:
        return list(self.factors or [f.name for f in block.factors])

    def targets(self, block) -> list[str]:
        return list(self.responses or [r.name for r in block.responses
                                       if r.target is not None])

    def active_factors(self, block, index: int) -> int | None:
        return len(self.names(block))


def _residuals(record, names: list[str], targets: np.ndarray) -> np.ndarray | None:
    if not (record.done and record.responses):
        return None
    y = np.array([record.responses.get(n, math.nan) for n in names], dtype=float)
    if not np.all(np.isfinite(y)):
        return None
    return (y - targets) / np.abs(targets)


def broyden_update(jac: np.ndarray, step: np.ndarray, dr: np.ndarray
                   ) -> tuple[np.ndarray, bool]:
    """Broyden's rank-one update of ``jac`` for a step ``step`` that changed the residuals
    by ``dr``: J + (dr − J s) sᵀ / (sᵀ s). Refused (``jac`` returned, False) when it
    would flip the sign of the Jacobian's determinant — in one dimension, the sign of the
    slope: a noisy response (a pile's angle scatters by a degree between specimens)
    measured at two close points can give a secant of the wrong sign, and a Newton step
    on it runs away from the root. The responses are assumed to keep their direction
    of change over the stage's range."""
    ss = float(step @ step)
    if ss == 0:
        return jac, False
    new = jac + np.outer(dr - jac @ step, step) / ss
    if np.sign(np.linalg.det(new)) != np.sign(np.linalg.det(jac)):
        return jac, False
    return new, True


def _coded_bound(f: doe.Factor, v: float, side: int) -> float:
    """A physical bound in the factor's coded units (±inf where there is none, or at
    0 for a log factor)."""
    if math.isinf(v) or (f.log and v <= 0):
        return -math.inf if side < 0 else math.inf
    return float(f.to_coded(v))


def run(stage: SecantStage, ctx: StageContext, hold: dict[str, float] | None = None,
        point: dict[str, float] | None = None) -> StageOutput:
    """Broyden's method from the start point (see the module docstring)."""
    block = ctx.block
    where = f"{block.label}/{stage.label}"
    names, rnames = stage.names(block), stage.targets(block)
    factors = [block.factor(n).to_factor() for n in names]
    targets = np.array([float(block.response_spec(n).target) for n in rnames])
    k = len(names)
    hold = centre_hold(block, names, hold)
    bounds = [block.factor(n).physical_bounds for n in names]
    lo_c = np.array([_coded_bound(f, b[0], -1) for f, b in zip(factors, bounds, strict=True)])
    hi_c = np.array([_coded_bound(f, b[1], +1) for f, b in zip(factors, bounds, strict=True)])
    x0 = np.zeros(k) if stage.start is None else np.array(
        [float(f.to_coded(stage.start[n])) for f, n in zip(factors, names, strict=True)])
    x0 = np.clip(x0, lo_c, hi_c)

    def actual(x: np.ndarray) -> dict[str, float]:
        return {n: float(f.to_actual(v)) for f, n, v in zip(factors, names, x, strict=True)}

    history: list[dict] = []
    records: list = []

    def run_points(xs: list[np.ndarray], kinds: list[str]) -> list[np.ndarray | None]:
        batch = [ctx.params(hold, actual(x)) for x in xs]
        recs = ctx.run(stage, batch, start_index=len(records))
        records.extend(recs)
        out = []
        for x, kind, rec in zip(xs, kinds, recs, strict=True):
            r = _residuals(rec, rnames, targets)
            history.append({
                "run": len(history), "kind": kind, "coded": x.tolist(),
                "actual": list(actual(x).values()), "status": rec.status,
                "responses": {n: (rec.responses or {}).get(n) for n in rnames},
                "error_percent": None if r is None else (100 * r).tolist()})
            out.append(r)
        return out

    # the start point and one probe per factor, in one batch
    probe_x = []
    for j in range(k):
        x = x0.copy()
        step = stage.probe if x0[j] + stage.probe <= hi_c[j] else -stage.probe
        x[j] += step
        probe_x.append(x)
    res = run_points([x0, *probe_x], ["start"] + ["probe"] * k)
    if res[0] is None:
        raise StageError(f"{where}: the run at the start point {actual(x0)} failed or gave "
                         f"no {', '.join(rnames)}")
    jac = np.zeros((k, k))
    for j, (x, r) in enumerate(zip(probe_x, res[1:], strict=True)):
        if r is None:
            raise StageError(f"{where}: the probe run along {names[j]} ({actual(x)}) failed")
        jac[:, j] = (r - res[0]) / (x[j] - x0[j])
    done_x = [x0, *probe_x]
    done_r = list(res)

    def best_index() -> int:
        errs = [np.max(np.abs(r)) if r is not None else math.inf for r in done_r]
        return int(np.argmin(errs))

    rejected: list[int] = []  # runs whose Broyden update was refused (sign flip)

    def xs_index(xs: list[np.ndarray], x: np.ndarray) -> int:
        return next(i for i, v in enumerate(xs) if v is x)

    tol = stage.tolerance_percent / 100
    stop = f"max_runs ({stage.max_runs}) reached"
    failed_in_row = 0
    while True:
        b = best_index()
        if np.max(np.abs(done_r[b])) <= tol:
            stop = f"every response within {stage.tolerance_percent:g} % of its target"
            break
        if len(records) >= stage.max_runs:
            break
        try:
            cond = np.linalg.cond(jac)
        except np.linalg.LinAlgError:
            cond = math.inf
        if not math.isfinite(cond) or cond > 1e10:
            moves = ", ".join(f"d({rn})/d({fn}) = {jac[i, j]:.3g}"
                              for i, rn in enumerate(rnames) for j, fn in enumerate(names))
            raise StageError(f"{where}: the responses do not move independently with the "
                             f"factors (Jacobian of the relative errors per coded unit: "
                             f"{moves}); choose factors that move them")
        dx = -np.linalg.solve(jac, done_r[b])
        if failed_in_row:
            dx *= 0.5 ** failed_in_row
        big = float(np.max(np.abs(dx)))
        if big > stage.max_step:
            dx *= stage.max_step / big
        # the Newton point and, with batch = n > 1, n − 1 more along the same step at
        # 1.25, 0.75, 1.5, 0.5 … of it, run together: the extra workers measure the
        # slope near the root (the Jacobian's update) instead of waiting
        n = min(stage.batch, stage.max_runs - len(records))
        fractions = [1.0] + [1.0 + (-1) ** m * 0.25 * (m // 2 + 1) for m in range(n - 1)]
        xs = [np.clip(done_x[b] + f * dx, lo_c, hi_c) for f in fractions]
        if all(np.allclose(x, done_x[b], rtol=0, atol=1e-9) for x in xs):
            stop = "the Newton step left the factors' physical bounds"
            break
        kind = "newton" if not failed_in_row else "halved"
        res_new = run_points(xs, [kind] * len(xs))
        if all(r is None for r in res_new):
            failed_in_row += 1
        else:
            failed_in_row = 0
        base_x, base_r = done_x[b], done_r[b]
        for x_new, r_new in zip(xs, res_new, strict=True):
            done_x.append(x_new)
            done_r.append(r_new)
            if r_new is None:
                continue
            jac, kept = broyden_update(jac, x_new - base_x, r_new - base_r)
            if not kept:
                rejected.append(len(history) - len(xs) + xs_index(xs, x_new))

    b = best_index()
    x_best = done_x[b]
    pt = actual(x_best)
    converged = bool(np.max(np.abs(done_r[b])) <= tol)
    half = 0.5 * stage.probe
    region = Region([doe.Factor(name=f.name, low=float(f.to_actual(c - half)),
                                high=float(f.to_actual(c + half)), units=f.units, log=f.log)
                     for f, c in zip(factors, x_best, strict=True)], hold)
    result = {
        "factors": names, "responses": rnames, "targets": targets.tolist(),
        "tolerance_percent": stage.tolerance_percent, "history": history, "best": b,
        "converged": converged, "stop": stop, "point": pt, "jacobian": jac.tolist(),
        "updates_refused": rejected,
        "error_percent": (100 * done_r[b]).tolist(), "region": region.to_dict(),
        "runs": runs_json(records),
    }
    method = (f"Broyden root of {', '.join(rnames)} = target over {', '.join(names)} "
              f"(run {b} of {len(records)}, largest error "
              f"{100 * float(np.max(np.abs(done_r[b]))):.2f} %)")
    return StageOutput("secant", result, region=region, point=pt, method=method)


def check(c: StageCheck) -> None:
    st: SecantStage = c.stage
    names = st.factors or c.fnames
    c.need_factors("factors", st.factors, c.fnames)
    for n in st.responses or []:
        c.need_response("responses", n, True)
    rn = st.responses or [n for n in c.rnames if n in c.targets]
    if len(names) != len(rn):
        c.add(f": a secant stage solves as many responses as factors; it has "
              f"{len(names)} factor(s) ({', '.join(names)}) and {len(rn)} response(s) with a "
              f"target ({', '.join(rn) or 'none'}); name them with 'factors' and "
              "'responses'")
    if st.max_runs < len(names) + 1:
        c.add(f".max_runs: {st.max_runs} is fewer than the start point and one probe per "
              f"factor ({len(names) + 1})")
    if st.start is not None:
        c.need_factors("start", list(st.start), names)


def line(out: StageOutput) -> str:
    r = out.result
    err = ", ".join(f"{n} {e:+.2f} %" for n, e in zip(r["responses"], r["error_percent"],
                                                      strict=True))
    return (f"{r['stop']}; best run {r['best']} of {len(r['history'])} ({err})")


STAGE = StageType("secant", SecantStage, run, check, line, order=25, holds=True,
                  point=POINT_CALIBRATED)
