# Scenario set up from the vehicle by `offboard setup` (PX4): tests/unit/data/params_px4_sih_v1.15.json.
# Rules and units: docs/setup.md.  Fly it: offboard fly --connect URL --config THIS_FILE
#
# Read from the autopilot:
#   MPC_THR_HOVER 0.5 norm; THR_MDL_FAC 0; MPC_THR_MIN 0.12 norm; MPC_THR_MAX 1 norm; MPC_TILTMAX_AIR 45 deg
#   MC_ROLLRATE_MAX 220 deg/s; MC_PITCHRATE_MAX 220 deg/s; MC_YAWRATE_MAX 200 deg/s; MC_ROLL_P 6.5 1/s
#   MC_PITCH_P 6.5 1/s; MC_YAW_P 2.8 1/s; MC_ROLLRATE_P 0.15 norm/(rad/s); MC_ROLLRATE_I 0.2 norm/rad
#   MC_ROLLRATE_D 0.003 norm/(rad/s^2); MC_ROLLRATE_FF 0 norm/(rad/s); MC_ROLLRATE_K 1
#   MC_PITCHRATE_P 0.15 norm/(rad/s); MC_PITCHRATE_I 0.2 norm/rad; MC_PITCHRATE_D 0.003 norm/(rad/s^2)
#   MC_PITCHRATE_FF 0 norm/(rad/s); MC_PITCHRATE_K 1; MC_YAWRATE_P 0.2 norm/(rad/s)
#   MC_YAWRATE_I 0.1 norm/rad; MC_YAWRATE_D 0 norm/(rad/s^2); MC_YAWRATE_FF 0 norm/(rad/s); MC_YAWRATE_K 1
#   MC_RR_INT_LIM 0.3 norm; MC_PR_INT_LIM 0.3 norm; MC_YR_INT_LIM 0.3 norm; CA_ROTOR0_KM 0.05 m
#   IMU_GYRO_RATEMAX 800 Hz; IMU_GYRO_CUTOFF 40 Hz; IMU_DGYRO_CUTOFF 30 Hz
# Assumed:
#  - mass not given (--mass-kg): 1 kg assumed; the thrust model and every force gain scale with it, so the commands do not depend on it, and m_hat (wide bounds) converges to the mass the hover throttle implies
#  - size from the mass (PX4's reference quad scaled): moment arm 0.2 m, inertia [0.02496, 0.02496, 0.02995] kg m^2
#  - THR_MDL_FAC = 0 describes the motors, so the normalized thrust the autopilot takes is linear in newtons (thrust_model.curve_factor 0)
#  - the bundled mock flies vehicles/px4_sih_quadx.yaml (--vehicle), not the assumed airframe
name: px4_sih
description: set up from the PX4 parameters by offboard setup (mass assumed)
vehicle: vehicles/px4_sih_quadx.yaml                     # the vehicle the bundled mock flies (`fly --config` without --connect)
controller:
  type: asmc
  output: rates
  rate_hz: 250
  nominal: {mass_kg: 1, inertia_kg_m2: [0.02496, 0.02496, 0.02995], gravity_m_s2: 9.80665}
  bounds:
    mass_kg: [0.25, 1.8]                                 # [m / 4, usable thrust / g]: wide, no mass guess
    inertia_kg_m2: [0.00832, 0.08985]                    # [I_min / 3, 3 I_max]
    force_disturbance_n: 2.942                           # 0.3 m g per axis
    drag_n_s_m: [0, 2]                                   # [0, 2 m / 1 s]
  limits:
    thrust_n: [2.353, 19.61]                             # [thrust min, thrust max] x T_max
    tilt_max_deg: 45                                     # MPC_TILTMAX_AIR
    rate_max_rad_s: [3.84, 3.84, 3.491]                  # MC_*RATE_MAX
  gains:
    asmc:
      c: 1.302                                           # w_p / (2 x 0.8)
      k_s: 3.333                                         # 2 x 0.8 x w_p x m, w_p = roll/pitch bandwidth / 2 = 2.08 rad/s
      k_omega: 18.83                                     # torque output only (unused with output: rates)
      k_q: 18.83                                         # m g / (0.125 x roll/pitch bandwidth): coupling gain T/k_q = 0.125 x bandwidth
      k_beta: [8.333, 8.333, 3.274]                      # 2 x attitude bandwidth, at most 20
      gamma: 0.16                                        # 0.16 x m
      alpha: 0                                           # inertia adaptation: torque output only
      s_max: 1                                           # [m/s] bound on |S| off the path
      coupling_max: 1                                    # [rad/s] bound on the coupling term
      gamma_d: 2.777                                     # m (k_s / m / (2 x 1))^2: the estimate loop damped at 1
      gamma_drag: 5.554                                  # 2 gamma_d = gamma_d / (0.71 m/s)^2
      velocity_tau_s: 0.1                                # below 1 / (2 pi tau) the loop's velocity follows the estimated position's derivative
      heading_tau_s: 0.1                                 # the yaw-rate command feeds forward how fast the estimated heading turns beyond the gyro
thrust_model:
  max_thrust_n: 19.61                                    # m g / MPC_THR_HOVER (hover thrust m g at 0.5)
  curve_factor: 0                                        # the autopilot linearizes its motors (see the header)
mission:                                                 # the first flight in the local frame; `fly --mission configs/missions/first_flight.yaml` flies it relative to the take-off point
  trajectory: {type: circle, radius_m: 1.5, speed_m_s: 1, center_m: [0, 0], altitude_m: 2.5, join: auto}
initial_state: {position_m: [0, 0, 0]}
sim: {duration_s: 10}
