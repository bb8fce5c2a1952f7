"""The projection operator that keeps adaptive estimates inside known bounds (paper, Proj(.)).

The paper's operator stops the estimate's derivative at the boundary when it points outward.  In discrete
time that alone lets an Euler step overshoot the bound, so ``projected_step`` also clips the result: the
estimate is inside ``[lo, hi]`` after every step, for any finite input.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def proj(theta, rate, lo, hi):
    """Proj(rate) elementwise: zero where theta is at/over a bound and rate points further out."""
    out = rate.copy()
    for i in range(theta.shape[0]):
        if theta[i] >= hi[i] and rate[i] > 0.0:
            out[i] = 0.0
        elif theta[i] <= lo[i] and rate[i] < 0.0:
            out[i] = 0.0
        elif not np.isfinite(rate[i]):
            out[i] = 0.0
    return out


@njit(cache=True)
def projected_step(theta, rate, dt, lo, hi):
    """theta + dt * Proj(rate), clipped into [lo, hi]; non-finite rates are ignored (treated as 0)."""
    r = proj(theta, rate, lo, hi)
    out = theta + dt * r
    for i in range(theta.shape[0]):
        if out[i] > hi[i]:
            out[i] = hi[i]
        elif out[i] < lo[i]:
            out[i] = lo[i]
    return out
