"""Is the autopilot's estimate good enough to plan a flight on, and did its local frame just jump?

Two small pure classes (no I/O, no clock: every call takes the receive time), fed by the vehicle backend
(offboard/link/vehicle.py) and read by the flight sequence (offboard/runtime/sequence.py):

* :class:`EstimatorHealth` -- from PX4's ESTIMATOR_STATUS (#230) or ArduPilot's EKF_STATUS_REPORT (#193) flags
  and, where the state comes as ODOMETRY, its ``quality`` and position covariance.  "Ready" means: attitude,
  horizontal and vertical velocity, relative horizontal position and absolute vertical position valid; not in
  constant-position mode (no aiding: PX4 and ArduPilot dead-reckon before GPS, the position drifts metres);
  no GPS glitch / accelerometer error / uninitialised filter; ODOMETRY quality not -1 (failed); horizontal
  position variance below ``max_pos_var_m2`` (converged, not just valid: PX4 SIH flags the position valid
  with a 0.8 m^2 variance that falls to 0.05 m^2 within ~5 s); and all of it continuously for ``hold_s``,
  or for ``gps_hold_s`` while the horizontal variance is still GPS-grade (above ``tight_var_m2``): EKF2 keeps
  converging well after its flags and variance say ready -- on PX4 SIH the first flight planned ~2 s after
  that flew 0.062-0.066 m RMS in five boots, one planned 30 s later 0.036 m (docs/real_autopilots.md) --
  while an estimate that is already tight (the mock's, motion capture, RTK) waits only ``hold_s``.
* :class:`FrameResetDetector` -- an estimator reset moves the local frame under a vehicle that did not move:
  seen as a change of ODOMETRY ``reset_counter`` (PX4 counts position/velocity resets there) or, for a state
  source without a counter (LOCAL_POSITION_NED), as a position step no vehicle can make between two samples
  (``jump_m`` beyond what the velocity explains within ``max_dt_s``).  It reports the jump [m, NED] so that
  the reference can be moved with the frame (re-anchored) instead of the tracking failsafe firing.

Flag values: MAVLink common.xml ESTIMATOR_STATUS_FLAGS, ardupilotmega.xml EKF_STATUS_FLAGS (the low bits are
the same; the error bits differ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ATTITUDE, VELOCITY_HORIZ, VELOCITY_VERT, POS_HORIZ_REL, POS_HORIZ_ABS, POS_VERT_ABS = 1, 2, 4, 8, 16, 32
CONST_POS_MODE = 128
PX4_GPS_GLITCH, PX4_ACCEL_ERROR = 1024, 2048
AP_UNINITIALIZED, AP_GPS_GLITCHING = 1024, 32768

REQUIRED = {ATTITUDE: "attitude", VELOCITY_HORIZ: "horizontal velocity", VELOCITY_VERT: "vertical velocity",
            POS_HORIZ_REL: "horizontal position", POS_VERT_ABS: "vertical position"}
BAD = {"ESTIMATOR_STATUS": {CONST_POS_MODE: "no position aiding (constant-position mode)",
                            PX4_GPS_GLITCH: "GPS glitch", PX4_ACCEL_ERROR: "accelerometer error"},
       "EKF_STATUS_REPORT": {CONST_POS_MODE: "no position aiding (constant-position mode)",
                             AP_UNINITIALIZED: "EKF not initialised", AP_GPS_GLITCHING: "GPS glitching"}}


@dataclass
class Verdict:
    """ready: True / False, or None when the autopilot reports nothing about its estimator; why: in words."""

    ready: bool | None
    why: str
    key: tuple = ()  # what is wrong, without the numbers (a change of it is worth telling the user)


class EstimatorHealth:
    """See the module docstring.  hold_s [s]: how long the estimate must stay good; max_pos_var_m2 [m^2]: the
    largest horizontal position variance (ODOMETRY pose covariance x/y) called converged."""

    def __init__(self, hold_s: float = 2.0, max_pos_var_m2: float = 0.1, *, tight_var_m2: float = 0.01,
                 gps_hold_s: float = 30.0):
        self.hold_s = float(hold_s)
        self.max_pos_var_m2 = float(max_pos_var_m2)
        self.tight_var_m2 = float(tight_var_m2)
        self.gps_hold_s = max(float(gps_hold_s), self.hold_s)
        self.source: str | None = None  # "ESTIMATOR_STATUS" or "EKF_STATUS_REPORT"
        self.flags: int | None = None
        self.quality: int | None = None
        self.pos_var_m2: float | None = None
        self.origin: tuple | None = None  # GPS_GLOBAL_ORIGIN (lat, lon [1e-7 deg], alt [mm])
        self._good_since: float | None = None
        self._why = "no estimator status yet"

    # -- input ----------------------------------------------------------------------------------------------
    def on_status(self, source: str, flags: int, t: float) -> None:
        self.source = source
        self.flags = int(flags)
        self._update(t)

    def on_odometry(self, quality: int, pose_covariance, t: float) -> None:
        self.quality = int(quality)
        cov = [float(c) for c in pose_covariance]
        # upper-right triangle of the 6x6 pose covariance, row-major: [0] = var x, [6] = var y (NaN: unknown)
        if len(cov) >= 7 and math.isfinite(cov[0]) and math.isfinite(cov[6]):
            self.pos_var_m2 = max(cov[0], cov[6])
        if self.source is not None:
            self._update(t)

    def on_origin(self, lat: int, lon: int, alt: int) -> None:
        self.origin = (int(lat), int(lon), int(alt))

    # -- verdict --------------------------------------------------------------------------------------------
    def problems(self) -> list[str]:
        """What is wrong now (empty: good), without the hold time."""
        if self.flags is None:
            return ["no estimator status yet"]
        out = [f"no {name}" for bit, name in REQUIRED.items() if not self.flags & bit]
        out += [name for bit, name in BAD[self.source].items() if self.flags & bit]
        if self.quality is not None and self.quality < 0:
            out.append("ODOMETRY quality -1 (odometry failed)")
        if self.pos_var_m2 is not None and not self.pos_var_m2 <= self.max_pos_var_m2:
            out.append(f"horizontal position not converged (variance {self.pos_var_m2:.3g} m^2 > "
                       f"{self.max_pos_var_m2:g} m^2)")
        return out

    def required_hold_s(self) -> float:
        """How long the estimate must stay good [s]: gps_hold_s while its horizontal variance is known and above
        tight_var_m2, else hold_s."""
        if self.pos_var_m2 is not None and self.pos_var_m2 > self.tight_var_m2:
            return self.gps_hold_s
        return self.hold_s

    def _update(self, t: float) -> None:
        bad = self.problems()
        if bad:
            self._good_since = None
            self._why = "; ".join(bad)
        elif self._good_since is None:
            self._good_since = t

    def verdict(self, now: float) -> Verdict:
        if self.source is None:
            return Verdict(None, "the autopilot sends neither ESTIMATOR_STATUS nor EKF_STATUS_REPORT")
        key = (self.flags, self.quality is not None and self.quality < 0,
               self.pos_var_m2 is not None and not self.pos_var_m2 <= self.max_pos_var_m2)
        if self._good_since is None:
            return Verdict(False, f"{self.source} flags {self.flags:#x}: {self._why}", key)
        held = now - self._good_since
        need = self.required_hold_s()
        if held < need:
            why = f"{self.source} good for {held:.1f} s of {need:g} s"
            if need > self.hold_s:
                why += (f" (horizontal variance {self.pos_var_m2:.3g} m^2 > {self.tight_var_m2:g} m^2: a GPS-aided "
                        "estimate that is still converging)")
            return Verdict(False, why, key + ("hold",))
        var = f", horizontal variance {self.pos_var_m2:.3g} m^2" if self.pos_var_m2 is not None else ""
        return Verdict(True, f"{self.source} flags {self.flags:#x}{var}, good for {held:.1f} s")


@dataclass(frozen=True)
class FrameReset:
    """One jump of the local frame: at vehicle time t [s], by delta [m, NED] (new frame - old frame, i.e. the
    reported position jumped by delta while the vehicle stayed put); why: what showed it."""

    t: float
    delta: np.ndarray
    why: str


class FrameResetDetector:
    """See the module docstring.  jump_m [m]: the smallest step (beyond v dt) called a reset when there is no
    reset counter; max_dt_s [s]: samples further apart are not compared (a gap, not a jump)."""

    def __init__(self, jump_m: float = 0.3, max_dt_s: float = 0.25):
        self.jump_m = float(jump_m)
        self.max_dt_s = float(max_dt_s)
        self._prev = None  # (t, p, v)
        self._counter: int | None = None
        self.resets: list[FrameReset] = []

    def update(self, t: float, p, v, reset_counter: int | None = None) -> FrameReset | None:
        """Feed one state (vehicle time t [s], position p [m] and velocity v [m/s] NED, the source's reset
        counter or None); returns the reset this sample shows, else None."""
        p = np.asarray(p, dtype=float)
        v = np.asarray(v, dtype=float)
        prev, self._prev = self._prev, (float(t), p.copy(), v.copy())
        old_counter, self._counter = self._counter, reset_counter
        if prev is None:
            return None
        t0, p0, v0 = prev
        dt = float(t) - t0
        step = p - p0 - 0.5 * (v0 + v) * max(dt, 0.0)  # what the velocity does not explain
        if reset_counter is not None and old_counter is not None and reset_counter != old_counter:
            r = FrameReset(float(t), step, f"ODOMETRY reset_counter {old_counter} -> {reset_counter}")
        elif 0.0 <= dt <= self.max_dt_s and float(np.linalg.norm(step)) > self.jump_m:
            r = FrameReset(float(t), step, f"position step of {float(np.linalg.norm(step)):.2f} m in "
                                           f"{dt * 1e3:.0f} ms")
        else:
            return None
        self.resets.append(r)
        return r


__all__ = ["EstimatorHealth", "Verdict", "FrameReset", "FrameResetDetector"]
