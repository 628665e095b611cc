"""Time parameterisation of the macro path under torque limits ([P1] §3, eqs 8–23).

The path dynamics along the spline parameter S read, per joint i (eq 14):

    τ_i = a_i(S) S̈ + b_i(S) Ṡ² + c_i(S),   a = M' = M f_sp,  b = C' = M f_sh + c(θ, f_sp),  c = G,

with f_sp = J⁻¹ P_s and f_sh = J⁻¹ (P_ss − f_spᵀ H f_sp) (eqs 9–10; eq 9's typo read as
docs/interfaces.md says).
Planners work on x = Ṡ² over a grid S_0 … S_N, where x' = 2 S̈ (eqs 18–19). This module holds the
path-dynamics model, the result type shared by every planner, and the paper's planner.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

import numpy as np

from mmlib.model.dynamics import inverse_dynamics
from mmlib.model.kinematics import cos_sin, ik, manipulability, reach_violation
from mmlib.model.params import MacroParams
from mmlib.numerics.kernels import KERNEL_MIN_POINTS, compiled, extreme_pass, plan_sample
from mmlib.stages.planner_jerk import DriveReport, sample_profile

DEFAULT_GRID_STEP_M = 1e-3  # ΔS of the planning grid; the schema's default (mmlib.design)
MIN_GRID_STEPS = 20  # the fewest steps of a planning grid (a path shorter than 20 of its steps)
DEFAULT_SPEED_CAP_M_S = 0.53  # the process speed; the schema's default (mmlib.design)

Progress = Callable[[float], None] | None


class ArmPath(Protocol):
    """What the planner needs of a path: its parameter's length and P, dP/dS, d²P/dS² (a
    :class:`Spline`, or the spot timing's composed path)."""

    @property
    def length(self) -> float: ...

    @property
    def breaks(self) -> np.ndarray: ...

    @property
    def curvature_steps(self) -> bool: ...

    def derivatives(self, S: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


class PlanStatus(StrEnum):
    OK = "ok"
    INFEASIBLE = "infeasible"  # torque limits cannot hold the path at any speed (or at the ends)
    UNREACHABLE = "unreachable"  # the macro path leaves the arm's workspace
    SINGULAR = "singular"  # the macro path passes through (or too near) a singular pose


@dataclass(frozen=True)
class PathDynamics:
    """Coefficients of eq 14 on the planning grid. Arrays have N+1 rows."""

    S: np.ndarray = field(compare=False)  # spline parameter (m)
    a: np.ndarray = field(compare=False)  # (N+1, 2) M' (N·m·s²/m)
    b: np.ndarray = field(compare=False)  # (N+1, 2) C' (N·m·s²/m²)
    c: np.ndarray = field(compare=False)  # (N+1, 2) G (N·m); zero in the horizontal plane
    tau_max: np.ndarray = field(compare=False)  # (2,) α τM (N·m), eq 11
    theta: np.ndarray = field(compare=False)  # (N+1, 2) joint angles on the grid (rad)
    f_sp: np.ndarray = field(compare=False)  # (N+1, 2) dθ/dS
    f_sh: np.ndarray = field(compare=False)  # (N+1, 2) d²θ/dS²
    # (N, 2 ends, 3, 2 joints): d/dS of f_sh, a and b just inside each interval's two ends
    # (:func:`end_slopes`); None: the drive limits' rows take each interval's mean slope
    ends: np.ndarray | None = field(default=None, compare=False)
    # whether the path's curvature may step (a polyline's corners, a C1 map); a C2 path's
    # never does, and the drive limits' rows then hold everywhere (planner_jerk._path_share)
    curvature_steps: bool = True

    @property
    def n(self) -> int:
        return len(self.S) - 1

    def torque(self, sdd: np.ndarray, x: np.ndarray) -> np.ndarray:
        """τ at the grid points for S̈ and Ṡ² there (eq 14)."""
        return self.a * np.asarray(sdd)[:, None] + self.b * np.asarray(x)[:, None] + self.c

    def limit_curve(self) -> np.ndarray:
        """Pointwise bound on Ṡ² at zero S̈ (eq 17 at each grid point); inf where b = 0."""
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(
                np.abs(self.b) > 1e-12,
                (self.tau_max - np.sign(self.b) * self.c) / np.abs(self.b),
                np.inf,
            )
        return np.min(r, axis=1)


@dataclass(frozen=True)
class PlanResult:
    """A time parameterisation S(t) given by x = Ṡ² on a grid, constant S̈ between grid points."""

    status: PlanStatus
    message: str
    planner: str
    S: np.ndarray = field(compare=False)  # grid (m)
    x: np.ndarray = field(compare=False)  # Ṡ² profile (m²/s²)
    x_limit: np.ndarray = field(compare=False)  # pointwise speed-limit curve (eq 17 / MVC)
    x_forward: np.ndarray = field(compare=False)  # forward pass (eq 22); may hold nan
    x_backward: np.ndarray = field(compare=False)  # backward pass (eq 23)
    v_const: float = 0.0  # constant-speed level (m/s) (paper) or max speed reached (optimal)
    speed_cap: float | None = None  # m/s, None when lifted
    t: np.ndarray = field(default_factory=lambda: np.zeros(0), compare=False)  # time at grid
    # under the drives' rate limits (mmlib.stages.planner_jerk): S̈ at the nodes (linear in S
    # between them, so S̈ is continuous) and what the limits did
    sdd_node: np.ndarray | None = field(default=None, compare=False)
    drive: DriveReport | None = field(default=None, compare=False)

    @property
    def ok(self) -> bool:
        return self.status is PlanStatus.OK

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if self.ok and len(self.t) else float("nan")

    @property
    def sdot(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.x, 0.0))

    @property
    def sddot(self) -> np.ndarray:
        """S̈ on each grid interval (N,)."""
        return np.diff(self.x) / (2.0 * np.diff(self.S))

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """S, Ṡ, S̈ at times t (s), exact for the constant-S̈ intervals of the plan; at rest
        (S̈ = 0) after the end, where the samples fill the last macro period (holding the last
        interval's deceleration there would push the arm back through its own feedforward)."""
        t_in = np.asarray(t, dtype=float)
        if self.sdd_node is not None:  # S̈ continuous: the drive limits' plan
            return sample_profile(t_in, self.t, self.S, self.x, self.sdd_node)
        if (
            t_in.ndim == 1 and len(t_in) >= KERNEL_MIN_POINTS and compiled()
        ):  # one pass, no temporaries
            out = plan_sample(t_in, self.t, self.S, self.sdot, self.sddot, self.duration)
            return out[0], out[1], out[2]
        t = np.clip(t_in, 0.0, self.duration)
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2)
        tau = t - self.t[k]
        v0 = self.sdot[k]
        u = self.sddot[k]
        S = np.minimum(self.S[k] + v0 * tau + 0.5 * u * tau**2, self.S[-1])
        after = t_in > self.duration
        return S, np.where(after, 0.0, np.maximum(v0 + u * tau, 0.0)), np.where(after, 0.0, u)


