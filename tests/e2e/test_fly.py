"""`offboard fly` end to end: the app flies the bundled mock over real loopback UDP.

Lockstep runs (deterministic, ~5x faster than real time): the paper mission with the PX4 and the ArduPilot
personality from the ground to a disarmed landing, and tracking against `offboard sim` for the same config.
Real time: the first-flight mission at 250 Hz through the CLI (tlog, CSV, plots), SIGINT mid-flight, and a 2 s
link outage.  Every wait is bounded.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from offboard.runtime.app import FlyOptions, fly
from offboard.runtime.mock import start_in_thread
from offboard.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
PAPER = str(ROOT / "configs/paper_realistic.yaml")
FIRST = str(ROOT / "configs/missions/first_flight.yaml")

pytestmark = pytest.mark.slow


def _lockstep(tmp_path, name, **kw):
    kw.setdefault("config", PAPER)
    kw.setdefault("mission", None)
    return fly(FlyOptions(lockstep=True, run_dir=str(tmp_path / name), plots=False, progress=False, **kw))


def _tlog_types(path: Path) -> dict:
    from pymavlink import mavutil

    mlog = mavutil.mavlink_connection(str(path), dialect="common")
    counts: dict = {}
    while True:
        m = mlog.recv_match()
        if m is None:
            break
        key = (m.get_type(), m.get_srcComponent())
        counts[key] = counts.get(key, 0) + 1
    return counts


PX4_AFTER_DISARM = {"AUTO.LAND": "OFFBOARD"}


def _assert_landed_disarmed(res, land_mode, mission_s=20.0):
    m = res.metrics
    f = m["fly"]
    assert m["ok"], (m["failure"], f["events"])
    assert f["outcome"] == "completed"
    # PX4 v1.15 returns to the last mode that allows arming once AUTO.LAND has disarmed (UserModeIntention):
    # the real SIH and the mock then show OFFBOARD again; ArduCopter stays in LAND
    assert f["handed_back_to"] == land_mode and f["final_mode"] == PX4_AFTER_DISARM.get(land_mode, land_mode)
    assert f["final_armed"] is False
    srv = res.mock.server
    assert not srv.autopilot.armed
    assert srv.vehicle.on_ground and not srv.vehicle.crashed
    # the whole mission flown, every state answered once (lockstep)
    assert m["sim_time_s"] == pytest.approx(mission_s, abs=0.01)
    loop = f["loop"]
    assert loop["steps"] == loop["setpoints_sent"] and srv.lockstep_timeouts == 0


@pytest.fixture(scope="module")
def sim_metrics():
    from offboard.sim import simulate

    return simulate(load_scenario(PAPER)).metrics


def test_paper_mission_px4_lockstep_from_the_ground_to_a_disarmed_landing(tmp_path):
    res = _lockstep(tmp_path, "px4")
    _assert_landed_disarmed(res, "AUTO.LAND")
    m = res.metrics
    assert m["max_error_after_settle_m"] <= 0.05
    assert abs(m["mass_estimate"] - 3.5) < 0.15  # from the nominal 3.0 kg
    ev = " | ".join(m["fly"]["events"])
    assert "mode OFFBOARD confirmed by HEARTBEAT" in ev and "armed (confirmed by HEARTBEAT)" in ev
    # the tlog holds both directions and reads back with pymavlink (what mavlogdump.py uses)
    counts = _tlog_types(res.run_dir / "flight.tlog")
    assert counts[("SET_ATTITUDE_TARGET", 191)] == m["fly"]["loop"]["setpoints_sent"]
    assert counts[("HEARTBEAT", 191)] >= 5 and counts[("ODOMETRY", 1)] > 10000
    assert counts[("COMMAND_ACK", 1)] >= 3
    header = (res.run_dir / "controller.csv").read_text().split("\n", 1)[0]
    for col in ("e_x [m]", "S_x [m/s]", "X_x [rad/s]", "m_hat [kg]", "I_hat_x [kg m^2]", "thrust_n [N]", "q_d_w",
                "rates_cmd_x [rad/s]", "omega_d_z [rad/s]", "coupling_x [rad/s]"):
        assert col in header


def _ardupilot_slow_ekf(vehicle, sysid, compid, params):
    """ArduPilot whose EKF needs 20 s of vehicle time for a position: long enough that the first arming attempt
    always precedes it, whatever the machine's speed (with the default 5 s, a slow start could arm after it)."""
    from sitl_mock.autopilot.ardupilot import ArduPilotAutopilot

    return ArduPilotAutopilot(vehicle, sysid=sysid, compid=compid, params=dict(params), position_ready_s=20.0)


