"""uPlot charts of one tab: spot error, joint torques, planner speed curves, micro offsets.

Data are decimated (min/max per bucket, so error peaks survive) to at most ``MAX_POINTS`` points.
viser sends plot data as Float64Array, so a gap is NaN (uPlot skips it when ranging and drawing):
the split and unsplit error curves each end at their own run's duration.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import viser
import viser.uplot as uplot

MAX_POINTS = 800  # a docked chart is a few hundred pixels wide
X_LINEAR = {"x": {"time": False}}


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


class PlotPanel:
    """Owns the four uPlot handles of a tab and refreshes them from a pipeline result."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.error = gui.add_uplot(
            data=(np.zeros(2), np.zeros(2), np.zeros(2)),
            series=(
                _series("t (s)", "black"),
                _series("split (mm)", "#1f77b4"),
                _series("unsplit (mm)", "#d62728"),
            ),
            title="Spot error",
            scales=X_LINEAR,
            aspect=1.6,
        )
        self.torque = gui.add_uplot(
            data=(np.zeros(2),) + (np.zeros(2),) * 6,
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
            data=(np.zeros(2),) + (np.zeros(2),) * 4,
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
            data=(np.zeros(2),) + (np.zeros(2),) * 4,
            series=(
                _series("t (s)", "black"),
                _series("Xm (mm)", "#1f77b4"),
                _series("Ym (mm)", "#ff7f0e"),
                _series("+field", "#d62728", dash=True, width=1),
                _series("−field", "#d62728", dash=True, width=1),
            ),
            title="Micro offsets (planned) and field",
            scales=X_LINEAR,
            aspect=1.6,
        )

    def update(self, res: Any, baseline: Any | None) -> None:
        """Refresh every chart from a PipelineResult (``baseline``: unsplit PipelineResult)."""
        sim, traj, plan = res.sim, res.traj, res.plan
        if sim is not None:
            self.error.data = self._error_data(
                sim, None if baseline is None else baseline.sim, res.design.options.split
            )
            lim = res.design.robot.macro.tau_limit
            t, tau = sim.t, sim.tau
            x, y1, y2 = decimate(t, [tau[:, 0], tau[:, 1]])
            one = np.ones(len(x))
            self.torque.data = (x, y1, y2, lim[0] * one, -lim[0] * one, lim[1] * one, -lim[1] * one)
        if plan is not None and plan.ok:
            v = np.sqrt(np.maximum(_finite(plan.x), 0.0))
            top = 1.5 * max(float(np.max(v)), 1e-3)
            vl = np.sqrt(np.maximum(_finite(plan.x_limit, top=top**2), 0.0))
            vf = np.sqrt(np.maximum(_finite(plan.x_forward, top=top**2), 0.0))
            vb = np.sqrt(np.maximum(_finite(plan.x_backward, top=top**2), 0.0))
            self.speed.data = decimate(plan.S * 1e3, [vl, vf, vb, v])
        if traj is not None:
            fmm = min(res.design.robot.micro.field_half_m) * 1e3
            x, xm, ym = decimate(traj.t, [traj.micro[:, 0] * 1e3, traj.micro[:, 1] * 1e3])
            one = np.ones(len(x))
            self.micro.data = (x, xm, ym, fmm * one, -fmm * one)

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
        return grid, a, b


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