def grid_for(length_m: float, step_m: float, breaks: np.ndarray | None = None) -> np.ndarray:
    """The planning grid: steps of at most ``step_m``, with the nearest node moved onto each of
    the path's ``breaks`` (where its third derivative jumps: a cubic's knots). An interval
    across a knot would give the rows the average of the two sides' θ‴, and the trajectory,
    sampled finer, the larger side: up to 9 % over a jerk limit on the bracket with the speed
    cap lifted, where the rows see each side on its own with a node there. A path shorter
    than :data:`MIN_GRID_STEPS` steps gets that many: a 0.5 mm hole on the 1 mm grid had two,
    too few for the drive limits' rows (and a plan on a few steps overstates a short path's
    time)."""
    n = max(MIN_GRID_STEPS, math.ceil(length_m / step_m - 1e-9))
    S = np.linspace(0.0, length_m, n + 1)
    if breaks is None or n < 3:
        return S
    b = np.asarray(breaks, dtype=float)
    b = b[(b > S[1] * 0.5) & (b < length_m - S[1] * 0.5)]  # (the ends are nodes already)
    k = np.clip(np.rint(b / S[1]).astype(int), 1, n - 1)
    out = S.copy()
    out[k] = b  # breaks closer than a step share a node: the last one keeps it
    return out if np.all(np.diff(out) > 0) else S


