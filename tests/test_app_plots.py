"""Plot data of the designer: decimation keeps peaks; error curves end at their own durations."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from mmdesigner.plots import (
    DEFLECTION_TITLE,
    ERROR_FLOOR_MM,
    MARK_INTERVAL_S,
    MAX_POINTS,
    PlotPanel,
    decades,
    decimate,
    log_ticks,
    marker,
)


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


def test_unsplit_design_is_the_red_curve_and_the_blue_one_keeps_one_sample():
    """uPlot draws nothing when a series is NaN everywhere (its y range breaks), so the absent
    split curve keeps one finite sample, on the red curve's first point."""
    x, a, b = PlotPanel._error_data(run(1.0, 6.0), None, False)
    assert np.nanmax(b) == 6.0 and x[-1] == 1.0 and np.all(np.isfinite(b))
    assert np.isfinite(a).sum() == 1 and a[0] == b[0]


def test_error_curves_never_fall_below_the_log_floor():
    x, a, b = PlotPanel._error_data(run(1.0, 0.4, n=50), run(1.0, 6.0, n=50), True)
    for c in (a, b):
        assert np.nanmin(c) >= ERROR_FLOOR_MM  # 1e-5 mm samples are drawn at the floor
    assert np.nanmax(a) == 0.4


def test_marker_sits_on_the_shown_design_at_the_nearest_time():
    grid = np.linspace(0.0, 1.0, 11)
    a, b = np.linspace(1, 2, 11), np.linspace(10, 20, 11)
    m = marker(grid, a, b, 0.42)
    assert np.isfinite(m).sum() == 1 and m[4] == a[4]
    a_gone = np.full(11, np.nan)
    a_gone[0] = b[0]  # unsplit design: the dot follows the red curve
    m = marker(grid, a_gone, b, 0.7)
    assert np.nanmax(m) == b[7]
    a_short = a.copy()
    a_short[8:] = np.nan  # past the split run's end the dot stays on its last sample
    m = marker(grid, a_short, b, 0.95)
    assert np.isfinite(m).sum() == 1 and m[7] == a[7]
    assert np.isfinite(marker(grid, np.full(11, np.nan), np.full(11, np.nan), 0.5)).sum() == 1


def test_mark_is_throttled_unless_forced():
    sent = []

    class Chart(SimpleNamespace):
        def __setattr__(self, k, v):
            if k == "data":
                sent.append(v)
            super().__setattr__(k, v)

    gui = SimpleNamespace(add_uplot=lambda **kw: Chart())
    panel = PlotPanel(gui)
    assert not panel.mark(0.1, now=100.0)  # nothing computed yet
    panel._err = PlotPanel._error_data(run(1.0, 0.4, n=50), run(1.0, 6.0, n=50), True)
    assert panel.mark(0.2, now=100.0)
    assert not panel.mark(0.3, now=100.0 + 0.5 * MARK_INTERVAL_S)
    assert panel.mark(0.3, now=100.0 + 0.5 * MARK_INTERVAL_S, force=True)
    assert panel.mark(0.9, now=101.0)
    assert len(sent) == 3 and all(len(d) == 4 for d in sent)
    grid, dot = sent[-1][0], sent[-1][3]
    assert abs(grid[int(np.argmax(np.isfinite(dot)))] - 0.9) <= 0.5 * (grid[1] - grid[0])


def test_flush_mark_sends_the_held_back_position_once():
    gui = SimpleNamespace(add_uplot=lambda **kw: SimpleNamespace())
    panel = PlotPanel(gui)
    panel._err = PlotPanel._error_data(run(1.0, 0.4, n=50), run(1.0, 6.0, n=50), True)
    panel.error = SimpleNamespace()
    assert panel.mark(0.2, now=10.0)
    assert not panel.mark(0.6, now=10.01)  # throttled: the dot is still at 0.2
    assert panel.flush_mark() and not panel.flush_mark()  # once, then nothing is pending
    grid, dot = panel.error.data[0], panel.error.data[3]
    assert abs(grid[int(np.argmax(np.isfinite(dot)))] - 0.6) <= grid[1] - grid[0]


