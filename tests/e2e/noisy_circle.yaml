name: noisy
vehicle: ../../configs/vehicles/paper_airframe.yaml
controller:
  type: asmc
  output: rates
  rate_hz: 250
  nominal: {mass_kg: 3.0, inertia_kg_m2: [0.039, 0.039, 0.039], gravity_m_s2: 9.8}
  bounds: {mass_kg: [2.0, 5.0], inertia_kg_m2: [0.02, 0.08]}
  limits: {thrust_n: [3.0, 92.0], tilt_max_deg: 65, rate_max_rad_s: [7.0, 7.0, 3.0]}
  gains:
    asmc: {c: 3.0, k_s: 20, k_omega: 15, k_q: 15, k_beta: 20, gamma: 0.5, alpha: 4, s_max: 1.0, coupling_max: 1.0}
thrust_model: {max_thrust_n: 100.0}
mission:
  trajectory: {type: circle, radius_m: 3, speed_m_s: 3, center_m: [0, 0, -8], join: {time_s: 3}}
initial_state: {position_m: [0, 0, -8]}
sim:
  duration_s: 15
  seed: 3
  wind: {mean_m_s: [2, 0, 0], gust_std_m_s: [1, 1, 0.3], gust_time_constant_s: 2}
  sensor_noise: {position_std_m: 0.01, velocity_std_m_s: 0.02, attitude_std_rad: 0.002, gyro_std_rad_s: 0.005}
