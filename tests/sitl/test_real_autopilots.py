"""The real-autopilot tier (issue 10): ``offboard fly --connect`` against real, unmodified PX4 v1.15 SIH and
ArduCopter SITL (../shared/sitl or $OFFBOARD_SITL_DIR), in real time, stock parameters.

Each autopilot boots once per session (the real_px4 / real_arducopter fixtures of tests/conftest.py, which skip
with the reason when the binaries are absent); the flights go through the same ``fly()`` the CLI calls, with
what the user would type: ``--connect URL`` and nothing else (the scenario the app uses for --connect without
--config, whatever it is at the time), ``--controller px4`` / ``--controller ardupilot`` for the autopilot's own
position controller on the same plan, ``--set-guid-options`` and a QGC .plan for ArduCopter.

PX4 is flown right after its start: the app must wait for the estimate, then fly the default first flight.
The thresholds are the issue's "Must show" (see THRESHOLDS); the figures of every flight are printed side by
side with the baseline.  Budget: PX4 ~2.5 min (boot 40 s + two flights), ArduCopter ~3.5 min (boot 43 s +
three flights).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from real_sitl import skip_reason

from offboard.metrics import missed_targets, settled_at
from offboard.runtime.app import FlyOptions, fly

from _figures import FIGURES_PROPERTY, comparison_figure

ROOT = Path(__file__).resolve().parents[2]
FIRST_FLIGHT = str(ROOT / "configs/missions/first_flight.yaml")
QGC_PLAN = str(ROOT / "tests/e2e/data/short_survey.plan")

pytestmark = [pytest.mark.real_sitl, pytest.mark.slow]

#: the issue's "Must show" figures: max error after settling [m] (``settled_within_m``: |e| inside that band
#: from a time in the mission's first half to its end, offboard/metrics.py settled_within), RMS over the last
#: half [m], heading error p95 [rad], fraction of the mission with the body-rate limit active
THRESHOLDS = {
    "px4": {"settled_within_m": 0.10, "rmse_last_half_m": 0.05, "heading_error_p95_rad": 0.1,
            "rate_limit_active_fraction": 0.05},
    "ardupilot": {"settled_within_m": 0.05, "heading_error_p95_rad": 0.1,
                  "rate_limit_active_fraction": 0.05},
}
LAND = {"px4": "AUTO.LAND", "ardupilot": "LAND"}
FIGURES = ("rmse_last_half_m", "max_error_after_settle_m", "settling_time_s", "settled_0.1_m_at_s",
           "settled_0.15_m_at_s", "heading_error_p95_rad", "rate_limit_active_fraction", "mass_estimate")


def _fly(sitl, run_dir: Path, **kw) -> dict:
    """``offboard fly --connect URL [options]`` as the CLI builds it: no --config means set up from the vehicle."""
    kw.setdefault("from_vehicle", "config" not in kw)
    res = fly(FlyOptions(connect=sitl.url, mission=kw.pop("mission", FIRST_FLIGHT), run_dir=str(run_dir),
                         plots=True, progress=False, **kw))
    m = res.metrics
    m["_run_dir"] = str(run_dir)
    for b in (0.10, 0.15):  # the claims' bands, as rows of the figures table
        m[f"settled_{b:g}_m_at_s"] = settled_at(m, b)
    return m


def _clean_handback(m: dict, autopilot: str) -> None:
    f = m["fly"]
    assert m["ok"], (m["failure"], f["events"][-15:], f["statustext"][-10:])
    assert f["outcome"] == "completed" and f["fault"] is None, f["events"][-15:]
    assert f["handed_back_to"] == LAND[autopilot]
    assert f["final_armed"] is False  # landed and disarmed by the autopilot


def _mission_s(m: dict) -> float:
    return {s["segment"]: s["duration_s"] for s in m["fly"]["plan"]}["mission"]


def _within(m: dict, autopilot: str) -> list[str]:
    """The Must-show figures this flight misses (empty: all met)."""
    return missed_targets(m, THRESHOLDS[autopilot], _mission_s(m))


def _table(title: str, cols: dict) -> str:
    def fmt(v):
        return "n/a" if v is None else (f"{v:.4f}" if isinstance(v, float) else str(v))

    w = max(14, *(len(n) + 2 for n in cols))
    lines = [title, "  " + f"{'':<28}" + "".join(f"{name:>{w}}" for name in cols)]
    for k in FIGURES:
        lines.append("  " + f"{k:<28}" + "".join(f"{fmt(m.get(k)):>{w}}" for m in cols.values()))
    lines += [f"  run folder {name}: {m['_run_dir']}" for name, m in cols.items()]
    return "\n".join(lines)


def _report(request, text: str, path: Path, cols: dict, figure: tuple | None = None) -> None:
    """Show the figures side by side at the end of the run (the root conftest's terminal summary prints every
    test's FIGURES_PROPERTY, from whichever xdist worker ran it), keep them as JSON, and draw
    (title, {label: metrics}) into a PNG."""
    path.write_text(json.dumps({k: {f: m.get(f) for f in FIGURES} for k, m in cols.items()}, indent=1))
    if figure is not None:
        png = comparison_figure(figure[0], figure[1], path.with_suffix(".png"))
        text += f"\n  figure: {png}"
    request.node.user_properties.append((FIGURES_PROPERTY, text))


def test_the_real_tier_is_not_skipped_where_ci_has_the_autopilots():
    """.ci/run sets OFFBOARD_REQUIRE_REAL_SITL=1 when ../shared/sitl (or $OFFBOARD_SITL_DIR) exists."""
    if os.environ.get("OFFBOARD_REQUIRE_REAL_SITL") != "1":
        pytest.skip("OFFBOARD_REQUIRE_REAL_SITL is not set (only .ci/run requires the real tier)")
    reasons = {k: skip_reason(k) for k in ("px4", "arducopter")}
    assert not any(reasons.values()), reasons


# ---- PX4 v1.15 SIH ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def px4_flights(real_px4, tmp_path_factory):
    """Right after the autopilot's start: the default first flight (the app waits for the estimate), then PX4's
    own position controller on the same plan.  If this session's PX4 has been used already (the conformance
    suite runs first on the same boot), it is restarted: the first flight must meet an estimate that is not yet
    valid."""
    if real_px4.used:
        real_px4.restart()
    real_px4.used = True
    d = tmp_path_factory.mktemp("real_px4")
    return {"asmc": _fly(real_px4, d / "asmc"), "px4": _fly(real_px4, d / "px4", controller="px4")}


def test_px4_waits_for_the_estimate_then_flies_and_hands_back(px4_flights):
    m = px4_flights["asmc"]
    _clean_handback(m, "px4")
    ev = " | ".join(m["fly"]["events"])
    assert "estimate valid and converged" in ev
    assert "plan anchored at the state at arming" in ev
    assert m["fly"]["max_error_whole_flight_m"] < 3.0  # no tracking failsafe from a moved local frame


def test_px4_own_position_controller_flies_the_same_plan_and_hands_back(px4_flights):
    a, p = px4_flights["asmc"], px4_flights["px4"]
    _clean_handback(p, "px4")
    assert p["controller"] == "px4" and p["output"] == "position_target"
    # the same plan (anchored anew at its own arming point): the same segments, the same mission
    seg = {s["segment"]: s["duration_s"] for s in a["fly"]["plan"]}
    assert _mission_s(p) == seg["mission"]
    assert [s["segment"] for s in p["fly"]["plan"]] == [s["segment"] for s in a["fly"]["plan"]]


def test_px4_asmc_meets_the_must_show_and_is_no_worse_than_px4s_own(px4_flights, request, tmp_path):
    a, p = px4_flights["asmc"], px4_flights["px4"]
    _report(request, _table("real PX4 SIH, default first flight: ASMC vs PX4's position controller",
                           {"ASMC (offboard)": a, "PX4 (--controller px4)": p}), tmp_path / "real_px4_tracking.json",
            {"asmc": a, "px4": p},
            ("Real PX4 v1.15 SIH, first flight (no config): ASMC vs PX4's position controller",
             {"ASMC": a, "PX4 position controller": p}))
    assert a["rmse_last_half_m"] <= p["rmse_last_half_m"], (a["rmse_last_half_m"], p["rmse_last_half_m"])
    missed = _within(a, "px4")  # the targets (docs/real_autopilots.md); the figures are printed above
    assert not missed, f"PX4 SIH Must-show targets missed: {missed}"


# ---- ArduCopter SITL ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def arducopter_flights(real_arducopter, tmp_path_factory):
    """The default first flight, a QGC .plan mission, and ArduCopter's own position controller (GUIDED
    position targets) on the first flight's plan."""
    d = tmp_path_factory.mktemp("real_arducopter")
    return {"asmc": _fly(real_arducopter, d / "asmc", set_guid_options=True),
            "plan": _fly(real_arducopter, d / "plan", set_guid_options=True, mission=QGC_PLAN),
            "ardupilot": _fly(real_arducopter, d / "ardupilot", controller="ardupilot")}


