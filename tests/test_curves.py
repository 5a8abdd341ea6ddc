from __future__ import annotations

import math

import numpy as np
import pytest

from keepaway_lite.curves import (
    Curve, MetricWindows, area_under_curve, asymptote, binned, jump_start, read_curve_csv,
    time_to_threshold, transfer_metrics, write_curve_csv,
)


def ramp_curve() -> Curve:
    # 3600 episodes of 10 s each = 10 simulated hours; durations rise 5 -> 15 s over the hours
    d = np.full(3600, 10.0)
    c = Curve.from_durations(d)
    return Curve(c.start_hours, 5.0 + c.start_hours)


def test_from_durations_accumulates_training_time():
    c = Curve.from_durations([3600.0, 1800.0, 1800.0])
    np.testing.assert_allclose(c.start_hours, [0.0, 1.0, 1.5])
    assert c.hours == pytest.approx(2.0)


def test_csv_round_trip(tmp_path):
    c = Curve.from_durations([7.3, 8.1, 12.0])
    write_curve_csv(c, tmp_path / "c.csv")
    back = read_curve_csv(tmp_path / "c.csv")
    np.testing.assert_allclose(back.duration_s, c.duration_s)
    np.testing.assert_allclose(back.start_hours, c.start_hours, atol=1e-6)


def test_binned_means_and_empty_bins():
    c = Curve(np.array([0.1, 0.2, 2.5]), np.array([4.0, 6.0, 9.0]))
    x, y = binned(c, 1.0, 3.0)
    np.testing.assert_allclose(x, [0.5, 1.5, 2.5])
    assert y[0] == pytest.approx(5.0) and math.isnan(y[1]) and y[2] == pytest.approx(9.0)


def test_metrics_on_a_known_ramp():
    c = ramp_curve()
    assert jump_start(c, 1.0) == pytest.approx(5.5, abs=0.01)
    assert asymptote(c, 5.0) == pytest.approx(12.5, abs=0.01)
    # the 1-hour bins have means 5.5, 6.5, ...: 10 s is first reached in the bin [5, 6) h
    assert time_to_threshold(c, 10.0, 1.0) == pytest.approx(6.0)
    assert math.isnan(time_to_threshold(c, 100.0, 1.0))
    # integral of 5 + t over [0, 10] h = 100 s*h
    assert area_under_curve(c, 1.0) == pytest.approx(100.0, rel=1e-3)
    m = transfer_metrics(c, MetricWindows(threshold_s=10.0))
    assert m["hours"] == pytest.approx(10.0, rel=1e-3)


def test_bad_windows_name_the_parameter():
    with pytest.raises(ValueError, match=r"bin_hours must be in \(0, inf\), got 0"):
        MetricWindows(bin_hours=0.0)
    with pytest.raises(ValueError, match="start_hours and duration_s"):
        Curve(np.zeros(3), np.zeros(2))
