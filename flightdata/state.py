"""The vehicle state record shared by the app (offboard) and the bundled vehicle (sitl_mock).

Frames and units: world NED [m, m/s], body FRD [rad/s], quaternion scalar-last body->NED.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import math

import numpy as np


def _vec(x, n=3) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64).reshape(n)
    return a


@dataclass(slots=True)
class VehicleState:
    """Vehicle state at time ``t`` [s] (vehicle time).

    p: position NED [m]; v: velocity NED [m/s]; q: attitude [x, y, z, w] body FRD -> NED;
    w: body angular velocity FRD [rad/s].
    """

    t: float
    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    w: np.ndarray

    @staticmethod
    def make(t=0.0, p=(0, 0, 0), v=(0, 0, 0), q=(0, 0, 0, 1), w=(0, 0, 0)) -> "VehicleState":
        return VehicleState(float(t), _vec(p), _vec(v), _vec(q, 4), _vec(w))

    def is_finite(self) -> bool:
        # one sum instead of 13 checks (on every control step): a NaN or an infinity anywhere makes it non-finite
        # (and so does a sum beyond 1e308 of finite entries, which is no state either)
        s = float(self.p.sum() + self.v.sum() + self.q.sum() + self.w.sum())
        return math.isfinite(self.t) and math.isfinite(s)


__all__ = ["VehicleState"]
