"""The in-process closed loop: determinism, wind and noise, body-rate mode at 250 Hz, failure reporting."""

from dataclasses import replace
from pathlib import Path

import math

import numpy as np
import pytest

from offboard.config import Section
from offboard.math.rotations import quat_from_yaw, tilt_angle
from offboard.scenario import load_scenario
from offboard.sim import simulate

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def test_same_seed_same_flight_bit_for_bit_and_seed_matters():
    sc = load_scenario(HERE / "noisy_circle.yaml").with_overrides(duration_s=4.0)
    a, b = simulate(sc), simulate(sc)
    c = simulate(sc.with_overrides(seed=4))
    assert np.array_equal(a.log["p"], b.log["p"]) and np.array_equal(a.log["rates_cmd"], b.log["rates_cmd"])
    assert not np.array_equal(a.log["p"], c.log["p"])


def test_tracks_a_circle_in_wind_with_sensor_noise():
    m = simulate(load_scenario(HERE / "noisy_circle.yaml")).metrics
    assert m["ok"] and m["max_error_after_settle_m"] < 0.05
    assert abs(m["mass_estimate"] - 3.5) < 0.1  # the wind's drag does not fool the mass estimate much


@pytest.mark.parametrize("yaw_deg", [0.0, 20.0, 45.0])
def test_body_rate_mode_at_250_hz_is_stable_from_an_offset(yaw_deg):
    """A 1 m diagonal step at several headings on the realistic airframe: converges, gently, and stays there.
    (With the far-from-path bounds too loose, the 45 deg case ends in a rate-limited roll limit cycle.)"""
    base = load_scenario(ROOT / "configs/paper_realistic.yaml")
    assert base.setup.rate_hz == 250 and base.setup.output == "rates"
    init = replace(base.initial, p=np.array([0.0, 0.0, -8.0]), q=quat_from_yaw(math.radians(yaw_deg)))
    mission = Section({"trajectory": {"type": "hover", "position_m": [0.7071, -0.7071, -8.0], "yaw_deg": yaw_deg}},
                      "test", "mission")
    res = simulate(replace(base, initial=init, mission=mission).with_overrides(duration_s=8.0))
    err = np.linalg.norm(res.log["e"], axis=1)
    assert res.metrics["ok"]
    assert res.metrics["settling_time_s"] < 3.0
    assert err[-250:].max() < 0.005  # the last second
    assert np.abs(res.log["w"][-250:]).max() < 0.05  # no limit cycle in the rates
    assert max(math.degrees(tilt_angle(q)) for q in res.log["q"]) < 45.0


def test_divergence_is_reported_not_hidden():
    """A controller that cannot fly (a thrust limit below the weight) ends in a clear failure, ok = false."""
    sc = load_scenario(ROOT / "configs/paper_realistic.yaml")
    lim = replace(sc.setup.limits, thrust_n=(0.0, 20.0))
    sc = replace(sc, setup=replace(sc.setup, limits=lim)).with_overrides(duration_s=10.0)
    m = simulate(sc).metrics
    assert not m["ok"] and "ground impact" in m["failure"]
    assert m["settling_time_s"] is None and m["max_error_after_settle_m"] is None


def test_a_wrong_thrust_model_is_absorbed_by_the_mass_estimate():
    """The thrust model believes 110 N at full throttle where the motors give 100 N: every newton commanded
    arrives as 100/110 N, so m_hat settles near 3.5 * 110/100 kg and the tracking is unchanged."""
    from offboard.control.thrust_model import ThrustModel

    sc = load_scenario(ROOT / "configs/paper_realistic.yaml")
    good = simulate(sc).metrics
    bad = simulate(replace(sc, thrust_model=ThrustModel(110.0))).metrics
    assert bad["ok"] and bad["mass_estimate"] == pytest.approx(3.5 * 1.1, rel=0.03)
    assert bad["max_error_after_settle_m"] < 0.05
    assert bad["max_error_after_settle_m"] < 1.5 * good["max_error_after_settle_m"]
