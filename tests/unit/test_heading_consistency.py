"""The heading-consistency feed-forward of the attitude loop (offboard/control/heading_consistency.py, A18)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from offboard.control.heading_consistency import ConsistentHeading
from sitl_mock.rotations import (
    quat_from_axis_angle,
    quat_from_yaw,
    quat_mul,
    quat_normalize,
    quat_to_euler,
)

DT = 0.008  # PX4 ODOMETRY at the EKF2 rate
W_BODY = np.array([0.4, -0.3, 0.25])  # [rad/s] a tilted, turning vehicle: every axis moves


def fly(f, drift=0.0, seconds=2.0, every=None):
    """Feed ``f`` the attitude of a body turning at W_BODY (published rate) while the estimate also turns at
    ``drift`` [rad/s] about the world vertical (a heading correction); ``every(k, t, q, w)`` may alter a sample.
    Returns the last output."""
    q = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), 0.2)
    out = None
    for k in range(int(seconds / DT)):
        t = k * DT
        qk, w = q, W_BODY
        if every is not None:
            t, qk, w = every(k, t, qk, w)
        out = f(t, qk, w)
        step = W_BODY * DT
        q = quat_normalize(quat_mul(q, np.array([*(0.5 * step), 1.0])))  # body rate: right-multiply
        q = quat_normalize(quat_mul(quat_from_yaw(drift * DT), q))  # world-vertical drift: left-multiply
    return out


def test_an_estimate_that_turns_with_the_gyro_is_left_alone():
    assert abs(fly(ConsistentHeading(0.1))) < 1e-4


def test_a_heading_drift_is_measured_within_five_time_constants():
    """A level estimate turning 0.2 rad/s with a still gyro: after 5 tau the rate is within 1 % of 0.2 rad/s."""
    g = ConsistentHeading(0.1)
    q0 = quat_from_yaw(0.0)
    for k in range(int(0.5 / DT)):
        r = g(k * DT, quat_mul(quat_from_yaw(0.2 * k * DT), q0), np.zeros(3))
    assert r == pytest.approx(0.2, rel=0.01)


def test_off_gives_zero():
    assert fly(ConsistentHeading(0.0), drift=0.3) == 0.0
    assert not ConsistentHeading(math.inf).on


def test_repeated_states_teach_nothing():
    """A state seen twice (250 Hz loop, 125 Hz estimator) is skipped: the rate is the same as from the samples
    alone."""
    def twice(k, t, q, w):
        return (t - DT if k % 2 else t), q, w

    once = ConsistentHeading(0.1)
    q0 = quat_from_yaw(0.0)
    for k in range(60):
        once(k * DT, quat_mul(quat_from_yaw(0.1 * k * DT), q0), np.zeros(3))
    rep = ConsistentHeading(0.1)
    for k in range(60):
        q = quat_mul(quat_from_yaw(0.1 * k * DT), q0)
        rep(k * DT, q, np.zeros(3))
        rep(k * DT, q, np.zeros(3))
    assert rep.rate == pytest.approx(once.rate, abs=1e-12)


def test_a_yaw_reset_or_a_gap_is_not_learned():
    """A 0.3 rad heading jump in one sample (an estimator yaw reset) and a 1 s gap restart the differences:
    the rate stays what the smooth samples gave (zero here)."""
    def reset(k, t, q, w):
        if k >= 100:
            q = quat_mul(quat_from_yaw(0.3), q)
        return t, q, w

    f = ConsistentHeading(0.1)
    assert abs(fly(f, every=reset)) < 1e-4 and f.resets == 1
    g = ConsistentHeading(0.1)
    assert abs(fly(g, every=lambda k, t, q, w: (t + (1.0 if k >= 100 else 0.0), q, w))) < 1e-4 and g.resets == 1


def test_the_rate_is_bounded():
    assert fly(ConsistentHeading(0.1, max_rate_rad_s=0.05), drift=0.5) == pytest.approx(0.05)


def _hover_heading_error(heading_tau_s, drift=0.1, seconds=10.0):
    """Rates output to an ideal rate loop (the published body rate is the command) while the estimate's heading
    turns ``drift`` rad/s beyond it; hover at a constant heading.  Returns the final heading error [rad]."""
    from offboard.control.asmc import ASMC, ASMCGains
    from offboard.control.base import ControllerSetup
    from offboard.state import Reference, VehicleState
    from sitl_mock.rotations import rot_bi

    st = ControllerSetup(output="rates", rate_hz=250.0, nominal_mass_kg=1.0, nominal_inertia_kg_m2=(0.02,) * 3,
                         gravity_m_s2=9.8, mass_bounds_kg=(0.5, 2.0), inertia_bounds_kg_m2=(0.005, 0.1))
    ctl = ASMC(st, ASMCGains(c=1.3, k_s=3.3, k_q=9.4, k_beta=(8.0, 8.0, 2.0), gamma=0.0, gamma_d=0.0,
                             gamma_drag=0.0, heading_tau_s=heading_tau_s))
    p_ref = np.array([0.0, 0.0, -2.0])
    ref = Reference.from_array(np.vstack([p_ref, np.zeros((4, 3))]), 0.3, 0.0, 0.0)
    p, v, q, w = p_ref.copy(), np.zeros(3), quat_from_yaw(0.3), np.zeros(3)
    dt = st.dt
    for k in range(round(seconds / dt)):
        t = k * dt
        cmd = ctl.update(t, VehicleState.make(t=t, p=p, v=v, q=q, w=w), ref)
        w = cmd.rates
        acc = np.array([0.0, 0.0, 9.8]) - cmd.thrust_n * rot_bi(q)[:, 2] / 1.0
        p, v = p + v * dt + 0.5 * acc * dt * dt, v + acc * dt
        q = quat_normalize(quat_mul(q, np.array([*(0.5 * w * dt), 1.0])))
        q = quat_normalize(quat_mul(quat_from_yaw(drift * dt), q))
    return quat_to_euler(q)[2] - 0.3


def test_closed_loop_the_feed_forward_removes_the_heading_error_a_drift_leaves():
    """A heading estimate turning 0.1 rad/s beyond the gyro, k_beta_z = 2: without the feed-forward the heading
    sits 2 delta / k_beta = 0.1 rad ahead; with it (tau 0.1 s) under 1 mrad."""
    off = _hover_heading_error(0.0)
    assert off == pytest.approx(0.1, rel=0.02)
    on = _hover_heading_error(0.1)
    assert abs(on) < 1e-3, on
