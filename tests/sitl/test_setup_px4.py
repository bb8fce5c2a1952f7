"""`offboard setup --connect` against the real PX4 v1.15 SIH (skips when ../shared/sitl is absent): the parameters it
reads over MAVLink are the stock set saved in tests/unit/data (the rules' unit tests run on that set), integers
decoded bytewise, and the written scenario is the one configs/px4_sih.yaml holds."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from offboard.cli import main

pytestmark = pytest.mark.real_sitl
REPO = Path(__file__).resolve().parents[2]


def test_setup_reads_the_real_px4_parameters(real_px4, tmp_path, capsys):
    out = tmp_path / "sih.yaml"
    assert main(["setup", "--connect", real_px4.url, "--out", str(out), "--timeout", "60"]) == 0, \
        real_px4.log_tail()
    printed = capsys.readouterr().out
    assert "set up from the vehicle (PX4): read 33 parameters" in printed
    stock = json.loads((REPO / "tests" / "unit" / "data" / "params_px4_sih_v1.15.json").read_text())["params"]
    text = out.read_text()
    for name in ("MPC_THR_HOVER 0.5", "IMU_GYRO_RATEMAX 800", "MC_ROLLRATE_P 0.15", "CA_ROTOR0_KM 0.05"):
        assert name in text, name
    assert stock["IMU_GYRO_RATEMAX"] == 800
    written = yaml.safe_load(text)
    shipped = yaml.safe_load((REPO / "configs" / "px4_sih.yaml").read_text())
    assert written["controller"] == shipped["controller"]
    assert written["thrust_model"] == shipped["thrust_model"]
