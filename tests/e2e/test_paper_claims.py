"""The acceptance numbers of docs/paper_reproduction.md, flown through the same code path as `offboard sim`.

Each figure the docs claim is checked at +-20 % (issue #11): a change that makes a claim false, or that makes it
much better without the docs saying so, fails here.  (tests/e2e/test_reproduce_paper.py re-checks every
ASMC number of the report itself against a fresh run at a tighter tolerance.)"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from offboard.scenario import load_scenario
from offboard.sim import simulate

ROOT = Path(__file__).resolve().parents[2]
BASELINES = ("smc", "pid", "backstepping", "geometric")
sys.path.insert(0, str(ROOT / "tools"))
from reproduce_paper import NOJOIN, load_config  # noqa: E402

# (scenario, d(t)) -> (settling time [s], max error after settling [m]) as docs/paper_reproduction.md states them
CLAIMS = {
    ("paper_tuned", "none"): (1.66, 0.0025),
    ("paper_tuned", "paper"): (1.70, 0.0073),
    ("paper_realistic", "none"): (0.0, 0.0146),
    ("paper_realistic", "paper"): (0.0, 0.0155),
    (NOJOIN, "none"): (3.01, 0.0246),
    (NOJOIN, "paper"): (3.28, 0.0237),
}


def run(cfg, **kw):
    return simulate(load_config(cfg).with_overrides(**kw)).metrics


def within_20pct(measured, claimed):
    if claimed == 0.0:
        return measured == 0.0
    return measured is not None and abs(measured - claimed) <= 0.2 * abs(claimed)


@pytest.mark.parametrize("cfg,disturbance", list(CLAIMS))
def test_asmc_claims_within_20_percent(cfg, disturbance):
    m = run(cfg, disturbance=disturbance)
    ts, emax = CLAIMS[(cfg, disturbance)]
    assert m["ok"], m["failure"]
    assert within_20pct(m["settling_time_s"], ts), (m["settling_time_s"], ts)
    assert within_20pct(m["max_error_after_settle_m"], emax), (m["max_error_after_settle_m"], emax)


@pytest.mark.parametrize("disturbance", ["none", "paper"])
def test_paper_realistic_beats_every_baseline_and_estimates_the_mass(disturbance):
    """On a vehicle that could exist (motors, PX4 rate loop, body rates at 250 Hz): within 2 cm, better than
    every baseline; m_hat within 0.1 kg of the truth (its force estimate takes up part of the vertical trim:
    docs/theory.md, the z regressors of m_hat and d_hat are nearly collinear on this mission)."""
    m = run("paper_realistic", disturbance=disturbance)
    assert m["output"] == "rates"
    assert m["max_error_after_settle_m"] <= 0.02
    assert m["mass_estimate"] == pytest.approx(3.5, abs=0.1)
    for b in BASELINES:
        mb = run("paper_realistic", disturbance=disturbance, controller=b)
        other = mb["max_error_after_settle_m"] if mb["ok"] else None
        assert other is None or m["max_error_after_settle_m"] < other, (b, other)


def test_paper_table1_literal_run_mass_and_inertia_as_documented():
    """Table 1 literally: m_hat(20 s) = 3.499 kg (true 3.5) and I_hat = 0.0450, 0.0450, 0.0417 kg m^2 (true
    0.045; the yaw axis is weakly excited) as docs/paper_reproduction.md says, to +-20 % of each estimate's
    error from the nominal (0.5 kg, 0.006 kg m^2); the error decreases over the run."""
    m = run("paper")
    assert m["ok"]
    assert m["mass_estimate"] == pytest.approx(3.499, abs=0.2 * 0.5 * 0.2)
    for got, doc in zip(m["inertia_estimate"], (0.0450, 0.0450, 0.0417)):
        assert got == pytest.approx(doc, abs=0.2 * 0.006)
    assert m["error_at_s"]["20"] < m["error_at_s"]["10"] < m["error_at_s"]["5"]


def test_cli_json_has_the_documented_keys():
    out = subprocess.run([sys.executable, "-m", "offboard.cli", "sim", "--config", str(ROOT / "configs/paper.yaml"),
                          "--duration", "6", "--json"], capture_output=True, text=True, check=True)
    m = json.loads(out.stdout)
    for key in ("ok", "settling_time_s", "max_error_after_settle_m", "rmse_last_half_m", "error_at_s",
                "mass_estimate", "inertia_estimate", "thrust_n", "torque_nm", "sim_time_s", "wall_time_s",
                "force_estimate_mean_n", "true_force_mean_n", "drag_estimate_n_s_m", "true_drag_n_s_m"):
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
    assert "d_hat_x [N]" in header and "drag_hat_x [N s/m]" in header
    assert len(csv.read_text().splitlines()) == 1 + 1000
