"""A broken scenario or vehicle file fails with the file and the field, and nothing flies."""

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from offboard.config import ConfigError
from offboard.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]


def write_variant(tmp_path, mutate, base="paper_realistic.yaml"):
    data = yaml.safe_load((ROOT / "configs" / base).read_text())
    data["vehicle"] = str(ROOT / "configs" / data["vehicle"])
    mutate(data)
    p = tmp_path / "broken.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d["controller"]["gains"]["asmc"].update(k_s=-1), "controller.gains.asmc.k_s"),
    (lambda d: d["controller"]["gains"]["asmc"].update(kS=3), "controller.gains.asmc.kS"),
    (lambda d: d["controller"].update(output="torques"), "controller.output"),
    (lambda d: d["controller"]["bounds"].update(mass_kg=[3.2, 5.0]), "controller.bounds.mass_kg"),
    (lambda d: d["controller"]["nominal"].pop("mass_kg"), "controller.nominal.mass_kg"),
    (lambda d: d["initial_state"].update(attitude_xyzw=[0, 0, 0, 2]), "initial_state.attitude_xyzw"),
    (lambda d: d["initial_state"].update(position_m=[0, 0]), "initial_state.position_m"),
    (lambda d: d.pop("thrust_model"), "thrust_model"),
    (lambda d: d["mission"]["trajectory"].update(type="spiral"), "mission.trajectory.type"),
    (lambda d: d["sim"].update(duration_s="long"), "sim.duration_s"),
    (lambda d: d.update(extra_section=1), "extra_section"),
])
def test_broken_scenario_names_the_field(tmp_path, mutate, field):
    p = write_variant(tmp_path, mutate)
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert str(p) in str(exc.value) and field in str(exc.value), str(exc.value)


def test_broken_vehicle_file_names_the_field(tmp_path):
    v = yaml.safe_load((ROOT / "configs/vehicles/paper_airframe.yaml").read_text())
    v["motors"]["max_thrust_n"] = 0
    vp = tmp_path / "veh.yaml"
    vp.write_text(yaml.safe_dump(v))
    p = write_variant(tmp_path, lambda d: d.update(vehicle=str(vp)))
    with pytest.raises(ConfigError, match=r"veh.yaml: motors.max_thrust_n: must be > 0"):
        load_scenario(p)


def test_yaml_syntax_error_gives_the_line(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: x\ncontroller: [unclosed\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: line \d+"):
        load_scenario(p)


def test_cli_reports_config_error_and_exits_2(tmp_path):
    p = write_variant(tmp_path, lambda d: d["controller"]["gains"]["asmc"].update(k_s=-1))
    out = subprocess.run([sys.executable, "-m", "offboard.cli", "sim", "--config", str(p)], capture_output=True,
                         text=True)
    assert out.returncode == 2
    assert "controller.gains.asmc.k_s" in out.stderr and "Traceback" not in out.stderr
    out = subprocess.run([sys.executable, "-m", "offboard.cli", "sim", "--config", str(tmp_path / "none.yaml")],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "cannot read" in out.stderr
