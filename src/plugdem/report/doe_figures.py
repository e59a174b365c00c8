"""Figures of the classical path: screening, steepest ascent, response surfaces,
residual diagnostics, verification, the joint fit's overlay plot.

Every function returns a matplotlib :class:`~matplotlib.figure.Figure` (Agg canvas) and
draws with the report's palette (:mod:`plugdem.report.style`); nothing is saved here.

Significance line of the Pareto chart (Montgomery, *Design and Analysis of
Experiments*, §6.5; Lenth 1989, *Technometrics* 31:469): an effect is significant at
level α when |E| > t(1 − α/2, df)·SE(E). SE and df come from the screening's error
estimate: dummy columns of a Plackett-Burman design, pure error of replicated points,
or, for saturated designs, Lenth's pseudo standard error PSE with df = m/3 (the line is
then Lenth's margin of error ME = t(0.975, m/3)·PSE).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from itertools import combinations
from typing import Any

import numpy as np
from matplotlib.lines import Line2D
from scipy import stats

from plugdem.report import style as S


# ---- screening ------------------------------------------------------------------------
def significance_line(effects: Sequence[Mapping[str, Any]], error_df: float | None,
                      alpha: float = 0.05) -> tuple[float | None, float | None, float | None]:
    """(line in effect units, SE of an effect, t critical) from stored effects
    (SE = |effect / t| of any row with a finite, non-zero t)."""
    se = None
    for e in effects:
        t, eff = e.get("t"), e.get("effect")
        if t not in (None, 0) and eff is not None and math.isfinite(t):
            se = abs(eff / t)
            break
    if se is None or not error_df or error_df <= 0:
        return None, se, None
    tcrit = float(stats.t.ppf(1 - alpha / 2, error_df))
    return tcrit * se, se, tcrit


def pareto(effects: Sequence[Mapping[str, Any]], *, error_method: str, error_df: float | None,
           selected: Sequence[str], alpha: float, response: str, units: str = ""):
    """Horizontal Pareto chart of |effect| (largest on top), coloured by sign, with the
    significance line t(1 − α/2, df)·SE."""
    rows = sorted(effects, key=lambda e: abs(e.get("effect") or 0.0))
    names = [e["factor"] for e in rows]
    vals = np.array([abs(e.get("effect") or 0.0) for e in rows])
    signs = [((e.get("effect") or 0.0) >= 0) for e in rows]
    line, se, tcrit = significance_line(effects, error_df, alpha)
    with S.styled():
        fig = S.figure(6.4, max(2.2, 0.42 * len(rows) + 1.3))
        ax = fig.add_subplot()
        colors = [S.SIM if s else S.NEGATIVE for s in signs]
        bars = ax.barh(range(len(rows)), vals, color=colors, height=0.62)
        for b, n in zip(bars, names, strict=True):
            if n not in selected:
                b.set_alpha(0.45)
        ax.set_yticks(range(len(rows)), [f"{n}{'  ✓' if n in selected else ''}" for n in names])
        for i, v in enumerate(vals):
            ax.text(v, i, f" {v:.3g}", va="center", fontsize=8.5, color=S.INK)
        if line is not None:
            lbl = ("Lenth margin of error" if error_method.startswith("Lenth")
                   else "significance limit")
            ax.axvline(line, color=S.TARGET, ls="--", lw=1.3,
                       label=f"{lbl}: t({1 - alpha / 2:.3g}, {error_df:.3g}) × SE = {line:.3g}")
        ax.set_xlabel(f"|effect| on {S.label(response, units)}")
        ax.set_xlim(0, max(vals.max() if vals.size else 1, line or 0) * 1.22)
        from matplotlib.patches import Patch

        handles = [Patch(color=S.SIM, label="positive effect"),
                   Patch(color=S.NEGATIVE, label="negative effect")]
        if line is not None:
            handles += ax.get_legend_handles_labels()[0]
        ax.legend(handles=handles, loc="lower right")
        ax.set_title(f"Pareto chart of effects (error: {error_method}"
                     + (f", df = {error_df:g})" if error_df else ")"))
    return fig


# ---- steepest ascent ------------------------------------------------------------------
def ascent_path(path: Sequence[Mapping[str, Any]], *, target: float, spread: float | None,
                best: int | None, crossing: Mapping[str, Any] | None, response: str,
                units: str = ""):
    steps = np.array([p["step"] for p in path], dtype=float)
    y = np.array([np.nan if p.get("response") is None else p["response"] for p in path])
    with S.styled():
        fig = S.figure(6.4, 3.8)
        ax = fig.add_subplot()
        if spread:
            ax.axhspan(target - spread, target + spread, color=S.TARGET, alpha=0.12, lw=0,
                       label=f"target ± spread ({spread:g})")
        ax.axhline(target, color=S.TARGET, ls="--", lw=1.3, label=f"target {target:g}")
        ok = np.isfinite(y)
        ax.plot(steps[ok], y[ok], "-o", color=S.SIM, label="simulated path point")
        if best is not None and 0 <= best < len(y) and ok[best]:
            ax.plot([steps[best]], [y[best]], "o", ms=12, mfc="none", mec=S.OPTIMUM, mew=2,
                    label=f"best step ({best})")
        if crossing:
            a, b = crossing["between"]
            t = crossing["fraction"]
            ax.plot([steps[a] + t * (steps[b] - steps[a])], [target], "x", color=S.OPTIMUM,
                    ms=9, mew=2, label="interpolated crossing")
        ax.set_xlabel("path step")
        ax.set_ylabel(S.label(response, units))
        ran = steps[ok] if ok.any() else steps
        ax.set_xticks(np.arange(ran.min(), ran.max() + 1))
        ax.legend(loc="best")
        ax.set_title("Path of steepest " + ("descent" if y[ok][0] > target else "ascent")
                     if ok.any() else "Path")
    return fig


# ---- response surfaces ----------------------------------------------------------------
def _extent(design_coded: np.ndarray | None, j: int) -> float:
    if design_coded is None or not len(design_coded):
        return 1.0
    return float(max(1.0, np.max(np.abs(design_coded[:, j]))))


def _grid(model, i: int, j: int, at: np.ndarray, design_coded, n: int = 60):
    ri, rj = _extent(design_coded, i), _extent(design_coded, j)
    u, v = np.linspace(-ri, ri, n), np.linspace(-rj, rj, n)
    uu, vv = np.meshgrid(u, v)
    x = np.tile(at, (uu.size, 1))
    x[:, i], x[:, j] = uu.ravel(), vv.ravel()
    z = model.predict(x).reshape(uu.shape)
    fi, fj = model.factors_[i], model.factors_[j]
    return fi.to_actual(uu), fj.to_actual(vv), z


def _axis_label(f, units: Mapping[str, str]) -> str:
    return S.label(f.name, units.get(f.name) or f.units)


def pairs(k: int, limit: int = 6) -> list[tuple[int, int]]:
    return list(combinations(range(k), 2))[:limit]


def contours(model, *, at_coded: np.ndarray, optimum_coded: np.ndarray | None,
             target: float | None, design_coded: np.ndarray | None, units: Mapping[str, str],
             response_units: str = ""):
    """Filled contours of the model for each factor pair (others at ``at_coded``), the
    target contour, design points and the optimum (markers on the plot's edge are drawn
    whole; the legend sits below the panels, clear of the data)."""
    k = len(model.factor_names_)
    pp = pairs(k)
    ncol = min(3, len(pp))
    nrow = math.ceil(len(pp) / ncol)
    with S.styled():
        fig = S.figure(3.9 * ncol + 0.8, 3.4 * nrow + 0.75)
        axes = np.atleast_1d(fig.subplots(nrow, ncol)).ravel()
        handles: dict[str, Any] = {}
        for ax, (i, j) in zip(axes, pp, strict=False):
            xa, ya, z = _grid(model, i, j, at_coded, design_coded)
            cf = ax.contourf(xa, ya, z, levels=14, cmap=S.CMAP, alpha=0.92)
            cl = ax.contour(xa, ya, z, levels=7, colors="white", linewidths=0.6, alpha=0.8)
            ax.clabel(cl, fontsize=7, fmt="%.4g")
            if target is not None and z.min() <= target <= z.max():
                ax.contour(xa, ya, z, levels=[target], colors=S.TARGET, linewidths=2.4)
                handles["target"] = Line2D([], [], color=S.TARGET, lw=2.4,
                                           label=f"target contour {target:g}")
            fi, fj = model.factors_[i], model.factors_[j]
            if design_coded is not None and len(design_coded):
                ax.plot(fi.to_actual(design_coded[:, i]), fj.to_actual(design_coded[:, j]),
                        "o", ms=4.5, mfc="white", mec=S.INK, mew=0.8, ls="none",
                        clip_on=False, zorder=5)
                handles["design"] = Line2D([], [], marker="o", ms=4.5, mfc="white", mec=S.INK,
                                           mew=0.8, ls="none",
                                           label="design points (projected)")
            if optimum_coded is not None:
                ax.plot([fi.to_actual(optimum_coded[i])], [fj.to_actual(optimum_coded[j])],
                        "*", ms=16, color=S.OPTIMUM, mec=S.INK, mew=0.7, clip_on=False,
                        zorder=6)
                handles["optimum"] = Line2D([], [], marker="*", ms=13, color=S.OPTIMUM,
                                            mec=S.INK, mew=0.7, ls="none", label="optimum")
            ax.set_xlabel(_axis_label(fi, units))
            ax.set_ylabel(_axis_label(fj, units))
            if fi.log:
                ax.set_xscale("log")
            if fj.log:
                ax.set_yscale("log")
            others = [n for m, n in enumerate(model.factor_names_) if m not in (i, j)]
            held = "the optimum" if optimum_coded is not None else "the centre"
            ax.set_title(f"{model.response_name_} over\n{fi.name} × {fj.name}"
                         + (f"\n({', '.join(others)} at {held})" if others else ""),
                         fontsize=9)
        for ax in axes[len(pp):]:
            ax.set_visible(False)
        fig.colorbar(cf, ax=list(axes[:len(pp)]), shrink=0.9,
                     label=S.label(model.response_name_, response_units))
        if handles:
            fig.legend(handles=list(handles.values()), loc="outside lower center",
                       ncol=len(handles), fontsize=8)
    return fig


def surfaces_3d(model, *, at_coded: np.ndarray, optimum_coded: np.ndarray | None,
                target: float | None, design_coded: np.ndarray | None,
                units: Mapping[str, str], response_units: str = ""):
    """3-D response surfaces per factor pair, the target contour drawn on the surface."""
    k = len(model.factor_names_)
    pp = pairs(k, limit=3)
    with S.styled():
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(4.4 * len(pp), 4.0))
        FigureCanvasAgg(fig)
        for m, (i, j) in enumerate(pp):
            # drawn in call order, so the target line and the optimum stay on top
            ax = fig.add_subplot(1, len(pp), m + 1, projection="3d", computed_zorder=False)
            xa, ya, z = _grid(model, i, j, at_coded, design_coded, n=40)
            if model.factors_[i].log or model.factors_[j].log:  # 3-D axes have no log scale
                xa = np.log10(xa) if model.factors_[i].log else xa
                ya = np.log10(ya) if model.factors_[j].log else ya
            ax.plot_surface(xa, ya, z, cmap=S.CMAP, linewidth=0, antialiased=True, alpha=0.9,
                            rstride=1, cstride=1)
            if target is not None and z.min() <= target <= z.max():
                ax.contour(xa, ya, z, levels=[target], colors=S.TARGET, linewidths=2.8)
            if optimum_coded is not None:
                fi, fj = model.factors_[i], model.factors_[j]
                zi = float(model.predict(optimum_coded[None, :])[0])
                xo, yo = fi.to_actual(optimum_coded[i]), fj.to_actual(optimum_coded[j])
                xo = np.log10(xo) if fi.log else xo
                yo = np.log10(yo) if fj.log else yo
                ax.plot([xo, xo], [yo, yo], [float(z.min()), zi], color=S.OPTIMUM, lw=1.2)
                ax.scatter([xo], [yo], [zi], marker="*", s=260, facecolors=S.OPTIMUM,
                           edgecolors=S.INK, linewidths=0.6, depthshade=False)
            lx = _axis_label(model.factors_[i], units)
            ly = _axis_label(model.factors_[j], units)
            ax.set_xlabel(("log10 " if model.factors_[i].log else "") + lx, fontsize=8.5)
            ax.set_ylabel(("log10 " if model.factors_[j].log else "") + ly, fontsize=8.5)
            ax.set_zlabel(S.label(model.response_name_, response_units), fontsize=8.5)
            ax.tick_params(labelsize=7.5)
            ax.view_init(elev=26, azim=-125)
            others = [n for m, n in enumerate(model.factor_names_) if m not in (i, j)]
            ax.set_title(f"{model.response_name_} over\n{model.factors_[i].name} × "
                         f"{model.factors_[j].name}" + (f"\n({', '.join(others)} held)"
                                                        if others else ""), fontsize=9)
        handles = [Line2D([], [], color=S.TARGET, lw=2.8, label=f"target contour {target:g}")
                   ] if target is not None else []
        if optimum_coded is not None:
            handles.append(Line2D([], [], marker="*", ms=13, color=S.OPTIMUM, mec=S.INK,
                                  mew=0.6, ls="none", label="optimum (stem to the floor)"))
        if handles:
            fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8.5)
        fig.subplots_adjust(left=0.02, right=0.95, bottom=0.1, top=0.92, wspace=0.15)
        fig.plugdem_tight = True  # 3-D axes' labels stick out of their boxes
    return fig


def response_1d(model, *, optimum_coded: np.ndarray | None, target: float | None,
                design_coded: np.ndarray | None, y: np.ndarray | None,
                units: Mapping[str, str], response_units: str = ""):
    """One-factor model: prediction with its 95 % prediction band, runs, target, optimum."""
    f = model.factors_[0]
    r = _extent(design_coded, 0)
    u = np.linspace(-r, r, 200)[:, None]
    pred = model.predict(u, interval="prediction")
    xa = f.to_actual(u[:, 0])
    with S.styled():
        fig = S.figure(6.4, 3.9)
        ax = fig.add_subplot()
        ax.fill_between(xa, pred.lower, pred.upper, color=S.SIM, alpha=0.15, lw=0,
                        label="95 % prediction interval")
        ax.plot(xa, pred.mean, color=S.SIM, label=f"{model.model} model")
        if design_coded is not None and y is not None:
            ax.plot(f.to_actual(design_coded[:, 0]), y, "o", mfc="white", mec=S.INK,
                    label="runs")
        if target is not None:
            ax.axhline(target, color=S.TARGET, ls="--", lw=1.3, label=f"target {target:g}")
        if optimum_coded is not None:
            xo = float(f.to_actual(optimum_coded[0]))
            yo = float(model.predict(optimum_coded[None, :])[0])
            ax.plot([xo], [yo], "*", ms=15, color=S.OPTIMUM, mec="white", label="optimum")
        ax.set_xlabel(_axis_label(f, units))
        ax.set_ylabel(S.label(model.response_name_, response_units))
        if f.log:
            ax.set_xscale("log")
        ax.legend(loc="best")
    return fig


def predicted_vs_actual(model, response_units: str = ""):
    y, fit = np.asarray(model.y_), np.asarray(model.fitted_)
    lo, hi = float(min(y.min(), fit.min())), float(max(y.max(), fit.max()))
    pad = 0.05 * (hi - lo or 1.0)
    with S.styled():
        fig = S.figure(4.6, 4.3)
        ax = fig.add_subplot()
        ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], color=S.MUTED, lw=1, label="1:1")
        ax.plot(y, fit, "o", color=S.SIM, mec="white", mew=0.5, ms=6, label="runs")
        ax.set_xlim(lo - pad, hi + pad)
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_aspect("equal")
        lab = S.label(model.response_name_, response_units)
        ax.set_xlabel(f"actual {lab}")
        ax.set_ylabel(f"predicted {lab}")
        txt = (f"R² = {model.r2_:.4f}\nadj. R² = {model.r2_adj_:.4f}\npred. R² = "
               f"{model.r2_pred_:.4f}" if math.isfinite(model.r2_pred_) else
               f"R² = {model.r2_:.4f}")
        ax.text(0.04, 0.96, txt, transform=ax.transAxes, va="top", fontsize=8.5)
        ax.legend(loc="lower right")
    return fig


_PCT = [1, 5, 10, 20, 30, 50, 70, 80, 90, 95, 99]


def diagnostics(model, labels: Sequence[int] | None = None, response_units: str = ""):
    """Normal probability plot, residuals vs predicted, Cook's distance (Design-Expert's
    three; the data come from :func:`plugdem.doe.residual_diagnostics`).

    Runs of leverage 1 (the model passes through them exactly, e.g. the only runs at
    an axial level) have no studentized residual and no Cook's distance: they are left
    out of the three plots and named in a note below them."""
    from plugdem.doe import residual_diagnostics

    d = residual_diagnostics(model, labels)
    runs = list(d["run"])
    lev = np.asarray(d["leverage"], dtype=float)
    ext = np.asarray(d["externally_studentized"], dtype=float)
    cook = np.asarray(d["cooks_distance"], dtype=float)
    exact = (lev > 1 - 1e-6) | ~np.isfinite(ext)
    keep = ~exact
    with S.styled():
        fig = S.figure(12.0, 3.9 if exact.any() else 3.7)
        ax1, ax2, ax3 = fig.subplots(1, 3)
        r = np.sort(ext[keep])
        n = r.size
        q = stats.norm.ppf((np.arange(1, n + 1) - 0.375) / (n + 0.25)) if n else r
        ax1.plot(r, q, "o", color=S.SIM, mec="white", mew=0.5)
        if n:
            lim = max(np.abs(q).max(), np.abs(r).max()) * 1.05
            ax1.plot([-lim, lim], [-lim, lim], color=S.TARGET, lw=1)
        ax1.set_yticks(stats.norm.ppf(np.array(_PCT) / 100), [str(p) for p in _PCT])
        ax1.set_xlabel("externally studentized residual")
        ax1.set_ylabel("normal % probability")
        ax1.set_title("Normal probability plot")

        pred = np.asarray(d["predicted"], float)
        ax2.plot(pred[keep], ext[keep], "o", color=S.SIM, mec="white", mew=0.5)
        ax2.axhline(0, color=S.MUTED, lw=1)
        for lim in (-3, 3):
            ax2.axhline(lim, color=S.TARGET, lw=1, ls="--")
        top = max(3.6, float(np.abs(ext[keep]).max(initial=0)) * 1.1)
        ax2.set_ylim(-top, top)
        ax2.set_xlabel(f"predicted {S.label(model.response_name_, response_units)}")
        ax2.set_ylabel("externally studentized residual")
        ax2.set_title("Residuals vs predicted")

        x = np.arange(len(runs))
        ax3.bar(x[keep], np.nan_to_num(cook[keep]), color=S.SIM, width=0.7)
        for k in x[exact]:
            ax3.annotate("leverage 1", (k, 0.03), xycoords=("data", "axes fraction"),
                         rotation=90, ha="center", va="bottom", fontsize=7.5, color=S.MUTED)
        ax3.axhline(4 / len(runs), color=S.TARGET, lw=1, ls="--", label="4/n")
        c_max = float(np.nanmax(cook[keep], initial=0))
        if c_max > 0.8:
            ax3.axhline(1.0, color=S.INK, lw=1, ls=":", label="1")
        ax3.set_ylim(0, max(c_max, 4 / len(runs), 1.0 if c_max > 0.8 else 0) * 1.25)
        ax3.set_xlim(-0.6, len(runs) - 0.4)
        step = max(1, len(runs) // 20)
        ax3.set_xticks(range(0, len(runs), step), [str(runs[i]) for i in range(0, len(runs),
                                                                              step)])
        ax3.set_xlabel("run")
        ax3.set_ylabel("Cook's distance")
        ax3.set_title("Cook's distance")
        ax3.legend(loc="upper right")
        if exact.any():
            fig.supxlabel("not shown (leverage 1, fitted exactly, residual 0 by construction): "
                          "run " + ", ".join(str(runs[i]) for i in np.flatnonzero(exact)),
                          fontsize=8.5, color=S.MUTED)
    return fig


# ---- verification ---------------------------------------------------------------------
def verification(rows: Mapping[str, Mapping[str, Any]], units: Mapping[str, str],
                 title: str = ""):
    """Per response: replicate values, mean ± sd, the target ± spread band and the model's
    prediction with its 95 % interval."""
    names = list(rows)
    with S.styled():
        fig = S.figure(3.4 * len(names) + 0.6, 3.6)
        axes = np.atleast_1d(fig.subplots(1, len(names)))
        rng = np.random.default_rng(0)
        for ax, n in zip(axes, names, strict=True):
            row = rows[n]
            vals = np.asarray(row.get("values") or [], dtype=float)
            t, sp = row.get("target"), row.get("spread")
            if t is not None:
                if sp:
                    ax.axhspan(t - sp, t + sp, color=S.TARGET, alpha=0.12, lw=0,
                               label="target ± spread")
                ax.axhline(t, color=S.TARGET, ls="--", lw=1.3, label="target")
            jitter = rng.uniform(-0.06, 0.06, vals.size)
            ax.plot(jitter, vals, "o", color=S.SIM, alpha=0.8, mec="white", mew=0.5,
                    label="replicates")
            mean, sd = row.get("mean"), row.get("std")
            if mean is not None:
                ax.errorbar([0.4], [mean], yerr=[sd] if sd is not None and sd == sd else None,
                            fmt="s", color=S.INK, capsize=4, label="mean ± sd")
            if row.get("predicted") is not None:
                pi = row.get("prediction_interval")
                yerr = None
                if pi:
                    yerr = [[row["predicted"] - pi[0]], [pi[1] - row["predicted"]]]
                ax.errorbar([0.8], [row["predicted"]], yerr=yerr, fmt="D", color=S.OPTIMUM,
                            capsize=4, label="predicted (95 % PI)")
            ax.set_xlim(-0.35, 1.15)
            ax.set_xticks([0, 0.4, 0.8], ["runs", "mean", "model"])
            ax.set_ylabel(S.label(n, units.get(n, "")))
            rel = row.get("relative_error_percent")
            ax.set_title(f"{n}: {mean:.4g}" + (f" ({rel:+.2f} %)" if rel is not None else "")
                         if mean is not None else n)
        axes[-1].legend(loc="center left", bbox_to_anchor=(1.02, 0.5))
        if title:
            fig.suptitle(title, fontsize=10)
    return fig


# ---- joint fit ------------------------------------------------------------------------
def overlay(models: Mapping[str, Any], goals: Mapping[str, tuple[float, float | None]], *,
            optimum: Mapping[str, float], sequential: Mapping[str, float] | None,
            limits_spreads: float, units: Mapping[str, str], design_coded=None):
    """Overlay plot of a joint fit over its first two factors: each response's target
    contour with its ± spread lines, the region where every response is within one
    spread of its target shaded, the joint optimum and the sequential point."""
    first = next(iter(models.values()))
    factors = first.factors_
    at = np.array([float(f.to_coded(optimum[f.name])) for f in factors])
    with S.styled():
        fig = S.figure(8.4, 4.8)
        ax = fig.add_subplot()
        ok_all = None
        for c, (name, model) in zip(S.SERIES, models.items(), strict=False):
            xa, ya, z = _grid(model, 0, 1, at, design_coded, n=120)
            t, sp = goals[name]
            ax.contour(xa, ya, z, levels=[t], colors=c, linewidths=2.2)
            ax.plot([], [], color=c, lw=2.2, label=f"{name} = {t:g}")
            if sp:
                ax.contour(xa, ya, z, levels=[t - sp, t + sp], colors=c, linewidths=0.9,
                           linestyles="--")
                inside = np.abs(z - t) <= sp
                ok_all = inside if ok_all is None else ok_all & inside
        if ok_all is not None and ok_all.any():
            ax.contourf(xa, ya, ok_all.astype(float), levels=[0.5, 1.5], colors=[S.OPTIMUM],
                        alpha=0.18)
            ax.plot([], [], color=S.OPTIMUM, alpha=0.35, lw=8,
                    label="every response within ± 1 spread")
        f0, f1 = factors[0], factors[1]
        ax.plot([optimum[f0.name]], [optimum[f1.name]], "*", ms=16, color=S.OPTIMUM,
                mec="white", label="joint optimum")
        if sequential and f0.name in sequential and f1.name in sequential:
            ax.plot([sequential[f0.name]], [sequential[f1.name]], "s", ms=8, color=S.INK,
                    mfc="none", mew=1.6, label="sequential calibration")
        ax.set_xlabel(_axis_label(f0, units))
        ax.set_ylabel(_axis_label(f1, units))
        fig.legend(*ax.get_legend_handles_labels(), loc="outside right upper", fontsize=8)
        ax.set_title(f"Overlay of the targets (dashed: ± 1 spread; desirability limits ± "
                     f"{limits_spreads:g} spreads)", fontsize=9)
    return fig


# ---- root finding ---------------------------------------------------------------------
def secant_history(history: Sequence[Mapping[str, Any]], responses: Sequence[str], *,
                   tolerance_percent: float, best: int | None):
    """|relative error| of each response per run of a secant stage (log scale), the
    tolerance as a band."""
    runs = np.array([h["run"] for h in history], dtype=float)
    with S.styled():
        fig = S.figure(6.4, 3.8)
        ax = fig.add_subplot()
        ax.axhspan(1e-6, tolerance_percent, color=S.TARGET, alpha=0.12, lw=0,
                   label=f"tolerance ({tolerance_percent:g} %)")
        markers = {"start": "s", "probe": "^", "newton": "o", "halved": "v"}
        for i, name in enumerate(responses):
            err = np.array([abs(h["error_percent"][i]) if h.get("error_percent") else np.nan
                            for h in history])
            ok = np.isfinite(err)
            line, = ax.plot(runs[ok], np.maximum(err[ok], 1e-5), "-", lw=1.2,
                            label=f"|error| of {name}")
            for h, e in zip(history, err, strict=True):
                if np.isfinite(e):
                    ax.plot([h["run"]], [max(e, 1e-5)], markers.get(h["kind"], "o"),
                            color=line.get_color(), ms=6)
        if best is not None:
            ax.axvline(best, color=S.OPTIMUM, ls=":", lw=1.2, label=f"best run ({best})")
        ax.set_yscale("log")
        ax.set_ylim(bottom=max(1e-5, 0.1 * min(tolerance_percent, 1.0)))
        ax.set_xlabel("run (square: start, triangle: probe, circle: Newton step)")
        ax.set_ylabel("|relative error| (%)")
        ax.set_xticks(runs)
        ax.legend(loc="best")
        ax.set_title("Root finding (Broyden / secant)")
    return fig
