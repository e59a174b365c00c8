"""Shared test set-up: import plugdem first so its numba settings apply."""

import plugdem  # noqa: F401
