"""Tracking metrics: what "settled" and "max error after settling" mean, on error traces whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from offboard.metrics import (
    CLAIM_BANDS_M,
    missed_targets,
    settled_within,
    settling_time,
    tracking_metrics,
)

DT = 0.004  # 250 Hz


def _metrics(err: np.ndarray) -> dict:
    t = np.arange(len(err)) * DT
    return tracking_metrics(t, err, np.zeros(len(err)), np.zeros((len(err), 3)), len(err) * DT)


def _trace(peak_m: float, steady_m: float, seconds: float = 10.0) -> np.ndarray:
    """A transient that peaks at peak_m 2.5 s in and decays into a steady oscillation of amplitude steady_m
    (|e| = steady_m * |sin|): the shape of a real PX4 SIH flight's mission error."""
    t = np.arange(0.0, seconds, DT)
    transient = peak_m * np.exp(-((t - 2.5) / 0.4) ** 2)
    return np.maximum(transient, steady_m * np.abs(np.sin(2.0 * np.pi * 0.5 * t)))


def test_settling_time_is_when_the_error_enters_the_band_for_good():
    err = np.array([0.3, 0.04, 0.2, 0.04, 0.03, 0.02])
    t = np.arange(6.0)
    assert settling_time(t, err, 0.05) == 3.0  # the excursion at t = 2 moves it after
    assert settling_time(t, err, 0.25) == 1.0
    assert settling_time(t[:2], np.array([0.01, 0.2]), 0.05) is None  # out of the band at the end
    assert settling_time(t[:3], np.array([0.01, np.nan, 0.01]), 0.05) == 2.0  # NaN counts as outside


def test_max_error_after_settling_stays_in_the_band_by_definition():
    m = _metrics(_trace(0.12, 0.045))
    assert m["settling_time_s"] == pytest.approx(2.5 + 0.4 * np.sqrt(np.log(0.12 / 0.045)), abs=0.05)
    assert 0.04 < m["max_error_after_settle_m"] <= 0.05


def test_a_steady_error_beyond_the_standard_band_is_judged_against_the_claims_band():
    """A 7 cm steady oscillation after a 0.13 m transient: not settled within 0.05 m (no max error after
    settling), but within 0.10 m from the end of the transient, and within 0.15 m from the start."""
    m = _metrics(_trace(0.13, 0.07))
    by = m["settling_time_by_band_s"]
    assert set(by) == {f"{b:g}" for b in CLAIM_BANDS_M}
    # only the oscillation's last dip (|sin| -> 0 at 10 s) is inside 0.05 m: a settling time, no steady state
    assert by["0.05"] > 9.5 and m["max_error_after_settle_m"] is None
    assert by["0.1"] == pytest.approx(2.5 + 0.4 * np.sqrt(np.log(0.13 / 0.10)), abs=0.05)
    assert by["0.15"] == 0.0
    assert not settled_within(m, 0.05, 10.0)
    assert settled_within(m, 0.10, 10.0) and settled_within(m, 0.15, 10.0)


def test_settling_late_in_the_run_does_not_meet_a_claim():
    """Into the band only in the second half: no steady state to hold it over."""
    err = _trace(0.0, 0.08)
    err[int(6.0 / DT):] = 0.02
    m = _metrics(err)
    assert 5.5 < m["settling_time_by_band_s"]["0.05"] <= 6.0
    assert not settled_within(m, 0.05, 10.0)
    assert settled_within(m, 0.10, 10.0)


def test_missed_targets_names_each_target_a_run_misses():
    m = _metrics(_trace(0.13, 0.07))
    m["rmse_last_half_m"] = 0.04
    assert missed_targets(m, {"settled_within_m": 0.10, "rmse_last_half_m": 0.05}, 10.0) == []
    missed = missed_targets(m, {"settled_within_m": 0.05, "rmse_last_half_m": 0.03, "heading_error_p95_rad": 0.1},
                            10.0)
    assert len(missed) == 3 and missed[0].startswith("not settled within 0.05 m")
    assert "rmse_last_half_m = 0.04 (limit 0.03)" in missed and "heading_error_p95_rad = None (limit 0.1)" in missed
