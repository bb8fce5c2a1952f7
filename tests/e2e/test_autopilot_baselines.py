"""The baseline a user would pick instead of the ASMC, flown on the bundled mock: ``--controller px4`` (PX4
OFFBOARD position targets) and ``--controller ardupilot`` (ArduCopter GUIDED position targets after its own
NAV_TAKEOFF), by the same sequence, logged to controller.csv and scored like the ASMC (issue 10)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from offboard.config import ConfigError
from offboard.link.position_target import TYPE_MASK_ALL
from offboard.runtime.app import FlyOptions, fly

ROOT = Path(__file__).resolve().parents[2]
FIRST = str(ROOT / "configs/missions/first_flight.yaml")

pytestmark = pytest.mark.slow


def _setpoints(path: Path) -> list:
    """Our SET_POSITION_TARGET_LOCAL_NED and SET_ATTITUDE_TARGET frames, in the order sent."""
    from pymavlink import mavutil

    mlog = mavutil.mavlink_connection(str(path), dialect="common")
    out = []
    while True:
        m = mlog.recv_match(type=["SET_POSITION_TARGET_LOCAL_NED", "SET_ATTITUDE_TARGET"])
        if m is None:
            return out
        out.append(m)


@pytest.mark.parametrize("autopilot,land", [("px4", "AUTO.LAND"), ("ardupilot", "LAND")])
def test_the_autopilots_own_position_controller_flies_the_same_plan(tmp_path, autopilot, land):
    res = fly(FlyOptions(lockstep=True, personality=autopilot, controller=autopilot, mission=FIRST, duration_s=4.0,
                         run_dir=str(tmp_path), plots=False, progress=False))
    m, f = res.metrics, res.metrics["fly"]
    assert m["ok"], (m["failure"], f["events"])
    assert m["controller"] == autopilot and m["output"] == "position_target"
    assert f["handed_back_to"] == land and f["final_armed"] is False
    # scored the same way: the mission segment's metrics exist; the mock's emulated position loop lags the
    # moving reference by ~0.5 m (no velocity feed-forward there), a wrong target would trip the failsafe
    assert m["rmse_last_half_m"] is not None and m["rmse_last_half_m"] < 1.0
    assert m["heading_error_p95_rad"] is not None and m["heading_error_p95_rad"] < 0.1
    assert m["rate_limit_active_fraction"] == 0.0
    # what left: position targets with every field used, the plan's samples; no rate setpoint while flying
    sent = _setpoints(res.run_dir / "flight.tlog")
    idx = [i for i, t in enumerate(sent) if t.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
           and t.type_mask == TYPE_MASK_ALL]
    flown = [sent[i] for i in idx]
    # no rate setpoint while the autopilot's controller flies (before: the pre-arm idle stream; after: hand-back)
    assert not any(t.get_type() == "SET_ATTITUDE_TARGET" for t in sent[idx[0]:idx[-1]])
    assert len(flown) > 0.9 * res.loop.rate_hz * 4.0
    log = res.log
    fly_rows = log["plan"] == res.sequence.plan_id
    ref = log["ref_used"][fly_rows]
    last = flown[-1]
    # the last target sent is the last logged reference (position, velocity, acceleration, yaw)
    np.testing.assert_allclose([last.x, last.y, last.z, last.vx, last.vy, last.vz, last.afx, last.afy, last.afz],
                               ref[-1, :9], atol=1e-4)
    assert abs(last.yaw - ref[-1, 15]) < 1e-5
    events = " | ".join(f["events"])
    if autopilot == "ardupilot":
        assert "MAV_CMD_NAV_TAKEOFF" in events
        assert res.sequence.plan.segment("climb") is not None  # the plan's climb, flown by the autopilot


def test_a_baseline_for_the_other_autopilot_is_refused_with_the_reason(tmp_path):
    res = fly(FlyOptions(lockstep=True, personality="ardupilot", controller="px4", mission=FIRST, duration_s=2.0,
                         run_dir=str(tmp_path), plots=False, progress=False))
    assert res.metrics["fly"]["outcome"] == "refused"
    assert "use --controller ardupilot" in res.metrics["failure"]


def test_the_mavsdk_backend_refuses_a_baseline():
    with pytest.raises(ConfigError, match="position targets"):
        fly(FlyOptions(backend="mavsdk", controller="px4", connect="udpin://127.0.0.1:14999"))
