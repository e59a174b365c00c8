"""Shared test set-up: import plugdem first so its numba settings apply.

Under ``CI=true`` a skipped test is a failure: CI must not pass by skipping its physics
for a missing tool or data file (the suite carries its own data; ``.ci/run`` installs
Chromium). Outside CI a skip stays a skip, with its reason in the summary (``-ra``).
"""

import os

import pytest

import plugdem  # noqa: F401


def _in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if _in_ci() and report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr
        report.outcome = "failed"
        report.longrepr = f"skipped under CI=true (a skip is a failure in CI): {reason}"
