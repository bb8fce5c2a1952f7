"""Safety monitors and output clamps: pure functions of the state, its age and the command (no I/O, no clock).

What they catch and what the runtime then does (offboard/runtime/sequence.py):

* stale state (no new state for ``stale_s``; in lockstep a gap of ``stale_s`` of vehicle time between two
  states) and non-finite state -> stop streaming setpoints (a blind setpoint is worse than the autopilot's own
  failsafe) and hand the vehicle back (land by default);
* geofence (horizontal distance from home), altitude above home above the ceiling, tracking error beyond
  ``max_error_m`` -> hold position with the controller while the vehicle is handed back;
* every outgoing command is clamped: body rates per axis (PX4 does not clamp offboard rates), collective
  thrust in newtons, and nothing non-finite ever reaches the link (a non-finite command becomes the safe
  command: zero rates, hover thrust of the current mass estimate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from offboard.state import VehicleState


@dataclass(frozen=True)
class SafetyLimits:
    """stale_s: max state age [s]; fence_radius_m: max horizontal distance from home [m]; ceiling_m: max
    height above home [m]; max_error_m: max |p - p_ref| before the flight is called off [m];
    rate_max_rad_s: per-axis body-rate clamp [rad/s]; thrust_n: (min, max) collective clamp [N]."""

    stale_s: float = 0.2
    fence_radius_m: float = 60.0
    ceiling_m: float = 40.0
    max_error_m: float = 3.0
    rate_max_rad_s: tuple = (7.0, 7.0, 3.0)
    thrust_n: tuple = (0.0, math.inf)

    def __post_init__(self):
        if not self.stale_s > 0:
            raise ValueError(f"stale_s must be > 0, got {self.stale_s}")
        if not (self.fence_radius_m > 0 and self.ceiling_m > 0 and self.max_error_m > 0):
            raise ValueError("fence radius, ceiling and max error must be > 0")


@dataclass(frozen=True)
class Fault:
    """A reason to stop flying: kind is 'stale', 'nan', 'geofence', 'ceiling' or 'tracking'; blind: whether
    the state can no longer be trusted (then no setpoints at all)."""

    kind: str
    detail: str
    blind: bool

    def __str__(self) -> str:
        return f"{self.kind}: {self.detail}"


def check_state(state: VehicleState | None, age_s: float, limits: SafetyLimits) -> Fault | None:
    """Stale or non-finite state."""
    if state is None:
        return Fault("stale", "no state received", True)
    if not age_s <= limits.stale_s:
        return Fault("stale", f"newest state is {age_s * 1e3:.0f} ms old (limit {limits.stale_s * 1e3:.0f} ms)",
                     True)
    if not state.is_finite():
        return Fault("nan", "non-finite vehicle state", True)
    return None


def check_envelope(p, home, p_ref, limits: SafetyLimits) -> Fault | None:
    """Geofence, ceiling and tracking error (positions NED [m]; home: the take-off point)."""
    d = np.asarray(p, dtype=float) - np.asarray(home, dtype=float)
    r = math.hypot(d[0], d[1])
    if r > limits.fence_radius_m:
        return Fault("geofence", f"{r:.1f} m from home (fence {limits.fence_radius_m:g} m)", False)
    h = -d[2]
    if h > limits.ceiling_m:
        return Fault("ceiling", f"{h:.1f} m above home (ceiling {limits.ceiling_m:g} m)", False)
    if p_ref is not None:
        e = float(np.linalg.norm(np.asarray(p, dtype=float) - np.asarray(p_ref, dtype=float)))
        if e > limits.max_error_m:
            return Fault("tracking", f"|e| = {e:.2f} m (limit {limits.max_error_m:g} m)", False)
    return None


def check_plan(points: np.ndarray, home, limits: SafetyLimits, margin: float = 0.9) -> str | None:
    """Refuse a plan that leaves `margin` of the fence or the ceiling (points: (n, 3) NED [m]); None if fine."""
    d = np.asarray(points, dtype=float) - np.asarray(home, dtype=float)
    r = float(np.max(np.hypot(d[:, 0], d[:, 1])))
    h = float(np.max(-d[:, 2]))
    if r > margin * limits.fence_radius_m:
        return (f"the mission goes {r:.1f} m from home, beyond {margin:.0%} of the {limits.fence_radius_m:g} m "
                "geofence (--fence-radius)")
    if h > margin * limits.ceiling_m:
        return f"the mission climbs to {h:.1f} m above home, beyond {margin:.0%} of the {limits.ceiling_m:g} m " \
               "ceiling (--ceiling)"
    if float(np.min(-d[:, 2])) < -0.05:
        return f"the mission goes {float(-np.min(-d[:, 2])):.2f} m below the take-off point"
    return None


def command_limits(controller_limits, thrust_model, **kw) -> SafetyLimits:
    """The clamp on every command that leaves: the controller's rate limits (at most 20 rad/s) and its thrust
    range within what the thrust model can give; ``kw``: the other SafetyLimits fields."""
    lim, tm = controller_limits, thrust_model
    return SafetyLimits(rate_max_rad_s=tuple(min(r, 20.0) for r in lim.rate_max_rad_s),
                        thrust_n=(max(0.0, lim.thrust_n[0]), min(lim.thrust_n[1], tm.max_thrust_n)), **kw)


def clamp_command(rates, thrust_n: float, limits: SafetyLimits, hover_n: float):
    """(rates, thrust_n, clamped, replaced): rates clipped per axis, thrust into limits.thrust_n; a non-finite
    command is replaced by zero rates and `hover_n`."""
    r = np.asarray(rates, dtype=float)
    if not (np.all(np.isfinite(r)) and math.isfinite(thrust_n)):
        lo, hi = limits.thrust_n
        return np.zeros(3), min(max(hover_n, lo), hi), True, True
    lim = limits.rate_max_rad_s
    clamped = False
    out = r.copy()
    for i in range(3):
        if out[i] > lim[i]:
            out[i] = lim[i]
            clamped = True
        elif out[i] < -lim[i]:
            out[i] = -lim[i]
            clamped = True
    lo, hi = limits.thrust_n
    t = thrust_n
    if t < lo:
        t, clamped = lo, True
    elif t > hi:
        t, clamped = hi, True
    return out, t, clamped, False


__all__ = ["SafetyLimits", "Fault", "check_state", "check_envelope", "check_plan", "clamp_command"]
