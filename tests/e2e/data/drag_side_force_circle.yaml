# Issue #11 "must show": a 1 kg vehicle with linear drag 1 N/(m/s) (PX4 SIH's vehicle: 1 kg, SIH_KDV = 1) and a
# constant 1 N side force flying a 1.5 m circle at 1 m/s, through the emulated PX4 rate loop (body rates).
# The side force is a steady 1 m/s east wind on the 1 N/(m/s) drag: F = -D (v - w) = -D v + [0, 1, 0] N.
# Without the force/drag estimates the ASMC leaves F / (c k_s); with them (the defaults) it tracks to < 5 mm
# (tests/e2e/test_force_adaptation.py).
name: drag_side_force_circle
vehicle:
  name: sih_like_1kg
  mass_kg: 1.0
  inertia_kg_m2: [0.025, 0.025, 0.030]     # PX4 SIH defaults SIH_IXX/IYY/IZZ
  drag_n_s_m: [1.0, 1.0, 1.0]              # SIH_KDV = 1 N/(m/s), isotropic
  physics_hz: 1000
  motors: {arm_length_m: 0.2, max_thrust_n: 5.0, time_constant_s: 0.02, yaw_moment_coeff_m: 0.016}
  rate_loop: {rate_hz: 400}                # PX4 default rate-loop gains
controller:
  type: asmc
  output: rates
  rate_hz: 250
  nominal: {mass_kg: 1.0, inertia_kg_m2: [0.025, 0.025, 0.030]}
  bounds: {mass_kg: [0.5, 2.0], inertia_kg_m2: [0.01, 0.1]}
  limits: {thrust_n: [0.5, 18.0], tilt_max_deg: 45, rate_max_rad_s: [6, 6, 3]}
  gains:
    asmc: {c: 2.0, k_s: 5.0, k_omega: 15, k_q: 15, k_beta: 15, gamma: 0.5, s_max: 1.0, coupling_max: 1.0,
           gamma_d: 3.0, gamma_drag: 10.0}
thrust_model: {max_thrust_n: 20.0}
mission:
  trajectory: {type: circle, radius_m: 1.5, speed_m_s: 1.0, center_m: [0, 0, -5], join: {time_s: 3.0}}
initial_state: {position_m: [1.5, 0, -5]}
sim: {duration_s: 40, wind: {mean_m_s: [0, 1, 0]}}
