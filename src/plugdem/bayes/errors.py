"""The one error type of the Bayesian layer.

Every problem with the runs, bounds, targets or settings handed to :mod:`plugdem.bayes`
raises :class:`BayesInputError`, a :class:`ValueError`, with a message that says what was
wrong, with the value, and what is allowed.
"""

from __future__ import annotations


class BayesInputError(ValueError):
    """Bad runs, bounds, targets or sampler settings, stated for people.

    Attributes
    ----------
    field:
        The argument or name (a parameter, a response) the problem is in, if there is one.
    """

    def __init__(self, message: str, *, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field
