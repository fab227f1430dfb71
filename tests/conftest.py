"""Shared pytest configuration: hypothesis profiles and common fixtures.

``HYPOTHESIS_PROFILE=thorough`` runs many more examples than the default ``fast``
profile used in CI.
"""

from __future__ import annotations

import os

import matplotlib
import pytest
from hypothesis import HealthCheck, settings

matplotlib.use("Agg")

# "fast" (the default, CI's) draws the same examples on every run, so that CI's verdict
# is the code's, not the draw's; "thorough" explores (HYPOTHESIS_PROFILE=thorough)
settings.register_profile(
    "fast",
    max_examples=40,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "thorough", max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "fast"))


@pytest.fixture
def out_dir(tmp_path):
    """A fresh directory for files a test writes."""
    d = tmp_path / "out"
    d.mkdir()
    return d
