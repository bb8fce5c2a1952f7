"""Online estimate of the link delay: how old a state is when the setpoint computed from it reaches the vehicle.

The quantity latency compensation needs is the *state-to-actuation delay*

    tau = (vehicle time at which our setpoint arrives) - (vehicle time stamp of the state it was computed from)

= the autopilot's own delay from sample to send + the downlink + our step + the uplink.  It is measured in the
vehicle's clock, in which both the state's stamp (ODOMETRY.time_usec, ATTITUDE_QUATERNION.time_boot_ms) and the
autopilot's TIMESYNC answer (tc1, ns) are given: PX4 and ArduPilot stamp both from their boot clock.

Each of our TIMESYNC requests is stamped with our clock when sent (``t_sent``); the answer carries ``tc1``, the
vehicle clock when the request arrived.  So ``tc1 - t_sent`` is the uplink delay *plus* the clock offset
(vehicle - ours) -- one sample of the map "our send time -> vehicle arrival time"::

    arrival(t) = a + b (t - t_ref)                                                       (D1)

b fitted by least squares over the newest ``window`` round trips once they span ``min_span_s`` (vehicle and
companion clocks run at slightly different rates; a SITL vehicle's clock can run slower than ours), else 1;
a as the median of the newest ``offset_window`` residuals (robust to a late reply, and quick to follow a
simulator's clock that stalls and so falls behind ours by a step).  Then for a state stamped ``t_state`` whose setpoint
is sent at our time ``now``::

    tau = arrival(now) - t_state                                                         (D2)

The clock offset cancels in (D2): no symmetric-link assumption (unlike the NTP midpoint offset).  Given the
state's receive time ``t_rx`` (our clock), (D2) is split into the link's part and the time the state has sat
in our hands, and the link's part is the lower quartile over the newest ``state_window`` states (a stall
only ever makes a state look older; and on the first-flight circle with 20 +- 5 ms each way a horizon 25 %
short tracked better than one 20 % long: 0.010 m RMS at 30 ms, 0.013 at 40, 0.017 at 52 for a true 44)::

    tau = q25_k(arrival(t_rx,k) - t_state,k) + min(b (now - t_rx), in_hand_max_s)        (D3)

so that a simulator whose clock stalls and catches up (a SITL on a loaded machine) does not throw single
steps far ahead.  The time the state has sat in our hands counts up to ``in_hand_max_s`` (10 ms: a
state-triggered step answers within a fraction of a millisecond, a keepalive step comes 6 ms after the last
state): beyond that the state is late, and extrapolating it by our clock predicted a stalled simulator's
vehicle hundreds of ms ahead of where it was (measured: first-flight circles that diverged).

Round trips longer than ``max_rtt_s`` (a reply to a request that was queued, or a stale pending one) and those
longer than three times the window's median round trip + 5 ms are not used.  Pure: no clock, no I/O; the
caller passes its own times (the loop's time base: the monotonic clock, or vehicle time in lockstep).
"""

from __future__ import annotations

import math
from collections import deque


class LinkDelay:
    """See the module docstring.  Times in seconds; ``t_sent``/``t_rx``/``now`` in the caller's clock,
    ``tc1_s``/``t_state`` in the vehicle's."""

    def __init__(self, *, window: int = 32, min_samples: int = 3, min_span_s: float = 2.0,
                 max_rtt_s: float = 0.5, max_delay_s: float = 0.1, state_window: int = 9,
                 max_rate_error: float = 0.1, in_hand_max_s: float = 0.01, offset_window: int = 5):
        self.window = int(window)
        self.min_samples = int(min_samples)
        self.min_span_s = float(min_span_s)
        self.max_rtt_s = float(max_rtt_s)
        self.max_delay_s = float(max_delay_s)
        self._s: deque = deque(maxlen=self.window)  # (t_sent, rtt, tc1)
        self.samples = 0
        self.rejected = 0
        self._a = math.nan
        self._b = 1.0
        self._t_ref = 0.0
        self._rtt = math.nan
        self.clipped = 0
        self.max_rate_error = float(max_rate_error)
        self.in_hand_max_s = float(in_hand_max_s)
        self.offset_window = int(offset_window)
        self._link: deque = deque(maxlen=int(state_window))
        self._a_prev = math.nan
        self._last_t_state = math.nan

    # -- input ---------------------------------------------------------------------------------------------
    def add_timesync(self, t_sent: float, t_rx: float, tc1_s: float) -> bool:
        """One TIMESYNC round trip; False if it was not usable."""
        rtt = t_rx - t_sent
        if not (math.isfinite(rtt) and math.isfinite(tc1_s) and 0.0 <= rtt <= self.max_rtt_s):
            self.rejected += 1
            return False
        self._s.append((t_sent, rtt, tc1_s))
        self.samples += 1
        self._fit()
        return True

    def _fit(self) -> None:
        s = list(self._s)
        rtts = sorted(r for _, r, _ in s)
        med = rtts[len(rtts) // 2]
        s = [x for x in s if x[1] <= 3.0 * med + 0.005]
        self._rtt = med
        t_ref = s[-1][0]
        b = 1.0
        span = s[-1][0] - s[0][0]
        if len(s) >= 5 and span >= self.min_span_s:
            n = len(s)
            mx = sum(x[0] for x in s) / n
            my = sum(x[2] for x in s) / n
            sxx = sum((x[0] - mx) ** 2 for x in s)
            sxy = sum((x[0] - mx) * (x[2] - my) for x in s)
            if sxx > 0.0:
                b_fit = sxy / sxx
                if abs(b_fit - 1.0) <= self.max_rate_error:  # otherwise a stall, not a clock rate: keep 1
                    b = b_fit
        res = sorted(x[2] - b * (x[0] - t_ref) for x in s[-self.offset_window:])
        self._a, self._b, self._t_ref = res[len(res) // 2], b, t_ref

    # -- output --------------------------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        return self.samples >= self.min_samples and math.isfinite(self._a)

    def arrival(self, now: float) -> float:
        """(D1): the vehicle clock at which a message we send at `now` arrives (nan until ready)."""
        if not self.ready:
            return math.nan
        return self._a + self._b * (now - self._t_ref)

    def delay(self, now: float, t_state: float, t_rx: float | None = None) -> float:
        """(D2), or (D3) given the state's receive time `t_rx`: the state-to-actuation delay [s] of a state
        stamped `t_state`, sent on at `now`; 0 until ready; clipped to [0, max_delay_s] (counted in
        ``clipped`` when beyond it by more than 1 ms)."""
        if not self.ready:
            return 0.0
        if t_rx is None:
            tau = self._a + self._b * (now - self._t_ref) - t_state
        else:
            if t_state != self._last_t_state:  # a new state: one more sample of the link's part
                self._last_t_state = t_state
                self._link.append(self._a + self._b * (t_rx - self._t_ref) - t_state)
            link = sorted(self._link)[len(self._link) // 4]
            tau = link + min(self._b * (now - t_rx), self.in_hand_max_s)
        if tau > self.max_delay_s or tau < -1e-3:  # (a rounding's worth below 0 is 0, not a clip)
            self.clipped += 1
        return min(max(tau, 0.0), self.max_delay_s)

    def summary(self) -> dict:
        return {"samples": self.samples, "rejected": self.rejected, "ready": self.ready,
                "rtt_ms": None if not math.isfinite(self._rtt) else self._rtt * 1e3,
                "clock_rate": self._b, "clipped_steps": self.clipped}


__all__ = ["LinkDelay"]
