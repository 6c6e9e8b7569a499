"""Shared test set-up: hypothesis profiles chosen by GFIMU_HYPOTHESIS_PROFILE (fast by default).

``ci`` (what ``scripts/test.sh`` uses) is derandomised: the same examples every run, so CI is
reproducible; ``deep`` (``GFIMU_STRESS=1 scripts/test.sh``) draws 10x more, freshly random.
"""

import fcntl
import hashlib
import os
import pathlib
import pickle

import pytest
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


@pytest.fixture(scope="session")
def mimu4444_calibrated(tmp_path_factory, worker_id):
    """``calibrated(path)``: the MIMU4444 recording at ``path`` and ``calibrate`` of it with
    the defaults, computed once per test run. Calibrating a recording takes seconds and several
    test files calibrate the same ones, so the result is kept in a pickle in the directory the
    xdist workers share, and a lock makes a second worker wait for the first instead of
    computing it again."""
    from gfimu.calibration import calibrate
    from gfimu.io import read_mimu4444

    root = tmp_path_factory.getbasetemp()
    if worker_id != "master":
        root = root.parent
    cache = root / "mimu4444_calibrations"
    cache.mkdir(exist_ok=True)
    own: dict = {}

    def calibrated(path):
        path = pathlib.Path(path).resolve()
        if path not in own:
            rec = read_mimu4444(path)
            name = hashlib.sha256(str(path).encode()).hexdigest()[:16]
            stored = cache / f"{name}.pickle"
            with open(cache / f"{name}.lock", "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)
                if stored.is_file():
                    cal = pickle.loads(stored.read_bytes())
                else:
                    cal = calibrate(rec)
                    stored.write_bytes(pickle.dumps(cal))
            own[path] = (rec, cal)
        return own[path]

    return calibrated
