"""SimVehicle: the simulated quadrotor a closed loop (and the MAVLink mock server) drives.

Two command paths, each zero-order held until the next command:

* ``command_torque(thrust_n, torque_nm)`` -- where we own the rate loop.  Ideal plant: applied exactly.  With
  motors: the quad-X mixer allocates the newtons (limits and priorities of sitl_mock/mixer.py) and the motors
  are commanded those thrusts directly.
* ``command_rates(rates_rad_s, thrust_normalized)`` -- PX4's body-rate offboard path (needs motors).  Every
  physics step whose time crosses a rate-loop period runs the emulated mc_rate_control on the gyro (true rate
  + bias + noise), turns its normalized torque into N m (``I * ang_accel_per_unit``), allocates it with the
  normalized collective (u * 4 * max_thrust_n believed newtons, PX4 without airmode), feeds the allocator's
  saturation back to the integrator, and sends each motor's normalized thrust through PX4's THR_MDL_FAC inverse
  and the TRUE motor curve (sitl_mock/thrust_curve.py).  A NaN rate is replaced by the current (filtered) gyro
  rate when the command arrives, as PX4 does when a setpoint message arrives.

``advance(duration_s)`` integrates whole physics steps (1 / params.physics_hz) in one numba call; a duration
that is not a whole number of steps is carried over to the next call, so the vehicle clock stays within one
step of the sum of the requested durations.  If ``params.rate_loop`` is None on a vehicle with
motors, PX4's defaults (RateLoopParams()) are used.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from flightdata.state import VehicleState
from sitl_mock.mixer import Allocation, Mixer, allocate_kernel
from sitl_mock.params import RateLoopParams, VehicleParams
from sitl_mock.plant import (
    AUX_ON_GROUND, AUX_STEP, MODE_MOTORS, MODE_RATES, MODE_WRENCH, PC_A, PC_B, PC_CURVE, PC_EFF, PC_FMAX,
    PC_G, PC_MDL, U_MCMD, U_MODE, U_RATES, U_THRN, U_THRUST, U_TORQUE, WS_TAU, X_W, Plant, SensorNoise, Wind,
    _NO_NOISE, physics_step,
)
from sitl_mock.rate_control import (
    RC_GBIAS, RC_GSTD, RC_RATE_HZ, RC_RATIO, RC_SCALE, RS_GF, RS_GIDX, RS_LASTK, RS_SATN, RS_SATP, RS_TICKS,
    RateController, rate_update_kernel,
)
from sitl_mock.thrust_curve import curve_scalar, normalized_for_thrust, signal_from_normalized_scalar


@njit(cache=True)
def _rate_tick(x, aux, pc, u, rc, rs, gnoise, dt_phys, scratch):
    """One PX4 rate-loop tick: gyro -> normalized torque -> allocation -> THR_MDL_FAC -> true curve -> u[MCMD]."""
    gyro = scratch[0:3]
    un = scratch[3:6]
    f = scratch[6:10]
    satp = scratch[10:13]
    satn = scratch[13:16]
    kk = aux[AUX_STEP]
    gi = int(rs[RS_GIDX])
    if gi >= gnoise.shape[0]:
        gi = 0  # never reached: the Python side keeps the buffer long enough
    for j in range(3):
        gyro[j] = x[X_W + j] + rc[RC_GBIAS + j] + rc[RC_GSTD + j] * gnoise[gi, j]
    rs[RS_GIDX] = gi + 1
    if rs[RS_LASTK] < 0.0:
        dt_r = 1.0 / rc[RC_RATE_HZ]
    else:
        dt_r = (kk - rs[RS_LASTK]) * dt_phys
    rs[RS_LASTK] = kk
    rs[RS_TICKS] += 1.0
    rate_update_kernel(rc, rs, u[U_RATES:U_RATES + 3], gyro, dt_r, aux[AUX_ON_GROUND] > 0.5, un)
    fmax = pc[PC_FMAX]
    thr = u[U_THRN]
    if not (thr > 0.0):
        thr = 0.0
    elif thr > 1.0:
        thr = 1.0
    a = pc[PC_A:PC_A + 16].reshape((4, 4))
    b = pc[PC_B:PC_B + 16].reshape((4, 4))
    allocate_kernel(a, b, fmax, 4.0 * fmax * thr, un[0] * rc[RC_SCALE], un[1] * rc[RC_SCALE + 1],
                    un[2] * rc[RC_SCALE + 2], 0, f, satp, satn)
    for j in range(3):
        rs[RS_SATP + j] = satp[j]
        rs[RS_SATN + j] = satn[j]
    mdl = pc[PC_MDL]
    cf = pc[PC_CURVE]
    for i in range(4):
        s = signal_from_normalized_scalar(f[i] / fmax, mdl)
        u[U_MCMD + i] = fmax * curve_scalar(s, cf)


@njit(cache=True)
def advance_kernel(n, dt, x, aux, pc, u, dterms, dsamp, use_ds, ws, wnoise, rc, rs, gnoise, work, scratch):
    """n physics steps of dt, running the rate loop on the steps that cross its period (rates mode)."""
    ratio = rc[RC_RATIO]
    for k in range(n):
        if int(u[U_MODE]) == MODE_RATES:
            kk = aux[AUX_STEP]
            if ratio >= 1.0 or rs[RS_LASTK] < 0.0:
                tick = True
            else:
                tick = math.floor(kk * ratio + 1e-9) > math.floor(rs[RS_LASTK] * ratio + 1e-9)
            if tick:
                _rate_tick(x, aux, pc, u, rc, rs, gnoise, dt, scratch)
        physics_step(x, aux, pc, u, dterms, dsamp, 2 * k, use_ds, ws, wnoise, dt, work)


class SimVehicle:
    """A simulated quadrotor with PX4's rate loop and motor path.  See the module docstring.

    params: the true airframe; initial: true initial state; disturbance, wind: as for :class:`Plant`;
    sensor_noise: a :class:`SensorNoise` (its streams are re-seeded from ``seed`` so one seed fixes a run);
    it affects ``measured_state()`` and the gyro of the emulated rate loop.
    """

    def __init__(self, params: VehicleParams, initial: VehicleState, *, disturbance=None, wind: Wind | None = None,
                 sensor_noise: SensorNoise | None = None, seed: int = 0):
        self.params = params
        self.plant = Plant(params, initial, disturbance=disturbance, wind=wind)
        self.dt = 1.0 / params.physics_hz
        self.seed = seed
        self.sensor_noise = sensor_noise.spawn(seed) if sensor_noise is not None else None
        self._carry_s = 0.0  # requested but not yet simulated time, in [0, dt)
        self._scratch = np.zeros(16)
        self._fa = np.zeros(4)
        self._sp = np.zeros(3)
        self._sn = np.zeros(3)
        m = params.motors
        if m is not None:
            self.mixer: Mixer | None = Mixer.from_motors(m)
            self.rate_params = params.rate_loop or RateLoopParams()
            tuned = self.rate_params.tuned_inertia_kg_m2  # the airframe the tune was made on (None: this one)
            self.rate_controller: RateController | None = RateController(
                self.rate_params, params.inertia_kg_m2 if tuned is None else tuned)
            rc = self.rate_controller.rc
            rc[RC_RATIO] = self.rate_params.rate_hz / params.physics_hz
            if self.sensor_noise is not None:
                rc[RC_GBIAS:RC_GBIAS + 3] = self.sensor_noise.gyro_bias_rad_s
                rc[RC_GSTD:RC_GSTD + 3] = self.sensor_noise.gyro_std_rad_s
            self.rate_controller.rs[RS_LASTK] = -1.0
            self._gyro_noisy = bool(self.sensor_noise is not None and np.any(self.sensor_noise.gyro_std_rad_s > 0))
        else:
            self.mixer = None
            self.rate_params = None
            self.rate_controller = None
            self._gyro_noisy = False
        self._dummy_rc = np.zeros(32)
        self._dummy_rs = np.zeros(32)

    # -- commands ------------------------------------------------------------------------------------
    def command_torque(self, thrust_n: float, torque_nm) -> None:
        """Collective thrust [N] along body -z and body torque [N m] (FRD), held until the next command."""
        p = self.plant
        u = p._u
        if self.mixer is None:
            u[U_MODE] = MODE_WRENCH
            u[U_THRUST] = thrust_n
            u[U_TORQUE:U_TORQUE + 3] = torque_nm
            return
        tau = np.asarray(torque_nm, dtype=float)
        mx = self.mixer
        allocate_kernel(mx.allocation, mx.effectiveness, mx.max_thrust_n, float(thrust_n), float(tau[0]),
                        float(tau[1]), float(tau[2]), 0, self._fa, self._sp, self._sn)
        u[U_MODE] = MODE_MOTORS
        u[U_MCMD:U_MCMD + 4] = self._fa

    def command_rates(self, rates_rad_s, thrust_normalized: float) -> None:
        """Body rates [rad/s] (FRD, NaN = hold the current rate) and normalized collective thrust in [0, 1]."""
        if self.rate_controller is None:
            raise ValueError(f"{self.params.name}: command_rates needs motors (the ideal plant takes torque)")
        u = self.plant._u
        r = u[U_RATES:U_RATES + 3]
        r[:] = rates_rad_s
        if not (np.isfinite(r[0]) and np.isfinite(r[1]) and np.isfinite(r[2])):
            rs = self.rate_controller.rs
            cur = rs[RS_GF:RS_GF + 3] if rs[RS_LASTK] >= 0 else self.plant._x[X_W:X_W + 3]
            bad = ~np.isfinite(r)
            r[bad] = cur[bad]
        u[U_THRN] = thrust_normalized
        u[U_MODE] = MODE_RATES

    # -- time --------------------------------------------------------------------------------------------
    def advance(self, duration_s: float) -> None:
        """Integrate for duration_s [s] in whole physics steps (the remainder is carried to the next call)."""
        p = self.plant
        aux = p._aux
        want = self._carry_s + duration_s
        n = int(math.floor(want / self.dt + 1e-6))
        self._carry_s = max(0.0, want - n * self.dt)
        if n <= 0:
            return
        ws = p._ws
        wnoise = p.wind.reserve(n) if ws[WS_TAU] > 0.0 else _NO_NOISE
        rcon = self.rate_controller
        if rcon is not None:
            rc, rs = rcon.rc, rcon.rs
            if self._gyro_noisy:
                stream = self.sensor_noise.gyro_stream
                rs[RS_GIDX] = stream.ensure(int(rs[RS_GIDX]), n + 1)
                gnoise = stream.buf
            else:
                gnoise = _NO_NOISE
        else:
            rc, rs, gnoise = self._dummy_rc, self._dummy_rs, _NO_NOISE
        if p._dfunc is None:
            dsamp, use_ds = p._dsamp, False
        else:
            dsamp, use_ds = p._disturbance_samples(n, self.dt)
        advance_kernel(n, self.dt, p._x, aux, p._pc, p._u, p._dterms, dsamp, use_ds, ws, wnoise, rc, rs, gnoise,
                       p._work, self._scratch)

    @property
    def t(self) -> float:
        return self.plant.t

    @property
    def rate_loop_ticks(self) -> int:
        """How many times the emulated rate loop has run."""
        return 0 if self.rate_controller is None else int(self.rate_controller.rs[RS_TICKS])

    # -- state ------------------------------------------------------------------------------------------
    def true_state(self) -> VehicleState:
        return self.plant.state

    def measured_state(self) -> VehicleState:
        """What the autopilot's estimator would report: the true state plus the sensor noise model."""
        s = self.plant.state
        return s if self.sensor_noise is None else self.sensor_noise.measure(s)

    @property
    def crashed(self) -> bool:
        return self.plant.crashed

    @property
    def on_ground(self) -> bool:
        return self.plant.on_ground

    @property
    def motor_thrust_n(self) -> np.ndarray:
        return self.plant.motor_thrust_n

    @property
    def motor_command_n(self) -> np.ndarray:
        return self.plant.motor_command_n

    @property
    def saturation(self) -> tuple[np.ndarray, np.ndarray]:
        """Allocator saturation per torque axis (positive, negative) at the last allocation."""
        if self.rate_controller is not None and int(self.plant._u[U_MODE]) == MODE_RATES:
            return self.rate_controller.saturation
        return self._sp > 0.5, self._sn > 0.5

    def last_allocation(self) -> Allocation | None:
        """The mixer's result for the held per-motor commands (None on the ideal plant)."""
        if self.mixer is None:
            return None
        f = self.plant._u[U_MCMD:U_MCMD + 4].copy()
        t, tau = self.mixer.wrench(f)
        sp, sn = self.saturation
        return Allocation(f, t, tau, sp.copy(), sn.copy(), float("nan"))

    # -- fault injection and helpers --------------------------------------------------------------------
    def set_mass(self, kg: float) -> None:
        """Change the true mass (payload pick-up/drop); inertia is left unchanged."""
        self.plant.mass_kg = kg

    def set_motor_efficiency(self, efficiency) -> None:
        """Per-motor thrust efficiency in [0, 1] (1 = healthy, 0 = motor lost)."""
        self.plant.motor_efficiency = efficiency

    def set_wind(self, wind) -> None:
        """Replace the wind process (a fresh :class:`~sitl_mock.plant.Wind`, not shared with another plant)."""
        wind._attached = True
        self.plant.wind = wind
        self.plant._ws = wind.state

    def set_rate_loop(self, new: RateLoopParams) -> None:
        """Install new PX4 rate-loop parameters in flight (gains, limits, filters, loop rate, THR_MDL_FAC);
        integrator and filter states are kept, as when PX4 applies a parameter update."""
        from sitl_mock.plant import PC_MDL
        from sitl_mock.rate_control import pack_rate_constants

        rc_obj = self.rate_controller
        if rc_obj is None:
            raise ValueError(f"{self.params.name}: the ideal plant has no rate loop")
        packed = pack_rate_constants(new, rc_obj.inertia_kg_m2)
        rc = rc_obj.rc
        rc[:RC_RATE_HZ + 1] = packed[:RC_RATE_HZ + 1]  # gains, limits, torque scale, filter cut-offs, loop rate
        rc[RC_RATIO] = new.rate_hz / self.params.physics_hz
        rc_obj.params = new
        self.rate_params = new
        self.plant._pc[PC_MDL] = new.thr_mdl_fac

    @property
    def mass_kg(self) -> float:
        return self.plant.mass_kg

    def hover_throttle(self) -> float:
        """Normalized collective that hovers the current airframe through THR_MDL_FAC and the true curve.

        Uses the current mass and motor efficiencies (all motors at the same command); NaN if the motors
        cannot lift the vehicle.
        """
        if self.params.motors is None:
            raise ValueError(f"{self.params.name}: the ideal plant has no throttle")
        pc = self.plant._pc
        eff_sum = float(np.sum(pc[PC_EFF:PC_EFF + 4]))
        if eff_sum <= 0:
            return float("nan")
        per_motor = self.plant.mass_kg * pc[PC_G] / eff_sum
        return float(normalized_for_thrust(per_motor, pc[PC_MDL], pc[PC_CURVE], pc[PC_FMAX]))


__all__ = ["SimVehicle"]
