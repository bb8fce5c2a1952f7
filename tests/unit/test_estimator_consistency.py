"""tools/estimator_consistency.py: the in-flight figures the SIH vehicle's estimator is fitted to."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
from estimator_consistency import MISSION_SEGMENT, consistency


def _columns(n=2000, dt=0.008, v_off=(0.2, 0.0, 0.0), yaw_rate_gap=0.05, wobble_hz=1.2):
    """A mission at 125 Hz: the velocity reads v_off more than the position's derivative; the attitude turns
    yaw_rate_gap [rad/s] faster in heading than the published rates say; the error wobbles at wobble_hz."""
    t = np.arange(n) * dt
    p = np.c_[np.sin(t), np.cos(t), 0.1 * t]
    v = np.c_[np.cos(t), -np.sin(t), np.full(n, 0.1)] + np.asarray(v_off)
    yaw = yaw_rate_gap * t
    q = np.c_[np.zeros(n), np.zeros(n), np.sin(yaw / 2), np.cos(yaw / 2)]
    c = {"segment": np.full(n, float(MISSION_SEGMENT)), "t_state": t, "t": t}
    for i, ax in enumerate("xyz"):
        c[f"p_{ax}"], c[f"v_{ax}"] = p[:, i], v[:, i]
        c[f"w_{ax}"] = np.zeros(n)
        c[f"e_{ax}"] = 0.01 * np.sin(2 * np.pi * wobble_hz * t) if ax == "x" else np.zeros(n)
        c[f"F_{ax}"] = np.full(n, 9.8 if ax == "z" else 0.0)
    for i, ax in enumerate("xyzw"):
        c[f"q_{ax}"] = q[:, i]
    return c


def test_it_measures_the_disagreement_the_heading_wander_and_the_error_bands():
    f = consistency(_columns())
    assert f["d_slow_m_s"] == pytest.approx([0.2, 0.0, 0.0], abs=2e-3)  # d = dP/dt - v = -v_off
    assert max(f["d_fast_m_s"]) < 1e-3
    assert f["att_1s_rad"][2] == pytest.approx(0.05, rel=0.02) and max(f["att_1s_rad"][:2]) < 1e-6
    bands = f["tracking_error_bands_m"]["x"]
    assert bands[2] == pytest.approx(0.01 / np.sqrt(2), rel=0.1)  # the 1.2 Hz wobble lies in the 0.8-2 Hz band
    assert max(bands[:2] + bands[3:]) < 0.002
    assert f["force_std_n"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    explained = _columns()
    explained["w_z"] = np.full(len(explained["t"]), 0.05)  # the rates now say the turn: nothing left over
    assert consistency(explained)["att_1s_rad"][2] < 1e-4
