"""The estimator output model: sample-and-hold at the estimator rate, delay, noise, boot phase and GPS jump;
and how the personalities publish it (ODOMETRY, ESTIMATOR_STATUS, EKF_STATUS_REPORT, arming refusals)."""

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "protocol"))
from _harness import Sim, ack_of  # noqa: E402

from flightdata.state import VehicleState
from sitl_mock.estimator import Estimator, EstimatorModel
from sitl_mock.rotations import quat_from_euler, quat_to_euler

QUIET = EstimatorModel(pos_noise_m=0, pos_walk_m=0, vel_noise_m_s=0, vel_walk_m_s=0, coupled_walk_m=0,
                       att_noise_rad=0, att_walk_rad=0, gyro_noise_rad_s=(0, 0, 0), boot_s=0.0)


def _moving(t):
    return VehicleState.make(t, p=(t, 0.0, 0.0), v=(1.0, 0.0, 0.0))


def _run(model, t_end, dt=0.001):
    est, out = Estimator(model), []
    for k in range(int(round(t_end / dt)) + 1):
        t = k * dt
        est.observe(t, _moving(t))
        out.append((t, *est.output(t)))
    return est, out


def test_sample_and_hold_at_the_estimator_rate():
    _, out = _run(QUIET, 0.2)
    stamps = sorted({round(ts, 6) for _, ts, _ in out})
    assert np.allclose(np.diff(stamps), 1 / 125.0)  # EKF2's 8 ms output period on the real SIH
    for t, ts, s in out:
        assert t - 1 / 125.0 - 1e-9 <= ts <= t + 1e-9
        assert s.p[0] == pytest.approx(ts, abs=1e-9)  # the state AT the sample time


def test_delay_makes_the_published_state_older():
    _, out = _run(EstimatorModel(**{**QUIET.__dict__, "delay_s": 0.02, "rate_hz": 1000.0}), 0.3)
    t, ts, s = out[-1]
    assert t - ts == pytest.approx(0.02, abs=1.1e-3)
    assert s.p[0] == pytest.approx(t - 0.02, abs=1.1e-3)


def test_noise_has_the_configured_size_and_is_seeded():
    m = EstimatorModel(boot_s=0.0, seed=4)
    _, a = _run(m, 8.0)
    _, b = _run(m, 8.0)
    err = np.array([s.p - [ts, 0, 0] for _, ts, s in a])
    assert np.array_equal(err, np.array([s.p - [ts, 0, 0] for _, ts, s in b]))  # same seed, same noise
    assert 0.005 < float(np.std(err)) < 0.08  # a few cm of wander, as measured on the SIH
    step = np.diff(err[::8], axis=0)  # one estimator sample to the next
    assert float(np.std(step)) < 0.01  # ... but only mm from sample to sample (at rest: 1-2 mm)


def _walk_series(model, seconds=400.0):
    """The published errors of a vehicle at rest, one row per estimator sample: position, velocity, and the
    (roll, pitch, yaw) of the published attitude; the vehicle rolled 0.3 rad and yawed 1 rad."""
    roll, yaw = 0.3, 1.0
    q = quat_from_euler(roll, 0.0, yaw)
    est, rows = Estimator(model), []
    for k in range(int(seconds * 125)):
        t = k / 125.0
        est.observe(t, VehicleState.make(t, q=q))
        s = est.output(t)[1]
        rows.append([*s.p, *s.v, *quat_to_euler(np.asarray(s.q, dtype=float))])
    out = np.array(rows)
    out[:, 6:9] -= [roll, 0.0, yaw]
    return out


def _sih_in_flight(**kw) -> EstimatorModel:
    """The PX4 SIH vehicle file's estimator (its in-flight fit) over the PX4 personality's defaults."""
    from flightdata.airframe import load_vehicle

    sih = load_vehicle(Path(__file__).resolve().parents[2] / "configs/vehicles/px4_sih_quadx.yaml")
    return dataclasses.replace(EstimatorModel.measured("px4", sih.estimator, boot_s=0.0), **kw)