def path_derivatives(
    theta: np.ndarray, Ps: np.ndarray, Pss: np.ndarray, mp: MacroParams
) -> tuple[np.ndarray, np.ndarray]:
    """f_sp = dθ/dS and f_sh = d²θ/dS² from the path's derivatives (eqs 9–10).

    Written out for the 2-link arm (J⁻¹ and the diagonal Hessian in closed form) and per column:
    this runs at every micro period, where batched ``np.linalg.solve`` or arithmetic broadcast
    against a last axis of 2 would dominate the pipeline's time.
    """
    l1, l2 = mp.l1_m, mp.l2_m
    (c1, s1), (c2, s2) = cos_sin(theta[..., 0]), cos_sin(theta[..., 1])
    det = l1 * l2 * (s2 * c1 - s1 * c2)  # det J = l1 l2 sin(θ2 − θ1)

    def jinv(vx: np.ndarray, vy: np.ndarray) -> np.ndarray:  # J⁻¹ v
        out = np.empty((*np.shape(det), 2))
        out[..., 0] = l2 * (c2 * vx + s2 * vy) / det
        out[..., 1] = -l1 * (c1 * vx + s1 * vy) / det
        return out

    f_sp = jinv(Ps[..., 0], Ps[..., 1])  # eq 10
    q1, q2 = f_sp[..., 0] ** 2, f_sp[..., 1] ** 2
    # P_ss − f_spᵀ H f_sp with H diagonal for absolute angles
    f_sh = jinv(
        Pss[..., 0] + l1 * c1 * q1 + l2 * c2 * q2, Pss[..., 1] + l1 * s1 * q1 + l2 * s2 * q2
    )
    return f_sp, f_sh


def path_dynamics(
    spline: ArmPath,
    mp: MacroParams,
    step_m: float = DEFAULT_GRID_STEP_M,
    S: np.ndarray | None = None,
    *,
    ends: bool = True,
) -> tuple[PathDynamics | None, PlanStatus, str]:
    """Evaluate eqs 9–14 on a grid of step ``step_m`` along the macro path; ``ends``: with the
    one-sided slopes the drive limits' rows read (:func:`end_slopes`; a plan without those
    limits does not need them).

    Returns (None, status, message) when the path is unreachable or singular.
    """
    S = grid_for(spline.length, step_m, spline.breaks) if S is None else np.asarray(S, float)
    P, Ps, Pss = spline.derivatives(S)
    out = reach_violation(P, mp)
    if np.any(out):
        k = int(np.argmax(out))
        r = float(np.hypot(*P[k]))
        lo, hi = mp.reach_m
        return (
            None,
            PlanStatus.UNREACHABLE,
            (
                f"macro path leaves the reach at S = {S[k] * 1e3:.1f} mm "
                f"(radius {r * 1e3:.1f} mm, reach {lo * 1e3:.1f}–{hi * 1e3:.1f} mm)"
            ),
        )
    theta = ik(P, mp)
    w = manipulability(theta, mp)
    if np.any(w < 1e-3):
        k = int(np.argmax(w < 1e-3))
        return (
            None,
            PlanStatus.SINGULAR,
            (
                f"macro path passes through a singular pose at S = {S[k] * 1e3:.1f} mm "
                "(arm stretched or folded): keep the contour away from the edge of the reach "
                "and from the base"
            ),
        )
    f_sp, f_sh, a, b = _coefficients(theta, Ps, Pss, mp)
    c = np.zeros_like(a)  # G = 0: the arm moves in the horizontal plane
    tau_max = mp.alpha * mp.tau_limit  # eq 11
    slopes = end_slopes(spline, mp, S, np.stack([f_sh, a, b], axis=1)) if ends else None
    for arr in (S, a, b, c, tau_max, theta, f_sp, f_sh, slopes):
        if arr is not None:
            arr.setflags(write=False)
    steps = bool(getattr(spline, "curvature_steps", True))
    return PathDynamics(S, a, b, c, tau_max, theta, f_sp, f_sh, slopes, steps), PlanStatus.OK, ""