def test_first_flight_ardupilot_lockstep_sets_guid_options_waits_for_the_ekf_and_lands(tmp_path):
    """The first flight, not the paper helix: the helix peaks at ~55 deg of tilt with pitch rates that must
    reverse by 6 rad/s within 0.3 s, beyond ArduCopter's default rate-target shaping (ATC_ACCEL_P_MAX 1100
    deg/s^2, which the personality applies as real ArduCopter does): on it these PX4-tuned gains end in the
    tracking failsafe at plan t = 16 s, as they would on a real ArduCopter (`offboard fly --lockstep
    --personality ardupilot --scenario-mission`)."""
    res = _lockstep(tmp_path, "ap", personality="ardupilot", mission=FIRST,
                    mock_kw={"autopilot_factory": _ardupilot_slow_ekf})
    _assert_landed_disarmed(res, "LAND", mission_s=10.0)  # first_flight.yaml: a 10 s circle
    m = res.metrics
    assert m["max_error_after_settle_m"] <= 0.05
    ev = " | ".join(m["fly"]["events"])
    assert "GUID_OPTIONS 0 -> 8" in ev
    assert "mode GUIDED confirmed by HEARTBEAT" in ev
    # the app waits for the EKF (EKF_STATUS_REPORT) before planning and arming, instead of being refused
    assert "waiting for a valid, converged estimate (0 s): EKF_STATUS_REPORT" in ev
    assert "estimate valid and converged after waiting" in ev and "arming refused" not in ev
    assert int(res.mock.server.autopilot.params["GUID_OPTIONS"]) & 8


def test_tracking_over_mavlink_matches_offboard_sim(tmp_path, sim_metrics):
    """The paper_realistic vehicle and mission, the controller from the nominal 3.0 kg / 0.039 kg m^2: the
    mock starts where the sim starts (in the air at the scenario's initial state, PX4 holding it)."""
    res = _lockstep(tmp_path, "track", mock_airborne=True)
    m = res.metrics
    assert m["ok"], m["failure"]
    fly_e = m["max_error_after_settle_m"]
    sim_e = sim_metrics["max_error_after_settle_m"]
    assert fly_e <= 0.05
    assert abs(fly_e - sim_e) <= 0.2 * sim_e, (fly_e, sim_e)
    assert abs(m["mass_estimate"] - sim_metrics["mass_estimate"]) < 0.05


def test_arducopter_without_guid_options_bit3_is_refused_with_the_reason(tmp_path):
    sc = load_scenario(PAPER)
    mock = start_in_thread(sc.vehicle, personality="ardupilot", lockstep=True)
    try:
        res = fly(FlyOptions(config=PAPER, mission=None, lockstep=True, connect=mock.url, run_dir=str(tmp_path),
                             plots=False, progress=False))
    finally:
        mock.stop()
    m = res.metrics
    assert not m["ok"] and m["fly"]["outcome"] == "refused"
    assert "GUID_OPTIONS" in m["failure"] and "--set-guid-options" in m["failure"]
    assert not mock.server.autopilot.armed


