"""Mission file loaders (offboard.mission): .plan, WPL 110, MAVSDK-style CSV, and their error messages."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from offboard.config import ConfigError
from offboard.mission import (MissionFile, SampledTrajectory, detect_format, format_wpl, load_mission,
                              parse_plan)
from offboard.trajectory.base import wrap_angle
from offboard.trajectory.waypoints import WaypointPath

DATA = Path(__file__).parent / "data" / "missions"
PLAN = DATA / "mixed_frames.plan"
WPL = DATA / "mixed_frames.waypoints"
CSV = DATA / "helix_offboard.csv"

# Hand-computed (WGS-84 radii of curvature at 47 deg: R_M = 6 369 624 m, R_N cos(lat) = 4 357 681 m):
# 0.0005 deg of latitude = 55.585 m north, 0.0007 deg of longitude = 53.239 m east.
N1, E2 = 55.585, 53.239
EXPECTED = [  # (point NED [m], yaw [deg], hold [s]) -- home-relative
    ((0.0, 0.0, -10.0), 0.0, 0.0),      # takeoff to 10 m above home (GLOBAL_RELATIVE_ALT, lat/lon NaN)
    ((N1, 0.0, -15.0), 90.0, 2.0),      # GLOBAL_RELATIVE_ALT 15 m, hold 2 s, yaw 90
    ((N1, E2, -20.0), 90.0, 0.0),       # GLOBAL: 420 m AMSL with home at 400 m; yaw NaN keeps 90
    ((10.0, -5.0, -12.0), 180.0, 1.0),  # LOCAL_NED
    ((0.0, 0.0, -12.0), 180.0, 3.0),    # LOITER_TIME 3 s (GLOBAL_RELATIVE_ALT_INT)
    ((0.0, 0.0, 0.0), 180.0, 0.0),      # RTL: down to home height above home
]
LEG_SPEED = 1.5  # DO_CHANGE_SPEED before the first waypoint leg


def _check_points(m: MissionFile):
    tr = m.trajectory
    assert isinstance(tr, WaypointPath) and m.frame == "home"
    assert tr.positions.shape == (len(EXPECTED), 3)
    for k, (p, yaw, hold) in enumerate(EXPECTED):
        np.testing.assert_allclose(tr.positions[k], p, atol=2e-3, err_msg=f"waypoint {k}")
        t_arr, t_dep = tr.arrival_times[k], tr.departure_times[k]
        assert t_dep - t_arr == pytest.approx(hold)
        for t in (t_arr, 0.5 * (t_arr + t_dep), t_dep):
            r = tr.sample(t)
            np.testing.assert_allclose(r.p, tr.positions[k], atol=1e-9)
            assert np.linalg.norm(r.v) < 1e-9 and np.linalg.norm(r.a) < 1e-9  # at rest
            assert wrap_angle(r.yaw - math.radians(yaw)) == pytest.approx(0.0, abs=1e-9)
    return tr


def test_plan_mixed_frames_give_hand_computed_points_at_rest_with_holds_and_yaw():
    m = load_mission(PLAN, max_speed_m_s=3.0, max_acc_m_s2=2.0)
    tr = _check_points(m)
    assert m.home == (47.0, 8.0, 400.0) and m.name == "mixed_frames"
    # DO_CHANGE_SPEED: every leg after it peaks at 1.5 m/s (not the 3 m/s default), and reaches it on the
    # long first leg
    t = np.linspace(0.0, tr.duration, 20001)
    speeds = np.array([np.linalg.norm(tr.sample(x).v) for x in t])
    acc = np.array([np.linalg.norm(tr.sample(x).a) for x in t])
    assert speeds.max() <= LEG_SPEED + 1e-9 and speeds.max() > LEG_SPEED - 1e-3
    assert acc.max() <= 2.0 + 1e-9


def test_unsupported_items_are_reported_by_index():
    m = load_mission(PLAN)
    got = {(s.index, s.command) for s in m.skipped}
    assert got == {(4, 206), (6, None), (9, 16)}
    assert "survey" in next(s.reason for s in m.skipped if s.index == 6)
    assert "RETURN_TO_LAUNCH" in next(s.reason for s in m.skipped if s.index == 9)


def test_change_speed_above_max_is_clamped_with_a_warning(tmp_path):
    doc = json.loads(PLAN.read_text())
    doc["mission"]["items"][1]["params"][1] = 9.0
    f = tmp_path / "fast.plan"
    f.write_text(json.dumps(doc))
    m = load_mission(f, max_speed_m_s=2.5)
    assert any("clamped" in w and "items[1]" in w for w in m.warnings)
    assert max(np.linalg.norm(m.trajectory.sample(x).v) for x in np.linspace(0, 80, 801)) <= 2.5 + 1e-9


def test_wpl_file_is_the_same_mission_and_round_trips(tmp_path):
    plan, wpl = load_mission(PLAN), load_mission(WPL)
    _check_points(wpl)
    assert {(s.index, s.command) for s in wpl.skipped} == {(5, 206), (9, 16)}  # WPL numbers home as 0
    np.testing.assert_allclose(wpl.trajectory.arrival_times, plan.trajectory.arrival_times, atol=1e-9)
    # .plan -> WPL text -> load: same path
    home, items, _ = parse_plan(PLAN.read_text(), str(PLAN))
    f = tmp_path / "rt.txt"
    f.write_text(format_wpl(home, items))
    assert detect_format(f.read_text()) == "wpl"
    rt = load_mission(f)
    np.testing.assert_allclose(rt.trajectory.positions, plan.trajectory.positions, atol=1e-9)
    np.testing.assert_allclose(rt.trajectory.yaws, plan.trajectory.yaws, atol=1e-12)
    for t in np.linspace(0, plan.trajectory.duration, 97):
        np.testing.assert_allclose(rt.trajectory.sample(t).d, plan.trajectory.sample(t).d, atol=1e-9)


def _csv_rows():
    lines = CSV.read_text().splitlines()
    head = lines[0].split(",")
    return head, np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])


def test_csv_trajectory_reproduces_its_samples():
    m = load_mission(CSV)
    tr = m.trajectory
    assert isinstance(tr, SampledTrajectory) and m.frame == "local"
    head, a = _csv_rows()
    assert head[:11] == ["t", "px", "py", "pz", "vx", "vy", "vz", "ax", "ay", "az", "yaw"]
    assert tr.duration == pytest.approx(a[-1, 0])
    prev = None
    for row in a[:-1]:
        r = tr.sample(row[0])
        np.testing.assert_allclose(r.p, row[1:4], atol=1e-12)
        np.testing.assert_allclose(r.v, row[4:7], atol=1e-12)
        np.testing.assert_allclose(r.a, row[7:10], atol=1e-12)
        assert wrap_angle(r.yaw - math.radians(row[10])) == pytest.approx(0.0, abs=1e-12)
        if prev is not None:
            assert abs(r.yaw - prev) < 0.5  # unwrapped: no 2 pi jump where the file wraps at +-180
        prev = r.yaw
    # between samples it stays close to the helix it was sampled from (r = 3, w = 0.5 rad/s)
    for t in np.linspace(0.1, 9.9, 50):
        np.testing.assert_allclose(tr.sample(t).p, [3 * math.cos(0.5 * t), 3 * math.sin(0.5 * t), -2 - 0.1 * t],
                                   atol=1e-5)


@pytest.mark.parametrize("t", [0.37, 2.61, 5.13, 8.88])
def test_csv_derivatives_match_finite_differences(t):
    tr = load_mission(CSV).trajectory
    h = 1e-4
    lo, mid, hi = tr.sample(t - h), tr.sample(t), tr.sample(t + h)
    for k in range(1, 5):  # v, a, j, s against central differences of p, v, a, j
        fd = (hi.d[k - 1] - lo.d[k - 1]) / (2 * h)
        np.testing.assert_allclose(mid.d[k], fd, atol=1e-5 * max(1.0, np.abs(fd).max()), err_msg=f"order {k}")
    assert mid.yaw_rate == pytest.approx((hi.yaw - lo.yaw) / (2 * h), abs=1e-6)
    assert mid.yaw_acc == pytest.approx((hi.yaw_rate - lo.yaw_rate) / (2 * h), abs=1e-5)
    assert abs(mid.yaw_rate - 0.5) < 0.01  # the file's yaw turns at the helix rate


# -- broken files ------------------------------------------------------------------------------------------
def _plan_with(tmp_path, mutate):
    doc = json.loads(PLAN.read_text())
    mutate(doc)
    f = tmp_path / "broken.plan"
    f.write_text(json.dumps(doc, indent=2))
    return f


def _raises(path, *parts):
    with pytest.raises(ConfigError) as ei:
        load_mission(path)
    msg = str(ei.value)
    assert str(path) in msg, msg
    for p in parts:
        assert p in msg, msg
    return msg


def test_bad_json_names_the_line(tmp_path):
    text = PLAN.read_text().replace('"command": 178,', '"command": 178,,')
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if "178,," in ln)
    f = tmp_path / "bad.plan"
    f.write_text(text)
    _raises(f, f"line {line}", "invalid JSON")


def test_plan_missing_field_and_unknown_frame_name_the_item(tmp_path):
    f = _plan_with(tmp_path, lambda d: d["mission"]["items"][2].pop("params"))
    _raises(f, "mission.items[2]", "params", "missing")
    f = _plan_with(tmp_path, lambda d: d["mission"]["items"][3].pop("command"))
    _raises(f, "mission.items[3]", "command", "missing")
    f = _plan_with(tmp_path, lambda d: d["mission"]["items"][5].update(frame=10))
    _raises(f, "mission.items[5]", "frame", "10")
    f = _plan_with(tmp_path, lambda d: d["mission"]["items"][2]["params"].__setitem__(4, None))
    _raises(f, "mission.items[2]", "param5")
    f = _plan_with(tmp_path, lambda d: d["mission"].pop("plannedHomePosition"))
    _raises(f, "mission.items[0]", "frame", "home")


def test_wpl_broken_lines_are_named(tmp_path):
    lines = WPL.read_text().splitlines()
    for k, (col, val), expect in [(4, (2, "99"), ("line 5 (item 3)", "frame", "99")),
                                  (3, (5, "abc"), ("line 4", "param2")),
                                  (6, (0, "7"), ("line 7", "index"))]:
        bad = list(lines)
        cols = bad[k].split("\t")
        cols[col] = val
        bad[k] = "\t".join(cols)
        f = tmp_path / "bad.waypoints"
        f.write_text("\n".join(bad) + "\n")
        _raises(f, *expect)
    f = tmp_path / "short.waypoints"
    f.write_text("\n".join(lines[:3] + ["3\t0\t3\t16\t0\t0"]) + "\n")
    _raises(f, "line 4", "columns")


def _csv_with(tmp_path, edit):
    lines = CSV.read_text().splitlines()
    edit(lines)
    f = tmp_path / "bad.csv"
    f.write_text("\n".join(lines) + "\n")
    return f


def _set(lines, k, col, val):
    cols = lines[k].split(",")
    cols[col] = val
    lines[k] = ",".join(cols)


def test_csv_errors_name_the_line_and_column(tmp_path):
    _raises(_csv_with(tmp_path, lambda ls: _set(ls, 6, 0, "0.5")), "line 7", "t:", "increase")
    _raises(_csv_with(tmp_path, lambda ls: _set(ls, 9, 5, "nan")), "line 10", "vy", "finite")
    _raises(_csv_with(tmp_path, lambda ls: _set(ls, 0, 10, "heading")), "line 1", "header", "heading")
    _raises(_csv_with(tmp_path, lambda ls: ls.__setitem__(0, ls[0].replace("az,", "") + ",q")), "line 1",
            "header")
    def drop_yaw(ls):  # keep the mode column, drop yaw
        ls[:] = [",".join(ln.split(",")[:10] + ln.split(",")[11:]) for ln in ls]

    _raises(_csv_with(tmp_path, drop_yaw), "line 1", "missing column", "yaw")
    _raises(_csv_with(tmp_path, lambda ls: ls.__setitem__(3, ls[3] + ",1")), "line 4", "fields")
