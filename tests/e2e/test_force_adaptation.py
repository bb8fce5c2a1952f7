"""Issue #11's "must show" numbers for the force-disturbance and drag estimates, flown on the bundled vehicle
(in-process, the same path as `offboard sim`).  `python tools/force_estimates.py --config <file>` prints the
same comparison."""

from pathlib import Path

import numpy as np
import pytest

from offboard.scenario import load_scenario
from offboard.sim import simulate

ROOT = Path(__file__).resolve().parents[2]
sys_path = str(ROOT / "tools")
import sys  # noqa: E402

sys.path.insert(0, sys_path)
from force_estimates import steady, without_estimates  # noqa: E402


def test_drag_and_side_force_circle_steady_error_below_5mm():
    """1 kg, linear drag 1 N/(m/s), constant 1 N side force (1 m/s wind on that drag), 1.5 m circle at 1 m/s
    through the PX4-like rate loop: <= 5 mm steady-state error with the estimates (both converge within 2 %),
    against the F / (c k_s) = 0.1 m offset (+-30 %) of the law without them."""
    sc = load_scenario(ROOT / "tests/e2e/data/drag_side_force_circle.yaml")
    with_ = simulate(sc)
    st = steady(with_, 25.0)
    print(f"\nwith estimates: steady max {st['max'] * 1000:.2f} mm, d_hat {with_.log['d_hat'][-1]}, "
          f"D_hat {with_.log['drag_hat'][-1]}")
    assert with_.metrics["ok"]
    assert st["max"] <= 0.005
    np.testing.assert_allclose(with_.log["d_hat"][-1][:2], [0.0, 1.0], atol=0.02)
    np.testing.assert_allclose(with_.log["drag_hat"][-1][:2], [1.0, 1.0], rtol=0.02)
    without = simulate(without_estimates(sc))
    sw = steady(without, 25.0)
    print(f"without: steady max {sw['max'] * 1000:.1f} mm, mean offset {sw['mean']} m (F/(c k_s) = 0.100 m)")
    assert sw["mean"][1] == pytest.approx(1.0 / (2.0 * 5.0), rel=0.3)
    assert sw["max"] > 20 * st["max"]


def test_paper_windy_settles_within_3cm_and_finds_the_wind_force():
    """paper_realistic in 5 m/s wind with 1 m/s gusts and d(t): max error after settling <= 0.03 m with the
    estimates (the law without them: > 0.03 m), and d_hat's horizontal mean within 20 % of the true mean
    external force (the wind's share of the drag + d(t)) over the second half."""
    sc = load_scenario(ROOT / "configs/paper_windy.yaml")
    m = simulate(sc).metrics
    m0 = simulate(without_estimates(sc)).metrics
    est, true = np.array(m["force_estimate_mean_n"]), np.array(m["true_force_mean_n"])
    rel = np.linalg.norm(est[:2] - true[:2]) / np.linalg.norm(true[:2])
    print(f"\nwindy: max after settling {m['max_error_after_settle_m']:.4f} m (without d_hat/D_hat: "
          f"{m0['max_error_after_settle_m']}), d_hat {est} vs true {true} N ({100 * rel:.0f} % horizontally)")
    assert m["ok"] and m["max_error_after_settle_m"] <= 0.03
    assert m0["max_error_after_settle_m"] is None or m0["max_error_after_settle_m"] > m["max_error_after_settle_m"]
    assert rel <= 0.20
    assert np.linalg.norm(true[:2]) > 0.5  # the wind is really there (0.15 N s/m x 5 m/s)


@pytest.mark.parametrize("disturbance", ["none", "paper"])
def test_paper_realistic_max_error_after_settling_below_2cm(disturbance):
    m = simulate(load_scenario(ROOT / "configs/paper_realistic.yaml").with_overrides(disturbance=disturbance)).metrics
    print(f"\npaper_realistic {disturbance}: max error after settling {m['max_error_after_settle_m']:.4f} m")
    assert m["ok"] and m["max_error_after_settle_m"] <= 0.02
