"""make_autopilot and the construction rules shared by both personalities."""

from __future__ import annotations

import pytest

from _harness import ROOT, Sim
from offboard.state import VehicleState
from sitl_mock.autopilot import make_autopilot
from sitl_mock.params import load_vehicle
from sitl_mock.vehicle import SimVehicle


def test_make_autopilot_personalities():
    assert Sim("px4").ap.name == "px4"
    assert Sim("ardupilot").ap.name == "ardupilot"
    with pytest.raises(ValueError):
        Sim("inav")


def test_the_ideal_plant_is_refused():
    v = SimVehicle(load_vehicle(ROOT / "configs" / "vehicles" / "paper_table1.yaml"), VehicleState.make())
    with pytest.raises(ValueError, match="motors"):
        make_autopilot("px4", v)


def test_ids_and_id_parameters():
    sim = Sim("px4", sysid=7, compid=1)
    assert sim.ap.sysid == 7 and sim.ap.params["MAV_SYS_ID"] == 7
    assert sim.heartbeat() is not None
    ap = Sim("ardupilot", sysid=3).ap
    assert ap.params["SYSID_THISMAV"] == 3


def test_airborne_start_boots_armed_and_holding():
    for personality, mode in (("px4", (4 << 16) | (3 << 24)), ("ardupilot", 5)):
        sim = Sim(personality, airborne=True)
        assert sim.ap.armed and sim.heartbeat().custom_mode == mode
        p0 = sim.state.p.copy()
        sim.run(2.0)
        assert abs(sim.state.p[2] - p0[2]) < 0.05, personality
