"""PX4 quad-X mixer: per-motor thrusts <-> (collective thrust, body torque), and a prioritised allocation.

Layout (body FRD: x forward, y right, z down; arms at 45 deg, arm length L, d = L / sqrt(2))::

    motor  position (x, y)   spin seen from above   yaw torque per newton
    1      front-right (+d, +d)   CCW                   +c
    2      rear-left   (-d, -d)   CCW                   +c
    3      front-left  (+d, -d)   CW                    -c
    4      rear-right  (-d, +d)   CW                    -c

This is PX4's ``quad_x`` geometry (CA_ROTORn_PX/PY and the sign of CA_ROTORn_KM: positive for a CCW rotor).

Spin / yaw-torque sign convention (derived, and checked in tests/unit/test_mixer.py):
"Seen from above" is a map view looking down the NED z axis, north/forward up the page, east/right to the
right.  A clockwise blade tip at +x therefore moves towards +y, so a CW rotor's spin vector is +z (down) in
FRD; a CCW rotor spins about -z.  Air drag on the blades opposes the spin, so the motor drives the rotor with
a torque along its spin vector and the airframe feels the opposite, reaction torque.  Hence:

* a CW rotor yaws the body CCW seen from above: a torque about -z_FRD (negative yaw, heading decreases);
* a CCW rotor yaws the body CW seen from above: a torque about +z_FRD (positive yaw, heading increases).

The yaw torque of motor i is ``SPIN[i] * yaw_moment_coeff_m * f_i`` with ``SPIN = [+1, +1, -1, -1]``
(+1 = CCW).  Each thrust f_i >= 0 acts along body -z at r_i = (x_i, y_i, 0), giving r x F = (-y_i f, x_i f, 0):
the right-hand motors roll the body left (negative roll), the front motors pitch the nose up.

Effectiveness ``B`` (4x4): ``[T, tau_x, tau_y, tau_z] = B @ f``.

Allocation (``allocate``), PX4-like (MC_AIRMODE = 0 unless ``airmode=True``), lexicographic priorities:

1. when the exact solution ``f = pinv(B) @ [T, tau]`` lies in [0, max] it is returned unchanged;
2. otherwise roll/pitch torque comes first: it is kept whole whenever it fits at all (yaw and collective being
   free to move, the collective only *down* as PX4 without airmode; ``airmode=True`` lets it rise too), and
   only if it does not fit is it scaled down, uniformly so that its direction is kept;
3. then the collective: as close to the demand as the roll/pitch allows (reduced at the top, and -- airmode
   only -- raised at the bottom);
4. yaw goes last: scaled towards zero (never reversed) until every motor fits.
   So yaw is given up first, then collective, roll/pitch only as a last resort.
5. Saturation is reported as PX4's control allocator does: per torque axis, ``saturated_positive`` when the
   allocated torque is below the demanded one (more positive demand cannot be met), ``saturated_negative`` for
   the opposite; the rate controller stops integrating in that direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

SPIN = np.array([1.0, 1.0, -1.0, -1.0])  # +1 = CCW seen from above (positive yaw reaction torque)
MOTOR_NAMES = ("front-right CCW", "rear-left CCW", "front-left CW", "rear-right CW")


def motor_positions(arm_length_m: float) -> np.ndarray:
    """(4, 3) rotor positions in body FRD [m], PX4 quad-X order."""
    d = float(arm_length_m) / np.sqrt(2.0)
    return np.array([[d, d, 0.0], [-d, -d, 0.0], [d, -d, 0.0], [-d, d, 0.0]])


def effectiveness_matrix(arm_length_m: float, yaw_moment_coeff_m: float) -> np.ndarray:
    """B (4x4) with ``[T, tau_x, tau_y, tau_z] = B @ f`` for per-motor thrusts f [N] (T [N], tau [N m])."""
    r = motor_positions(arm_length_m)
    b = np.zeros((4, 4))
    b[0, :] = 1.0
    b[1, :] = -r[:, 1]
    b[2, :] = r[:, 0]
    b[3, :] = SPIN * float(yaw_moment_coeff_m)
    return b


def allocation_matrix(arm_length_m: float, yaw_moment_coeff_m: float) -> np.ndarray:
    """The (pseudo-)inverse of B: ``f = A @ [T, tau]`` when nothing saturates (yaw column 0 if c = 0)."""
    return np.linalg.pinv(effectiveness_matrix(arm_length_m, yaw_moment_coeff_m))


def thrust_torque(motor_thrust_n, arm_length_m: float, yaw_moment_coeff_m: float) -> tuple[float, np.ndarray]:
    """(collective thrust [N], body torque [N m]) produced by per-motor thrusts [N]."""
    w = effectiveness_matrix(arm_length_m, yaw_moment_coeff_m) @ np.asarray(motor_thrust_n, dtype=float)
    return float(w[0]), w[1:].copy()


@njit(cache=True)
def _clip(v, lo, hi):
    if v < lo:
        return lo
    if v > hi:
        return hi
    return v


@njit(cache=True)
def _yaw_set(alpha, beta, fmax, y):
    """Interval of yaw offsets y' (between 0 and y) compatible with roll/pitch half-spreads alpha, beta."""
    ylim = 0.5 * (fmax - alpha - beta)
    s_lo = min(0.0, y)
    s_hi = max(0.0, y)
    return max(s_lo, -ylim), min(s_hi, ylim)