def test_first_flight_in_real_time_at_250_hz_through_the_cli(tmp_path):
    """The newcomer's command (real time, the mock in its own process): tlog, CSV and plots in the run folder."""
    run = tmp_path / "rt"
    p = subprocess.run([sys.executable, "-m", "offboard.cli", "fly", "--json", "-q", "--run-dir", str(run)],
                       capture_output=True, text=True, timeout=150, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-3000:]
    m = json.loads(p.stdout)
    f = m["fly"]
    assert m["ok"] and f["handed_back_to"] == "AUTO.LAND" and f["final_mode"] == "OFFBOARD" and f["final_armed"] is False
    lp = f["loop"]
    assert lp["mode"] == "real time, state-triggered" and lp["rate_hz"] == 250
    # (its timing -- achieved rate, overruns, latency -- depends on the machine: tools/bench/loop.py measures it)
    assert f["startup_s"] is not None and f["startup_s"] > 0
    # (not max-after-settling: one stall of a loaded CI machine would decide it).  In real time the mock publishes
    # a PX4-SIH-like estimate (sitl_mock/estimator.py: 125 Hz, noise, cm-level position walk), which the error is
    # measured against: 0.003 m RMS with the true state, 0.038 m with the estimator model (measured) -- the claim is
    # the 5 cm band of the settling criterion
    assert m["rmse_last_half_m"] <= 0.05 and f["max_error_mission_m"] <= 0.25
    for name in ("flight.tlog", "controller.csv", "metrics.json", "tracking.png", "estimates_and_commands.png",
                 "loop_timing.png"):
        assert (run / name).is_file(), name
    dump = subprocess.run([sys.executable, str(Path(sys.executable).parent / "mavlogdump.py"), "--types",
                           "SET_ATTITUDE_TARGET", str(run / "flight.tlog")], capture_output=True, text=True,
                          timeout=60)
    assert dump.returncode == 0 and dump.stdout.count("SET_ATTITUDE_TARGET") > 1000


def _wait(pred, timeout):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        v = pred()
        if v:
            return v
        time.sleep(0.05)
    return pred()


