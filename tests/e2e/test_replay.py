"""``offboard replay``: open-loop replay of our own flights and of logs written by other tools, and --refly.

One lockstep flight on the bundled mock (the first-flight circle) serves every test. While it flies, a
pymavlink client on a second, GCS-mode link of the mock records its own .tlog the way MAVProxy writes one
(per received message: its 8-byte big-endian wall-clock time in microseconds, then the raw frame) after asking for 50 Hz
ATTITUDE_QUATERNION and LOCAL_POSITION_NED with SET_MESSAGE_INTERVAL -- a log this project did not write, with
another vehicle time base, no SET_ATTITUDE_TARGET and no reference in it.
"""

from __future__ import annotations

import json
import socket
import struct
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from offboard.cli import main
from offboard.config import ConfigError
from offboard.replay import replay
from offboard.replay.refly import refly
from offboard.runtime.app import FlyOptions, fly

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "paper_realistic.yaml"
MISSION = ROOT / "configs" / "missions" / "first_flight.yaml"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class TlogRecorder(threading.Thread):
    """A GCS on udpin:127.0.0.1:PORT recording everything it receives into a tlog, as MAVProxy does."""

    def __init__(self, port: int, path: Path):
        super().__init__(daemon=True)
        from pymavlink import mavutil

        self.mav = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190,
                                              dialect="common")
        self.file = open(path, "wb")
        self.stop = threading.Event()
        self.requested = False
        self.received = 0

    def run(self) -> None:
        from pymavlink import mavutil

        mav = mavutil.mavlink
        while not self.stop.is_set():
            m = self.mav.recv_match(blocking=True, timeout=0.2)
            if m is None:
                continue
            self.received += 1
            self.file.write(struct.pack(">Q", int(time.time() * 1e6)) + m.get_msgbuf())
            if not self.requested and m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
                for msg_id in (mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED):
                    self.mav.mav.command_long_send(m.get_srcSystem(), 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                   msg_id, 20000, 0, 0, 0, 0, 0)
                self.requested = True
        self.file.close()
        self.mav.close()


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """(run folder of `offboard fly`, foreign tlog path)."""
    tmp = tmp_path_factory.mktemp("replay")
    port = free_udp_port()
    foreign = tmp / "gcs_recorded.tlog"
    rec = TlogRecorder(port, foreign)
    rec.start()
    try:
        res = fly(FlyOptions(config=str(CONFIG), mission=str(MISSION), lockstep=True, run_dir=str(tmp / "run"),
                             plots=False, progress=False,
                             mock_kw={"links": [f"udpout://127.0.0.1:{port}?mode=normal"]}),
                  out=open(tmp / "fly.out", "w"))
    finally:
        time.sleep(0.3)
        rec.stop.set()
        rec.join(5.0)
    assert res.ok, res.metrics.get("failure")
    assert rec.requested and rec.received > 1000
    return res.run_dir, foreign


def test_own_flight_is_reproduced_to_numerical_tolerance(flight):
    run_dir, _ = flight
    res = replay(run_dir)
    c = res.summary["compare"]
    assert c["steps_compared"] >= 0.99 * res.summary["steps"]
    assert max(c["rates_max_abs_diff_rad_s"]) < 1e-5  # float32 on the wire
    assert c["thrust_max_abs_diff_n"] < 1e-4
    assert "ODOMETRY" in res.summary["streams_used"]["state"]
    assert res.summary["streams_used"]["commands"].startswith("SET_ATTITUDE_TARGET")
    from offboard.report.load import read_log_csv

    flown = read_log_csv(run_dir / "controller.csv")
    assert np.max(np.abs(res.log["m_hat"] - flown["m_hat"])) < 1e-6  # the estimates evolve as in flight
    assert np.max(np.abs(res.log["I_hat"] - flown["I_hat"])) < 1e-8


