"""One conformance target: a vehicle behind a Link, whatever it is (bundled mock or real SITL), with the
few autopilot-specific steps a client takes (mode numbers, take-off, landing) written once, as a client
would write them against the real autopilots."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mav

from _link import (COPTER_GUIDED, COPTER_LAND, PREARM_BIT, PX4_HOLD, PX4_LAND, PX4_OFFBOARD, Link)

# How long after start a target may take before it can arm, in wall seconds (the boot phases differ
# legitimately: the real EKFs need GPS; the mock's boot phase is a parameter).  Waits use these bounds.
READY_TIMEOUT_S = {"mock": 30.0, "real": 90.0}


@dataclass
class Target:
    name: str  # mock-px4, mock-ardupilot, real-px4, real-arducopter
    kind: str  # "mock" | "real"
    personality: str  # "px4" | "ardupilot"
    link: Link
    started_at: float  # client monotonic time at which the autopilot was started
    notes: dict = field(default_factory=dict)
    server: object = None  # the MockServer for mock targets
    #: what outlives this module's link: for a real autopilot (one boot per session) the session's facts
    #: (ready_at: it has been ready to arm); for a mock target (one server per module) a fresh dict
    session: dict = field(default_factory=dict)

    @property
    def px4(self) -> bool:
        return self.personality == "px4"

    @property
    def ardupilot(self) -> bool:
        return self.personality == "ardupilot"

    @property
    def real(self) -> bool:
        return self.kind == "real"

    def since_start(self) -> float:
        return time.monotonic() - self.started_at

    # the streams a client asks for (ArduCopter sends none unasked; PX4's defaults differ per link)
    CLIENT_STREAMS = {"SYS_STATUS": 2, "GLOBAL_POSITION_INT": 5, "LOCAL_POSITION_NED": 30, "ATTITUDE": 50,
                      "EXTENDED_SYS_STATE": 5, "GPS_RAW_INT": 2, "HOME_POSITION": 0.5}

    def request_streams(self) -> None:
        if self.notes.get("streams_requested"):
            return
        for name, hz in self.CLIENT_STREAMS.items():
            self.link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, getattr(mav, f"MAVLINK_MSG_ID_{name}"), 1e6 / hz,
                              timeout=1.5)
        self.notes["streams_requested"] = True

    # ---- state --------------------------------------------------------------------------------------
    def hb(self, timeout: float = 3.0):
        hb = self.link.heartbeat(timeout)
        assert hb is not None, f"{self.name}: no HEARTBEAT within {timeout} s"
        return hb

    def armed(self) -> bool:
        return bool(self.hb().base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)

    #: a HEARTBEAT tells the state after a command if it arrived this long after the command was sent [s]
    HB_AFTER_SEND_S = 0.3

    def armed_now(self) -> bool:
        """armed(), without waiting for the next HEARTBEAT when the newest one already tells the state after
        everything this link sent: it arrived HB_AFTER_SEND_S or more after the last message sent, and within
        the last 1.2 s (HEARTBEAT is 1 Hz).  Saves ~1 s per test teardown."""
        r = self.link.latest("HEARTBEAT", cond=self.link.from_vehicle)
        if r is not None and r.t >= self.link.sent_at + self.HB_AFTER_SEND_S and time.monotonic() - r.t < 1.2:
            return bool(r.msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        return self.armed()

    def custom_mode(self) -> int:
        return int(self.hb().custom_mode)

    def wait_mode(self, custom_mode: int, timeout: float = 5.0) -> bool:
        return self.link.wait("HEARTBEAT", timeout, cond=lambda m: self.link.from_vehicle(m)
                              and int(m.custom_mode) == custom_mode) is not None

    def wait_armed(self, armed: bool, timeout: float) -> bool:
        return self.link.wait("HEARTBEAT", timeout, cond=lambda m: self.link.from_vehicle(m) and bool(
            m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED) == armed) is not None

    def local(self, timeout: float = 3.0):
        m = self.link.wait("LOCAL_POSITION_NED", timeout, cond=self.link.from_vehicle)
        assert m is not None, f"{self.name}: no LOCAL_POSITION_NED within {timeout} s"
        return m

    def landed_state(self, timeout: float = 3.0):
        m = self.link.wait("EXTENDED_SYS_STATE", timeout, cond=self.link.from_vehicle)
        return None if m is None else m.landed_state

    def ready(self) -> bool:
        """Could arm now in the mode a companion computer uses: PX4's SYS_STATUS PREARM_CHECK health bit;
        ArduCopter's "EKF3 IMU0 is using GPS" (GUIDED needs the position; its pre-arm bit follows the
        current mode's checks, not GUIDED's)."""
        if self.ardupilot:  # said once: a later link (the next module's) never hears it, the session remembers
            self.remember_gps()
            return self.session.get("ready_at") is not None
        s = self.link.wait("SYS_STATUS", 3.0, cond=self.link.from_vehicle)
        return s is not None and bool(s.onboard_control_sensors_health & PREARM_BIT)

    def remember_gps(self) -> None:
        """ArduCopter says "EKF3 IMU0 is using GPS" once, on the links open then: remember it for the session
        (called by ready() and when the module's link closes).  A link opened after it (the PX4 tests of a
        module run while ArduCopter's link is closed) reads what follows from it instead: a HOME_POSITION (ArduCopter
        sets home once the EKF has an absolute position, and sends none before) and a 3D GPS fix."""
        if not self.ardupilot or self.session.get("ready_at") is not None:
            return
        heard = any("using GPS" in t for t in self.link.statustexts())
        if not heard:
            home = self.link.messages("HOME_POSITION", cond=self.link.from_vehicle)
            gps = self.link.messages("GPS_RAW_INT", cond=self.link.from_vehicle)
            heard = bool(home and gps and home[-1].latitude != 0 and gps[-1].fix_type >= 3)
        if heard:
            self.session["ready_at"] = self.since_start()

    def wait_ready(self) -> None:
        """Block until the vehicle can arm (the boot wait: spent once per target, by the first test that
        needs it)."""
        if self.notes.get("ready_at") is not None:
            return
        if self.session.get("ready_at") is not None:  # booted earlier in the session (another module's link)
            self.notes["ready_at"] = self.session["ready_at"]
            self.notes["ground_z"] = float(self.local().z)
            return
        deadline = max(self.started_at + READY_TIMEOUT_S[self.kind], time.monotonic() + 3.0)
        while time.monotonic() < deadline:
            if self.ready():
                self.notes["ready_at"] = self.session["ready_at"] = self.since_start()
                self.notes["ground_z"] = float(self.local().z)  # heights are measured from here
                return
            time.sleep(0.5)
        raise AssertionError(f"{self.name}: not ready to arm {READY_TIMEOUT_S[self.kind]:g} s after start; "
                             f"STATUSTEXT: {self.link.statustexts()[-8:]}")

    def wait_armable(self, timeout: float = 30.0) -> bool:
        """Before each arm, as a client does (MAVSDK's health.is_armable): PX4's PREARM_CHECK health bit
        again (after a landing real PX4 can report a health failure for a while); ArduCopter: ready()."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.ready():
                return True
            time.sleep(0.5)
        return False

    # ---- the client's mode steps --------------------------------------------------------------------
    def set_mode(self, name: str):
        """DO_SET_MODE to OFFBOARD/GUIDED ("offboard"), Hold/GUIDED hold ("hold"); returns the ACK."""
        if self.px4:
            main, sub = {"offboard": (6, 0), "hold": (4, 3), "position": (3, 0), "land": (4, 6)}[name]
            return self.link.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub)
        num = {"offboard": COPTER_GUIDED, "hold": COPTER_GUIDED, "land": COPTER_LAND, "stabilize": 0}[name]
        return self.link.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, num)

    def mode_value(self, name: str) -> int:
        if self.px4:
            return {"offboard": PX4_OFFBOARD, "hold": PX4_HOLD, "land": PX4_LAND}[name]
        return {"offboard": COPTER_GUIDED, "hold": COPTER_GUIDED, "land": COPTER_LAND, "stabilize": 0}[name]

    def arm(self, timeout: float = 3.0):
        return self.link.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout=timeout)

    def disarm(self, force: bool = False):
        return self.link.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196 if force else 0)

    def takeoff(self, height_m: float):
        """NAV_TAKEOFF as each autopilot wants it: PX4 param7 = AMSL altitude (NaN: MIS_TAKEOFF_ALT);
        ArduCopter param7 = metres above home."""
        if self.px4:
            home = self.link.messages("HOME_POSITION", cond=self.link.from_vehicle)
            alt = home[-1].altitude / 1000.0 + height_m if home else float("nan")
            return self.link.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), float("nan"), float("nan"),
                                     alt)
        return self.link.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, height_m)

    def mark_ground(self) -> None:
        """Heights are measured from the z the vehicle has now, on the ground (the real EKF's z drifts
        by metres in the first minutes)."""
        self.notes["ground_z"] = float(self.local().z)

    def height(self, timeout: float = 3.0) -> float:
        """Height above the ground it started on [m]: -z of LOCAL_POSITION_NED minus the z it had there."""
        z0 = self.notes.get("ground_z", 0.0)
        return z0 - float(self.local(timeout).z)

    def land_and_disarm(self, timeout: float = 40.0) -> bool:
        """NAV_LAND and wait for the vehicle to disarm on its own (both autopilots auto-disarm after a land)."""
        self.link.stop_stream()
        if not self.armed():
            return True
        if self.ardupilot:
            self.set_mode("land")
        else:
            self.link.command(mav.MAV_CMD_NAV_LAND, 0, 0, 0, float("nan"), float("nan"), float("nan"),
                              float("nan"))
        return self.wait_armed(False, timeout)

    def make_safe(self) -> None:
        """Leave the vehicle on the ground and disarmed for the next test, however this one ended."""
        self.link.stop_stream()
        try:
            if self.armed_now():
                if not self.land_and_disarm():
                    self.disarm(force=True)
                    self.wait_armed(False, 5.0)
        except AssertionError:
            pass
        self.notes["safe_at_sent"] = self.link.sent

    def make_safe_unless_untouched(self) -> None:
        """make_safe(), unless it was the last thing done to the vehicle: nothing sent since (a test's teardown
        followed by the next one's setup would otherwise wait for a HEARTBEAT twice, ~1 s each)."""
        if self.notes.get("safe_at_sent") != self.link.sent:
            self.make_safe()

    def wait_height(self, cond, timeout: float) -> float | None:
        """Wait until cond(height) holds; the height then (None on timeout)."""
        z0 = self.notes.get("ground_z", 0.0)
        m = self.link.wait("LOCAL_POSITION_NED", timeout,
                           cond=lambda m: self.link.from_vehicle(m) and cond(z0 - m.z))
        return None if m is None else z0 - m.z


def finite(*xs) -> bool:
    return all(math.isfinite(x) for x in xs)
