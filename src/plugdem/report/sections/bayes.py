"""The report section of a ``bayes`` stage: posterior and credible intervals beside the
response-surface optimum, correlations, what the targets cannot identify, the
surrogates' cross-validated error, Sobol' indices beside the screening, the
verification at the posterior mode, and the stage's figures."""

from __future__ import annotations

from html import escape
from typing import Any

from plugdem.report import bayes_figures as BF
from plugdem.report import doe_figures as F
from plugdem.report import html as H
from plugdem.report.data import BlockInfo, StageInfo
from plugdem.report.experiment_figures import ArtefactImage
from plugdem.report.sections.parts import verification_table
from plugdem.report.sections.registry import Measured, StageSection


def _mean_err(row: dict[str, Any]) -> H.Cell:
    if not row:
        return H.Cell("—", num=True)
    return H.Cell(f"{H.fmt(row.get('mean'))} ({H.fmt_pct(row.get('relative_error_percent'))})",
                  num=True)


def _ci(v) -> str:
    return "—" if not v else f"{H.fmt(v[0])} – {H.fmt(v[1])}"


def render(b, blk: BlockInfo, st: StageInfo, r: dict[str, Any]) -> None:
    post = r["posterior"]
    params = r["parameters"]
    units = r.get("param_units") or {}
    new = sum(len(x["proposals"]) for x in r.get("rounds", []))
    b.add(H.note(
        f"Gaussian-process surrogates of {r['n_runs_fitted']} runs (stored runs of stages "
        f"{', '.join(r['used_stages'])}" + (f", plus {new} proposed by this stage" if new
                                            else "") + "); targets: "
        + ", ".join(f"{n} = {H.fmt(t)} ± {H.fmt(r['spreads'].get(n))}"
                    for n, t in r["targets"].items() if t is not None)
        + f". Prior: uniform on {r.get('prior_bounds_source', 'the factors’ ranges')}"
        + ("" if not any(p.get("kind") == "normal" for p in post.get("priors", []))
           else " (normal where the plan says)") + ". "
        + ("The posterior mode is ADOPTED as the calibrated value." if r.get("adopted")
           else "Reported beside the response-surface optimum, not adopted.")))

    # cannot identify
    notes = [f"<b>{escape(i['parameter'])}</b>: {escape(i['reason'])}"
             for i in post["identifiability"] if not i["identified"]]
    notes += [f"<b>{escape(n)}</b>: no run used varies it (all at {H.fmt(v)}): held there, outside "
              "the surrogates" for n, v in (r.get("not_varied") or {}).items()]
    if notes:
        b.add('<p class="note bad"><b>Cannot identify.</b> ' + "<br>".join(notes) + "</p>")
    else:
        b.add(H.note("Every parameter is identified by the targets (posterior sd ≤ "
                     f"{post.get('identifiability_threshold', 0.7):g} of the prior sd, and no "
                     "unconstrained combination).", "ok"))

    rows = []
    for row in post["summary"]:
        p = row["parameter"]
        lo, hi = r["bounds"][p]
        rows.append((p + (f" ({units[p]})" if units.get(p) else ""), _ci([lo, hi]),
                     H.num(row["mean"]), H.num(row["median"]), H.num(row["map"]),
                     H.Cell(_ci(row["ci68"]), num=True), H.Cell(_ci(row["ci95"]), num=True),
                     H.num(row["contraction"], 2),
                     H.Cell("yes" if row["identified"] else "NO",
                            cls="good" if row["identified"] else "bad")))
    for n, v in (r.get("not_varied") or {}).items():
        rows.append((n, "—", "—", "—", H.num(v), "—", "—", "—", H.Cell("NO (not varied)",
                                                                      cls="bad")))
    b.add(H.table(["parameter", "prior range", "mean", "median", "mode (MAP)", "68 % CI",
                   "95 % CI", "sd / prior sd", "identified"], rows,
                  caption="Posterior summary (credible intervals are equal-tailed)"))

    ref = r.get("reference")
    if ref:
        rows = []
        for n, x in ref["factors"].items():
            inside = x.get("inside_ci95")
            rows.append((n, H.num(x["rsm"], 5) if not x.get("held") else
                         H.Cell(f"{H.fmt(x['rsm'], 5)} (held)", num=True),
                         H.num(x["map"], 5), H.Cell(_ci(x.get("ci95")), num=True),
                         H.Cell({True: "yes", False: "no", None: "—"}[inside],
                                cls={True: "good", False: "bad", None: "dim"}[inside]),
                         H.num(x.get("z"), 3)))
        b.add(H.table(["factor", "response-surface optimum", "posterior mode", "95 % CI",
                       "optimum inside the 95 % CI", "(optimum − mean) / sd"], rows,
                      caption=f"Beside the response-surface optimum ({ref['source']})"))
        at = ref.get("surrogate_at_optimum") or {}
        ver = (ref.get("verification") or {}).get("responses") or {}
        mine = (r.get("verification") or {}).get("responses") or {}
        rows = []
        for n in r["responses"]:
            a, v, m = at.get(n) or {}, ver.get(n) or {}, mine.get(n) or {}
            rows.append((n, H.num(r["targets"].get(n)),
                         H.Cell(f"{H.fmt(a.get('predicted'))} ± "
                                f"{H.fmt(a.get('surrogate_std'), 2)}" if a else "—", num=True),
                         _mean_err(v), _mean_err(m)))
        b.add(H.table(["response", "target", "surrogate at the RSM optimum",
                       "verified at the RSM optimum", "verified at the posterior mode"], rows,
                      caption="The two calibrations measured against the targets"))
    else:
        b.add(H.note("No response-surface optimum in this block to compare with.", "missing"))

    files = r.get("files") or {}
    if files.get("corner"):
        b.add(b.figure("corner", lambda: ArtefactImage(files["corner"]),
                       "Corner plot of the posterior: marginal histograms (dashed: 2.5, 50 and "
                       "97.5 % quantiles) and pairwise densities (39 % and 86 % contours); red "
                       "dashed: the posterior mode. A long band is a trade-off the targets do "
                       "not resolve.", svg=False, kind="corner"))
    b.add(b.figure("intervals", lambda: BF.intervals(r, units),
                   "Credible intervals per parameter (thick: 68 %, thin: 95 %) over the prior "
                   "range (grey), posterior mean (circle on the line), mode (green triangle "
                   "above) and the response-surface optimum (orange triangle below).",
                   kind="intervals"))

    k = len(params)
    corr = post.get("correlation") or []
    if k > 1 and corr:
        b.add(H.table(["", *params], [(p, *[H.Cell(f"{corr[i][j]:+.2f}", num=True,
                                                   cls="bad" if i != j and abs(corr[i][j]) > 0.8
                                                   else "") for j in range(k)])
                                      for i, p in enumerate(params)],
                      caption="Posterior correlations (|ρ| > 0.8 marked: a ridge)"))
    dirs = post.get("principal_directions") or []
    if dirs:
        b.add(H.note(f"Constrained principal directions: {post.get('n_constrained_directions')}"
                     f" of {len(dirs)} (contraction "
                     + ", ".join(f"{d['contraction']:.2f}" for d in dirs) + ")."))

    cv = r.get("surrogate_cv") or {}
    b.add(H.table(["response", "cross-validation", "runs", "RMSE", "max |error|", "Q²",
                   "runs inside 95 % interval", "noise sd"],
                  [(n, (c.get("method") or "").split(" (")[0], c.get("n_runs"),
                    H.num(c.get("rmse")), H.num(c.get("max_abs_error")), H.num(c.get("q2")),
                    H.Cell(H.fmt_pct(100 * c["coverage_95"], signed=False)
                           if c.get("coverage_95") is not None else "—", num=True),
                    H.num(c.get("noise_std"))) for n, c in cv.items()],
                  caption="Surrogate error (held-out predictions of the runs)"))
    if files.get("loo"):
        b.add(b.figure("loo", lambda: ArtefactImage(files["loo"]),
                       "Surrogate cross-validation: each run's held-out prediction against "
                       "its simulated value with 95 % predictive error bars and the 1:1 line.",
                       svg=False, kind="loo"))

    sob = r.get("sobol") or {}
    comp = r.get("comparison_with_screening") or {}
    if sob:
        rows = []
        for n, s in sob.items():
            crow = {x["parameter"]: x for x in (comp.get(n) or {}).get("rows", [])}
            for x in s["rows"]:
                c = crow.get(x["parameter"], {})
                rows.append((n, x["parameter"], H.Cell(f"{x['S1']:.3f} ± {x['S1_conf']:.3f}",
                                                       num=True),
                             H.Cell(f"{x['ST']:.3f} ± {x['ST_conf']:.3f}", num=True),
                             x.get("rank_ST", "—"), H.num(c.get("screening_percent")),
                             c.get("rank_screening") or "—"))
        cap = "Sobol' indices of the surrogates" + (
            f" beside the screening ({r['screening_stage']} stage)"
            if r.get("screening_stage") else " (no screening stage in this block)")
        b.add(H.table(["response", "parameter", "S1", "ST", "rank (ST)", "screening %",
                       "rank (screening)"], rows, caption=cap))
        b.add(b.figure("sobol", lambda: BF.sobol_vs_screening(r),
                       "Sobol' total (ST) and first-order (S1) indices of each response over "
                       "the prior box, with 95 % bootstrap intervals"
                       + (", beside the screening's % contributions (hatched, as fractions)"
                          if comp else "") + ".", kind="sobol"))
    else:
        b.add(H.note("Sobol' indices not computed (sobol_n = 0).", "missing"))

    ver = (r.get("verification") or {}).get("responses") or {}
    if ver:
        b.add("<h4>Verification at the posterior mode</h4>")
        b.add(H.note("Replicate runs (each its own seed) at "
                     + ", ".join(f"{k} = {v:.5g}" for k, v in r["point"].items())
                     + "; predicted: the surrogate's mean with a 95 % interval for a new run."))
        b.add(verification_table(blk, ver))
        vunits = {n: blk.response_units(n) for n in ver}
        b.add(b.figure("verification", lambda: F.verification(ver, vunits),
                       "Verification at the posterior mode: replicates, mean ± sd, the "
                       "surrogate's prediction (95 % interval), the target ± spread.",
                       kind="verification"))
    rounds = r.get("rounds") or []
    if rounds:
        rows = [(x["round"], i + 1, ", ".join(f"{k} = {v:.4g}" for k, v in
                                              p["parameters"].items()),
                 H.num(p.get("variance_reduction")), p.get("status", ""))
                for x in rounds for i, p in enumerate(x["proposals"])]
        b.add(H.table(["round", "#", "proposed run", "variance reduction (score)", "status"],
                      rows, caption="Runs proposed by the stage (integrated-variance criterion)"))
    d = post.get("mcmc") or {}
    if d:
        tau = d.get("autocorr_time") or {}
        b.add(H.note(f"MCMC: {d.get('n_walkers')} walkers × {d.get('n_steps')} steps "
                     f"({d.get('moves')}), burn-in {d.get('burn_in')}, thin {d.get('thin')} → "
                     f"{d.get('n_samples')} samples; acceptance "
                     f"{H.fmt(d.get('acceptance_fraction_mean'), 2)}; τ_max "
                     f"{H.fmt(max(tau.values()) if tau else None, 3)}; ESS ≈ "
                     f"{d.get('effective_sample_size') or 0:.0f}; converged: "
                     f"{'yes' if d.get('converged') else 'NO'}."))
    if files.get("traces"):
        b.add(b.figure("traces", lambda: ArtefactImage(files["traces"]),
                       "Walker traces per parameter, burn-in shaded: after it the walkers "
                       "should form one stationary band.", svg=False, kind="traces"))
    warns = [w for w in r.get("warnings", []) if " is not identified: " not in w]
    if warns:
        b.add('<p class="note warn"><b>Warnings.</b> ' + "<br>".join(
            escape(w) for w in warns) + "</p>")


def _rows(r: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The verification replicates at the posterior mode."""
    return (r.get("verification") or {}).get("responses") or {}


def _adopted(r: dict[str, Any]) -> bool:
    return bool(r.get("adopted"))


def _replicates(records: list, r: dict[str, Any]) -> list:
    """Its last runs are the verification replicates."""
    n = max((row.get("n") or 0 for row in _rows(r).values()), default=0)
    return records[-n:] if n else []


SECTION = StageSection("bayes", "Bayesian calibration", render,
                       Measured(_rows, verifies=_adopted, note=" (adopted)", at_mode=True,
                                rank=1, replicates=_replicates))
