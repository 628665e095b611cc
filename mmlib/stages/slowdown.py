"""The local slow-down: where the scanner's own limits cannot hold the spot at the process speed.

Timing ``spot`` moves the spot along P at v_const. At a cusp the spot reverses within one micro
period while the arm glides past, so the micro's velocity jumps by up to 2·v_const and the
galvo servo of [P1] (0.000646 θ̈m + 1.61865 θ̇m + 1000 θm = 1457 um, docs/interfaces.md) needs
a command impulse that grows with the speed; past ±10 V it saturates and the spot leaves P.

The voltage the plan needs is the controller's feedforward (the servo's inverse on the wanted
mirror angles, eq 26) with the arm exactly on its plan, before the online correction of its
error (eq 25). Where it
exceeds ``VOLTAGE_RESERVE`` × the limit (the rest is kept for that correction, as α keeps a
share of the torques, eq 11), the spot's speed is bounded there by a smooth dip: Ṡ² ≤ v_floor² /
b(s) with b a C2 bump (1 over the span, 0 a ramp's length away), v_floor the local speed times
the factor that brings the voltage's speed-dependent part (θ̇m and θ̈m terms) under the
limit. The planner then brakes into the dip and accelerates out of it within its torque limits;
the round repeats while any span is still over (a deeper dip where needed). ``power_rel`` =
spot speed ÷ v_const follows the slowed spot (energy per length kept).

The field is not a speed matter: the planned micro offset P(s) − P_M(σ(s)) depends on s only,
so a contour that takes the micro out of its field needs knots, not a slower spot.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mmlib.model.params import RobotParams
from mmlib.model.scanner import Servos, nominal_servos
from mmlib.stages.micro import Trajectory
from mmlib.stages.planner import PlanResult
from mmlib.stages.simulate import TargetFn, planned_commands

VOLTAGE_RESERVE = 0.8  # share of ±10 V the plan may use; the rest for the online correction
MAX_ROUNDS = 6  # rounds of deeper dips before the slow-down gives up (the status then says)
CORE_PAD_M = 0.5e-3  # the dip's floor extends this far beyond the rows over the limit
RAMP_M = 5e-3  # the dip's C2 flank, each side: the planner brakes harder where the torques allow
MIN_FACTOR = 0.05  # a dip lowers the local speed at most to this share per round
SPAN_GAP_M = 2e-3  # rows over the limit closer than this are one span
SLOW_SHARE = 0.99  # a slowed span: where the planned spot speed is under this share of v_const


def _bump(s: np.ndarray, a: float, b: float) -> np.ndarray:
    """1 on [a, b], 0 beyond a ramp's length, the quintic smoothstep between (C2)."""
    d = np.maximum(a - s, s - b) / RAMP_M
    x = np.clip(1.0 - d, 0.0, 1.0)
    return x * x * x * (10 - 15 * x + 6 * x * x)


@dataclass(frozen=True)
class Dip:
    """One bound on the spot's speed around the span [s0, s1] (m of the plan's s)."""

    s0: float
    s1: float
    v_floor: float  # m/s
    u_peak_V: float  # the planned voltage that asked for it

    def x_top(self, s: np.ndarray) -> np.ndarray:
        """The bound on ṡ² (inf far from the span)."""
        b = _bump(s, self.s0 - CORE_PAD_M, self.s1 + CORE_PAD_M)
        with np.errstate(divide="ignore"):
            return np.where(b > 0, self.v_floor**2 / np.maximum(b, 1e-300), np.inf)


def x_top(dips: list[Dip] | tuple[Dip, ...], s: np.ndarray) -> np.ndarray:
    """All dips' bound on ṡ² at the grid s (nan where none binds: the planner's convention)."""
    out = np.full(len(s), np.inf)
    for d in dips:
        out = np.minimum(out, d.x_top(s))
    return np.where(np.isfinite(out), out, np.nan)