def test_the_deflection_chart_shows_only_for_elastic_joints(ref_contour, robot):
    from mmlib.design import Design, Params
    from mmlib.pipeline import run as pipeline_run

    charts = []

    def add(**kw):
        charts.append(SimpleNamespace(visible=kw.get("visible", True), title=kw.get("title"),
                                      padding=kw.get("padding"), axes=kw.get("axes")))  # fmt: skip
        return charts[-1]

    panel = PlotPanel(SimpleNamespace(add_uplot=add))
    chart = next(c for c in charts if c.title == DEFLECTION_TITLE)
    assert chart.visible is False
    p = Params.defaults(robot)
    rigid = pipeline_run(Design(ref_contour, p), robot)
    panel.update(rigid, None)
    assert chart.visible is False
    el = pipeline_run(Design(ref_contour, p.replace(joint_stiffness_Nm_rad=(4.1e4, 1e4))), robot)
    panel.update(el, None)
    assert chart.visible is True
    t, tip, part, err = chart.data
    assert 1.0 < float(np.max(tip)) < 5.0  # mm
    # a label at each decade of its range, with room above the top one (it was clipped)
    lo, hi = chart.scales["y"]["range"]
    assert chart.padding[0] > 0 and lo <= float(np.max(tip)) <= hi
    y = chart.axes[1]
    assert y["splits"][0] == lo and y["splits"][-1] == hi and y["values"][-1]
    # the shift from the rigid arm's spot: |shift| ≤ |elastic error| + |rigid error| (the two
    # errors may partly cancel, so the shift alone can pass the elastic arm's error)
    assert 0.0 < float(np.max(part)) <= float(np.max(err)) + float(np.max(rigid.sim.err)) * 1e3
    panel.update(rigid, None)
    assert chart.visible is False


def test_the_log_axis_labels_each_decade_with_its_value_never_0():
    """uPlot's own labels keep three decimals: the 0.1 µm floor (1e-4 mm) read "0"."""
    splits, labels = log_ticks(1e-4, 10.0)
    assert splits[0] == 1e-4 and splits[-1] == 10.0 and len(splits) == len(labels) == 9 * 5 + 1
    shown = [(v, t) for v, t in zip(splits, labels, strict=True) if t]
    assert [t for _, t in shown] == ["0.0001", "0.001", "0.01", "0.1", "1", "10"]
    assert all(float(t) == v for v, t in shown)
    assert decades(np.array([1e-5, 0.4]), np.array([np.nan, 6.0]), floor=1e-4) == (1e-4, 10.0)
    assert decades(np.array([2e-3, 1.0]), floor=1e-4) == (1e-3, 1.0)
    assert decades(floor=1e-4) == (1e-4, 1e-3)  # no data: one decade at the floor


def test_the_error_charts_ticks_follow_its_range():
    charts = []

    class Chart(SimpleNamespace):
        pass

    def add(**kw):
        charts.append(Chart(**kw))
        return charts[-1]

    panel = PlotPanel(SimpleNamespace(add_uplot=add))
    chart = charts[0]
    for split, unsplit, top in ((run(1.0, 0.4), run(1.5, 6.0), 10.0), (run(1.0, 0.04), None, 0.1)):
        panel._err = PlotPanel._error_data(split, unsplit, True)
        panel._send_error()
        lo, hi = chart.scales["y"]["range"]
        assert chart.scales["y"]["distr"] == 3 and (lo, hi) == (1e-2, top)  # 10 µm at least
        y = chart.axes[1]
        assert y["splits"][0] == lo and y["splits"][-1] == hi
        labelled = [(v, t) for v, t in zip(y["splits"], y["values"], strict=True) if t]
        assert labelled and all(float(t) == v for v, t in labelled)
