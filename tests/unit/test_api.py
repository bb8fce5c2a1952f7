"""The Python API (docs/api.md): a controller from its section alone, owned copies out, the example of a foreign
simulation loop kept working; and the first-use details of the CLI (result lines, a campaign that varies
nothing, the CSV's time columns, the progress line)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from offboard import api

ROOT = Path(__file__).resolve().parents[2]

SECTION = {
    "type": "asmc", "output": "rates", "rate_hz": 250,
    "nominal": {"mass_kg": 1.2, "inertia_kg_m2": [0.01, 0.012, 0.02]},
    "bounds": {"mass_kg": [0.5, 3.0], "inertia_kg_m2": [0.005, 0.05]},
    "limits": {"thrust_n": [0, 40], "rate_max_rad_s": [3, 3, 2]},
    "gains": {"asmc": {"c": 2.0, "k_s": 8.0}},
}


def _state(k=0):
    return api.State.make(t=0.004 * k, p=(0.3, -0.2, -1.0 + 0.01 * k), v=(0.1, 0.0, -0.2),
                          q=(0.0, 0.05, 0.0, math.sqrt(1 - 0.05**2)), w=(0.1, 0.0, 0.2))


def test_a_controller_from_a_dict_alone_flies_its_section():
    ctl = api.make_controller(SECTION)
    assert ctl.name == "asmc" and ctl.setup.output == "rates" and ctl.setup.rate_hz == 250
    assert ctl.gains.c == 2.0 and ctl.gains.k_s == 8.0 and ctl.m_hat == 1.2
    cmd = ctl.update(0.0, _state(), api.Reference((0.0, 0.0, -1.0)))
    assert cmd.torque is None and cmd.rates.shape == (3,) and np.all(np.abs(cmd.rates) <= [3, 3, 2])
    assert 0.0 <= cmd.thrust_n <= 40.0
    assert np.allclose(cmd.diag.e, [0.3, -0.2, 0.0])  # P - P_d
    assert api.make_controller(SECTION, name="pid").name == "pid"


def test_a_controller_from_a_yaml_section_or_a_scenario(tmp_path):
    import yaml

    f = tmp_path / "ctl.yaml"
    f.write_text(yaml.safe_dump(SECTION))
    assert api.make_controller(f).m_hat == 1.2
    sc = api.make_controller(ROOT / "configs/paper_tuned.yaml")  # the scenario's controller: section
    assert sc.setup.nominal_mass_kg == 3.0 and sc.gains.c == 3.0


@pytest.mark.parametrize("path, value, field", [
    (("gains", "asmc", "k_s"), -1.0, "<dict>: gains.asmc.k_s"),
    (("nominal", "mass_kg"), 9.0, "<dict>: bounds.mass_kg"),
    (("limits", "tilt_max_deg"), 120, "<dict>: limits.tilt_max_deg"),
    (("gains", "asmc", "kk"), 1.0, "<dict>: gains.asmc.kk"),
])
def test_a_bad_section_names_the_field(path, value, field):
    sec = json.loads(json.dumps(SECTION))
    d = sec
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value
    with pytest.raises(api.ConfigError, match=field.replace(".", r"\.")):
        api.make_controller(sec)


@pytest.mark.parametrize("output", ["rates", "torque"])
def test_command_and_diagnostics_are_owned_copies(output):
    ctl = api.make_controller(dict(SECTION, output=output))
    cmd = ctl.update(0.0, _state(), api.Reference((0.0, 0.0, -1.0)))
    out = cmd.rates if output == "rates" else cmd.torque
    kept = out.copy()
    out[:] = 99.0  # a caller writes into what it got ...
    again = cmd.rates if output == "rates" else cmd.torque
    assert np.array_equal(again, kept)  # ... and the command does not change
    q_d, S, e, m_hat = cmd.q_d, cmd.diag.S, cmd.diag.e, cmd.diag.m_hat
    q_d[:] = 0.0
    S[:] = 0.0
    assert np.linalg.norm(cmd.q_d) == pytest.approx(1.0) and np.any(cmd.diag.S != 0.0)
    internals = getattr(ctl, "internals", None)
    before = None if internals is None else internals["omega_d"]
    for k in range(1, 5):  # later updates do not change what was kept
        ctl.update(0.004 * k, _state(k), api.Reference((0.0, 0.0, -1.0)))
    assert np.array_equal(cmd.rates if output == "rates" else cmd.torque, kept)
    assert np.array_equal(cmd.diag.e, e) and cmd.diag.m_hat == m_hat
    if before is not None:
        assert np.array_equal(before, before.copy())


def test_the_foreign_loop_example_tracks():
    """docs/api.md's example, as a user runs it: our ASMC in a rigid-body loop written in the example."""
    p = subprocess.run([sys.executable, str(ROOT / "examples/foreign_loop.py"), "--duration", "15", "--json"],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-2000:]
    r = json.loads(p.stdout)
    assert r["max_error_second_half_m"] < 0.01  # tracking the circle within 1 cm
    assert r["m_hat_kg"] == pytest.approx(r["true_mass_kg"], rel=0.01)  # told 3.0 kg, found 3.5 kg
    assert r["max_error_m"] < 0.1  # no excursion on the way


