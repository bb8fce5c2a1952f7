"""The conformance suite's one target switch.

Every test takes the fixture ``target`` and runs once per target:

    mock-px4, mock-ardupilot      the bundled mock (sitl_mock), real time, in a thread, on a free loopback port
    real-px4, real-arducopter     the real PX4 v1.15 SIH / ArduCopter SITL of ../shared/sitl (marker real_sitl;
                                  skipped with real_sitl.skip_reason when absent); one boot per autopilot per
                                  session (tests/conftest.py's real_px4 / real_arducopter), port set
                                  $OFFBOARD_SITL_INSTANCE

Choose targets with ``-k mock``, ``-k real-px4``, ``-m "not real_sitl"``, or
``OFFBOARD_CONFORMANCE_TARGETS=mock-px4,real-px4`` (comma list; default: all four, see DEFAULT_TARGETS).

``target`` is module-scoped: a mock target (a real-time MockServer in a thread of the test process) must not
outlive its module -- two of them left running starve every later test of the GIL.  The real autopilots boot once
per session (tests/conftest.py's real_px4 / real_arducopter), so their boot wait is spent once, by the first test
that needs a vehicle ready to arm (``target.wait_ready()``), and the test modules are numbered so the ones that
need no ready vehicle come first (they run while the real EKF is still converging).  Each test leaves the vehicle disarmed on the ground
(the ``vehicle`` fixture lands and disarms it whatever happened).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _link import connect as _connect  # noqa: E402
from _target import Target  # noqa: E402

ALL_TARGETS = ("mock-px4", "mock-ardupilot", "real-px4", "real-arducopter")


#: the targets run by default: all four.  The real ones skip, with the reason, where ../shared/sitl (or
#: $OFFBOARD_SITL_DIR) is absent, as the real-autopilot tier does; .ci/run makes that skip a failure.
DEFAULT_TARGETS = ALL_TARGETS

#: where the mock still differs from the real autopilot (docs/mock.md, "Conformance"): xfail, not hidden.
#: (test name, target) -> reason; a test that starts passing is reported XPASS.
KNOWN_MOCK_DIFFERENCES: dict[tuple[str, str], str] = {}
#: the parameters a known difference is limited to ((test name, target) -> parameter values)
KNOWN_MOCK_DIFFERENCES_ONLY: dict[tuple[str, str], set] = {}
# (emptied 2026-12-24: the mock's ArduPilot personality no longer streams unasked on its SERIAL0-like link and
# answers an ODOMETRY interval request DENIED, as ArduCopter SITL does)


def pytest_collection_modifyitems(config, items):
    for item in items:
        cs = getattr(item, "callspec", None)
        if cs is None or "target" not in cs.params:
            continue
        reason = KNOWN_MOCK_DIFFERENCES.get((item.originalname, cs.params["target"]))
        only = KNOWN_MOCK_DIFFERENCES_ONLY.get((item.originalname, cs.params["target"]))
        if only is not None and cs.params.get("msg") not in only:
            reason = None  # the mock agrees on this one: a plain test, which must pass
        if reason:
            item.add_marker(pytest.mark.xfail(reason=reason, strict=False))


def _chosen() -> list[str]:
    env = os.environ.get("OFFBOARD_CONFORMANCE_TARGETS", "").strip()
    if not env:
        return list(DEFAULT_TARGETS)
    names = [n.strip() for n in env.split(",") if n.strip()]
    bad = [n for n in names if n not in ALL_TARGETS]
    if bad:
        raise pytest.UsageError(f"OFFBOARD_CONFORMANCE_TARGETS: unknown target(s) {bad}; one of {ALL_TARGETS}")
    return names


def _params():
    return [pytest.param(n, id=n, marks=[pytest.mark.real_sitl] if n.startswith("real-") else [])
            for n in _chosen()]


def _mock_target(name: str, personality: str):
    from sitl_mock.server import MockServer, ServerConfig

    cfg = ServerConfig(personality=personality, links=["udpin://127.0.0.1:0"], status_interval_s=0)
    server = MockServer(cfg).start_in_thread(timeout=180.0)  # first start compiles the numba kernels
    started = time.monotonic()
    link = _connect(f"udpout:127.0.0.1:{server.local_port(0)}")
    return Target(name, "mock", personality, link, started, server=server)


#: the session's facts about each real autopilot (booted once per session; each module opens its own link)
_REAL_SESSION: dict[str, dict] = {}


@pytest.fixture(scope="module", params=_params())
def target(request):
    name = request.param
    kind, ap = name.split("-", 1)
    if kind == "mock":
        t = _mock_target(name, "px4" if ap == "px4" else "ardupilot")
    else:
        sitl = request.getfixturevalue("real_px4" if ap == "px4" else "real_arducopter")
        sitl.used = True
        url = sitl.url.replace("://", ":")
        t = Target(name, "real", "px4" if ap == "px4" else "ardupilot", _connect(url), sitl.started_at,
                   session=_REAL_SESSION.setdefault(name, {}))
        t.notes["sitl"] = sitl
    try:
        hb = t.link.heartbeat(timeout=30.0)
        assert hb is not None, f"{name}: no autopilot HEARTBEAT within 30 s on {t.link.url}"
        yield t
    finally:
        t.remember_gps()
        t.link.close()
        if t.server is not None:
            t.server.stop()


@pytest.fixture
def vehicle(target):
    """The target, ready to arm, left disarmed on the ground after the test whatever happened."""
    target.request_streams()
    target.wait_ready()
    target.make_safe_unless_untouched()
    target.wait_armable(15.0)  # tests that arm report the refusal's STATUSTEXT if it is still not armable
    yield target
    target.make_safe()


@pytest.fixture
def on_ground(target):
    """The target booted (ready to arm once) and disarmed on the ground, for tests that read its state without
    arming (no wait_armable: real PX4 reports a health failure for up to ~15 s after a landing)."""
    target.request_streams()
    target.wait_ready()
    target.make_safe_unless_untouched()
    yield target
    target.make_safe()


@pytest.fixture
def unasked(target):
    """The target as it is, possibly still booting, with no stream requested (test_01 reads the autopilot's
    defaults after it); left disarmed after the test."""
    yield target
    target.make_safe()


@pytest.fixture
def boot(target):
    """The target as it is, possibly still booting (no ready wait), with the client's streams requested;
    left disarmed after the test."""
    target.request_streams()
    yield target
    target.make_safe()
