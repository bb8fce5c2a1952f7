"""Start-up on an estimator that is not ready (issue 10), on the bundled mock's boot phase (sitl_mock/estimator.py:
PX4 ESTIMATOR_STATUS 228 -> 895 / ArduPilot EKF_STATUS_REPORT 167 -> 831, the position dead-reckoning away until
"GPS is fused", then ODOMETRY reset_counter 3 -> 7 and a jump back).  The app must wait, say what it waits for,
plan only on the converged estimate, anchor the plan at the state at arming and fly without a failsafe."""

from __future__ import annotations

from pathlib import Path

import pytest

from offboard.runtime.app import FlyOptions, fly
from offboard.runtime.mock import start_in_thread
from offboard.scenario import load_scenario
from sitl_mock.estimator import EstimatorModel

ROOT = Path(__file__).resolve().parents[2]
FIRST = str(ROOT / "configs/missions/first_flight.yaml")
SIH = ROOT / "configs/px4_sih.yaml"

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("autopilot,status", [("px4", "ESTIMATOR_STATUS"), ("ardupilot", "EKF_STATUS_REPORT")])
def test_the_app_waits_for_the_estimate_then_flies_from_where_it_stands(tmp_path, autopilot, status):
    boot_s = 6.0
    # the SIH quadrotor as the mock's vehicle, the controller set up from the vehicle (what --connect without
    # --config does): the same start-up a user sees on either autopilot
    mock = start_in_thread(load_scenario(SIH).vehicle, personality=autopilot, lockstep=True,
                           estimator=EstimatorModel.px4_sih(boot_s=boot_s))
    try:
        # PX4: set up from the vehicle (what --connect without --config does); ArduPilot: the same scenario as a
        # --config (reading ArduPilot's parameters from the lockstep mock outlasts its boot phase)
        setup = {"from_vehicle": True} if autopilot == "px4" else {"config": str(SIH)}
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
    # no failsafe from a moved frame (the boot drift is metres; how well it then tracks is not this test's law:
    # the PX4-designed controller flies ArduPilot's shaped inner loop less well)
    assert f["fault"] is None and f["max_error_whole_flight_m"] < (0.5 if autopilot == "px4" else 2.0)
    events_log = (tmp_path / "events.log").read_text()
    assert "waiting for a valid, converged estimate" in events_log
