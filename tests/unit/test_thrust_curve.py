"""PX4's THR_MDL_FAC inverse and the true motor curve."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl_mock.params import MotorParams
from sitl_mock.thrust_curve import (
    collective_thrust_n, curve_scalar, normalized_for_thrust, px4_motor_thrusts, relative_thrust,
    signal_from_normalized, signal_from_normalized_scalar, true_thrust_n,
)

unit = st.floats(0.0, 1.0)


@given(unit, unit)
@settings(max_examples=500, deadline=None)
def test_inverse_solves_the_px4_model(u, f):
    s = float(signal_from_normalized(u, f))
    assert 0.0 <= s <= 1.0 + 1e-15
    assert f * s * s + (1.0 - f) * s == pytest.approx(u, abs=1e-12)
    assert signal_from_normalized_scalar(u, f) == pytest.approx(s, abs=1e-15)


@given(st.lists(unit, min_size=2, max_size=20), unit)
@settings(max_examples=200, deadline=None)
def test_inverse_is_vectorised_and_monotone(us, f):
    us = np.sort(np.array(us))
    s = signal_from_normalized(us, f)
    assert s.shape == us.shape
    assert np.all(np.diff(s) >= -1e-15)
    np.testing.assert_allclose(s, [signal_from_normalized_scalar(u, f) for u in us], atol=1e-15)
    s2 = signal_from_normalized(us.reshape(-1, 1).repeat(3, axis=1), f)
    assert s2.shape == (len(us), 3)


def test_inverse_limits():
    u = np.linspace(0.0, 1.0, 11)
    np.testing.assert_allclose(signal_from_normalized(u, 0.0), u)  # linear model: signal == thrust
    np.testing.assert_allclose(signal_from_normalized(u, 1.0), np.sqrt(u), atol=1e-15)  # quadratic: sqrt
    np.testing.assert_allclose(signal_from_normalized([-0.5, 1.5, np.nan], 0.3), [0.0, 1.0, 0.0])


@given(unit, unit, st.floats(1.0, 50.0))
@settings(max_examples=300, deadline=None)
def test_matched_model_gives_linear_newtons(u, f, fmax):
    assert float(true_thrust_n(u, f, f, fmax)) == pytest.approx(u * fmax, abs=1e-9 * fmax)


@given(unit, unit, unit, st.floats(1.0, 50.0))
@settings(max_examples=300, deadline=None)
def test_normalized_for_thrust_inverts_true_thrust(u, f, c, fmax):
    newtons = float(true_thrust_n(u, f, c, fmax))
    assert float(normalized_for_thrust(newtons, f, c, fmax)) == pytest.approx(u, abs=1e-9)


def test_mismatched_model_shifts_thrust():
    # PX4 believes linear (f = 0) but the motor is partly quadratic (c = 0.35): less thrust at mid command
    assert float(true_thrust_n(0.5, 0.0, 0.35, 20.0)) == pytest.approx(20.0 * (0.35 * 0.25 + 0.65 * 0.5))
    assert float(true_thrust_n(0.5, 0.0, 0.35, 20.0)) < 10.0
    # ends are fixed whatever the mismatch
    assert float(true_thrust_n(1.0, 0.0, 0.35, 20.0)) == pytest.approx(20.0)
    assert float(true_thrust_n(0.0, 0.7, 0.35, 20.0)) == 0.0
    assert np.isnan(normalized_for_thrust(21.0, 0.3, 0.3, 20.0))
    assert curve_scalar(0.5, 0.35) == pytest.approx(float(relative_thrust(0.5, 0.35)))


def test_collective_and_full_path():
    m = MotorParams(arm_length_m=0.3, max_thrust_n=25.0, time_constant_s=0.03, yaw_moment_coeff_m=0.016,
                    curve_factor=0.35)
    assert float(collective_thrust_n(0.4, 0.35, 0.35, 25.0)) == pytest.approx(40.0)
    assert float(collective_thrust_n(0.4, 0.35, 0.35, 25.0, efficiency=(1, 1, 1, 0.5))) == pytest.approx(35.0)
    f, alloc = px4_motor_thrusts(0.4, [0.0, 0.0, 0.0], m, 0.35)
    np.testing.assert_allclose(f, 10.0)
    f, alloc = px4_motor_thrusts(0.4, [1.0, 0.0, 0.0], m, 0.35)  # matched model: newtons allocate exactly
    assert not alloc.saturated
    np.testing.assert_allclose(f, alloc.motor_thrust_n)
