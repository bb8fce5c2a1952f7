"""offboard: adaptive sliding-mode offboard control for quadrotors (PX4 OFFBOARD, ArduPilot GUIDED).

Conventions everywhere in this package: SI units, world frame NED, body frame FRD, quaternions
scalar-last ``[x, y, z, w]`` (Hamilton product) describing the body->NED rotation.
"""

__version__ = "0.1.0"
