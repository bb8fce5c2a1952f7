"""Analytic shapes: helix, circle, figure-eight and hover.

All positions NED [m]; the horizontal angle ``theta`` is measured from north towards east, so a positive
angular rate is clockwise seen from above (the same sense as yaw). Each shape takes ``yaw`` = a fixed yaw
[rad] or ``"tangent"`` (face the horizontal direction of travel; yaw rate and acceleration are analytic and
the yaw is continuous -- it keeps growing on a circle instead of wrapping at +-pi).

``center`` is ``(n, e, d)``, or ``(n, e)`` together with ``altitude`` [m, positive up] (then d = -altitude).
"""

from __future__ import annotations

import math

import numpy as np

from offboard.state import Reference
from offboard.trajectory.base import TWO_PI, Trajectory, check_duration, tangent_yaw_rates, wrap_angle, yaw_mode


def _center(center, altitude) -> np.ndarray:
    c = [float(x) for x in center]
    if len(c) == 2:
        if altitude is None:
            raise ValueError("a 2-component center needs altitude (positive up)")
        c.append(-float(altitude))
    elif len(c) == 3:
        if altitude is not None:
            raise ValueError("give either altitude or a 3-component center (n, e, d), not both")
    else:
        raise ValueError(f"center must be (n, e) or (n, e, d), got {center!r}")
    if not all(math.isfinite(x) for x in c):
        raise ValueError(f"center must be finite, got {c}")
    return np.array(c)


def _positive(name: str, x) -> float:
    x = float(x)
    if not (x > 0.0 and math.isfinite(x)):
        raise ValueError(f"{name} must be > 0 and finite, got {x}")
    return x


# --------------------------------------------------------------------------------------------------------------
class _Orbit(Trajectory):
    """p = c + [r cos(theta), r sin(theta), -climb t], theta = phase + omega t (omega signed)."""

    def __init__(self, radius, omega, climb_rate, center, phase, yaw, duration):
        self.radius = _positive("radius", radius)
        self.omega = float(omega)
        if self.omega == 0.0 or not math.isfinite(self.omega):
            raise ValueError(f"angular rate must be non-zero and finite, got {omega}")
        self.climb_rate = float(climb_rate)
        if not math.isfinite(self.climb_rate):
            raise ValueError(f"climb rate must be finite, got {climb_rate}")
        self.center = np.asarray(center, dtype=float)
        self.phase = float(phase)
        self.tangent, self.yaw = yaw_mode(yaw)
        # direction of travel of c + r(cos, sin): theta + pi/2 when turning clockwise (omega > 0), else - pi/2
        self._yaw_off = wrap_angle(self.phase + math.copysign(0.5 * math.pi, self.omega))
        self.duration = check_duration(duration)

    @property
    def period(self) -> float:
        return TWO_PI / abs(self.omega)

    @property
    def speed(self) -> float:
        """Horizontal speed [m/s]."""
        return self.radius * abs(self.omega)

    def _eval(self, t: float) -> Reference:
        w = self.omega
        th = self.phase + w * t
        rc = self.radius * math.cos(th)
        rs = self.radius * math.sin(th)
        w2 = w * w
        c = self.center
        if self.tangent:
            yaw, yr = self._yaw_off + w * t, w
        else:
            yaw, yr = self.yaw, 0.0
        return Reference(
            np.array((c[0] + rc, c[1] + rs, c[2] - self.climb_rate * t)),
            np.array((-w * rs, w * rc, -self.climb_rate)),
            np.array((-w2 * rc, -w2 * rs, 0.0)),
            np.array((w2 * w * rs, -w2 * w * rc, 0.0)),
            np.array((w2 * w2 * rc, w2 * w2 * rs, 0.0)),
            yaw,
            yr,
            0.0,
        )


