"""Every previous spelling of the public API still works for a release: a DeprecationWarning that
names the new spelling, and the same result as the new spelling."""

from __future__ import annotations

import dataclasses
import math
import re
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import gfimu
from gfimu import design, presets, trajectories
from gfimu.cli import main

FIG6 = presets.get("son2026_fig6", l=0.5)
EDWAN = presets.get("edwan2011", l=0.1)
GR = presets.get("gr_fig10", l=0.4)  # gyros on y and z
W = np.array([3.0, -4.0, 5.0])
FS = 200.0
SIM = gfimu.simulate(EDWAN, trajectories.spin(6.0, (0.3, -0.4, 1.0)), FS, 0.1, seed=1)
SIM_GR = gfimu.simulate(GR, trajectories.spin(6.0, (0.5, 0.8, -0.3)), FS, 0.1, gyro_axes="yz", seed=2)
WEIGHTS = np.linspace(0.5, 2.0, EDWAN.n)
#: Layout, outputs and prior of three samples for estimate_ml, and their (exact) z gyro reading.
ML_DATA = (EDWAN, SIM.y[:3], SIM.omega[:3])
ML_GYRO = SIM.omega[:3, 2:]


def equal(a: Any, b: Any) -> None:
    """``a`` and ``b`` are the same result: arrays to the bit (NaN where NaN), dataclasses field by
    field, layouts by ==."""
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b)
        for f in dataclasses.fields(a):
            equal(getattr(a, f.name), getattr(b, f.name))
    elif isinstance(a, np.ndarray | list | tuple) and not isinstance(a, str):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    elif isinstance(a, float) and math.isnan(a):
        assert math.isnan(b)
    elif isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            equal(a[k], b[k])
    else:
        assert a == b


def same_result(old: Callable[[], Any], new: Callable[[], Any], match: str) -> None:
    """``old()`` warns (a DeprecationWarning per old spelling, one matching ``match``) and gives
    what ``new()`` gives, without a warning."""
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        got = old()
    assert record and all(w.category is DeprecationWarning for w in record), [str(w.message) for w in record]
    assert any(re.search(match, str(w.message)) for w in record), [str(w.message) for w in record]
    equal(got, new())


# -- renamed keywords --------------------------------------------------------------------------

