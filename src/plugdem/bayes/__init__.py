"""Bayesian calibration and global sensitivity of DEM parameters (issue 9, parts 2–3).

The classical path (`plugdem.doe`) fits a quadratic response surface and solves for the
target; this path fits a Gaussian-process surrogate to the same runs, samples the
posterior of the parameters given the measured targets with their spreads (the
surrogate's own uncertainty included), says which parameters the data cannot identify,
ranks the parameters by Sobol' indices, and proposes where to run next.

* :mod:`plugdem.bayes.surrogate` — :class:`GPSurrogate` (fit, predict, cross-validation)
* :mod:`plugdem.bayes.posterior` — priors, :class:`LogPosterior`, :func:`sample_posterior`
  (emcee), credible intervals, MAP, identifiability
* :mod:`plugdem.bayes.active_learning` — :func:`propose` new runs
* :mod:`plugdem.bayes.sensitivity` — Sobol' indices (SALib), comparison with screening
* :mod:`plugdem.bayes.plots` — corner, LOO, Sobol' and trace figures
* :mod:`plugdem.bayes.calibrate` — :func:`calibrate_bayes` → :class:`BayesResult`

Needs scikit-learn, emcee, SALib and corner (imported when used). User guide:
``docs/bayes.md``.
"""

from plugdem.bayes.active_learning import acquisition, propose
from plugdem.bayes.calibrate import BayesResult, calibrate_bayes
from plugdem.bayes.errors import BayesInputError
from plugdem.bayes.posterior import (
    Identifiability,
    LogPosterior,
    Posterior,
    Prior,
    identifiability,
    make_priors,
    sample_posterior,
)
from plugdem.bayes.sensitivity import (
    SensitivityComparison,
    SobolIndices,
    compare_with_screening,
    sobol_indices,
    surrogate_sobol,
)
from plugdem.bayes.surrogate import CrossValidation, GPSurrogate

__all__ = [
    "BayesInputError", "BayesResult", "CrossValidation", "GPSurrogate", "Identifiability",
    "LogPosterior", "Posterior", "Prior", "SensitivityComparison", "SobolIndices",
    "acquisition", "calibrate_bayes", "compare_with_screening", "identifiability",
    "make_priors", "propose", "sample_posterior", "sobol_indices", "surrogate_sobol",
]
