"""Output limits shared by the controllers (compiled kernels).

Body rates are clamped preserving the direction of the roll/pitch demand: clipping each axis on its own turns
a tilt about a diagonal axis into a different rotation (with a yawed vehicle, a roll/pitch mix that can lock
into a limit cycle), so roll and pitch are scaled together and yaw, which moves the thrust axis not at all,
is clipped on its own.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def clamp_body_rates(rates, lim_roll, lim_pitch, lim_yaw):
    """Scale (roll, pitch) together into their limits, clip yaw; in place.  Returns True if anything bit."""
    sat = False
    k = 1.0
    if abs(rates[0]) > lim_roll:
        k = lim_roll / abs(rates[0])
    if abs(rates[1]) > lim_pitch:
        k = min(k, lim_pitch / abs(rates[1]))
    if k < 1.0:
        rates[0] *= k
        rates[1] *= k
        sat = True
    if rates[2] > lim_yaw:
        rates[2] = lim_yaw
        sat = True
    elif rates[2] < -lim_yaw:
        rates[2] = -lim_yaw
        sat = True
    return sat


@njit(cache=True)
def clamp_each(x, lim, offset):
    """Clip x[i] into +-lim[offset + i] for i = 0..2; in place.  Returns True if anything bit."""
    sat = False
    for i in range(3):
        if x[i] > lim[offset + i]:
            x[i] = lim[offset + i]
            sat = True
        elif x[i] < -lim[offset + i]:
            x[i] = -lim[offset + i]
            sat = True
    return sat


@njit(cache=True)
def clamp_scalar(x, lo, hi):
    """(x clipped into [lo, hi], whether it was clipped)."""
    if x > hi:
        return hi, True
    if x < lo:
        return lo, True
    return x, False