RENAMED_KEYWORDS: dict[str, tuple[Callable[[], Any], Callable[[], Any], str]] = {
    "Ekf accel_sigma": (
        lambda: gfimu.DifferentialAlgebraicEkf(FIG6, FS, omega0=W, accel_sigma=1e-3).run(
            np.zeros((5, FIG6.n))
        ),
        lambda: gfimu.DifferentialAlgebraicEkf(FIG6, FS, omega0=W, accel_sd=1e-3).run(np.zeros((5, FIG6.n))),
        "accel_sigma is deprecated, use accel_sd",
    ),
    "Ekf gyro_sigma": (
        lambda: gfimu.DifferentialAlgebraicEkf(GR, FS, 1e-3, W, gyro_axes="yz", gyro_sigma=1e-3).run(
            SIM_GR.y, SIM_GR.gyro
        ),
        lambda: gfimu.DifferentialAlgebraicEkf(GR, FS, 1e-3, W, gyro_axes="yz", gyro_sd=1e-3).run(
            SIM_GR.y, SIM_GR.gyro
        ),
        "gyro_sigma is deprecated, use gyro_sd",
    ),
    "kf_index accel_sigma, gyro_sigma": (
        lambda: gfimu.kf_index(GR, W, FS, accel_sigma=1e-3, gyro_axes="yz", gyro_sigma=1e-3),
        lambda: gfimu.kf_index(GR, W, FS, accel_sd=1e-3, gyro_axes="yz", gyro_sd=1e-3),
        "kf_index: accel_sigma is deprecated",
    ),
    "crb accel_sigma, gyro_sigma": (
        lambda: gfimu.crb(EDWAN, W, accel_sigma=0.01, gyro_axes="z", gyro_sigma=1e-3),
        lambda: gfimu.crb(EDWAN, W, accel_sd=0.01, gyro_axes="z", gyro_sd=1e-3),
        "crb: accel_sigma is deprecated, use accel_sd",
    ),
    "estimate_ml accel_sigma, gyro_sigma": (
        lambda: gfimu.estimate_ml(*ML_DATA, accel_sigma=0.01, gyro=ML_GYRO, gyro_axes="z", gyro_sigma=1e-3),
        lambda: gfimu.estimate_ml(*ML_DATA, accel_sd=0.01, gyro=ML_GYRO, gyro_axes="z", gyro_sd=1e-3),
        "gyro_sigma is deprecated, use gyro_sd",
    ),
    # In the least squares, accel_sigma was the weights: weight_sd now.
    "estimate_ls accel_sigma": (
        lambda: gfimu.estimate_ls(EDWAN, SIM.y, accel_sigma=WEIGHTS),
        lambda: gfimu.estimate_ls(EDWAN, SIM.y, weight_sd=WEIGHTS),
        "accel_sigma is deprecated, use weight_sd",
    ),
    "ls_error_std accel_sigma": (
        lambda: gfimu.ls_error_std(EDWAN, 0.01, accel_sigma=WEIGHTS),
        lambda: gfimu.ls_error_std(EDWAN, 0.01, weight_sd=WEIGHTS),
        "accel_sigma is deprecated, use weight_sd",
    ),
    "recover_omega_algebraic accel_sigma": (
        lambda: gfimu.recover_omega_algebraic(EDWAN, SIM.y, SIM.omega[0], accel_sigma=WEIGHTS),
        lambda: gfimu.recover_omega_algebraic(EDWAN, SIM.y, SIM.omega[0], weight_sd=WEIGHTS),
        "accel_sigma is deprecated, use weight_sd",
    ),
    "integrate_differential accel_sigma": (
        lambda: gfimu.integrate_differential(EDWAN, SIM.y, FS, SIM.omega[0], accel_sigma=WEIGHTS),
        lambda: gfimu.integrate_differential(EDWAN, SIM.y, FS, SIM.omega[0], weight_sd=WEIGHTS),
        "accel_sigma is deprecated, use weight_sd",
    ),
    "optimize nominal_omega, accel_sigma, gyro_sigma": (
        lambda: design.optimize(
            4,
            0.1,
            objective="crb",
            gyro_axes="z",
            budget=64,
            nominal_omega=W,
            accel_sigma=0.01,
            gyro_sigma=1e-3,
        ),
        lambda: design.optimize(
            4, 0.1, objective="crb", gyro_axes="z", budget=64, omega=W, accel_sd=0.01, gyro_sd=1e-3
        ),
        "nominal_omega is deprecated, use omega",
    ),
    "score nominal_omega, accel_sigma": (
        lambda: design.score(
            FIG6.positions[None], FIG6.directions[None], objective="crb", nominal_omega=W, accel_sigma=0.01
        ),
        lambda: design.score(
            FIG6.positions[None], FIG6.directions[None], objective="crb", omega=W, accel_sd=0.01
        ),
        "accel_sigma is deprecated, use accel_sd",
    ),
    "objective_value nominal_omega, accel_sigma": (
        lambda: design.objective_value(FIG6, objective="kf", nominal_omega=W, accel_sigma=0.01),
        lambda: design.objective_value(FIG6, objective="kf", omega=W, accel_sd=0.01),
        "nominal_omega is deprecated, use omega",
    ),
    "rule_based n_rot": (
        lambda: design.rule_based(n_rot=6, l=0.1, seed=3),
        lambda: design.rule_based(n_accel=6, l=0.1, seed=3),
        "n_rot is deprecated, use n_accel",
    ),
}


@pytest.mark.parametrize("case", list(RENAMED_KEYWORDS))
def test_a_renamed_keyword_warns_and_gives_the_same_result(case: str) -> None:
    same_result(*RENAMED_KEYWORDS[case])


def test_the_old_and_the_new_name_together_are_refused() -> None:
    with pytest.raises(gfimu.GfimuError, match="accel_sigma is the old name of accel_sd: give only accel_sd"):
        gfimu.crb(EDWAN, W, accel_sd=0.01, accel_sigma=0.01)
    with pytest.raises(gfimu.GfimuError, match="give only weight_sd"):
        gfimu.estimate_ls(EDWAN, SIM.y, weight_sd=1.0, accel_sigma=1.0)


def test_errors_of_the_core_name_the_public_arguments() -> None:
    # The core's messages speak of accel_sigma; the public functions name their own argument.
    with pytest.raises(gfimu.GfimuError, match="accel_sd") as info:
        gfimu.DifferentialAlgebraicEkf(FIG6, FS, 1e-300, W)
    assert "sigma" not in str(info.value)
    with pytest.raises(gfimu.GfimuError, match="n_accel") as info:
        design.rule_based(5, 0.1)
    assert "n_rot" not in str(info.value)


# -- options passed by position --------------------------------------------------------------