def test_the_sih_vehicle_wanders_per_axis_and_smoothly_as_ekf2_did_in_flight():
    """The figures fitted to the real SIH in flight (module docstring): velocity wander per NED axis, the 1 s
    mean of d = dP/dt - v near those figures and little above 1 Hz; the heading wanders 0.015-0.055 rad in 1 s;
    the wander is about the world axes (a yaw walk leaves a tilted vehicle's roll and pitch alone)."""
    m = _sih_in_flight(att_noise_rad=0.0, seed=3)
    e = _walk_series(m)
    assert np.allclose(np.std(e[:, 3:6], axis=0), m.vel_walk_m_s, rtol=0.25)
    d = np.diff(e[:, 0:3], axis=0) * 125.0 - 0.5 * (e[1:, 3:6] + e[:-1, 3:6])
    mean_1s = np.array([np.convolve(d[:, i], np.ones(125) / 125, "valid") for i in range(3)]).T
    fast = d[62:62 + len(mean_1s)] - mean_1s
    slow_rms, fast_rms = np.sqrt(np.mean(mean_1s ** 2, 0)), np.sqrt(np.mean(fast ** 2, 0))
    assert np.allclose(slow_rms, [0.13, 0.27, 0.07], rtol=0.25)  # the real SIH's, per axis
    assert np.all(fast_rms[:2] < 0.08) and fast_rms[2] < 0.03  # real: 0.04-0.08 and 0.01-0.04 m/s
    heading_1s = e[125:, 8] - e[:-125, 8]
    assert 0.015 < float(np.sqrt(np.mean(heading_1s ** 2))) < 0.06  # 0.05 on this seed
    assert float(np.std(e[:, 8])) > 0.04  # a heading wander of several centiradians
    tilt_only = dataclasses.replace(m, vel_walk_m_s=0.0, pos_walk_m=0.0, att_walk_rad=(0.0, 0.0, 0.08))
    e = _walk_series(tilt_only, 60.0)
    assert float(np.std(e[:, 8])) > 0.02 and float(np.max(np.abs(e[:, 6:8]))) < 1e-9


def test_the_coupled_wander_moves_position_and_velocity_together():
    """An inertial-like error: the published velocity is the published position's derivative, so d = dP/dt - v
    does not see it, while position and velocity wander (the controller feels it as an acceleration)."""
    m = dataclasses.replace(QUIET, coupled_walk_m=(0.015, 0.015, 0.012), coupled_walk_tau_s=0.3, seed=5)
    e = _walk_series(m, 200.0)
    assert np.allclose(np.std(e[:, 0:3], axis=0), m.coupled_walk_m, rtol=0.25)
    dp = np.diff(e[:, 0:3], axis=0) * 125.0
    assert np.allclose(dp, e[1:, 3:6], atol=1e-9)  # v is exactly the sample-to-sample derivative of p
    assert float(np.std(e[:, 3:6])) > 0.02  # and it is not small: ~0.03 m/s


def test_a_scalar_wander_is_the_same_on_every_axis():
    m = EstimatorModel(vel_walk_m_s=0.1, att_walk_rad=0.02)
    assert m.vel_walk_m_s == (0.1, 0.1, 0.1) and m.att_walk_rad == (0.02, 0.02, 0.02)


def test_boot_phase_drifts_then_jumps_back_when_gps_is_fused():
    m = EstimatorModel(**{**QUIET.__dict__, "boot_s": 1.0, "boot_drift_m_s": 0.5})
    est, out = _run(m, 1.5)
    before = [s for t, ts, s in out if 0.9 < ts < 1.0]
    after = [s for t, ts, s in out if ts > 1.05]
    assert not est.valid(0.99) and est.valid(1.0)
    drift = before[-1].p - [before[-1].t, 0, 0]
    assert np.linalg.norm(drift) == pytest.approx(0.5 * before[-1].t, rel=0.05)  # dead-reckoning drift
    assert np.linalg.norm(after[-1].p - [after[-1].t, 0, 0]) < 1e-9  # the jump: back on the truth
    assert est.reset_counter == 7 and est.fused_at == pytest.approx(1.0, abs=0.01)  # PX4 SIH: 3 -> 7


def test_ideal_model_is_the_state_as_it_is():
    _, out = _run(EstimatorModel.ideal(), 0.05)
    assert all(ts == t and s.p[0] == t for t, ts, s in out)


@pytest.mark.parametrize("bad", [dict(rate_hz=0.0), dict(delay_s=-1.0), dict(pos_noise_m=float("nan")),
                                 dict(pos_walk_tau_s=0.0), dict(gyro_noise_rad_s=(0.1, -1.0, 0.0)),
                                 dict(vel_walk_m_s=(0.1, float("nan"), 0.1)), dict(att_walk_rad=(0.1, 0.1)),
                                 dict(att_walk_tau_s=0.0)])
