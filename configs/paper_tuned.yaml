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
    asmc: {c: 3.0, k_s: 30, k_omega: 15, k_q: 15, k_beta: 20, gamma: 2, alpha: 4}
    smc:  {c: 3.0, k_s: 30, k_omega: 15, k_q: 15, k_beta: 20}
mission:
  trajectory: {type: paper}
initial_state: {position_m: [1, 3, 2], velocity_m_s: [0, 0, 0], attitude_xyzw: [0, 0, 0, 1],
                body_rates_rad_s: [0, 0, 0]}
sim: {duration_s: 20, disturbance: none}
