# PX4 SIH (PX4's built-in simulator) quad-X, airframe 10040 sihsim_quadx, as the real PX4 v1.15 SIH of
# ../shared/sitl has it.  Every SIH_* and MC_* value below was read back from the running autopilot by
# PARAM_REQUEST_LIST (tools/probe_px4_sih.py; docs/mock.md "The PX4 SIH vehicle").
name: px4_sih_quadx
description: >-
  PX4 SIH quadx: 1 kg, I = 0.025/0.025/0.030 kg m^2, four 5 N motors with a 50 ms lag, linear drag 1 N/(m/s)
  (SIH_KDV) and angular damping 0.025 N m/(rad/s) (SIH_KDW), ground at z = 0 (the EKF origin), and PX4's
  stock multicopter rate loop (MC_*RATE_* defaults, IMU_GYRO_CUTOFF 40 Hz, IMU_DGYRO_CUTOFF 30 Hz).
mass_kg: 1.0                            # SIH_MASS
inertia_kg_m2: [0.025, 0.025, 0.030]    # SIH_IXX, SIH_IYY, SIH_IZZ (products of inertia 0)
gravity_m_s2: 9.80665                   # CONSTANTS_ONE_G
drag_n_s_m: [1.0, 1.0, 1.0]             # SIH_KDV: SIH's aerodynamic force is -KDV v (isotropic, so body = world)
angular_drag_n_m_s_rad: [0.025, 0.025, 0.025]  # SIH_KDW: SIH's aerodynamic moment is -KDW w
ground_z_m: 0.0                         # the vehicle boots on the ground at the EKF origin (local z = 0)
estimator:                              # what EKF2 publishes on this SIH in flight (sitl_mock/estimator.py; the rest:
                                        # the at-rest defaults). Fitted 2026-12-24 to 15 real SIH flights by
                                        # tools/estimator_consistency.py, checked against the truth (tools/px4_groundtruth.py)
  pos_noise_m: [0.0003, 0.0003, 0.0001] # white: d = dP/dt - v above 1 Hz was 0.04-0.08 / 0.01-0.04 m/s
  vel_walk_m_s: [0.14, 0.29, 0.075]     # d's 1 s mean: 0.04-0.20 / 0.18-0.36 / 0.02-0.25 m/s (N / E / D)
  vel_walk_tau_s: 0.6                   # d's correlation time ~1.2 s
  coupled_walk_m: [0.015, 0.015, 0.012] # position and velocity together: the vertical force command spread 0.25-0.43 N
  coupled_walk_tau_s: 0.3               # the velocity error's 0.8-2 Hz part against the truth, 0.017-0.025 m/s
  att_noise_rad: 0.0001
  att_walk_rad: [0.009, 0.009, 0.12]    # the attitude turned 0.004 (roll/pitch) and 0.015-0.055 rad (heading) in 1 s
  att_walk_tau_s: 2.0                   #   beyond the published rates
physics_hz: 1000
motors:
  arm_length_m: 0.2828                  # SIH_L_ROLL = SIH_L_PITCH = 0.2 m moment arm; quad-X arms at 45 deg: 0.2 * sqrt(2)
  max_thrust_n: 5.0                     # SIH_T_MAX, per motor
  time_constant_s: 0.05                 # SIH_T_TAU
  yaw_moment_coeff_m: 0.02              # SIH_Q_MAX / SIH_T_MAX = 0.1 N m / 5 N (reaction torque per newton)
  curve_factor: 0.0                     # SIH: thrust linear in the motor command
rate_loop:                              # PX4 mc_rate_control as airframe 10040 leaves it (PX4 defaults)
  rate_hz: 400                          # the gyro rate SIH publishes was not measured (IMU_GYRO_RATEMAX 800 caps it)
  p: [0.15, 0.15, 0.2]                  # MC_ROLLRATE_P, MC_PITCHRATE_P, MC_YAWRATE_P
  i: [0.2, 0.2, 0.1]                    # MC_*RATE_I
  d: [0.003, 0.003, 0.0]                # MC_*RATE_D
  ff: [0.0, 0.0, 0.0]                   # MC_*RATE_FF
  k: [1.0, 1.0, 1.0]                    # MC_*RATE_K
  int_lim: [0.3, 0.3, 0.3]              # MC_RR_INT_LIM, MC_PR_INT_LIM, MC_YR_INT_LIM
  # PX4's allocator normalizes a quad-X so that a unit roll/pitch torque moves each motor by 1/sqrt(2) and a unit
  # yaw torque by 1: roll = 4 * 0.707 * 5 N * 0.2 m / 0.025 = 113 rad/s^2; yaw = 4 * 0.1 N m / 0.030 = 13.3 rad/s^2
  ang_accel_per_unit_rad_s2: [113.1, 113.1, 13.33]
  dgyro_cutoff_hz: 30                   # IMU_DGYRO_CUTOFF on this airframe
  gyro_cutoff_hz: 40                    # IMU_GYRO_CUTOFF on this airframe
  thr_mdl_fac: 0.0                      # THR_MDL_FAC
