"""Resource limits: sizes derived from the input are checked before anything is allocated, the
limit is settable, no panic reaches Python, and work on many sensors is linear in N."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import gfimu
from gfimu import _arrays


@pytest.fixture
def limit():
    before = gfimu.memory_limit()
    yield
    gfimu.set_memory_limit(before)


def random_layout(n: int, seed: int = 0) -> gfimu.Layout:
    rng = np.random.default_rng(seed)
    return gfimu.Layout(rng.normal(size=(n, 3)) * 0.1, rng.normal(size=(n, 3)))


# -- the limit itself ------------------------------------------------------------------------------


def test_the_default_is_half_of_the_physical_memory(limit) -> None:
    phys = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    gfimu.set_memory_limit(None)
    assert gfimu.memory_limit() == phys // 2


def test_set_and_read_back(limit) -> None:
    gfimu.set_memory_limit(3 * 2**30)
    assert gfimu.memory_limit() == 3 * 2**30
    gfimu.set_memory_limit("512M")
    assert gfimu.memory_limit() == 512 * 2**20
    for bad in (0, -1, 2**64, "lots", "0G", 1.5, True):
        with pytest.raises(gfimu.GfimuError, match="limit"):
            gfimu.set_memory_limit(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("text", "want"),
    [
        ("4096", 4096),
        ("8G", 8 * 2**30),
        ("1.5 GiB", 3 * 2**29),
        ("2t", 2 * 2**40),
        ("1e9", 10**9),
        ("64 kB", 64 * 2**10),
    ],
)
def test_sizes_in_words(text: str, want: int) -> None:
    assert _arrays.parse_bytes(text) == want


def test_the_environment_variable_sets_it_at_import() -> None:
    code = "import gfimu; print(gfimu.memory_limit())"
    env = dict(os.environ, GFIMU_MEMORY_LIMIT="3G")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert int(out.stdout) == 3 * 2**30
    env["GFIMU_MEMORY_LIMIT"] = "three gigs"
    out = subprocess.run(
        [sys.executable, "-W", "always", "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert int(out.stdout) == _arrays.default_memory_limit()
    assert "GFIMU_MEMORY_LIMIT ignored" in out.stderr


def test_a_lower_limit_refuses_what_a_higher_one_allows(limit) -> None:
    lay = gfimu.presets.get("son2026_fig6", l=0.1)
    traj = gfimu.trajectories.coning()
    gfimu.simulate(lay, traj, fs=1000.0, duration=10.0)  # 10,000 samples of 25 values: 2 MB
    gfimu.set_memory_limit(2**20)
    with pytest.raises(gfimu.GfimuError, match=r"duration: .* would need 1\.9 MiB .* limit of 1\.0 MiB"):
        gfimu.simulate(lay, traj, fs=1000.0, duration=10.0)


# -- the inputs that used to abort the process or raise a PanicException ----------------------------


def test_indices_batch_over_a_broadcast_of_1e10_layouts() -> None:
    lay = gfimu.presets.get("edwan2011")
    p = np.broadcast_to(lay.positions, (10**10, *lay.positions.shape))
    with pytest.raises(gfimu.GfimuError, match=r"positions: .*1e\+10 layouts.* would need .*TiB"):
        gfimu.indices_batch(p, lay.directions)


@pytest.mark.parametrize(
    ("kwargs", "argument"),
    [
        ({"n_accel": 10**12, "l": 0.05}, "n_accel"),
        ({"n_accel": 2**63 - 1, "l": 0.05}, "n_accel"),
        ({"n_accel": 6, "l": 0.05, "budget": 2**62}, "budget"),
    ],
)
def test_optimize_sizes(kwargs, argument) -> None:
    with pytest.raises(gfimu.GfimuError, match=f"{argument}: .* would need"):
        gfimu.design.optimize(**kwargs)


@pytest.mark.parametrize("value", [2**63, 2**64, 10**30])
def test_counts_beyond_64_bits_are_gfimu_errors(value) -> None:
    for call in (
        lambda: gfimu.design.optimize(value, 0.05),
        lambda: gfimu.design.optimize(6, 0.05, starts=value),
        lambda: gfimu.design.random_sweep(value, 0.1, executor="serial", progress=False),
        lambda: gfimu.design.random_sweep(6, 0.1, n_layouts=value, executor="serial", progress=False),
    ):
        with pytest.raises(gfimu.GfimuError, match=r"2\*\*63|would need"):
            call()


def test_many_starts_within_the_budget_are_fine() -> None:
    # starts beyond the budget: every evaluation goes to the random phase.
    r = gfimu.design.optimize(6, 0.05, budget=200, starts=2**62)
    assert r.evaluations == 200


def test_random_sweep_refuses_a_job_list_that_would_not_fit() -> None:
    with pytest.raises(gfimu.GfimuError, match=r"n_layouts: .*samples would need"):
        gfimu.design.random_sweep(6, 0.1, n_layouts=2**62, executor="serial", progress=False)


def test_the_kalman_filter_refuses_more_sensors_than_its_documented_limit() -> None:
    with pytest.raises(gfimu.GfimuError, match=r"at most 1024 accelerometers.*got 200000"):
        gfimu.DifferentialAlgebraicEkf(
            random_layout(200_000), fs=1000.0, accel_sd=1e-3, omega0=[1.0, 2.0, 3.0]
        )
    with pytest.raises(gfimu.GfimuError, match=r"at most 1024"):
        gfimu.kf_index(random_layout(2000), [1.0, 2.0, 3.0], fs=1000.0, accel_sd=1e-3)


def test_the_kf_objective_has_a_size_limit() -> None:
    with pytest.raises(gfimu.GfimuError, match=r"n_accel: the kf objective .* at most 256"):
        gfimu.design.optimize(300, 0.1, objective="kf", budget=10)


def test_sweep_grids_and_monte_carlo_runs_are_sized(limit) -> None:
    gfimu.set_memory_limit(2**30)
    grid = {"l": list(range(1, 10**4)), "n": list(range(10**4))}
    with pytest.raises(gfimu.GfimuError, match=r"grid: 99990000 grid points would need"):
        gfimu.design.sweep("son2026_fig6", grid, executor="serial", progress=False)
    lay = gfimu.presets.get("son2026_fig6")
    with pytest.raises(gfimu.GfimuError, match=r"seeds: 1000000000000 runs per layout would need"):
        gfimu.monte_carlo(
            lay, gfimu.trajectories.stationary(), 100.0, 0.1, noise=None, seeds=10**12, executor="serial"
        )


# -- no panic reaches Python -----------------------------------------------------------------------


def test_a_panic_in_the_native_module_is_an_internal_gfimu_error() -> None:
    with pytest.raises(gfimu.GfimuError, match=r"^internal error \(a bug in gfimu; .*\): a test panic$"):
        gfimu._core._internal_panic("a test panic")
    # The module keeps working afterwards.
    assert gfimu.indices(gfimu.presets.get("tan2001")).rank == 9


# -- work on many sensors --------------------------------------------------------------------------


def test_analysis_of_1000_sensors_gives_identities_of_the_measurement_model() -> None:
    """First principles: every algebraic equation a^T y = b^T q(w) (+ known terms) must hold for
    every motion, i.e. a^T H has no linear part and quadratic part b; every differential
    equation a^T H = e_i - b^T (quadratic part)."""
    lay = random_layout(1000, seed=3)
    rep = gfimu.analyze(lay)
    assert rep.kalman_filter and rep.algebraic_rank == 6 and len(rep.differential) == 3
    h = lay.h_matrix()
    index = {name: k for k, name in enumerate(lay.names)}
    quad = {t: j for j, t in enumerate(gfimu.analysis.QUADRATIC_TERMS)}
    for eq in rep.algebraic:
        a = np.zeros(lay.n)
        for name, c in eq.sensors.items():
            a[index[name]] = c
        row = a @ h
        want = np.zeros(12)
        for term, c in eq.quadratic.items():
            want[3 + quad[term]] = c
        np.testing.assert_allclose(row, want, atol=1e-8 * np.abs(a).sum())
    for eq in rep.differential:
        a = np.zeros(lay.n)
        for name, c in eq.sensors.items():
            a[index[name]] = c
        want = np.zeros(12)
        want["xyz".index(eq.axis)] = 1.0
        for term, c in eq.quadratic.items():
            want[3 + quad[term]] = -c
        np.testing.assert_allclose(a @ h, want, atol=1e-8 * max(1.0, np.abs(a).sum()))


def test_many_sensors_for_the_linear_estimators() -> None:
    # Linear in N (they had built N x N matrices): ML on 20,000 sensors, LS on 100,000.
    lay = random_layout(20_000, seed=4)
    w = np.array([1.0, -2.0, 3.0])
    x = np.r_[np.zeros(3), w[1] * w[2], w[0] * w[2], w[0] * w[1], w**2, 0.0, 0.0, -9.8]
    y = lay.h_matrix() @ x
    ml = gfimu.estimate_ml(lay, y[None], omega_prior=w + 0.1, accel_sd=1e-3)
    np.testing.assert_allclose(ml.omega[0], w, atol=1e-8)
    big = random_layout(100_000, seed=5)
    est = gfimu.estimate_ls(big, (big.h_matrix() @ x)[None])
    np.testing.assert_allclose(est[0], x, atol=1e-9)
