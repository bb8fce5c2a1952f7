"""Shared test setup: numba compiles on first call, so hypothesis must not time examples."""

from hypothesis import settings

settings.register_profile("offboard", deadline=None, max_examples=100)
settings.load_profile("offboard")


# ---- the real autopilots of ../shared/sitl (or $OFFBOARD_SITL_DIR): one boot per autopilot per session ----
# Tests that fly them use these fixtures; they skip with the reason when the binaries are absent.
# $OFFBOARD_SITL_INSTANCE shifts the port set (PX4 -i N, ArduCopter -I N) so that two checkouts can test at once.
import os  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
from real_sitl import RealSITL, skip_reason  # noqa: E402


def real_sitl_instance() -> int:
    return int(os.environ.get("OFFBOARD_SITL_INSTANCE", "0"))


def _session_sitl(kind: str):
    why = skip_reason(kind)
    if why:
        pytest.skip(why)
    sitl = RealSITL(kind, instance=real_sitl_instance()).start()
    try:
        yield sitl
    finally:
        sitl.stop()


@pytest.fixture(scope="session")
def real_px4():
    """Real PX4 v1.15 SIH, started once for the session (not yet ready to arm: ~35-40 s of EKF/GPS boot)."""
    yield from _session_sitl("px4")


@pytest.fixture(scope="session")
def real_arducopter():
    """Real ArduCopter SITL, started once for the session (GUIDED arming possible ~43 s after start)."""
    yield from _session_sitl("arducopter")


#: the xdist group (pytest -n 2 --dist loadgroup, pyproject's addopts) of every test that talks to a real
#: autopilot or binds a port a real autopilot uses: one worker runs them all, in this order, so the real
#: autopilots never meet each other or the mock on a port, and each boot serves its tests in turn.
AUTOPILOT_GROUP = "autopilots"


def pytest_collection_modifyitems(config, items):
    """Every test that talks to a real autopilot runs after all the others, in its collected order: the session's
    real PX4 / ArduCopter then never sit on ports (PX4's GCS link sends to 14550 whatever the instance) while
    the mock's port tests run, and each boot is spent once.  Tests using real_px4 / real_arducopter are marked
    real_sitl here, so ``-m "not real_sitl"`` deselects the whole tier.  Under xdist, those and the tests marked
    fixed_ports (PX4 SITL's default ports) share one worker (AUTOPILOT_GROUP); the rest run beside them."""
    real, other = [], []
    for item in items:
        fixtures = getattr(item, "fixturenames", ())
        if "real_px4" in fixtures or "real_arducopter" in fixtures:
            item.add_marker(pytest.mark.real_sitl)
        if item.get_closest_marker("real_sitl") or item.get_closest_marker("fixed_ports"):
            item.add_marker(pytest.mark.xdist_group(AUTOPILOT_GROUP))
        (real if item.get_closest_marker("real_sitl") else other).append(item)
    items[:] = other + real


def pytest_terminal_summary(terminalreporter):
    """Print the text tests left under user_properties "summary" (the real-autopilot tier's figures side by
    side): a worker's own output never reaches the terminal under xdist, a report's properties do."""
    texts = []
    for reports in terminalreporter.stats.values():
        for rep in reports:
            if getattr(rep, "when", None) == "call":
                texts += [v for k, v in getattr(rep, "user_properties", ()) if k == "summary"]
    if texts:
        terminalreporter.section("figures")
        for text in texts:
            terminalreporter.write_line(text)
