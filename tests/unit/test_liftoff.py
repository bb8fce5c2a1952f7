"""The lift-off phase (offboard/runtime/liftoff.py): level rates, thrust ramp, airborne detection."""

from __future__ import annotations

import numpy as np
import pytest

from offboard.math.rotations import quat_from_euler
from offboard.runtime.liftoff import Liftoff, LiftoffOptions
from offboard.state import VehicleState

G = 9.80665


def _state(z=0.0, roll=0.0, pitch=0.0, vz=0.0):
    return VehicleState.make(p=(0.0, 0.0, z), v=(0.0, 0.0, vz), q=quat_from_euler(roll, pitch, 0.3))


def test_thrust_ramps_from_a_fraction_of_the_hover_guess_and_is_clipped_at_the_maximum():
    lo = Liftoff(10.0, (0, 0, 0), hover_n=G, thrust_max_n=2 * G,
                 options=LiftoffOptions(start_fraction=0.7, ramp_per_s=0.4))
    assert lo.step(10.0, _state())[1] == pytest.approx(0.7 * G)
    assert lo.step(11.0, _state())[1] == pytest.approx(1.1 * G)
    assert lo.step(14.0, _state())[1] == pytest.approx(2 * G)  # 2.3 g clipped
    assert not lo.airborne


def test_rates_turn_the_vehicle_back_to_level_bounded_and_yaw_rate_is_zero():
    lo = Liftoff(0.0, (0, 0, 0), hover_n=G, thrust_max_n=2 * G, options=LiftoffOptions(k_level=2.0, rate_max=0.5))
    r, _ = lo.step(0.0, _state(roll=0.1, pitch=-0.05))
    assert r == pytest.approx([-0.2, 0.1, 0.0], abs=1e-6)  # -k (roll, pitch), FRD
    r, _ = lo.step(0.0, _state(roll=-1.0, pitch=0.6))
    assert r == pytest.approx([0.5, -0.5, 0.0], abs=1e-6)
    assert np.all(np.abs(lo.step(0.0, _state())[0]) < 1e-9)


def test_airborne_once_the_height_is_reached_then_the_lifting_thrust_is_held():
    lo = Liftoff(0.0, (1.0, 2.0, -0.02), hover_n=G, thrust_max_n=2 * G,
                 options=LiftoffOptions(start_fraction=0.5, ramp_per_s=0.5, height_m=0.15, climb_m_s=0.3))
    lo.step(1.0, _state(z=-0.10, vz=-0.5))  # 0.08 m up: not yet
    assert not lo.airborne
    lo.step(1.0, _state(z=-0.25, vz=-0.2))  # high enough but not climbing: an estimate drifting on the ground
    assert not lo.airborne
    _, t_lift = lo.step(1.2, _state(z=-0.18, vz=-0.35))  # 0.16 m above where it started, rising (NED: up is -z)
    assert lo.airborne and lo.t_liftoff == 1.2
    assert lo.thrust_at_liftoff == pytest.approx(G)  # the last ramp thrust sent before it was seen airborne
    assert t_lift == pytest.approx(G) and lo.step(5.0, _state(z=-0.5))[1] == pytest.approx(G)
    assert not lo.timed_out(100.0)


def test_time_out_when_the_ramp_does_not_lift_it():
    lo = Liftoff(0.0, (0, 0, 0), hover_n=G, thrust_max_n=G, options=LiftoffOptions(timeout_s=5.0))
    lo.step(4.0, _state())
    assert not lo.timed_out(4.9) and lo.timed_out(5.1)


@pytest.mark.parametrize("kw", [{"ramp_per_s": 0}, {"height_m": -1}, {"climb_m_s": 0}, {"start_fraction": 1.5}, {"rate_max": 0}])
def test_bad_options_are_refused_naming_the_field(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        LiftoffOptions(**kw)
