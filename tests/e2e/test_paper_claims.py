"""The issue's acceptance numbers, flown through the same code path as `offboard sim`."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from offboard.scenario import load_scenario
from offboard.sim import simulate

ROOT = Path(__file__).resolve().parents[2]
BASELINES = ("smc", "pid", "backstepping", "geometric")


def run(cfg, **kw):
    return simulate(load_scenario(ROOT / "configs" / cfg).with_overrides(**kw)).metrics


@pytest.mark.parametrize("disturbance", ["none", "paper"])
def test_paper_tuned_settles_in_3s_within_2cm(disturbance):
    m = run("paper_tuned.yaml", disturbance=disturbance)
    assert m["ok"], m["failure"]
    assert m["settling_time_s"] is not None and m["settling_time_s"] <= 3.0
    assert m["max_error_after_settle_m"] <= 0.02


@pytest.mark.parametrize("disturbance", ["none", "paper"])
def test_paper_realistic_meets_the_papers_claim_and_beats_every_baseline(disturbance):
    """5 s / 0.05 m on a vehicle that could exist (motors, PX4 rate loop, body rates at 250 Hz)."""
    m = run("paper_realistic.yaml", disturbance=disturbance)
    assert m["ok"], m["failure"]
    assert m["output"] == "rates"
    assert m["settling_time_s"] is not None and m["settling_time_s"] <= 5.0
    assert m["max_error_after_settle_m"] <= 0.05
    assert m["mass_estimate"] == pytest.approx(3.5, abs=0.25)
    for b in BASELINES:
        mb = run("paper_realistic.yaml", disturbance=disturbance, controller=b)
        other = mb["max_error_after_settle_m"] if mb["ok"] else None
        assert other is None or m["max_error_after_settle_m"] < other, (b, other)


def test_paper_table1_literal_run_is_finite_and_mass_converges():
    m = run("paper.yaml")
    assert m["ok"]
    assert m["mass_estimate"] == pytest.approx(3.5, abs=0.02)
    assert m["error_at_s"]["20"] < m["error_at_s"]["10"] < m["error_at_s"]["5"]


def test_cli_json_has_the_documented_keys():
    out = subprocess.run([sys.executable, "-m", "offboard.cli", "sim", "--config", str(ROOT / "configs/paper.yaml"),
                          "--duration", "6", "--json"], capture_output=True, text=True, check=True)
    m = json.loads(out.stdout)
    for key in ("ok", "settling_time_s", "max_error_after_settle_m", "rmse_last_half_m", "error_at_s",
                "mass_estimate", "inertia_estimate", "thrust_n", "torque_nm", "sim_time_s", "wall_time_s"):
        assert key in m, key
    assert set(m["error_at_s"]) == {"5", "10", "20"} and m["error_at_s"]["20"] is None
    assert set(m["thrust_n"]) == {"max", "min", "rms_last_10s"}
    assert all(len(m["torque_nm"][k]) == 3 for k in ("max", "min", "rms_last_10s"))
    assert len(m["inertia_estimate"]) == 3 and m["sim_time_s"] == pytest.approx(6.0)


def test_cli_table_and_csv(tmp_path):
    csv = tmp_path / "log.csv"
    out = subprocess.run([sys.executable, "-m", "offboard.cli", "sim", "--config", str(ROOT / "configs/paper.yaml"),
                          "--duration", "1", "--csv", str(csv)], capture_output=True, text=True, check=True)
    assert "settling time" in out.stdout and "mass estimate" in out.stdout
    header = csv.read_text().splitlines()[0]
    assert "m_hat [kg]" in header and "e_x [m]" in header and "thrust_n [N]" in header
    assert len(csv.read_text().splitlines()) == 1 + 1000
