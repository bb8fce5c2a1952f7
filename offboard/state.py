"""The two records that cross every layer: the vehicle state and a trajectory sample.

Frames and units: world NED [m, m/s], body FRD [rad/s], quaternion scalar-last body->NED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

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


class Reference:
    """A trajectory sample: position and its derivatives up to snap (NED, SI) and yaw with two derivatives.

    p [m], v [m/s], a [m/s^2], j [m/s^3], s [m/s^4] are the rows of one (5, 3) array ``d`` (so a kernel or
    a log takes the whole sample in one argument / one copy); yaw [rad] about NED down, yaw_rate [rad/s],
    yaw_acc [rad/s^2].
    """

    __slots__ = ("d", "yaw", "yaw_rate", "yaw_acc")

    def __init__(self, p, v=None, a=None, j=None, s=None, yaw=0.0, yaw_rate=0.0, yaw_acc=0.0):
        d = np.zeros((5, 3))
        d[0] = p
        for i, x in enumerate((v, a, j, s)):
            if x is not None:
                d[i + 1] = x
        self.d = d
        self.yaw = float(yaw)
        self.yaw_rate = float(yaw_rate)
        self.yaw_acc = float(yaw_acc)

    @classmethod
    def from_array(cls, d: np.ndarray, yaw=0.0, yaw_rate=0.0, yaw_acc=0.0) -> "Reference":
        """Wrap a (5, 3) float64 array [p; v; a; j; s] without copying (the fast path for generators)."""
        r = cls.__new__(cls)
        r.d = d
        r.yaw = yaw
        r.yaw_rate = yaw_rate
        r.yaw_acc = yaw_acc
        return r

    @staticmethod
    def _row(i):
        def get(self):
            return self.d[i]

        def set_(self, value):
            self.d[i] = value

        return property(get, set_)

    p = _row(0)
    v = _row(1)
    a = _row(2)
    j = _row(3)
    s = _row(4)

    @staticmethod
    def hover(p, yaw=0.0) -> "Reference":
        return Reference(_vec(p), yaw=float(yaw))

    def __repr__(self) -> str:
        return (f"Reference(p={self.p.tolist()}, v={self.v.tolist()}, a={self.a.tolist()}, yaw={self.yaw:.4f}, "
                f"yaw_rate={self.yaw_rate:.4f})")