def test_arducopter_first_flight_and_qgc_plan_hand_back_cleanly(arducopter_flights):
    _clean_handback(arducopter_flights["asmc"], "ardupilot")
    _clean_handback(arducopter_flights["plan"], "ardupilot")
    _clean_handback(arducopter_flights["ardupilot"], "ardupilot")
    assert "take-off by the autopilot" in " | ".join(arducopter_flights["ardupilot"]["fly"]["events"])


def test_arducopter_meets_the_must_show_beside_its_own_position_controller(arducopter_flights, request, tmp_path):
    f = arducopter_flights
    _report(request, _table("real ArduCopter SITL: ASMC (first flight, QGC plan) vs ArduCopter's GUIDED position "
                           "controller (first flight)",
                           {"ASMC first": f["asmc"], "ASMC .plan": f["plan"], "GUIDED pos": f["ardupilot"]}),
            tmp_path / "real_arducopter_tracking.json", f,
            ("Real ArduCopter SITL, first flight: ASMC vs ArduCopter's GUIDED position controller",
             {"ASMC": f["asmc"], "GUIDED position controller": f["ardupilot"]}))
    missed = {k: _within(f[k], "ardupilot") for k in ("asmc", "plan")}
    assert not any(missed.values()), f"ArduCopter Must-show targets missed: {missed}"