def _spans(rows: np.ndarray, s: np.ndarray) -> list[np.ndarray]:
    """Rows over the limit grouped into spans of nearby arc length."""
    if len(rows) == 0:
        return []
    cut = np.flatnonzero(np.diff(s[rows]) > SPAN_GAP_M) + 1
    return np.split(rows, cut)


def new_dips(
    u: np.ndarray, theta_m_deg: np.ndarray, s: np.ndarray, speed: np.ndarray, servos: Servos,
    limit_V: float,
) -> list[Dip]:  # fmt: skip
    """A dip for each span where |u| exceeds the reserve: the floor is the local speed times the
    share that brings the speed-dependent part of u under the reserve (the static part k θ / g k
    does not change with speed; the θ̇ term scales with it, the corner impulse of θ̈ too, the
    curvature part of θ̈ with its square, so this share is enough or more)."""
    allowed = VOLTAGE_RESERVE * limit_V
    a = np.abs(u)
    over = (a[:, 0] > allowed) | (a[:, 1] > allowed)  # per column: any(axis=1) costs 10× this
    dips: list[Dip] = []
    if not over.any():
        return dips
    static = np.column_stack([theta_m_deg[:, c] / sv.gain_deg_per_V for c, sv in enumerate(servos)])
    for rows in _spans(np.flatnonzero(over), s):
        dyn = u[rows] - static[rows]  # u = static + f·dyn at the share f of the speed
        room = np.maximum(allowed - np.sign(dyn) * static[rows], 0.0)
        over_here = (np.abs(u[rows]) > allowed) & (room > 0)  # room 0: the field, not speed
        if not np.any(over_here):
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            share = np.where(over_here, room / np.abs(dyn), 1.0)
        f = float(np.clip(np.min(share) * 0.98, MIN_FACTOR, 0.98))
        v = float(np.max(speed[rows]))
        peak = float(np.max(np.abs(u[rows])))
        dips.append(Dip(float(s[rows[0]]), float(s[rows[-1]]), f * v, peak))
    return dips


@dataclass(frozen=True)
class SlowDown:
    """What the slow-down did: its dips, rounds, and the planned voltage before and after."""

    dips: tuple[Dip, ...] = ()
    rounds: int = 0
    converged: bool = True
    u_before_V: float = 0.0
    u_after_V: float = 0.0
    limit_V: float = 10.0
    spans: tuple[tuple[float, float, float], ...] = field(default=())  # (s0, s1, v_min)

    def notes(self, v_const: float, at: Callable[[np.ndarray], np.ndarray]) -> list[str]:
        """One line per slowed span, for the command line."""
        out = []
        for a, b, vmin in self.spans:
            x, y = at(np.array([0.5 * (a + b)]))[0] * 1e3
            out.append(f"the spot slows to {vmin:.3f} m/s ({vmin / v_const * 100:.0f} % of "
                       f"v_const) around ({x:.1f}, {y:.1f}) mm, s = {a * 1e3:.1f}–{b * 1e3:.1f} "
                       f"mm: the galvo would need {self.u_before_V:.1f} V of its "
                       f"±{self.limit_V:g} V there at v_const (power follows)")  # fmt: skip
        if not self.converged:
            out.append("the slow-down did not bring the galvo under its limit everywhere")
        return out

    def report(
        self, v_const: float, at: Callable[[np.ndarray], np.ndarray] | None = None
    ) -> dict[str, object]:
        """The summary's entries: where the spot was slowed and how much."""
        out = []
        for a, b, vmin in self.spans:
            item: dict[str, object] = {
                "s_m": [round(a, 6), round(b, 6)],
                "min_speed_m_s": round(vmin, 6),
                "min_share": round(vmin / v_const, 4) if v_const > 0 else None,
            }
            if at is not None:
                x, y = at(np.array([0.5 * (a + b)]))[0] * 1e3
                item["at_mm"] = [round(float(x), 2), round(float(y), 2)]
            out.append(item)
        return {
            "slowdowns": out,
            "slowdown_rounds": self.rounds,
            "slowdown_converged": self.converged,
            "planned_voltage_max_V": round(self.u_after_V, 4),
            "planned_voltage_unslowed_V": round(self.u_before_V, 4),
            "planned_voltage_allowed_V": round(VOLTAGE_RESERVE * self.limit_V, 4),
        }


