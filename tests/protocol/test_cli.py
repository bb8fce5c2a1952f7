"""The sitl-mock command line: a bounded run that writes a readable tlog, and bad flags."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from _mock_helpers import mavutil


def _cli() -> list[str]:
    script = Path(sys.executable).parent / "sitl-mock"
    return [str(script)] if script.is_file() else [sys.executable, "-m", "sitl_mock"]


def test_duration_run_exits_0_and_writes_a_readable_tlog(tmp_path):
    log = tmp_path / "x.tlog"
    # instance 7: PX4's port layout without colliding with a SITL (or another mock) on the default ports
    out = subprocess.run([*_cli(), "--duration", "2", "--log", str(log), "--instance", "7", "--speed", "2"],
                         capture_output=True, text=True, timeout=90, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    err = out.stderr
    assert "listening on udp 127.0.0.1:14587" in err and "listening on udp 127.0.0.1:18577" in err
    assert "stopped at t=2.000 s" in err
    conn = mavutil.mavlink_connection(str(log), dialect="common")
    types = {}
    while (m := conn.recv_match()) is not None:
        assert m.get_type() != "BAD_DATA"
        types[m.get_type()] = types.get(m.get_type(), 0) + 1
        assert m.get_srcSystem() == 8  # instance 7 -> sysid 8
    conn.close()
    assert types.get("HEARTBEAT", 0) >= 4  # 1 Hz on two links for 2 s of vehicle time
    assert types.get("ATTITUDE_QUATERNION", 0) > 50


@pytest.mark.parametrize("args, flag", [
    (["--loss-down", "1.5"], "--loss-down"),
    (["--speed", "0"], "--speed"),
    (["--outage", "12"], "--outage"),
    (["--outage", "12:0"], "--outage"),
    (["--motor-loss", "1:7:0.5"], "--motor-loss"),
    (["--link", "tcp://1.2.3.4:5"], "--link"),
    (["--param", "COM_OF_LOSS_T=fast"], "--param"),
    (["--home", "95,0,0"], "--home"),
    (["--config", "no/such/vehicle.yaml"], "--config"),
    (["--param", "NO_SUCH_PARAM=1", "--duration", "0"], "--param NO_SUCH_PARAM"),
])
def test_bad_flag_values_exit_2_naming_the_flag(args, flag):
    out = subprocess.run([*_cli(), *args], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, (out.returncode, out.stderr)
    assert flag in out.stderr, out.stderr
    assert "Traceback" not in out.stderr
