# The first flight (the default of `offboard fly`): take off to 2.5 m, fly one smooth circle of 1.5 m radius
# at 1 m/s, come back above the take-off point and hand back to the autopilot to land. About 30 s.
name: first_flight
description: take off to 2.5 m, one 1.5 m circle at 1 m/s, land
frame: home                  # positions relative to the take-off point, NED (z negative = up) [m]
duration_s: 10               # the mission segment (one circle is 9.4 s); braking, return and landing follow
trajectory:
  type: circle
  radius_m: 1.5
  speed_m_s: 1.0
  center_m: [0, 0]
  altitude_m: 2.5            # above the take-off point
  join: auto                 # the circle starts at 1 m/s: join it smoothly from the hover at its start point