@njit(cache=True)
def _c_lo(alpha, beta, fmax, y):
    """Lowest collective per motor that fits roll/pitch (alpha, beta) with some admissible yaw offset."""
    s_lo, s_hi = _yaw_set(alpha, beta, fmax, y)
    yp = _clip(0.5 * (alpha - beta), s_lo, s_hi)
    return max(alpha - yp, beta + yp)


@njit(cache=True)
def _c_hi(alpha, beta, fmax, y):
    s_lo, s_hi = _yaw_set(alpha, beta, fmax, y)
    yp = _clip(0.5 * (beta - alpha), s_lo, s_hi)
    return min(fmax - alpha - yp, fmax - beta + yp)


@njit(cache=True)
def _rp_feasible(k, a, b, y, fmax, c0, airmode):
    alpha = k * abs(a)
    beta = k * abs(b)
    tol = 1e-12 * fmax
    if alpha > 0.5 * fmax + tol or beta > 0.5 * fmax + tol:
        return False
    if airmode == 0 and _c_lo(alpha, beta, fmax, y) > c0 + tol:
        return False
    return True


@njit(cache=True)
def allocate_kernel(a, b, fmax, thrust, tx, ty, tz, airmode, f_out, sat_pos, sat_neg):
    """Prioritised allocation (see module docstring) into f_out (4); fills sat_pos/sat_neg (3, 0/1).

    a: allocation matrix (4x4, pinv of b), b: effectiveness (4x4), fmax: per-motor max thrust [N].
    Returns the scale applied to roll/pitch (1 = whole).

    Quad-X structure used: the roll/pitch part of the unconstrained solution is [ra, -ra, rb, -rb] and the
    yaw part [y, y, -y, -y], so the diagonal pairs (1, 2) and (3, 4) have means c + y', c - y' and half
    spreads k|ra|, k|rb|.  With that, each priority level is a 1-D problem solved exactly (roll/pitch scale k
    by bisection on a monotone feasibility test).
    """
    ra = a[0, 1] * tx + a[0, 2] * ty
    rb = a[2, 1] * tx + a[2, 2] * ty
    y = a[0, 3] * tz
    if not np.isfinite(ra):
        ra = 0.0
    if not np.isfinite(rb):
        rb = 0.0
    if not np.isfinite(y):
        y = 0.0
    c0 = 0.25 * thrust
    if not (c0 > 0.0):  # also catches NaN
        c0 = 0.0
    if c0 > fmax:
        c0 = fmax
    # 1. roll/pitch scale: largest k in [0, 1] that fits (with any admissible yaw help)
    if _rp_feasible(1.0, ra, rb, y, fmax, c0, airmode):
        k = 1.0
    else:
        lo = 0.0
        hi = 1.0
        for _ in range(48):
            mid = 0.5 * (lo + hi)
            if _rp_feasible(mid, ra, rb, y, fmax, c0, airmode):
                lo = mid
            else:
                hi = mid
        k = lo
    alpha = k * abs(ra)
    beta = k * abs(rb)
    # 2. collective: as close to the demand as roll/pitch allows (only reduced unless airmode)
    c = c0
    chi = _c_hi(alpha, beta, fmax, y)
    if c > chi:
        c = chi
    if airmode != 0:
        clo = _c_lo(alpha, beta, fmax, y)
        if c < clo:
            c = clo
    # 3. yaw: the offset closest to the demand that keeps both pairs inside [0, fmax]
    s_lo, s_hi = _yaw_set(alpha, beta, fmax, y)
    s_lo = max(s_lo, max(alpha - c, c - fmax + beta))
    s_hi = min(s_hi, min(fmax - alpha - c, c - beta))
    yp = _clip(y, s_lo, s_hi) if s_lo <= s_hi else 0.5 * (s_lo + s_hi)  # (empty only by rounding)
    f_out[0] = c + k * ra + yp
    f_out[1] = c - k * ra + yp
    f_out[2] = c + k * rb - yp
    f_out[3] = c - k * rb - yp
    for i in range(4):
        f_out[i] = _clip(f_out[i], 0.0, fmax)
    # saturation flags from the unallocated torque (demanded - achieved)
    for j in range(3):
        want = tx if j == 0 else (ty if j == 1 else tz)
        got = 0.0
        for i in range(4):
            got += b[j + 1, i] * f_out[i]
        un = want - got
        tol = 1e-6 * (1.0 + abs(want))
        sat_pos[j] = 1.0 if un > tol else 0.0
        sat_neg[j] = 1.0 if un < -tol else 0.0
    return k


