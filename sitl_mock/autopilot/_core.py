"""The machinery both personalities share: the vehicle hand-off (estimate, motor commands, navigation tick),
home, battery, land detection bookkeeping and the messages both answer alike (TIMESYNC, PING, mission list).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from pymavlink.dialects.v20 import common as mav

from flightdata.state import VehicleState
from sitl_mock.autopilot._common import Battery, Geo, Telemetry, statustext, timesync_reply
from sitl_mock.autopilot.base import Outcome, Reply, Source
from sitl_mock.autopilot.mission import MissionStore
from sitl_mock.autopilot.navigator import LandDetector, Navigator, level_quat, yaw_of
from sitl_mock.estimator import Estimator, EstimatorModel


class CoreAutopilot:
    """Base of PX4Autopilot / ArduPilotAutopilot.  Subclasses set name, params, nav, estimator_type,
    capabilities, flight_sw_version and implement heartbeat / handle / step / default_streams."""

    name = "core"
    estimator_type = mav.MAV_ESTIMATOR_TYPE_AUTOPILOT
    capabilities = 0
    flight_sw_version = 0

    def _core_init(self, vehicle, sysid: int, compid: int, geo: tuple[float, float, float],
                   estimator: EstimatorModel | None = None):
        if vehicle.rate_controller is None:
            raise ValueError(f"{vehicle.params.name}: the autopilot personalities fly through the emulated rate "
                             "loop and need a vehicle with motors")
        if not (1 <= int(sysid) <= 255 and 0 <= int(compid) <= 255):
            raise ValueError(f"sysid must be 1..255 and compid 0..255, got {sysid}/{compid}")
        self.vehicle = vehicle
        self.sysid = int(sysid)
        self.compid = int(compid)
        self.geo = Geo(geo[0], geo[1], geo[2], vehicle.params.ground_z_m)
        self.telem = Telemetry(self)
        self.battery = Battery()
        self.ld = LandDetector(trigger_s=1.0)
        s = vehicle.true_state()
        self.airborne_start = not vehicle.on_ground
        self.home = self._ground_below(s.p)
        self.home_q = level_quat(yaw_of(s.q))
        self.ld.reset(vehicle.on_ground)
        self.armed = False
        self._armed_at = 0.0
        self._has_flown = False
        self._landed_since: float | None = None
        self._last_step: float | None = None
        self._last_nav: float | None = None
        self._step_dt: float | None = None
        self._est_t = None
        self._est: VehicleState | None = None
        # what the estimator publishes (rate, delay, noise, boot phase); None: the state as it is (unit tests)
        self.estimator = Estimator(EstimatorModel.ideal() if estimator is None else estimator)
        self.missions = MissionStore()
        self.last_thrust = 0.0
        self.last_rates = np.zeros(3)
        self.last_q_target = np.array([0.0, 0.0, 0.0, 1.0])
        self.last_type_mask = 0
        self.events: deque[tuple[float, str]] = deque(maxlen=1000)  # (time, text) of recent STATUSTEXTs

    # -- estimate and geometry --------------------------------------------------------------------------
    def _ground_below(self, p) -> np.ndarray:
        gz = self.vehicle.params.ground_z_m
        h = np.asarray(p, dtype=float).copy()
        if gz is not None:
            h[2] = gz
        return h

    def _estimate(self, now: float | None = None) -> VehicleState:
        """The autopilot's state estimate: the vehicle's measured state through the estimator model (sampled at
        its rate, delayed, noisy, drifting before the GPS fusion), computed once per vehicle step.  Its ``t`` is
        the sample time (ODOMETRY.time_usec)."""
        t = self.vehicle.t
        if self._est is None or self._est_t != t:
            self.estimator.observe(t, self.vehicle.measured_state())
            self._est = self.estimator.output(t)[1]
            self._est_t = t
        return self._est

    def position_valid(self, now: float) -> bool:
        """The estimator has a horizontal position (PX4: GPS fused; ArduPilot: "EKF3 IMU0 is using GPS")."""
        return self.estimator.valid(now)

    def pose_variances(self):
        n = self.vehicle.sensor_noise
        ps = np.full(3, 0.01) if n is None else np.maximum(n.position_std_m, 0.01)
        at = np.full(3, 0.001) if n is None else np.maximum(n.attitude_std_rad, 0.001)
        return [float(x) for x in (*ps ** 2, *at ** 2)]

    def velocity_variances(self):
        n = self.vehicle.sensor_noise
        vs = np.full(3, 0.01) if n is None else np.maximum(n.velocity_std_m_s, 0.01)
        ws = np.full(3, 0.001) if n is None else np.maximum(n.gyro_std_rad_s, 0.001)
        return [float(x) for x in (*vs ** 2, *ws ** 2)]

    def reposition_target(self, cmd, s: VehicleState) -> np.ndarray:
        """DO_REPOSITION's target in the local frame: p5/p6 lat/lon [deg] (NaN: here), p7 altitude [m] (NaN:
        here; AMSL for MAV_FRAME_GLOBAL, above home for the relative-altitude frames)."""
        lat0, lon0 = self.geo.lat_lon(s.p)
        lat = cmd.p[5] if math.isfinite(cmd.p[5]) else lat0
        lon = cmd.p[6] if math.isfinite(cmd.p[6]) else lon0
        tgt = self.geo.local(lat, lon, 0.0)
        if math.isfinite(cmd.p[7]):
            rel = cmd.frame in (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
            tgt[2] = self.home[2] - cmd.p[7] if rel else self.geo.alt_ref - cmd.p[7]
        else:
            tgt[2] = float(s.p[2])
        return tgt

    def height_above_home(self, s: VehicleState) -> float:
        return float(self.home[2] - s.p[2])

    # -- outputs to the vehicle ----------------------------------------------------------------------------
    def _motors_off(self) -> None:
        self.vehicle.command_torque(0.0, (0.0, 0.0, 0.0))
        self.last_thrust = 0.0
        self.last_rates = np.zeros(3)

    def _idle(self) -> None:
        """Armed on the ground: spin at idle (zero collective, zero rates)."""
        self.vehicle.command_rates((0.0, 0.0, 0.0), 0.0)
        self.last_thrust = 0.0
        self.last_rates = np.zeros(3)
        self.last_type_mask = 128

    def _command(self, rates, thrust: float, q_target=None, type_mask: int = 128) -> None:
        self.vehicle.command_rates(rates, thrust)
        self.last_thrust = float(thrust) if math.isfinite(thrust) else 0.0
        self.last_rates = np.nan_to_num(np.asarray(rates, dtype=float))
        if q_target is not None:
            self.last_q_target = np.asarray(q_target, dtype=float)
        self.last_type_mask = type_mask

    def _track_step_rate(self, dt: float) -> None:
        """Run the navigator every k-th step so that its period is a whole number of steps near the wanted
        rate (its PID integrates with a fixed dt): 500 Hz or 1 kHz steps give 250 Hz, 400 Hz steps 200 Hz."""
        if dt <= 0.0 or (self._step_dt is not None and abs(dt - self._step_dt) <= 1e-6 * dt):
            return
        self._step_dt = dt
        k = max(1, int(round(1.0 / (dt * self._nav_rate_target))))
        rate = 1.0 / (dt * k)
        if abs(rate - self._nav_rate_hz) > 0.05 * self._nav_rate_hz:
            self._nav_rate_hz = rate
            self.nav.configure(self._nav_config())

    def _nav_due(self, now: float, nav: Navigator) -> bool:
        if self._last_nav is None or now - self._last_nav >= nav.dt - 1e-6:
            self._last_nav = now
            return True
        return False

    def _fly_nav(self, now: float, s: VehicleState, nav: Navigator) -> None:
        rates, thrust = nav.update(now, s, self.vehicle.on_ground)
        self._command(rates, thrust, nav.last_q_d, 128)

    # -- arming bookkeeping ---------------------------------------------------------------------------------
    def _set_armed(self, now: float, armed: bool) -> None:
        if armed and not self.armed:
            self._armed_at = now
            self._has_flown = not self.vehicle.on_ground
            self._landed_since = None
            self.vehicle.rate_controller.reset()
        if not armed:
            self._motors_off()
            self.vehicle.rate_controller.reset()
        self.armed = armed

    def _update_land_detector(self, now: float, s: VehicleState, low_thrust: float, takeoff_thrust: float) -> bool:
        v = self.vehicle
        if self.armed:
            landed = self.ld.update(now, v.on_ground, float(s.v[2]), self.last_thrust, low_thrust, takeoff_thrust)
        else:
            self.ld.reset(v.on_ground)
            landed = v.on_ground
        if self.armed and not landed:
            self._has_flown = True
        if self.armed and landed:
            if self._landed_since is None:
                self._landed_since = now
        else:
            self._landed_since = None
        return landed

    # -- messages both answer alike -------------------------------------------------------------------------
    def _say(self, out: Outcome, severity: int, text: str, now: float | None = None) -> None:
        out.replies.append(statustext(severity, text))
        self.events.append((self.vehicle.t if now is None else now, text))

    def _statustext_reply(self, severity: int, text: str) -> Reply:
        self.events.append((self.vehicle.t, text))
        return statustext(severity, text)

    def _common_message(self, msg, now: float, source: Source) -> Outcome | None:
        kind = msg.get_type()
        if kind == "TIMESYNC":
            return timesync_reply(msg, now, source)
        if kind == "PING":
            if int(msg.target_system) == 0 and int(msg.target_component) == 0:
                return Outcome(replies=[Reply(mav.MAVLink_ping_message(int(msg.time_usec), int(msg.seq),
                                                                       source.sysid, source.compid), source.link)])
            return Outcome(rejected="PING response (not a request) ignored")
        if kind.startswith("MISSION_"):
            replies = self.missions.handle(msg, self.sysid, self.compid, source.sysid, source.compid)
            if replies is not None:
                if not replies and kind != "MISSION_ACK":
                    return Outcome(rejected=f"{kind} for another system")
                return Outcome(replies=[Reply(r, source.link) for r in replies])
        if kind in ("HEARTBEAT", "SYSTEM_TIME", "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE", "COMMAND_ACK"):
            return Outcome()
        return None

    def telemetry(self, msg_id: int, now: float):
        return self.telem.build(msg_id, now)

    # -- fault hooks ---------------------------------------------------------------------------------------
    def set_battery_sag(self, volts: float) -> None:
        """``battery_sag`` fault: an extra voltage drop [V] on the reported pack voltage (0 clears it)."""
        if not math.isfinite(volts) or volts < 0:
            raise ValueError(f"battery sag must be a finite voltage >= 0, got {volts}")
        self.battery.sag_v = float(volts)


__all__ = ["CoreAutopilot"]
