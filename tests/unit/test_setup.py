"""offboard setup: the rules (params -> scenario) on the stock PX4 SIH and ArduCopter parameter sets read from the
real SITL (tests/unit/data/params_*.json), the YAML it writes, parameter files, and the link half on the mock."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from offboard.config import ConfigError, Section
from offboard.control.registry import make_controller
from offboard.link.convert import decode_param_value
from offboard.scenario import load_scenario, scenario_from_section
from offboard.setup import design, render
from offboard.setup.rules import G
from offboard.setup.files import parse_param_text

DATA = Path(__file__).parent / "data"
REPO = Path(__file__).resolve().parents[2]


def stock(kind: str) -> dict:
    name = "params_px4_sih_v1.15.json" if kind == "px4" else "params_arducopter_4.7dev.json"
    return json.loads((DATA / name).read_text())["params"]


def gains(d) -> dict:
    return d.scenario["controller"]["gains"]["asmc"]


# ---- PX4: hover throttle, limits, rate-loop bandwidth ----------------------------------------------------------
def test_px4_thrust_model_and_limits_from_its_parameters():
    d = design("px4", stock("px4"))
    sc = d.scenario
    # hover thrust m g at MPC_THR_HOVER = 0.5, linear: T_max = 1 kg * g / 0.5
    assert sc["thrust_model"]["max_thrust_n"] == pytest.approx(G / 0.5, rel=1e-3)
    lim = sc["controller"]["limits"]
    assert lim["thrust_n"][0] == pytest.approx(0.12 * G / 0.5, rel=1e-3)  # MPC_THR_MIN
    assert lim["thrust_n"][1] == pytest.approx(1.0 * G / 0.5, rel=1e-3)  # MPC_THR_MAX
    assert lim["tilt_max_deg"] == 45.0  # MPC_TILTMAX_AIR
    assert lim["rate_max_rad_s"] == pytest.approx([math.radians(220), math.radians(220), math.radians(200)],
                                                  rel=1e-3)
    assert d.read["MPC_THR_HOVER"] == 0.5 and d.read["IMU_GYRO_RATEMAX"] == 800  # bytewise INT32 decoded


def test_px4_attitude_bandwidth_per_axis_below_its_rate_loop():
    d = design("px4", stock("px4"))
    kb = gains(d)["k_beta"]
    # independent evaluation of rule 4: quad-X allocation, 1 kg reference size
    t_m = G / 0.5 / 4
    ixx, izz = 0.158 ** 2, 1.2 * 0.158 ** 2
    w_roll = 1.0 * 0.15 * (2 * math.sqrt(2) * t_m * 0.2 / ixx)  # K P alpha
    w_yaw = 1.0 * 0.2 * (4 * t_m * 0.05 / izz)
    assert kb[0] == kb[1] == pytest.approx(2 * min(w_roll / 4, 6.5), rel=2e-3)
    assert kb[2] == pytest.approx(2 * min(w_yaw / 4, 2.8), rel=2e-3)
    assert kb[2] < kb[0] / 2  # yaw answers far slower than roll on PX4's rate loop
    # the attitude loop stays below the rate loop on every axis: k_beta / 2 <= crossover / 4
    for k, w in zip(kb, (w_roll, w_roll, w_yaw)):
        assert k / 2 <= w / 4 * 1.001
    # the position loop below the attitude loop
    c, k_s = gains(d)["c"], gains(d)["k_s"]
    w_p = 2 * 0.8 * c  # c = w_p / (2 zeta)
    assert w_p == pytest.approx(kb[0] / 2 / 2, rel=2e-3)
    assert k_s == pytest.approx(2 * 0.8 * w_p * 1.0, rel=2e-3)


def test_px4_a_stiffer_rate_loop_allows_a_faster_attitude_loop_up_to_its_own_attitude_gain():
    p = dict(stock("px4"))
    base = gains(design("px4", p))["k_beta"]
    p["MC_ROLLRATE_K"] = 1.5
    faster = gains(design("px4", p))["k_beta"]
    assert faster[0] == pytest.approx(1.5 * base[0], rel=2e-3) and faster[1] == base[1]
    p["MC_ROLLRATE_K"] = 10.0  # the rate loop is no longer the limit: PX4's own MC_ROLL_P is
    assert gains(design("px4", p))["k_beta"][0] == pytest.approx(2 * 6.5)


# ---- ArduCopter: attitude-target integration, ATC_ACCEL shaping --------------------------------------------------
def test_ardupilot_yaw_bandwidth_from_its_acceleration_limit():
    d = design("ardupilot", stock("ardupilot"))
    sc = d.scenario
    assert sc["thrust_model"]["max_thrust_n"] == pytest.approx(G / d.read["MOT_THST_HOVER"], rel=1e-3)
    assert sc["controller"]["limits"]["tilt_max_deg"] == 30.0  # ANGLE_MAX 3000 cdeg
    r = sc["controller"]["limits"]["rate_max_rad_s"]
    # ATC_RATE_*_MAX = 0 (no limit) in the stock set: ACRO_RP_RATE / ACRO_Y_RATE (360, 202.5 deg/s), at most 3 rad/s
    assert r == pytest.approx([3.0, 3.0, 3.0], rel=1e-3)
    kb = gains(d)["k_beta"]
    a_rp, a_y = math.radians(1100), math.radians(270)  # ATC_ACCEL_R/P_MAX 110000, ATC_ACCEL_Y_MAX 27000 cdeg/s^2
    assert kb[0] == pytest.approx(2 * min(4.5, a_rp / r[0]), rel=2e-3)
    assert kb[2] == pytest.approx(2 * min(4.5, a_y / r[2]), rel=2e-3)
    # a command swinging by the rate limit at this bandwidth slews within ATC_ACCEL_Y_MAX
    assert kb[2] / 2 * r[2] <= a_y * 1.001


def test_ardupilot_acceleration_limit_off_leaves_its_attitude_gain():
    p = dict(stock("ardupilot"))
    p["ATC_ACCEL_Y_MAX"] = 0.0
    assert gains(design("ardupilot", p))["k_beta"][2] == pytest.approx(2 * 4.5)


# ---- mass: a guess or an assumption -----------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["px4", "ardupilot"])
@pytest.mark.parametrize("mass", [None, 0.8, 2.5])
def test_hover_thrust_is_the_hover_throttle_for_any_mass(kind, mass):
    from offboard.control.thrust_model import ThrustModel

    d = design(kind, stock(kind), mass_kg=mass)
    sc = d.scenario
    m = sc["controller"]["nominal"]["mass_kg"]
    tm = ThrustModel(**sc["thrust_model"])
    uh = d.read["MPC_THR_HOVER" if kind == "px4" else "MOT_THST_HOVER"]
    assert tm.to_normalized(m * G) == pytest.approx(uh, rel=1e-3)
    lo, hi = sc["controller"]["bounds"]["mass_kg"]
    assert lo < m <= hi and hi * G <= 0.9 * sc["controller"]["limits"]["thrust_n"][1] * 1.001
    assert gains(d)["k_s"] / m == pytest.approx(gains(design(kind, stock(kind), mass_kg=m))["k_s"] / m)


def test_without_a_mass_guess_it_says_so_and_the_bounds_are_wide():
    d0 = design("px4", stock("px4"))
    d1 = design("px4", stock("px4"), mass_kg=1.0)
    assert any("mass not given" in a for a in d0.assumed)
    assert not any("mass not given" in a for a in d1.assumed)
    b0, b1 = d0.scenario["controller"]["bounds"]["mass_kg"], d1.scenario["controller"]["bounds"]["mass_kg"]
    assert b0[0] < b1[0] and b0[1] >= b1[1]
    assert b0[1] >= 1.6  # SIH_MASS 1.6 kg on a vehicle whose hover throttle says 1 kg: inside the bounds
    assert gains(d0) == gains(d1)  # the same controller otherwise


# ---- missing and bad parameters ---------------------------------------------------------------------------------
def test_a_missing_parameter_takes_the_stock_value_and_is_reported():
    p = dict(stock("px4"))
    del p["MC_YAWRATE_P"]
    d = design("px4", p)
    assert d.read["MC_YAWRATE_P"] == 0.2
    assert any(a.startswith("MC_YAWRATE_P not reported") for a in d.assumed)


@pytest.mark.parametrize("name,value,match", [
    ("MPC_THR_HOVER", 0.0, "MPC_THR_HOVER"), ("MPC_THR_HOVER", 1.2, "MPC_THR_HOVER"),
    ("MPC_TILTMAX_AIR", 2.0, "tilt"), ("CA_ROTOR0_KM", 0.0, "CA_ROTOR0_KM"), ("MC_ROLLRATE_MAX", 1.0, "rate limit"),
])
def test_unusable_values_are_refused_naming_the_parameter(name, value, match):
    p = dict(stock("px4"))
    p[name] = value
    with pytest.raises(ValueError, match=match):
        design("px4", p)


def test_a_non_number_is_treated_as_missing():
    p = dict(stock("px4"))
    p["MPC_THR_HOVER"] = float("nan")
    d = design("px4", p)
    assert d.read["MPC_THR_HOVER"] == 0.5 and any("MPC_THR_HOVER" in a for a in d.assumed)


# ---- the YAML -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["px4", "ardupilot"])
def test_the_written_yaml_loads_back_as_a_flyable_scenario(kind, tmp_path):
    d = design(kind, stock(kind), mass_kg=None)
    text = render(d, source="test")
    assert yaml.safe_load(text) == d.scenario
    assert "# Read from the autopilot:" in text and "MOT_THST_HOVER" in text if kind == "ardupilot" else True
    assert "k_beta:" in text and "# 2 x attitude bandwidth" in text
    f = tmp_path / "v.yaml"
    f.write_text(text)
    sc = load_scenario(f)
    assert sc.setup.output == "rates" and sc.thrust_model is not None
    ctl = make_controller(sc.controller, sc.setup, sc.gains.get(sc.controller))
    assert list(ctl.gains.k_beta) == pytest.approx(gains(d)["k_beta"])
    assert sc.vehicle.rate_loop is not None  # the bundled mock can fly it too


def test_configs_px4_sih_is_what_setup_produces_for_the_stock_sih():
    d = design("px4", stock("px4"))
    sc = yaml.safe_load((REPO / "configs" / "px4_sih.yaml").read_text())
    assert sc["vehicle"] == "vehicles/px4_sih_quadx.yaml"
    assert sc["controller"] == d.scenario["controller"]
    assert sc["thrust_model"] == d.scenario["thrust_model"]
    assert load_scenario(REPO / "configs" / "px4_sih.yaml").vehicle.mass_kg == 1.0


# ---- parameters on the wire and in files ------------------------------------------------------------------------
def test_px4_integer_parameters_are_decoded_bytewise():
    import struct

    wire = struct.unpack("<f", struct.pack("<i", 800))[0]  # IMU_GYRO_RATEMAX as PX4 sends it
    assert decode_param_value(wire, 6, bytewise=True) == 800.0
    assert decode_param_value(8.0, 6, bytewise=False) == 8.0  # ArduPilot casts
    assert decode_param_value(0.5, 9, bytewise=True) == 0.5  # REAL32 untouched


def test_parameter_files():
    qgc = "# Onboard parameters\n1\t1\tMPC_THR_HOVER\t0.42\t9\n1\t1\tMC_ROLLRATE_K\t1.2\t9\n"
    assert parse_param_text(qgc) == {"MPC_THR_HOVER": 0.42, "MC_ROLLRATE_K": 1.2}
    parm = "MOT_THST_HOVER,0.31\nANGLE_MAX 4500  # comment\n"
    assert parse_param_text(parm) == {"MOT_THST_HOVER": 0.31, "ANGLE_MAX": 4500.0}
    assert parse_param_text('{"params": {"A": 1}}') == {"A": 1.0}
    with pytest.raises(ConfigError, match="line 2: MOT_THST_HOVER: not a number"):
        parse_param_text("ANGLE_MAX 1\nMOT_THST_HOVER abc\n", "x.parm")
    with pytest.raises(ConfigError, match="no parameters"):
        parse_param_text("# nothing\n", "x.parm")


def test_setup_cli_from_a_parameter_file(tmp_path, capsys):
    from offboard.cli import main

    out = tmp_path / "mine.yaml"
    assert main(["setup", "--params", str(DATA / "params_arducopter_4.7dev.json"), "--autopilot", "ardupilot",
                 "--out", str(out), "--mass-kg", "1.2"]) == 0
    sc = load_scenario(out)
    assert sc.setup.nominal_mass_kg == 1.2
    assert "scenario written to" in capsys.readouterr().out
    assert main(["setup", "--params", str(DATA / "params_arducopter_4.7dev.json"), "--out", str(out)]) == 2


def test_setup_over_the_link_reads_the_mock_autopilot(tmp_path):
    """The I/O half: PARAM_REQUEST_READ over MAVLink to the bundled mock (PX4 personality) and its answers."""
    import asyncio

    from offboard.cli import _read_vehicle
    from offboard.runtime.mock import start_in_thread

    sc = load_scenario(REPO / "configs" / "px4_sih.yaml")
    mock = start_in_thread(sc.vehicle, personality="px4", lockstep=False)
    try:
        autopilot, params = asyncio.run(_read_vehicle(mock.url, 10.0))
    finally:
        mock.stop()
    assert autopilot == "px4"
    assert params["MPC_THR_HOVER"] == pytest.approx(sc.vehicle.mass_kg * sc.vehicle.gravity_m_s2 / 20.0, rel=0.05)
    d = design(autopilot, params)
    assert d.scenario["thrust_model"]["max_thrust_n"] == pytest.approx(G / params["MPC_THR_HOVER"], rel=1e-3)


def test_fly_refuses_a_mass_guess_with_a_config():
    from offboard.runtime.app import FlyOptions, load_fly_scenario

    with pytest.raises(ConfigError, match="--mass-kg"):
        load_fly_scenario(FlyOptions(config="configs/px4_sih.yaml", mass_kg=1.0))


@pytest.mark.parametrize("kind", ["px4", "ardupilot"])
def test_force_gains_scale_with_the_mass_guess_rate_gains_do_not(kind):
    """k_s [N s/m], k_q [N], gamma, gamma_d [kg/s^2], gamma_drag scale with m; c and k_beta [1/s] do not."""
    m = 2.5
    g = gains(design(kind, stock(kind), mass_kg=m))
    assert g["k_s"] == pytest.approx(4 * 0.8 ** 2 * g["c"] * m, rel=2e-3)  # k_s = 2 zeta w_p m, c = w_p / (2 zeta)
    assert g["gamma"] == pytest.approx(0.16 * m, rel=2e-3)
    assert g["gamma_d"] == pytest.approx(m * (g["k_s"] / m / 2) ** 2, rel=3e-3)
    assert g["gamma_drag"] == pytest.approx(2 * g["gamma_d"], rel=2e-3)  # as fast as d_hat at 0.71 m/s
    assert g["k_q"] == pytest.approx(m * G / (0.125 * g["k_beta"][0] / 2), rel=3e-3)  # T/k_q = lambda / 8
    assert g["heading_tau_s"] == 0.1 and g["velocity_tau_s"] == 0.1
