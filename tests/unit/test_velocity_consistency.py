"""The velocity-consistency correction of the position loop (offboard/control/velocity_consistency.py, A17)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from offboard.control.velocity_consistency import ConsistentVelocity
from offboard.runtime.loop import predict_state
from offboard.state import VehicleState

DT = 0.008  # PX4 ODOMETRY at the EKF2 rate


def circle(t):
    """A 1.5 m circle at 1 m/s with a climb: position [m] and its exact derivative [m/s]."""
    w = 1.0 / 1.5
    p = np.array([1.5 * math.cos(w * t), 1.5 * math.sin(w * t), -2.0 - 0.3 * t])
    v = np.array([-math.sin(w * t), math.cos(w * t), -0.3])
    return p, v


def run(f, bias=None, seconds=2.0, t0=0.0, offset=None):
    bias = np.zeros(3) if bias is None else bias
    offset = np.zeros(3) if offset is None else offset
    out = None
    for k in range(int(seconds / DT)):
        t = t0 + k * DT
        p, v = circle(t)
        out = f(t, p + offset, v + bias)
    return out


def test_a_consistent_pair_is_left_alone():
    f = ConsistentVelocity(0.1)
    run(f)
    assert np.max(np.abs(f.bias)) < 1e-4  # the trapezoidal difference is exact to O(dt^2)


def test_a_velocity_bias_is_removed_within_five_time_constants():
    bias = np.array([0.2, -0.15, 0.05])
    f = ConsistentVelocity(0.1)
    v_c = run(f, bias, seconds=0.5)
    np.testing.assert_allclose(f.bias, -bias, atol=0.01 * 0.2)  # e^-5 of the step, plus O(dt^2)
    _, v_true = circle((int(0.5 / DT) - 1) * DT)
    np.testing.assert_allclose(v_c, v_true, atol=0.01 * 0.2)
    # tau sets the speed: after one time constant ~63 % of the step
    g = ConsistentVelocity(0.1)
    run(g, bias, seconds=0.1)
    np.testing.assert_allclose(g.bias, -bias * (1 - math.exp(-1)), rtol=0.06)


def test_off_returns_the_velocity_unchanged():
    f = ConsistentVelocity(0.0)
    v = np.array([0.3, 0.2, 0.1])
    assert not f.on
    np.testing.assert_array_equal(f(0.0, np.zeros(3), v), v)
    np.testing.assert_array_equal(f(0.1, np.ones(3), v), v)


def test_repeated_and_predicted_states_teach_nothing():
    f = ConsistentVelocity(0.1)
    for k in range(200):
        t = k * DT
        p, v = circle(t)
        s = VehicleState(t, p, v, np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3))
        f(s.t, s.p, s.v)
        f(s.t, s.p, s.v)  # the same state again (a keepalive step)
        tau = 0.002 + 0.004 * (k % 3)  # a varying prediction horizon, as --predict-ms auto gives
        sp = predict_state(s, tau)
        f(sp.t, sp.p, sp.v)
    assert np.max(np.abs(f.bias)) < 5e-3


def test_an_estimator_reset_or_a_gap_is_not_learned_as_velocity():
    bias = np.array([0.1, 0.0, 0.0])
    f = ConsistentVelocity(0.1)
    run(f, bias, seconds=1.0)
    before = f.bias.copy()
    t = 1.0
    p, v = circle(t)
    jump = np.array([0.0, 0.8, 0.0])
    f(t, p + jump, v + bias)  # the local frame jumps 0.8 m (PX4 reset_counter)
    assert f.resets == 1
    np.testing.assert_allclose(f.bias, before)
    run(f, bias, seconds=0.3, t0=1.0 + DT, offset=jump)  # and it goes on from the new frame
    p, v = circle(3.0)
    f(3.0, p + jump, v + bias)  # a 1.7 s gap in the stream
    assert f.resets == 2
    np.testing.assert_allclose(f.bias, -bias, atol=2e-3)


def test_the_bias_is_bounded():
    f = ConsistentVelocity(0.05, max_bias_m_s=0.5)
    run(f, np.array([3.0, 0.0, 0.0]), seconds=1.0)  # 3 m/s: 24 mm per sample, under the jump threshold
    assert f.bias[0] == pytest.approx(-0.5)


def test_closed_loop_the_correction_removes_the_offset_a_velocity_bias_leaves():
    """The paper_realistic flight with a velocity estimate 0.2 m/s off its position's derivative (PX4 EKF2 on
    SIH shows 0.1-0.3 m/s): without the correction S = 0 leaves |e| = |b| / c; with it the error is the
    unbiased flight's."""
    from offboard.control.asmc import ASMCGains
    from offboard.scenario import load_scenario
    from offboard.sim import simulate

    sc = load_scenario("configs/paper_realistic.yaml")
    gains = ASMCGains.from_section(sc.gains["asmc"])
    bias = (0.2, -0.2, 0.1)
    noisy = replace(sc, sensor_noise={"velocity_bias_m_s": bias})
    off = simulate(noisy).metrics
    on = simulate(replace(noisy, gains={**sc.gains, "asmc": replace(gains, velocity_tau_s=0.1)})).metrics
    clean = simulate(sc).metrics
    offset = float(np.linalg.norm(bias)) / gains.c  # S = c e + (v + b - v_d) = 0 in steady state
    assert off["rmse_last_half_m"] == pytest.approx(offset, rel=0.3), (off["rmse_last_half_m"], offset)
    assert on["rmse_last_half_m"] < clean["rmse_last_half_m"] + 0.05 * offset, (on["rmse_last_half_m"],
                                                                                   clean["rmse_last_half_m"])


def test_a_non_finite_sample_is_not_learned():
    f = ConsistentVelocity(0.1)
    run(f, bias=np.array([0.2, 0.0, 0.0]))
    b = f.bias.copy()
    p, v = circle(2.0)
    f(2.0, p * np.nan, v)
    assert np.all(np.isfinite(f.bias)) and np.allclose(f.bias, b)
    p, v = circle(2.008)
    f(2.008, p, v + [0.2, 0.0, 0.0])
    assert np.all(np.isfinite(f.bias))
