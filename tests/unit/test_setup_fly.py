"""`offboard fly --connect URL` without --config: set up from the vehicle, then fly -- on the bundled mock (the
calibrated PX4 SIH vehicle, PX4 personality), in lockstep: what was read and assumed is said, the scenario is
written into the run folder, and the flight tracks the first flight."""

from __future__ import annotations

from pathlib import Path

import pytest

from offboard.runtime.app import FlyOptions, fly
from offboard.runtime.mock import start_in_thread
from offboard.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def test_fly_without_config_sets_up_from_the_mock_px4_and_tracks(tmp_path):
    sc = load_scenario(REPO / "configs" / "px4_sih.yaml")
    mock = start_in_thread(sc.vehicle, personality="px4", lockstep=True)
    try:
        res = fly(FlyOptions(connect=mock.url, from_vehicle=True, lockstep=True, run_dir=str(tmp_path), plots=False,
                             progress=False))
    finally:
        mock.stop()
    m = res.metrics
    assert m["ok"], m["failure"]
    events = (tmp_path / "events.log").read_text()
    assert "set up from the vehicle (PX4): read" in events and "MPC_THR_HOVER" in events
    assert "assumed: mass not given" in events
    written = load_scenario(tmp_path / "setup.yaml")
    assert m["config"] == str(tmp_path / "setup.yaml")  # `offboard replay` re-reads it
    assert written.thrust_model.max_thrust_n == pytest.approx(
        written.setup.nominal_mass_kg * 9.80665 / mock.server.autopilot.params["MPC_THR_HOVER"], rel=1e-3)
    # the SIH mock (1 kg, 20 N, drag 1 N/(m/s)): tracks the first flight, m_hat near the mass its hover says
    assert m["rmse_last_half_m"] <= 0.05
    assert m["max_error_after_settle_m"] is not None and m["max_error_after_settle_m"] <= 0.10
    assert m["mass_estimate"] == pytest.approx(1.0, abs=0.1)
    assert m["saturation_fraction"]["rate"] <= 0.05
