"""SET_POSITION_TARGET_LOCAL_NED from a reference sample (the autopilot-position baseline's setpoint)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from offboard.control.autopilot_position import PX4Position, make_baseline
from offboard.control.base import REC_E, ControllerSetup
from offboard.link.position_target import decode_position_target, position_target
from offboard.state import Reference, VehicleState


def _roundtrip(msg):
    mav = mavlink2.MAVLink(None)
    buf = msg.pack(mav)
    return mavlink2.MAVLink(None).decode(bytearray(buf))


def test_every_field_of_the_reference_goes_out_in_local_ned():
    ref = Reference([1.0, -2.0, -2.5], [0.5, 0.25, -0.1], [0.2, -0.3, 0.05], yaw=0.7, yaw_rate=-0.2)
    got = decode_position_target(_roundtrip(position_target(ref, time_boot_ms=5, target_system=1,
                                                            target_component=1)))
    assert got["frame"] == 1
    np.testing.assert_allclose(got["p"], ref.p, atol=1e-6)
    np.testing.assert_allclose(got["v"], ref.v, atol=1e-6)
    np.testing.assert_allclose(got["a"], ref.a, atol=1e-6)
    assert got["yaw"] == pytest.approx(0.7, abs=1e-6) and got["yaw_rate"] == pytest.approx(-0.2, abs=1e-6)


def test_an_empty_target_asks_for_nothing_and_a_nonfinite_one_is_never_encoded():
    got = decode_position_target(_roundtrip(position_target(None, time_boot_ms=0, target_system=1)))
    assert got["p"] is None and got["v"] is None and got["a"] is None and got["yaw"] is None
    with pytest.raises(ValueError):
        position_target(Reference([math.nan, 0, 0]), time_boot_ms=0, target_system=1)


def test_the_baseline_records_the_commanded_target_and_its_error():
    ctl = make_baseline("px4", ControllerSetup(output="rates", nominal_mass_kg=1.0))
    assert isinstance(ctl, PX4Position) and ctl.sends_position_target
    ref = Reference([0.0, 0.0, -2.0], [1.0, 0.0, 0.0], yaw=0.3)
    cmd = ctl.update(0.0, VehicleState.make(p=(0.1, 0.0, -2.0)), ref)
    assert ctl.target is ref
    np.testing.assert_allclose(cmd.rec[REC_E], [0.1, 0.0, 0.0])
    np.testing.assert_allclose(cmd.rates, 0.0)
