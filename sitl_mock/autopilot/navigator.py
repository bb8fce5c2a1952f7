"""The autopilots' own flight control: position hold, take-off, landing, return, and the land detector.

Everything here produces what an offboard client would send: body rates [rad/s] and a normalized collective
in [0, 1], applied with ``SimVehicle.command_rates`` -- so the autopilot's own modes fly through exactly the
same emulated rate loop, mixer and motor path as offboard body-rate setpoints.

* :class:`Navigator` -- PX4's mc_pos_control + mc_att_control for the hold / take-off / land / return modes
  (and ArduPilot's GUIDED position control, LOITER, LAND, RTL), with the mock's own
  :class:`PositionControl` in the spirit of PX4's ``PositionControl``: position P -> velocity setpoint (plus
  feed-forward) limited to MPC_XY_VEL_MAX / MPC_Z_VEL_MAX_UP / _DN -> velocity PID -> acceleration -> a
  collective thrust vector normalized by the hover throttle (MPC_THR_HOVER: the hover throttle holds 1 g),
  tilt-limited to MPC_TILTMAX_AIR and clamped to [MPC_THR_MIN, MPC_THR_MAX] -> attitude setpoint (thrust
  direction + yaw) -> attitude P (MC_*_P) -> body rates limited to MC_*RATE_MAX.  References are smoothed by a
  speed- and acceleration-limited "carrot" (see :func:`slew`), so a far goal never asks the position loop for
  more than the personality's cruise / climb / descent speed and MPC_ACC_HOR / MPC_ACC_UP_MAX / _DOWN_MAX.
* :class:`VerticalController` -- climb-rate demand -> collective at the current tilt (ArduPilot's
  SET_ATTITUDE_TARGET climb-rate mode, PX4 ALTCTL, ArduPilot ALT_HOLD).  The z target is integrated from the
  demand, so 0 m/s holds altitude.
* :func:`attitude_rates` -- the attitude P law (PX4 mc_att_control / ArduPilot's angle P) for attitude
  setpoints: rate = K * 2 q_err (shorter way round) + feed-forward, limited.
* :class:`LandDetector` -- "landed" after ``trigger_s`` of ground contact (from the plant), small vertical speed
  and a low collective command (PX4 land_detector: LNDMC_TRIG_TIME, the low-thrust threshold
  MPC_THR_MIN + 0.3 (MPC_THR_HOVER - MPC_THR_MIN)); leaving the ground clears it immediately.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from flightdata.state import VehicleState
from sitl_mock.rotations import quat_conj, quat_from_axis_angle, quat_from_yaw, quat_mul, quat_normalize, \
    quat_to_euler, rot_bi


def yaw_of(q) -> float:
    return float(quat_to_euler(np.asarray(q, dtype=float))[2])


def level_quat(yaw: float) -> np.ndarray:
    return quat_from_yaw(float(yaw))


def slew(p: np.ndarray, v: np.ndarray, goal: np.ndarray, vmax: float, amax: float, dt: float):
    """One step of a reference that moves towards goal at most at vmax, accelerating at most at amax and
    braking so as to stop on the goal (v = min(vmax, sqrt(2 a d)) towards it).  Returns (p, v) (new arrays)."""
    d = goal - p
    dist = float(np.linalg.norm(d))
    if dist > 1e-9:
        v_des = d / dist * min(vmax, math.sqrt(2.0 * amax * dist))
    else:
        v_des = np.zeros_like(v)
    dv = v_des - v
    n = float(np.linalg.norm(dv))
    lim = amax * dt
    if n > lim:
        dv = dv * (lim / n)
    v_new = v + dv
    step = v_new * dt
    if dist <= float(np.linalg.norm(step)) + 1e-6 and float(np.linalg.norm(v_new)) <= 2.0 * lim + 1e-6:
        return goal.copy(), np.zeros_like(v)
    return p + step, v_new


def attitude_rates(q, q_sp, gains, rate_max, w_ff=None) -> np.ndarray:
    """Body rates [rad/s] that turn attitude q towards q_sp (both [x, y, z, w] body->NED): K * 2 q~ with
    q~ = q^-1 (x) q_sp taken the shorter way round, plus the setpoint's body-rate feed-forward, clamped."""
    qe = quat_mul(quat_conj(np.asarray(q, dtype=float)), np.asarray(q_sp, dtype=float))
    if qe[3] < 0.0:
        qe = -qe
    r = 2.0 * np.asarray(gains, dtype=float) * qe[:3]
    if w_ff is not None:
        r = r + rot_bi(qe) @ np.asarray(w_ff, dtype=float)
    lim = np.asarray(rate_max, dtype=float)
    return np.clip(r, -lim, lim)


