# The paper's vehicle (3.5 kg, 0.045 kg m^2) as a real quad-X airframe flown through PX4's body-rate path.
# Sized for the aggressive paper trajectory: ~60 N peak collective and ~55 deg tilt (60 N * cos 55 deg ~ m g).
name: paper_airframe
description: >-
  Table 1 mass and inertia on a PX4 quad-X with four 25 N motors (thrust-to-weight 2.9), first-order motor
  lag, a quadratic-ish motor curve matched by THR_MDL_FAC, light linear drag, flat ground at z = 0 (the local frame's origin, as PX4's EKF origin),
  and an emulated PX4 rate loop at 400 Hz with PX4's default gains.
mass_kg: 3.5                         # Table 1
inertia_kg_m2: [0.045, 0.045, 0.045] # Table 1, body FRD diagonal
gravity_m_s2: 9.8                    # Table 1
drag_n_s_m: [0.15, 0.15, 0.25]       # linear drag [N per m/s], body x/y/z, on air-relative velocity: small
                                     # (0.5 N at 3 m/s horizontally), more along body z (rotor-disc drag)
ground_z_m: 0.0                      # NED z of flat ground: the local frame's origin is on the ground (z = 0)
physics_hz: 1000                     # RK4 at 1 kHz: 30x faster than the motor lag, 2.5x the rate loop
motors:
  arm_length_m: 0.30                 # centre to rotor hub; PX4 quad-X, arms at 45 deg (moment arm 0.212 m)
  max_thrust_n: 25.0                 # per motor at full signal: 100 N total, 2.9 x the 34.3 N weight, leaving
                                     # ~40 N above the 60 N peak for attitude control
  time_constant_s: 0.03              # first-order thrust lag [s]: rotor spin-up of large props
  yaw_moment_coeff_m: 0.016          # rotor reaction torque [N m] per newton of thrust (kappa = c_q / c_t)
  curve_factor: 0.35                 # TRUE motor curve: thrust/max = 0.35 s^2 + 0.65 s for signal s in [0, 1]
  efficiency: [1.0, 1.0, 1.0, 1.0]   # healthy motors (fault injection lowers these at run time)
rate_loop:                           # emulated PX4 mc_rate_control (PX4 default parameters)
  rate_hz: 400                       # IMU_GYRO_RATEMAX default: the rate loop runs at the gyro rate
  p: [0.15, 0.15, 0.2]               # MC_ROLLRATE_P, MC_PITCHRATE_P, MC_YAWRATE_P (PX4 defaults)
  i: [0.2, 0.2, 0.1]                 # MC_*RATE_I (PX4 defaults)
  d: [0.003, 0.003, 0.0]             # MC_*RATE_D (PX4 defaults), on the measured angular acceleration
  ff: [0.0, 0.0, 0.0]                # MC_*RATE_FF (PX4 defaults)
  k: [2.0, 2.0, 1.5]                # MC_*RATE_K: PX4's global rate gain, tuned for this airframe (PX4
                                     # defaults = 1: too soft for a 3.5 kg frame with 30 ms motors; K = 2
                                     # doubles P, I and D, as an autotune or a manual tune would)
  int_lim: [0.3, 0.3, 0.3]           # MC_RR_INT_LIM, MC_PR_INT_LIM, MC_YR_INT_LIM (PX4 defaults)
  ang_accel_per_unit_rad_s2: [120.0, 120.0, 40.0]  # normalized torque 1 = this angular acceleration: with
                                     # PX4's gains a ~17 rad/s (crossover) roll/pitch and 8 rad/s yaw rate loop on any
                                     # inertia (see sitl_mock/rate_control.py)
  dgyro_cutoff_hz: 20                # IMU_DGYRO_CUTOFF default: low-pass on the D-term's angular acceleration
  gyro_cutoff_hz: 30                 # IMU_GYRO_CUTOFF default: low-pass on the controlled rate
  thr_mdl_fac: 0.35                  # THR_MDL_FAC set to the true curve_factor (a well-identified vehicle)