def test_sigint_mid_flight_hands_back_to_a_px4_mode(tmp_path):
    sc = load_scenario(PAPER)
    mock = start_in_thread(sc.vehicle, personality="px4", lockstep=False)
    srv = mock.server
    proc = subprocess.Popen([sys.executable, "-m", "offboard.cli", "fly", "--connect", mock.url, "--json", "-q",
                             "--no-plots", "--run-dir", str(tmp_path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        def airborne():
            ap = srv.autopilot
            return ap.nav_state == "OFFBOARD" and ap.armed and srv.vehicle.true_state().p[2] < -1.0
        assert _wait(airborne, 60), "the app never took off"
        os.kill(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, err[-3000:]
        m = json.loads(out)
        assert m["fly"]["outcome"] == "aborted" and m["fly"]["aborted_by"] == "SIGINT"
        assert m["fly"]["handed_back_to"] == "AUTO.LAND"
        ap = srv.autopilot
        assert not (ap.armed and ap.nav_state == "OFFBOARD")  # out of OFFBOARD while it still flies
        assert _wait(lambda: not srv.autopilot.armed, 30)
        # landed and disarmed by AUTO.LAND; PX4 then returns to the last mode that allows arming (OFFBOARD)
        assert srv.autopilot.nav_state == "OFFBOARD" and not srv.vehicle.crashed and srv.vehicle.on_ground
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        mock.stop()


def test_two_second_link_outage_fails_safe_and_lands(tmp_path):
    from sitl_mock.link_faults import LinkFaultSpec, LinkFaults

    sc = load_scenario(PAPER)
    window = LinkFaultSpec(outages=((12.0, 2.0),))  # `sitl-mock --outage 12:2`: while transferring, 2.5 m up
    mock = start_in_thread(sc.vehicle, personality="px4", lockstep=True,
                           link_faults=LinkFaults(up=window, down=window))
    srv = mock.server
    try:
        res = fly(FlyOptions(config=PAPER, mission=FIRST, lockstep=True, connect=mock.url, run_dir=str(tmp_path),
                             plots=False, progress=False))
    finally:
        mock.stop()
    m = res.metrics
    f = m["fly"]
    assert srv.links[0].down.counts.outage >= 400  # 2 s of 250 Hz state (the app, without state, sends nothing)
    assert not m["ok"] and f["outcome"] == "failsafe"
    # seen as a 2 s gap in the state, and as PX4 leaving OFFBOARD (its failsafe) -- whichever came first
    kinds = {x["kind"]: x["detail"] for x in f["faults"]}
    assert f["fault"]["kind"] in ("stale", "mode") and "stale" in kinds, f["faults"]
    assert "2.0" in kinds["stale"], kinds["stale"]
    assert "FAILSAFE" in " ".join(f["events"])
    # the vehicle failed safe on its own (offboard loss) and the app then handed it to AUTO.LAND
    assert any("offboard control lost" in text for _, text in srv.autopilot.events)
    assert f["handed_back_to"] == "AUTO.LAND" and f["final_armed"] is False
    assert not srv.autopilot.armed and srv.vehicle.on_ground and not srv.vehicle.crashed


def _faulty_flight(tmp_path, predict_ms="auto", on_server=None, **server_kw):
    sc = load_scenario(PAPER)
    mock = start_in_thread(sc.vehicle, personality="px4", lockstep=True, **server_kw)
    if on_server is not None:
        on_server(mock.server)
    try:
        res = fly(FlyOptions(config=PAPER, mission=FIRST, lockstep=True, connect=mock.url, run_dir=str(tmp_path),
                             plots=False, progress=False, predict_ms=predict_ms))
    finally:
        mock.stop()
    return res, mock.server


def test_ten_percent_loss_each_way(tmp_path):
    from sitl_mock.link_faults import LinkFaultSpec, LinkFaults

    res, srv = _faulty_flight(tmp_path, link_faults=LinkFaults(up=LinkFaultSpec(loss=0.1),
                                                               down=LinkFaultSpec(loss=0.1)))
    m = res.metrics
    assert m["ok"], (m["failure"], m["fly"]["events"])
    # disarmed on the ground whichever mode it ends in: PX4 returns to OFFBOARD after the landing's disarm, unless
    # a hand-back retry, sent while the disarm's HEARTBEAT was lost, arrives after it (AUTO.LAND; one CI run)
    assert m["fly"]["handed_back_to"] == "AUTO.LAND" and m["fly"]["final_mode"] in ("OFFBOARD", "AUTO.LAND")
    assert not srv.autopilot.armed and not srv.vehicle.crashed and m["fly"]["final_armed"] is False
    faults = srv.stats()["faults"]
    assert faults["0:up"]["dropped"] > 300 and faults["0:down"]["dropped"] > 300
    assert m["rmse_last_half_m"] < 0.03 and m["fly"]["max_error_mission_m"] < 0.1


def _drop_odometry_interval(times):
    """on_server hook: the autopilot never sees the first `times` SET_MESSAGE_INTERVAL(ODOMETRY, > 0) commands
    (a lost request and its resends); returns the list of the (rate [Hz]) requests it did see."""
    from sitl_mock.autopilot.base import Outcome

    seen = []

    def hook(srv):
        handle = srv.autopilot.handle
        left = [times]

        def h(msg, now, src):
            if msg.get_type() == "COMMAND_LONG" and int(msg.command) == 511 and int(msg.param1) == 331 \
                    and msg.param2 > 0:
                if left[0] > 0:
                    left[0] -= 1
                    return Outcome()  # nothing heard: no ACK
                seen.append(1e6 / msg.param2)
            return handle(msg, now, src)
        srv.autopilot.handle = h
    return hook, seen


def test_a_lost_state_stream_request_is_noticed_by_its_rate_and_asked_again(tmp_path):
    """The request for 250 Hz ODOMETRY is lost with both resends (p ~ 0.7 % per flight at 10 % loss each way;
    it failed test_ten_percent_loss_each_way once under load): PX4's default 30 Hz stream is measured before
    take-off, the request is sent again, and the flight goes on at 250 Hz."""
    hook, seen = _drop_odometry_interval(3)
    res, _ = _faulty_flight(tmp_path, on_server=hook)
    m = res.metrics
    f = m["fly"]
    assert m["ok"], (m["failure"], f["events"])
    assert any("arrives at" in e and "asking again (1/2)" in e for e in f["events"]), f["events"]
    assert seen and seen[0] == pytest.approx(250.0)
    assert f["state_rate_hz"] > 200.0
    assert m["rmse_last_half_m"] < 0.01


def test_a_state_stream_the_autopilot_will_not_speed_up_is_refused_on_the_ground(tmp_path):
    """The autopilot never applies the ODOMETRY interval (a rate-capped link): the app measures ~30 Hz three
    times, refuses to take off, says why, and the vehicle stays disarmed on the ground."""
    hook, seen = _drop_odometry_interval(10**6)
    res, srv = _faulty_flight(tmp_path, on_server=hook)
    m = res.metrics
    f = m["fly"]
    assert not m["ok"] and f["outcome"] == "refused"
    assert "ODOMETRY" in m["failure"] and "needs at least 50 Hz" in m["failure"], m["failure"]
    assert 20.0 < f["state_rate_hz"] < 40.0  # PX4's default ODOMETRY stream on the onboard link
    assert not seen and not srv.autopilot.armed and srv.vehicle.on_ground and not srv.vehicle.crashed
    assert f["final_armed"] is False


def test_twenty_ms_latency_with_jitter_each_way_compensated_by_default(tmp_path):
    """20 +- 5 ms each way, no --predict-ms: uncompensated, these gains (attitude bandwidth 20 rad/s) ride the
    rate limit (0.19 m RMS, measured with --predict-ms 0); by default the link delay is estimated online from
    TIMESYNC round trips and the state stamps (offboard/link/delay.py) and the loop predicts by it."""
    from sitl_mock.link_faults import LinkFaultSpec, LinkFaults

    lat = LinkFaultSpec(latency_ms=20.0, jitter_ms=5.0)
    arrivals = []

    def record(srv):  # when each setpoint reaches the autopilot (vehicle time): the true delay, for the check
        handle = srv.autopilot.handle

        def h(msg, now, src):
            if msg.get_type() == "SET_ATTITUDE_TARGET":
                arrivals.append(now)
            return handle(msg, now, src)
        srv.autopilot.handle = h

    res, srv = _faulty_flight(tmp_path, predict_ms="auto", on_server=record,
                              link_faults=LinkFaults(up=lat, down=lat))
    m = res.metrics
    f = m["fly"]
    assert m["ok"], (m["failure"], f["events"])
    assert f["handed_back_to"] == "AUTO.LAND" and f["final_mode"] == "OFFBOARD" and not srv.autopilot.armed and not srv.vehicle.crashed
    assert f["predict_mode"] == "auto" and f["delay_estimate"]["ready"]
    # the horizon flown is the true state-to-actuation delay of each setpoint (median within 2 ms)
    log = res.log
    seq = log["tx_seq"].astype(int)
    ok = (seq >= 0) & (seq < len(arrivals))
    true_tau = np.asarray(arrivals)[seq[ok]] - log["t_state"][ok]
    assert 0.04 <= np.median(true_tau) <= 0.05  # 20 ms + 20 ms, the order kept, 4 ms lockstep ticks
    assert abs(np.median(log["predict"][ok]) - np.median(true_tau)) < 0.002
    assert f["predict_ms"] == pytest.approx(np.median(log["predict"]) * 1e3)
    assert m["rmse_last_half_m"] <= 0.02 and f["max_error_mission_m"] < 0.06
    assert m["saturation_fraction"]["rate"] < 0.01


# The drop, in vehicle time: lockstep flights are deterministic (the estimate's 2 s hold is counted in vehicle
# time there), and with the estimator wait and the lift-off phase this flight's plan starts at vehicle t = 5.7 s,
# its mission segment spans plan time 9.7-19.7 s (vehicle 15.4-25.4 s).  16.8 s puts the drop 1.4 s into the
# mission; the window is asserted below, so a change of the start-up that moves the mission fails here by name
# instead of testing nothing.
DROP_AT_VEHICLE_S = 16.8


def test_payload_drop_mid_mission_mass_estimate_reconverges(tmp_path):
    from sitl_mock.link_faults import PayloadDrop, VehicleFaults

    res, srv = _faulty_flight(tmp_path, vehicle_faults=VehicleFaults(events=(PayloadDrop(t_s=DROP_AT_VEHICLE_S,
                                                                                          mass_kg=2.6),)))
    m = res.metrics
    assert m["ok"], (m["failure"], m["fly"]["events"])
    log = res.log
    mission = [s for s in m["fly"]["plan"] if s["segment"] == "mission"][0]
    t_drop = DROP_AT_VEHICLE_S - res.sequence.t_plan_start  # plan time of the drop
    assert mission["start_s"] < t_drop < mission["start_s"] + mission["duration_s"] - 5.0, \
        f"the drop at plan t = {t_drop:.2f} s is not inside the mission {mission}: move DROP_AT_VEHICLE_S"
    sel = log["plan"] == res.sequence.plan_id
    tp, m_hat = log["t_plan"][sel], log["m_hat"][sel]
    err = np.linalg.norm(log["e"][sel], axis=1)
    before = m_hat[(tp > t_drop - 1.0) & (tp < t_drop)]
    assert abs(before.mean() - 3.5) < 0.1
    end = (tp > mission["start_s"] + mission["duration_s"] - 1.5) & (tp < mission["start_s"] + mission["duration_s"])
    # near hover m_hat g and d_hat_z are one number (docs/theory.md, A13-A15): that sum re-converges to the new
    # weight, and m_hat itself has taken most of the step (the d_hat_z share decays with the excitation)
    g = 9.80665
    weight_est = m_hat[end] * g + log["d_hat"][sel][end, 2]
    assert abs(weight_est.mean() - 2.6 * g) < 0.01 * 2.6 * g, weight_est.mean() / g
    assert abs(m_hat[end].mean() - 2.6) < 0.2 * 0.9  # at least 80 % of the 0.9 kg step
    assert err[end].max() < 0.03  # and the tracking recovered
    assert err[(tp > t_drop) & (tp < t_drop + 3.0)].max() < 0.5  # bounded transient


def test_mavsdk_backend_flies_a_short_mission_in_real_time(tmp_path):
    pytest.importorskip("mavsdk")
    mission = tmp_path / "hop.yaml"
    mission.write_text("name: hop\nframe: home\nduration_s: 3\ntrajectory: {type: hover, position_m: [0, 0, -2]}\n")
    p = subprocess.run([sys.executable, "-m", "offboard.cli", "fly", "--backend", "mavsdk", "--mission", str(mission),
                        "--json", "-q", "--no-plots", "--run-dir", str(tmp_path / "run")],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-3000:]
    m = json.loads(p.stdout)
    f = m["fly"]
    # MAVSDK reports armed and flight mode through separate subscriptions: the disarm can reach the app before
    # PX4's return to OFFBOARD (UserModeIntention on disarm) does
    assert f["backend"] == "mavsdk" and m["ok"] and f["handed_back_to"] == "AUTO.LAND" and f["final_armed"] is False
    assert f["final_mode"] in ("OFFBOARD", "AUTO.LAND")
    assert m["rmse_last_half_m"] < 0.05