def integrate_attitude(q, w_body, dt: float) -> np.ndarray:
    """q advanced by body rate w for dt (the attitude target ArduPilot integrates from rate inputs)."""
    w = np.asarray(w_body, dtype=float)
    n = float(np.linalg.norm(w))
    if n < 1e-12:
        return np.asarray(q, dtype=float).copy()
    return quat_normalize(quat_mul(np.asarray(q, dtype=float), quat_from_axis_angle(w, n * dt)))


# =================================================================================================
# position control
# =================================================================================================
@dataclass(frozen=True)
class HoverThrust:
    """PX4's normalisation of the collective: thrust [N] = throttle * m g / hover_throttle (linear, as
    mc_pos_control assumes: the hover throttle MPC_THR_HOVER / MOT_THST_HOVER holds the weight)."""

    hover_throttle: float
    mass_kg: float
    gravity: float

    @property
    def max_thrust_n(self) -> float:
        return self.mass_kg * self.gravity / self.hover_throttle

    def to_normalized(self, thrust_n: float) -> float:
        """Newtons -> throttle in [0, 1] (NaN and negatives -> 0)."""
        if not thrust_n > 0.0:
            return 0.0
        return min(1.0, thrust_n / self.max_thrust_n)


@dataclass(frozen=True)
class PosGains:
    """mc_pos_control / mc_att_control gains: pos_p [1/s] (MPC_XY_P, MPC_Z_P); vel_p [1/s], vel_i [1/s^2],
    vel_d [-] (MPC_XY_VEL_*_ACC, MPC_Z_VEL_*_ACC: acceleration per m/s of error); vel_i_max [m/s^2];
    att_p [1/s] (MC_ROLL_P, MC_PITCH_P, MC_YAW_P)."""

    pos_p: tuple[float, float, float] = (0.95, 0.95, 1.0)
    vel_p: tuple[float, float, float] = (1.8, 1.8, 4.0)
    vel_i: tuple[float, float, float] = (0.4, 0.4, 2.0)
    vel_d: tuple[float, float, float] = (0.2, 0.2, 0.0)
    vel_i_max: float = 5.0
    vel_d_cutoff_hz: float = 5.0
    att_p: tuple[float, float, float] = (4.0, 4.0, 2.8)


def thrust_to_attitude(thr_ned: np.ndarray, yaw: float) -> np.ndarray:
    """The attitude [x, y, z, w] whose body -z points along the thrust vector thr_ned (NED) with heading yaw:
    body z = -thr/|thr|; body x = (yaw direction's right-hand vector) x body z, normalized; body y = z x x."""
    n = float(np.linalg.norm(thr_ned))
    z_b = np.array([0.0, 0.0, 1.0]) if n < 1e-9 else -thr_ned / n
    y_c = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    x_b = np.cross(y_c, z_b)
    nx = float(np.linalg.norm(x_b))
    if nx < 1e-9:  # thrust horizontal along the heading: keep a level x
        x_b = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    else:
        x_b = x_b / nx
    y_b = np.cross(z_b, x_b)
    r = np.column_stack([x_b, y_b, z_b])
    return _quat_from_matrix(r)


