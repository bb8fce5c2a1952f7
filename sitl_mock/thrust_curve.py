"""PX4's normalized-thrust path from a collective command to real newtons.

PX4 (body-rate offboard) passes the normalized collective ``u`` in [0, 1] and the normalized torque to control
allocation, which produces a per-motor *normalized thrust* ``u_i`` in [0, 1].  The output driver then turns
``u_i`` into a motor signal ``s_i`` with the THR_MDL_FAC model it *believes*::

    u_i = f s_i^2 + (1 - f) s_i           f = THR_MDL_FAC (rate_loop.thr_mdl_fac)

(``s_i`` is the positive root).  The motor then produces its TRUE thrust::

    F_i = max_thrust_n * (c s_i^2 + (1 - c) s_i)     c = motors.curve_factor

When f == c the two cancel: ``F_i = u_i * max_thrust_n`` and a collective ``u`` gives ``u * 4 * max_thrust_n``.
A mismatch (f != c) makes the collective-to-newtons map nonlinear, as on a badly identified real vehicle.

The root is computed in the cancellation-free form ``s = 2u / ((1 - f) + sqrt((1 - f)^2 + 4 f u))``, valid
for every f in [0, 1] (f = 0: s = u; f = 1: s = sqrt(u)).  Inputs are clipped to [0, 1].
Numpy functions here are vectorised; the ``*_scalar`` twins are numba kernels for the vehicle loop.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def signal_from_normalized_scalar(u, f):
    """PX4's THR_MDL_FAC inverse for one motor: s with f s^2 + (1-f) s = u (u clipped to [0, 1])."""
    if not (u > 0.0):
        return 0.0
    if u > 1.0:
        u = 1.0
    a = 1.0 - f
    return 2.0 * u / (a + np.sqrt(a * a + 4.0 * f * u))


@njit(cache=True)
def curve_scalar(s, c):
    """Relative thrust of signal s in [0, 1] for the curve c s^2 + (1-c) s."""
    if not (s > 0.0):
        return 0.0
    if s > 1.0:
        s = 1.0
    return c * s * s + (1.0 - c) * s


def signal_from_normalized(u, thr_mdl_fac: float):
    """Vectorised PX4 inverse: the motor signal s in [0, 1] for per-motor normalized thrust(s) u."""
    u = np.clip(np.nan_to_num(np.asarray(u, dtype=float), nan=0.0), 0.0, 1.0)
    a = 1.0 - float(thr_mdl_fac)
    den = a + np.sqrt(a * a + 4.0 * float(thr_mdl_fac) * u)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(u > 0.0, 2.0 * u / np.where(den > 0.0, den, 1.0), 0.0)
    return s


def relative_thrust(s, curve_factor: float):
    """The motor curve: thrust / max for signal(s) s in [0, 1]."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    c = float(curve_factor)
    return c * s * s + (1.0 - c) * s


def true_thrust_n(u, thr_mdl_fac: float, curve_factor: float, max_thrust_n: float):
    """Real per-motor thrust [N] for per-motor normalized thrust(s) u through PX4's model and the true curve."""
    return float(max_thrust_n) * relative_thrust(signal_from_normalized(u, thr_mdl_fac), curve_factor)


def normalized_for_thrust(thrust_n, thr_mdl_fac: float, curve_factor: float, max_thrust_n: float):
    """Inverse of :func:`true_thrust_n`: the per-motor normalized command that gives ``thrust_n`` [N].

    Values above what the motor can give come out as NaN.
    """
    rel = np.asarray(thrust_n, dtype=float) / float(max_thrust_n)
    ok = (rel >= 0.0) & (rel <= 1.0 + 1e-12)
    s = signal_from_normalized(np.clip(rel, 0.0, 1.0), curve_factor)  # same quadratic, true coefficient
    f = float(thr_mdl_fac)
    u = f * s * s + (1.0 - f) * s
    return np.where(ok, u, np.nan)


def collective_thrust_n(u, thr_mdl_fac: float, curve_factor: float, max_thrust_n: float,
                        efficiency=(1.0, 1.0, 1.0, 1.0)):
    """Total real thrust [N] of a collective command u (no torque: every motor gets u)."""
    per = true_thrust_n(np.asarray(u, dtype=float)[..., None], thr_mdl_fac, curve_factor, max_thrust_n)
    return np.sum(per * np.asarray(efficiency, dtype=float), axis=-1)


def px4_motor_thrusts(thrust_normalized: float, torque_nm, motors, thr_mdl_fac: float, *, airmode=False):
    """The whole PX4 path for one command: (true per-motor thrusts [N] before efficiency, Allocation).

    The collective ``thrust_normalized`` and the torque [N m] are allocated in *believed* newtons
    (u * 4 * max_thrust_n) by the quad-X mixer, each motor's share divided by max_thrust_n is the per-motor
    normalized thrust, which PX4's THR_MDL_FAC inverse and the true curve turn into newtons.
    """
    from sitl_mock.mixer import Mixer

    mix = Mixer.from_motors(motors)
    alloc = mix.allocate(4.0 * motors.max_thrust_n * float(thrust_normalized), torque_nm, airmode=airmode)
    u_i = alloc.motor_thrust_n / motors.max_thrust_n
    return true_thrust_n(u_i, thr_mdl_fac, motors.curve_factor, motors.max_thrust_n), alloc


__all__ = ["signal_from_normalized", "relative_thrust", "true_thrust_n", "normalized_for_thrust",
           "collective_thrust_n", "px4_motor_thrusts", "signal_from_normalized_scalar", "curve_scalar"]
