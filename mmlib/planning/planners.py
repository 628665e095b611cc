"""The planners by name: the one table the pipeline, the knot search and the analyses look up."""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from mmlib.design import Params, Planner
from mmlib.model.params import MacroParams
from mmlib.stages.planner import ArmPath, PathDynamics, PlanResult, path_dynamics, plan_paper
from mmlib.stages.planner_jerk import DriveLimits, with_limits
from mmlib.stages.planner_optimal import plan_optimal
from mmlib.stages.split import Spline

PlanFn = Callable[[PathDynamics, float | None], PlanResult]
PLANNERS: Mapping[Planner, PlanFn] = {
    Planner.PAPER: plan_paper,  # eqs 17, 22, 23
    Planner.OPTIMAL: plan_optimal,  # time-optimal (TOPP-RA reachability)
}


def plan_spline(
    spline: Spline | ArmPath, macro: MacroParams, params: Params,
    check: Callable[[], None] | None = None, prior: PlanResult | None = None,
) -> tuple[PathDynamics | None, PlanResult | None, str, str]:  # fmt: skip
    """Path dynamics (eqs 9–14) of P_M (or of the spot timing's composed path) and its plan
    under the design's planner, speed cap, grid and drive limits: (pd, plan, status, message);
    pd and plan are None when the path dynamics fail. ``prior``: the last plan of the same
    design before a small change (:func:`plan_under`)."""
    pd, st, msg = path_dynamics(spline, macro, params.grid_step_m, ends=drive_limits(params).active)
    if pd is None:
        return None, None, st.value, msg
    plan = plan_under(pd, params, None, check, prior)
    return pd, plan, plan.status.value, plan.message


def drive_limits(params: Params) -> DriveLimits:
    return DriveLimits(params.jerk_limit_rad_s3, params.torque_rate_limit_Nm_s)


def plan_under(
    pd: PathDynamics, params: Params, x_top: np.ndarray | None,
    check: Callable[[], None] | None = None, prior: PlanResult | None = None,
) -> PlanResult:  # fmt: skip
    """The design's planner on ``pd`` with a bound on Ṡ² per grid point (nan: none) beside its
    speed cap (the local slow-down where the scanner needs it, :mod:`mmlib.stages.slowdown`),
    then under the design's drive limits (:mod:`mmlib.stages.planner_jerk`); ``prior``, the
    last plan of a nearby problem under the limits, makes that a warm replan."""
    cap = params.speed_cap_m_s
    if params.planner is Planner.OPTIMAL:
        base = plan_optimal(pd, cap, extra_limit=x_top)
        level2 = np.inf if cap is None else cap**2
    else:
        base = plan_paper(pd, cap, x_top=x_top)
        level2 = base.v_const**2  # the paper's constant level (eq 17 and the cap)
    return limited(pd, base, drive_limits(params), level2, x_top, check, prior)


def limited(
    pd: PathDynamics, base: PlanResult, limits: DriveLimits, level2: float,
    x_top: np.ndarray | None = None, check: Callable[[], None] | None = None,
    prior: PlanResult | None = None,
) -> PlanResult:  # fmt: skip
    """``base`` replanned under ``limits`` with Ṡ² under ``level2`` and ``x_top`` (nan: none)."""
    if not limits.active or not base.ok:
        return base
    x_hi = np.full(pd.n + 1, level2)
    if x_top is not None:
        x_hi = np.fmin(x_hi, np.where(np.isnan(x_top), np.inf, x_top))
    return with_limits(pd, base, limits, x_hi, check=check, prior=prior)


__all__ = [
    "PLANNERS",
    "PlanFn",
    "drive_limits",
    "limited",
    "plan_spline",
    "plan_under",
]
