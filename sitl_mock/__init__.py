"""sitl_mock: a pure-Python quadrotor (rigid body, motors, PX4-style rate loop) with a MAVLink autopilot face.

The physics (``plant``, ``rate_control``, ``vehicle``) is importable without any networking.
"""
