"""The corrected math of docs/theory.md, checked numerically (NOTES.md: verify, do not take on trust)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from offboard.control.thrust_attitude import force_to_attitude, thrust_and_attitude
from offboard.control.thrust_model import ThrustModel
from offboard.config import ConfigError
from offboard.math.projection import projected_step
from offboard.math.rotations import (quat_conj, quat_from_axis_angle, quat_from_yaw, quat_mul, quat_normalize,
                                     rot_bi, skew)

E3 = np.array([0.0, 0.0, 1.0])
unit = st.floats(-1.0, 1.0, allow_nan=False)
quats = st.tuples(unit, unit, unit, unit).filter(lambda v: np.linalg.norm(v) > 0.1).map(
    lambda v: np.array(v) / np.linalg.norm(v))


def smooth_quat(t, a, f):
    """A smooth attitude history: rotation about a moving axis."""
    axis = np.array([math.sin(f[0] * t + a[0]), math.cos(f[1] * t + a[1]), 0.5 + 0.3 * math.sin(f[2] * t)])
    return quat_from_axis_angle(axis, a[2] + 0.8 * math.sin(f[0] * t))


def body_rate(qfun, t, h=1e-6):
    """Body angular velocity of a quaternion history: [Omega; 0] = 2 Q* (x) Q_dot."""
    qd = (qfun(t + h) - qfun(t - h)) / (2 * h)
    return 2.0 * quat_mul(quat_conj(qfun(t)), qd)[:3]


@given(st.lists(st.floats(-2, 2), min_size=3, max_size=3), st.lists(st.floats(0.2, 3), min_size=3, max_size=3),
       st.lists(st.floats(-2, 2), min_size=3, max_size=3), st.lists(st.floats(0.2, 3), min_size=3, max_size=3),
       st.floats(0, 5))
@settings(max_examples=60)
def test_error_kinematics_by_finite_differences(a1, f1, a2, f2, t):
    """With Q~ = Q_d^-1 (x) Q and Omega~ = Omega - R(Q~)^T Omega_d (NOTES.md):
    q~_dot = 0.5 (eta~ I + S(q~)) Omega~ and eta~_dot = -0.5 q~^T Omega~."""
    Q = lambda s: smooth_quat(s, a1, f1)
    Qd = lambda s: smooth_quat(s, a2, f2)
    qe = lambda s: quat_mul(quat_conj(Qd(s)), Q(s))
    w, wd = body_rate(Q, t), body_rate(Qd, t)
    e = qe(t)
    we = w - rot_bi(e).T @ wd
    h = 1e-6
    fd = (qe(t + h) - qe(t - h)) / (2 * h)
    A = e[3] * np.eye(3) + skew(e[:3])
    np.testing.assert_allclose(fd[:3], 0.5 * A @ we, atol=1e-6)
    np.testing.assert_allclose(fd[3], -0.5 * e[:3] @ we, atol=1e-6)


def test_printed_error_quaternion_order_is_wrong_in_hamilton_form():
    """The paper's Q (x) Q_d^-1 (Hamilton) does not obey the body-frame error kinematics: the misprint is real."""
    a1, f1, a2, f2, t = [0.3, -1, 0.5], [1, 2, 0.5], [1, 0.2, -0.4], [0.7, 1.3, 2], 0.9
    Q = lambda s: smooth_quat(s, a1, f1)
    Qd = lambda s: smooth_quat(s, a2, f2)
    qe = lambda s: quat_mul(Q(s), quat_conj(Qd(s)))
    w, wd = body_rate(Q, t), body_rate(Qd, t)
    e = qe(t)
    we = w - rot_bi(e).T @ wd
    h = 1e-6
    fd = (qe(t + h) - qe(t - h)) / (2 * h)
    A = e[3] * np.eye(3) + skew(e[:3])
    assert np.max(np.abs(fd[:3] - 0.5 * A @ we)) > 1e-2


