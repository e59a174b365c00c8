"""The axes-level drawers the experiments' own figures and the report share."""

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from plugdem.experiments.figures import draw_bond_breaks, time_unit
from plugdem.experiments.mohr_coulomb import MohrCoulombPoints, draw_mohr_coulomb


def _axes():
    fig = Figure()
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def test_bond_breaks_with_and_without_the_intact_count():
    t = np.linspace(0, 0.02, 20)
    ax = _axes()
    assert draw_bond_breaks(ax, t * 1e3, np.arange(20), bonds_initial=50) is None
    assert ax.get_ylabel() == "broken bonds (cumulative, of 50)"
    assert ax.get_ylim()[0] == 0
    ax = _axes()
    right = draw_bond_breaks(ax, t, np.arange(20), intact=50 - np.arange(20))
    assert right is not None and right.get_ylabel() == "intact bonds (dotted)"
    assert ax.get_ylabel() == "broken bonds (cumulative)"
    assert time_unit(0.5) == (1e3, "ms") and time_unit(2.0) == (1.0, "s")


def test_mohr_coulomb_runs_beside_the_study():
    ax = _axes()
    draw_mohr_coulomb(ax, [MohrCoulombPoints(np.array([50.0, 100, 150, 200]),
                                             np.array([35.1, 54.5, 76.6, 101.6]),
                                             "simulated", 23.9, 11.6, 0.998)])
    labels = ax.get_legend_handles_labels()[1]
    assert labels == ["simulated: peaks", "simulated: φ = 23.90°, c = 11.60 kPa, R² = 0.998",
                      "study: measured (Table 3)", "study: φ = 23.89°, c = 11.59 kPa"]
    assert ax.get_xlim() == (0, 200 * 1.08)
    assert ax.get_xlabel() == "normal stress σ (kPa)"
