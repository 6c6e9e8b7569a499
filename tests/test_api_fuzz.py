"""Every public function, every argument, a catalogue of bad values: only GfimuError (or
TypeError for a wrong Python type) may escape, messages name the argument and print numbers
with %g, and nothing panics, aborts or hangs."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import gfimu
from gfimu import design, nav, presets, trajectories

LAY = presets.get("son2026_fig6", l=0.1)
EDWAN = presets.get("edwan2011", l=0.1)
SIM = gfimu.simulate(EDWAN, trajectories.spin(3.0, (0.3, -0.4, 1.0)), 200.0, 0.05, seed=1)
Y = np.asarray(SIM.y)
W = np.tile([1.0, -2.0, 3.0], (Y.shape[0], 1))
NAV_N = 5
NAV_T = np.linspace(0.0, 0.04, NAV_N)


class _Weird:
    def __float__(self) -> float:
        raise RuntimeError("no")

    def __index__(self) -> int:
        raise RuntimeError("no")


DEEP: list[Any] = []
_d = DEEP
for _ in range(2000):
    _d.append([])
    _d = _d[0]

#: Bad values, with an id each.
BAD: dict[str, object] = {
    "none": None,
    "text": "abc",
    "empty_text": "",
    "bytes": b"x",
    "true": True,
    "minus_one": -1,
    "zero": 0,
    "2**63": 2**63,
    "2**64": 2**64,
    "-2**64": -(2**64),
    "10**400": 10**400,
    "half": 0.5,
    "-1e308": -1e308,
    "1e308": 1e308,
    "5e-324": 5e-324,
    "nan": math.nan,
    "inf": math.inf,
    "-inf": -math.inf,
    "complex": 1j,
    "empty_list": [],
    "ragged": [[1.0, 2.0], [3.0]],
    "pair": [1.0, 2.0],
    "rows": [[1.0, 2.0, 3.0]] * 2,
    "dict": {"a": 1},
    "object": object(),
    "weird": _Weird(),
    "empty_array": np.array([]),
    "str_array": np.array(["a"]),
    "np_nan": np.float64("nan"),
    "np_neg": np.int64(-1),
    "huge_array": np.full(3, 1e308),
    "deep": DEEP,
}

Call = Callable[..., object]


def _ekf() -> gfimu.DifferentialAlgebraicEkf:
    return gfimu.DifferentialAlgebraicEkf(LAY, fs=200.0, accel_sd=1e-2, omega0=[1.0, 2.0, 3.0])


#: name -> (function, valid keyword arguments). Sizes are small so that a valid call is quick.
CASES: dict[str, tuple[Call, dict[str, object]]] = {
    "Layout": (
        gfimu.Layout,
        {
            "positions": LAY.positions,
            "directions": LAY.directions,
            "names": None,
            "title": "t",
            "gyro_axes": "",
        },
    ),
    "Layout.rotated": (LAY.rotated, {"rotation": np.eye(3)}),
    "Layout.scaled": (LAY.scaled, {"factor": 2.0}),
    "Layout.select": (LAY.select, {"sensors": [0, 1, 2]}),
    "Layout.concat": (LAY.concat, {"other": presets.get("tan2001").select([3])}),
    "Layout.from_dict": (gfimu.Layout.from_dict, {"data": LAY.as_dict()}),
    "Layout.from_json": (gfimu.Layout.from_json, {"text": LAY.as_json()}),
    "Layout.from_toml": (gfimu.Layout.from_toml, {"text": LAY.as_toml()}),
    "indices": (gfimu.indices, {"layout": LAY, "gyro_axes": ""}),
    "hanson_indices": (gfimu.hanson_indices, {"layout": LAY}),
    "indices_batch": (
        gfimu.indices_batch,
        {"positions": LAY.positions[None], "directions": LAY.directions, "gyro_axes": ""},
    ),
    "analyze": (gfimu.analyze, {"layout": LAY, "gyro_axes": ""}),
    "crb": (
        gfimu.crb,
        {"layout": LAY, "omega": [1.0, 2.0, 3.0], "accel_sd": 0.01, "gyro_axes": "", "gyro_sd": None},
    ),
    "estimate_ls": (
        gfimu.estimate_ls,
        {
            "layout": EDWAN,
            "y": Y,
            "gyro_axes": "",
            "gyro": None,
            "gyro_dot": None,
            "weight_sd": None,
            "threads": 1,
        },
    ),
    "estimate_ml": (
        gfimu.estimate_ml,
        {
            "layout": EDWAN,
            "y": Y[:3],
            "omega_prior": W[:3],
            "accel_sd": 0.01,
            "gyro_axes": "",
            "gyro": None,
            "gyro_sd": None,
        },
    ),
    "recover_omega_algebraic": (
        gfimu.recover_omega_algebraic,
        {
            "layout": EDWAN,
            "y": Y,
            "omega_prior": [1.0, 2.0, 3.0],
            "gyro_axes": "",
            "gyro": None,
            "gyro_dot": None,
            "weight_sd": None,
        },
    ),
    "integrate_differential": (
        gfimu.integrate_differential,
        {
            "layout": EDWAN,
            "y": Y,
            "fs": 200.0,
            "omega0": [0.3, -0.4, 1.0],
            "gyro_axes": "",
            "gyro": None,
            "gyro_dot": None,
            "weight_sd": None,
        },
    ),
    "ls_error_std": (
        gfimu.ls_error_std,
        {"layout": EDWAN, "accel_sd": 0.01, "gyro_axes": "", "weight_sd": None},
    ),
    "kf_index": (
        gfimu.kf_index,
        {
            "layout": LAY,
            "omega": [1.0, 2.0, 3.0],
            "fs": 200.0,
            "accel_sd": 0.01,
            "gyro_axes": "",
            "gyro_sd": None,
            "q_scale": 1.0,
            "integration": "trapezoid",
            "max_iterations": 2000,
        },
    ),
    "Ekf": (
        gfimu.DifferentialAlgebraicEkf,
        {
            "layout": LAY,
            "fs": 200.0,
            "accel_sd": 0.01,
            "omega0": [1.0, 2.0, 3.0],
            "p0": 1.0,
            "gyro_axes": "",
            "gyro_sd": None,
            "q_scale": 1.0,
            "accel_range": None,
            "integration": "trapezoid",
            "second_order": True,
            "hold_q_factor": 100.0,
            "reinit_after": 20,
            "nis_gate_z": 4.0,
        },
    ),
    "Ekf.run": (lambda **kw: _ekf().run(**kw), {"y": Y[:, :9], "gyro": None}),
    "Ekf.step": (lambda **kw: _ekf().step(**kw), {"y": Y[0, :9], "gyro": None}),
    "Ekf.set_state": (
        lambda **kw: _ekf().set_state(**kw),
        {"omega": [1.0, 2.0, 3.0], "covariance": np.eye(3)},
    ),
    "simulate": (
        gfimu.simulate,
        {
            "layout": LAY,
            "trajectory": trajectories.coning(),
            "fs": 100.0,
            "duration": 0.05,
            "noise": None,
            "seed": 0,
            "gyro_axes": "",
            "gyro_noise": None,
        },
    ),
    "monte_carlo": (
        gfimu.monte_carlo,
        {
            "layouts": LAY,
            "trajectory": trajectories.stationary(),
            "fs": 100.0,
            "duration": 0.05,
            "noise": None,
            "seeds": 1,
            "gyro_axes": "",
            "gyro_noise": None,
            "estimator": "ls",
            "executor": "serial",
            "workers": None,
            "address": None,
            "progress": False,
        },
    ),
    "AccelNoise": (
        gfimu.AccelNoise,
        {
            "vrw": 1e-3,
            "bias": 0.0,
            "bias_sd": 0.0,
            "bias_instability": 0.0,
            "bias_instability_tau": 100.0,
            "scale_factor": 0.0,
            "scale_factor_sd": 0.0,
            "misalignment": 0.0,
            "misalignment_sd": 0.0,
            "position_error": 0.0,
            "position_error_sd": 0.0,
            "quantization": 0.0,
            "range": math.inf,
        },
    ),
    "AccelNoise.from_datasheet": (
        gfimu.AccelNoise.from_datasheet,
        {
            "vrw_m_s_sqrt_h": 0.01,
            "bias_mg": 1.0,
            "bias_fixed": False,
            "bias_instability_mg": 0.0,
            "bias_instability_tau_s": 100.0,
            "scale_factor_ppm": 0.0,
            "misalignment_mrad": 0.0,
            "quantization_mg": 0.0,
            "range_g": 10.0,
        },
    ),
    "AccelNoise.white_sd": (gfimu.AccelNoise(vrw=1e-3).white_sd, {"fs": 100.0}),
    "AccelNoise.table": (gfimu.AccelNoise(vrw=1e-3).table, {"n": 3}),
    "GyroNoise": (gfimu.GyroNoise, {"arw": 1e-3, "bias": 0.0, "bias_sd": 0.0, "range": math.inf}),
    "GyroNoise.from_datasheet": (
        gfimu.GyroNoise.from_datasheet,
        {"arw_deg_sqrt_h": 0.1, "bias_deg_h": 1.0, "bias_fixed": False, "range_deg_s": 100.0},
    ),
    "GyroNoise.white_sd": (gfimu.GyroNoise(arw=1e-3).white_sd, {"fs": 100.0}),
    "set_memory_limit": (lambda **kw: _restoring_limit(gfimu.set_memory_limit, **kw), {"limit": 2**30}),
    "design.optimize": (
        design.optimize,
        {
            "n_accel": 6,
            "l": 0.1,
            "objective": "gdop",
            "constraint": "sphere",
            "gyro_axes": "",
            "include_origin_triad": True,
            "require": "full_rank",
            "seed": 0,
            "budget": 64,
            "starts": 2,
            "omega": None,
            "accel_sd": 1.0,
            "gyro_sd": None,
            "fs": 1000.0,
        },
    ),
    "design.score": (
        design.score,
        {
            "positions": LAY.positions[None],
            "directions": LAY.directions[None],
            "objective": "gdop",
            "gyro_axes": "",
            "require": "full_rank",
            "omega": None,
            "accel_sd": 1.0,
            "gyro_sd": None,
            "fs": 1000.0,
        },
    ),
    "design.objective_value": (design.objective_value, {"layout": LAY, "objective": "gdop"}),
    "design.rule_based": (
        design.rule_based,
        {"n_accel": 6, "l": 0.1, "seed": 0, "gyro_axes": "", "include_origin_triad": True},
    ),
    "design.random_sweep": (
        design.random_sweep,
        {
            "n_accel": 6,
            "l": 0.1,
            "constraint": "sphere",
            "n_layouts": 10,
            "include_origin_triad": True,
            "gyro_axes": "",
            "seed": 0,
            "executor": "serial",
            "workers": None,
            "address": None,
            "progress": False,
            "chunk_size": 5,
        },
    ),
    "design.tolerance": (
        design.tolerance,
        {
            "layout": LAY,
            "position_sd": 1e-3,
            "direction_sd": 1e-3,
            "n_samples": 10,
            "gyro_axes": None,
            "seed": 0,
            "executor": "serial",
            "workers": None,
            "address": None,
            "progress": False,
            "chunk_size": 5,
        },
    ),
    "design.sweep": (
        design.sweep,
        {
            "layout": "son2026_fig6",
            "grid": {"l": [0.05, 0.1]},
            "gyro_axes": None,
            "executor": "serial",
            "workers": None,
            "address": None,
            "progress": False,
            "chunk_size": 1,
        },
    ),
    "nav.strapdown": (
        nav.strapdown,
        {
            "t": NAV_T,
            "omega": np.zeros((NAV_N, 3)),
            "f": np.zeros((NAV_N, 3)),
            "q0": (1.0, 0.0, 0.0, 0.0),
            "v0": (0.0, 0.0, 0.0),
            "p0": (0.0, 0.0, 0.0),
            "gravity": (0.0, 0.0, 9.8),
        },
    ),
    "nav.attitude_error": (
        nav.attitude_error,
        {"q": np.tile([1.0, 0.0, 0.0, 0.0], (3, 1)), "q_ref": np.tile([0.0, 1.0, 0.0, 0.0], (3, 1))},
    ),
    "trajectories.stationary": (trajectories.stationary, {"f": (0.0, 0.0, -9.8)}),
    "trajectories.spin": (trajectories.spin, {"rate": 10.0, "axis": (0.0, 0.0, 1.0), "f": (0.0, 0.0, -9.8)}),
    "trajectories.coning": (trajectories.coning, {"rate": 6.0, "half_angle": 0.1, "gravity": 9.8}),
    "trajectories.sinusoidal": (
        trajectories.sinusoidal,
        {
            "amplitude": (0.3, 0.2, 0.1),
            "frequency_hz": (0.7, 0.5, 0.3),
            "phase": (0.0, 0.0, 0.0),
            "rate": (0.0, 0.0, 0.0),
            "offset": (0.0, 0.0, 0.0),
            "f_body": (0.0, 0.0, 0.0),
            "gravity": 9.8,
        },
    ),
    "trajectories.projectile": (
        trajectories.projectile,
        {
            "roll_rate_hz": 20.0,
            "pitch_yaw_hz": 1.0,
            "pitch_yaw_amplitude": 0.05,
            "f": (-20.0, 0.0, 0.0),
            "gravity": 0.0,
        },
    ),
    "trajectories.from_arrays": (
        trajectories.from_arrays,
        {
            "t": NAV_T,
            "omega": np.zeros((NAV_N, 3)),
            "omega_dot": np.zeros((NAV_N, 3)),
            "f": np.zeros((NAV_N, 3)),
        },
    ),
    "Trajectory.evaluate": (trajectories.coning().evaluate, {"t": [0.0, 0.1]}),
    "presets.get": (presets.get, {"name": "tan2001", "l": 0.5}),
    "presets.info": (presets.info, {"name": "tan2001"}),
    "Simulation.errors": (SIM.errors, {"estimate": np.zeros(SIM.truth.shape)}),
    "Indices.dop": (gfimu.indices(LAY).dop, {"group": "wdot"}),
}


def _restoring_limit(fn: Call, **kw: object) -> object:
    before = gfimu.memory_limit()
    try:
        return fn(**kw)
    finally:
        gfimu.set_memory_limit(before)


#: Arguments whose message names them as the user sees them otherwise: the file or text being
#: read, the gyro data as a whole, the rate of a bound.
ALIASES: dict[tuple[str, str], tuple[str, ...]] = {
    ("Layout.from_dict", "data"): ("layout",),
    ("Layout.from_json", "text"): ("JSON",),
    ("Layout.from_toml", "text"): ("TOML",),
    ("crb", "omega"): ("rate",),
    ("estimate_ls", "gyro_dot"): ("gyro",),
    ("integrate_differential", "gyro_dot"): ("gyro",),
    ("recover_omega_algebraic", "gyro_dot"): ("gyro",),
}

#: A wrong type of argument that is not a number or an array (a layout, a trajectory, a
#: callable): any exception type a wrong object raises must still be GfimuError or TypeError.
_LONG_DIGITS = re.compile(r"\d{20,}")


@pytest.fixture(autouse=True)
def _small_memory_limit():
    """Valid-but-huge counts are refused by the memory limit instead of running for hours."""
    before = gfimu.memory_limit()
    gfimu.set_memory_limit(256 * 2**20)
    yield
    gfimu.set_memory_limit(before)


def _params() -> list[Any]:
    out = []
    for case, (_, kwargs) in CASES.items():
        for arg in kwargs:
            for bad in BAD:
                out.append(pytest.param(case, arg, bad, id=f"{case}-{arg}-{bad}"))
    return out


def _check_message(exc: BaseException, case: str, arg: str | None) -> None:
    msg = str(exc)
    assert not _LONG_DIGITS.search(msg), f"{case}({arg}=...): a number not in %g form: {msg}"
    assert len(msg) < 2000, f"{case}({arg}=...): message of {len(msg)} characters"
    if arg is not None and isinstance(exc, gfimu.GfimuError):
        names = (arg, *ALIASES.get((case, arg), ()))
        assert any(n in msg for n in names), f"{case}({arg}=...): the message does not name {arg}: {msg}"


@pytest.mark.parametrize(("case", "arg", "bad"), _params())
def test_bad_values_raise_only_gfimu_error_or_type_error(case: str, arg: str, bad: str) -> None:
    fn, kwargs = CASES[case]
    call = dict(kwargs)
    call[arg] = BAD[bad]
    try:
        fn(**call)
    except (gfimu.GfimuError, TypeError) as exc:
        _check_message(exc, case, arg)
    except BaseException as exc:  # the point of the test
        pytest.fail(f"{case}({arg}={bad}) raised {type(exc).__name__}: {exc}")


@pytest.mark.parametrize("case", list(CASES))
def test_the_valid_baseline_works(case: str) -> None:
    fn, kwargs = CASES[case]
    fn(**kwargs)


def test_an_internal_panic_becomes_gfimu_error() -> None:
    with pytest.raises(gfimu.GfimuError, match=r"internal error .*deliberate"):
        gfimu._core._internal_panic("a deliberate panic")


@given(
    case=st.sampled_from(sorted(CASES)),
    data=st.data(),
)
def test_random_combinations_of_bad_values(case: str, data: st.DataObject) -> None:
    fn, kwargs = CASES[case]
    call = dict(kwargs)
    for arg in data.draw(st.sets(st.sampled_from(sorted(kwargs)), min_size=1, max_size=3)):
        call[arg] = BAD[data.draw(st.sampled_from(sorted(BAD)))]
    try:
        fn(**call)
    except (gfimu.GfimuError, TypeError) as exc:
        _check_message(exc, case, None)


# -- inputs whose results would be non-finite ------------------------------------------------------


def test_a_quantisation_step_below_the_resolution_leaves_outputs_finite_and_exact() -> None:
    exact = gfimu.simulate(LAY, trajectories.coning(), 100.0, 0.2)
    for q in (5e-324, 1e-310, 1e-300):
        sim = gfimu.simulate(LAY, trajectories.coning(), 100.0, 0.2, noise=gfimu.AccelNoise(quantization=q))
        assert np.all(np.isfinite(sim.y)), q
        np.testing.assert_array_equal(sim.y, exact.y)


def test_least_squares_weights_at_the_ends_of_the_floats() -> None:
    x = gfimu.estimate_ls(EDWAN, Y)
    for sigma in (1e308, 5e-324, [1e308] * 6 + [1e-300] * 6):
        est = gfimu.estimate_ls(EDWAN, Y, weight_sd=sigma)
        assert np.all(np.isfinite(est)), sigma
    np.testing.assert_allclose(gfimu.estimate_ls(EDWAN, Y, weight_sd=1e308), x, rtol=1e-12, atol=1e-12)


def test_strapdown_normalises_a_huge_initial_quaternion() -> None:
    out = nav.strapdown(NAV_T, np.zeros((NAV_N, 3)), np.zeros((NAV_N, 3)), q0=[1.0, 0.0, 1e308, 0.0])
    np.testing.assert_allclose(out.q, np.tile([0.0, 0.0, 1.0, 0.0], (NAV_N, 1)), atol=1e-15)
    assert np.all(np.isfinite(out.v)) and np.all(np.isfinite(out.p))


@pytest.mark.parametrize(
    ("fn", "kwargs", "argument"),
    [
        (gfimu.crb, {"layout": LAY, "omega": [1.0, 2.0, 3.0], "accel_sd": 1e300}, "accel_sd"),
        (
            gfimu.estimate_ml,
            {"layout": EDWAN, "y": Y[:2], "omega_prior": W[:2], "accel_sd": 1e-300},
            "accel_sd",
        ),
        (gfimu.AccelNoise.from_datasheet, {"range_g": 0.0}, "range_g"),
        (gfimu.GyroNoise.from_datasheet, {"range_deg_s": 5e-324}, "range_deg_s"),
        (gfimu.AccelNoise.from_datasheet, {"bias_instability_tau_s": -1.0}, "bias_instability_tau_s"),
        (trajectories.projectile, {"roll_rate_hz": 1e308}, "roll_rate_hz"),
        (
            design.tolerance,
            {"layout": LAY, "position_sd": 1e300, "direction_sd": 0.0, "executor": "serial"},
            "position_sd",
        ),
        (
            design.tolerance,
            {"layout": LAY, "position_sd": 0.0, "direction_sd": 1e308, "executor": "serial"},
            "direction_sd",
        ),
        (LAY.scaled, {"factor": 1e300}, "factor"),
        (presets.get, {"name": "tan2001", "l": 1e300}, "l"),
    ],
)
def test_values_that_would_give_non_finite_results_are_refused_by_name(fn, kwargs, argument) -> None:
    with pytest.raises(gfimu.GfimuError, match=argument):
        fn(**kwargs)


def test_messages_name_the_argument_as_passed() -> None:
    ekf = _ekf()
    with pytest.raises(gfimu.GfimuError, match=r"^covariance must be"):
        ekf.set_state([1.0, 2.0, 3.0], -np.eye(3))
    with pytest.raises(gfimu.GfimuError, match=r"^range_g must be positive"):
        gfimu.AccelNoise.from_datasheet(range_g=0)
    with pytest.raises(
        gfimu.GfimuError, match=r"^seed must be an integer in \[0, 2\*\*64\), got 1\.18059e\+21$"
    ):
        gfimu.simulate(LAY, trajectories.coning(), 100.0, 0.1, seed=2**70)
    with pytest.raises(gfimu.GfimuError, match=r"l must be positive and at most 5e8 \(m\), got 1e\+300"):
        design.optimize(6, 1e300)


# -- malformed files -------------------------------------------------------------------------------


def _deep_json(depth: int) -> str:
    return '{"sensors": ' + "[" * depth + "]" * depth + "}"


LAYOUT_FILES: dict[str, tuple[str, bytes]] = {
    "deep_json": (".json", _deep_json(100_000).encode()),
    "huge_int_json": (
        ".json",
        b'{"sensors": [{"position": [1' + b"0" * 5000 + b', 0, 0], "direction": [1, 0, 0]}]}',
    ),
    "int_overflow_json": (
        ".json",
        b'{"sensors": [{"position": [1' + b"0" * 400 + b', 0, 0], "direction": [1, 0, 0]}]}',
    ),
    "float_overflow_json": (".json", b'{"sensors": [{"position": [1e400, 0, 0], "direction": [1, 0, 0]}]}'),
    "nan_json": (".json", b'{"sensors": [{"position": [NaN, 0, 0], "direction": [1, 0, 0]}]}'),
    "not_utf8": (".json", b"\xff\xfe{\x00"),
    "empty": (".toml", b""),
    "binary_toml": (".toml", bytes(range(256))),
    "deep_toml": (".toml", b"sensors = " + b"[" * 100_000 + b"]" * 100_000),
    "huge_int_toml": (
        ".toml",
        b"[[sensors]]\nposition = [1" + b"0" * 5000 + b", 0, 0]\ndirection = [1, 0, 0]\n",
    ),
    "wrong_types_toml": (".toml", b'length_unit = 3\n[[sensors]]\nposition = "x"\ndirection = [1, 0, 0]\n'),
    "list_top_json": (".json", b"[1, 2, 3]"),
    "string_unit_json": (".json", b'{"length_unit": ["m"], "sensors": []}'),
    "bad_version_json": (".json", b'{"version": {"a": 1}, "sensors": []}'),
    "zero_direction_json": (".json", b'{"sensors": [{"position": [0, 0, 0], "direction": [0, 0, 0]}]}'),
    "directory": (".json", b""),
}


@pytest.mark.parametrize("case", list(LAYOUT_FILES))
def test_malformed_layout_files_raise_gfimu_error(tmp_path, case: str) -> None:
    suffix, content = LAYOUT_FILES[case]
    path = tmp_path / f"{case}{suffix}"
    if case == "directory":
        path.mkdir()
    else:
        path.write_bytes(content)
    with pytest.raises(gfimu.GfimuError) as info:
        gfimu.Layout.from_file(path)
    _check_message(info.value, "Layout.from_file", None)


def _simulation_files(tmp_path) -> dict[str, object]:
    import io
    import json
    import zipfile

    good = tmp_path / "good.npz"
    SIM.to_file(good)
    raw = good.read_bytes()
    with np.load(good) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))

    def npz(**changes: object) -> bytes:
        buf = io.BytesIO()
        a = dict(arrays)
        m = dict(meta)
        for k, v in changes.items():
            if k.startswith("meta_"):
                m[k[5:]] = v
            elif v is None:
                a.pop(k)
            else:
                a[k] = v
        a["meta"] = np.array(json.dumps(m))
        np.savez(buf, **a)
        return buf.getvalue()

    def zipped(**members: bytes) -> bytes:
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as z:
            for k, v in members.items():
                z.writestr(k, v)
        return buf.getvalue()

    csv_good = tmp_path / "good.csv"
    SIM.to_file(csv_good)
    csv_text = csv_good.read_text()
    header, rest = csv_text.split("\n", 1)
    return {
        "garbage.npz": b"not a zip file at all",
        "empty.npz": b"",
        "truncated.npz": raw[: len(raw) // 2],
        "no_meta.npz": zipped(**{"t.npy": b"junk"}),
        "bad_member.npz": zipped(**{"meta.npy": b"\x93NUMPY junk"}),
        "pickled.npz": zipped(**{"meta.npy": np.lib.format.magic(1, 0) + b"junk"}),
        "negative_fs.npz": npz(meta_fs=-5.0),
        "nan_fs.npz": npz(meta_fs=float("nan")),
        "string_fs.npz": npz(meta_fs="fast"),
        "huge_seed.npz": npz(meta_seed=2**70),
        "wrong_format.npz": npz(meta_format="other"),
        "bad_layout.npz": npz(meta_layout={"sensors": "x"}),
        "bad_gyro_axes.npz": npz(meta_gyro_axes="w"),
        "short_y.npz": npz(y=np.zeros((3, 2))),
        "missing_t.npz": npz(t=None),
        "string_array.npz": npz(t=np.array(["a", "b"])),
        "no_format.npz": npz(meta_format=None),
        "garbage.csv": b"# {not json\n1,2,3\n",
        "no_header.csv": b"1,2,3\n",
        "not_utf8.csv": b"# {\xff\xfe}\n",
        "short_rows.csv": (header + "\n1,2,3\n").encode(),
        "text_rows.csv": (header + "\n" + "a," * 40 + "\n").encode(),
        "negative_fs.csv": (header.replace('"fs": 200.0', '"fs": -5.0') + "\n" + rest).encode(),
        "list_meta.csv": b"# [1, 2]\n1,2\n",
        "wrong_suffix.txt": b"",
    }


def test_malformed_simulation_files_raise_gfimu_error(tmp_path) -> None:
    files = _simulation_files(tmp_path)
    for name, content in files.items():
        path = tmp_path / name
        path.write_bytes(content)  # type: ignore[arg-type]
        with pytest.raises(gfimu.GfimuError) as info:
            gfimu.Simulation.from_file(path)
        _check_message(info.value, "Simulation.from_file", None)
    for missing in ("nothing.npz", "nothing.csv"):
        with pytest.raises(gfimu.GfimuError, match="cannot read"):
            gfimu.Simulation.from_file(tmp_path / missing)


def test_a_simulation_file_round_trips(tmp_path) -> None:
    for suffix in (".npz", ".csv"):
        path = tmp_path / f"sim{suffix}"
        SIM.to_file(path)
        back = gfimu.Simulation.from_file(path)
        np.testing.assert_array_equal(back.y, SIM.y)
        assert back.fs == SIM.fs and back.seed == SIM.seed and back.layout == SIM.layout


def test_huge_numbers_inside_arguments_are_abbreviated_in_messages() -> None:
    from gfimu._arrays import shown

    assert shown([(0, 10**300)]) == "[(0, 1e+300)]"
    assert shown((10**30,)) == "(1e+30,)"
    assert shown([[[[1]]]]) == "[[[[...]]]]"
    assert shown(list(range(100))) == "[0, 1, 2, 3, 4, 5, ...]"
    lay = gfimu.io.mimu4444_layout()
    rec = gfimu.io.ArrayRecording(t=np.arange(5.0), accel=np.zeros((5, 24)), layout=lay)
    for call in (
        lambda: gfimu.calibration.static_intervals(rec, window=(0, 10**300)),  # type: ignore[arg-type]
        lambda: gfimu.calibration.dynamic_phase(rec, [(0, 10**300)]),
        lambda: gfimu.calibration.dynamic_phase(rec, [(10**300, 10**301)]),
        lambda: rec.select(10**300),
        lambda: gfimu.io.write_mimu4444_packet(10**300, 0, np.zeros((8, 6))),
    ):
        with pytest.raises(gfimu.GfimuError) as info:
            call()
        assert not _LONG_DIGITS.search(str(info.value)), info.value
