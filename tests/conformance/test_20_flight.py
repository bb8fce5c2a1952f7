"""Flights: take-off and land commands, then one offboard (PX4) / GUIDED (ArduCopter) flight through every
setpoint type a client sends (position, velocity and its descent limit, acceleration, attitude, body rates),
ending with the setpoint-loss failsafe and a landing.

One flight per autopilot carries all setpoint types (each take-off and landing costs ~15 s of the 4-minute
budget per real autopilot); each phase records what it measured and the test fails listing every phase that
did not hold, so one run shows all differences.  Tolerances hold on the real autopilots on a loaded 2-core
machine and are far tighter than the differences they guard (a limit ignored, a wrong sign, a 2x rate)."""

from __future__ import annotations

import math
import time

import pytest
from pymavlink.dialects.v20 import common as mav


def _streams(t):
    for msg_id, hz in ((mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 30), (mav.MAVLINK_MSG_ID_ATTITUDE, 50),
                       (mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 5)):
        t.link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)


def _samples(t, msg_type, m0):
    return t.link.messages(msg_type, m0, cond=t.link.from_vehicle)


def test_takeoff_and_land_commands(vehicle):
    """NAV_TAKEOFF climbs to the asked height (PX4: MIS_TAKEOFF_ALT 2.5 m for a NaN altitude, ArduCopter:
    param7 m in GUIDED) and holds; NAV_LAND / LAND lands and the autopilot disarms by itself."""
    t = vehicle
    _streams(t)
    t.mark_ground()
    if t.ardupilot:
        assert t.set_mode("offboard").result == mav.MAV_RESULT_ACCEPTED
        assert t.wait_mode(4, 3.0)
    assert t.arm().result == mav.MAV_RESULT_ACCEPTED
    want = 2.5 if t.px4 else 3.0
    ack = t.takeoff(want) if t.ardupilot else t.link.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"),
                                                              float("nan"), float("nan"), float("nan"))
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack
    assert t.wait_height(lambda h: h > want - 0.3, 15.0) is not None, "did not climb to the take-off height"
    time.sleep(2.0)
    h = t.height()
    assert abs(h - want) < 0.5, f"holds {h:.2f} m after take-off to {want} m"
    if t.px4:
        assert t.custom_mode() in (t.mode_value("hold"), (4 << 16) | (2 << 24)), hex(t.custom_mode())
    else:
        assert t.custom_mode() == 4, "stays GUIDED"
    assert t.land_and_disarm(40.0), "did not land and disarm within 40 s"
    if t.px4:  # PX4 returns to the last mode that allows arming once disarmed (Commander UserModeIntention)
        assert t.wait_mode(t.mode_value("hold"), 3.0), f"after the landing: {hex(t.custom_mode())}"
    # on the ground by the autopilot's own landing detector (the real EKF's z after a landing is metres off the
    # z it had before the take-off: real PX4 0.55 m in one run, test_30 has -0.25 and +1.46 m)
    assert t.landed_state() == mav.MAV_LANDED_STATE_ON_GROUND, t.landed_state()


def _phase(results, name, ok, detail):
    results.append((name, bool(ok), detail))


def _ensure_airborne(t, results, height):
    link = t.link
    z0 = t.notes.get("ground_z", 0.0)
    lp = t.local()
    hold = (lp.x, lp.y, z0 - height)
    if t.px4:
        link.stream(lambda: link.local_sp(link.POS_MASK, pos=hold), 20.0)
        time.sleep(0.2)
        ack = t.set_mode("offboard")
        _phase(results, "offboard entry 0.2 s into a position stream", ack and ack.result == 0,
               None if ack is None else ack.result)
        if not (ack and ack.result == 0):  # go on, to see the rest of the flight
            time.sleep(1.2)
            t.set_mode("offboard")
        assert t.wait_mode(t.mode_value("offboard"), 2.0), "PX4 did not show OFFBOARD"
        m0 = link.mark()
        ack = t.arm()
        assert ack is not None and ack.result == 0, f"arming in OFFBOARD: {ack}; {link.statustexts(m0)}"
        # PX4 climbs to the position setpoint from the ground
        assert t.wait_height(lambda h: h > height - 0.4, 15.0) is not None, "offboard position climb failed"
    else:
        assert t.set_mode("offboard").result == 0 and t.wait_mode(4, 3.0)
        assert t.arm().result == 0
        ack = t.takeoff(height)
        assert ack is not None and ack.result == 0, f"NAV_TAKEOFF in GUIDED: {ack}"
        assert t.wait_height(lambda h: h > height - 0.4, 15.0) is not None, "GUIDED take-off failed"
    time.sleep(2.0)
    return hold


