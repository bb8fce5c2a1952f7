# Waypoints in our YAML: a 4 m square at 3 m, a hold and a yaw at each corner, a faster leg, back to the start.
# Fly it: offboard fly --mission configs/missions/square_waypoints.yaml   (or offboard sim --config ... --mission ...)
name: square_waypoints
description: 4 m square at 3 m with holds and yaw, then back above the take-off point
frame: home                  # positions relative to the take-off point, NED (z negative = up) [m]
trajectory:
  type: waypoints
  max_speed_m_s: 3.0         # the planner keeps every leg within these
  max_acc_m_s2: 2.0
  speed_m_s: 1.5             # default peak speed of a leg
  max_yaw_rate_deg_s: 45
  waypoints:
    - {position_m: [0, 0, -3], yaw_deg: 0, hold_s: 1}
    - {position_m: [4, 0, -3], yaw_deg: 90, hold_s: 2}
    - {position_m: [4, 4, -3], yaw_deg: 180, hold_s: 2, speed_m_s: 2.5}   # speed_m_s: this leg's peak
    - {position_m: [0, 4, -3], yaw_deg: 270, hold_s: 2}
    - {position_m: [0, 0, -3], yaw_deg: 360, hold_s: 1}
