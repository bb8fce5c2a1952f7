"""Tracking metrics of a flight (simulated or real), computed from logged arrays.

Definitions (also in README.md, "Reading the results"):
- settling_time_s: first time after which |e| stays <= 0.05 m to the end of the run (null if never).
- max_error_after_settle_m: max |e| from SETTLE_DWELL_S after the settling time to the end (null if never
  settled, or settled less than SETTLE_DWELL_S before the end: there is no steady state to measure).  It is at
  most 0.05 m by definition (an excursion out of the band moves the settling time after it): it tells how
  close to the band the steady state runs, not how far it strays.
- settling_time_by_band_s: the settling time for each band of CLAIM_BANDS_M ({"0.05": s, "0.1": s, "0.15": s}).
  A claim "max error after settling <= B" holds when the band-B settling time exists and leaves a steady state
  to hold it over (``settled_within``: by half the run): then |e| <= B from there to the end.
- rmse_last_half_m: RMS of |e| over the second half of the run.
- error_at_s: |e| at 5, 10 and 20 s (null beyond the run).
- thrust_n / torque_nm: max, min and RMS over the last 10 s (torque per axis, as applied to the vehicle).
- heading_error_p95_rad (flights): 95th percentile of |yaw - yaw_ref| (wrapped to [-pi, pi]) over the mission.
"""

from __future__ import annotations

import math

import numpy as np

SETTLE_BAND_M = 0.05
SETTLE_DWELL_S = 1.0
#: the bands of the settling times reported per band [m]: the standard 0.05 m and the looser bounds the
#: real-autopilot claims use (docs/real_autopilots.md: 0.10 m on PX4 SIH, 0.15 m with SIH_MASS 1.6 kg)
CLAIM_BANDS_M = (0.05, 0.10, 0.15)


def settling_time(t: np.ndarray, err: np.ndarray, band: float = SETTLE_BAND_M) -> float | None:
    if len(err) == 0:
        return None
    outside = np.nonzero(~(err <= band))[0]  # NaN counts as outside
    if len(outside) == 0:
        return float(t[0])
    last = outside[-1]
    if last + 1 >= len(t):
        return None
    return float(t[last + 1])


def band_key(band: float) -> str:
    """The key of ``band`` [m] in settling_time_by_band_s ("0.05", "0.1", "0.15")."""
    return f"{band:g}"


def settled_at(m: dict, band: float) -> float | None:
    """The settling time [s] of a metrics dict for ``band`` [m] (one of CLAIM_BANDS_M), None if never."""
    return (m.get("settling_time_by_band_s") or {}).get(band_key(band))


def settled_within(m: dict, band: float, duration_s: float) -> bool:
    """The claim "max error after settling <= band" [m] for a metrics dict of a run of ``duration_s`` [s]: |e|
    entered the band and stayed in it to the end, from a time in the first half of the run."""
    ts = settled_at(m, band)
    return ts is not None and ts <= 0.5 * duration_s


def missed_targets(m: dict, targets: dict, duration_s: float) -> list[str]:
    """The targets a metrics dict of a run of ``duration_s`` [s] misses, one line each (empty: all met).
    ``targets``: ``settled_within_m`` -> B [m] (the claim "max error after settling <= B", settled_within) and
    any figure of the dict -> its upper limit (e.g. ``rmse_last_half_m``: 0.05); a missing figure misses."""
    out = []
    for k, lim in targets.items():
        if k == "settled_within_m":
            if not settled_within(m, lim, duration_s):
                out.append(f"not settled within {lim:g} m by half the {duration_s:g} s run "
                           f"(settled at {settled_at(m, lim)} s)")
            continue
        v = m.get(k)
        if v is None or not v <= lim:
            out.append(f"{k} = {v} (limit {lim})")
    return out


def _f(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def yaw_of(q: np.ndarray) -> np.ndarray:
    """Yaw [rad] of scalar-last body->NED quaternions (n, 4) (ZYX Euler)."""
    x, y, z, w = (q[:, i] for i in range(4))
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def heading_error_p95(q: np.ndarray, yaw_ref: np.ndarray) -> float | None:
    """95th percentile of the wrapped heading error |yaw(q) - yaw_ref| [rad] (None without samples)."""
    if len(yaw_ref) == 0:
        return None
    e = np.angle(np.exp(1j * (yaw_of(np.asarray(q, dtype=float)) - np.asarray(yaw_ref, dtype=float))))
    return _f(np.percentile(np.abs(e), 95))


def tracking_metrics(t: np.ndarray, err: np.ndarray, thrust: np.ndarray, torque: np.ndarray,
                     duration_s: float) -> dict:
    """Metrics dict from time [s], |e| [m], thrust [N] and torque [N m] (n, 3) sampled at the control rate."""
    ts = settling_time(t, err)
    after = None
    if ts is not None and ts + SETTLE_DWELL_S <= t[-1]:
        after = _f(np.max(err[t >= ts + SETTLE_DWELL_S]))
    half = t >= 0.5 * duration_s
    rmse = _f(np.sqrt(np.mean(err[half] ** 2))) if np.any(half) else None
    at = {}
    step = float(t[1] - t[0]) if len(t) > 1 else 0.0
    for s in (5, 10, 20):
        k = min(int(np.searchsorted(t, s - 1e-9)), len(t) - 1)
        at[str(s)] = _f(err[k]) if t[-1] >= s - step - 1e-9 else None  # the last sample is one period short
    last10 = t >= t[-1] - 10.0
    return {
        "settling_time_s": ts,
        "max_error_after_settle_m": after,
        "settling_time_by_band_s": {band_key(b): settling_time(t, err, b) for b in CLAIM_BANDS_M},
        "rmse_last_half_m": rmse,
        "error_at_s": at,
        "thrust_n": {
            "max": _f(np.max(thrust)),
            "min": _f(np.min(thrust)),
            "rms_last_10s": _f(np.sqrt(np.mean(thrust[last10] ** 2))),
        },
        "torque_nm": {
            "max": [_f(x) for x in np.max(torque, axis=0)],
            "min": [_f(x) for x in np.min(torque, axis=0)],
            "rms_last_10s": [_f(x) for x in np.sqrt(np.mean(torque[last10] ** 2, axis=0))],
        },
    }


def verdict(m: dict) -> tuple[bool, str]:
    """(targets_met, the result line) of a metrics dict: "ok" only when the run completed without a failure AND
    its tracking target was met -- it settled into |e| <= SETTLE_BAND_M and stayed to the end.  Otherwise the
    line says what failed ("FAILED: ...") or which target was missed ("targets missed: ...")."""
    if not m.get("ok"):
        return False, f"FAILED: {m.get('failure')}"
    ts = m.get("settling_time_s")
    if ts is None:
        return False, f"targets missed: never settled within {SETTLE_BAND_M:g} m (|e| <= {SETTLE_BAND_M:g} m to the end)"
    return True, f"ok (settled within {SETTLE_BAND_M:g} m after {ts:.2f} s)"
