"""One look for every figure of the report: colours, fonts, sizes, file formats.

Colours are the Okabe–Ito palette (distinguishable with the common colour-vision
deficiencies) with fixed meanings across the report:

* ``SIM`` blue — simulated values and models;
* ``TARGET`` vermillion — a measured target (and its ± spread band);
* ``OPTIMUM`` green — a chosen point (optimum, posterior mode, selected factor);
* ``NEGATIVE`` orange — negative effects; ``SECOND`` reddish purple — a second series;
* ``MUTED`` grey — context (unselected factors, prior ranges, guide lines).

Figures are :class:`matplotlib.figure.Figure` objects on the Agg canvas (no pyplot
state, no display), saved as PNG (150 dpi) and, where cheap, SVG.
"""

from __future__ import annotations

from pathlib import Path

SIM = "#0072B2"
TARGET = "#D55E00"
OPTIMUM = "#009E73"
NEGATIVE = "#E69F00"
SECOND = "#CC79A7"
SKY = "#56B4E9"
MUTED = "#8c8c8c"
INK = "#222222"
SERIES = (SIM, SECOND, OPTIMUM, NEGATIVE, SKY, "#F0E442", INK)
CMAP = "viridis"

RC = {
    "font.size": 10, "axes.titlesize": 10.5, "axes.labelsize": 10, "legend.fontsize": 8.5,
    "xtick.labelsize": 9, "ytick.labelsize": 9, "axes.spines.top": False,
    "axes.spines.right": False, "axes.edgecolor": "#444444", "axes.linewidth": 0.8,
    "axes.titleweight": "normal", "axes.grid": False, "legend.frameon": False,
    "svg.fonttype": "none",
    "figure.dpi": 100, "lines.linewidth": 1.6, "lines.markersize": 5,
}
DPI = 150


def figure(width: float = 6.4, height: float = 4.0, **kw):
    """A new Agg figure with the report's style (use inside :func:`styled`)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained", **kw)
    FigureCanvasAgg(fig)
    return fig


def styled():
    """Context manager applying :data:`RC` (matplotlib's ``rc_context``)."""
    import matplotlib as mpl

    return mpl.rc_context(RC)


def save(fig, stem: Path, svg: bool = True) -> tuple[Path, Path | None]:
    """Write ``stem.png`` (and ``stem.svg``); returns the paths."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    png = stem.with_suffix(".png")
    kw = {"bbox_inches": "tight", "pad_inches": 0.1} if getattr(fig, "plugdem_tight", False) \
        else {}
    with styled():
        fig.savefig(png, dpi=DPI, **kw)
        out_svg = None
        if svg:
            out_svg = stem.with_suffix(".svg")
            fig.savefig(out_svg, **kw)
    return png, out_svg


def label(name: str, units: str | None) -> str:
    """Axis label ``name (units)``."""
    return f"{name} ({units})" if units else name