POSITIONAL_OPTIONS: dict[str, tuple[Callable[[], Any], Callable[[], Any], str]] = {
    "analyze gyro_axes": (
        lambda: gfimu.analyze(GR, "yz"),
        lambda: gfimu.analyze(GR, gyro_axes="yz"),
        "analyze: passing gyro_axes by position",
    ),
    "indices gyro_axes": (
        lambda: gfimu.indices(GR, "yz"),
        lambda: gfimu.indices(GR, gyro_axes="yz"),
        "indices: passing gyro_axes by position",
    ),
    "indices_batch gyro_axes": (
        lambda: gfimu.indices_batch(GR.positions[None], GR.directions, "yz"),
        lambda: gfimu.indices_batch(GR.positions[None], GR.directions, gyro_axes="yz"),
        "indices_batch: passing gyro_axes by position",
    ),
    "crb gyro_axes, gyro_sigma": (
        lambda: gfimu.crb(EDWAN, W, 0.01, "z", 1e-3),
        lambda: gfimu.crb(EDWAN, W, 0.01, gyro_axes="z", gyro_sd=1e-3),
        r"crb: passing gyro_axes, gyro_sd by position",
    ),
    "estimate_ls gyro_axes, gyro": (
        lambda: gfimu.estimate_ls(GR, SIM_GR.y, "yz", SIM_GR.gyro),
        lambda: gfimu.estimate_ls(GR, SIM_GR.y, SIM_GR.gyro, gyro_axes="yz"),
        "estimate_ls: passing gyro_axes, gyro by position",
    ),
    "recover_omega_algebraic gyro_axes, gyro": (
        lambda: gfimu.recover_omega_algebraic(GR, SIM_GR.y, [1.0, 0.0, 0.0], "yz", SIM_GR.gyro),
        lambda: gfimu.recover_omega_algebraic(GR, SIM_GR.y, [1.0, 0.0, 0.0], SIM_GR.gyro, gyro_axes="yz"),
        "recover_omega_algebraic: passing gyro_axes, gyro by position",
    ),
    "integrate_differential gyro_axes, gyro": (
        lambda: gfimu.integrate_differential(GR, SIM_GR.y, FS, SIM_GR.omega[0], "yz", SIM_GR.gyro),
        lambda: gfimu.integrate_differential(GR, SIM_GR.y, FS, SIM_GR.omega[0], SIM_GR.gyro, gyro_axes="yz"),
        "integrate_differential: passing gyro_axes, gyro by position",
    ),
    "estimate_ml gyro_axes, gyro, gyro_sigma": (
        lambda: gfimu.estimate_ml(*ML_DATA, 0.01, "z", ML_GYRO, 1e-3),
        lambda: gfimu.estimate_ml(*ML_DATA, 0.01, ML_GYRO, gyro_axes="z", gyro_sd=1e-3),
        "estimate_ml: passing gyro_axes, gyro, gyro_sd by position",
    ),
    "simulate noise, seed": (
        lambda: gfimu.simulate(FIG6, trajectories.coning(), FS, 0.05, gfimu.AccelNoise(vrw=1e-3), 4),
        lambda: gfimu.simulate(
            FIG6, trajectories.coning(), FS, 0.05, noise=gfimu.AccelNoise(vrw=1e-3), seed=4
        ),
        "simulate: passing noise, seed by position",
    ),
    "monte_carlo noise": (
        lambda: gfimu.monte_carlo(
            FIG6,
            trajectories.stationary(),
            FS,
            0.05,
            gfimu.AccelNoise(vrw=1e-3),
            seeds=2,
            executor="serial",
            progress=False,
        ),
        lambda: gfimu.monte_carlo(
            FIG6,
            trajectories.stationary(),
            FS,
            0.05,
            noise=gfimu.AccelNoise(vrw=1e-3),
            seeds=2,
            executor="serial",
            progress=False,
        ),
        "monte_carlo: passing noise by position",
    ),
    "rule_based seed, gyro_axes": (
        lambda: design.rule_based(2, 0.1, 7, "yz"),
        lambda: design.rule_based(2, 0.1, seed=7, gyro_axes="yz"),
        "rule_based: passing seed, gyro_axes by position",
    ),
    "optimize objective, constraint": (
        lambda: design.optimize(4, 0.1, "gdop", "cube", budget=64),
        lambda: design.optimize(4, 0.1, objective="gdop", constraint="cube", budget=64),
        "optimize: passing objective, constraint by position",
    ),
    "score objective": (
        lambda: design.score(FIG6.positions[None], FIG6.directions[None], "wdot_dop"),
        lambda: design.score(FIG6.positions[None], FIG6.directions[None], objective="wdot_dop"),
        "score: passing objective by position",
    ),
    "objective_value objective": (
        lambda: design.objective_value(FIG6, "wdot_dop"),
        lambda: design.objective_value(FIG6, objective="wdot_dop"),
        "objective_value: passing objective by position",
    ),
    "random_sweep constraint, n_layouts": (
        lambda: design.random_sweep(4, 0.1, "cube", 20, executor="serial", progress=False),
        lambda: design.random_sweep(
            4, 0.1, constraint="cube", n_layouts=20, executor="serial", progress=False
        ),
        "random_sweep: passing constraint, n_layouts by position",
    ),
    "tolerance n_samples": (
        lambda: design.tolerance(FIG6, 1e-3, 1e-3, 20, executor="serial", progress=False),
        lambda: design.tolerance(FIG6, 1e-3, 1e-3, n_samples=20, executor="serial", progress=False),
        "tolerance: passing n_samples by position",
    ),
}


