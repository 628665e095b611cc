"""Plot data of the designer: decimation keeps peaks; error curves end at their own durations."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from app.plots import MAX_POINTS, PlotPanel, decimate


def run(duration_s: float, peak_mm: float, n: int = 5000):
    t = np.linspace(0.0, duration_s, n)
    err = np.full(n, 1e-5)
    err[n // 3] = peak_mm * 1e-3
    return SimpleNamespace(t=t, err=err)


def test_decimate_keeps_extremes_and_ends():
    x = np.linspace(0, 1, 100_000)
    y = np.sin(40 * x)
    y[12_345] = 7.0
    xd, yd = decimate(x, [y])
    assert len(xd) <= MAX_POINTS + 1
    assert xd[0] == 0.0 and xd[-1] == 1.0
    assert yd.max() == 7.0 and abs(yd.min() + 1.0) < 1e-3


def test_error_curves_over_different_durations_end_with_gaps():
    split, unsplit = run(1.0, 0.4), run(1.5, 6.0)
    x, a, b = PlotPanel._error_data(split, unsplit, True)
    assert x[-1] == 1.5 and len(x) <= MAX_POINTS
    past = x > 1.0 + (x[1] - x[0])
    assert past.any() and np.all(np.isnan(a[past]))  # the split run is over: a gap, not zeros
    assert np.all(np.isfinite(b))  # the unsplit run lasts the whole axis
    assert np.all(np.isfinite(a[x <= 1.0]))
    assert np.nanmax(a) == 0.4 and np.nanmax(b) == 6.0  # peaks survive the bucketing
    # and the other way round: a longer split run
    x, a, b = PlotPanel._error_data(run(2.0, 0.3), run(1.0, 5.0), True)
    assert np.all(np.isfinite(a)) and np.isnan(b[-1]) and np.nanmax(b) == 5.0


def test_unsplit_design_is_the_red_curve_and_the_blue_one_is_empty():
    x, a, b = PlotPanel._error_data(run(1.0, 6.0), None, False)
    assert np.all(np.isnan(a)) and np.nanmax(b) == 6.0 and x[-1] == 1.0
