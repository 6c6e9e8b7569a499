"""Shared test set-up: hypothesis profiles chosen by GFIMU_HYPOTHESIS_PROFILE (fast by default)."""

import os

from hypothesis import HealthCheck, settings

settings.register_profile("fast", max_examples=40, deadline=None)
settings.register_profile("ci", max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile(
    "deep", max_examples=2000, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("GFIMU_HYPOTHESIS_PROFILE", "fast"))
