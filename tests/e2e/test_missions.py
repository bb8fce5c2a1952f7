"""Mission files flown end to end: QGroundControl .plan (mixed frames), QGC WPL 110 and a MAVSDK-style CSV in
`offboard sim`, a .plan ending in NAV_LAND flown by `offboard fly` over loopback to a landing on the spot the
plan names, and broken files refused before anything flies (exit 2, the item/line and field named)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from offboard.cli import main
from offboard.mission import load_mission
from offboard.runtime.app import FlyOptions, fly
from offboard.scenario import load_scenario
from offboard.sim import mission_home, mission_plan, simulate, with_mission

ROOT = Path(__file__).resolve().parents[2]
PAPER = str(ROOT / "configs/paper_realistic.yaml")
UNIT_DATA = ROOT / "tests/unit/data/missions"
SURVEY = Path(__file__).parent / "data" / "short_survey.plan"

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name", ["mixed_frames.plan", "mixed_frames.waypoints", "helix_offboard.csv"])
def test_mission_files_fly_in_sim_through_every_point(name):
    path = UNIT_DATA / name
    sc = with_mission(load_scenario(PAPER), path)
    mf = sc.mission_file
    res = simulate(sc)
    m = res.metrics
    assert m["ok"], m["failure"]
    assert m["max_error_after_settle_m"] is not None and m["max_error_after_settle_m"] < 0.05
    p = res.log["p"]
    if mf.frame == "home":
        home = mission_home(sc)
        traj, _ = mf.flown()
        # every waypoint up to the landing descent is passed within 5 cm
        pts = traj.traj.positions if hasattr(traj, "traj") else traj.positions
        n_flown = len(pts) - 1 if mf.end else len(pts)
        for k in range(n_flown):
            d = np.min(np.linalg.norm(p - (home + pts[k]), axis=1))
            assert d < 0.05, f"waypoint {k} missed by {d:.3f} m"
        # the vehicle ends at rest where the final descent starts (the autopilot lands it)
        np.testing.assert_allclose(p[-1], home + pts[n_flown - 1], atol=0.05)
    else:  # CSV: local frame; a run-up reaches the first sample at its speed, then every sample is flown
        plan = mission_plan(sc)
        seg = plan.segment("mission")
        assert plan.segment("run-up") is not None
        np.testing.assert_allclose(plan.sample(seg.start - 1e-9).v, [0.0, 1.5, -0.1], atol=1e-6)
        samples = np.loadtxt(path, delimiter=",", skiprows=1)
        for row in samples:
            k = int(round((seg.start + row[0]) / sc.setup.dt))
            assert np.linalg.norm(p[k] - row[1:4]) < 0.05, row
    assert np.max(np.linalg.norm(res.log["v"], axis=1)) <= sc.mission_limits[0] * 1.05 or mf.frame == "local"


def test_sim_cli_reports_skipped_items_and_flies(capsys):
    rc = main(["sim", "--config", PAPER, "--mission", str(UNIT_DATA / "mixed_frames.plan"), "--json"])
    out = capsys.readouterr()
    assert rc == 0
    m = json.loads(out.out)
    assert m["ok"] and m["sim_time_s"] > 60.0  # the plan's length, not the scenario's 20 s
    assert "item 4 (MAV_CMD 206) not flown" in out.err
    assert "item 9 (MAV_CMD 16) not flown: after NAV_RETURN_TO_LAUNCH" in out.err


def _broken_plan(tmp_path, mutate) -> Path:
    doc = json.loads(SURVEY.read_text())
    mutate(doc["mission"]["items"])
    p = tmp_path / "broken.plan"
    p.write_text(json.dumps(doc, indent=1))
    return p


BROKEN = {
    "latitude is text": (lambda items: items[2]["params"].__setitem__(4, "north"),
                         "mission.items[2]: params[4]", "expected a number"),
    "unknown frame": (lambda items: items[5].__setitem__("frame", 10), "mission.items[5]", "unsupported MAV_FRAME 10"),
    "negative hold": (lambda items: items[2]["params"].__setitem__(0, -1), "mission.items[2]", "param1 (hold time)"),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
@pytest.mark.parametrize("command", ["sim", "fly"])
def test_broken_plan_is_refused_before_anything_flies(tmp_path, capsys, case, command):
    mutate, where, what = BROKEN[case]
    path = _broken_plan(tmp_path, mutate)
    run_dir = tmp_path / "run"
    args = ["--config", PAPER, "--mission", str(path)]
    if command == "fly":
        args += ["--lockstep", "--run-dir", str(run_dir), "-q"]
    rc = main([command, *args])
    err = capsys.readouterr().err
    assert rc == 2
    assert str(path) in err and where in err and what in err, err
    assert not run_dir.exists()  # nothing started: no mock, no run folder


def test_broken_wpl_and_csv_are_refused_naming_the_line(tmp_path, capsys):
    wpl = tmp_path / "bad.waypoints"
    wpl.write_text((UNIT_DATA / "mixed_frames.waypoints").read_text().replace("47.0005\t8.0\t15", "47.0005\t8.0\tx"))
    assert main(["sim", "--config", PAPER, "--mission", str(wpl)]) == 2
    err = capsys.readouterr().err
    assert "line 5" in err and "z/alt" in err, err  # header, home, items 1-2, then item 3
    csv = tmp_path / "bad.csv"
    lines = (UNIT_DATA / "helix_offboard.csv").read_text().splitlines()
    lines[3] = lines[3].replace(",", ",,", 1)
    csv.write_text("\n".join(lines) + "\n")
    assert main(["sim", "--config", PAPER, "--mission", str(csv)]) == 2
    err = capsys.readouterr().err
    assert "line 4" in err, err


def test_plan_ending_in_nav_land_is_flown_then_landed_by_the_autopilot_on_the_spot(tmp_path):
    mf = load_mission(SURVEY)
    assert mf.end == "land" and [s.command for s in mf.skipped] == [206]
    res = fly(FlyOptions(config=PAPER, mission=str(SURVEY), lockstep=True, run_dir=str(tmp_path / "run"),
                         plots=False, progress=False))
    m, f = res.metrics, res.metrics["fly"]
    assert m["ok"], (m["failure"], f["events"])
    assert f["handed_back_to"] == "AUTO.LAND" and f["final_armed"] is False
    assert [s["segment"] for s in f["plan"]][-2:] == ["mission", "hover"]  # no return: the plan lands there
    assert m["max_error_after_settle_m"] < 0.05
    events = (tmp_path / "run" / "events.log").read_text()
    assert "item 3 (MAV_CMD 206) not flown" in events and "ends with NAV_LAND" in events
    srv = res.mock.server
    assert srv.vehicle.on_ground and not srv.vehicle.crashed
    home = np.array(f["plan"] and res.loop.home)
    land_spot = home + mf.trajectory.positions[-1]
    p_end = srv.vehicle.plant.state_vector[0:3]
    assert np.linalg.norm(p_end[:2] - land_spot[:2]) < 0.3, (p_end, land_spot)


def test_our_yaml_waypoints_are_flown_with_their_holds_speeds_and_yaw():
    path = ROOT / "configs/missions/square_waypoints.yaml"
    sc = with_mission(load_scenario(PAPER), path)
    res = simulate(sc)
    assert res.metrics["ok"] and res.metrics["max_error_after_settle_m"] < 0.05
    home = mission_home(sc)
    p, v, t = res.log["p"], res.log["v"], res.log["t"]
    from offboard.math.rotations import quat_to_euler

    yaw = np.array([quat_to_euler(q)[2] for q in res.log["q"]])
    corners = [([4, 0, -3], 90, 2.0), ([4, 4, -3], 180, 2.0), ([0, 4, -3], -90, 2.0)]
    for pos, yaw_deg, hold in corners:
        near = np.linalg.norm(p - (home + np.array(pos, float)), axis=1) < 0.05
        assert near.any(), f"corner {pos} missed"
        # at rest there for about the hold time, pointing the yaw asked for
        dwell = t[near][-1] - t[near][0]
        assert dwell >= hold - 0.1, (pos, dwell)
        k = np.flatnonzero(near)[len(np.flatnonzero(near)) // 2]
        assert abs(np.angle(np.exp(1j * (yaw[k] - np.radians(yaw_deg))))) < np.radians(3), (pos, np.degrees(yaw[k]))
    speed = np.linalg.norm(v[:, :2], axis=1)
    rel = p - home
    leg1 = (np.abs(rel[:, 1]) < 0.1) & (rel[:, 0] > 0.5) & (rel[:, 0] < 3.5)
    leg2 = (np.abs(rel[:, 0] - 4) < 0.1) & (rel[:, 1] > 0.5) & (rel[:, 1] < 3.5)
    assert speed[leg1].max() == pytest.approx(1.5, abs=0.1)  # the default leg speed
    assert speed[leg2].max() > speed[leg1].max() + 0.3  # its own, faster speed_m_s ...
    acc = np.linalg.norm(np.gradient(v, t, axis=0), axis=1)
    assert acc.max() < 2.0 * 1.15  # ... as fast as max_acc_m_s2 lets a 4 m leg go
