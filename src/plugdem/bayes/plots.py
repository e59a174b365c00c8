"""Figures of the Bayesian calibration (matplotlib Agg canvas, no pyplot state).

* :func:`plot_corner` — the posterior: marginal histograms on the diagonal (dashed lines
  at the 2.5, 50 and 97.5 % quantiles), pairwise 2-D histograms with 39 % and 86 %
  contours (the 1σ and 2σ levels of a 2-D normal) below it; optional truth lines (blue)
  and the MAP (red); non-identified parameters are named so in their title. Drawn by the
  ``corner`` package (Foreman-Mackey 2016, *JOSS* 1:24, doi:10.21105/joss.00024).
* :func:`plot_loo` — the surrogate's cross-validation: held-out prediction of each run
  against its simulated value, with 95 % predictive error bars and the 1:1 line.
* :func:`plot_sobol` — per response, Sobol' S1 and ST with confidence intervals, beside
  the screening % contributions when given.
* :func:`plot_traces` — walker traces with the burn-in marked (for checking mixing).

Every function writes PNG, SVG or PDF by the path's suffix and returns the path.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

_RC = {"font.size": 11, "axes.titlesize": 11, "axes.labelsize": 11, "legend.fontsize": 9,
       "xtick.labelsize": 9, "ytick.labelsize": 9, "axes.spines.top": False,
       "axes.spines.right": False}


def _label(name: str, units: Mapping[str, str] | None) -> str:
    u = (units or {}).get(name, "")
    return f"{name} ({u})" if u else name


def _figure(**kw):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kw)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path, dpi: int) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=dpi)
    return p


def plot_corner(posterior, path, *, truths: Sequence[float] | None = None,
                param_units: Mapping[str, str] | None = None, show_map: bool = True,
                dpi: int = 150) -> Path:
    """Corner plot of ``posterior`` (a :class:`~plugdem.bayes.posterior.Posterior`)."""
    import corner
    import matplotlib as mpl

    k = len(posterior.param_names)
    labels = [_label(n, param_units) for n in posterior.param_names]
    ident = {i.parameter: i for i in posterior.identifiability}
    with mpl.rc_context(_RC | {"axes.spines.top": True, "axes.spines.right": True}):
        size = max(4.0, 2.3 * k)
        fig = _figure(figsize=(size, size))
        rng = []
        for j, p in enumerate(posterior.priors):
            lo, hi = np.min(posterior.samples[:, j]), np.max(posterior.samples[:, j])
            pad = 0.05 * (hi - lo) if hi > lo else 0.05 * (p.high - p.low)
            rng.append((max(p.low, lo - pad), min(p.high, hi + pad)))
        corner.corner(posterior.samples, fig=fig, labels=labels, range=rng, bins=30,
                      quantiles=[0.025, 0.5, 0.975], levels=(0.393, 0.865),
                      plot_datapoints=False, fill_contours=True, smooth=1.0,
                      truths=list(truths) if truths is not None else None,
                      truth_color="#1f77b4", color="0.25",
                      label_kwargs={"fontsize": 11}, max_n_ticks=4)
        axes = np.array(fig.axes).reshape(k, k)
        for j, name in enumerate(posterior.param_names):
            lo, hi = posterior.ci95[j]
            title = f"{name}: {posterior.median[j]:.3g} [{lo:.3g}, {hi:.3g}]"
            if not ident[name].identified:
                title += "\nnot identified"
            axes[j, j].set_title(title, fontsize=9)
        if show_map and k == 1:
            axes[0, 0].axvline(posterior.map[0], color="#d62728", lw=1.0, ls="--")
        elif show_map:
            corner.overplot_lines(fig, posterior.map, color="#d62728", lw=1.0, ls="--")
        handles = []
        from matplotlib.lines import Line2D

        if truths is not None:
            handles.append(Line2D([], [], color="#1f77b4", label="truth"))
        if show_map:
            handles.append(Line2D([], [], color="#d62728", ls="--", label="MAP"))
        handles.append(Line2D([], [], color="0.25", ls="--", lw=0.8,
                              label="2.5, 50, 97.5 % quantiles"))
        if k == 1:  # no empty upper triangle to hold the legend
            axes[0, 0].legend(handles=handles, loc="upper left", frameon=False, fontsize=8)
        else:
            fig.legend(handles=handles, loc="upper right", frameon=False)
        return _save(fig, path, dpi)


def plot_loo(surrogates: Sequence, path, *, response_units: Mapping[str, str] | None = None,
             dpi: int = 150) -> Path:
    """Held-out (cross-validated) prediction vs simulated value, one panel per response."""
    import matplotlib as mpl

    surs = [s for s in surrogates if getattr(s, "cv_", None) is not None]
    if not surs:
        raise ValueError("no surrogate has cross-validation results (fit with cv set)")
    with mpl.rc_context(_RC):
        fig = _figure(figsize=(4.2 * len(surs), 4.0), layout="constrained")
        axes = np.atleast_1d(fig.subplots(1, len(surs)))
        for ax, s in zip(axes, surs, strict=True):
            cv = s.cv_
            ax.errorbar(cv.actual, cv.predicted, yerr=1.959964 * cv.std, fmt="o", ms=4,
                        color="0.2", ecolor="0.6", elinewidth=0.8, capsize=0)
            lo = min(cv.actual.min(), cv.predicted.min())
            hi = max(cv.actual.max(), cv.predicted.max())
            pad = 0.05 * (hi - lo) if hi > lo else 1.0
            ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], color="#d62728", lw=1)
            ax.set_xlim(lo - pad, hi + pad)
            ax.set_ylim(lo - pad, hi + pad)
            ax.set_aspect("equal")
            unit = (response_units or {}).get(s.response_name, "")
            u = f" ({unit})" if unit else ""
            ax.set_xlabel(f"simulated {s.response_name}{u}")
            ax.set_ylabel(f"held-out prediction{u}")
            ax.set_title(f"{s.response_name}: {cv.method.split(' (')[0]}")
            ax.text(0.04, 0.96,
                    f"RMSE {cv.rmse:.3g}{u}\nmax |error| {cv.max_abs_error:.3g}\n"
                    f"Q² {cv.q2:.4f}\nin 95 % interval: {100 * cv.coverage_95:.0f} %",
                    transform=ax.transAxes, va="top", fontsize=9)
        return _save(fig, path, dpi)


def plot_sobol(sobols: Sequence, path, *, comparisons: Sequence | None = None,
               dpi: int = 150) -> Path:
    """Sobol' S1 and ST bars with confidence intervals per response; with
    ``comparisons`` (:class:`~plugdem.bayes.sensitivity.SensitivityComparison`, one per
    response, or None entries) the screening % contributions beside them."""
    import matplotlib as mpl

    comps = list(comparisons) if comparisons is not None else [None] * len(sobols)
    with_screen = any(c is not None for c in comps)
    ncol = 2 if with_screen else 1
    with mpl.rc_context(_RC):
        k = len(sobols[0].param_names)
        fig = _figure(figsize=(4.8 * ncol, max(2.6, 0.55 * k + 1.4) * len(sobols)),
                      layout="constrained")
        axes = np.array(fig.subplots(len(sobols), ncol, squeeze=False))
        for row, (si, comp) in enumerate(zip(sobols, comps, strict=True)):
            ax = axes[row, 0]
            y = np.arange(len(si.param_names))
            h = 0.38
            ax.barh(y - h / 2, si.S1, h, xerr=si.S1_conf, color="0.55", label="first order S1",
                    error_kw={"elinewidth": 0.8, "ecolor": "0.2"})
            ax.barh(y + h / 2, si.ST, h, xerr=si.ST_conf, color="0.15", label="total ST",
                    error_kw={"elinewidth": 0.8, "ecolor": "0.2"})
            ax.set_yticks(y, si.param_names)
            ax.invert_yaxis()
            ax.set_xlim(0, max(1.0, float(np.max(si.ST + si.ST_conf)) * 1.05))
            ax.set_xlabel("Sobol' index (share of variance)")
            ax.set_title(f"{si.response}: Sobol' indices ({100 * si.conf_level:g} % CI)")
            ax.legend(loc="best", frameon=False)
            if with_screen:
                ax2 = axes[row, 1]
                if comp is None:
                    ax2.set_axis_off()
                    continue
                pct = [r["screening_percent"] if r["screening_percent"] is not None
                       else np.nan for r in comp.rows]
                ax2.barh(y, np.nan_to_num(pct), 0.6, color="0.4")
                for yi, p in zip(y, pct, strict=True):
                    if np.isnan(p):
                        ax2.text(0.5, yi, "not screened", va="center", fontsize=8)
                ax2.set_yticks(y, si.param_names)
                ax2.invert_yaxis()
                ax2.set_xlabel("% contribution")
                title = f"{si.response}: {comp.screening_label}"
                if comp.kendall_tau is not None:
                    title += f" (Kendall τ {comp.kendall_tau:+.2f})"
                ax2.set_title(title)
        return _save(fig, path, dpi)


def plot_traces(posterior, path, *, param_units: Mapping[str, str] | None = None,
                dpi: int = 120) -> Path:
    """Every walker's trace per parameter, burn-in shaded."""
    import matplotlib as mpl

    chain = posterior.chain
    n_steps, _, k = chain.shape
    burn = posterior.diagnostics.burn_in
    with mpl.rc_context(_RC):
        fig = _figure(figsize=(8.0, 1.7 * k + 0.6), layout="constrained")
        axes = np.atleast_1d(fig.subplots(k, 1, sharex=True))
        steps = np.arange(n_steps)
        for j, ax in enumerate(axes):
            ax.plot(steps, chain[:, :, j], color="0.2", alpha=0.25, lw=0.5)
            ax.axvspan(0, burn, color="0.9", zorder=-1)
            ax.set_ylabel(_label(posterior.param_names[j], param_units))
        axes[-1].set_xlabel("step")
        axes[0].set_title(f"walker traces; burn-in of {burn} steps shaded")
        return _save(fig, path, dpi)
