"""The campaign report: one HTML page of a calibration campaign, for a thesis or a
review.

``build_report(DIR)`` reads a campaign folder written by ``plugdem calibrate`` (the
store, the fitted models, the runs' artefacts, the bayes stages' files) and writes
``DIR/report/report.html`` with a ``figures/`` folder beside it: per block and stage the
design table with responses, the Pareto chart of screening effects with its significance
line, the steepest-ascent path, ANOVA tables and model equations (coded and actual),
response-surface contours and 3-D surfaces with the target contour and the optimum,
predicted vs actual, residual diagnostics, verification runs against the target; the
virtual tests' own curves; the Bayesian stage (corner plot, credible intervals beside
the response-surface optimum, correlations, surrogate error, Sobol' indices beside the
screening, what cannot be identified); and a final table against the reference study.
``plugdem report DIR`` is the command (``plugdem.cli.report``); ``docs/report.md`` is
the guide.
"""

from plugdem.report.build import FigureRecord, ReportResult, SectionRecord, build_report

__all__ = ["FigureRecord", "ReportResult", "SectionRecord", "build_report"]