@pytest.mark.parametrize("case", list(POSITIONAL_OPTIONS))
def test_an_option_passed_by_position_warns_and_gives_the_same_result(case: str) -> None:
    same_result(*POSITIONAL_OPTIONS[case])


def test_the_warning_points_at_the_caller() -> None:
    with pytest.warns(DeprecationWarning) as record:
        gfimu.indices(FIG6, "")
    assert record[0].filename == __file__


# -- renamed attributes and classes ------------------------------------------------------------


def test_the_crb_stds_under_their_old_names() -> None:
    b = gfimu.crb(EDWAN, W, 0.01)
    for old, new in (("omega_sd", "omega_std"), ("omega_dot_sd", "omega_dot_std"), ("f_sd", "f_std")):
        with pytest.warns(DeprecationWarning, match=f"CramerRaoBound.{old} is deprecated, use .{new}"):
            got = getattr(b, old)
        np.testing.assert_array_equal(got, getattr(b, new))


def test_the_kf_index_rms_keeps_its_meaning() -> None:
    # rms was sqrt(mean(std**2)); value is sqrt(trace P) = sqrt(sum(std**2)), the kf objective.
    ix = gfimu.kf_index(FIG6, W, 1000.0, 3.9e-3)
    with pytest.warns(DeprecationWarning, match="KfIndex.rms .* is deprecated, use KfIndex.value"):
        rms = ix.rms
    assert rms == float(np.sqrt(np.mean(np.square(ix.std))))
    assert ix.value == pytest.approx(math.sqrt(3.0) * rms, rel=1e-15)


def test_index_samples_is_indices_batch() -> None:
    with pytest.warns(DeprecationWarning, match="IndexSamples is deprecated, use gfimu.IndicesBatch"):
        old = design.IndexSamples
    assert old is gfimu.IndicesBatch
    with pytest.warns(DeprecationWarning, match="IndexSamples is deprecated"):
        from gfimu.design.sweeps import IndexSamples
    assert IndexSamples is gfimu.IndicesBatch
    with pytest.raises(AttributeError, match="no attribute 'IndexSample'"):
        _ = design.IndexSample  # type: ignore[attr-defined]


# -- the command line --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv",
    [
        ["indices", "son2026_fig6", "--kf-omega", "3", "-4", "5", "--accel-sd", "0.004"],
        ["optimize", "--n", "4", "--objective", "crb", "--budget", "64", "--accel-sd", "0.5"],
        ["compare", "son2026_fig6", "--duration", "0.2", "--accel-sd", "0.004", "--json"],
    ],
)
def test_accel_sigma_on_the_command_line_is_accel_sd(argv, capsys) -> None:
    assert main(argv) == 0
    new = capsys.readouterr()
    assert new.err == ""
    assert main([a if a != "--accel-sd" else "--accel-sigma" for a in argv]) == 0
    old = capsys.readouterr()
    assert old.out == new.out
    assert "--accel-sigma is deprecated; use --accel-sd" in old.err


def test_the_papers_filter_under_its_former_name_ekf():
    with pytest.warns(
        DeprecationWarning, match="gfimu.Ekf is deprecated, use gfimu.DifferentialAlgebraicEkf"
    ):
        old = gfimu.Ekf
    assert old is gfimu.DifferentialAlgebraicEkf
    with pytest.warns(DeprecationWarning, match="gfimu.ekf.Ekf is deprecated"):
        from gfimu.ekf import Ekf
    assert Ekf is gfimu.DifferentialAlgebraicEkf
    assert "Ekf" not in gfimu.__all__ and "DifferentialAlgebraicEkf" in gfimu.__all__