class Helix(_Orbit):
    """A true helix about the vertical axis through ``center``.

    p(t) = center + [r cos(theta), r sin(theta), -climb_rate t], theta = phase + omega t, so the distance to
    the axis is exactly ``radius`` and the climb rate [m/s, positive up] is constant. Give ``period`` [s] or
    ``angular_rate`` [rad/s] (both > 0); ``clockwise`` (seen from above) sets the sense. ``center`` is the
    axis point at t = 0. Unbounded (``duration = inf``) unless ``duration`` is given.
    """

    def __init__(self, radius: float, *, period: float | None = None, angular_rate: float | None = None,
                 climb_rate: float = 0.0, center=(0.0, 0.0, 0.0), altitude: float | None = None,
                 phase: float = 0.0, clockwise: bool = True, yaw: float | str = 0.0,
                 duration: float = math.inf):
        w = _rate(period, angular_rate, None, radius)
        super().__init__(radius, w if clockwise else -w, climb_rate, _center(center, altitude), phase, yaw,
                         duration)


class Circle(_Orbit):
    """A horizontal circle at constant speed: give ``speed`` [m/s] or ``period`` [s]; periodic (duration inf)."""

    def __init__(self, radius: float, *, speed: float | None = None, period: float | None = None,
                 center=(0.0, 0.0), altitude: float | None = None, phase: float = 0.0, clockwise: bool = True,
                 yaw: float | str = 0.0, duration: float = math.inf):
        w = _rate(period, None, speed, radius)
        super().__init__(radius, w if clockwise else -w, 0.0, _center(center, altitude), phase, yaw, duration)


def _rate(period, angular_rate, speed, radius) -> float:
    given = [x is not None for x in (period, angular_rate, speed)]
    if sum(given) != 1:
        raise ValueError("give exactly one of period, angular rate, speed")
    if period is not None:
        return TWO_PI / _positive("period", period)
    if angular_rate is not None:
        return _positive("angular rate", angular_rate)
    return _positive("speed", speed) / _positive("radius", radius)


# --------------------------------------------------------------------------------------------------------------
_FACT = (1.0, 1.0, 2.0, 6.0, 24.0)
_BERNOULLI_Y = 2.0 * math.sqrt(2.0)  # 1 / max|sin cos / (1 + sin^2)|


def _jmul(a, b):
    """Product of two truncated Taylor series (5 normalised coefficients f^(k)/k!)."""
    a0, a1, a2, a3, a4 = a
    b0, b1, b2, b3, b4 = b
    return (a0 * b0, a0 * b1 + a1 * b0, a0 * b2 + a1 * b1 + a2 * b0, a0 * b3 + a1 * b2 + a2 * b1 + a3 * b0,
            a0 * b4 + a1 * b3 + a2 * b2 + a3 * b1 + a4 * b0)


def _jdiv(a, b):
    """Quotient a / b of two truncated Taylor series."""
    b0, b1, b2, b3, b4 = b
    q0 = a[0] / b0
    q1 = (a[1] - b1 * q0) / b0
    q2 = (a[2] - b1 * q1 - b2 * q0) / b0
    q3 = (a[3] - b1 * q2 - b2 * q1 - b3 * q0) / b0
    q4 = (a[4] - b1 * q3 - b2 * q2 - b3 * q1 - b4 * q0) / b0
    return (q0, q1, q2, q3, q4)


