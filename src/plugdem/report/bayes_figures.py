"""Figures of a ``bayes`` stage drawn from its stored result (the corner, LOO and trace
figures are the stage's own artefacts, copied by the report).

* :func:`intervals` — per parameter: the prior range, the 68 % and 95 % credible
  intervals, the posterior mean and mode, and the response-surface optimum beside them;
* :func:`sobol_vs_screening` — Sobol' first-order (S1) and total (ST) indices of each
  response's surrogate, with the screening's % contributions (as fractions of the total
  sum of squares) on the same axis.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from plugdem.report import style as S


def intervals(result: Mapping[str, Any], units: Mapping[str, str]):
    post = result["posterior"]
    names = list(result["parameters"])
    bounds = result["bounds"]
    ref = ((result.get("reference") or {}).get("factors") or {})
    pnames = result.get("parameter_names") or {}
    back = {v: k for k, v in pnames.items()}
    ident = {i["parameter"]: i["identified"] for i in post["identifiability"]}
    with S.styled():
        fig = S.figure(6.6, 1.05 * len(names) + 1.0)
        axes = np.atleast_1d(fig.subplots(len(names), 1))
        for ax, p in zip(axes, names, strict=True):
            lo, hi = bounds[p]
            ax.plot([lo, hi], [0, 0], color=S.MUTED, lw=9, alpha=0.25, solid_capstyle="butt",
                    label="prior range")
            c95, c68 = post["ci95"][p], post["ci68"][p]
            ax.plot(c95, [0, 0], color=S.SIM, lw=2.2, label="95 % credible interval")
            ax.plot(c68, [0, 0], color=S.SIM, lw=6, solid_capstyle="butt",
                    label="68 % credible interval")
            # mean on the interval line, the mode just above it and the response-surface
            # optimum just below, so that three nearly equal values stay visible
            ax.plot([post["mean"][p]], [0], "o", color="white", mec=S.SIM, mew=1.5, ms=7,
                    label="posterior mean")
            ax.plot([post["map"][p]], [0.42], "v", color=S.OPTIMUM, mec="white", ms=9,
                    label="posterior mode (MAP)")
            factor = back.get(p, p)
            row = ref.get(factor)
            if row is not None and row.get("rsm") is not None:
                v = row["rsm"]
                v = float(np.log10(v)) if p.startswith("log10(") and v > 0 else v
                ax.plot([v], [-0.42], "^", color=S.TARGET, mec="white", ms=9,
                        label="response-surface optimum")
            pad = 0.04 * (hi - lo)
            ax.set_xlim(lo - pad, hi + pad)
            ax.set_ylim(-0.8, 0.8)
            ax.set_yticks([])
            ax.spines["left"].set_visible(False)
            u = units.get(p, "")
            ax.set_xlabel(S.label(p, u) + ("" if ident.get(p, True) else "   — not identified"),
                          fontsize=9, color=S.INK if ident.get(p, True) else S.TARGET)
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside upper center", ncol=3, fontsize=8)
    return fig


def sobol_vs_screening(result: Mapping[str, Any]):
    sob = result.get("sobol") or {}
    comp = result.get("comparison_with_screening") or {}
    names = [n for n in result["responses"] if n in sob]
    if not names:
        return None
    with S.styled():
        params = list(result["parameters"])
        fig = S.figure(max(3.8 * len(names) + 0.6, 6.0), 0.55 * len(params) + 2.0)
        axes = np.atleast_1d(fig.subplots(1, len(names), sharey=True))
        y = np.arange(len(params))
        h = 0.26
        for ax, n in zip(axes, names, strict=True):
            rows = {r["parameter"]: r for r in sob[n]["rows"]}
            st = np.array([rows[p]["ST"] for p in params])
            s1 = np.array([rows[p]["S1"] for p in params])
            ax.barh(y - h, st, h, xerr=[rows[p]["ST_conf"] for p in params], color=S.SIM,
                    label="Sobol' total ST", error_kw={"lw": 0.8})
            ax.barh(y, s1, h, xerr=[rows[p]["S1_conf"] for p in params], color=S.SKY,
                    label="Sobol' first order S1", error_kw={"lw": 0.8})
            c = comp.get(n)
            if c:
                crow = {r["parameter"]: r for r in c["rows"]}
                pct = np.array([(crow.get(p, {}).get("screening_percent") or np.nan) / 100
                                for p in params])
                ax.barh(y + h, np.nan_to_num(pct), h, color="white", edgecolor=S.TARGET,
                        hatch="///", lw=1.0, label="screening contribution (fraction)")
                tau = c.get("kendall_tau_ST_vs_screening")
                ax.set_title(f"{n}" + (f" (Kendall τ = {tau:+.2f})" if tau is not None else ""))
            else:
                ax.set_title(n)
            if not c:
                ax.text(0.98, 0.02, "no screening of this response", transform=ax.transAxes,
                        ha="right", va="bottom", fontsize=8, color=S.MUTED)
            ax.set_xlim(0, 1.05)
            ax.set_xlabel("share of the response's variance")
        axes[0].invert_yaxis()  # the axes share y: invert once (first parameter on top)
        axes[0].set_yticks(y, params)
        handles, labels = axes[0].get_legend_handles_labels()
        for ax in axes[1:]:
            hh, ll = ax.get_legend_handles_labels()
            for a, b in zip(hh, ll, strict=True):
                if b not in labels:
                    handles.append(a)
                    labels.append(b)
        fig.legend(handles, labels, loc="outside lower center",
                   ncol=3 if len(names) > 1 else 2, fontsize=8)
    return fig
