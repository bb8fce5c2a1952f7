"""An exciting reference for adaptation tests: a 3-D Lissajous curve with a yaw oscillation, analytic up to snap.

p_i(t) = c_i + A_i sin(w_i t + phi_i), yaw(t) = Y sin(w_y t).  Incommensurate frequencies make every regressor
(accelerations for m_hat, velocities for the drag, a constant for d_hat, angular accelerations about every
axis for I_hat) persistently exciting and mutually independent.
"""

import numpy as np

from offboard.state import Reference

AMP = np.array([1.5, 1.2, 0.8])  # [m]
W = np.array([1.1, 1.7, 1.3])  # [rad/s]
PHI = np.array([0.0, 0.7, 1.9])
CENTER = np.array([0.0, 0.0, -5.0])
YAW_AMP, YAW_W = 0.8, 0.9  # [rad], [rad/s]


def exciting(t: float) -> Reference:
    ph = W * t + PHI
    s, c = np.sin(ph), np.cos(ph)
    d = np.empty((5, 3))
    d[0] = CENTER + AMP * s
    d[1] = AMP * W * c
    d[2] = -AMP * W**2 * s
    d[3] = -AMP * W**3 * c
    d[4] = AMP * W**4 * s
    y = YAW_W * t
    return Reference.from_array(d, YAW_AMP * np.sin(y), YAW_AMP * YAW_W * np.cos(y),
                                -YAW_AMP * YAW_W**2 * np.sin(y))


def start_state():
    """The reference's own state at t = 0 (no initial transient)."""
    from offboard.state import VehicleState
    r = exciting(0.0)
    return VehicleState.make(p=r.p, v=r.v)
