"""`offboard report`: the CSV round trip, the run-folder reader, the meta from a scenario, and the report itself
(PNG files + one self-contained HTML page) for a short real simulation and a synthetic flight log."""

from __future__ import annotations

import base64
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from offboard.cli import main
from offboard.config import ConfigError
from offboard.report import load_run, meta_from_scenario, read_log_csv, write_report
from offboard.report.load import default_out_dir
from offboard.runtime.csvlog import write_log_csv
from offboard.scenario import load_scenario
from offboard.sim import simulate

CONFIG = "configs/paper_realistic.yaml"


@pytest.fixture(scope="module")
def sim_run():
    sc = load_scenario(CONFIG).with_overrides(duration_s=3)
    res = simulate(sc)
    return sc, res.log, res.metrics


@pytest.fixture(scope="module")
def fly_log(sim_run):
    """A log shaped like `offboard fly`'s (offboard/runtime/app.py flight_log) plus the replay's logged
    commands, with a saturation episode."""
    _, log, _ = sim_run
    n = len(log["t"])
    rng = np.random.default_rng(0)
    out = {k: v.copy() for k, v in log.items() if k != "torque_nm"}
    out["t"] = log["t"] + 12.5
    out["plan"] = np.ones(n)
    out["t_plan"] = log["t"].copy()
    out["segment"] = (log["t"] > 1.0).astype(float)
    out["u_thrust"] = log["thrust_n"] / 100.0
    out["state_age"] = rng.exponential(2e-4, n)
    out["latency"] = out["state_age"] + rng.exponential(1e-4, n)
    out["rates_logged"] = np.clip(log["rates_cmd"], -1.0, 1.0)
    out["thrust_logged_n"] = log["thrust_n"] + 0.5
    out["flags"][n // 3: n // 2, 2] = 1.0
    out["ref_used"] = rng.normal(size=(n, 18))  # other widths: columns name_0 .. name_17
    return out


def _html_checks(html_path, pngs):
    page = open(html_path, encoding="utf-8").read()
    for p in pngs:
        uri = "data:image/png;base64," + base64.b64encode(open(p, "rb").read()).decode("ascii")
        assert uri in page, f"{p} not embedded"
    assert not re.search(r"(src|href)\s*=\s*['\"]?(https?:|//)", page)
    assert "http://" not in page and "https://" not in page
    assert "<script" not in page
    return page


def test_csv_round_trip(tmp_path, sim_run, fly_log):
    for name, log in (("sim", sim_run[1]), ("fly", fly_log)):
        path = tmp_path / f"{name}.csv"
        write_log_csv(path, log)
        back = read_log_csv(path)
        assert list(back) == list(log)
        for k, v in log.items():
            assert back[k].shape == v.shape, k
            np.testing.assert_allclose(back[k], v, rtol=1e-8, atol=1e-12, err_msg=k)


def test_meta_from_scenario(sim_run):
    sc, _, metrics = sim_run
    meta = meta_from_scenario(sc, metrics, "sim")
    assert "paper_realistic" in meta["title"] and "simulation" in meta["title"]
    assert meta["bounds"] == {"mass_kg": [2.0, 5.0], "inertia_kg_m2": [0.02, 0.08]}
    assert meta["limits"]["thrust_n"] == [3.0, 92.0]
    assert meta["limits"]["rate_max_rad_s"] == [7.0, 7.0, 3.0]
    assert meta["limits"]["tilt_max_deg"] == pytest.approx(65.0)
    assert meta["limits"]["torque_max_nm"] is None  # not configured (the YAML default 1e9)
    assert meta["truth"] == {"mass_kg": 3.5, "inertia_kg_m2": [0.045, 0.045, 0.045]}
    assert meta["nominal"]["mass_kg"] == 3.0
    json.dumps(meta)  # JSON-safe (no inf)
    # a real flight knows no truth unless its metrics say so
    real = dict(metrics, true_mass_kg=None, true_inertia_kg_m2=None)
    assert "truth" not in meta_from_scenario(sc, real, "fly")


def test_sim_report(tmp_path, sim_run):
    sc, log, metrics = sim_run
    paths = write_report(log, meta_from_scenario(sc, metrics, "sim"), tmp_path / "rep")
    names = sorted(p.rsplit("/", 1)[-1] for p in paths["pngs"])
    assert names == sorted(["path.png", "error.png", "sliding.png", "estimates.png", "force_estimates.png",
                            "thrust_tilt.png", "rates_torques.png"])
    for p in paths["pngs"]:
        assert open(p, "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    page = _html_checks(paths["html"], paths["pngs"])
    assert "not applicable: in-process simulation" in page
    assert "settling time" in page and "3.5" in page  # metrics table and truth


def test_fly_report_with_timing_and_logged_commands(tmp_path, fly_log):
    meta = {"title": "synthetic flight", "kind": "fly",
            "segments": [{"segment": "climb", "start_s": 0.0}, {"segment": "mission", "start_s": 1.0}],
            "limits": {"thrust_n": [3.0, 92.0], "rate_max_rad_s": [7.0, 7.0, 3.0], "tilt_max_deg": 65.0,
                       "torque_max_nm": None},
            "bounds": {"mass_kg": [2.0, 5.0], "inertia_kg_m2": [0.02, 0.08]},
            "metrics": {"ok": True, "settling_time_s": 0.5, "fly": {"loop": {"rate_hz": 250.0},
                                                                   "events": ["t=0.0 connect"]}}}
    paths = write_report(fly_log, meta, tmp_path)
    assert any(p.endswith("timing.png") for p in paths["pngs"])
    page = _html_checks(paths["html"], paths["pngs"])
    assert "sent in the logged flight" in page  # the replay's commands are drawn
    assert "Torques: not in this log" in page


def test_log_without_timing_still_reports(tmp_path, fly_log):
    log = {k: v for k, v in fly_log.items() if k not in ("state_age", "latency", "q_d", "w")}
    paths = write_report(log, {"title": "no timing", "kind": "fly"}, tmp_path)
    page = _html_checks(paths["html"], paths["pngs"])
    assert not any(p.endswith("timing.png") for p in paths["pngs"])
    assert "not in this log: state_age, latency" in page
    assert "Computed from the log" in page  # no metrics given: computed
    assert "No bounds, limits or truth known" in page


def test_run_folder_and_cli(tmp_path, sim_run, fly_log, capsys):
    sc, _, _ = sim_run
    run = tmp_path / "run"
    run.mkdir()
    write_log_csv(run / "controller.csv", fly_log)
    from offboard.report.meta import setup_meta

    metrics = {"ok": True, "scenario": "paper_realistic", "mission": "first_flight", "controller": "asmc",
               "output": "rates", "true_mass_kg": 3.5, "true_inertia_kg_m2": [0.045] * 3,
               "setup": setup_meta(sc.setup),
               "fly": {"plan": [{"segment": "climb", "start_s": 0.0, "duration_s": 1.0},
                                {"segment": "mission", "start_s": 1.0, "duration_s": 2.0}]}}
    (run / "metrics.json").write_text(json.dumps(metrics))
    log, meta = load_run(run)
    assert meta["kind"] == "fly" and "first_flight" in meta["title"]
    assert meta["bounds"]["mass_kg"] == [2.0, 5.0] and meta["truth"]["mass_kg"] == 3.5
    assert [s["segment"] for s in meta["segments"]] == ["climb", "mission"]
    assert default_out_dir(run) == run / "report"
    assert main(["report", str(run)]) == 0
    out = capsys.readouterr().out.split()
    assert str(run / "report" / "report.html") in out and (run / "report" / "timing.png").is_file()


def test_missing_and_bad_inputs(tmp_path, capsys):
    missing = tmp_path / "nope"
    with pytest.raises(ConfigError, match="nope"):
        load_run(missing)
    assert main(["report", str(missing)]) == 2
    err = capsys.readouterr().err
    assert str(missing) in err and "no such file" in err
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(ConfigError, match="bad.csv.*not a flight log"):
        load_run(bad)
    empty_run = tmp_path / "emptyrun"
    empty_run.mkdir()
    with pytest.raises(ConfigError, match="controller.csv"):
        load_run(empty_run)


def test_import_is_light():
    code = "import sys, offboard.cli, offboard.report; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