def slowed_spans(
    s: np.ndarray, speed: np.ndarray, v_const: float, dips: tuple[Dip, ...]
) -> tuple[tuple[float, float, float], ...]:
    """The arc-length spans around the dips where the planned spot runs under SLOW_SHARE of
    v_const, with the lowest speed in each (the ramps at a contour's ends are not dips)."""
    slow = speed < SLOW_SHARE * v_const
    edges = np.flatnonzero(np.diff(np.concatenate([[0], slow.astype(int), [0]])))
    out = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        lo, hi = float(s[a]), float(s[b - 1])
        near = [d for d in dips if d.s0 <= hi + RAMP_M and d.s1 >= lo - RAMP_M]
        if not near:
            continue
        # the lowest speed at the dips' floors (not at a ramp from rest the span may reach)
        core = np.zeros(b - a, dtype=bool)
        for d in near:
            core |= (s[a:b] >= d.s0 - CORE_PAD_M) & (s[a:b] <= d.s1 + CORE_PAD_M)
        v = speed[a:b][core] if np.any(core) else speed[a:b]
        out.append((lo, hi, float(np.min(v))))
    return tuple(out)


def slow_down(
    plan: PlanResult,
    traj: Trajectory,
    grid_s: np.ndarray,
    replan: Callable[[np.ndarray], PlanResult],
    build: Callable[[PlanResult], Trajectory],
    robot: RobotParams,
    v_const: float,
    target_at: TargetFn | None = None,
    max_duration_s: float = math.inf,
) -> tuple[PlanResult, Trajectory, SlowDown]:
    """Plan, check the voltage, dip where it is over, plan again (see the module docstring).
    ``grid_s``: the planning grid in the spot's arc length; ``replan(x_top)`` the planner with a
    bound on ṡ² there; ``build(plan)`` its trajectory; ``target_at(s)`` the contour (the
    controller's exact target between samples). A replan that fails, or would take longer than
    ``max_duration_s``, keeps the last plan (and the result says it did not converge). Where the
    mirror's static angle alone needs more than the reserve, the micro is outside its field:
    knots, not speed, are the cure, and no dip is made there."""
    servos = nominal_servos(robot.micro)
    lim = robot.micro.voltage_limit_V
    u = planned_commands(traj, robot, target_at)
    u0 = float(np.max(np.abs(u))) if len(u) else 0.0
    dips: list[Dip] = []
    rounds, converged = 0, True
    for _ in range(MAX_ROUNDS + 1):
        more = new_dips(u, traj.theta_m_deg, traj.s, traj.spot_speed, servos, lim)
        if not more:
            break
        if rounds == MAX_ROUNDS:
            converged = False
            break
        trial = replan(x_top([*dips, *more], grid_s))
        if not trial.ok or trial.duration > max_duration_s:
            converged = False
            break
        dips += more
        rounds += 1
        plan, traj = trial, build(trial)
        u = planned_commands(traj, robot, target_at)
    spans = slowed_spans(traj.s, traj.spot_speed, v_const, tuple(dips))
    u1 = float(np.max(np.abs(u))) if len(u) else 0.0
    return plan, traj, SlowDown(tuple(dips), rounds, converged, u0, u1, lim, spans)


__all__ = [
    "MAX_ROUNDS",
    "VOLTAGE_RESERVE",
    "Dip",
    "SlowDown",
    "new_dips",
    "slow_down",
    "slowed_spans",
    "x_top",
]