def test_bad_model_is_refused_naming_the_field(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        Estimator(EstimatorModel(**bad))


def test_px4_refuses_arming_before_the_fusion_and_reports_it():
    sim = Sim(estimator=EstimatorModel.px4_sih(boot_s=1.0))
    sim.run(0.2)
    assert ack_of(sim.command(400, 1)).result == 1  # TEMPORARILY_REJECTED, as the real SIH
    st = sim.ap.telemetry(230, sim.t)
    assert st.flags == 228 and not sim.ap.armed
    odo = sim.ap.telemetry(331, sim.t)
    assert odo.reset_counter == 3
    sim.run(1.0)
    assert sim.ap.telemetry(230, sim.t).flags == 895
    odo = sim.ap.telemetry(331, sim.t)
    assert odo.reset_counter == 7 and abs(odo.z) < 0.1  # local frame: z ~ 0 on the ground
    assert sim.t - odo.time_usec * 1e-6 <= 1 / 125.0 + 1e-6  # the sample time, not the send time
    assert ack_of(sim.command(400, 1)).result == 0


def test_ardupilot_refuses_arming_until_the_ekf_uses_gps_with_the_real_texts():
    sim = Sim("ardupilot", estimator=EstimatorModel.px4_sih(), position_ready_s=1.0)
    sim.run(0.2)
    assert ack_of(sim.command(176, 1, 4)).result == 0  # GUIDED: accepted even before the EKF is ready
    assert sim.ap.telemetry(193, sim.t).flags == 167
    assert ack_of(sim.command(400, 1)).result == 4  # FAILED
    assert "Arm: Need Position Estimate" in sim.statustexts()
    sim.run(1.0)
    assert "EKF3 IMU0 is using GPS" in sim.statustexts()
    assert sim.ap.telemetry(193, sim.t).flags == 831
    assert ack_of(sim.command(400, 1)).result == 0 and "Arming motors" in sim.statustexts()
    assert ack_of(sim.command(22, 0, 0, 0, 0, 0, 0, 5.0)).result == 0  # NAV_TAKEOFF in GUIDED climbs
    assert sim.run(8.0, until=lambda s: s.height > 4.8)


def test_vehicle_file_carries_its_estimator_and_bad_values_name_the_field(tmp_path):
    import yaml

    from flightdata.airframe import load_vehicle
    from flightdata.config import ConfigError
    from sitl_mock.server import MockServer, ServerConfig

    root = Path(__file__).resolve().parents[2]
    sih = load_vehicle(root / "configs/vehicles/px4_sih_quadx.yaml")
    assert sih.estimator["vel_walk_m_s"] == (0.14, 0.29, 0.075) and sih.estimator["coupled_walk_m"][2] == 0.012
    data = yaml.safe_load((root / "configs/vehicles/px4_sih_quadx.yaml").read_text())
    data["estimator"] = {"vel_walk_m_s": [0.1, 0.2, 0.05], "att_walk_rad": 0.01, "delay_s": 0.01}
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump(data))
    veh = load_vehicle(good)
    srv = MockServer(ServerConfig(vehicle=veh, links=["udpin://127.0.0.1:0"], status_interval_s=0))
    m = srv.autopilot.estimator.m
    assert m.vel_walk_m_s == (0.1, 0.2, 0.05) and m.att_walk_rad == (0.01, 0.01, 0.01) and m.delay_s == 0.01
    assert m.rate_hz == 125.0 and m.pos_walk_m == EstimatorModel.px4_sih().pos_walk_m  # the rest: the default
    for key, value, why in (("pos_walk_tau_s", 0, r"estimator.pos_walk_tau_s: must be > 0"),
                            ("vel_walk_m_s", [0.1, -0.2, 0.0], r"estimator.vel_walk_m_s\[1\]: must be >= 0"),
                            ("att_walk_rad", [0.1, 0.1], r"estimator.att_walk_rad: expected a list of 3")):
        data["estimator"] = {key: value}
        bad = tmp_path / "v.yaml"
        bad.write_text(yaml.safe_dump(data))
        with pytest.raises(ConfigError, match=why):
            load_vehicle(bad)


def test_each_personality_flies_on_its_real_autopilots_measured_estimator():
    """PX4: EKF2 on SIH (125 Hz, cm-level wander); ArduPilot: ArduCopter SITL's EKF3 (every step, sub-mm;
    tools/probe_arducopter.py).  Flying the ArduPilot personality on PX4's noise excited a roll/pitch mode the
    real ArduCopter never showed (docs/mock.md)."""
    from flightdata.airframe import load_vehicle
    from sitl_mock.server import MockServer, ServerConfig

    root = Path(__file__).resolve().parents[2]
    paper = load_vehicle(root / "configs/vehicles/paper_airframe.yaml")
    assert not paper.estimator  # no vehicle override: the personality's model as it is
    models = {}
    for personality in ("px4", "ardupilot"):
        srv = MockServer(ServerConfig(vehicle=paper, personality=personality, links=["udpin://127.0.0.1:0"],
                                      status_interval_s=0))
        models[personality] = srv.autopilot.estimator.m
    assert models["px4"].rate_hz == 125.0 and models["px4"].pos_walk_m == 0.03
    ac = models["ardupilot"]
    assert ac.rate_hz is None and ac.pos_walk_m < 0.001 and max(ac.vel_walk_m_s) < 0.001 and max(ac.pos_noise_m) < 0.001
    # at rest, the 1 s mean of its position wanders by under 1 mm, as the real EKF3's did (0.2-0.7 mm)
    est, out = Estimator(dataclasses.replace(ac, boot_s=0.0)), []
    for k in range(20000):
        t = k * 0.0025
        est.observe(t, VehicleState.make(t))
        out.append(est.output(t)[1].p)
    p = np.array(out)
    mean_1s = np.array([p[i:i + 400].mean(axis=0) for i in range(0, len(p) - 400, 40)])
    assert np.all(mean_1s[:, :2].std(axis=0) < 0.001) and np.all(mean_1s[:, :2].std(axis=0) > 0.0001)
