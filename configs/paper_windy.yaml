# paper_realistic (the Table 1 vehicle on a PX4-like airframe, body rates at 250 Hz, the joined paper mission)
# in a steady 5 m/s wind with 1 m/s gusts (seeded) and the paper's d(t).  The airframe's linear drag
# ([0.15, 0.15, 0.25] N/(m/s), body axes) turns the wind into a ~0.75 N force the force estimate d_hat takes up
# (docs/theory.md, "Force disturbance and drag"); `offboard sim --json` prints its mean beside the true one
# (force_estimate_mean_n, true_force_mean_n).  Issue #11 target: max error after settling <= 0.03 m.
name: paper_windy
description: paper_realistic in 5 m/s wind with 1 m/s gusts and d(t)
vehicle: vehicles/paper_airframe.yaml
controller:
  type: asmc
  output: rates
  rate_hz: 250
  nominal: {mass_kg: 3.0, inertia_kg_m2: [0.039, 0.039, 0.039], gravity_m_s2: 9.8}
  bounds: {mass_kg: [2.0, 5.0], inertia_kg_m2: [0.02, 0.08], force_disturbance_n: 10.0, drag_n_s_m: [0.0, 2.0]}
  limits:
    thrust_n: [3.0, 92.0]
    tilt_max_deg: 65
    rate_max_rad_s: [7.0, 7.0, 3.0]
  gains:
    asmc: {c: 3.0, k_s: 20, k_omega: 15, k_q: 15, k_beta: 20, gamma: 1.0, alpha: 4, s_max: 1.0, coupling_max: 1.0,
           gamma_d: 20, gamma_drag: 0.5}
    smc:  {c: 3.0, k_s: 20, k_omega: 15, k_q: 15, k_beta: 20, s_max: 1.0, coupling_max: 1.0}
    pid: {pos_p: 2.3, vel_p: 13, vel_i: 40, att_p: 10}
    backstepping: {c1: 6, c2: 10, lam: 9, c3: 14}
    geometric: {k_x: 207, k_v: 48, k_i: 270, k_R_rates: 7}
thrust_model:
  max_thrust_n: 100.0
  curve_factor: 0.0
mission:
  trajectory: {type: paper, join: {time_s: 4.0}}
initial_state: {position_m: [1, 3, 2], velocity_m_s: [0, 0, 0], attitude_xyzw: [0, 0, 0, 1],
                body_rates_rad_s: [0, 0, 0]}
sim:
  duration_s: 40                           # the 20 s of the paper, twice: d_hat's mean is compared over the last 20 s
  disturbance: paper
  seed: 1
  wind: {mean_m_s: [3.0, 4.0, 0.0], gust_std_m_s: [1.0, 1.0, 1.0], gust_time_constant_s: 2.0}
