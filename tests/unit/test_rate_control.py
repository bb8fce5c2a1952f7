"""The emulated PX4 rate controller, alone and closed around the paper_airframe vehicle."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from offboard.state import VehicleState
from sitl_mock.params import RateLoopParams, load_vehicle
from sitl_mock.rate_control import RateController
from sitl_mock.vehicle import SimVehicle

AIRFRAME = load_vehicle("configs/vehicles/paper_airframe.yaml")
FREE = AIRFRAME.with_changes(ground_z_m=None)  # rate tests may flip the vehicle: no ground to hit
DT = 1.0 / 400.0


def step_response(params, axis=0, amplitude=1.0, seconds=0.5, efficiency=None):
    v = SimVehicle(params, VehicleState.make())
    if efficiency is not None:
        v.set_motor_efficiency(efficiency)
    h = v.hover_throttle()
    v.command_rates([0.0, 0.0, 0.0], h)
    v.advance(0.05)
    sp = np.zeros(3)
    sp[axis] = amplitude
    v.command_rates(sp, h)
    t, w = [], []
    for _ in range(int(round(seconds / 0.001))):
        v.advance(0.001)
        t.append(v.t - 0.05)
        w.append(v.true_state().w)
    return np.array(t), np.array(w), v


def test_roll_rate_step_is_fast_and_well_damped():
    t, w, _ = step_response(FREE, axis=0, amplitude=1.0, seconds=0.6)
    roll = w[:, 0]
    t90 = t[np.argmax(roll >= 0.9)]
    assert t90 < 0.15, t90
    assert roll.max() < 1.2  # overshoot < 20 %
    assert np.max(np.abs(w[:, 1:])) < 1e-6  # no cross-coupling on a symmetric airframe
    # same on pitch (symmetric airframe and gains)
    t, w, _ = step_response(FREE, axis=1, amplitude=1.0, seconds=0.3)
    assert t[np.argmax(w[:, 1] >= 0.9)] < 0.15


def test_closed_loop_response_does_not_depend_on_inertia():
    """PX4 gains scaled by the inertia: the same normalized loop on a heavier-rotating airframe."""
    _, w1, _ = step_response(FREE, seconds=0.3)
    _, w2, _ = step_response(FREE.with_changes(inertia_kg_m2=(0.09, 0.09, 0.09)), seconds=0.3)
    np.testing.assert_allclose(w1, w2, atol=1e-9)


def test_integrator_removes_steady_state_error_from_a_weak_motor():
    eff = (0.85, 1.0, 1.0, 1.0)  # motor 1 (front-right) weak: a constant roll, pitch and yaw disturbance torque
    _, w, v = step_response(FREE, axis=0, amplitude=0.5, seconds=4.0, efficiency=eff)
    err_with_i = np.abs(w[-200:].mean(axis=0) - [0.5, 0.0, 0.0])
    # PX4's default integrators are slow (zeros at I/P = 1.3 rad/s roll/pitch, 0.5 rad/s yaw): still decaying
    assert np.all(err_with_i < [0.005, 0.005, 0.012]), err_with_i
    err_mid = np.abs(w[1900:2100].mean(axis=0) - [0.5, 0.0, 0.0])
    assert np.all(err_with_i < 0.6 * err_mid)
    assert np.any(np.abs(v.rate_controller.integrator) > 0.01)
    no_i = FREE.with_changes(rate_loop=dataclasses.replace(FREE.rate_loop, i=(0.0, 0.0, 0.0)))
    _, w0, _ = step_response(no_i, axis=0, amplitude=0.5, seconds=4.0, efficiency=eff)
    err_without_i = np.abs(w0[-200:].mean(axis=0) - [0.5, 0.0, 0.0])
    assert np.max(err_without_i) > 0.1  # the P-only loop would leave a large error


def _controller(**changes):
    return RateController(dataclasses.replace(RateLoopParams(), **changes), (0.045, 0.045, 0.045))


def test_derivative_on_measurement_has_no_setpoint_kick():
    rc = _controller()
    for _ in range(20):
        rc.update([0.0, 0.0, 0.0], [0.2, 0.0, 0.0], DT)
    before = rc.update([0.0, 0.0, 0.0], [0.2, 0.0, 0.0], DT)
    after = rc.update([1.0, 0.0, 0.0], [0.2, 0.0, 0.0], DT)
    p = RateLoopParams().p[0]
    # the jump is exactly P times the setpoint step (plus one integrator increment), no D spike
    assert after[0] - before[0] == pytest.approx(p * 1.0, abs=2 * 0.2 * 1.2 * DT)
    # whereas a step in the *measured* rate does produce a D term that opposes it
    rc2 = _controller(p=(0.0, 0.0, 0.0), i=(0.0, 0.0, 0.0))
    rc2.update([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], DT)
    u = rc2.update([0.0, 0.0, 0.0], [0.5, 0.0, 0.0], DT)
    assert u[0] < -0.05


def test_integrator_clamp_i_factor_anti_windup_and_landed_freeze():
    rc = _controller()
    for _ in range(4000):  # 10 s of 1 rad/s error: 0.2 * 10 = 2 >> INT_LIM 0.3
        rc.update([1.0, -1.0, 1.0], [0.0, 0.0, 0.0], DT)
    np.testing.assert_allclose(rc.integrator, [0.3, -0.3, 0.3])
    # i_factor: no integration at 400 deg/s of error
    rc = _controller()
    rc.update([math.radians(400.0), 0.0, 0.0], [0.0, 0.0, 0.0], DT)
    rc.update([math.radians(400.0), 0.0, 0.0], [0.0, 0.0, 0.0], DT)
    assert abs(rc.integrator[0]) < 1e-12
    # anti-windup: saturated in +x: a positive error no longer integrates, a negative one still does
    rc = _controller()
    rc.set_saturation([True, False, False], [False, False, False])
    rc.update([1.0, 0.0, 0.0], [0.0, 0.0, 0.0], DT)
    assert rc.integrator[0] == 0.0
    rc.update([-1.0, 0.0, 0.0], [0.0, 0.0, 0.0], DT)
    assert rc.integrator[0] < 0.0
    # landed: frozen;  reset: zeroed
    before = rc.integrator.copy()
    rc.update([1.0, 1.0, 1.0], [0.0, 0.0, 0.0], DT, landed=True)
    np.testing.assert_array_equal(rc.integrator, before)
    rc.reset()
    np.testing.assert_array_equal(rc.integrator, [0.0, 0.0, 0.0])


def test_nan_setpoint_holds_the_current_rate():
    rc = _controller()
    for _ in range(10):
        u = rc.update([np.nan, 0.0, np.nan], [0.4, 0.4, -0.3], DT)
    assert u[0] == pytest.approx(0.0, abs=1e-12) and u[2] == pytest.approx(0.0, abs=1e-12)
    assert u[1] < 0.0  # the finite axis still acts
    assert rc.integrator[0] == 0.0 and rc.integrator[2] == 0.0
    # in the vehicle: NaN roll while rolling keeps rolling at that rate (PX4 takes the rate at arrival)
    v = SimVehicle(FREE, VehicleState.make())
    h = v.hover_throttle()
    v.command_rates([0.6, 0.0, 0.0], h)
    v.advance(0.03)
    at_arrival = v.rate_controller.filtered_rate[0]
    assert abs(at_arrival - 0.6) > 0.05  # still rising: holding is not the same as tracking 0.6
    v.command_rates([np.nan, 0.0, 0.0], h)
    v.advance(2.0)  # the loop keeps the rate it had when the command arrived (not 0, not the old 0.6)
    assert v.true_state().w[0] == pytest.approx(at_arrival, abs=0.01)


def test_output_is_normalized_and_converts_to_newton_metres():
    rc = _controller()
    u = rc.update([100.0, -100.0, 0.0], [0.0, 0.0, 0.0], DT)
    assert u[0] == 1.0 and u[1] == -1.0
    a = RateLoopParams().ang_accel_per_unit_rad_s2
    np.testing.assert_allclose(rc.torque_nm([1.0, -0.5, 0.25]), [0.045 * a[0], -0.5 * 0.045 * a[1],
                                                                   0.25 * 0.045 * a[2]])


def test_rate_loop_runs_at_its_rate():
    v = SimVehicle(AIRFRAME, VehicleState.make())
    v.command_rates([0.0, 0.0, 0.0], v.hover_throttle())
    v.advance(1.0)
    assert v.rate_loop_ticks in (400, 401)
