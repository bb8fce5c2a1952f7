# The Table 1 vehicle as a real airframe flown the way PX4 is flown over MAVLink:
# body rates + normalized thrust at 250 Hz into the emulated PX4 rate loop (400 Hz), motors with lag
# and a thrust limit, the printed mission joined smoothly from the vehicle's start.
# Targets (issue #2): settling <= 5 s and max error after settling <= 0.05 m with and without d(t),
# and a lower max error after settling than every baseline.
name: paper_realistic
description: Table 1 vehicle on four 25 N motors, PX4 body-rate path, 250 Hz
vehicle: vehicles/paper_airframe.yaml        # TRUE: 3.5 kg, 0.045 kg m^2, motors, rate loop, ground at z = 0
controller:
  type: asmc
  output: rates
  rate_hz: 250
  nominal: {mass_kg: 3.0, inertia_kg_m2: [0.039, 0.039, 0.039], gravity_m_s2: 9.8}
  bounds: {mass_kg: [2.0, 5.0], inertia_kg_m2: [0.02, 0.08], force_disturbance_n: 10.0, drag_n_s_m: [0.0, 2.0]}
  limits:
    thrust_n: [3.0, 92.0]                    # 4 x 25 N motors, 8 N kept for attitude control
    tilt_max_deg: 65                         # the mission needs ~55 deg at its acceleration peaks
    rate_max_rad_s: [7.0, 7.0, 3.0]          # PX4 does not clamp offboard rates: we do
  gains:
    # k_beta [1/s] is the attitude loop's bandwidth on top of the feed-forward: kept well below the rate
    # loop's (~35 rad/s with this airframe's tune). gamma is lower than on the ideal plant: a fast mass
    # estimate feeds the rate loop's lag back into thrust. s_max = 1 m/s and coupling_max = 1 rad/s act only
    # off the path: a 1 m step is then flown at ~1 m/s and < 40 deg of tilt instead of bang-bang at the rate
    # limit (with s_max 4 / coupling_max 3 a diagonal 1 m step ends in a limit cycle; tests/e2e/test_sim.py).
    # gamma_d, gamma_drag: the force-disturbance and drag estimates (docs/theory.md A13-A15). They take up the
    # airframe's drag and the rate loop's lag, which are correlated with the velocity: with them the mass
    # estimate may be faster (gamma 1 instead of 0.5) and the max error after settling drops from 0.024 m to
    # 0.015 m. gamma_drag is small because the drag law's rate scales with |v|^2 (8 m/s peaks here).
    asmc: {c: 3.0, k_s: 20, k_omega: 15, k_q: 15, k_beta: 20, gamma: 1.0, alpha: 4, s_max: 1.0, coupling_max: 1.0,
           gamma_d: 20, gamma_drag: 0.5}
    smc:  {c: 3.0, k_s: 20, k_omega: 15, k_q: 15, k_beta: 20, s_max: 1.0, coupling_max: 1.0}
    # baselines: the ideal-plant gains, with the attitude gain of each re-tuned for this rate loop (best of a
    # small sweep each, the same effort as for the ASMC; see docs/paper_reproduction.md)
    pid: {pos_p: 2.3, vel_p: 13, vel_i: 40, att_p: 10}
    backstepping: {c1: 6, c2: 10, lam: 9, c3: 14}
    geometric: {k_x: 207, k_v: 48, k_i: 270, k_R_rates: 7}
thrust_model:                                # N -> PX4 normalized thrust (THR_MDL_FAC matches the motors)
  max_thrust_n: 100.0                        # motor data: 4 x 25 N
  curve_factor: 0.0
mission:
  trajectory: {type: paper, offset_m: [0, 0, -5], join: {time_s: 4.0}}  # P_d starts 5 m above the ground
initial_state: {position_m: [1, 3, -3], velocity_m_s: [0, 0, 0], attitude_xyzw: [0, 0, 0, 1],
                body_rates_rad_s: [0, 0, 0]}
sim: {duration_s: 20, disturbance: none}
