"""Shared test set-up: hypothesis profiles chosen by GFIMU_HYPOTHESIS_PROFILE (fast by default).

``ci`` (what ``scripts/test.sh`` uses) is derandomised: the same examples every run, so CI is
reproducible; ``deep`` (``GFIMU_STRESS=1 scripts/test.sh``) draws 10x more, freshly random.
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile("fast", max_examples=40, deadline=None)
settings.register_profile(
    "ci",
    max_examples=200,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "deep", max_examples=2000, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("GFIMU_HYPOTHESIS_PROFILE", "fast"))