class FigureEight(Trajectory):
    """A horizontal figure-eight (lemniscate) of total ``width`` [m] along north and ``height`` [m] along east.

    theta = phase + 2 pi t / period.
    ``shape="gerono"``:    n = c_n + (W/2) sin(theta),  e = c_e + (H/2) sin(2 theta)
                           (centre crossing at theta = 0).
    ``shape="bernoulli"``: n = c_n + (W/2) cos(theta) / (1 + sin^2 theta),
                           e = c_e + (H/2) 2 sqrt(2) sin(theta) cos(theta) / (1 + sin^2 theta)
                           (starts at the north tip at theta = 0).
    Derivatives of the Bernoulli form come from truncated-Taylor (jet) arithmetic: exact, not numerical.

    Tangent yaw: over one lap the heading of a figure-eight swings back and forth (winding number 0) through
    less than 2 pi, so at construction we find the middle ``c`` of that swing and return
    ``c + atan2`` of the velocity rotated by ``-c``: continuous with no unwrapping state.
    """

    def __init__(self, width: float, height: float, period: float, *, shape: str = "gerono",
                 center=(0.0, 0.0), altitude: float | None = None, phase: float = 0.0,
                 yaw: float | str = 0.0, duration: float = math.inf):
        if shape not in ("gerono", "bernoulli"):
            raise ValueError(f"shape must be 'gerono' or 'bernoulli', got {shape!r}")
        self.shape = shape
        self.width = _positive("width", width)
        self.height = _positive("height", height)
        self.period = _positive("period", period)
        self.omega = TWO_PI / self.period
        self.center = _center(center, altitude)
        self.phase = float(phase)
        self._an = 0.5 * self.width
        self._ae = 0.5 * self.height * (_BERNOULLI_Y if shape == "bernoulli" else 1.0)
        self.tangent, self.yaw = yaw_mode(yaw)
        self.duration = check_duration(duration)
        self._yaw_c, self._cc, self._sc = 0.0, 1.0, 0.0
        if self.tangent:
            th = np.linspace(0.0, TWO_PI, 2881)
            head = np.unwrap([math.atan2(d[1][1], d[1][0]) for d in (self._derivs(x) for x in th)])
            span = head.max() - head.min()
            if abs(head[-1] - head[0]) > 1e-6 or span > TWO_PI - 0.2:  # never for these curves
                raise ValueError("tangent yaw: the heading of this curve winds; cannot make it continuous")
            self._yaw_c = wrap_angle(0.5 * (head.max() + head.min()))
            self._cc, self._sc = math.cos(self._yaw_c), math.sin(self._yaw_c)

    def _derivs(self, th: float):
        """(n, e) and their t-derivatives 1..4 at angle theta, as 5 pairs."""
        w = self.omega
        an, ae = self._an, self._ae
        if self.shape == "gerono":
            s, c = math.sin(th), math.cos(th)
            s2, c2 = 2.0 * s * c, c * c - s * s
            w2, v2 = w * w, 4.0 * w * w  # (2w)^2
            return ((an * s, ae * s2), (an * w * c, ae * 2.0 * w * c2), (-an * w2 * s, -ae * v2 * s2),
                    (-an * w2 * w * c, -ae * v2 * 2.0 * w * c2), (an * w2 * w2 * s, ae * v2 * v2 * s2))
        s0, c0 = math.sin(th), math.cos(th)
        w2, w3 = w * w, w * w * w
        S = (s0, c0 * w, -s0 * w2 / 2.0, -c0 * w3 / 6.0, s0 * w2 * w2 / 24.0)
        C = (c0, -s0 * w, -c0 * w2 / 2.0, s0 * w3 / 6.0, c0 * w2 * w2 / 24.0)
        den = _jmul(S, S)
        den = (1.0 + den[0],) + den[1:]
        x = _jdiv(C, den)
        y = _jdiv(_jmul(S, C), den)
        return tuple((an * x[k] * _FACT[k], ae * y[k] * _FACT[k]) for k in range(5))

    def _eval(self, t: float) -> Reference:
        (pn, pe), (vn, ve), (a_n, a_e), (jn, je), (sn, se) = self._derivs(self.phase + self.omega * t)
        c = self.center
        if self.tangent:
            cc, sc = self._cc, self._sc
            yaw = self._yaw_c + math.atan2(cc * ve - sc * vn, cc * vn + sc * ve)
            yr, ya = tangent_yaw_rates(vn, ve, a_n, a_e, jn, je)
        else:
            yaw, yr, ya = self.yaw, 0.0, 0.0
        return Reference(
            np.array((c[0] + pn, c[1] + pe, c[2])),
            np.array((vn, ve, 0.0)),
            np.array((a_n, a_e, 0.0)),
            np.array((jn, je, 0.0)),
            np.array((sn, se, 0.0)),
            yaw,
            yr,
            ya,
        )


# --------------------------------------------------------------------------------------------------------------
class Hover(Trajectory):
    """A fixed point ``position`` [m] NED with fixed ``yaw`` [rad]; lasts ``duration`` [s] (default inf)."""

    def __init__(self, position, yaw: float = 0.0, duration: float = math.inf):
        self.position = np.array([float(x) for x in position])
        if self.position.shape != (3,) or not np.all(np.isfinite(self.position)):
            raise ValueError(f"position must be 3 finite numbers, got {position!r}")
        tangent, self.yaw = yaw_mode(yaw)
        if tangent:
            raise ValueError("a hover has no direction of travel: yaw must be a number")
        self.duration = check_duration(duration)

    def _eval(self, t: float) -> Reference:
        return Reference(self.position.copy(), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), self.yaw, 0.0, 0.0)