@given(quats, quats)
def test_pi_identity(q, qd):
    """(R(Q) - R(Q_d)) e3 = Pi q~ with Pi = -2 R(Q_d)(eta~ I + S(q~)) S(e3), Q~ = Q_d^-1 (x) Q, either sign."""
    qe = quat_mul(quat_conj(qd), q)
    for e in (qe, -qe):
        Pi = -2.0 * rot_bi(qd) @ (e[3] * np.eye(3) + skew(e[:3])) @ skew(E3)
        np.testing.assert_allclose((rot_bi(q) - rot_bi(qd)) @ E3, Pi @ e[:3], atol=1e-12)


def test_printed_pi_fails_the_identity():
    q = quat_normalize(np.array([0.2, -0.1, 0.3, 0.9]))
    qd = quat_normalize(np.array([-0.1, 0.25, 0.05, 0.95]))
    qe = quat_mul(quat_conj(qd), q)
    Pi_printed = 2.0 * rot_bi(qe).T @ skew(E3)
    lhs = (rot_bi(q) - rot_bi(qd)) @ E3
    assert np.linalg.norm(lhs - Pi_printed @ qe[:3]) > 1e-2


forces = st.tuples(st.floats(-30, 30), st.floats(-30, 30), st.floats(1, 60)).map(np.array)


@given(forces, st.floats(-math.pi, math.pi))
def test_force_to_thrust_attitude_round_trip_with_yaw(F, yaw):
    T, q, tilt_sat, thr_sat = thrust_and_attitude(F, yaw)
    assert not thr_sat
    if not tilt_sat:
        np.testing.assert_allclose(T * rot_bi(q) @ E3, F, atol=1e-9)
    # the yaw is exactly psi in the sense of eq. T1: Q_z(psi)^-1 (x) Q_d is a pure tilt (no z component)
    tilt = quat_mul(quat_conj(quat_from_yaw(yaw)), q)
    assert abs(tilt[2]) < 1e-12


@given(forces)
def test_zero_yaw_is_the_printed_formula(F):
    T, q, tilt_sat, _ = thrust_and_attitude(F, 0.0, tilt_max=math.radians(89.9))
    if tilt_sat:
        return
    eta = math.sqrt(0.5 + F[2] / (2 * T))
    printed = np.array([-F[1] / (2 * T * eta), F[0] / (2 * T * eta), 0.0, eta])
    np.testing.assert_allclose(T, np.linalg.norm(F), rtol=1e-12)
    np.testing.assert_allclose(q, printed, atol=1e-12)


def test_limits_tilt_inverted_and_zero_force():
    tilt_max = math.radians(40)
    T, q, tilt_sat, _ = thrust_and_attitude([30.0, 0.0, 10.0], 0.0, tilt_max=tilt_max)
    axis = rot_bi(q) @ E3
    assert tilt_sat and math.degrees(math.acos(axis[2])) == pytest.approx(40, abs=1e-9)
    assert T == pytest.approx(math.hypot(10 * math.tan(tilt_max), 10))  # vertical component kept
    # F3 <= 0 (would need thrust pointing down): level-ish attitude within the tilt limit, never inverted
    T, q, tilt_sat, _ = thrust_and_attitude([5.0, 0.0, -20.0], 0.0, tilt_max=tilt_max, t_min=1.0)
    assert tilt_sat and (rot_bi(q) @ E3)[2] >= math.cos(tilt_max) - 1e-12 and T >= 1.0
    # |F| -> 0: defined (level, minimum thrust), no NaN
    T, q, tilt_sat, thr_sat = thrust_and_attitude([0.0, 0.0, 0.0], 0.3, t_min=0.5)
    assert np.all(np.isfinite(q)) and T == 0.5 and thr_sat
    # thrust clamp keeps the direction
    T, q, _, thr_sat = thrust_and_attitude([3.0, 4.0, 40.0], 0.0, t_max=20.0)
    assert thr_sat and T == 20.0
    np.testing.assert_allclose(rot_bi(q) @ E3, np.array([3, 4, 40]) / np.linalg.norm([3, 4, 40]), atol=1e-12)


