"""Seeded link faults (no sockets): determinism, statistics, semantics of each fault; the tlog writer."""

from __future__ import annotations

import pytest

from sitl_mock.link_faults import (
    FaultChannel, LinkFaultSpec, MotorLoss, PayloadDrop, VehicleFaults, WindChange,
)
from sitl_mock.tlog import TlogWriter, read_tlog


def _run(spec, seed=1, n=5000, dt=0.004):
    ch = FaultChannel(spec, seed=seed, link=0, direction="down")
    out = []
    for i in range(n):
        for due, data in ch.process(i.to_bytes(4, "big") * 4, i * dt):
            out.append((due, int.from_bytes(data[:4], "big"), data))
    return ch, out


def test_same_seed_same_decisions_other_seed_other_decisions():
    spec = LinkFaultSpec(loss=0.1, latency_ms=20, jitter_ms=5, duplicate=0.05, reorder=0.05, corrupt=0.05)
    assert _run(spec, seed=3)[1] == _run(spec, seed=3)[1]
    assert _run(spec, seed=3)[1] != _run(spec, seed=4)[1]


def test_loss_rate_and_independence_from_other_faults():
    ch, out = _run(LinkFaultSpec(loss=0.1))
    assert 0.09 < ch.counts.dropped / ch.counts.offered < 0.11
    lost = set(range(5000)) - {i for _, i, _ in out}
    _, out2 = _run(LinkFaultSpec(loss=0.1, duplicate=0.3, jitter_ms=3, latency_ms=10))
    assert lost == set(range(5000)) - {i for _, i, _ in out2}  # the same datagrams are lost


def test_latency_jitter_keep_order_reorder_breaks_it():
    _, out = _run(LinkFaultSpec(latency_ms=30, jitter_ms=10))
    dues = [d for d, _, _ in out]
    assert dues == sorted(dues)
    delays = [d - i * 0.004 for d, i, _ in out]
    # 30 +- 10 ms, pushed up a little where keeping the order needs it
    assert 0.020 - 1e-9 <= min(delays) and max(delays) <= 0.040 + 1e-9
    assert 0.029 < sum(delays) / len(delays) < 0.034
    ch, out = _run(LinkFaultSpec(reorder=0.1))
    order = [i for _, i, _ in sorted(out, key=lambda r: r[0])]
    assert order != sorted(order) and 0.08 < ch.counts.reordered / 5000 < 0.12


def test_duplicate_and_corrupt():
    ch, out = _run(LinkFaultSpec(duplicate=0.2))
    assert len(out) == 5000 + ch.counts.duplicated and 0.18 < ch.counts.duplicated / 5000 < 0.22
    ch, out = _run(LinkFaultSpec(corrupt=1.0))
    changed = sum(1 for _, _, data in out if len(set(data[j:j + 4] for j in range(0, 16, 4))) > 1)
    assert changed == 5000 == ch.counts.corrupted  # one flipped byte makes the four copies differ


@pytest.mark.parametrize("bad", [dict(loss=1.5), dict(latency_ms=-1), dict(corrupt_bytes=0), dict(reorder=-0.1)])
def test_bad_specs_are_refused(bad):
    with pytest.raises(ValueError):
        LinkFaultSpec(**bad)


def test_vehicle_fault_validation_and_schedule():
    vf = VehicleFaults(None, (PayloadDrop(3.0, 2.0), WindChange(0.0, (1, 0, 0)), MotorLoss(1.0, 2, 0.5)))
    assert vf.initial_wind(0) is not None
    assert [t for t, _, _ in vf.scheduled()] == [1.0, 3.0]
    for bad in (PayloadDrop(1.0, 0.0), MotorLoss(1.0, 5, 0.5), MotorLoss(1.0, 1, 1.5), PayloadDrop(-1.0, 1.0)):
        with pytest.raises(ValueError):
            VehicleFaults(None, (bad,))


def test_tlog_records_round_trip(tmp_path):
    from pymavlink.dialects.v20 import common as mavlink
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [mavlink.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3).pack(mav),
              mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav, force_mavlink1=True)]
    with TlogWriter(tmp_path / "a.tlog") as w:
        w.write(frames[0], 1700000000.25)
        w.write(frames[1], 1700000000.5)
    recs = read_tlog(tmp_path / "a.tlog")
    assert [f for _, f in recs] == frames
    assert [t for t, _ in recs] == [1700000000.25, 1700000000.5]


def test_outage_window_drops_everything_and_only_inside_it():
    from sitl_mock.link_faults import FaultChannel, LinkFaultSpec

    ch = FaultChannel(LinkFaultSpec(outages=((1.0, 2.0),)), seed=0)
    got = [bool(ch.process(b"x", t)) for t in (0.5, 0.99, 1.0, 2.0, 2.999, 3.0, 4.0)]
    assert got == [True, True, False, False, False, True, True]
    assert ch.counts.outage == 3 and ch.counts.dropped == 3
    with pytest.raises(ValueError, match="outage"):
        LinkFaultSpec(outages=((1.0, 0.0),))
