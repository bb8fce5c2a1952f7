"""Start-up on an estimator that is not ready (issue 10), on the bundled mock's boot phase (sitl_mock/estimator.py:
PX4 ESTIMATOR_STATUS 228 -> 895 / ArduPilot EKF_STATUS_REPORT 167 -> 831, the position dead-reckoning away until
"GPS is fused", then ODOMETRY reset_counter 3 -> 7 and a jump back).  The app must wait, say what it waits for,
plan only on the converged estimate, anchor the plan at the state at arming and fly without a failsafe."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from offboard.runtime.app import FlyOptions, fly
from offboard.runtime.mock import start_in_thread
from offboard.scenario import load_scenario
from offboard.setup import design, write_design
from sitl_mock.estimator import EstimatorModel

ROOT = Path(__file__).resolve().parents[2]
FIRST = str(ROOT / "configs/missions/first_flight.yaml")
SIH = ROOT / "configs/px4_sih.yaml"
AC_PARAMS = ROOT / "tests/unit/data/params_arducopter_4.7dev.json"

pytestmark = pytest.mark.slow


def _arducopter_config(tmp_path) -> Path:
    """What `offboard setup --params tests/unit/data/params_arducopter_4.7dev.json --autopilot ardupilot`
    writes: the gains for ArduCopter's rate-target shaping and the airframe it assumes (the mock's vehicle)."""
    params = json.loads((AC_PARAMS).read_text())
    return write_design(design("ardupilot", params), tmp_path / "arducopter.yaml", source=str(AC_PARAMS))


@pytest.mark.parametrize("autopilot,status", [("px4", "ESTIMATOR_STATUS"), ("ardupilot", "EKF_STATUS_REPORT")])
def test_the_app_waits_for_the_estimate_then_flies_from_where_it_stands(tmp_path, autopilot, status):
    boot_s = 6.0
    # PX4: the SIH quadrotor, the controller set up from the vehicle (what --connect without --config does).
    # ArduPilot: the scenario set up from ArduCopter SITL's parameters as a --config (reading them from the
    # lockstep mock outlasts its boot phase), its assumed airframe as the vehicle; the PX4 SIH gains limit-cycle
    # in roll/pitch against ArduCopter's rate-target acceleration limits (docs/mock.md).  Each personality's
    # estimator as measured on its real autopilot (PX4 SIH's EKF2, ArduCopter SITL's EKF3).
    cfg = SIH if autopilot == "px4" else _arducopter_config(tmp_path)
    mock = start_in_thread(load_scenario(cfg).vehicle, personality=autopilot, lockstep=True,
                           estimator=EstimatorModel.for_personality(autopilot, boot_s=boot_s))
    try:
        setup = {"from_vehicle": True} if autopilot == "px4" else {"config": str(cfg)}
        res = fly(FlyOptions(connect=mock.url, **setup, lockstep=True, mission=FIRST, duration_s=2.0,
                             run_dir=str(tmp_path), plots=False, progress=False,
                             set_guid_options=autopilot == "ardupilot"))
    finally:
        mock.stop()
    m, f = res.metrics, res.metrics["fly"]
    assert m["ok"], (m["failure"], f["events"])
    ev = f["events"]
    text = " | ".join(ev)
    assert f"waiting for a valid, converged estimate (0 s): {status}" in text
    assert "constant-position" in text  # said what is missing
    ready = next(e for e in ev if "estimate valid and converged after waiting" in e)
    assert float(ready.split("t=")[1].split(" ")[0]) >= boot_s  # not before the fusion
    # planned on the converged estimate, anchored at arming: the take-off starts where the vehicle stands
    assert "plan anchored at the state at arming" in text
    # no failsafe and no jump from a moved frame: the boot drift (0.3 m/s for 6 s) is 1.8 m; flown on the
    # converged estimate the whole flight stays within 0.11 m (PX4) / 0.07 m (ArduPilot)
    assert f["fault"] is None and f["max_error_whole_flight_m"] < 0.5
    events_log = (tmp_path / "events.log").read_text()
    assert "waiting for a valid, converged estimate" in events_log
