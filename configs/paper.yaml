# The paper's simulation study, Table 1 exactly (see docs/theory.md and docs/paper_reproduction.md).
# Ideal plant (no motors, no limits), the paper's gains, nominal vs true parameters, the printed
# reference and initial state, torque output, controller at 1 kHz.
name: paper
description: Table 1 of the paper, literally
vehicle: vehicles/paper_table1.yaml          # TRUE vehicle: m = 3.5 kg, I = 0.045 kg m^2, g = 9.8
controller:
  type: asmc
  output: torque
  rate_hz: 1000
  nominal:                                   # what the controller is told (Table 1 "Nominal Value")
    mass_kg: 3.0
    inertia_kg_m2: [0.039, 0.039, 0.039]
    gravity_m_s2: 9.8
  bounds:                                    # Table 1 gives none; our choice: wide, containing the truth
    mass_kg: [2.0, 5.0]
    inertia_kg_m2: [0.02, 0.08]
  limits: {}                                 # the paper's plant has no actuator limits
  gains:
    # Table 1; the paper's law has no force-disturbance or drag estimate (gamma_d = gamma_drag = 0)
    asmc: {c: 0.2, k_s: 10, k_omega: 15, k_q: 15, k_beta: 10, gamma: 2, alpha: 4, gamma_d: 0, gamma_drag: 0}
    smc:  {c: 0.2, k_s: 10, k_omega: 15, k_q: 15, k_beta: 10}                       # same law, no adaptation
    # The paper gives no gains for its baselines: ours (the defaults in offboard/control/*.py), tuned to the
    # ASMC's bandwidth with integral action (without it the mass error leaves ~0.06-0.09 m; docs/paper_reproduction.md).
    pid: {pos_p: 2.3, vel_p: 13, vel_i: 40, att_p: 10, rate_p: 100, rate_i: 50}
    backstepping: {c1: 6, c2: 10, lam: 9, c3: 20, k_q: 200, c4: 100}
    geometric: {k_x: 207, k_v: 48, k_i: 270, k_R: 39, k_Omega: 4.3}
mission:
  trajectory: {type: paper}                  # P_d = [-5 sin(pi t/2), 2.5 sin(pi t/2), -0.5 t] m, as printed
initial_state:
  position_m: [1, 3, 2]
  velocity_m_s: [0, 0, 0]
  attitude_xyzw: [0, 0, 0, 1]
  body_rates_rad_s: [0, 0, 0]
sim:
  duration_s: 20
  disturbance: none                          # `--disturbance paper` adds d(t) = [0.5 sin .5t, 0.5 cos .5t, 0.3] N
