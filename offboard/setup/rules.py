"""Parameters in, scenario out: the written rules of ``offboard setup`` (docs/setup.md explains each one).

:func:`design` takes what an autopilot says about itself (a ``{name: value}`` dict of its parameters, see
:mod:`offboard.setup.params`) and an optional mass guess, and returns a :class:`Design`: the scenario mapping
(the shape of configs/*.yaml, ready for ``offboard fly``), what was read, what was assumed, and every derived
number with the rule that gave it.  Pure: no I/O, no clock.

The rules, in order (SI units; "norm" is the autopilot's normalized command):

1. Mass and size.  m = the mass guess, else M_ASSUMED_KG (stated; every force-like gain and the thrust model
   scale with m together, so the normalized commands do not depend on it and m_hat converges to the mass the
   hover throttle implies, in the same units).  Size prior (geometric similarity, anchored on PX4's reference
   SIH quad: 1 kg, 0.2 m moment arm, 0.025 kg m^2): moment arm l = L_REF (m/1 kg)^(1/3), radius of gyration
   r = R_REF (m/1 kg)^(1/3), I_xx = I_yy = m r^2, I_zz = IZZ_RATIO I_xx.
2. Thrust model: hover thrust m g at the hover throttle u_h (MPC_THR_HOVER / MOT_THST_HOVER), linear in the
   command because the autopilot linearizes its motors with THR_MDL_FAC / MOT_THST_EXPO: T_max = m g / u_h.
3. Limits: thrust [u_min, u_max] T_max (the autopilot's allocator keeps attitude authority when the collective
   saturates); tilt from MPC_TILTMAX_AIR / ANGLE_MAX; body-rate limits from
   MC_*RATE_MAX / ATC_RATE_*_MAX (ACRO_*_RATE when those are 0).
4. Inner loop per axis i (roll, pitch, yaw):
   PX4 (rate loop): alpha_i = angular acceleration of one unit of normalized torque: quad-X allocation,
   roll/pitch 2 sqrt(2) T_m l / I, yaw 4 T_m kappa / I_zz (T_m = T_max / 4, kappa = CA_ROTOR0_KM);
   rate-loop crossover w_i = K_i P_i alpha_i [rad/s]; the attitude bandwidth lambda_i = min(w_i / N_SEP,
   MC_*_P) (PX4's own attitude gain is what its rate loop was tuned to follow).
   ArduPilot (body rates integrated into an attitude target, the target's rate slewed at ATC_ACCEL_*_MAX =
   a_i): lambda_i = min(ATC_ANG_*_P, a_i / r_i) with r_i the rate limit (ATC_RATE_*_MAX, or ACRO_*_RATE when
   0, at most R_CMD_ARDUPILOT: a mission needs far less, and a lower limit buys bandwidth): a command that swings by up to r_i
   at bandwidth lambda_i slews at most lambda_i r_i <= a_i, so the shaping never lags the command (the
   limit cycle of a yaw loop tuned for an instant rate response).
   k_beta_i = 2 lambda_i (beta = -k_beta q~, q~ ~ theta / 2), at most K_BETA_MAX.
5. Position loop: bandwidth w_p = min(lambda_roll, lambda_pitch) / N_POS, damping ZETA: the closed loop
   e'' + (k_s/m) e' + (k_s/m) c e = 0 gives k_s = 2 ZETA w_p m [N s/m], c = w_p / (2 ZETA) [1/s].
6. Coupling and adaptation: k_q = m g / (COUPLING lambda_rp) [N] so that the coupling gain T/k_q at hover is
   COUPLING lambda_rp (1/8 of the bandwidth: the term feeds S straight into the rate command, and a quarter
   excited a 1.3-1.5 Hz roll/pitch mode on PX4 SIH); gamma = GAMMA_PER_KG m; mass bounds [m / 4, T_usable / g]
   without a mass guess (wide: the ASMC finds m_hat), [m / 2, min(2 m, T_usable / g)] with one, T_usable =
   HEADROOM x max thrust (the heaviest vehicle that still hovers with room to climb and steer); s_max,
   coupling_max as configs/paper_realistic.
7. Force-disturbance and drag estimates (docs/theory.md A13-A15): with d_hat' = gamma_d S the loop
   m S' = -k_s S + (d - d_hat) is second order, w_d = sqrt(gamma_d / m); damped at ZETA_D:
   gamma_d = m (k_s / m / (2 ZETA_D))^2 [kg/s^2]; the drag estimate learns as fast at V_DRAG = 0.71 m/s:
   gamma_drag = gamma_d / V_DRAG^2 = 2 gamma_d [kg/m^2]; bounds |d_hat| <= FORCE_SHARE m g, D_hat in [0, 2 m / 1 s].
8. Velocity consistency (docs/theory.md A17): a navigation filter's velocity and the derivative of its
   position differ (PX4 EKF2 on SIH: 0.1-0.3 m/s), which S = 0 turns into a position error |b| / c; the loop
   follows the position's derivative below 1 / (2 pi VELOCITY_TAU_S): velocity_tau_s = VELOCITY_TAU_S [s].
9. Heading consistency (docs/theory.md A18): the estimated heading turns beyond the gyro when the estimator
   corrects it (PX4 EKF2 on SIH: -0.1 rad in 0.3 s as the circle starts), and the yaw rate loop is the slowest
   inner loop; the command feeds that rate forward, low-passed: heading_tau_s = HEADING_TAU_S [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from offboard.setup.params import specs

G = 9.80665  # [m/s^2]
M_ASSUMED_KG = 1.0  # mass assumed without --mass-kg [kg]
L_REF_M = 0.20  # moment arm of the reference quad (PX4 SIH: SIH_L_ROLL) at 1 kg [m]
R_REF_M = 0.158  # radius of gyration of the reference quad (sqrt(0.025 kg m^2 / 1 kg)) at 1 kg [m]
IZZ_RATIO = 1.2  # I_zz / I_xx of a flat quad (reference: 0.030 / 0.025)
HEADROOM = 0.9  # share of the maximum thrust a vehicle may need to hover (the heaviest m_hat: T_usable / g)
N_SEP = 4.0  # rate-loop crossover / attitude bandwidth (PX4)
N_POS = 2.0  # attitude bandwidth / position bandwidth
ZETA = 0.8  # position-loop damping
COUPLING = 0.125  # coupling gain T / k_q at hover, as a share of the roll/pitch attitude bandwidth (rule 6)
GAMMA_PER_KG = 0.16  # mass adaptation gain per kg of nominal mass [s^3/m^2]: m_hat' = gamma S.h
K_BETA_MAX = 20.0  # [1/s]: the ideal-plant value; above it the position loop, not the inner loop, limits
MOTOR_TAU_S = 0.03  # motor lag assumed for the mock vehicle [s]
RATE_HZ = 250.0  # control rate [Hz]
S_MAX = 1.0  # [m/s] bound on |S| (configs/paper_realistic.yaml)
COUPLING_MAX = 1.0  # [rad/s] bound on the coupling term
R_CMD_ARDUPILOT = 3.0  # [rad/s] rate limit of our command on ArduPilot (the slew rule trades it for bandwidth)
ZETA_D = 1.0  # damping of the disturbance-estimate loop
V_DRAG = math.sqrt(0.5)  # [m/s] speed at which the drag estimate learns as fast as the force estimate
FORCE_SHARE = 0.3  # |d_hat| bound as a share of the weight (~17 deg of tilt)
VELOCITY_TAU_S = 0.1  # [s] velocity-consistency time constant (PX4 SIH first flight: 0.062 m RMS, 0.374 m off)
HEADING_TAU_S = 0.1  # [s] heading-consistency time constant (rule 9)


@dataclass
class Design:
    """What :func:`design` produced.

    scenario: the scenario mapping; read: parameter -> value used; assumed: parameters the autopilot did not
    report (stock value used) and the stated assumptions; derived: (dotted key, value, rule) for every
    number the rules computed (the YAML comments and ``fly``'s printout use them)."""

    autopilot: str
    scenario: dict
    read: dict
    assumed: list = field(default_factory=list)
    derived: list = field(default_factory=list)

    def note(self, key: str, value, rule: str):
        self.derived.append((key, value, rule))
        return value


def _r(x: float, nd: int = 4) -> float:
    """Round for the YAML (4 significant digits)."""
    if x == 0 or not math.isfinite(x):
        return float(x)
    return float(f"{x:.{nd}g}")


def _take(autopilot: str, params: dict, d: Design) -> dict:
    """The parameters the rules use: the autopilot's value, or the stock value (recorded as assumed)."""
    out = {}
    for s in specs(autopilot):
        v = params.get(s.name)
        if v is None or not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(float(v)):
            out[s.name] = float(s.stock)
            d.assumed.append(f"{s.name} not reported by the autopilot: stock {s.stock:g} {s.unit} assumed")
        else:
            out[s.name] = float(v)
    d.read = dict(out)
    return out


def _check(cond: bool, what: str) -> None:
    if not cond:
        raise ValueError(what)


def design(autopilot: str, params: dict, *, mass_kg: float | None = None, name: str | None = None) -> Design:
    """The scenario for the vehicle whose parameters are ``params`` (see the module docstring for the rules).

    autopilot: "px4" or "ardupilot"; mass_kg: the user's mass guess [kg] or None.  Raises ValueError naming the
    parameter when a value is unusable (e.g. a hover throttle outside (0, 1))."""
    if autopilot not in ("px4", "ardupilot"):
        raise ValueError(f"autopilot must be px4 or ardupilot, got {autopilot!r}")
    if mass_kg is not None and not (isinstance(mass_kg, (int, float)) and math.isfinite(mass_kg) and mass_kg > 0):
        raise ValueError(f"mass_kg must be a positive number, got {mass_kg!r}")
    d = Design(autopilot, {}, {})
    p = _take(autopilot, params, d)
    px4 = autopilot == "px4"

    # 1. mass and size
    if mass_kg is None:
        m = M_ASSUMED_KG
        d.assumed.append(f"mass not given (--mass-kg): {m:g} kg assumed; the thrust model and every force gain "
                         "scale with it, so the commands do not depend on it, and m_hat (wide bounds) converges "
                         "to the mass the hover throttle implies")
    else:
        m = float(mass_kg)
    s = (m / 1.0) ** (1.0 / 3.0)
    arm = d.note("size.moment_arm_m", _r(L_REF_M * s), f"{L_REF_M} m (m / 1 kg)^(1/3)")
    rg = R_REF_M * s
    ixx = d.note("size.inertia_xx_kg_m2", _r(m * rg * rg), f"m ({R_REF_M} m (m / 1 kg)^(1/3))^2")
    izz = d.note("size.inertia_zz_kg_m2", _r(IZZ_RATIO * ixx), f"{IZZ_RATIO} I_xx")
    inertia = [ixx, ixx, izz]
    d.assumed.append(f"size from the mass (PX4's reference quad scaled): moment arm {arm:g} m, "
                     f"inertia [{ixx:g}, {ixx:g}, {izz:g}] kg m^2")

    # 2. thrust model
    uh_name = "MPC_THR_HOVER" if px4 else "MOT_THST_HOVER"
    curve_name = "THR_MDL_FAC" if px4 else "MOT_THST_EXPO"
    uh = p[uh_name]
    _check(0.05 < uh < 0.95, f"{uh_name} = {uh:g}: a hover throttle must be in (0.05, 0.95)")
    t_max = d.note("thrust_model.max_thrust_n", _r(m * G / uh), f"m g / {uh_name} (hover thrust m g at {uh:g})")
    d.assumed.append(f"{curve_name} = {p[curve_name]:g} describes the motors, so the normalized thrust the "
                     "autopilot takes is linear in newtons (thrust_model.curve_factor 0)")

    # 3. limits
    if px4:
        u_lo, u_hi = p["MPC_THR_MIN"], p["MPC_THR_MAX"]
        tilt = p["MPC_TILTMAX_AIR"]
        rate_max = [math.radians(p["MC_ROLLRATE_MAX"]), math.radians(p["MC_PITCHRATE_MAX"]),
                    math.radians(p["MC_YAWRATE_MAX"])]
        rate_rule = "MC_*RATE_MAX"
    else:
        u_lo, u_hi = 0.1, 1.0
        tilt = p["ANGLE_MAX"] / 100.0
        rate_max, why = [], []
        for key, fallback in (("ATC_RATE_R_MAX", "ACRO_RP_RATE"), ("ATC_RATE_P_MAX", "ACRO_RP_RATE"),
                              ("ATC_RATE_Y_MAX", "ACRO_Y_RATE")):
            v = math.radians(p[key] if p[key] > 0 else p[fallback])
            rate_max.append(min(v, R_CMD_ARDUPILOT))
            why.append(key if p[key] > 0 else f"{fallback} ({key} = 0)")
        rate_rule = f"min({', '.join(why)}, {R_CMD_ARDUPILOT:g} rad/s)"
    _check(0.0 <= u_lo < u_hi <= 1.0, f"thrust range [{u_lo:g}, {u_hi:g}] must satisfy 0 <= min < max <= 1")
    _check(5.0 <= tilt <= 89.0, f"tilt limit {tilt:g} deg must be in [5, 89]")
    for i, r in enumerate(rate_max):
        _check(r > 0.1, f"rate limit of axis {i} ({math.degrees(r):g} deg/s) must be > 5.7 deg/s")
    thrust = [_r(u_lo * t_max), _r(u_hi * t_max)]
    d.note("controller.limits.thrust_n", thrust, "[thrust min, thrust max] x T_max")
    d.note("controller.limits.tilt_max_deg", _r(tilt), "MPC_TILTMAX_AIR" if px4 else "ANGLE_MAX / 100")
    rate_max = [_r(x) for x in rate_max]
    d.note("controller.limits.rate_max_rad_s", rate_max, rate_rule)

    # 4. inner loop, per axis
    t_m = t_max / 4.0
    if px4:
        kappa = p["CA_ROTOR0_KM"]
        _check(kappa > 0, f"CA_ROTOR0_KM = {kappa:g} must be > 0")
        alpha = [2.0 * math.sqrt(2.0) * t_m * arm / ixx] * 2 + [4.0 * t_m * kappa / izz]
        axes = (("ROLL", "MC_ROLLRATE"), ("PITCH", "MC_PITCHRATE"), ("YAW", "MC_YAWRATE"))
        w_in = [p[f"{pre}_K"] * p[f"{pre}_P"] * a for (_, pre), a in zip(axes, alpha)]
        lam = [min(w / N_SEP, p[f"MC_{ax}_P"]) for (ax, _), w in zip(axes, w_in)]
        d.note("inner.ang_accel_per_unit_rad_s2", [_r(a) for a in alpha],
               "quad-X allocation: 2 sqrt(2) T_m l / I_xx (roll, pitch), 4 T_m CA_ROTOR0_KM / I_zz (yaw)")
        d.note("inner.rate_loop_crossover_rad_s", [_r(w) for w in w_in], "MC_*RATE_K x MC_*RATE_P x alpha")
        d.note("inner.attitude_bandwidth_rad_s", [_r(x) for x in lam], f"min(crossover / {N_SEP:g}, MC_*_P)")
    else:
        acc = [math.radians(p[k] / 100.0) for k in ("ATC_ACCEL_R_MAX", "ATC_ACCEL_P_MAX", "ATC_ACCEL_Y_MAX")]
        angp = [p[k] for k in ("ATC_ANG_RLL_P", "ATC_ANG_PIT_P", "ATC_ANG_YAW_P")]
        lam = []
        for a, pa, r in zip(acc, angp, rate_max):
            _check(pa > 0, "ATC_ANG_*_P must be > 0")
            lam.append(pa if a <= 0 else min(pa, a / r))  # ATC_ACCEL_*_MAX = 0: no shaping
        # alpha for the mock vehicle: ArduPilot normalizes + and X frames to +-0.5 per unit on the roll axis
        alpha = [2.0 * math.sqrt(2.0) * t_m * arm / ixx] * 2 + [4.0 * t_m * 0.02 / izz]
        d.note("inner.accel_limit_rad_s2", [_r(a) for a in acc], "ATC_ACCEL_*_MAX / 100, in rad/s^2")
        d.note("inner.attitude_bandwidth_rad_s", [_r(x) for x in lam],
               "min(ATC_ANG_*_P, ATC_ACCEL_*_MAX / rate limit)")
    k_beta = [_r(min(2.0 * x, K_BETA_MAX)) for x in lam]
    d.note("controller.gains.asmc.k_beta", k_beta, f"2 x attitude bandwidth, at most {K_BETA_MAX:g}")

    # 5. position loop
    lam_rp = min(lam[0], lam[1])
    w_p = lam_rp / N_POS
    k_s = d.note("controller.gains.asmc.k_s", _r(2.0 * ZETA * w_p * m),
                 f"2 x {ZETA} x w_p x m, w_p = roll/pitch bandwidth / {N_POS:g} = {w_p:.3g} rad/s")
    c = d.note("controller.gains.asmc.c", _r(w_p / (2.0 * ZETA)), f"w_p / (2 x {ZETA})")

    # 6. coupling and adaptation
    k_q = d.note("controller.gains.asmc.k_q", _r(m * G / (COUPLING * lam_rp)),
                 f"m g / ({COUPLING} x roll/pitch bandwidth): coupling gain T/k_q = {COUPLING} x bandwidth")
    gamma = d.note("controller.gains.asmc.gamma", _r(GAMMA_PER_KG * m), f"{GAMMA_PER_KG} x m")
    m_usable = HEADROOM * thrust[1] / G
    if mass_kg is None:
        mb = [_r(m / 4.0), _r(m_usable)]
        rule = "[m / 4, usable thrust / g]: wide, no mass guess"
    else:
        mb = [_r(m / 2.0), _r(min(2.0 * m, m_usable))]
        rule = "[m / 2, min(2 m, usable thrust / g)]"
    _check(mb[0] < m <= mb[1], f"the thrust limit ({thrust[1]:g} N) cannot hover the assumed mass {m:g} kg")
    d.note("controller.bounds.mass_kg", mb, rule)
    ib = [_r(min(inertia) / 3.0), _r(max(inertia) * 3.0)]
    d.note("controller.bounds.inertia_kg_m2", ib, "[I_min / 3, 3 I_max]")

    # 7. force-disturbance and drag estimates
    gamma_d = d.note("controller.gains.asmc.gamma_d", _r(m * (k_s / m / (2.0 * ZETA_D)) ** 2),
                     f"m (k_s / m / (2 x {ZETA_D:g}))^2: the estimate loop damped at {ZETA_D:g}")
    gamma_drag = d.note("controller.gains.asmc.gamma_drag", _r(gamma_d / V_DRAG ** 2),
                        f"2 gamma_d = gamma_d / ({V_DRAG:.2f} m/s)^2")
    fb = d.note("controller.bounds.force_disturbance_n", _r(FORCE_SHARE * m * G), f"{FORCE_SHARE} m g per axis")
    db = d.note("controller.bounds.drag_n_s_m", [0.0, _r(2.0 * m)], "[0, 2 m / 1 s]")
    # 8. velocity consistency
    tau_v = d.note("controller.gains.asmc.velocity_tau_s", VELOCITY_TAU_S,
                   "below 1 / (2 pi tau) the loop's velocity follows the estimated position's derivative")
    # 9. heading consistency
    tau_h = d.note("controller.gains.asmc.heading_tau_s", HEADING_TAU_S,
                   "the yaw-rate command feeds forward how fast the estimated heading turns beyond the gyro")

    gains = {"c": c, "k_s": k_s, "k_omega": k_q, "k_q": k_q, "k_beta": k_beta, "gamma": gamma, "alpha": 0.0,
             "s_max": S_MAX, "coupling_max": COUPLING_MAX, "gamma_d": gamma_d, "gamma_drag": gamma_drag,
             "velocity_tau_s": tau_v, "heading_tau_s": tau_h}
    vehicle = _mock_vehicle(autopilot, p, m, inertia, arm, t_m, alpha, name)
    d.scenario = {
        "name": name or f"{autopilot}_from_vehicle",
        "description": f"set up from the {'PX4' if px4 else 'ArduPilot'} parameters by offboard setup "
                       f"({'mass ' + format(m, 'g') + ' kg given' if mass_kg is not None else 'mass assumed'})",
        "vehicle": vehicle,
        "controller": {
            "type": "asmc", "output": "rates", "rate_hz": RATE_HZ,
            "nominal": {"mass_kg": _r(m), "inertia_kg_m2": inertia, "gravity_m_s2": G},
            "bounds": {"mass_kg": mb, "inertia_kg_m2": ib, "force_disturbance_n": fb, "drag_n_s_m": db},
            "limits": {"thrust_n": thrust, "tilt_max_deg": _r(tilt), "rate_max_rad_s": rate_max},
            "gains": {"asmc": gains},
        },
        "thrust_model": {"max_thrust_n": t_max, "curve_factor": 0.0},
        "mission": {"trajectory": {"type": "circle", "radius_m": 1.5, "speed_m_s": 1.0, "center_m": [0.0, 0.0],
                                   "altitude_m": 2.5, "join": "auto"}},
        "initial_state": {"position_m": [0.0, 0.0, 0.0]},
        "sim": {"duration_s": 10.0},
    }
    return d


def _mock_vehicle(autopilot: str, p: dict, m: float, inertia, arm: float, t_m: float, alpha, name) -> dict:
    """The vehicle the bundled mock flies for this scenario: the guessed airframe with the autopilot's own rate
    loop (PX4's gains; ArduPilot's rate PID in the same form), so that `offboard fly --config` of the written
    file flies the mock the way the rules expect the vehicle to fly."""
    px4 = autopilot == "px4"
    if px4:
        pre = ("MC_ROLLRATE", "MC_PITCHRATE", "MC_YAWRATE")
        g = {k: [p[f"{x}_{k.upper()}"] for x in pre] for k in ("p", "i", "d", "ff", "k")}
        int_lim = [p["MC_RR_INT_LIM"], p["MC_PR_INT_LIM"], p["MC_YR_INT_LIM"]]
        rate_hz, cut, dcut, fac = p["IMU_GYRO_RATEMAX"], p["IMU_GYRO_CUTOFF"], p["IMU_DGYRO_CUTOFF"], p["THR_MDL_FAC"]
        kappa = p["CA_ROTOR0_KM"]
    else:
        pre = ("ATC_RAT_RLL", "ATC_RAT_PIT", "ATC_RAT_YAW")
        g = {k: [p[f"{x}_{k.upper()}"] for x in pre] for k in ("p", "i", "d", "ff")}
        g["k"] = [1.0, 1.0, 1.0]
        int_lim = [p[f"{x}_IMAX"] for x in pre]
        rate_hz, cut, dcut, fac = p["SCHED_LOOP_RATE"], p["INS_GYRO_FILTER"], p["ATC_RAT_RLL_FLTD"], p["MOT_THST_EXPO"]
        kappa = 0.02
    return {
        "name": name or f"{autopilot}_guess",
        "description": "the airframe offboard setup assumed (mass, size, motors from the hover throttle)",
        "mass_kg": _r(m), "inertia_kg_m2": inertia, "gravity_m_s2": G, "ground_z_m": 0.0, "physics_hz": 1000,
        "motors": {"arm_length_m": _r(arm * math.sqrt(2.0)), "max_thrust_n": _r(t_m), "time_constant_s": MOTOR_TAU_S,
                   "yaw_moment_coeff_m": _r(kappa), "curve_factor": _r(min(max(fac, 0.0), 1.0))},
        "rate_loop": {"rate_hz": _r(min(max(rate_hz, 50.0), 8000.0)), **{k: [_r(x) for x in v] for k, v in g.items()},
                      "int_lim": [_r(x) for x in int_lim], "ang_accel_per_unit_rad_s2": [_r(a) for a in alpha],
                      "gyro_cutoff_hz": _r(cut), "dgyro_cutoff_hz": _r(dcut),
                      "thr_mdl_fac": _r(min(max(fac, 0.0), 1.0))},
    }


__all__ = ["Design", "design", "M_ASSUMED_KG"]
