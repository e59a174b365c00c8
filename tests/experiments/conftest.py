"""Shared set-up of the experiment tests.

Specimens are cached (``plugdem.build.cache``); the tests use a cache of their own, in a
session temporary folder, so they neither read stale specimens nor fill the user's
cache. Set ``PLUGDEM_TEST_CACHE`` to a folder to keep specimens between test sessions
(faster reruns while developing).
"""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def specimen_cache(tmp_path_factory):
    folder = os.environ.get("PLUGDEM_TEST_CACHE") or str(tmp_path_factory.mktemp("plugdem-cache"))
    old = os.environ.get("PLUGDEM_CACHE")
    os.environ["PLUGDEM_CACHE"] = folder
    yield folder
    if old is None:
        os.environ.pop("PLUGDEM_CACHE", None)
    else:
        os.environ["PLUGDEM_CACHE"] = old
