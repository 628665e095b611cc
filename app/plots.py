"""uPlot charts of one tab: spot error, joint torques, planner speed curves, micro offsets, and
an elastic arm's deflection.

Data are decimated (min/max per bucket, so error peaks survive) to at most ``MAX_POINTS`` points.
viser sends plot data as Float64Array, so a gap is NaN (uPlot skips it when ranging and drawing):
the split and unsplit error curves each end at their own run's duration. A series that is NaN
*everywhere* breaks uPlot's y range (nothing is drawn, measured with viser 1.1), so an absent curve
keeps one finite sample. The spot error is on a log scale: the split error (µm) and the unsplit one
(mm) differ by orders of magnitude. A dot marks the error at the animation's time.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import viser
import viser.uplot as uplot

MAX_POINTS = 800  # a docked chart is a few hundred pixels wide
X_LINEAR: dict[str, Any] = {"x": {"time": False}}
ERROR_SCALES: dict[str, Any] = {"x": {"time": False}, "y": {"distr": 3}}  # log y
X_PLACEHOLDER = np.array([0.0, 1.0])  # a chart's x before its first data (not a zero width)


def fitted(handle: Any, data: tuple, scales: dict[str, Any], shown: dict[int, tuple]) -> None:
    """Set a chart's data with its x axis fixed to the data's extent. viser keeps an automatic
    x scale's bounds relative to the data across updates, and a chart made again while the page
    lays out (its width changed) on a busy machine kept the placeholder's 0–100 for good: the
    data drawn as a sliver at x = 0, one page load in four to eight with the cores busy. A fixed
    range is sent only when it changes (``shown``: the last ranges per chart; a new range makes
    the chart anew in the page, with the data's extent)."""
    x = np.asarray(data[0], dtype=float)
    lo, hi = (float(x[0]), float(x[-1])) if len(x) else (0.0, 1.0)
    if not hi > lo:
        hi = lo + 1.0
    key = (lo, hi, repr(scales))  # a new y range (a log chart's decades) is sent too
    if shown.get(id(handle)) != key:
        handle.scales = {**scales, "x": {"time": False, "range": (lo, hi)}}
        shown[id(handle)] = key
    handle.data = data


def decades(*curves: np.ndarray, floor: float) -> tuple[float, float]:
    """The decades a log axis spans to hold the curves' finite values (at least ``floor``),
    as uPlot's own log range chooses them: (10^k, 10^m), k < m."""
    v = np.concatenate([np.asarray(c, dtype=float).ravel() for c in curves] or [np.zeros(0)])
    v = v[np.isfinite(v) & (v > 0)]
    lo = max(float(v.min()), floor) if len(v) else floor
    hi = max(float(v.max()), lo) if len(v) else lo
    k = math.floor(math.log10(lo) + 1e-9)
    m = max(math.ceil(math.log10(hi) - 1e-9), k + 1)
    return float(f"1e{k}"), float(f"1e{m}")


def log_ticks(lo: float, hi: float) -> tuple[tuple[float, ...], tuple[str, ...]]:
    """A log axis's ticks over the decades ``lo`` to ``hi``: a grid line at 1–9 × each decade,
    a label at each decade in plain decimals ("0.0001", "0.01", "10"). uPlot's own labels
    keep three decimals, so 0.1 µm in mm read "0" (a log axis has no 0)."""
    k, m = round(math.log10(lo)), round(math.log10(hi))
    splits: list[float] = []
    labels: list[str] = []
    for e in range(k, m + 1):
        for digit in range(1, 10 if e < m else 2):
            splits.append(float(f"{digit}e{e}"))
            labels.append(f"{float(f'1e{e}'):.{max(0, -e)}f}" if digit == 1 else "")
    return tuple(splits), tuple(labels)


def log_axis(lo: float, hi: float) -> uplot.Axis:
    """The y axis of a log chart over (lo, hi): a label every decade, and room for the widest
    label."""
    splits, labels = log_ticks(lo, hi)
    return uplot.Axis(size=60, splits=splits, values=labels)


ERROR_FLOOR_MM = 1e-4  # 0.1 µm: the log scale's floor (an error of 0 is drawn there)
MICRO_TITLE = "Micro offsets (planned) and field"  # (the browser tests find the chart by it)
DEFLECTION_TITLE = "Elastic joints: deflection and spot error"
MARK_INTERVAL_S = 0.125  # at most 8 marker updates per second while the animation plays


def decimate(x: np.ndarray, ys: list[np.ndarray], max_points: int = MAX_POINTS) -> tuple:
    """Keep, per bucket of samples, the first sample and each series' min and max."""
    x = np.asarray(x, dtype=float)
    ys = [np.asarray(y, dtype=float) for y in ys]
    n = len(x)
    if n <= max_points:
        return (x, *ys)
    buckets = max(1, max_points // (1 + 2 * len(ys)))
    k = int(np.ceil(n / buckets))
    B = int(np.ceil(n / k))
    starts = np.arange(B) * k
    keep = [starts, np.array([n - 1])]
    for y in ys:
        yp = np.concatenate([y, np.repeat(y[-1], B * k - n)]).reshape(B, k)
        keep.append(np.minimum(starts + np.argmin(yp, axis=1), n - 1))
        keep.append(np.minimum(starts + np.argmax(yp, axis=1), n - 1))
    idx = np.unique(np.concatenate(keep))
    return (x[idx], *[y[idx] for y in ys])


def _finite(y: np.ndarray, fill: float = 0.0, top: float | None = None) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    y = np.where(np.isfinite(y), y, fill if top is None else top)
    return y if top is None else np.minimum(y, top)


def _series(label: str, color: str, *, dash: bool = False, width: float = 1.5) -> uplot.Series:
    s: dict[str, Any] = {"label": label, "stroke": color, "width": width}
    if dash:
        s["dash"] = [6, 4]
    return uplot.Series(**s)  # type: ignore[typeddict-item]


def error_scales(y: tuple[float, float]) -> dict[str, Any]:
    """The error chart's scales: the log y scale fixed to the decades its ticks label."""
    return {**ERROR_SCALES, "y": {**ERROR_SCALES["y"], "range": y}}


class PlotPanel:
    """Owns the four uPlot handles of a tab and refreshes them from a pipeline result."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self._y = decades(floor=ERROR_FLOOR_MM)  # the error chart's y decades as sent
        self.error = gui.add_uplot(
            data=(X_PLACEHOLDER, *[np.full(2, ERROR_FLOOR_MM)] * 3),
            series=(
                _series("t (s)", "black"),
                _series("split (mm)", "#1f77b4"),
                _series("unsplit (mm)", "#d62728"),
                uplot.Series(
                    label="now", stroke="black", width=0,
                    points={"show": True, "size": 9, "fill": "black", "stroke": "black"},
                ),
            ),
            title="Spot error (mm, log scale)",
            scales=error_scales(self._y),
            # a label every decade (uPlot's default spacing skipped every other one) and room
            # above the plot for the top tick's label (it was clipped)
            axes=(uplot.Axis(), log_axis(*self._y)),
            padding=(14, 12, 0, 0),
            aspect=1.6,
        )  # fmt: skip
        self._err: tuple | None = None  # (grid, split, unsplit) last shown
        self._ranges: dict[int, tuple] = {}  # each chart's x range as last sent (see fitted)
        self._mark_t = 0.0
        self._mark_sent = 0.0
        self._mark_shown = 0.0
        self.torque = gui.add_uplot(
            data=(X_PLACEHOLDER,) + (np.zeros(2),) * 6,
            series=(
                _series("t (s)", "black"),
                _series("τ1 (N·m)", "#1f77b4"),
                _series("τ2 (N·m)", "#ff7f0e"),
                _series("+τM1", "#1f77b4", dash=True, width=1),
                _series("−τM1", "#1f77b4", dash=True, width=1),
                _series("+τM2", "#ff7f0e", dash=True, width=1),
                _series("−τM2", "#ff7f0e", dash=True, width=1),
            ),
            title="Joint torques (simulated) and limits",
            scales=X_LINEAR,
            aspect=1.6,
        )
        self.speed = gui.add_uplot(
            data=(X_PLACEHOLDER,) + (np.zeros(2),) * 4,
            series=(
                _series("S (mm)", "black"),
                _series("limit (eq 17)", "#7f7f7f", dash=True),
                _series("forward", "#2ca02c", width=1),
                _series("backward", "#9467bd", width=1),
                _series("plan Ṡ", "#1f77b4", width=2),
            ),
            title="Planner: Ṡ (m/s) along S",
            scales=X_LINEAR,
            aspect=1.6,
        )
        self.micro = gui.add_uplot(
            data=(X_PLACEHOLDER,) + (np.zeros(2),) * 4,
            series=(
                _series("t (s)", "black"),
                _series("Xm (mm)", "#1f77b4"),
                _series("Ym (mm)", "#ff7f0e"),
                _series("+field", "#d62728", dash=True, width=1),
                _series("−field", "#d62728", dash=True, width=1),
            ),
            title=MICRO_TITLE,
            scales=X_LINEAR,
            aspect=1.6,
        )

        # an elastic plant's: shown only when the simulated joints are elastic
        # on a log axis: the deflection (about a millimetre) and the spot's share of it (tens of
        # micrometres once the scanner compensates) both readable, as on the error chart
        self.deflection = gui.add_uplot(
            data=(X_PLACEHOLDER,) + (np.full(2, ERROR_FLOOR_MM),) * 3,
            series=(
                _series("t (s)", "black"),
                _series("tip deflection (mm)", "#8c564b"),
                _series("its part of the spot error (mm)", "#d62728"),
                _series("spot error (mm)", "#1f77b4", width=1),
            ),
            title=DEFLECTION_TITLE,
            scales=error_scales(decades(floor=ERROR_FLOOR_MM)),
            # as the error chart's: a label every decade, room above for the top one's
            axes=(uplot.Axis(), log_axis(*decades(floor=ERROR_FLOOR_MM))),
            padding=(14, 12, 0, 0),
            aspect=1.6,
            visible=False,
        )
        self._y_deflection = decades(floor=ERROR_FLOOR_MM)

    def update(self, res: Any, baseline: Any | None) -> None:
        """Refresh every chart from a PipelineResult (``baseline``: unsplit PipelineResult)."""
        base = None if baseline is None else baseline.sim
        self._update(res.sim, res.traj, res.plan, res.robot, res.design.params.split, base)

    def update_job(self, jr: Any, robot: Any) -> None:
        """Refresh every chart from a job's result (mmlib.analysis.job.JobResult; no baseline:
        the job's is the part-by-part time). The error curve spans the whole job, travel too."""
        self._update(jr.sim, jr.traj, jr.plan, robot, True, None)

    def _update(self, sim: Any, traj: Any, plan: Any, robot: Any, split: bool, base: Any) -> None:
        if sim is not None:
            self._err = self._error_data(sim, base, split)
            self._send_error()
            lim = robot.macro.tau_limit
            t, tau = sim.t, sim.tau
            x, y1, y2 = decimate(t, [tau[:, 0], tau[:, 1]])
            one = np.ones(len(x))
            torques = (x, y1, y2, lim[0] * one, -lim[0] * one, lim[1] * one, -lim[1] * one)
            fitted(self.torque, torques, X_LINEAR, self._ranges)
            self._show_deflection(sim)
        if plan is not None and plan.ok:
            v = np.sqrt(np.maximum(_finite(plan.x), 0.0))
            top = 1.5 * max(float(np.max(v)), 1e-3)
            vl = np.sqrt(np.maximum(_finite(plan.x_limit, top=top**2), 0.0))
            vf = np.sqrt(np.maximum(_finite(plan.x_forward, top=top**2), 0.0))
            vb = np.sqrt(np.maximum(_finite(plan.x_backward, top=top**2), 0.0))
            fitted(self.speed, decimate(plan.S * 1e3, [vl, vf, vb, v]), X_LINEAR, self._ranges)
        if traj is not None:
            fmm = min(robot.micro.field_half_m) * 1e3
            x, xm, ym = decimate(traj.t, [traj.micro[:, 0] * 1e3, traj.micro[:, 1] * 1e3])
            one = np.ones(len(x))
            fitted(self.micro, (x, xm, ym, fmm * one, -fmm * one), X_LINEAR, self._ranges)

    def _show_deflection(self, sim: Any) -> None:
        """The tip's deflection, the spot's shift from the rigid arm's (the elasticity's part
        of the spot error) and the spot error, in mm; the chart hidden for rigid joints."""
        el = getattr(sim, "elastic", None)
        self.deflection.visible = el is not None
        if el is None:
            return
        ys = [el.tip_deflection_norm * 1e3, el.spot_shift_norm * 1e3, sim.err * 1e3]
        t, *curves = decimate(sim.t, ys)
        curves = [np.maximum(c, ERROR_FLOOR_MM) for c in curves]  # 0 is drawn at the floor
        y = decades(*curves, floor=ERROR_FLOOR_MM)
        if y != self._y_deflection:  # the ticks before the range, as on the error chart
            self.deflection.axes = (uplot.Axis(), log_axis(*y))
            self._y_deflection = y
        fitted(self.deflection, (t, *curves), error_scales(y), self._ranges)

    def mark(self, t_s: float, *, now: float | None = None, force: bool = False) -> bool:
        """Move the error chart's dot to time ``t_s``; throttled to ``MARK_INTERVAL_S`` unless
        ``force`` (a slider release). Returns whether the chart was sent."""
        self._mark_t = float(t_s)
        now = time.monotonic() if now is None else now
        if self._err is None or (not force and now - self._mark_sent < MARK_INTERVAL_S):
            return False
        self._mark_sent = now
        self._send_error()
        return True

    def flush_mark(self) -> bool:
        """Send the dot if the last ``mark`` was held back by the throttle."""
        if self._err is None or self._mark_t == self._mark_shown:
            return False
        return self.mark(self._mark_t, force=True)

    def _send_error(self) -> None:
        assert self._err is not None
        grid, a, b = self._err
        self._mark_shown = self._mark_t
        y = decades(a, b, floor=ERROR_FLOOR_MM)
        if y != self._y:  # the ticks before the range, so that the range finds its labels
            self.error.axes = (uplot.Axis(), log_axis(*y))
            self._y = y
        fitted(self.error, (grid, a, b, marker(grid, a, b, self._mark_t)), error_scales(y),
               self._ranges)  # fmt: skip

    @staticmethod
    def _error_data(sim: Any, base: Any | None, split: bool) -> tuple:
        """Common time grid over the longer run; each curve is NaN (a gap) past its own end."""
        other = base if (base is not None and split) else None
        t_end = float(sim.t[-1]) if other is None else max(float(sim.t[-1]), float(other.t[-1]))
        n = min(MAX_POINTS, max(len(sim.t), 2))
        # bucket max on a common grid: each curve keeps its peaks
        grid = np.linspace(0.0, t_end, n)
        a = _bucket_max(sim.t, sim.err * 1e3, grid)
        b = _bucket_max(other.t, other.err * 1e3, grid) if other is not None else np.full(n, np.nan)
        if not split:
            a, b = b, a  # an unsplit design is the red curve
        a, b = (np.maximum(c, ERROR_FLOOR_MM) for c in (a, b))  # NaN stays NaN
        for c, other_c in ((a, b), (b, a)):
            if np.all(np.isnan(c)):  # uPlot cannot range an all-NaN series: keep one sample
                c[0] = other_c[0] if np.isfinite(other_c[0]) else ERROR_FLOOR_MM
        return grid, a, b


def marker(grid: np.ndarray, a: np.ndarray, b: np.ndarray, t_s: float) -> np.ndarray:
    """The dot series: NaN except at the grid point nearest ``t_s``, on the shown design's curve
    (the split curve when there is one, else the unsplit one); past that curve's end the dot
    stays on its last sample. Never all NaN (uPlot could not range it)."""
    out = np.full(len(grid), np.nan)
    if len(grid) == 0:
        return out
    c = a if np.isfinite(a).sum() > 1 else b
    ok = np.flatnonzero(np.isfinite(c))
    if len(ok) == 0:
        out[0] = ERROR_FLOOR_MM
        return out
    i = int(np.argmin(np.abs(grid - t_s)))
    j = int(ok[np.searchsorted(ok, i, side="right") - 1]) if i >= ok[0] else int(ok[0])
    out[j] = c[j]
    return out


def _bucket_max(t: np.ndarray, y: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Max of |y| over the samples nearest each grid point; NaN past t[-1] (uPlot: a gap)."""
    t = np.asarray(t, dtype=float)
    y = np.abs(np.asarray(y, dtype=float))
    k = np.clip(np.searchsorted(grid, t), 0, len(grid) - 1)
    out = np.full(len(grid), -np.inf)
    np.maximum.at(out, k, y)
    # grid points without samples (a grid finer than t) take the interpolated value
    fill = np.interp(grid, t, y)
    out = np.where(np.isfinite(out), out, fill)
    # the grid point just past the end may hold the last samples: keep the curve up to t[-1]
    return np.where(grid <= t[-1] + 0.5 * (grid[1] - grid[0] if len(grid) > 1 else 0), out, np.nan)
