"""Residual diagnostics of a fitted response surface, as data and as figures.

Design-Expert's three standard diagnostics (Montgomery, *Design and Analysis of
Experiments*, §10.7):

* normal probability plot of the externally studentized residuals
  tᵢ = rᵢ √((n − p − 1)/(n − p − rᵢ²)), rᵢ = eᵢ/√(MS_E(1 − hᵢᵢ)), against normal
  quantiles at plotting positions (i − 3/8)/(n + 1/4) (Blom);
* residuals vs predicted;
* Cook's distance Dᵢ = rᵢ² hᵢᵢ / (p(1 − hᵢᵢ)) per run, with the 4/n guide line.

Figures are drawn on a :class:`matplotlib.figure.Figure` with the Agg canvas, so no
display or global pyplot state is involved.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy import stats


def residual_diagnostics(model, labels: Sequence[int] | None = None) -> dict[str, list]:
    """The data behind the three plots, JSON-ready (lists), in run order of the fit."""
    n = model.y_.size
    labels = list(labels) if labels is not None else list(range(1, n + 1))
    ext = np.asarray(model.externally_studentized_residuals_, dtype=float)
    order = np.argsort(ext, kind="stable")
    positions = (np.arange(1, n + 1) - 0.375) / (n + 0.25)
    quantiles = stats.norm.ppf(positions)
    return {
        "run": labels,
        "predicted": model.fitted_.tolist(),
        "actual": model.y_.tolist(),
        "residual": model.residuals_.tolist(),
        "leverage": model.leverage_.tolist(),
        "studentized": np.asarray(model.studentized_residuals_).tolist(),
        "externally_studentized": ext.tolist(),
        "cooks_distance": np.asarray(model.cooks_distance_).tolist(),
        "normal_plot": {
            "run": [labels[i] for i in order],
            "residual": ext[order].tolist(),
            "normal_quantile": quantiles.tolist(),
            "normal_percent": (100 * positions).tolist(),
        },
    }


def plot_diagnostics(model, path: str | Path, labels: Sequence[int] | None = None,
                     dpi: int = 120) -> Path:
    """Save normal plot, residuals vs predicted and Cook's distance side by side
    (PNG, SVG or PDF by the file suffix); returns the path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    data = residual_diagnostics(model, labels)
    fig = Figure(figsize=(13, 4), layout="constrained")
    FigureCanvasAgg(fig)
    ax1, ax2, ax3 = fig.subplots(1, 3)
    npd = data["normal_plot"]
    ax1.plot(npd["residual"], npd["normal_quantile"], "o", color="tab:blue")
    q = np.asarray(npd["normal_quantile"])
    ax1.plot(q, q, "-", color="tab:red", lw=1)
    ax1.set_xlabel("externally studentized residual")
    ax1.set_ylabel("normal quantile")
    ax1.set_title("Normal plot of residuals")

    ax2.plot(data["predicted"], data["externally_studentized"], "o", color="tab:blue")
    ax2.axhline(0, color="grey", lw=1)
    for lim in (-3, 3):
        ax2.axhline(lim, color="tab:red", lw=1, ls="--")
    ax2.set_xlabel(f"predicted {model.response_name_}")
    ax2.set_ylabel("externally studentized residual")
    ax2.set_title("Residuals vs predicted")

    runs = data["run"]
    ax3.bar([str(r) for r in runs], data["cooks_distance"], color="tab:blue")
    ax3.axhline(4 / len(runs), color="tab:red", lw=1, ls="--", label="4/n")
    ax3.set_xlabel("run")
    ax3.set_ylabel("Cook's distance")
    ax3.set_title("Cook's distance")
    ax3.tick_params(axis="x", labelsize=7, rotation=90)
    ax3.legend()
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    return path