def test_setpoint_types_and_limits(vehicle):
    t = vehicle
    link = t.link
    _streams(t)
    results: list = []
    t.mark_ground()
    z0 = t.notes["ground_z"]
    try:
        hold = _ensure_airborne(t, results, 4.0)
        link.stream(lambda: link.local_sp(link.POS_MASK, pos=hold), 20.0)
        # converges onto the setpoint: within 0.6 m inside 6 s (real PX4 SIH was 0.73 m off 2 s after its
        # take-off in one run of three, still settling; a frame or sign error is metres off for good)
        t0 = time.monotonic()
        near = link.wait("LOCAL_POSITION_NED", 6.0, cond=lambda m: link.from_vehicle(m)
                         and math.dist((m.x, m.y, m.z), hold) < 0.6)
        time.sleep(max(0.0, 2.0 - (time.monotonic() - t0)))  # held for 2 s at least, as before
        lp = t.local()
        err = math.dist((lp.x, lp.y, lp.z), hold)
        _phase(results, "position hold", near is not None,
               f"within 0.6 m after {time.monotonic() - t0:.1f} s" if near is not None
               else f"{err:.2f} m from the setpoint after 6 s")

        # velocity: 1 m/s north for 3 s, judged over the last second (real PX4 SIH read a mean of 0.70 m/s over
        # 1.5-2.5 s in one loaded CI run: its velocity controller's acceleration and jerk limits, and EKF2's
        # velocity error of 0.1-0.2 m/s, docs/mock.md)
        link.stream(lambda: link.local_sp(link.VEL_MASK, vel=(1.0, 0.0, 0.0)), 20.0)
        time.sleep(2.0)
        m0 = link.mark()
        time.sleep(1.0)
        vx = [m.vx for m in _samples(t, "LOCAL_POSITION_NED", m0)]
        _phase(results, "velocity 1 m/s north", vx and abs(sum(vx) / len(vx) - 1.0) < 0.3,
               f"mean vx {sum(vx) / max(1, len(vx)):.2f} m/s")

        # descent faster than the autopilot allows: clamped to its limit
        if t.px4:
            limit = link.param_value(link.param("MPC_Z_VEL_MAX_DN"))
        else:
            limit = link.param_value(link.param("WPNAV_SPEED_DN")) / 100.0
        m0 = link.mark()
        link.stream(lambda: link.local_sp(link.VEL_MASK, vel=(0.0, 0.0, 3.0 * limit)), 20.0)
        time.sleep(1.2)
        link.stream(lambda: link.local_sp(link.VEL_MASK, vel=(0.0, 0.0, 0.0)), 20.0)
        vz = [m.vz for m in _samples(t, "LOCAL_POSITION_NED", m0)]
        _phase(results, f"descent limited to {limit:g} m/s", vz and 0.5 * limit < max(vz) < 1.25 * limit + 0.2,
               f"max descent {max(vz, default=float('nan')):.2f} m/s for a {3 * limit:g} m/s setpoint")
        time.sleep(1.5)
        h = z0 - t.local().z
        _phase(results, "still airborne after the descent", h > 1.0, f"{h:.2f} m")

        # back up and hold
        lp = t.local()
        hold = (lp.x, lp.y, z0 - 4.0)
        link.stream(lambda: link.local_sp(link.POS_MASK, pos=hold), 20.0)
        t.wait_height(lambda h: h > 3.6, 10.0)
        time.sleep(1.5)

        # acceleration: 1 m/s^2 east for 1.5 s
        v_before = t.local().vy
        link.stream(lambda: link.local_sp(link.ACC_MASK, acc=(0.0, 1.0, 0.0)), 20.0)
        time.sleep(1.5)
        dvy = t.local().vy - v_before
        link.stream(lambda: link.local_sp(link.POS_MASK, pos=(t.local().x, t.local().y, z0 - 4.0)), 20.0)
        # (real PX4 SIH gained 0.56 m/s: its linear drag, 1 N/(m/s) on 1 kg, eats half; ArduCopter more)
        _phase(results, "acceleration 1 m/s^2 east", 0.3 < dvy < 2.5, f"vy gained {dvy:.2f} m/s in 1.5 s")
        lp = t.local()
        hold = (lp.x, lp.y, z0 - 4.0)
        link.stream(lambda: link.local_sp(link.POS_MASK, pos=hold), 20.0)
        time.sleep(3.0)

        # attitude: roll 10 deg at hover thrust (ArduCopter GUID_OPTIONS 0: thrust 0.5 = hold altitude)
        hover = link.param_value(link.param("MPC_THR_HOVER")) if t.px4 else 0.5
        link.stream(lambda: link.attitude_sp(roll=math.radians(10.0), thrust=hover), 20.0)
        time.sleep(0.8)
        m0 = link.mark()
        time.sleep(0.4)
        rolls = [math.degrees(m.roll) for m in _samples(t, "ATTITUDE", m0)] or [float("nan")]
        roll = sum(rolls) / len(rolls)
        _phase(results, "attitude roll 10 deg", abs(roll - 10.0) < 4.0, f"roll {roll:.1f} deg")
        link.stream(lambda: link.attitude_sp(thrust=hover), 20.0)
        time.sleep(1.0)

        # body rates: yaw 0.5 rad/s
        link.stream(lambda: link.rates_sp(yaw=0.5, thrust=hover), 20.0)
        time.sleep(1.5)
        m0 = link.mark()
        time.sleep(1.0)
        yr = [m.yawspeed for m in _samples(t, "ATTITUDE", m0)]
        _phase(results, "body yaw rate 0.5 rad/s", yr and abs(sum(yr) / len(yr) - 0.5) < 0.15,
               f"mean yaw rate {sum(yr) / max(1, len(yr)):.2f} rad/s")
        link.stream(lambda: link.rates_sp(thrust=hover), 20.0)
        time.sleep(0.5)
        if t.ardupilot:  # zero rates keep the tilt on ArduCopter; level before the loss test
            link.stream(lambda: link.attitude_sp(thrust=0.5), 20.0)
            time.sleep(1.0)

        # setpoint loss
        h_before = z0 - t.local().z
        m0 = link.mark()
        link.stop_stream()
        t_stop = time.monotonic()
        if t.px4:
            loss_t = link.param_value(link.param("COM_OF_LOSS_T"))
            hb = link.wait("HEARTBEAT", loss_t + 3.0, since=m0, cond=lambda m: link.from_vehicle(m)
                           and int(m.custom_mode) != t.mode_value("offboard"))
            dt = time.monotonic() - t_stop
            _phase(results, "offboard loss leaves OFFBOARD after COM_OF_LOSS_T", hb is not None and
                   loss_t - 0.3 < dt < loss_t + 2.5, f"after {dt:.2f} s -> {hex(hb.custom_mode) if hb else None}")
            t.notes["px4_loss_mode"] = hex(hb.custom_mode) if hb else None
            texts = link.statustexts(m0)
            t.notes["px4_loss_text"] = texts
        else:
            loss_t = link.param_value(link.param("GUID_TIMEOUT"))
            time.sleep(loss_t + 1.5)
            att = link.wait("ATTITUDE", 1.0, cond=link.from_vehicle)
            _phase(results, "GUID_TIMEOUT: stays GUIDED", t.custom_mode() == 4, t.custom_mode())
            _phase(results, "GUID_TIMEOUT: level", abs(math.degrees(att.roll)) < 3 and
                   abs(math.degrees(att.pitch)) < 3, f"roll {math.degrees(att.roll):.1f}")
        time.sleep(1.0)
        h_after = z0 - t.local().z
        _phase(results, "setpoint loss: still flying", t.armed() and h_after > 1.0,
               f"{h_before:.2f} m -> {h_after:.2f} m, armed {t.armed()}")
        ok = t.land_and_disarm(40.0)
        _phase(results, "land and auto-disarm", ok, "")
    finally:
        t.link.stop_stream()
        t.notes["flight"] = results
    for n, ok, d in results:  # shown with pytest -rP: the figures of this flight
        print(f"{t.name}: {'ok  ' if ok else 'FAIL'} {n}: {d}")
    bad = [f"{n}: {d}" for n, ok, d in results if not ok]
    assert not bad, f"{t.name}: " + "; ".join(bad) + f"  (all: {results})"


def test_arming_statustext_on_refusal(target, request):
    """A refused arm says why: arming in PX4 OFFBOARD without setpoints / ArduCopter LAND mode."""
    if target.px4:  # (before the vehicle fixture: its ready-to-arm wait is up to 15 s on real PX4)
        pytest.skip("covered by the boot-phase refusal; PX4 will not enter OFFBOARD without a signal")
    t = request.getfixturevalue("vehicle")
    m0 = t.link.mark()
    assert t.set_mode("land").result == mav.MAV_RESULT_ACCEPTED
    assert t.wait_mode(9, 3.0)
    ack = t.arm()
    assert ack is not None and ack.result == mav.MAV_RESULT_FAILED
    t.link.wait("STATUSTEXT", 1.0, since=m0)
    assert any("mode" in s.lower() for s in t.link.statustexts(m0)), t.link.statustexts(m0)
    t.set_mode("stabilize")
