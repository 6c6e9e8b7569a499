"""gfimu.nav: strapdown integration against closed-form motions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import gfimu
from gfimu.nav import STANDARD_GRAVITY, attitude_error, strapdown


def _quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def _rotate(q, v):
    qv = np.r_[0.0, v]
    conj = q * np.array([1, -1, -1, -1])
    return _quat_mul(_quat_mul(q, qv), conj)[1:]


@given(
    axis=st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda a: np.linalg.norm(a) > 0.1),
    rate=st.floats(-20, 20),
)
def test_constant_rate_attitude_is_exact(axis, rate):
    u = np.array(axis) / np.linalg.norm(axis)
    t = np.linspace(0.0, 2.0, 201)
    n = len(t)
    q0 = np.array([math.cos(0.3), math.sin(0.3), 0.0, 0.0])
    nav = strapdown(t, np.tile(rate * u, (n, 1)), np.zeros((n, 3)), q0, gravity=(0, 0, 0))
    for k in (0, 57, n - 1):
        half = rate * t[k] / 2
        want = _quat_mul(q0, np.r_[math.cos(half), math.sin(half) * u])
        assert min(np.abs(nav.q[k] - want).max(), np.abs(nav.q[k] + want).max()) < 1e-12


def test_rest_stays_at_rest_in_any_attitude():
    rng = np.random.default_rng(0)
    q0 = rng.normal(size=4)
    q0 /= np.linalg.norm(q0)
    g = np.array([0.0, 0.0, STANDARD_GRAVITY])
    f_body = -_rotate(q0 * np.array([1, -1, -1, -1]), g)  # f = R^T (a - g) = -R^T g
    n = 500
    nav = strapdown(
        np.arange(n) * 0.01, np.zeros((n, 3)), np.tile(f_body, (n, 1)), q0, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0]
    )
    np.testing.assert_allclose(nav.v, np.tile([1.0, 2.0, 3.0], (n, 1)), atol=1e-11)
    np.testing.assert_allclose(
        nav.p[-1], np.array([4.0, 5.0, 6.0]) + np.array([1.0, 2.0, 3.0]) * nav.t[-1], atol=1e-9
    )


def test_rotating_thrust_traces_the_closed_form_circle():
    a, w, dt, n = 2.0, 1.5, 1e-3, 3001
    t = np.arange(n) * dt
    nav = strapdown(t, np.tile([0.0, 0.0, w], (n, 1)), np.tile([a, 0.0, 0.0], (n, 1)), gravity=(0, 0, 0))
    v = np.column_stack([a / w * np.sin(w * t), a / w * (1 - np.cos(w * t)), np.zeros(n)])
    p = np.column_stack([a / w**2 * (1 - np.cos(w * t)), a / w**2 * (w * t - np.sin(w * t)), np.zeros(n)])
    np.testing.assert_allclose(nav.v, v, atol=2e-6)
    np.testing.assert_allclose(nav.p, p, atol=2e-6)
    # Second order: halving dt divides the error by about 4.
    nav2 = strapdown(
        t[::2],
        np.tile([0.0, 0.0, w], (len(t[::2]), 1)),
        np.tile([a, 0.0, 0.0], (len(t[::2]), 1)),
        gravity=(0, 0, 0),
    )
    e1 = np.abs(nav.v[-1] - v[-1]).max()
    e2 = np.abs(nav2.v[-1] - v[-1]).max()
    assert 3.0 < e2 / e1 < 5.0


def test_attitude_error_of_a_rate_error_grows_linearly():
    n = 1001
    t = np.linspace(0.0, 10.0, n)
    w = np.tile([0.0, 0.0, 1.0], (n, 1))
    truth = strapdown(t, w, np.zeros((n, 3)))
    biased = strapdown(t, w + np.array([1e-3, 0.0, 0.0]), np.zeros((n, 3)))
    err = attitude_error(biased.q, truth.q)
    assert err[0] == 0.0
    # A 1 mrad/s error perpendicular to a 1 rad/s spin: the error rotates with the body, so the
    # attitude error oscillates with amplitude 2e-3 rad (not a linear drift).
    assert 1.5e-3 < err.max() < 2.5e-3
    along = strapdown(t, w + np.array([0.0, 0.0, 1e-3]), np.zeros((n, 3)))
    np.testing.assert_allclose(attitude_error(along.q, truth.q), 1e-3 * t, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (dict(t=[0.0, 0.0]), "strictly increasing"),
        (dict(q0=[0.0, 0.0, 0.0, 0.0]), "q0"),
        (dict(q0=[1.0, 0.0, 0.0]), "q0 must have 4"),
        (dict(omega=[[0.0, 0.0, np.nan], [0.0, 0.0, 0.0]]), "omega is not finite"),
        (dict(f=[[0.0, 0.0, 0.0]]), r"f must have shape \(2, 3\)"),
        (dict(gravity=[0.0, np.inf, 0.0]), "gravity is not finite"),
    ],
)
def test_bad_inputs_raise(args, match):
    base = dict(t=[0.0, 1.0], omega=np.zeros((2, 3)), f=np.zeros((2, 3)), q0=[1.0, 0, 0, 0])
    base.update(args)
    gravity = base.pop("gravity", (0.0, 0.0, STANDARD_GRAVITY))
    with pytest.raises(gfimu.GfimuError, match=match):
        strapdown(base["t"], base["omega"], base["f"], base["q0"], gravity=gravity)
    with pytest.raises(gfimu.GfimuError, match="q must have shape"):
        attitude_error(np.zeros(4), np.zeros((1, 4)))


def test_attitude_error_names_its_own_arguments():
    good = np.tile([1.0, 0.0, 0.0, 0.0], (3, 1))
    bad = good.copy()
    bad[2] = 0.0
    with pytest.raises(gfimu.GfimuError, match=r"^q_ref must be a quaternion with non-zero norm"):
        attitude_error(good, bad)
    bad[2] = [np.nan, 0.0, 0.0, 1.0]
    with pytest.raises(gfimu.GfimuError, match=r"^q .*row 2"):
        attitude_error(bad, good)