@dataclass(frozen=True)
class Allocation:
    """Result of :func:`allocate`: per-motor thrusts [N] and what they actually produce."""

    motor_thrust_n: np.ndarray
    thrust_n: float
    torque_nm: np.ndarray
    saturated_positive: np.ndarray  # (3,) bool, per torque axis
    saturated_negative: np.ndarray
    roll_pitch_scale: float  # 1.0 = roll/pitch torque delivered whole
    thrust_demand_n: float = float("nan")

    @property
    def thrust_saturated(self) -> bool:
        """The collective differs from the demand (clipped to [0, 4 max] or reduced for roll/pitch)."""
        return bool(abs(self.thrust_n - self.thrust_demand_n) > 1e-6 * (1.0 + abs(self.thrust_demand_n)))

    @property
    def saturated(self) -> bool:
        """True if any torque axis or the collective could not be delivered as demanded."""
        return bool(self.saturated_positive.any() or self.saturated_negative.any() or self.thrust_saturated)


class Mixer:
    """The quad-X mixer of one airframe (geometry and per-motor limit)."""

    def __init__(self, arm_length_m: float, yaw_moment_coeff_m: float, max_thrust_n: float):
        self.arm_length_m = float(arm_length_m)
        self.yaw_moment_coeff_m = float(yaw_moment_coeff_m)
        self.max_thrust_n = float(max_thrust_n)
        self.effectiveness = effectiveness_matrix(arm_length_m, yaw_moment_coeff_m)
        self.allocation = allocation_matrix(arm_length_m, yaw_moment_coeff_m)

    @classmethod
    def from_motors(cls, motors) -> "Mixer":
        """From a :class:`sitl_mock.params.MotorParams`."""
        return cls(motors.arm_length_m, motors.yaw_moment_coeff_m, motors.max_thrust_n)

    def wrench(self, motor_thrust_n) -> tuple[float, np.ndarray]:
        """(T [N], tau [N m]) from per-motor thrusts [N]."""
        w = self.effectiveness @ np.asarray(motor_thrust_n, dtype=float)
        return float(w[0]), w[1:].copy()

    def allocate(self, thrust_n: float, torque_nm, *, airmode: bool = False) -> Allocation:
        """Per-motor thrusts in [0, max_thrust_n] for a demanded collective [N] and body torque [N m]."""
        tau = np.asarray(torque_nm, dtype=float).reshape(3)
        f = np.empty(4)
        sp = np.zeros(3)
        sn = np.zeros(3)
        k = allocate_kernel(self.allocation, self.effectiveness, self.max_thrust_n, float(thrust_n),
                            tau[0], tau[1], tau[2], 1 if airmode else 0, f, sp, sn)
        t, torque = self.wrench(f)
        return Allocation(f, t, torque, sp > 0.5, sn > 0.5, float(k), float(thrust_n))


def allocate(thrust_n: float, torque_nm, arm_length_m: float, yaw_moment_coeff_m: float, max_thrust_n: float,
             *, airmode: bool = False) -> Allocation:
    """Functional form of :meth:`Mixer.allocate`."""
    return Mixer(arm_length_m, yaw_moment_coeff_m, max_thrust_n).allocate(thrust_n, torque_nm, airmode=airmode)


__all__ = ["SPIN", "MOTOR_NAMES", "motor_positions", "effectiveness_matrix", "allocation_matrix", "thrust_torque",
           "allocate_kernel", "Allocation", "Mixer", "allocate"]
