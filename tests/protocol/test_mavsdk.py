"""MAVSDK 4.1.0 (pinned in pyproject's test extra) flies the mock on PX4 SITL's default ports: discovery on
udpin://127.0.0.1:14540, telemetry, arming, offboard with attitude-rate setpoints, and the vehicle doing what
it was told; stopping offboard puts PX4 in Hold."""

from __future__ import annotations

import asyncio
import math
import time

import pytest

pytestmark = pytest.mark.fixed_ports  # PX4 SITL's API port 14540, which a real PX4 of the session also uses

mavsdk = pytest.importorskip("mavsdk")
if mavsdk.__version__ != "4.1.0":  # the API and wire behaviour these tests rely on
    pytest.fail(f"tests need mavsdk 4.1.0 (pyproject test extra), found {mavsdk.__version__}")

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import AttitudeRate, OffboardAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync  # noqa: E402

from _mock_helpers import autopilot_factory, state_vector  # noqa: E402
from sitl_mock.server import MockServer, ServerConfig  # noqa: E402


async def _first(gen, timeout=5.0, cond=lambda v: True):
    """The first value of a MAVSDK subscription meeting cond, within timeout seconds."""
    async def take():
        async for v in gen:
            if cond(v):
                return v
    try:
        return await asyncio.wait_for(take(), timeout)
    finally:
        await gen.aclose()


async def _sample(gen, seconds, fn):
    """fn(value) for every update during `seconds`."""
    out = []

    async def take():
        async for v in gen:
            out.append(fn(v))
    try:
        await asyncio.wait_for(take(), seconds)
    except asyncio.TimeoutError:
        pass
    finally:
        await gen.aclose()
    return out


async def _fly(hover: float) -> dict:
    r = {}
    config = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
    async with Mavsdk(config) as m:
        await m.add_any_connection("udpin://127.0.0.1:14540")
        t0 = time.monotonic()
        system = await m.first_autopilot(timeout_s=10.0)
        assert system is not None, "MAVSDK found no autopilot on udpin://127.0.0.1:14540"
        r["discovery_s"] = time.monotonic() - t0
        tel, act, off = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        r["armed0"] = await _first(tel.subscribe_armed())
        r["mode0"] = await _first(tel.subscribe_flight_mode())
        pv = await _first(tel.subscribe_position_velocity_ned())
        q = await _first(tel.subscribe_attitude_quaternion())
        r["down0"] = pv.position.down_m
        r["q0"] = (q.w, q.x, q.y, q.z)
        await act.arm()
        r["armed1"] = await _first(tel.subscribe_armed(), cond=bool)
        # a setpoint before start (MAVSDK checks it); PX4 v1.15 needs no more than that one recent setpoint
        await off.set_attitude_rate(AttitudeRate(0.0, 0.0, 0.0, hover + 0.12))
        await asyncio.sleep(1.2)
        await off.start()
        r["mode_offboard"] = await _first(tel.subscribe_flight_mode(), cond=lambda v: v == FlightMode.OFFBOARD)
        await asyncio.sleep(2.0)  # climbing
        pv = await _first(tel.subscribe_position_velocity_ned())
        r["down_climb"] = pv.position.down_m
        r["vdown_climb"] = pv.velocity.down_m_s
        await off.set_attitude_rate(AttitudeRate(30.0, 0.0, 0.0, hover))
        await asyncio.sleep(0.3)  # the rate loop settles
        r["roll_rates"] = await _sample(tel.subscribe_attitude_angular_velocity_body(), 0.3, lambda v: v.roll_rad_s)
        await off.set_attitude_rate(AttitudeRate(-30.0, 0.0, 0.0, hover))
        await asyncio.sleep(0.6)
        await off.set_attitude_rate(AttitudeRate(0.0, 0.0, 0.0, hover))
        await asyncio.sleep(0.2)
        await off.stop()
        r["mode_after"] = await _first(tel.subscribe_flight_mode(), cond=lambda v: v != FlightMode.OFFBOARD)
        r["active_after"] = await off.is_active()
    return r


def test_mavsdk_discovers_arms_and_flies_offboard_attitude_rates():
    cfg = ServerConfig(autopilot_factory=autopilot_factory(), status_interval_s=0)
    with MockServer(cfg) as srv:
        hover = srv.call(srv.vehicle.hover_throttle)
        r = asyncio.run(asyncio.wait_for(_fly(hover), 60.0))
        x = srv.call(lambda: state_vector(srv))
    assert r["discovery_s"] < 5.0
    assert r["armed0"] is False and r["armed1"] is True
    assert r["mode0"] == FlightMode.HOLD  # PX4 SITL without RC boots in Hold
    assert math.isfinite(r["down0"]) and abs(r["q0"][0] - 1.0) < 1e-3  # on the ground, level
    assert r["mode_offboard"] == FlightMode.OFFBOARD
    # thrust above hover: it climbs
    assert r["down_climb"] < r["down0"] - 1.0 and r["vdown_climb"] < -0.5, r
    # roll at the commanded 30 deg/s (the PX4 rate loop tracks it within ~15 %)
    rates = r["roll_rates"][len(r["roll_rates"]) // 3:]
    assert len(rates) >= 5
    mean = sum(rates) / len(rates)
    assert abs(mean - math.radians(30.0)) < 0.15 * math.radians(30.0), rates
    # offboard stopped: PX4 Hold
    assert r["mode_after"] == FlightMode.HOLD and r["active_after"] is False
    assert all(math.isfinite(v) for v in x)
