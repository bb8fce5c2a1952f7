"""3x3 / 3-vector products for the compiled kernels.

numba lowers ``@`` on 2-D arrays to a BLAS call, whose fixed overhead (~0.5 us) dwarfs a 3x3 product; these
explicit loops compile to a few dozen instructions.  Use them inside ``njit`` kernels; plain numpy is fine
elsewhere.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def mv3(m, x):
    """m @ x for a 3x3 matrix and a 3-vector."""
    out = np.empty(3)
    for i in range(3):
        out[i] = m[i, 0] * x[0] + m[i, 1] * x[1] + m[i, 2] * x[2]
    return out


@njit(cache=True)
def mtv3(m, x):
    """m.T @ x for a 3x3 matrix and a 3-vector."""
    out = np.empty(3)
    for i in range(3):
        out[i] = m[0, i] * x[0] + m[1, i] * x[1] + m[2, i] * x[2]
    return out


@njit(cache=True)
def mm3(a, b):
    """a @ b for 3x3 matrices."""
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]
    return out