def _quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """Rotation matrix (body -> NED) -> [x, y, z, w] with w >= 0 (largest-component branch)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = np.array([(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s])
    else:
        i = int(np.argmax([r[0, 0], r[1, 1], r[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1e-12, 1.0 + r[i, i] - r[j, j] - r[k, k]))
        q = np.zeros(4)
        q[i] = 0.25 * s
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
        q[3] = (r[k, j] - r[j, k]) / s
    if q[3] < 0.0:
        q = -q
    return q / float(np.linalg.norm(q))


class PositionControl:
    """PX4-style cascaded position -> velocity -> acceleration -> thrust-vector -> attitude -> rate law.

    Pure: :meth:`update` takes the state and the reference (p, v, a NED, yaw, yaw rate) and returns
    (body rates [rad/s], normalized collective, attitude setpoint [x, y, z, w]).  Limits: ``vel_max`` =
    (horizontal, up, down) [m/s] on the velocity setpoint; ``tilt_max_rad``; ``thr_min``/``thr_max``
    (normalized); ``rate_max_rad_s``.  The hover throttle means 1 g of acceleration.
    """

    def __init__(self, gains: PosGains, hover: HoverThrust, *, vel_max=(12.0, 3.0, 1.5), tilt_max_rad=0.785,
                 thr_min=0.12, thr_max=1.0, rate_max_rad_s=(3.84, 3.84, 3.49)):
        self.gains, self.hover = gains, hover
        self.vel_max = tuple(float(x) for x in vel_max)
        self.tilt_max_rad, self.thr_min, self.thr_max = float(tilt_max_rad), float(thr_min), float(thr_max)
        self.rate_max_rad_s = tuple(float(x) for x in rate_max_rad_s)
        self.vel_int = np.zeros(3)
        self._v_prev: np.ndarray | None = None
        self._dv_filt = np.zeros(3)

    def reset(self) -> None:
        self.vel_int[:] = 0.0
        self._v_prev = None
        self._dv_filt[:] = 0.0

    def velocity_setpoint(self, p, p_ref, v_ref) -> np.ndarray:
        """v_sp = pos_p (p_ref - p) + v_ref, horizontal norm limited to vel_max[0], z to [-up, +down]."""
        g = self.gains
        v_sp = np.asarray(g.pos_p) * (p_ref - p) + v_ref
        h = float(np.hypot(v_sp[0], v_sp[1]))
        if h > self.vel_max[0]:
            v_sp[:2] *= self.vel_max[0] / h
        v_sp[2] = min(self.vel_max[2], max(-self.vel_max[1], v_sp[2]))
        return v_sp

    def update(self, state: VehicleState, p_ref, v_ref, a_ref, yaw: float, yaw_rate: float, dt: float,
               *, position: bool = True):
        """One step at period dt [s].  ``position=False``: velocity control only (v_ref is the setpoint)."""
        g, gv = self.gains, self.hover.gravity
        p, v = np.asarray(state.p, dtype=float), np.asarray(state.v, dtype=float)
        v_sp = self.velocity_setpoint(p, np.asarray(p_ref, float), np.asarray(v_ref, float)) if position \
            else np.asarray(v_ref, dtype=float).copy()
        if not position:
            h = float(np.hypot(v_sp[0], v_sp[1]))
            if h > self.vel_max[0]:
                v_sp[:2] *= self.vel_max[0] / h
            v_sp[2] = min(self.vel_max[2], max(-self.vel_max[1], v_sp[2]))
        # velocity PID -> acceleration setpoint (D on the measured acceleration, low-passed)
        if self._v_prev is None:
            self._v_prev = v.copy()
        alpha = dt / (dt + 1.0 / (2.0 * math.pi * g.vel_d_cutoff_hz))
        self._dv_filt += alpha * ((v - self._v_prev) / dt - self._dv_filt)
        self._v_prev = v.copy()
        e = v_sp - v
        acc = np.asarray(g.vel_p) * e + self.vel_int - np.asarray(g.vel_d) * self._dv_filt + np.asarray(a_ref)
        rates, collective, q_sp, tilt_limited, sat_hi, sat_lo = self._thrust(state, acc, yaw, yaw_rate)
        # integrator with anti-windup: stop integrating z into the saturated side, xy when tilt-limited
        ii = np.asarray(g.vel_i) * e * dt
        if (sat_hi and e[2] < 0.0) or (sat_lo and e[2] > 0.0):
            ii[2] = 0.0
        if tilt_limited:
            ii[:2] = 0.0
        self.vel_int = np.clip(self.vel_int + ii, -g.vel_i_max, g.vel_i_max)
        return rates, collective, q_sp

    def acceleration(self, state: VehicleState, a_sp, yaw: float, yaw_rate: float = 0.0):
        """Acceleration setpoint a_sp [m/s^2, NED, gravity excluded] alone (PX4 offboard acceleration control):
        the thrust vector that gives it, tilt- and thrust-limited -> (rates, collective, attitude setpoint)."""
        a = np.asarray(a_sp, dtype=float)
        if not np.all(np.isfinite(a)):
            a = np.zeros(3)
        return self._thrust(state, a, yaw, yaw_rate)[:3]

    def _thrust(self, state: VehicleState, acc: np.ndarray, yaw: float, yaw_rate: float):
        g, gv = self.gains, self.hover.gravity
        # thrust direction from the horizontal acceleration and 1 g up, tilt-limited
        z_b = np.array([-acc[0], -acc[1], gv])
        z_b /= float(np.linalg.norm(z_b))
        tilt = math.acos(min(1.0, z_b[2]))
        if tilt > self.tilt_max_rad:
            hdir = z_b[:2] / max(1e-12, float(np.hypot(z_b[0], z_b[1])))
            z_b = np.array([hdir[0] * math.sin(self.tilt_max_rad), hdir[1] * math.sin(self.tilt_max_rad),
                            math.cos(self.tilt_max_rad)])
        # collective so that the vertical component gives acc[2] (hover throttle = 1 g)
        hov = self.hover.hover_throttle
        thr_z = acc[2] * hov / gv - hov  # NED: negative = up
        collective = -thr_z / z_b[2]
        sat_hi, sat_lo = collective >= self.thr_max, collective <= self.thr_min
        collective = min(self.thr_max, max(self.thr_min, collective))
        thr_vec = -z_b * collective
        q_sp = thrust_to_attitude(thr_vec, yaw)
        w_ff = rot_bi(q_sp).T @ np.array([0.0, 0.0, yaw_rate])  # world yaw rate in setpoint body axes
        rates = attitude_rates(state.q, q_sp, g.att_p, self.rate_max_rad_s, w_ff)
        return rates, float(collective), q_sp, tilt > self.tilt_max_rad, sat_hi, sat_lo


@dataclass(frozen=True)
class NavConfig:
    """The limits and gains a personality gives its navigator (see px4.py / ardupilot.py for the values)."""

    hover_throttle: float
    gains: PosGains
    rate_hz: float = 250.0
    thr_min: float = 0.12  # normalized collective limits in flight
    thr_max: float = 1.0
    tilt_max_rad: float = math.radians(45.0)
    rate_max_rad_s: tuple[float, float, float] = (math.radians(220.0), math.radians(220.0), math.radians(200.0))
    xy_speed: float = 5.0  # m/s: cruise speed of goto()
    up_speed: float = 3.0  # m/s
    down_speed: float = 1.5  # m/s
    xy_vel_max: float = 12.0  # m/s: MPC_XY_VEL_MAX, the limit on any horizontal velocity setpoint
    up_vel_max: float = 3.0  # m/s: MPC_Z_VEL_MAX_UP
    down_vel_max: float = 1.5  # m/s: MPC_Z_VEL_MAX_DN
    xy_accel: float = 2.0  # m/s^2: acceleration of the reference
    z_accel: float = 1.5
    ground_cut_s: float = 0.5  # land(): ramp the collective to zero over this time after ground contact


class Navigator:
    """Reference generation + :class:`PositionControl` for the autopilot's position-controlled modes.

    Use: set a goal with :meth:`hold`, :meth:`goto`, :meth:`takeoff`, :meth:`land`, :meth:`set_velocity`
    (each keeps the current reference, so switching is bumpless), then call :meth:`update` at ``rate_hz``.
    """

    def __init__(self, vehicle, cfg: NavConfig):
        self.vehicle = vehicle
        self.mass_kg = float(vehicle.params.mass_kg)  # the autopilot knows its own airframe
        self.gravity = float(vehicle.params.gravity_m_s2)
        self.inertia = tuple(float(x) for x in vehicle.params.inertia_kg_m2)
        self.ctl: PositionControl | None = None
        self.configure(cfg)
        self._p_ref = np.zeros(3)
        self._v_ref = np.zeros(3)
        self._a_ref = np.zeros(3)
        self._goal = np.zeros(3)
        self._h_mode = "goal"  # "goal" | "vel"
        self._v_mode = "goal"
        self._v_cmd = np.zeros(3)
        self._yaw = 0.0
        self._yaw_rate = 0.0
        self._speeds = (cfg.xy_speed, cfg.up_speed, cfg.down_speed)
        self._landing = False
        self._contact_t: float | None = None
        self._started = False
        self.last_thrust = 0.0
        self.last_rates = np.zeros(3)
        self.last_q_d = np.array([0.0, 0.0, 0.0, 1.0])

    # -- configuration -----------------------------------------------------------------------------
    def configure(self, cfg: NavConfig) -> None:
        """(Re)build the thrust normalisation and the position controller from cfg, keeping its integrator."""
        self.cfg = cfg
        self.thrust_model = HoverThrust(cfg.hover_throttle, self.mass_kg, self.gravity)
        old = self.ctl
        self.ctl = PositionControl(cfg.gains, self.thrust_model,
                                   vel_max=(cfg.xy_vel_max, cfg.up_vel_max, cfg.down_vel_max),
                                   tilt_max_rad=cfg.tilt_max_rad, thr_min=cfg.thr_min, thr_max=cfg.thr_max,
                                   rate_max_rad_s=cfg.rate_max_rad_s)
        if old is not None:
            self.ctl.vel_int[:] = old.vel_int

    @property
    def dt(self) -> float:
        return 1.0 / self.cfg.rate_hz

    def reset(self, state: VehicleState) -> None:
        """Forget integrators and restart the reference at the current state (e.g. at take-off)."""
        self.ctl.reset()
        self._p_ref = state.p.copy()
        self._v_ref = np.zeros(3)
        self._started = True

    def _begin(self, state: VehicleState, *, keep_velocity: bool = True) -> None:
        if not self._started:
            self.reset(state)
        self._p_ref = state.p.copy()
        self._v_ref = state.v.copy() if keep_velocity else np.zeros(3)
        self._landing = False
        self._contact_t = None
        self._yaw_rate = 0.0

    # -- goals -----------------------------------------------------------------------------------------
    def hold(self, state: VehicleState, yaw: float | None = None) -> None:
        """Brake to a stop and hold (PX4 Hold / Position with centred sticks, ArduPilot LOITER / GUIDED)."""
        self._begin(state)
        a_xy, a_z = self.cfg.xy_accel, self.cfg.z_accel
        v = state.v
        stop = state.p.copy()
        stop[:2] += v[:2] * float(np.linalg.norm(v[:2])) / (2.0 * a_xy)
        stop[2] += v[2] * abs(v[2]) / (2.0 * a_z)
        self._goal = stop
        self._h_mode = self._v_mode = "goal"
        self._speeds = (self.cfg.xy_speed, self.cfg.up_speed, self.cfg.down_speed)
        self._yaw = yaw_of(state.q) if yaw is None else float(yaw)

    def goto(self, goal, *, xy_speed=None, up_speed=None, down_speed=None, yaw=None) -> None:
        """Fly the reference to goal (NED) at the given (or configured) speeds; keeps the current reference."""
        self._goal = np.asarray(goal, dtype=float).copy()
        self._h_mode = self._v_mode = "goal"
        self._landing = False
        self._speeds = (self.cfg.xy_speed if xy_speed is None else float(xy_speed),
                        self.cfg.up_speed if up_speed is None else float(up_speed),
                        self.cfg.down_speed if down_speed is None else float(down_speed))
        if yaw is not None:
            self._yaw = float(yaw)

    def takeoff(self, state: VehicleState, z_target: float, speed: float) -> None:
        """Climb vertically to NED z_target at speed, holding the current horizontal position and heading."""
        self.reset(state)
        self._begin(state, keep_velocity=False)
        self._yaw = yaw_of(state.q)
        self.goto([state.p[0], state.p[1], z_target], up_speed=speed, down_speed=speed)

    def land(self, state: VehicleState, speed: float, xy=None) -> None:
        """Descend at speed over xy (default: here) until the ground; then ramp the collective down."""
        if not self._started:
            self.reset(state)
        self._goal = np.array([*(state.p[:2] if xy is None else xy), state.p[2]], dtype=float)
        self._h_mode, self._v_mode = "goal", "vel"
        self._v_cmd = np.array([0.0, 0.0, float(speed)])
        self._landing = True
        self._contact_t = None

    def set_land_speed(self, speed: float) -> None:
        """Change the descent speed of a land() in progress."""
        if self._landing:
            self._v_cmd[2] = float(speed)

    def set_velocity(self, state: VehicleState, v_ned, yaw=None, yaw_rate=None) -> None:
        """Velocity control (offboard / GUIDED velocity setpoints): the reference moves at v_ned."""
        if not self._started:
            self.reset(state)
        if self._h_mode != "vel" or self._v_mode != "vel":
            self._p_ref = state.p.copy()
        v = np.asarray(v_ned, dtype=float).copy()
        h = float(np.hypot(v[0], v[1]))
        if h > self.cfg.xy_vel_max:  # MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP / _DN bound any velocity setpoint
            v[:2] *= self.cfg.xy_vel_max / h
        v[2] = min(self.cfg.down_vel_max, max(-self.cfg.up_vel_max, v[2]))
        self._v_cmd = v
        self._h_mode = self._v_mode = "vel"
        self._landing = False
        if yaw is not None:
            self._yaw = float(yaw)
        self._yaw_rate = 0.0 if yaw_rate is None else float(yaw_rate)

    def set_yaw(self, yaw: float | None = None, yaw_rate: float | None = None) -> None:
        if yaw is not None:
            self._yaw = float(yaw)
        self._yaw_rate = 0.0 if yaw_rate is None else float(yaw_rate)

    @property
    def goal(self) -> np.ndarray:
        return self._goal.copy()

    @property
    def reference(self) -> np.ndarray:
        return self._p_ref.copy()

    def goal_reached(self, state: VehicleState, tol_m: float = 0.15) -> bool:
        """The reference is on the goal and the vehicle within tol_m of it."""
        return (self._h_mode == "goal" and self._v_mode == "goal"
                and float(np.linalg.norm(self._p_ref - self._goal)) < 1e-6
                and float(np.linalg.norm(state.p - self._goal)) < tol_m)

    # -- the loop ---------------------------------------------------------------------------------------
    def _advance_reference(self, state: VehicleState, dt: float) -> None:
        cfg = self.cfg
        xy_speed, up, dn = self._speeds
        v_prev = self._v_ref.copy()
        if self._h_mode == "goal":
            p, v = slew(self._p_ref[:2], self._v_ref[:2], self._goal[:2], xy_speed, cfg.xy_accel, dt)
        else:
            v = self._v_ref[:2] + np.clip(self._v_cmd[:2] - self._v_ref[:2], -cfg.xy_accel * dt, cfg.xy_accel * dt)
            p = self._p_ref[:2] + v * dt
            p = state.p[:2] + np.clip(p - state.p[:2], -1.0, 1.0)
        self._p_ref[:2], self._v_ref[:2] = p, v
        if self._v_mode == "goal":
            vmax = up if self._goal[2] < self._p_ref[2] else dn
            pz, vz = slew(self._p_ref[2:], self._v_ref[2:], self._goal[2:], vmax, cfg.z_accel, dt)
        else:
            vz = self._v_ref[2:] + np.clip(self._v_cmd[2:] - self._v_ref[2:], -cfg.z_accel * dt, cfg.z_accel * dt)
            pz = self._p_ref[2:] + vz * dt
            pz = state.p[2:] + np.clip(pz - state.p[2:], -1.0, 1.0)
        self._p_ref[2:], self._v_ref[2:] = pz, vz
        self._a_ref = (self._v_ref - v_prev) / dt
        if self._yaw_rate != 0.0:
            self._yaw = math.remainder(self._yaw + self._yaw_rate * dt, 2.0 * math.pi)

    def update(self, now: float, state: VehicleState, on_ground: bool = False) -> tuple[np.ndarray, float]:
        """One control step: (body rates [rad/s], normalized collective)."""
        if not self._started:
            self.reset(state)
        self._advance_reference(state, self.dt)
        rates, thrust, q_d = self.ctl.update(state, self._p_ref, self._v_ref, self._a_ref, self._yaw,
                                             self._yaw_rate, self.dt)
        if self._landing and on_ground:
            if self._contact_t is None:
                self._contact_t = now
            k = max(0.0, 1.0 - (now - self._contact_t) / max(self.cfg.ground_cut_s, 1e-3))
            thrust *= k
            self.ctl.reset()  # no windup against the ground
        elif self._landing:
            self._contact_t = None
        self.last_thrust, self.last_rates, self.last_q_d = thrust, rates, q_d
        return rates, thrust


# =================================================================================================
# climb-rate control (attitude given from elsewhere)
# =================================================================================================
class VerticalController:
    """Climb rate [m/s, up positive] -> normalized collective at the current tilt.

    z target integrated from the demand (kept within 1 m of the vehicle), then
    a_ned = vel_p (vz_sp - vz) + I,  vz_sp = -climb + pos_p (z_t - z),  T = m (g - a_ned) / cos(tilt).
    """

    def __init__(self, mass_kg: float, gravity: float, thrust_model: HoverThrust, *, pos_p: float = 1.0,
                 vel_p: float = 4.0, vel_i: float = 2.0, i_max: float = 5.0, thr_min: float = 0.05,
                 thr_max: float = 1.0):
        self.mass_kg, self.gravity = float(mass_kg), float(gravity)
        self.thrust_model = thrust_model
        self.pos_p, self.vel_p, self.vel_i, self.i_max = pos_p, vel_p, vel_i, i_max
        self.thr_min, self.thr_max = thr_min, thr_max
        self._z_t: float | None = None
        self._i = 0.0

    def reset(self, state: VehicleState | None = None) -> None:
        self._z_t = None if state is None else float(state.p[2])
        self._i = 0.0

    def update(self, climb_m_s: float, state: VehicleState, dt: float) -> float:
        z, vz = float(state.p[2]), float(state.v[2])
        if self._z_t is None:
            self._z_t = z
        self._z_t = z + min(1.0, max(-1.0, self._z_t - climb_m_s * dt - z))
        vz_sp = -climb_m_s + self.pos_p * (self._z_t - z)
        e = vz_sp - vz
        a_ned = self.vel_p * e + self._i
        c = max(0.5, float(rot_bi(np.asarray(state.q, dtype=float))[2, 2]))
        t_n = self.mass_kg * (self.gravity - a_ned) / c
        tmax = self.thrust_model.max_thrust_n
        lo, hi = self.thr_min * tmax, self.thr_max * tmax
        sat = (t_n <= lo and e < 0.0) or (t_n >= hi and e > 0.0)
        if not sat:
            self._i = min(self.i_max, max(-self.i_max, self._i + self.vel_i * e * dt))
        return self.thrust_model.to_normalized(min(hi, max(lo, t_n)))


# =================================================================================================
# land detection
# =================================================================================================
class LandDetector:
    """landed = ground contact, |vz| < vz_max and a low collective command, all held for trigger_s; cleared by
    leaving the ground or by a take-off collective (PX4: not "maybe landed" once the thrust is up)."""

    def __init__(self, trigger_s: float = 1.0, vz_max: float = 0.5):
        self.trigger_s = trigger_s
        self.vz_max = vz_max
        self.landed = True
        self._since: float | None = None

    def reset(self, landed: bool) -> None:
        self.landed = bool(landed)
        self._since = None

    def update(self, now: float, on_ground: bool, vz: float, thrust_cmd: float, low_thrust: float,
               takeoff_thrust: float = float("inf")) -> bool:
        """low_thrust: the collective below which the vehicle may be landed; takeoff_thrust: a command above
        it on the ground is a take-off in progress (not landed)."""
        if not on_ground or thrust_cmd > takeoff_thrust:
            self.landed = False
            self._since = None
            return False
        if abs(vz) < self.vz_max and thrust_cmd <= low_thrust:
            if self._since is None:
                self._since = now
            if now - self._since >= self.trigger_s - 1e-9:
                self.landed = True
        else:
            self._since = None
        return self.landed


def default_px4_gains(att_p=(4.0, 4.0, 2.8), xy_p=0.95, z_p=1.0, xy_vel=(1.8, 0.4, 0.2),
                      z_vel=(4.0, 2.0, 0.0)) -> PosGains:
    """PX4 mc_pos_control defaults (MPC_XY_P, MPC_Z_P, MPC_*_VEL_{P,I,D}_ACC) and MC_*_P."""
    return PosGains(pos_p=(xy_p, xy_p, z_p), vel_p=(xy_vel[0], xy_vel[0], z_vel[0]),
                    vel_i=(xy_vel[1], xy_vel[1], z_vel[1]), vel_d=(xy_vel[2], xy_vel[2], z_vel[2]),
                    vel_i_max=5.0, vel_d_cutoff_hz=5.0, att_p=tuple(float(x) for x in att_p))


__all__ = ["Navigator", "NavConfig", "PositionControl", "PosGains", "HoverThrust", "thrust_to_attitude", "VerticalController", "LandDetector", "attitude_rates", "integrate_attitude",
           "slew", "yaw_of", "level_quat", "default_px4_gains"]
