"""The EKF on data from the simulator (gfimu.simulate), not only the formula."""

from __future__ import annotations

import math

import numpy as np
import pytest

import gfimu
from gfimu import trajectories

FS = 1000.0
RBA500 = gfimu.AccelNoise.rba500(include_bias=False)


def chi2_bounds(dof: int, z: float = 2.5758) -> tuple[float, float]:
    """Two-sided 99% chi-square interval (Wilson-Hilferty)."""
    c = 2.0 / (9.0 * dof)
    return tuple(dof * (1 - c + s * z * math.sqrt(c)) ** 3 for s in (-1.0, 1.0))


def test_fig6_spin_from_the_simulator_settles_to_about_1e4() -> None:
    # The README's case: Fig. 6, l = 1 m, RBA-500 at 1 kHz, 10 rad/s spin, 0.5 rad/s initial
    # error (a generic axis: about one body axis Fig. 6's squares cannot see the others).
    lay = gfimu.presets.get("son2026_fig6", l=1.0)
    sim = gfimu.simulate(lay, trajectories.spin(10.0, (1.0, 2.0, 3.0)), FS, 5.0, noise=RBA500, seed=3)
    w0 = sim.omega[0] + 0.5 * np.array([1.0, -1.0, 1.0]) / math.sqrt(3)
    out = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, w0, p0=0.25).run(sim.y)
    rms = np.sqrt(np.mean((out.omega - sim.omega)[2000:] ** 2, axis=0))
    assert np.all((rms > 1e-5) & (rms < 1.5e-4)), rms
    # Differential-only integration of the same samples diverges.
    diff = gfimu.integrate_differential(lay, sim.y, FS, w0)
    with np.errstate(invalid="ignore", over="ignore"):
        assert not np.all(np.abs(diff[-1] - sim.omega[-1]) < 1.0)


def test_projectile_from_the_simulator_stays_locked() -> None:
    # A projectile spinning 25 rev/s, 12 accelerometers at l = 5 cm.
    lay = gfimu.presets.get("edwan2011", l=0.05)
    sim = gfimu.simulate(lay, trajectories.projectile(roll_rate_hz=25.0), FS, 2.0, noise=RBA500, seed=4)
    w0 = sim.omega[0] + np.array([3.0, 0.5, -0.5])
    out = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, w0, p0=10.0).run(sim.y)
    err = out.omega - sim.omega
    assert np.abs(err[200:]).max() < 2e-3, np.abs(err[200:]).max(axis=0)
    assert np.all(np.sqrt(np.mean(err[200:] ** 2, axis=0)) < 5e-4)
    assert out.valid.all()


@pytest.mark.parametrize(
    "trajectory", [trajectories.spin(8.0, (1.0, -2.0, 0.5)), trajectories.coning(2 * math.pi, 0.3)]
)
def test_nees_over_simulated_runs_within_chi_square_bounds(trajectory) -> None:
    lay = gfimu.presets.get("edwan2011", l=0.3)
    runs, n, p0 = 30, 1200, 0.01
    rng = np.random.default_rng(9)
    nees = np.zeros((runs, n))
    for r in range(runs):
        sim = gfimu.simulate(lay, trajectory, FS, n / FS, noise=RBA500, seed=100 + r)
        w0 = sim.omega[0] + rng.normal(0.0, math.sqrt(p0), 3)
        out = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, w0, p0=p0).run(sim.y)
        e = out.omega - sim.omega
        nees[r] = np.einsum("ki,kij,kj->k", e, np.linalg.inv(out.covariance), e)
    lo, hi = (b / runs for b in chi2_bounds(3 * runs))
    mean = nees.mean(axis=0)[50:]
    assert ((mean > lo) & (mean < hi)).mean() > 0.95, mean.mean()
