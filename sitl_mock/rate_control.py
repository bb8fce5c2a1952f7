"""An emulation of PX4's multicopter rate controller (mc_rate_control / RateControl.cpp).

Per axis, at every rate-loop tick (PX4 names in brackets)::

    u = K P (sp - rate) + I_int - K D accel_f + FF sp       (normalized torque, clipped to [-1, 1])
    I_int += K I * i_factor * err * dt,   i_factor = max(0, 1 - (err / 400 deg/s)^2),  |I_int| <= INT_LIM

* derivative on measurement: ``accel_f`` is the angular acceleration obtained by differencing the *raw* gyro
  samples and low-passing them at IMU_DGYRO_CUTOFF, as PX4's VehicleAngularVelocity does -- a setpoint step
  gives no derivative kick;
* ``rate`` is the gyro low-passed at IMU_GYRO_CUTOFF (``gyro_cutoff_hz``, 0 = off);
* the integrator is updated after the output (PX4 order), not while landed, and not in a direction in which
  the allocator reported saturation on the previous tick (anti-windup); ``reset()`` zeroes it;
* a NaN setpoint on an axis means "hold the current rate": the setpoint is taken equal to the measured rate,
  so that axis has zero error (only the damping term acts).  (PX4 substitutes the rate when the setpoint
  message arrives; :class:`sitl_mock.vehicle.SimVehicle` does exactly that, this class does it every tick.)
* dt is clamped to [0.125 ms, 20 ms] like PX4.  The low-pass filters are first order, discretised with the
  actual dt (PX4 uses second-order Butterworth at a fixed rate; first order keeps the response independent
  of the physics/rate-loop timing jitter here and has less lag).

Normalized torque to newton-metres: ``tau = u * I_axis * ang_accel_per_unit_rad_s2``.  A unit of normalized
torque is thus *defined* as a fixed angular acceleration A [rad/s^2] on every airframe, so the closed rate loop
seen by PX4's gains, ``omega_dot = A u``, does not depend on the vehicle's inertia.  With an ideal actuator the
loop  omega_dot = A (K P e - K D omega_dot)  is first order with bandwidth

    w_bw = A K P / (1 + A K D).

The defaults A = (120, 120, 40) rad/s^2 give, with PX4's default gains (P 0.15, D 0.003 roll/pitch; P 0.2 yaw),
w_bw = 120*0.15/1.36 = 13 rad/s on roll and pitch and 40*0.2 = 8 rad/s on yaw (yaw D = 0) for an ideal
actuator.  Including a 30 ms motor lag, the 20 Hz D-term and 30 Hz gyro filters and ~2 ms of sampling delay
(400 Hz loop on a 1 kHz plant), the roll/pitch loop crosses over at ~17 rad/s with ~70 deg phase margin and
25 dB gain margin; the closed loop's -3 dB bandwidth is ~24 rad/s and its resonance peak 1.07: well damped,
90 % rise time of a rate step ~0.12 s.  Yaw crosses over at ~8 rad/s (70 deg).  The integrator zero
(I/P = 1.3 rad/s) lies far below the crossover: it removes steady-state error (e.g. from a weak motor) and
adds a small (~9 %), slowly decaying overshoot, like PX4.  Yaw is kept slower because a quadrotor's yaw
authority (rotor drag) is small.  Raising A speeds the loop up and erodes the margin (A = 200: 26 rad/s and
65 deg; A = 500: 56 rad/s and 50 deg with this motor lag); a unit of normalized torque also caps the
commanded angular acceleration at A (the allocator then clips to what the motors can give).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sitl_mock.params import RateLoopParams

# packed constants (rc)
RC_P = 0  # 3: K * P
RC_I = 3  # 3: K * I
RC_D = 6  # 3: K * D
RC_FF = 9  # 3
RC_ILIM = 12  # 3
RC_SCALE = 15  # 3: I_axis * A  [N m per unit]
RC_DGYRO_FC = 18
RC_GYRO_FC = 19
RC_RATE_HZ = 20
RC_GBIAS = 21  # 3: gyro bias of the vehicle's IMU (set by SimVehicle)
RC_GSTD = 24  # 3: gyro white-noise std (set by SimVehicle)
RC_RATIO = 27  # rate_hz / physics_hz (set by SimVehicle)
N_RC = 28

# packed state (rs)
RS_INT = 0  # 3 integrator
RS_PREV = 3  # 3 previous raw gyro sample
RS_ACC = 6  # 3 filtered angular acceleration
RS_GF = 9  # 3 filtered gyro
RS_SATP = 12  # 3 allocator saturation, positive direction (0/1)
RS_SATN = 15  # 3 negative direction
RS_INIT = 18  # 1 once a sample was seen
RS_U = 19  # 3 last normalized torque
RS_LASTK = 22  # physics step index of the last tick (SimVehicle)
RS_GIDX = 23  # gyro-noise buffer position (SimVehicle)
RS_SP = 24  # 3 setpoint used at the last tick
RS_TICKS = 27  # number of ticks run by SimVehicle
N_RS = 28

I_FACTOR_RATE = math.radians(400.0)
DT_MIN = 0.000125
DT_MAX = 0.02


def pack_rate_constants(params: RateLoopParams, inertia_kg_m2) -> np.ndarray:
    rc = np.zeros(N_RC)
    inertia = np.asarray(inertia_kg_m2, dtype=float).reshape(3)
    k = np.asarray(params.k, dtype=float)
    rc[RC_P:RC_P + 3] = k * np.asarray(params.p, dtype=float)
    rc[RC_I:RC_I + 3] = k * np.asarray(params.i, dtype=float)
    rc[RC_D:RC_D + 3] = k * np.asarray(params.d, dtype=float)
    rc[RC_FF:RC_FF + 3] = params.ff
    rc[RC_ILIM:RC_ILIM + 3] = params.int_lim
    rc[RC_SCALE:RC_SCALE + 3] = inertia * np.asarray(params.ang_accel_per_unit_rad_s2, dtype=float)
    rc[RC_DGYRO_FC] = params.dgyro_cutoff_hz
    rc[RC_GYRO_FC] = params.gyro_cutoff_hz
    rc[RC_RATE_HZ] = params.rate_hz
    rc[RC_RATIO] = 1.0
    return rc


@njit(cache=True)
def _lpf_alpha(fc, dt):
    if fc <= 0.0:
        return 1.0
    return 1.0 - np.exp(-2.0 * np.pi * fc * dt)


@njit(cache=True)
def rate_update_kernel(rc, rs, sp, gyro, dt, landed, out):
    """One rate-loop tick: normalized torque into out (3); updates the packed state rs in place."""
    if dt < DT_MIN:
        dt = DT_MIN
    elif dt > DT_MAX:
        dt = DT_MAX
    if rs[RS_INIT] == 0.0:
        for j in range(3):
            rs[RS_PREV + j] = gyro[j]
            rs[RS_GF + j] = gyro[j]
            rs[RS_ACC + j] = 0.0
        rs[RS_INIT] = 1.0
    else:
        ag = _lpf_alpha(rc[RC_GYRO_FC], dt)
        ad = _lpf_alpha(rc[RC_DGYRO_FC], dt)
        for j in range(3):
            raw_acc = (gyro[j] - rs[RS_PREV + j]) / dt
            rs[RS_PREV + j] = gyro[j]
            rs[RS_ACC + j] += ad * (raw_acc - rs[RS_ACC + j])
            rs[RS_GF + j] += ag * (gyro[j] - rs[RS_GF + j])
    for j in range(3):
        rate = rs[RS_GF + j]
        s = sp[j]
        if not np.isfinite(s):
            s = rate
        rs[RS_SP + j] = s
        err = s - rate
        u = rc[RC_P + j] * err + rs[RS_INT + j] - rc[RC_D + j] * rs[RS_ACC + j] + rc[RC_FF + j] * s
        if u > 1.0:
            u = 1.0
        elif u < -1.0:
            u = -1.0
        elif not np.isfinite(u):
            u = 0.0
        out[j] = u
        rs[RS_U + j] = u
        if not landed:
            e = err
            if rs[RS_SATP + j] > 0.5 and e > 0.0:
                e = 0.0
            if rs[RS_SATN + j] > 0.5 and e < 0.0:
                e = 0.0
            f = e / I_FACTOR_RATE
            i_factor = 1.0 - f * f
            if i_factor < 0.0:
                i_factor = 0.0
            v = rs[RS_INT + j] + i_factor * rc[RC_I + j] * e * dt
            if np.isfinite(v):
                lim = rc[RC_ILIM + j]
                if v > lim:
                    v = lim
                elif v < -lim:
                    v = -lim
                rs[RS_INT + j] = v


class RateController:
    """PX4 rate controller for one airframe: ``update(sp, gyro, dt) -> normalized torque``.

    ``params``: the PX4 gains; ``inertia_kg_m2``: the vehicle's diagonal inertia (scales a unit of normalized
    torque to ``I_axis * ang_accel_per_unit_rad_s2`` N m, see the module docstring).
    """

    def __init__(self, params: RateLoopParams, inertia_kg_m2):
        self.params = params
        self.inertia_kg_m2 = np.asarray(inertia_kg_m2, dtype=float).reshape(3).copy()
        self.rc = pack_rate_constants(params, self.inertia_kg_m2)
        self.rs = np.zeros(N_RS)
        self._out = np.zeros(3)
        self._sp = np.zeros(3)
        self._g = np.zeros(3)

    # -- the loop --------------------------------------------------------------------------------
    def update(self, rate_sp_rad_s, gyro_rad_s, dt_s: float, *, landed: bool = False) -> np.ndarray:
        """One tick. rate_sp (3, NaN = hold current rate), gyro (3) [rad/s], dt [s] -> normalized torque (3)."""
        self._sp[:] = rate_sp_rad_s
        self._g[:] = gyro_rad_s
        rate_update_kernel(self.rc, self.rs, self._sp, self._g, float(dt_s), bool(landed), self._out)
        return self._out.copy()

    def set_saturation(self, positive, negative) -> None:
        """Allocator saturation per axis (bool 3 each) for the next integrator update (anti-windup)."""
        self.rs[RS_SATP:RS_SATP + 3] = np.asarray(positive, dtype=float) > 0.5
        self.rs[RS_SATN:RS_SATN + 3] = np.asarray(negative, dtype=float) > 0.5

    def reset(self) -> None:
        """Zero the integrator and filters (PX4: while disarmed)."""
        self.rs[:RS_LASTK] = 0.0
        self.rs[RS_SP:RS_SP + 3] = 0.0

    def reset_integral(self) -> None:
        self.rs[RS_INT:RS_INT + 3] = 0.0

    # -- conversions and introspection ------------------------------------------------------------
    @property
    def torque_scale_nm(self) -> np.ndarray:
        """N m per unit of normalized torque, per axis: I_axis * ang_accel_per_unit_rad_s2."""
        return self.rc[RC_SCALE:RC_SCALE + 3].copy()

    def torque_nm(self, u_normalized) -> np.ndarray:
        """Normalized torque (3) -> body torque [N m]."""
        return np.asarray(u_normalized, dtype=float) * self.rc[RC_SCALE:RC_SCALE + 3]

    @property
    def integrator(self) -> np.ndarray:
        return self.rs[RS_INT:RS_INT + 3].copy()

    @property
    def angular_accel(self) -> np.ndarray:
        """The filtered angular acceleration used by the D term [rad/s^2]."""
        return self.rs[RS_ACC:RS_ACC + 3].copy()

    @property
    def filtered_rate(self) -> np.ndarray:
        return self.rs[RS_GF:RS_GF + 3].copy()

    @property
    def last_output(self) -> np.ndarray:
        return self.rs[RS_U:RS_U + 3].copy()

    @property
    def saturation(self) -> tuple[np.ndarray, np.ndarray]:
        return self.rs[RS_SATP:RS_SATP + 3] > 0.5, self.rs[RS_SATN:RS_SATN + 3] > 0.5


__all__ = ["RateController", "rate_update_kernel", "pack_rate_constants"]
