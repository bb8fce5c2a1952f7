# The paper's ideal plant and mission (as configs/paper.yaml) with our gains.
# Targets (issue #2): settling <= 3 s and max error after settling <= 0.02 m, with and without d(t).
name: paper_tuned
description: Table 1 plant and mission, our gains
vehicle: vehicles/paper_table1.yaml
controller:
  type: asmc
  output: torque
  rate_hz: 1000
  nominal: {mass_kg: 3.0, inertia_kg_m2: [0.039, 0.039, 0.039], gravity_m_s2: 9.8}
  bounds: {mass_kg: [2.0, 5.0], inertia_kg_m2: [0.02, 0.08]}
  limits: {}
  gains:
    # c sets how fast e follows S (time constant 1/c): 0.2 (Table 1) means 5 s, hence c = 3.
    # k_s / m ~ 9 1/s makes S converge faster than e; k_beta doubles the attitude bandwidth.
    # s_max [m/s] and coupling_max [rad/s] bound the law only far from the path (docs/theory.md): they cut
    # the start transient from 504 N / 6600 N m to 240 N / 330 N m and cost 0.2 s of settling.
    # no force/drag estimate (gamma_d = gamma_drag = 0): the ideal plant has neither drag nor wind, and the
    # estimates would only learn the start's transient (settling 1.7 s -> 2.4 s with the defaults)
    asmc: {c: 3.0, k_s: 30, k_omega: 15, k_q: 15, k_beta: 20, gamma: 2, alpha: 4, s_max: 4.0, coupling_max: 3.0,
           gamma_d: 0, gamma_drag: 0}
    smc:  {c: 3.0, k_s: 30, k_omega: 15, k_q: 15, k_beta: 20, s_max: 4.0, coupling_max: 3.0}
    pid: {pos_p: 2.3, vel_p: 13, vel_i: 40, att_p: 10, rate_p: 100, rate_i: 50}
    backstepping: {c1: 6, c2: 10, lam: 9, c3: 20, k_q: 200, c4: 100}
    geometric: {k_x: 207, k_v: 48, k_i: 270, k_R: 39, k_Omega: 4.3}
mission:
  trajectory: {type: paper}
initial_state: {position_m: [1, 3, 2], velocity_m_s: [0, 0, 0], attitude_xyzw: [0, 0, 0, 1],
                body_rates_rad_s: [0, 0, 0]}
sim: {duration_s: 20, disturbance: none}
