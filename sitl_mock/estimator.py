"""What the autopilot's estimator publishes: the vehicle's state sampled at the estimator's rate, delayed,
with estimator-like noise, invalid during a boot phase and jumping when "GPS is fused".

Measured on the real PX4 v1.15 SIH.  At rest (tools/probe_px4_sih.py, on the ground; docs/mock.md):

* ODOMETRY ``time_usec`` steps by 8 ms: EKF2's output runs at 125 Hz; a 250 Hz request gives ~131 Hz of messages,
  the default stream ~32 Hz (every 4th sample).
* boot: for ~35 s the horizontal position dead-reckons (drifting tens of metres, covariance growing),
  ESTIMATOR_STATUS.flags = 228 (no horizontal position), arming is TEMPORARILY_REJECTED; then GPS is fused:
  flags 895, ODOMETRY.reset_counter steps (3 -> 7), the position jumps back near the origin.
* noise at rest: sample-to-sample ~1-2 mm in position and ~5-10 mm/s in velocity, a slow wander of 2-6 cm
  (position) and 3-13 cm/s (velocity) over 8 s; attitude wander ~0.01 rad; body rates ~0.02-0.09 rad/s rms.

In flight (tools/estimator_consistency.py over 15 real SIH flights of 2026-12-17..24, the mission segment;
docs/mock.md) the estimate is smooth from sample to sample and inconsistent slowly, which is what the controller
flies on (fitted in configs/vehicles/px4_sih_quadx.yaml's ``estimator:``; the defaults here are the at-rest
figures):

* position vs velocity, d = dP/dt - v: its 1 s mean (RMS) 0.04-0.20 m/s north, 0.18-0.36 east, 0.02-0.25
  down, correlation time ~1.2 s; what is left above 1 Hz only 0.04-0.07 m/s horizontally, 0.01-0.03 down
  (so the position's own sample-to-sample noise is ~0.3 mm in flight, not the 1-2 mm seen at rest).
* attitude vs the published body rates: over 1 s the attitude turns 0.015-0.055 rad (RMS) in heading and
  ~0.004 rad in roll/pitch more than the rates integrate to; the heading so wanders 0.06-0.29 rad over the
  10 s mission.
* the controller's vertical force command spreads 0.25-0.43 N (0.06 N on a mock without the coupled wander):
  the estimate accelerates without thrust, as an inertial error corrected by GPS does.  Against the SIH's
  ground truth (tools/px4_groundtruth.py) the velocity is off 0.09-0.23 m/s, ~0.02 m/s of it at 0.8-2 Hz.

The model: a sample-and-hold at ``rate_hz`` of the state ``delay_s`` old, plus white noise per sample and a
smooth wander (white noise through two first-order lags: std per axis, time constant) on position, velocity
and attitude (a small rotation about the world NED axes), white noise on attitude and body rates; during ``boot_s`` the horizontal
position drifts at ``boot_drift_m_s`` (a random direction) and the estimate is flagged invalid; at ``boot_s``
the drift is dropped (the jump) and ``reset_counter`` increments.  Deterministic for a seed.
:meth:`EstimatorModel.ideal` is the old behaviour (the state as it is, every step).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from flightdata.state import VehicleState
from sitl_mock.rotations import quat_mul, quat_normalize


@dataclass(frozen=True)
class EstimatorModel:
    """Estimator output model; units SI, noise as standard deviations."""

    rate_hz: float | None = 125.0  # None: a fresh estimate at every vehicle step
    delay_s: float = 0.0  # age of the state an output sample describes
    #: white, per sample and NED axis (a number: the same on each)
    pos_noise_m: tuple[float, float, float] = (0.002, 0.002, 0.002)
    pos_walk_m: float = 0.03
    pos_walk_tau_s: float = 5.0
    vel_noise_m_s: float = 0.006
    #: velocity wander per NED axis [m/s] that the position does not follow (d = dP/dt - v sees it)
    vel_walk_m_s: tuple[float, float, float] = (0.04, 0.04, 0.04)
    vel_walk_tau_s: float = 2.0
    #: position wander per NED axis [m] whose derivative is added to the velocity too: the estimate moves as if
    #: the vehicle did (an inertial error that GPS pulls back), invisible to dP/dt - v but felt as acceleration
    coupled_walk_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    coupled_walk_tau_s: float = 0.3
    att_noise_rad: float = 0.001
    #: attitude wander [rad], a rotation about the world north, east, down axes (down: the heading)
    att_walk_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    att_walk_tau_s: float = 2.0
    gyro_noise_rad_s: tuple[float, float, float] = (0.02, 0.02, 0.01)
    boot_s: float = 1.0  # invalid estimate this long after boot (real PX4 SIH: ~35 s; short for CI)
    boot_drift_m_s: float = 0.3  # horizontal dead-reckoning drift before the fusion
    seed: int = 0

    def __post_init__(self):
        for name in ("pos_noise_m", "vel_walk_m_s", "coupled_walk_m", "att_walk_rad", "gyro_noise_rad_s"):
            v = getattr(self, name)
            object.__setattr__(self, name, (float(v),) * 3 if isinstance(v, (int, float)) else tuple(v))

    @staticmethod
    def ideal() -> "EstimatorModel":
        """The true (or sensor-noise) state at every step, valid from boot: the mock before issue 12."""
        return EstimatorModel(rate_hz=None, delay_s=0.0, pos_noise_m=0.0, pos_walk_m=0.0, vel_noise_m_s=0.0,
                              vel_walk_m_s=0.0, coupled_walk_m=0.0, att_noise_rad=0.0, att_walk_rad=0.0, gyro_noise_rad_s=(0.0, 0.0, 0.0),
                              boot_s=0.0, boot_drift_m_s=0.0)

    @staticmethod
    def px4_sih(boot_s: float = 1.0, seed: int = 0) -> "EstimatorModel":
        """The figures measured on the real PX4 v1.15 SIH at rest (module docstring), with a short boot for CI:
        the PX4 personality's default.  The SIH's in-flight errors, larger and differently shaped, are in its
        vehicle file (configs/vehicles/px4_sih_quadx.yaml, ``estimator:``): see docs/mock.md for why the
        default vehicles do not fly on them."""
        return EstimatorModel(boot_s=float(boot_s), seed=int(seed))

    @staticmethod
    def arducopter_sitl(boot_s: float = 1.0, seed: int = 0) -> "EstimatorModel":
        """The real ArduCopter SITL's EKF3 at rest, measured by tools/probe_arducopter.py (2026-12-24, 40 s at
        50 Hz after "EKF3 IMU0 is using GPS"): sample-to-sample 0.1 mm and 0.1 mm/s, a wander of 0.2-0.7 mm and
        0.1-0.7 mm/s (std of the 1 s mean), body rates ~0.4 mrad/s, roll/pitch ~0.04 mrad, yaw ~3 mrad: some 40x
        quieter than PX4 SIH's EKF2.  A fresh estimate at every vehicle step (EKF3's output predictor runs at
        the main-loop rate).  Not modelled: the constant 1.5-1.7 cm/s horizontal velocity it reported while the
        position stood still (the velocity consistency of docs/theory.md A17 removes such a bias)."""
        return EstimatorModel(rate_hz=None, pos_noise_m=0.0001, pos_walk_m=0.0007, vel_noise_m_s=0.0001,
                              vel_walk_m_s=0.0007, vel_walk_tau_s=2.0, coupled_walk_m=0.0, att_noise_rad=0.00005,
                              att_walk_rad=0.0,
                              gyro_noise_rad_s=(0.0004, 0.0004, 0.0004), boot_s=float(boot_s), seed=int(seed))

    @staticmethod
    def for_personality(personality: str, boot_s: float = 1.0, seed: int = 0) -> "EstimatorModel":
        """The measured estimator of the real autopilot a personality stands for: PX4 SIH's EKF2 for "px4",
        ArduCopter SITL's EKF3 for "ardupilot"."""
        if personality == "ardupilot":
            return EstimatorModel.arducopter_sitl(boot_s=boot_s, seed=seed)
        return EstimatorModel.px4_sih(boot_s=boot_s, seed=seed)

    @staticmethod
    def measured(personality: str, overrides: dict | None = None, boot_s: float = 1.0) -> "EstimatorModel":
        """The mock's default: :meth:`for_personality` with a vehicle file's ``estimator:`` values over it."""
        return dataclasses.replace(EstimatorModel.for_personality(personality, boot_s=boot_s), **(overrides or {}))

    def validate(self) -> None:
        if self.rate_hz is not None and not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"estimator rate_hz must be > 0 (or None), got {self.rate_hz!r}")
        for name in ("delay_s", "pos_walk_m", "vel_noise_m_s", "att_noise_rad", "boot_s", "boot_drift_m_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"estimator {name} must be a finite number >= 0, got {v!r}")
        for name in ("pos_walk_tau_s", "vel_walk_tau_s", "coupled_walk_tau_s", "att_walk_tau_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"estimator {name} must be > 0, got {getattr(self, name)!r}")
        for name in ("pos_noise_m", "vel_walk_m_s", "coupled_walk_m", "att_walk_rad", "gyro_noise_rad_s"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(g) and g >= 0 for g in v):
                raise ValueError(f"estimator {name} must be 3 numbers >= 0, got {v!r}")


def _small_rotation(half_angle: np.ndarray) -> np.ndarray:
    """The unnormalized quaternion [h, 1] of a small rotation by 2 h [rad] (first order; normalize the product)."""
    return np.array([half_angle[0], half_angle[1], half_angle[2], 1.0])


def _smooth_walk(u: np.ndarray, w: np.ndarray, std, tau_s: float, dt: float, n: np.ndarray):
    """One step of a smooth wander: white noise through two first-order lags of time constant tau_s, scaled so
    that the wander's std is ``std``.  Unlike a first-order Gauss-Markov process its derivative is finite, as
    the real EKF2's output is smooth from sample to sample (module docstring).  (A lag of an Ornstein-Uhlenbeck
    process of the same time constant has half its variance, hence the sqrt(2).)"""
    a = math.exp(-dt / tau_s)
    u = a * u + (math.sqrt(2.0 * (1.0 - a * a)) * np.asarray(std)) * n
    return u, a * w + (1.0 - a) * u


class Estimator:
    """Feed :meth:`observe` with the vehicle's (measured) state at every vehicle step; :meth:`output` is what
    the autopilot publishes and flies on at time t.  ``valid(t)``: the position estimate is usable;
    ``reset_counter``: ODOMETRY.reset_counter (steps at the fusion)."""

    def __init__(self, model: EstimatorModel):
        model.validate()
        self.m = model
        self.rng = np.random.default_rng(model.seed)
        keep = max(0.05, 2.0 * model.delay_s + (0.0 if model.rate_hz is None else 2.0 / model.rate_hz))
        self._keep = keep
        self._hist: deque[tuple[float, VehicleState]] = deque()
        self._k: int | None = None  # index of the current output sample
        self._out: VehicleState | None = None
        self._out_t = 0.0
        self._pu, self._pw = np.zeros(3), np.zeros(3)  # the walks: (driving lag, wander) per axis
        self._vu, self._vw = np.zeros(3), np.zeros(3)
        self._pos_noise = np.asarray(model.pos_noise_m, dtype=float)
        self._vel_walk = np.asarray(model.vel_walk_m_s, dtype=float)
        self._att_walk = np.asarray(model.att_walk_rad, dtype=float)
        self._att_walk_on = bool(np.any(self._att_walk > 0))
        self._au, self._aw = np.zeros(3), np.zeros(3)
        self._coupled = np.asarray(model.coupled_walk_m, dtype=float)
        self._coupled_on = bool(np.any(self._coupled > 0))
        self._cu, self._cw = np.zeros(3), np.zeros(3)
        d = self.rng.normal(size=2)
        n = float(np.linalg.norm(d))
        self._drift_dir = np.array([d[0] / n, d[1] / n, 0.0]) if n > 0 else np.array([1.0, 0.0, 0.0])
        self.reset_counter = 0 if model.boot_s <= 0 else 3  # PX4 SIH boots at 3 and fuses GPS -> 7
        self._fused = model.boot_s <= 0
        self.fused_at: float | None = 0.0 if self._fused else None
        self._gyro = np.asarray(model.gyro_noise_rad_s, dtype=float)
        self._gyro_on = bool(np.any(self._gyro > 0))
        self._ideal = self.ideal

    @property
    def ideal(self) -> bool:
        m = self.m
        return m.rate_hz is None and m.delay_s == 0.0 and m.boot_s == 0.0 and not any(
            (*m.pos_noise_m, m.pos_walk_m, m.vel_noise_m_s, *m.vel_walk_m_s, *m.coupled_walk_m, m.att_noise_rad,
             *m.att_walk_rad,
             *m.gyro_noise_rad_s))

    def valid(self, t: float) -> bool:
        return t >= self.m.boot_s

    def observe(self, t: float, s: VehicleState) -> None:
        if self.m.delay_s <= 0.0:  # no delay: the newest state is all that is needed (the cheap path)
            if self._hist:
                self._hist[0] = (t, s)
            else:
                self._hist.append((t, s))
            return
        self._hist.append((t, s))
        while len(self._hist) > 2 and self._hist[1][0] <= t - self._keep:
            self._hist.popleft()

    def _state_at(self, t: float) -> VehicleState:
        best = self._hist[0][1]
        for ti, si in self._hist:
            if ti <= t + 1e-9:
                best = si
            else:
                break
        return best

    def output(self, t: float) -> tuple[float, VehicleState]:
        """(sample time [s], published state) at vehicle time t."""
        m = self.m
        if not self._hist:
            raise RuntimeError("Estimator.output before any observe()")
        if self._ideal:
            ts, s = self._hist[-1]
            return ts, s
        if m.rate_hz is None:
            k = len(self._hist) + int(t * 1e6)  # new sample every call time
            ts = t - m.delay_s
        else:
            k = int(math.floor((t - m.delay_s) * m.rate_hz + 1e-9))
            ts = k / m.rate_hz
        if k != self._k or self._out is None:
            dt = 1.0 / m.rate_hz if m.rate_hz is not None else max(1e-3, t - self._out_t)
            self._k = k
            # the state at the sample time (without delay: the newest, at most one vehicle step after it)
            self._out = self._sample(ts, self._state_at(ts) if m.delay_s > 0.0 else self._hist[-1][1], dt)
            self._out_t = ts
        return self._out_t, self._out

    def _sample(self, ts: float, s: VehicleState, dt: float) -> VehicleState:
        m = self.m
        n = self.rng.standard_normal(15)  # one draw per sample: walks (6), white p, v (6), attitude (3)
        self._pu, self._pw = _smooth_walk(self._pu, self._pw, m.pos_walk_m, m.pos_walk_tau_s, dt, n[0:3])
        self._vu, self._vw = _smooth_walk(self._vu, self._vw, self._vel_walk, m.vel_walk_tau_s, dt, n[3:6])
        p = s.p + self._pw + self._pos_noise * n[6:9]
        v = s.v + self._vw + m.vel_noise_m_s * n[9:12]
        if self._coupled_on:  # the coupled wander and its derivative (drawn only when on: others keep their noise)
            cw0 = self._cw
            self._cu, self._cw = _smooth_walk(self._cu, self._cw, self._coupled, m.coupled_walk_tau_s, dt,
                                              self.rng.standard_normal(3))
            p = p + self._cw
            v = v + (self._cw - cw0) / dt
        q = s.q
        if m.att_noise_rad > 0:  # q (x) exp(e / 2), first order, renormalized: a small random rotation
            q = quat_normalize(quat_mul(q, _small_rotation(0.5 * m.att_noise_rad * n[12:15])))
        w_ = s.w + self._gyro * self.rng.standard_normal(3) if self._gyro_on else s.w
        if self._att_walk_on:  # exp(a / 2) (x) q: the wander a rotates the estimate about the world axes
            self._au, self._aw = _smooth_walk(self._au, self._aw, self._att_walk, m.att_walk_tau_s, dt,
                                              self.rng.standard_normal(3))
            q = quat_normalize(quat_mul(_small_rotation(0.5 * self._aw), q))
        if ts < m.boot_s:  # dead reckoning before the GPS fusion: the horizontal position drifts away
            p = p + self._drift_dir * (m.boot_drift_m_s * ts)
        elif not self._fused:
            self._fused = True
            self.fused_at = ts
            self.reset_counter += 4
        return VehicleState(ts, p, v, q, w_)


__all__ = ["EstimatorModel", "Estimator"]