def test_a_changed_gain_changes_the_commands(flight, tmp_path):
    run_dir, _ = flight
    cfg = yaml.safe_load(CONFIG.read_text())
    cfg["vehicle"] = str(CONFIG.parent / cfg["vehicle"])
    cfg["controller"]["gains"]["asmc"]["k_s"] = 40
    other = tmp_path / "stiffer.yaml"
    other.write_text(yaml.safe_dump(cfg))
    res = replay(run_dir, config=str(other))
    c = res.summary["compare"]
    assert max(c["rates_rms_diff_rad_s"]) > 1e-3 or c["thrust_rms_diff_n"] > 1e-2
    assert c["thrust_max_abs_diff_n"] > 0.05


def test_cli_prints_side_by_side_and_json(flight, capsys):
    run_dir, _ = flight
    assert main(["replay", str(run_dir / "flight.tlog"), "--every", "5"]) == 0
    out = capsys.readouterr().out
    assert "rates logged [rad/s]" in out and "rates replay [rad/s]" in out and "m_hat" in out
    assert "commands from" in out and "SET_ATTITUDE_TARGET" in out
    assert main(["replay", str(run_dir), "--controller", "smc", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["controller"] == "smc" and s["compare"]["thrust_max_abs_diff_n"] > 0.05


def test_a_tlog_written_by_another_tool_replays_and_names_its_streams(flight, capsys):
    _, foreign = flight
    assert main(["replay", str(foreign), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    used = s["streams_used"]
    assert "ATTITUDE_QUATERNION" in used["state"] and "LOCAL_POSITION_NED" in used["state"]
    assert used["commands"].startswith("ATTITUDE_TARGET")  # no SET_ATTITUDE_TARGET on a GCS link
    assert "logged path" in used["reference"]
    assert any("no reference in the log" in n for n in s["notes"])
    assert s["rate_hz"] == pytest.approx(50.0, rel=0.1)
    assert s["streams_in_log"]["HEARTBEAT"] > 5
    # one step per attitude message, the newest position riding along (the two streams are not stamped alike)
    assert s["steps"] == pytest.approx(50.0 * s["duration_s"], rel=0.03)
    assert any("position messages merged into the next attitude" in n for n in s["notes"])
    assert np.isfinite(s["mass_estimate"])
    # the logged path is the reference: a controller that tracks it commands close to hover thrust
    assert 2.0 < s["mass_estimate"] < 5.0


def test_refly_of_our_own_flight_matches_it_point_by_point(flight, tmp_path):
    run_dir, _ = flight
    res = replay(run_dir)
    r = refly(res, run_dir=tmp_path / "refly")
    assert r["ok"] and r["points"] > 2000
    assert r["position_max_diff_m"] < 0.005  # same mock, same reference, same controller
    assert r["refly_error_rms_m"] == pytest.approx(r["logged_error_rms_m"], rel=0.1, abs=1e-3)


def test_refly_of_a_foreign_log_flies_its_path(flight, tmp_path, capsys):
    _, foreign = flight
    assert main(["replay", str(foreign), "--refly", "--refly-dir", str(tmp_path / "refly"), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)["refly"]
    assert r["ok"] and r["points"] > 500
    assert r["position_rms_diff_m"] < 0.1  # the same circle flown again
    assert (tmp_path / "refly" / "reference.csv").is_file()


def test_one_step_per_instant():
    from offboard.replay.openloop import one_per_instant

    t = np.array([0.0, 0.0, 0.02, 0.02, 0.04, 0.03, 0.06])
    np.testing.assert_array_equal(one_per_instant(t), [1, 3, 4, 6])  # the later of a pair; never back in time


def test_a_log_without_state_is_refused_naming_the_streams(tmp_path, capsys):
    from pymavlink import mavutil

    path = tmp_path / "heartbeats.tlog"
    mav = mavutil.mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    with path.open("wb") as f:
        for k in range(5):
            msg = mav.heartbeat_encode(2, 12, 0, 0, 3)
            f.write(int((1e9 + k) * 1e6).to_bytes(8, "big") + msg.pack(mav))
    with pytest.raises(ConfigError, match="LOCAL_POSITION_NED"):
        replay(path)
    assert main(["replay", str(path)]) == 2
    assert "ATTITUDE" in capsys.readouterr().err