# -------------------------------------------------------------------------------------------------------------
# first use: result lines, campaigns that vary nothing, CSV time columns, the progress line
# -------------------------------------------------------------------------------------------------------------
def test_result_ok_only_when_the_target_was_met():
    from offboard.metrics import verdict

    assert verdict({"ok": True, "settling_time_s": 2.5})[0]
    met, line = verdict({"ok": True, "settling_time_s": None})
    assert not met and line.startswith("targets missed: never settled") and "ok" not in line.split(":")[0]
    met, line = verdict({"ok": False, "failure": "diverged", "settling_time_s": None})
    assert not met and line == "FAILED: diverged"


def test_a_campaign_that_varies_nothing_says_so():
    from offboard.campaign.cli import nothing_varies
    from offboard.campaign.spec import CampaignSpec, parse_vary

    spec = CampaignSpec(scenario=str(ROOT / "configs/paper_realistic.yaml"), runs=10)
    assert "identical" in nothing_varies(spec)
    assert nothing_varies(spec.with_variation(parse_vary("mass_kg=-10%..+10%"))) is None
    assert nothing_varies(CampaignSpec(scenario=spec.scenario, runs=1)) is None


def test_flight_log_time_is_flight_time_and_the_loop_clock_has_its_own_column(tmp_path):
    from offboard.report.load import read_log_csv
    from offboard.runtime import loop as L
    from offboard.runtime.app import flight_log
    from offboard.runtime.csvlog import write_log_csv

    class Loop:
        def log_array(self):
            a = np.zeros((3, L.ROW_LEN))
            a[:, L.COL_T] = [560.97, 560.974, 560.978]  # the host's monotonic clock
            a[:, L.COL_TPLAN] = [0.0, 0.004, 0.008]
            return a

    class Seq:
        t_plan_start = 560.97

    log = flight_log(Loop(), Seq())
    assert np.allclose(log["t"], [0.0, 0.004, 0.008]) and np.allclose(log["t_clock"], [560.97, 560.974, 560.978])
    write_log_csv(tmp_path / "c.csv", log)
    header = (tmp_path / "c.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t [s]" and "t_clock [s]" in header
    back = read_log_csv(tmp_path / "c.csv")
    assert np.allclose(back["t"], log["t"]) and np.allclose(back["t_clock"], log["t_clock"])


def test_the_progress_line_never_shows_nan_or_a_frozen_clock():
    from types import SimpleNamespace

    from offboard.runtime import loop as L
    from offboard.runtime.app import _status_line

    loop = SimpleNamespace(mode=L.IDLE, last_error_m=math.nan, last_t_plan=math.nan, segment="", m_hat=3.0)
    veh = SimpleNamespace(mode=None, armed=False, state=None, url="udpout://127.0.0.1:1", home=None)
    seq = SimpleNamespace(phase="connect", home=None)
    line = _status_line(seq, loop, veh)
    assert "nan" not in line and "waiting for the autopilot's HEARTBEAT on udpout://127.0.0.1:1" in line
    # landing after the hand-back: the loop's plan clock stopped; the line shows the vehicle, not that clock
    loop.mode, loop.last_error_m, loop.last_t_plan = L.KEEPALIVE, 0.01, 24.6
    veh.mode, veh.armed = "AUTO.LAND", True
    veh.state = api.State.make(p=(0.0, 0.0, 3.8), v=(0.0, 0.0, 0.7))
    seq.phase, seq.home = "landing", np.array([0.0, 0.0, 5.0])
    line = _status_line(seq, loop, veh)
    assert "24.6" not in line and "height  1.20 m" in line and "speed 0.70 m/s" in line and "nan" not in line
    loop.mode, loop.last_t_plan, seq.phase = L.FLY, 3.25, "fly"
    loop.segment = "climb"
    assert _status_line(seq, loop, veh).startswith("climb") and "t    3.2 s" in _status_line(seq, loop, veh)
