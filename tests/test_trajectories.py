"""Trajectories: exact rates, angular accelerations and specific forces, checked from first principles.

The references are written here without the Rust formulas: angular rates from finite differences
of the attitude (``[w x] = C^T dC/dt``), angular accelerations from finite differences of the rate,
and specific forces as the gravity reaction ``C^T (0, 0, -g)`` rotated into the body.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import gfimu
from gfimu import trajectories as tr

G = 9.80665


def skew_inv(m: np.ndarray) -> np.ndarray:
    return np.array([m[2, 1], m[0, 2], m[1, 0]])


def rot(axis: int, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    if axis == 0:
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == 1:
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def quat_dcm(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def body_rate(dcm, t: float, h: float = 1e-6) -> np.ndarray:
    """w from dC_nb/dt = C_nb [w x], by central differences of the attitude."""
    dc = (dcm(t + h) - dcm(t - h)) / (2 * h)
    return skew_inv(dcm(t).T @ dc)


def coning_dcm(rate: float, beta: float):
    return lambda t: quat_dcm(
        np.array(
            [
                math.cos(beta / 2),
                math.sin(beta / 2) * math.cos(rate * t),
                math.sin(beta / 2) * math.sin(rate * t),
                0,
            ]
        )
    )


def euler_dcm(traj: tr.Sinusoidal):
    def angle(i: int, t: float) -> float:
        return (
            traj.offset[i]
            + traj.rate[i] * t
            + traj.amplitude[i] * math.sin(2 * math.pi * traj.frequency_hz[i] * t + traj.phase[i])
        )

    return lambda t: rot(2, angle(2, t)) @ rot(1, angle(1, t)) @ rot(0, angle(0, t))


TIMES = np.array([0.0, 0.13, 0.77, 2.5, 9.9])


def check_against_attitude(
    traj: tr.Trajectory, dcm, f_body: np.ndarray | None = None, gravity: float = G
) -> None:
    f_body = np.zeros(3) if f_body is None else f_body
    m = traj.evaluate(TIMES)
    for i, t in enumerate(TIMES):
        np.testing.assert_allclose(m.omega[i], body_rate(dcm, t), atol=1e-7 * (1 + np.abs(m.omega[i]).max()))
        want_f = f_body + dcm(t).T @ np.array([0.0, 0.0, -gravity])
        np.testing.assert_allclose(m.f[i], want_f, atol=1e-12 * (1 + gravity + np.abs(f_body).max()))
    check_omega_dot(traj)


def check_omega_dot(traj: tr.Trajectory, h: float = 1e-5) -> None:
    m = traj.evaluate(TIMES)
    a, b = traj.evaluate(TIMES + h), traj.evaluate(TIMES - h)
    fd = (a.omega - b.omega) / (2 * h)
    scale = 1 + np.abs(m.omega_dot).max() + np.abs(m.omega).max() ** 2
    np.testing.assert_allclose(m.omega_dot, fd, atol=2e-6 * scale)


def test_stationary_default_is_level_with_z_down() -> None:
    m = tr.stationary().evaluate([0.0, 5.0])
    np.testing.assert_array_equal(m.f, [[0, 0, -G], [0, 0, -G]])
    np.testing.assert_array_equal(m.omega, 0.0)
    np.testing.assert_array_equal(m.omega_dot, 0.0)


def test_spin_rotates_the_gravity_reaction_about_the_axis() -> None:
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    traj = tr.spin(7.0, [1.0, 2.0, -0.5], f=(0.3, 0.0, -G))
    m = traj.evaluate(TIMES)
    np.testing.assert_allclose(m.omega, np.tile(7.0 * axis, (len(TIMES), 1)), rtol=1e-15)
    np.testing.assert_array_equal(m.omega_dot, 0.0)
    f0 = np.array([0.3, 0.0, -G])
    for i, t in enumerate(TIMES):
        # A nav-fixed vector seen from a body rotating at w: rotated by -|w| t about the axis.
        a = -7.0 * t
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        r = np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * k @ k
        np.testing.assert_allclose(m.f[i], r @ f0, atol=1e-12)


def test_spin_default_axis_keeps_gravity_on_z() -> None:
    m = tr.spin().evaluate(TIMES)
    np.testing.assert_allclose(m.f, np.tile([0, 0, -G], (len(TIMES), 1)), atol=1e-12)
    np.testing.assert_allclose(m.omega[:, 2], 10.0)


def test_coning_matches_its_quaternion() -> None:
    traj = tr.coning()  # defaults: one cone per second, 0.1 rad
    assert traj.rate == pytest.approx(2 * math.pi) and traj.half_angle == 0.1
    check_against_attitude(traj, coning_dcm(2 * math.pi, 0.1))


@given(
    rate=st.floats(-20, 20).filter(lambda r: abs(r) > 1e-3),
    beta=st.floats(-1.5, 1.5),
    g=st.floats(0, 30),
)
def test_coning_matches_its_quaternion_for_any_parameters(rate: float, beta: float, g: float) -> None:
    check_against_attitude(tr.coning(rate, beta, gravity=g), coning_dcm(rate, beta), gravity=g)


def test_sinusoidal_matches_its_euler_angles() -> None:
    traj = tr.sinusoidal(
        amplitude=(0.3, 0.4, 0.2),
        frequency_hz=(0.7, 1.1, 0.3),
        phase=(0.1, 1.0, -0.4),
        rate=(0.5, -0.2, 0.1),
        offset=(0.2, -0.3, 1.0),
        f_body=(1.0, -2.0, 0.5),
    )
    check_against_attitude(traj, euler_dcm(traj), f_body=np.array([1.0, -2.0, 0.5]))


def test_projectile_spins_fast_about_x_with_slow_coning_of_the_nose() -> None:
    traj = tr.projectile()
    t = np.linspace(0.0, 2.0, 4001)
    m = traj.evaluate(t)
    # Roll rate 20 rev/s about body x; the nose (body x in the nav frame) circles at 1 Hz.
    assert np.mean(m.omega[:, 0]) == pytest.approx(2 * math.pi * 20, rel=1e-3)
    dcm = euler_dcm(traj)
    nose = np.array([dcm(ti)[:, 0] for ti in t])
    angle = np.degrees(np.arccos(np.clip(nose[:, 0], -1, 1)))
    assert 2.0 < angle.max() < 4.1  # about 0.05 rad off the x axis
    np.testing.assert_allclose(m.f, np.tile([-20.0, 0, 0], (len(t), 1)))  # free flight: drag only
    check_against_attitude(traj, dcm, f_body=np.array([-20.0, 0, 0]), gravity=0.0)


def test_from_arrays_is_exact_at_the_samples_and_linear_between() -> None:
    t = np.array([0.0, 0.5, 1.5])
    w = np.array([[0.0, 0, 0], [1, 2, 3], [3, 2, 1]])
    wd = np.ones((3, 3))
    f = np.tile([0, 0, -G], (3, 1))
    traj = tr.from_arrays(t, w, wd, f)
    np.testing.assert_array_equal(traj.evaluate(t).omega, w)
    np.testing.assert_allclose(traj.evaluate([1.0]).omega[0], [2, 2, 2])
    assert traj.fs is None and traj.start_time == 0.0 and traj.end_time == 1.5
    with pytest.raises(gfimu.GfimuError, match="must lie in"):
        traj.evaluate([2.0])
    u = tr.from_arrays(np.arange(5) * 0.01, np.zeros((5, 3)), np.zeros((5, 3)), np.zeros((5, 3)))
    assert u.fs == pytest.approx(100.0)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (
            (np.arange(3.0), np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((3, 3))),
            "omega must have one row per time",
        ),
        (
            (np.arange(3.0), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((4, 3))),
            "f must have one row per time",
        ),
        ((np.arange(3.0), np.zeros((3, 2)), np.zeros((3, 3)), np.zeros((3, 3))), r"shape \(n, 3\)"),
        ((np.array([0.0, 1.0, 1.0]), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3))), "increase"),
        ((np.array([0.0, np.nan]), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3))), "t is not finite"),
        (
            (np.arange(2.0), np.full((2, 3), np.inf), np.zeros((2, 3)), np.zeros((2, 3))),
            "omega is not finite",
        ),
        ((np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3))), "at least one"),
    ],
)
def test_from_arrays_refuses_bad_arrays(args: tuple, match: str) -> None:
    with pytest.raises(gfimu.GfimuError, match=match):
        tr.from_arrays(*args)


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(gfimu.GfimuError, match="axis"):
        tr.spin(1.0, (0, 0, 0))
    with pytest.raises(gfimu.GfimuError, match="rate"):
        tr.spin(float("nan"))
    with pytest.raises(gfimu.GfimuError, match="gravity"):
        tr.coning(gravity=-1.0)
    with pytest.raises(gfimu.GfimuError, match="f must be 3 numbers"):
        tr.stationary((0, 0))
    with pytest.raises(gfimu.GfimuError, match="pitch_yaw_amplitude"):
        tr.projectile(pitch_yaw_amplitude=-0.1)


def test_variables_are_products_of_omega() -> None:
    m = tr.coning(3.0, 0.4).evaluate(TIMES)
    x = m.variables()
    w = m.omega
    np.testing.assert_array_equal(
        x[:, 3:9],
        np.column_stack(
            [
                w[:, 1] * w[:, 2],
                w[:, 0] * w[:, 2],
                w[:, 0] * w[:, 1],
                w[:, 0] ** 2,
                w[:, 1] ** 2,
                w[:, 2] ** 2,
            ]
        ),
    )
    np.testing.assert_array_equal(x[:, :3], m.omega_dot)
    np.testing.assert_array_equal(x[:, 9:], m.f)
