"""Axes-level drawers shared by the experiments' own figures and the report's."""

from __future__ import annotations

from pathlib import Path


def draw_bond_breaks(ax, x, broken, *, color: str = "C3", label: str = "bonds broken",
                     bonds_initial: int | None = None, intact=None, intact_ax=None,
                     ls: str = "-", lw: float | None = None):
    """Cumulative broken bonds (count) against ``x`` (time or travel, in the unit the
    caller labels the x axis with) on ``ax``, a post step since breaks are counted per
    sample; y label ``broken bonds (cumulative[, of N])`` with N = ``bonds_initial``.
    Where ``intact`` (count, one per sample) is given it is drawn dotted on a right axis,
    ``intact_ax`` or a new ``ax.twinx()``, which is returned (None otherwise)."""
    ax.step(x, broken, where="post", color=color, ls=ls, lw=lw, label=label)
    of = f", of {bonds_initial}" if bonds_initial is not None else ""
    ax.set_ylabel(f"broken bonds (cumulative{of})")
    ax.set_ylim(bottom=0)
    if intact is None or len(intact) != len(x):
        return intact_ax
    intact_ax = intact_ax or ax.twinx()
    intact_ax.plot(x, intact, color=color, ls=":", lw=1.1)
    intact_ax.set_ylabel("intact bonds (dotted)")
    intact_ax.spines["right"].set_visible(True)
    return intact_ax


def time_unit(t_max_s: float) -> tuple[float, str]:
    """(factor, unit) to show times up to ``t_max_s`` (s): ms below one second, else s."""
    return (1e3, "ms") if t_max_s < 1.0 else (1.0, "s")


def legend_of(ax, *twins, **kw) -> None:
    """One legend on ``ax`` for the lines of ``ax`` and of its ``twins`` (twinx axes)."""
    handles, labels = ax.get_legend_handles_labels()
    for other in twins:
        h, lab = other.get_legend_handles_labels()
        handles, labels = handles + h, labels + lab
    ax.legend(handles, labels, **kw)


def save_figure(fig, path, *, dpi: float | None = None) -> str:
    """``fig`` laid out (``tight_layout``), saved to ``path`` (its folder made, ``dpi``
    or the figure's) and closed; returns the path as a string."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return str(path)