def _force_history(t):
    F = np.array([3 * math.sin(t), -2 * math.cos(2 * t), 30 + math.sin(3 * t)])
    Fd = np.array([3 * math.cos(t), 4 * math.sin(2 * t), 3 * math.cos(3 * t)])
    Fdd = np.array([-3 * math.sin(t), 8 * math.cos(2 * t), -9 * math.sin(3 * t)])
    return np.array([F, Fd, Fdd])


@pytest.mark.parametrize("tilt_deg", [80.0, 5.0])  # 5 deg: the limiter is active, derivatives go through it
@given(t=st.floats(0, 6))
@settings(max_examples=40)
def test_omega_d_and_its_derivative_by_finite_differences(tilt_deg, t):
    def run(s):
        return force_to_attitude(_force_history(s), np.array([0.4 * s, 0.4, 0.0]), math.radians(tilt_deg), 0.0, 1e9)

    T, q, w, dw, _, _, _ = run(t)
    h = 1e-6
    _, qp, wp, _, _, sp, _ = run(t + h)
    _, qm, wm, _, _, sm, _ = run(t - h)
    if sp != sm:
        return  # the limiter switched inside the stencil
    qdot = (qp - qm) / (2 * h)
    np.testing.assert_allclose(w, 2 * quat_mul(quat_conj(q), qdot)[:3], atol=1e-6)
    np.testing.assert_allclose(dw, (wp - wm) / (2 * h), atol=1e-5)
    Tp, Tm = run(t + h)[0], run(t - h)[0]
    assert T[1] == pytest.approx((Tp[0] - Tm[0]) / (2 * h), abs=1e-5)


@given(st.floats(1.0, 5.0), st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=1),
       st.floats(1e-4, 1.0))
def test_projection_keeps_the_mass_estimate_in_bounds(m0, rate, dt):
    lo, hi = np.array([2.0]), np.array([5.0])
    m = projected_step(np.array([m0]), np.array(rate), dt, lo, hi)
    assert lo[0] <= m[0] <= hi[0]


@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=3, max_size=3),
       st.lists(st.floats(0.02, 0.08), min_size=3, max_size=3))
def test_projection_keeps_inertia_in_bounds_for_any_input(rate, start):
    lo, hi = np.full(3, 0.02), np.full(3, 0.08)
    theta = np.array(start)
    for _ in range(3):
        theta = projected_step(theta, np.array(rate), 0.01, lo, hi)
        assert np.all(theta >= lo) and np.all(theta <= hi) and np.all(np.isfinite(theta))


def test_projection_stops_only_outward_motion():
    lo, hi = np.array([2.0]), np.array([5.0])
    assert projected_step(np.array([5.0]), np.array([1.0]), 0.1, lo, hi)[0] == 5.0
    assert projected_step(np.array([5.0]), np.array([-1.0]), 0.1, lo, hi)[0] == pytest.approx(4.9)
    assert projected_step(np.array([2.0]), np.array([-1.0]), 0.1, lo, hi)[0] == 2.0


@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_thrust_model_round_trip(u, a):
    tm = ThrustModel(100.0, a)
    assert tm.to_normalized(tm.to_newtons(u)) == pytest.approx(u, abs=1e-9)


def test_thrust_model_hover_calibration_and_bad_input():
    tm = ThrustModel.from_hover(0.4, 3.0, 9.8, curve_factor=0.3)
    assert tm.to_newtons(0.4) == pytest.approx(3.0 * 9.8)
    assert tm.to_normalized(float("nan")) == 0.0
    assert tm.to_normalized(1e6) == 1.0 and tm.to_normalized(-5) == 0.0
    with pytest.raises(ConfigError, match="hover_throttle"):
        ThrustModel.from_hover(1.2, 3.0)
    with pytest.raises(ConfigError, match="curve_factor"):
        ThrustModel(10.0, 1.5)
