"""Design of experiments, response surfaces, ANOVA and optimisation.

Plain numerical code: it knows nothing about DEM. A calibration campaign is, to this
package, only a function from factor settings to responses.

Main entry points::

    from plugdem.doe import Factor, central_composite, ResponseSurface, optimize
    design = central_composite([Factor(name="e", low=0.15, high=0.55), ...]).randomized(1)
    rs = ResponseSurface("quadratic").fit(design.coded, y)
    print(rs.anova_.to_frame(), rs.r2_, rs.equation())
    best = optimize(rs, "target=45.19").best
"""

from plugdem.doe.anova import AnovaRow, AnovaTable
from plugdem.doe.ascent import PathAnalysis, analyse_path, linear_path, steepest_ascent
from plugdem.doe.defects import Defect, DefectReport, find_defects
from plugdem.doe.describe import DesignDescription, describe
from plugdem.doe.design import Design
from plugdem.doe.designs import (
    box_behnken,
    central_composite,
    fractional_factorial,
    full_factorial,
    plackett_burman,
)
from plugdem.doe.errors import DoeInputError
from plugdem.doe.factors import Factor, parse_factor_spec
from plugdem.doe.models import Prediction, ResponseSurface, fit_table
from plugdem.doe.optimize import Goal, OptimizationResult, Solution, desirability, optimize
from plugdem.doe.plots import plot_diagnostics, residual_diagnostics
from plugdem.doe.screening import ScreeningTable, lenth_pse, screening_effects

__all__ = [
    "AnovaRow", "AnovaTable", "Defect", "DefectReport", "Design", "DesignDescription",
    "DoeInputError", "Factor", "Goal", "OptimizationResult", "PathAnalysis", "Prediction",
    "ResponseSurface", "ScreeningTable", "Solution", "analyse_path", "box_behnken",
    "central_composite", "describe", "desirability", "find_defects", "fit_table",
    "fractional_factorial", "full_factorial", "lenth_pse", "linear_path", "optimize",
    "parse_factor_spec", "plackett_burman", "plot_diagnostics", "residual_diagnostics",
    "screening_effects", "steepest_ascent",
]
