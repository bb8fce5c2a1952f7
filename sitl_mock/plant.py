"""The true vehicle: a rigid-body quadrotor integrated with fixed-step RK4 (numba kernels, thin Python shell).

Model (world NED, gravity +z; body FRD; quaternion [x, y, z, w] body->NED, see offboard/math/rotations.py)::

    p_dot = v
    m v_dot = m g e3 - T R_bi(Q) e3 + F_drag + d(t)
    Q_dot = 0.5 Q (x) [Omega; 0]
    I Omega_dot = M - Omega x (I Omega)

* Ideal mode (``params.motors is None``, the paper's plant): ``step(dt, thrust_n=T, torque_nm=M)`` applies T and
  M exactly (no limits, no lag, held constant over the step).
* With motors: ``step(dt, motor_cmd_n=f_cmd)``; each commanded thrust is clipped to [0, max_thrust_n] and the
  motor's thrust f_i follows ``tau_m f_i_dot = efficiency_i * f_cmd_i - f_i`` (integrated inside RK4 with the
  body).  T and M come from the mixer effectiveness (sitl_mock/mixer.py) applied to the actual f_i.
* Drag: ``F_drag = -R diag(drag_n_s_m) R^T (v - wind)``, linear, in body axes, on the air-relative velocity;
  angular damping ``-diag(angular_drag_n_m_s_rad) w`` in the rotational equation (PX4 SIH's SIH_KDW).
* Centre of gravity ``params.cog_offset_m`` = r (body FRD, from the rotors' centre, where T acts): the thrust
  adds the torque r x (0, 0, T) = (r_y T, -r_x T, 0) about the CoG (included in ``applied_torque_nm``).
* Disturbance ``d(t)`` [N, world]: a :class:`SinusoidalDisturbance` (evaluated inside the kernel, e.g.
  :data:`paper_disturbance`) or any callable ``t -> (3,)`` (sampled in Python at the RK4 stage times: slower).
* Wind: :class:`Wind`, constant mean plus first-order Gauss-Markov gusts, held constant over a physics step and
  deterministic given its seed (its random numbers are drawn in order from its own generator, so the result does
  not depend on how the simulation is chunked).
* Ground (``params.ground_z_m`` not None): after each step the vehicle is kept at NED z <= ground_z_m; on
  contact the downward velocity is zeroed and horizontal velocity and body rates decay with a 20 ms time
  constant.  ``on_ground``, ``last_impact_speed_m_s`` (vertical speed at the last touchdown), ``touchdowns``
  and ``crashed`` (touchdown faster than 2 m/s, or tilt > 90 deg within 0.5 m of the ground) are recorded.

The quaternion is renormalised after every step.  ``acceleration`` is the mean NED acceleration over the last
step, (v_new - v_old) / dt, so it includes the ground reaction.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sitl_mock.rotations import cross, quat_from_axis_angle, quat_mul, quat_normalize, rot_bi, tilt_angle
from flightdata.state import VehicleState
from sitl_mock.mixer import allocation_matrix, effectiveness_matrix
from sitl_mock.params import VehicleParams

# --- packed plant constants (pc) -------------------------------------------------------------------
PC_MASS = 0
PC_INERTIA = 1  # 3
PC_G = 4
PC_DRAG = 5  # 3
PC_GROUND = 8  # NaN: no ground
PC_HAS_MOTORS = 9
PC_TAU = 10
PC_FMAX = 11
PC_EFF = 12  # 4
PC_B = 16  # 16, effectiveness row-major
PC_A = 32  # 16, allocation (pinv of B) row-major
PC_CURVE = 48
PC_MDL = 49
PC_GROUND_TAU = 50
PC_CRASH_SPEED = 51
PC_CRASH_TILT = 52
PC_CRASH_HEIGHT = 53
PC_COG = 54  # 2: x, y of the centre of gravity from the rotors' centre [m] (z gives no thrust torque)
PC_ANG_DRAG = 56  # 3: angular damping [N m per rad/s], body axes (PX4 SIH: SIH_KDW)
N_PC = 59

# --- state vector (x) ---------------------------------------------------------------------------------
X_P = 0
X_V = 3
X_Q = 6
X_W = 10
X_M = 13  # 4 actual motor thrusts [N]
N_X = 17

# --- auxiliary outputs (aux) ----------------------------------------------------------------------------
AUX_T = 0
AUX_ON_GROUND = 1
AUX_IMPACT = 2
AUX_ACC = 3  # 3
AUX_THRUST = 6
AUX_TORQUE = 7  # 3
AUX_STEP = 10
AUX_TOUCHDOWNS = 11
AUX_CRASHED = 12
N_AUX = 13

# --- command (u) -------------------------------------------------------------------------------------------
U_MODE = 0  # 0: wrench (ideal), 1: motor thrusts held, 2: body rates through the rate loop (SimVehicle)
U_THRUST = 1
U_TORQUE = 2  # 3
U_MCMD = 5  # 4
U_RATES = 9  # 3
U_THRN = 12
N_U = 13
MODE_WRENCH = 0
MODE_MOTORS = 1
MODE_RATES = 2

# --- wind state (ws) ---------------------------------------------------------------------------------------
WS_MEAN = 0
WS_GUST = 3
WS_STD = 6
WS_TAU = 9
WS_IDX = 10
N_WS = 11

GROUND_DAMPING_TAU_S = 0.02
CRASH_IMPACT_SPEED_M_S = 2.0
CRASH_TILT_RAD = math.pi / 2.0
CRASH_HEIGHT_M = 0.5


def pack_plant_constants(params: VehicleParams) -> np.ndarray:
    pc = np.zeros(N_PC)
    pc[PC_MASS] = params.mass_kg
    pc[PC_INERTIA:PC_INERTIA + 3] = params.inertia_kg_m2
    pc[PC_G] = params.gravity_m_s2
    pc[PC_DRAG:PC_DRAG + 3] = params.drag_n_s_m
    pc[PC_ANG_DRAG:PC_ANG_DRAG + 3] = params.angular_drag_n_m_s_rad
    pc[PC_GROUND] = np.nan if params.ground_z_m is None else params.ground_z_m
    m = params.motors
    if m is not None:
        pc[PC_HAS_MOTORS] = 1.0
        pc[PC_TAU] = m.time_constant_s
        pc[PC_FMAX] = m.max_thrust_n
        pc[PC_EFF:PC_EFF + 4] = m.efficiency
        pc[PC_B:PC_B + 16] = effectiveness_matrix(m.arm_length_m, m.yaw_moment_coeff_m).ravel()
        pc[PC_A:PC_A + 16] = allocation_matrix(m.arm_length_m, m.yaw_moment_coeff_m).ravel()
        pc[PC_CURVE] = m.curve_factor
    if params.rate_loop is not None:
        pc[PC_MDL] = params.rate_loop.thr_mdl_fac
    pc[PC_GROUND_TAU] = GROUND_DAMPING_TAU_S
    pc[PC_CRASH_SPEED] = CRASH_IMPACT_SPEED_M_S
    pc[PC_CRASH_TILT] = CRASH_TILT_RAD
    pc[PC_CRASH_HEIGHT] = CRASH_HEIGHT_M
    pc[PC_COG:PC_COG + 2] = params.cog_offset_m[:2]
    return pc


# =================================================================================================
# kernels
# =================================================================================================
@njit(cache=True)
def _disturbance(dterms, dsamp, j, use_ds, t, out):
    """d(t) into out: sum of the sinusoid terms [axis, amp, omega, phase] plus sample j of dsamp if used."""
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    for k in range(dterms.shape[0]):
        ax = int(dterms[k, 0])
        out[ax] += dterms[k, 1] * np.sin(dterms[k, 2] * t + dterms[k, 3])
    if use_ds:
        for i in range(3):
            out[i] += dsamp[j, i]


@njit(cache=True)
def _deriv(x, pc, thrust, tx, ty, tz, target, dist, wind, out, tmp):
    """Time derivative of the 17-state x into out (tmp: >= 10 floats of scratch)."""
    q = x[X_Q:X_Q + 4]
    w = x[X_W:X_W + 3]
    r = rot_bi(q)
    m = pc[PC_MASS]
    if pc[PC_HAS_MOTORS] > 0.0:
        thrust = 0.0
        tx = 0.0
        ty = 0.0
        tz = 0.0
        tau_m = pc[PC_TAU]
        for i in range(4):
            fi = x[X_M + i]
            thrust += pc[PC_B + i] * fi
            tx += pc[PC_B + 4 + i] * fi
            ty += pc[PC_B + 8 + i] * fi
            tz += pc[PC_B + 12 + i] * fi
            out[X_M + i] = (target[i] - fi) / tau_m if tau_m > 0.0 else 0.0
    else:
        for i in range(4):
            out[X_M + i] = 0.0
    if pc[PC_COG] != 0.0 or pc[PC_COG + 1] != 0.0:  # thrust acting off the centre of gravity
        tx += pc[PC_COG + 1] * thrust
        ty -= pc[PC_COG] * thrust
    # drag on the air-relative velocity, body axes
    ax = x[X_V] - wind[0]
    ay = x[X_V + 1] - wind[1]
    az = x[X_V + 2] - wind[2]
    db = tmp[0:3]
    for j in range(3):
        db[j] = -pc[PC_DRAG + j] * (r[0, j] * ax + r[1, j] * ay + r[2, j] * az)
    inv_m = 1.0 / m
    for i in range(3):
        out[X_P + i] = x[X_V + i]
        fd = r[i, 0] * db[0] + r[i, 1] * db[1] + r[i, 2] * db[2]
        out[X_V + i] = -thrust * inv_m * r[i, 2] + (fd + dist[i]) * inv_m
    out[X_V + 2] += pc[PC_G]
    wq = tmp[3:7]
    wq[0] = w[0]
    wq[1] = w[1]
    wq[2] = w[2]
    wq[3] = 0.0
    qd = quat_mul(q, wq)
    for i in range(4):
        out[X_Q + i] = 0.5 * qd[i]
    iw = tmp[7:10]
    for i in range(3):
        iw[i] = pc[PC_INERTIA + i] * w[i]
    gyro = cross(w, iw)
    out[X_W] = (tx - gyro[0] - pc[PC_ANG_DRAG] * w[0]) / pc[PC_INERTIA]
    out[X_W + 1] = (ty - gyro[1] - pc[PC_ANG_DRAG + 1] * w[1]) / pc[PC_INERTIA + 1]
    out[X_W + 2] = (tz - gyro[2] - pc[PC_ANG_DRAG + 2] * w[2]) / pc[PC_INERTIA + 2]


@njit(cache=True)
def physics_step(x, aux, pc, u, dterms, dsamp, ds0, use_ds, ws, wnoise, dt, work):
    """Advance x by one RK4 step of dt with the command u held; ground contact, bookkeeping in aux.

    work: (7, N_X) scratch.  ds0: row of dsamp holding d(t) (then ds0+1: t+dt/2, ds0+2: t+dt).
    """
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xs = work[4]
    misc = work[5]
    target = misc[0:4]
    dist = misc[4:7]
    wind = misc[7:10]
    tmp = work[6]
    t = aux[AUX_T]
    has_motors = pc[PC_HAS_MOTORS] > 0.0
    thrust = u[U_THRUST]
    tx = u[U_TORQUE]
    ty = u[U_TORQUE + 1]
    tz = u[U_TORQUE + 2]
    if has_motors:
        fmax = pc[PC_FMAX]
        for i in range(4):
            c = u[U_MCMD + i]
            if not (c > 0.0):
                c = 0.0
            elif c > fmax:
                c = fmax
            target[i] = c * pc[PC_EFF + i]
            if pc[PC_TAU] <= 0.0:
                x[X_M + i] = target[i]
    for i in range(3):
        wind[i] = ws[WS_MEAN + i] + ws[WS_GUST + i]
    vz0 = x[X_V + 2]
    v0x = x[X_V]
    v0y = x[X_V + 1]
    # --- RK4 ---
    h = 0.5 * dt
    _disturbance(dterms, dsamp, ds0, use_ds, t, dist)
    _deriv(x, pc, thrust, tx, ty, tz, target, dist, wind, k1, tmp)
    for i in range(N_X):
        xs[i] = x[i] + h * k1[i]
    _disturbance(dterms, dsamp, ds0 + 1, use_ds, t + h, dist)
    _deriv(xs, pc, thrust, tx, ty, tz, target, dist, wind, k2, tmp)
    for i in range(N_X):
        xs[i] = x[i] + h * k2[i]
    _deriv(xs, pc, thrust, tx, ty, tz, target, dist, wind, k3, tmp)
    for i in range(N_X):
        xs[i] = x[i] + dt * k3[i]
    _disturbance(dterms, dsamp, ds0 + 2, use_ds, t + dt, dist)
    _deriv(xs, pc, thrust, tx, ty, tz, target, dist, wind, k4, tmp)
    s6 = dt / 6.0
    for i in range(N_X):
        x[i] += s6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    qn = quat_normalize(x[X_Q:X_Q + 4])
    for i in range(4):
        x[X_Q + i] = qn[i]
    # --- wind gusts: first-order Gauss-Markov, one draw per step ---
    gtau = ws[WS_TAU]
    if gtau > 0.0:
        a = np.exp(-dt / gtau)
        b = np.sqrt(max(0.0, 1.0 - a * a))
        idx = int(ws[WS_IDX])
        if idx >= wnoise.shape[0]:
            idx = 0  # never reached: the Python side keeps the buffer long enough
        for i in range(3):
            ws[WS_GUST + i] = a * ws[WS_GUST + i] + b * ws[WS_STD + i] * wnoise[idx, i]
        ws[WS_IDX] = idx + 1
    # --- ground ---
    gz = pc[PC_GROUND]
    if not np.isnan(gz):
        if x[X_P + 2] >= gz:
            if aux[AUX_ON_GROUND] == 0.0:
                vimp = x[X_V + 2]
                if vimp < 0.0:
                    vimp = 0.0
                aux[AUX_IMPACT] = vimp
                aux[AUX_TOUCHDOWNS] += 1.0
                if vimp > pc[PC_CRASH_SPEED]:
                    aux[AUX_CRASHED] = 1.0
            x[X_P + 2] = gz
            if x[X_V + 2] > 0.0:
                x[X_V + 2] = 0.0
            damp = np.exp(-dt / pc[PC_GROUND_TAU])
            x[X_V] *= damp
            x[X_V + 1] *= damp
            for i in range(3):
                x[X_W + i] *= damp
            aux[AUX_ON_GROUND] = 1.0
        else:
            aux[AUX_ON_GROUND] = 0.0
        if x[X_P + 2] > gz - pc[PC_CRASH_HEIGHT] and tilt_angle(x[X_Q:X_Q + 4]) > pc[PC_CRASH_TILT]:
            aux[AUX_CRASHED] = 1.0
    # --- bookkeeping ---
    aux[AUX_ACC] = (x[X_V] - v0x) / dt
    aux[AUX_ACC + 1] = (x[X_V + 1] - v0y) / dt
    aux[AUX_ACC + 2] = (x[X_V + 2] - vz0) / dt
    if has_motors:
        for j in range(4):
            s = 0.0
            for i in range(4):
                s += pc[PC_B + 4 * j + i] * x[X_M + i]
            if j == 0:
                aux[AUX_THRUST] = s
            else:
                aux[AUX_TORQUE + j - 1] = s
    else:
        aux[AUX_THRUST] = thrust
        aux[AUX_TORQUE] = tx
        aux[AUX_TORQUE + 1] = ty
        aux[AUX_TORQUE + 2] = tz
    if pc[PC_COG] != 0.0 or pc[PC_COG + 1] != 0.0:
        aux[AUX_TORQUE] += pc[PC_COG + 1] * aux[AUX_THRUST]
        aux[AUX_TORQUE + 1] -= pc[PC_COG] * aux[AUX_THRUST]
    aux[AUX_T] = t + dt
    aux[AUX_STEP] += 1.0


@njit(cache=True)
def plant_step_kernel(x, aux, pc, u, dterms, dsamp, use_ds, ws, wnoise, dt, work):
    physics_step(x, aux, pc, u, dterms, dsamp, 0, use_ds, ws, wnoise, dt, work)


# =================================================================================================
# disturbances, wind, sensor noise
# =================================================================================================
class SinusoidalDisturbance:
    """A world-frame force [N]: ``d_i(t) = offset_i + sum_k a_k sin(omega_k t + phi_k)`` over the terms on axis i.

    Evaluated inside the plant kernel (fast).  ``terms``: iterable of (axis 0..2, amplitude [N],
    omega [rad/s], phase [rad]).  Callable: ``d(t) -> ndarray(3)``.
    """

    def __init__(self, terms=(), offset_n=(0.0, 0.0, 0.0)):
        rows = [[float(a), float(amp), float(om), float(ph)] for a, amp, om, ph in terms]
        for r in rows:
            if int(r[0]) not in (0, 1, 2):
                raise ValueError(f"disturbance axis must be 0, 1 or 2, got {r[0]}")
        for i, o in enumerate(np.asarray(offset_n, dtype=float).reshape(3)):
            if o != 0.0:
                rows.append([float(i), float(o), 0.0, math.pi / 2.0])  # o * sin(pi/2) = o
        self.terms = np.array(rows, dtype=float).reshape(-1, 4)

    def __call__(self, t) -> np.ndarray:
        out = np.zeros(3)
        for ax, amp, om, ph in self.terms:
            out[int(ax)] += amp * math.sin(om * float(t) + ph)
        return out

    @classmethod
    def constant(cls, force_n) -> "SinusoidalDisturbance":
        return cls((), force_n)

    def scaled(self, k: float) -> "SinusoidalDisturbance":
        """The same disturbance with every amplitude (and offset) multiplied by k."""
        out = SinusoidalDisturbance()
        out.terms = self.terms.copy()
        out.terms[:, 1] *= float(k)
        return out

    def __repr__(self) -> str:
        return f"SinusoidalDisturbance({self.terms.tolist()})"


#: The paper's disturbance d(t) = [0.5 sin(0.5 t), 0.5 cos(0.5 t), 0.3] N (world frame).
paper_disturbance = SinusoidalDisturbance(
    [(0, 0.5, 0.5, 0.0), (1, 0.5, 0.5, math.pi / 2.0)], offset_n=(0.0, 0.0, 0.3)
)


class NormalStream:
    """Standard-normal triples drawn in order from one generator, buffered for the kernels."""

    def __init__(self, rng: np.random.Generator, block: int = 4096):
        self.rng = rng
        self.block = int(block)
        self.buf = rng.standard_normal((self.block, 3))

    def ensure(self, pos: int, need: int) -> int:
        """Make rows [pos, pos+need) available; returns the (possibly moved) position."""
        if pos + need <= self.buf.shape[0]:
            return pos
        rest = self.buf[pos:]
        self.buf = np.concatenate([rest, self.rng.standard_normal((max(self.block, need), 3))])
        return 0


class Wind:
    """Wind velocity (NED) [m/s]: constant ``mean_m_s`` plus first-order Gauss-Markov gusts.

    Each gust component is a stationary process with standard deviation ``gust_std_m_s`` and correlation
    time ``gust_time_constant_s``: g_{k+1} = a g_k + sigma sqrt(1 - a^2) n_k, a = exp(-dt / tau).  The initial
    gust is drawn from the stationary distribution.  Deterministic given ``seed``.  Give each plant its own Wind.
    """

    def __init__(self, mean_m_s=(0.0, 0.0, 0.0), gust_std_m_s=(0.0, 0.0, 0.0), gust_time_constant_s: float = 2.0,
                 *, seed: int = 0):
        std = np.asarray(gust_std_m_s, dtype=float).reshape(3)
        if np.any(std < 0) or not gust_time_constant_s > 0:
            raise ValueError("gust_std_m_s must be >= 0 and gust_time_constant_s > 0")
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self.state = np.zeros(N_WS)
        self.state[WS_MEAN:WS_MEAN + 3] = np.asarray(mean_m_s, dtype=float).reshape(3)
        self.state[WS_STD:WS_STD + 3] = std
        gusty = bool(np.any(std > 0))
        self.state[WS_TAU] = gust_time_constant_s if gusty else 0.0
        self.state[WS_GUST:WS_GUST + 3] = std * self._rng.standard_normal(3) if gusty else 0.0
        self.stream = NormalStream(self._rng) if gusty else None
        self._attached = False

    @property
    def mean_m_s(self) -> np.ndarray:
        return self.state[WS_MEAN:WS_MEAN + 3].copy()

    def velocity(self) -> np.ndarray:
        """Current wind velocity NED [m/s]."""
        return self.state[WS_MEAN:WS_MEAN + 3] + self.state[WS_GUST:WS_GUST + 3]

    def reserve(self, n_steps: int) -> np.ndarray:
        """Noise buffer with at least n_steps rows left at the current position (for the kernels)."""
        if self.stream is None:
            return _NO_NOISE
        self.state[WS_IDX] = self.stream.ensure(int(self.state[WS_IDX]), n_steps)
        return self.stream.buf


_NO_NOISE = np.zeros((1, 3))
_NO_TERMS = np.zeros((0, 4))


class SensorNoise:
    """White measurement noise (standard deviations), a constant gyro bias and a constant velocity bias, seeded.

    position_std_m, velocity_std_m_s: per axis NED; attitude_std_rad: per body axis, applied as a small
    rotation Q_meas = Q (x) exp(delta/2); gyro_std_rad_s, gyro_bias_rad_s: body rates; velocity_bias_m_s:
    NED, added to the velocity only (a velocity estimate that disagrees with the position's derivative, as
    PX4 EKF2's does by 0.1-0.3 m/s on PX4 SIH, docs/real_autopilots.md).  ``measure(state)``
    draws from its own generator; :class:`sitl_mock.vehicle.SimVehicle` also feeds the rate loop's gyro
    from a second stream of the same seed.
    """

    def __init__(self, position_std_m=0.0, velocity_std_m_s=0.0, attitude_std_rad=0.0, gyro_std_rad_s=0.0,
                 gyro_bias_rad_s=(0.0, 0.0, 0.0), velocity_bias_m_s=(0.0, 0.0, 0.0), *, seed: int = 0):
        self.position_std_m = np.broadcast_to(np.asarray(position_std_m, dtype=float), (3,)).copy()
        self.velocity_std_m_s = np.broadcast_to(np.asarray(velocity_std_m_s, dtype=float), (3,)).copy()
        self.attitude_std_rad = np.broadcast_to(np.asarray(attitude_std_rad, dtype=float), (3,)).copy()
        self.gyro_std_rad_s = np.broadcast_to(np.asarray(gyro_std_rad_s, dtype=float), (3,)).copy()
        self.gyro_bias_rad_s = np.asarray(gyro_bias_rad_s, dtype=float).reshape(3).copy()
        self.velocity_bias_m_s = np.asarray(velocity_bias_m_s, dtype=float).reshape(3).copy()
        for name in ("position_std_m", "velocity_std_m_s", "attitude_std_rad", "gyro_std_rad_s"):
            if np.any(getattr(self, name) < 0):
                raise ValueError(f"SensorNoise.{name} must be >= 0")
        self.seed = seed
        ss = np.random.SeedSequence(seed)
        meas, gyro = ss.spawn(2)
        self.rng = np.random.default_rng(meas)
        self.gyro_stream = NormalStream(np.random.default_rng(gyro))

    def spawn(self, seed: int) -> "SensorNoise":
        """The same noise model with streams seeded from (own seed, seed)."""
        return SensorNoise(self.position_std_m, self.velocity_std_m_s, self.attitude_std_rad, self.gyro_std_rad_s,
                           self.gyro_bias_rad_s, self.velocity_bias_m_s, seed=[*np.atleast_1d(self.seed).tolist(), int(seed)])

    def gyro(self, w) -> np.ndarray:
        return np.asarray(w, dtype=float) + self.gyro_bias_rad_s + self.gyro_std_rad_s * self.rng.standard_normal(3)

    def measure(self, state: VehicleState) -> VehicleState:
        """A noisy copy of a true state."""
        n = self.rng.standard_normal(12)
        p = state.p + self.position_std_m * n[0:3]
        v = state.v + self.velocity_bias_m_s + self.velocity_std_m_s * n[3:6]
        dth = self.attitude_std_rad * n[6:9]
        ang = float(np.linalg.norm(dth))
        q = state.q.copy()
        if ang > 0.0:
            q = quat_normalize(quat_mul(q, quat_from_axis_angle(dth, ang)))
        w = state.w + self.gyro_bias_rad_s + self.gyro_std_rad_s * n[9:12]
        return VehicleState(state.t, p, v, q, w)


# =================================================================================================
# the plant
# =================================================================================================
class Plant:
    """Fixed-step RK4 quadrotor.  See the module docstring for the model.

    ``initial``: the true initial state.  ``motor_thrust_n``: initial motor thrusts [N] (motors only); by
    default each motor starts at the hover share m g / 4 if the vehicle starts airborne, 0 on the ground, and
    the held command is the same (so an uncommanded airborne vehicle is in equilibrium).  In ideal mode the
    held command is likewise T = m g (airborne) or 0, torque 0.
    """

    def __init__(self, params: VehicleParams, initial: VehicleState, *, disturbance=None, wind: Wind | None = None,
                 motor_thrust_n=None):
        self.params = params
        self._pc = pack_plant_constants(params)
        x = np.zeros(N_X)
        x[X_P:X_P + 3] = initial.p
        x[X_V:X_V + 3] = initial.v
        x[X_Q:X_Q + 4] = quat_normalize(np.asarray(initial.q, dtype=float))
        x[X_W:X_W + 3] = initial.w
        self._x = x
        self._aux = np.zeros(N_AUX)
        self._aux[AUX_T] = float(initial.t)
        self._u = np.zeros(N_U)
        self._work = np.zeros((7, N_X))
        gz = params.ground_z_m
        airborne = True
        if gz is not None and x[X_P + 2] >= gz - 1e-9:
            x[X_P + 2] = gz
            if x[X_V + 2] > 0:
                x[X_V + 2] = 0.0
            self._aux[AUX_ON_GROUND] = 1.0
            airborne = False
        hover = params.mass_kg * params.gravity_m_s2
        if params.motors is not None:
            if motor_thrust_n is None:
                f0 = np.full(4, hover / 4.0 if airborne else 0.0)
            else:
                f0 = np.asarray(motor_thrust_n, dtype=float).reshape(4)
            x[X_M:X_M + 4] = f0 * np.asarray(params.motors.efficiency)
            self._u[U_MODE] = MODE_MOTORS
            self._u[U_MCMD:U_MCMD + 4] = f0
            b = self._pc[PC_B:PC_B + 16].reshape(4, 4)
            w = b @ x[X_M:X_M + 4]
            self._aux[AUX_THRUST] = w[0]
            self._aux[AUX_TORQUE:AUX_TORQUE + 3] = w[1:]
        else:
            self._u[U_MODE] = MODE_WRENCH
            self._u[U_THRUST] = hover if airborne else 0.0
            self._aux[AUX_THRUST] = self._u[U_THRUST]
        # disturbance
        self.disturbance = disturbance
        if disturbance is None:
            self._dterms, self._dfunc = _NO_TERMS, None
        elif isinstance(disturbance, SinusoidalDisturbance):
            self._dterms, self._dfunc = disturbance.terms, None
        elif callable(disturbance):
            self._dterms, self._dfunc = _NO_TERMS, disturbance
        else:
            raise TypeError("disturbance must be None, a SinusoidalDisturbance or a callable t -> force (3,) [N]")
        self._dsamp = np.zeros((3, 3))
        # wind
        if wind is None:
            wind = Wind()
        elif wind._attached:
            raise ValueError("this Wind object already drives another plant; give each plant its own Wind")
        wind._attached = True
        self.wind = wind
        self._ws = wind.state

    # -- stepping ----------------------------------------------------------------------------------
    def step(self, dt: float, thrust_n: float | None = None, torque_nm=None, *, motor_cmd_n=None) -> None:
        """Advance by dt [s] (one RK4 step).  Ideal: thrust_n [N] and torque_nm (3) [N m], applied exactly.
        With motors: motor_cmd_n (4) [N].  An omitted command keeps the previous one."""
        u = self._u
        if motor_cmd_n is not None:
            if self._pc[PC_HAS_MOTORS] == 0.0:
                raise ValueError("motor_cmd_n given but this vehicle has no motors (ideal plant)")
            u[U_MCMD:U_MCMD + 4] = motor_cmd_n
        if thrust_n is not None or torque_nm is not None:
            if self._pc[PC_HAS_MOTORS] != 0.0:
                raise ValueError("thrust_n/torque_nm act only on the ideal plant; with motors give motor_cmd_n "
                                 "(or use SimVehicle.command_torque, which goes through the mixer)")
            if thrust_n is not None:
                u[U_THRUST] = thrust_n
            if torque_nm is not None:
                u[U_TORQUE:U_TORQUE + 3] = torque_nm
        ws = self._ws
        if ws[WS_TAU] > 0.0:
            wnoise = self.wind.reserve(1)
        else:
            wnoise = _NO_NOISE
        if self._dfunc is None:
            plant_step_kernel(self._x, self._aux, self._pc, u, self._dterms, self._dsamp, False, ws, wnoise,
                              dt, self._work)
        else:
            t = self._aux[AUX_T]
            d = self._dsamp
            d[0] = self._dfunc(t)
            d[1] = self._dfunc(t + 0.5 * dt)
            d[2] = self._dfunc(t + dt)
            plant_step_kernel(self._x, self._aux, self._pc, u, self._dterms, d, True, ws, wnoise, dt, self._work)

    def _disturbance_samples(self, n: int, dt: float) -> tuple[np.ndarray, bool]:
        """d(t) at the 2n+1 half-step times of the next n steps (generic callables), for SimVehicle."""
        if self._dfunc is None:
            return self._dsamp, False
        t0 = self._aux[AUX_T]
        out = np.empty((2 * n + 1, 3))
        for j in range(2 * n + 1):
            out[j] = self._dfunc(t0 + 0.5 * dt * j)
        return out, True

    # -- outputs ------------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return float(self._aux[AUX_T])

    @property
    def state(self) -> VehicleState:
        """A copy of the true state."""
        x = self._x
        return VehicleState(float(self._aux[AUX_T]), x[0:3].copy(), x[3:6].copy(), x[6:10].copy(), x[10:13].copy())

    def measure(self, noise: SensorNoise | None = None) -> VehicleState:
        """The state as a sensor suite would report it (noise None: the true state)."""
        return self.state if noise is None else noise.measure(self.state)

    @property
    def acceleration(self) -> np.ndarray:
        """Mean NED acceleration over the last step [m/s^2]."""
        return self._aux[AUX_ACC:AUX_ACC + 3].copy()

    @property
    def motor_thrust_n(self) -> np.ndarray:
        """Actual per-motor thrusts [N] (zeros on the ideal plant)."""
        return self._x[X_M:X_M + 4].copy()

    @property
    def motor_command_n(self) -> np.ndarray:
        return self._u[U_MCMD:U_MCMD + 4].copy()

    @property
    def applied_thrust_n(self) -> float:
        """Collective thrust acting at the end of the last step [N]."""
        return float(self._aux[AUX_THRUST])

    @property
    def state_vector(self) -> np.ndarray:
        """A read-only view of the true state [p(3), v(3), q(4), w(3)] (NED/FRD, scalar-last): copy to keep."""
        v = self._x[0:13]
        v.flags.writeable = False
        return v

    @property
    def applied_torque_nm(self) -> np.ndarray:
        return self._aux[AUX_TORQUE:AUX_TORQUE + 3].copy()

    @property
    def on_ground(self) -> bool:
        return bool(self._aux[AUX_ON_GROUND] > 0.5)

    @property
    def last_impact_speed_m_s(self) -> float:
        """Downward speed at the last touchdown [m/s] (0 before any)."""
        return float(self._aux[AUX_IMPACT])

    @property
    def touchdowns(self) -> int:
        return int(self._aux[AUX_TOUCHDOWNS])

    @property
    def crashed(self) -> bool:
        return bool(self._aux[AUX_CRASHED] > 0.5)

    @property
    def steps(self) -> int:
        return int(self._aux[AUX_STEP])

    # -- fault injection ------------------------------------------------------------------------------
    @property
    def mass_kg(self) -> float:
        return float(self._pc[PC_MASS])

    @mass_kg.setter
    def mass_kg(self, kg: float) -> None:
        if not kg > 0:
            raise ValueError(f"mass must be > 0, got {kg}")
        self._pc[PC_MASS] = kg

    @property
    def motor_efficiency(self) -> np.ndarray:
        return self._pc[PC_EFF:PC_EFF + 4].copy()

    @motor_efficiency.setter
    def motor_efficiency(self, eff) -> None:
        e = np.asarray(eff, dtype=float).reshape(4)
        if np.any(e < 0) or np.any(e > 1):
            raise ValueError(f"motor efficiency must be in [0, 1], got {e}")
        if self._pc[PC_HAS_MOTORS] == 0.0:
            raise ValueError("the ideal plant has no motors")
        self._pc[PC_EFF:PC_EFF + 4] = e

    def hover_thrust_n(self) -> float:
        return self.mass_kg * float(self._pc[PC_G])


__all__ = ["Plant", "SinusoidalDisturbance", "paper_disturbance", "Wind", "SensorNoise", "physics_step"]