def _coefficients(
    theta: np.ndarray, Ps: np.ndarray, Pss: np.ndarray, mp: MacroParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """f_sp, f_sh (eqs 9–10) and eq 14's a = M', b = C' at poses ``theta``."""
    f_sp, f_sh = path_derivatives(theta, Ps, Pss, mp)
    a = inverse_dynamics(theta, np.zeros_like(f_sp), f_sp, mp)  # M' = M f_sp (eq 14)
    b = inverse_dynamics(theta, f_sp, f_sh, mp)  # C' = M f_sh + c(θ, f_sp)
    return f_sp, f_sh, a, b


_INSIDE = 1.0 / 8.0  # share of an interval the one-sided slopes at its ends reach in


def end_slopes(spline: ArmPath, mp: MacroParams, S: np.ndarray, at_nodes: np.ndarray) -> np.ndarray:
    """d/dS of f_sh, a and b (``at_nodes``: (N+1, 3, 2)) just inside each interval's two ends:
    (N, 2, 3, 2), from the path again at 1/8 of the interval in from each end. The rate rows
    hold at the ends, where the trajectory sees the path's θ‴ there; the interval's mean slope
    is off by g′ h / 2 at each end (4 % of the star's jerk near its tips with the speed cap
    lifted), a slope over the last eighth by g′ h / 16. With a node on every knot
    (:func:`grid_for`) neither side reaches across one."""
    h = np.diff(S)
    eps = _INSIDE * h
    inner = np.concatenate([S[:-1] + eps, S[1:] - eps])
    P, Ps, Pss = spline.derivatives(inner)
    _f_sp, f_sh, a, b = _coefficients(ik(P, mp), Ps, Pss, mp)
    near = np.stack([f_sh, a, b], axis=1)  # just inside each interval's start, then its end
    n = len(h)
    e = eps[:, None, None]
    lo = (near[:n] - at_nodes[:-1]) / e
    hi = (at_nodes[1:] - near[n:]) / e
    return np.stack([lo, hi], axis=1)


def grid_times(S: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Time at each grid point for constant S̈ per interval: Δt = 2ΔS / (√x_k + √x_k+1)."""
    v = np.sqrt(np.maximum(x, 0.0))
    den = v[:-1] + v[1:]
    with np.errstate(divide="ignore"):
        dt = np.where(den > 0, 2.0 * np.diff(S) / den, np.inf)
    return np.concatenate([[0.0], np.cumsum(dt)])


def _forward(
    pd: PathDynamics, x0: float, x_top: np.ndarray, level: float | None = None
) -> tuple[np.ndarray, int]:
    """Largest admissible S̈ from x0 (eq 22); returns the pass and the index where it failed (-1).

    ``level``: a constant x_top at or under the eq-17 bound, where the pass may stop early.
    """
    lvl = math.inf if level is None else float(level)
    h2 = 2.0 * np.diff(pd.S)
    top = np.asarray(x_top, dtype=float)
    return extreme_pass(pd.a, pd.b, pd.c, pd.tau_max, h2, top, float(x0), lvl)


def _backward(
    pd: PathDynamics, xn: float, x_top: np.ndarray, level: float | None = None
) -> tuple[np.ndarray, int]:
    """Smallest admissible S̈ back from xn (eq 23); S decreases. ``level`` as in _forward.

    With u → −u and a → −a the backward pass is the forward one on the reversed grid.
    """
    lvl = math.inf if level is None else float(level)
    r = slice(None, None, -1)
    h2 = 2.0 * np.diff(pd.S)[r]
    top = np.asarray(x_top, dtype=float)[r]
    xs, k = extreme_pass(-pd.a[r], pd.b[r], pd.c[r], pd.tau_max, h2, top, float(xn), lvl)
    return xs[r], (pd.n - k if k >= 0 else -1)


def _pass_under(
    pd: PathDynamics, x0: float, top: np.ndarray, forward: bool
) -> tuple[np.ndarray, int]:
    """The forward (eq 22) or backward (eq 23) pass under a ``top`` that may dip (a local
    slow-down): where the top falls faster than the pass can brake, the pass restarts on the top
    there; the other pass, which meets the dip from its far side, brakes into it, and the
    pointwise minimum keeps that one. Returns the pass and the index of a failure the top does
    not explain (−1 when none)."""
    n = pd.n
    xs = np.full(n + 1, np.nan)
    lo, hi, x = 0, n, x0  # the grid still to run: [lo, hi]
    while True:
        sub = _sub_dynamics(pd, slice(lo, hi + 1))
        part, k = (_forward if forward else _backward)(sub, x, top[lo : hi + 1])
        xs[lo : hi + 1] = part
        if k < 0:
            return xs, -1
        j = lo + k
        prev = xs[j - 1] if forward else xs[j + 1]
        if not top[j] < prev:  # the top did not fall here: the torques fail on their own
            return xs, j
        x = float(top[j])
        xs[j] = x
        lo, hi = (j, hi) if forward else (lo, j)


def _sub_dynamics(pd: PathDynamics, sl: slice) -> PathDynamics:
    """The path dynamics on a slice of the grid."""
    ends = None if pd.ends is None else pd.ends[sl.start : sl.stop - 1]  # the intervals
    return PathDynamics(pd.S[sl], pd.a[sl], pd.b[sl], pd.c[sl], pd.tau_max, pd.theta[sl],
                        pd.f_sp[sl], pd.f_sh[sl], ends, pd.curvature_steps)  # fmt: skip


def plan_paper(
    pd: PathDynamics,
    speed_cap: float | None,
    v0: float = 0.0,
    vn: float = 0.0,
    *,
    x_top: np.ndarray | None = None,
) -> PlanResult:
    """The paper's planner: constant speed from eq 17 (and the cap), forward pass from v0 at the
    largest admissible S̈ (eq 22), backward pass from vn at the smallest (eq 23), pointwise minimum.

    ``x_top``: an optional bound on Ṡ² per grid point (nan: none) under the constant level, where
    the scanner needs the spot slower (:mod:`mmlib.stages.slowdown`); the level stays v_const.
    """
    x_lim = pd.limit_curve()
    cap2 = math.inf if speed_cap is None else float(speed_cap) ** 2
    x_const = min(float(np.min(x_lim)), cap2)  # eq 17 and the process speed cap
    empty = np.full(pd.n + 1, np.nan)

    def fail(msg: str, xf=empty, xb=empty) -> PlanResult:
        return PlanResult(
            PlanStatus.INFEASIBLE, msg, "paper", pd.S, empty, x_lim, xf, xb, 0.0, speed_cap
        )

    if not math.isfinite(x_const):
        return fail("the path sets no speed limit and no speed cap was given")
    if x_const <= 1e-12:
        k = int(np.argmin(x_lim))
        return fail(
            f"torque limits allow no constant speed at S = {pd.S[k] * 1e3:.1f} mm: smooth the "
            "path there (knots farther apart) or raise the torque limits or alpha"
        )
    top = np.full(pd.n + 1, x_const)
    if x_top is not None and np.any(np.asarray(x_top) < x_const):  # a local slow-down
        top = np.minimum(top, np.where(np.isnan(x_top), np.inf, x_top))
        xf, kf = _pass_under(pd, v0**2, top, forward=True)
        xb, kb = _pass_under(pd, vn**2, top, forward=False)
    else:
        xf, kf = _forward(pd, v0**2, top, x_const)
        xb, kb = _backward(pd, vn**2, top, x_const)
    if kf >= 0 or kb >= 0:
        k = kf if kf >= 0 else kb
        msg = f"no admissible acceleration at S = {pd.S[k] * 1e3:.1f} mm within the torque limits"
        return fail(f"{msg}: smooth the path there or raise the torque limits", xf, xb)
    x = np.minimum(np.minimum(xf, xb), top)
    x[0], x[-1] = v0**2, vn**2
    t = grid_times(pd.S, x)
    if not np.isfinite(t[-1]):
        return fail("the speed profile stops inside the path: the torque limits are too low")
    for arr in (x, xf, xb, t):
        arr.setflags(write=False)
    return PlanResult(
        PlanStatus.OK, "", "paper", pd.S, x, x_lim, xf, xb, math.sqrt(x_const), speed_cap, t
    )
