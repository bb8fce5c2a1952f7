"""Lift-off of a vehicle heavier than its hover throttle says (the bundled mock, PX4 personality, lockstep).

PX4 SIH with SIH_MASS 1.6 kg and MPC_THR_HOVER still 0.5 (1 kg) once stayed on the ground: full collective plus
1-2 rad/s of position-loop rate commands on the ground, and PX4's allocator (no airmode) kept the torque and cut
the collective.  The mock's allocator does the same; the lift-off phase (offboard/runtime/liftoff.py) holds the
rates level and ramps the thrust until airborne, then the plan goes on from the climb.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from offboard.runtime.app import FlyOptions, fly

ROOT = Path(__file__).resolve().parents[2]
FIRST = str(ROOT / "configs/missions/first_flight.yaml")

pytestmark = pytest.mark.slow


def _heavy_scenario(tmp_path, mass_kg: float) -> str:
    veh = yaml.safe_load((ROOT / "configs/vehicles/px4_sih_quadx.yaml").read_text())
    veh["mass_kg"] = mass_kg  # what SIH_MASS does: the airframe's tune (hover throttle) is unchanged
    vpath = tmp_path / "heavy_vehicle.yaml"
    vpath.write_text(yaml.safe_dump(veh))
    sc = yaml.safe_load((ROOT / "configs/px4_sih.yaml").read_text())
    sc["vehicle"] = str(vpath)
    spath = tmp_path / "heavy.yaml"
    spath.write_text(yaml.safe_dump(sc))
    return str(spath)


def _ground_rate_commands(tlog: Path, up_m: float = 0.05):
    """|body-rate command| [rad/s] of each SET_ATTITUDE_TARGET with thrust sent armed before the estimate first
    rose `up_m` above its height at arming (NED z), from the flight's tlog."""
    from pymavlink import mavutil

    mlog = mavutil.mavlink_connection(str(tlog), dialect="common")
    z, z_arm, out = 0.0, None, []
    while True:
        msg = mlog.recv_match(type=["ODOMETRY", "SET_ATTITUDE_TARGET", "HEARTBEAT"])
        if msg is None:
            return out
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.get_srcComponent() == 1 and msg.autopilot != 8:  # the autopilot's
            if z_arm is None and msg.base_mode & 128:
                z_arm = z
        elif kind == "ODOMETRY":
            z = msg.z
            if z_arm is not None and z < z_arm - up_m:
                return out
        elif kind == "SET_ATTITUDE_TARGET" and z_arm is not None and msg.thrust > 0.0:
            out.append(max(abs(msg.body_roll_rate), abs(msg.body_pitch_rate), abs(msg.body_yaw_rate)))


def test_a_vehicle_1_6_times_heavier_than_its_hover_throttle_lifts_off_and_tracks(tmp_path):
    res = fly(FlyOptions(config=_heavy_scenario(tmp_path, 1.6), mission=FIRST, lockstep=True,
                         run_dir=str(tmp_path / "run"), plots=False, progress=False))
    m = res.metrics
    events = m["fly"]["events"]
    assert m["ok"], (m["failure"], events)
    # on the ground the rates stay level-holding (the allocator must not trade the collective for torque)
    ground = _ground_rate_commands(Path(res.run_dir) / "flight.tlog")
    assert len(ground) > 50 and max(ground) <= 0.5 + 1e-6, (len(ground), max(ground, default=None))
    off = [e for e in events if "off the ground at" in e]
    assert len(off) == 1, events
    # it left the ground once the ramp passed the real weight (1.6 x the 1 kg guess), not at the guess; at most
    # T_max (2 x: hover throttle 0.5)
    ratio = float(re.search(r"\(([0-9.]+) x the hover thrust guess\)", off[0]).group(1))
    assert 1.6 <= ratio <= 2.0, off[0]
    assert m["mass_estimate"] == pytest.approx(1.6, abs=0.16)
    assert m["max_error_after_settle_m"] is not None and m["max_error_after_settle_m"] <= 0.15
    assert m["fly"]["final_armed"] is False and res.mock.server.vehicle.on_ground
    assert not res.mock.server.vehicle.crashed
