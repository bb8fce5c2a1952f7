"""The parameter protocol: read by name with the autopilot's types and encoding (PX4 INT32 bytewise,
ArduPilot C cast), set + echo, unknown names, the list.  Runs during the real autopilots' boot."""

from __future__ import annotations

import time

import pytest
from pymavlink.dialects.v20 import common as mav

from _link import _pid

# name -> (type, stock value) as both the real autopilot and the mock must report them
# (COM_OF_LOSS_T: the firmware default is 1.0 s; PX4 SITL v1.15 as started by its rcS reports 0.5 s)
PX4_PARAMS = {"COM_OF_LOSS_T": (mav.MAV_PARAM_TYPE_REAL32, 0.5), "COM_OBL_RC_ACT": (mav.MAV_PARAM_TYPE_INT32, 0),
              "MAV_TYPE": (mav.MAV_PARAM_TYPE_INT32, 2), "MPC_Z_VEL_MAX_DN": (mav.MAV_PARAM_TYPE_REAL32, 1.5),
              "MAV_FWDEXTSP": (mav.MAV_PARAM_TYPE_INT32, 1)}
ARDU_PARAMS = {"GUID_TIMEOUT": (mav.MAV_PARAM_TYPE_REAL32, 3.0), "GUID_OPTIONS": (None, 0),
               "WPNAV_SPEED_UP": (mav.MAV_PARAM_TYPE_REAL32, 250.0)}


def _table(t):
    return PX4_PARAMS if t.px4 else ARDU_PARAMS


def test_read_by_name(boot):
    for name, (ptype, value) in _table(boot).items():
        pv = boot.link.param(name)
        assert pv is not None, f"{name}: no PARAM_VALUE"
        if ptype is not None:
            assert pv.param_type == ptype, f"{name}: type {pv.param_type}, expected {ptype}"
        assert boot.link.param_value(pv) == pytest.approx(value, abs=1e-6), f"{name}: {boot.link.param_value(pv)}"
        # (a read by name: PX4 gives the index, ArduCopter 65535 - the index is not a client's key)
        assert pv.param_count >= 10 and (0 <= pv.param_index < pv.param_count or pv.param_index == 65535)


def test_px4_int32_is_bytewise(boot):
    """PX4 carries INT32 parameters bytewise: MAV_TYPE = 2 arrives as the float with bits 0x00000002."""
    if not boot.px4:
        pytest.skip("PX4 encoding")
    pv = boot.link.param("MAV_TYPE")
    assert pv is not None and pv.param_type == mav.MAV_PARAM_TYPE_INT32
    assert pv.param_value != 2.0 and pv.param_value < 1e-40, "a C cast would give 2.0"


def test_set_and_echo(boot):
    name, ptype, new = ("COM_OF_LOSS_T", mav.MAV_PARAM_TYPE_REAL32, 1.5) if boot.px4 else \
        ("GUID_TIMEOUT", mav.MAV_PARAM_TYPE_REAL32, 2.5)
    old = boot.link.param_value(boot.link.param(name))
    try:
        pv = boot.link.set_param(name, new, ptype)
        assert pv is not None and boot.link.param_value(pv) == pytest.approx(new)
        assert boot.link.param_value(boot.link.param(name)) == pytest.approx(new)
    finally:
        pv = boot.link.set_param(name, old, ptype)
        assert pv is not None and boot.link.param_value(pv) == pytest.approx(old)


def test_set_int_param(boot):
    """An integer parameter written in the autopilot's encoding reads back as the same integer."""
    name, new = ("COM_OBL_RC_ACT", 5) if boot.px4 else ("GUID_OPTIONS", 8)
    ptype = boot.link.param(name).param_type
    try:
        pv = boot.link.set_param(name, new, ptype)
        assert pv is not None and boot.link.param_value(pv) == new
    finally:
        pv = boot.link.set_param(name, 0, ptype)
        assert pv is not None and boot.link.param_value(pv) == 0


def test_unknown_name_gets_no_value(boot):
    m0 = boot.link.mark()
    boot.link.send(mav.MAVLink_param_request_read_message(boot.link.target_system, boot.link.target_component,
                                                          b"NO_SUCH_PARAM", -1))
    time.sleep(1.5)
    assert not boot.link.messages("PARAM_VALUE", m0, cond=lambda m: _pid(m) == "NO_SUCH_PARAM")


def test_request_list(boot):
    """PARAM_REQUEST_LIST streams PARAM_VALUEs with one param_count and distinct indices below it."""
    m0 = boot.link.mark()
    boot.link.send(mav.MAVLink_param_request_list_message(boot.link.target_system, boot.link.target_component))
    time.sleep(3.0)
    # Index 65535 (-1) is a PARAM_VALUE outside the list (MAVLink parameter protocol): PX4's _HASH_CHECK
    # pseudo-parameter, and a value an autopilot announces because it changed (real ArduCopter, in its boot
    # phase, while the list streamed: one, in the 2026-12-24 CI run)
    everything = boot.link.messages("PARAM_VALUE", m0, cond=boot.link.from_vehicle)
    pvs = [p for p in everything if p.param_index != 65535]
    announced = [p for p in everything if p.param_index == 65535]
    assert all(_pid(p) for p in announced), "a PARAM_VALUE outside the list without a name"
    assert len(pvs) >= min(100, pvs[0].param_count if pvs else 1), f"{len(pvs)} PARAM_VALUE in 3 s"
    counts = {p.param_count for p in pvs}
    assert len(counts) == 1
    n = counts.pop()
    idx = [p.param_index for p in pvs]
    assert all(0 <= i < n for i in idx), sorted({i for i in idx if not 0 <= i < n})
    assert len(set(idx)) >= 0.95 * len(idx)
    assert len({_pid(p) for p in pvs}) >= 0.95 * len(pvs)
    time.sleep(2.0)  # let the rest of the list drain before the next test
