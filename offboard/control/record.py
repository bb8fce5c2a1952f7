"""Filling the diagnostics record (layout in offboard/control/base.py, REC_*) from inside the kernels."""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def write_status(out, q_err, F, m_hat, I_hat, thrust_sat, tilt_sat, rate_sat, torque_sat, adapting, lyapunov):
    """out[20:37]: q_err, F, m_hat, I_hat, the four saturation flags, adapting and the Lyapunov value; the rest of
    the output (out[37:]) is zeroed for the writers below and the controller's own fields (written after)."""
    out[20:24] = q_err
    out[24:27] = F
    out[27] = m_hat
    out[28:31] = I_hat
    out[31] = thrust_sat
    out[32] = tilt_sat
    out[33] = rate_sat
    out[34] = torque_sat
    out[35] = adapting
    out[36] = lyapunov
    out[37:] = 0.0  # zero unless the controller writes them (write_force_estimates, write_attitude_terms, ...)


@njit(cache=True)
def write_force_estimates(out, d_hat, drag_hat):
    """out[37:43]: the force-disturbance estimate d_hat [N] (NED) and the drag estimate [N s/m] per axis."""
    out[37:40] = d_hat
    out[40:43] = drag_hat


@njit(cache=True)
def write_attitude_terms(out, omega_d_body, coupling):
    """out[46:52]: R(Q~)^T Omega_d and the coupling term sat((T / k_q) Pi^T sat(S)) [rad/s, body FRD] (out[52:55],
    the heading-consistency rate, is written by the ASMC class around the kernel)."""
    out[46:49] = omega_d_body
    out[49:52] = coupling
