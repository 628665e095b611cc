"""A laser job: every contour of a drawing marked in one continuous, simulated motion.

The chain: check each contour (reach, size, self-crossing; duplicates dropped and said,
crossings said) → order (:mod:`mmlib.stages.job_order`) → one path P through the contours and
their laser-off transitions (:mod:`mmlib.stages.job_path`) → split (the design's knot spacing;
a contour wider than the scan field, or one with knots set by hand, carries the knots its own
design has) → plan → micro plan → simulate, as :func:`mmlib.pipeline.run` does for one contour.

The plan is the time-optimal one under the torque limits with a bound on the spot's speed while
the laser is on: the marking level v_const (the lower of the process speed and eq 17's bound over
the marking stretches). The transitions are bounded by the torque limits and the field only, and
the spot meets each contour at the marking level (a flying start) unless the torques cannot bring
it there. With timing ``spot`` the bound is on the spot's speed along P; with ``paper`` on Ṡ.

``part_by_part_duration_s``: each contour planned alone from rest to rest as a one-contour run
plans it (:func:`mmlib.pipeline.plan_contour`: the same design parameters and planner), plus
rest-to-rest straight moves between them in the same order, all under the same drive limits as
the job, held on the sampled trajectories as the job's are.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mmlib.control import Cancel, Cancelled, Control, Progress
from mmlib.design import Design, Params, Planner, Timing
from mmlib.errors import UserInputError
from mmlib.model.dynamics import tip_accel_limit, tip_jerk_limit
from mmlib.model.params import RobotParams
from mmlib.pipeline import PipelineResult, automatic_knots, plan_contour, run
from mmlib.planning.planners import drive_limits, limited
from mmlib.result import Result, Status
from mmlib.stages.contour import Contour
from mmlib.stages.cut import is_hole, kerf_offset, with_leads
from mmlib.stages.elastic import elastic_summary
from mmlib.stages.flight import DEFAULT_ACCEL_M_S2, DEFAULT_SPEED_M_S
from mmlib.stages.job_order import Entries, Order, Visit, containers, order_job, travel_length
from mmlib.stages.job_path import JobPath, build_job_path
from mmlib.stages.knots import MIN_GAP_M, merge_knots
from mmlib.stages.layers import (
    LAYER_KEYS,
    Layer,
    LayerProcess,
    job_layers,
    process_of,
    process_speed_level,
)
from mmlib.stages.micro import Trajectory, plan_trajectory, spot_trajectory
from mmlib.stages.planner import PathDynamics, PlanResult, path_dynamics
from mmlib.stages.planner_jerk import DriveLimits, drive_summary, hold_on_trajectory
from mmlib.stages.planner_optimal import plan_optimal
from mmlib.stages.simulate import SimResult, simulate
from mmlib.stages.slowdown import SlowDown, slow_down
from mmlib.stages.split import EndCondition, Spline, SplitError, split_contour, unsplit
from mmlib.stages.timing import SpotPath, power_rel, spot_path
from mmlib.stages.workspace import (
    DEAD_ZONE_MARGIN_M,
    check_field,
    geometry_problem,
    geometry_suspects,
)

MIN_CONTOUR_M = 1e-3  # shorter than this is a dot, not a contour to mark
DUPLICATE_TOL_M = 1e-6
FIELD_REFINE_ROUNDS = 12  # rounds of knots added where the micro would leave its field
MAX_JOB_DURATION_S = 300.0  # 3 M micro periods: beyond this the arrays outgrow a shared machine


def _switch_speed(params: Params) -> float:
    """The spot's speed at the laser switches: the process speed, or a default without one."""
    return params.speed_cap_m_s if params.speed_cap_m_s is not None else DEFAULT_SPEED_M_S


def _drawing_accel(contours: list[Contour], robot: RobotParams) -> float:
    """The arm's acceleration at the drawing's centre, the least over four directions (m/s²):
    what the order assumes of every flight."""
    mid = np.mean([c.points.mean(axis=0) for c in contours], axis=0)
    dirs = np.array([[1.0, 0.0], [0.0, 1.0], [0.7071, 0.7071], [0.7071, -0.7071]])
    got = [tip_accel_limit(mid, u, robot.macro) for u in dirs]
    good = [g for g in got if math.isfinite(g) and g > 0]
    return min(good) if good else DEFAULT_ACCEL_M_S2


class JobError(UserInputError):
    """A drawing that cannot be a job; the message names the contour and why."""


@dataclass(frozen=True)
class JobResult(Result):
    status: Status  # (made with a status word or a Status: a Status once made)
    message: str
    contours: tuple[Contour, ...] = field(compare=False)
    visits: tuple[Visit, ...] = field(compare=False)
    notes: tuple[str, ...] = ()
    entries: str = Entries.AUTO.value  # how the entries were chosen
    path: JobPath | None = field(default=None, compare=False)
    plan: PlanResult | None = field(default=None, compare=False)
    traj: Trajectory | None = field(default=None, compare=False)  # s: along the job's P
    sim: SimResult | None = field(default=None, compare=False)
    v_const: float = 0.0  # the job's marking level: the highest contour's (power_rel's 1)
    levels: tuple[float, ...] = ()  # each marked contour's level, in marking order (m/s)
    n_knots: int = 0
    knots_s: np.ndarray | None = field(default=None, compare=False)  # along the job's P (m)
    part_by_part_s: float = math.nan
    slowdown: SlowDown | None = field(default=None, compare=False)  # timing spot's local dips
    timings_ms: dict[str, float] = field(default_factory=dict, compare=False)
    summary: dict[str, Any] = field(default_factory=dict, compare=False)
    layers: tuple[Layer, ...] = ()  # the job's layers with their processes, in file order

    def export_traj(self) -> Trajectory | None:
        """The trajectory as the job CSV has it: s_m along the contour (or transition) worked."""
        if self.traj is None or self.path is None:
            return None
        local = self.path.local_s(self.traj.s)
        local.setflags(write=False)
        return dataclasses.replace(self.traj, s=local)


# --- the checks ----------------------------------------------------------------------------------
def _where(c: Contour) -> str:
    lo, hi = c.points.min(axis=0), c.points.max(axis=0)
    x, y = 0.5 * (lo + hi) * 1e3
    return f"centred at ({x:.1f}, {y:.1f}) mm"


def check_contours(contours: list[Contour], robot: RobotParams) -> None:
    """JobError naming the first contour that cannot be marked (index, where, why)."""
    suspect = geometry_suspects(contours, robot)  # the whole drawing screened at once
    for i, c in enumerate(contours):
        if c.length < MIN_CONTOUR_M:
            raise JobError(
                f"contour {i} ({_named(c)}) is too small: {c.length * 1e3:.3f} mm long, a job "
                f"marks contours of at least {MIN_CONTOUR_M * 1e3:g} mm (--min-length skips "
                "shorter ones)"
            )
        bad = geometry_problem(c, robot) if suspect[i] else None
        if bad is not None:
            raise JobError(f"contour {i} ({_named(c)}): {bad[1]}")


def _canonical(c: Contour) -> np.ndarray:
    """The points in an order independent of where a loop starts and which way it runs."""
    p = c.points
    return p[np.lexsort((p[:, 1], p[:, 0]))]


def duplicates(contours: list[Contour]) -> list[tuple[int, int]]:
    """(kept, dropped) pairs of contours with the same points (a loop from anywhere, either way),
    found by a key of their sorted points on a 1 µm grid."""
    seen: dict[tuple[bool, bytes], int] = {}
    out = []
    for i, c in enumerate(contours):
        key = (c.closed, np.round(_canonical(c) / DUPLICATE_TOL_M).astype(np.int64).tobytes())
        if key in seen:
            out.append((seen[key], i))
        else:
            seen[key] = i
    return out


def _segments_cross(p: np.ndarray, q: np.ndarray) -> np.ndarray | None:
    """A point where a segment of polyline p crosses one of q (None if none)."""
    a, b = p[:-1], p[1:]
    c, d = q[:-1], q[1:]
    r, s = b - a, d - c
    den = r[:, None, 0] * s[None, :, 1] - r[:, None, 1] * s[None, :, 0]
    ca = c[None, :, :] - a[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ca[..., 0] * s[None, :, 1] - ca[..., 1] * s[None, :, 0]) / den
        u = (ca[..., 0] * r[:, None, 1] - ca[..., 1] * r[:, None, 0]) / den
    hit = (np.abs(den) > 1e-18) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    if not np.any(hit):
        return None
    i, _ = np.argwhere(hit)[0]
    return a[i] + t[tuple(np.argwhere(hit)[0])] * r[i]


def overlaps(contours: list[Contour]) -> list[tuple[int, int, np.ndarray]]:
    """Pairs of contours that cross or touch, with one point where they do."""
    if len(contours) < 2:
        return []
    lo = np.array([c.points.min(axis=0) for c in contours])
    hi = np.array([c.points.max(axis=0) for c in contours])
    # the pairs whose boxes meet, all at once (a Python loop over every pair is quadratic)
    meet = np.ones((len(contours), len(contours)), dtype=bool)
    for c in (0, 1):
        meet &= (lo[:, None, c] <= hi[None, :, c]) & (lo[None, :, c] <= hi[:, None, c])
    out = []
    for i, j in zip(*np.nonzero(np.triu(meet, 1)), strict=True):
        x = _segments_cross(contours[i].path_points, contours[j].path_points)
        if x is not None:
            out.append((int(i), int(j), x))
    return out


OVERLAPS_NAMED = 3  # more crossing pairs than this are one note with their count


def overlap_notes(pairs: list[tuple[int, int, np.ndarray]], ids: list[int]) -> list[str]:
    """The notes on contours that cross or touch (``ids``: each checked contour's number): one
    per pair, or one for them all when there are more than OVERLAPS_NAMED (a drawing of parts
    that touch would bury the other notes)."""

    def at(x: np.ndarray) -> str:
        return f"({x[0] * 1e3:.1f}, {x[1] * 1e3:.1f}) mm"

    if len(pairs) <= OVERLAPS_NAMED:
        return [f"contours {ids[i]} and {ids[j]} cross or touch at {at(x)}: both are marked, "
                "the crossing twice" for i, j, x in pairs]  # fmt: skip
    named = ", ".join(f"{ids[i]} and {ids[j]} at {at(x)}" for i, j, x in pairs[:OVERLAPS_NAMED])
    return [f"{len(pairs)} pairs of contours cross or touch (contours {named}, and "
            f"{len(pairs) - OVERLAPS_NAMED} more): each is marked, each crossing twice"]  # fmt: skip


def _path_reach_problem(jp: JobPath, robot: RobotParams) -> str:
    lo, hi = robot.macro.reach_m
    s = jp.contour.resample(1e-3)
    p = jp.contour.at(s)
    r = np.hypot(p[:, 0], p[:, 1])
    bad = (r > hi) | (r < lo + DEAD_ZONE_MARGIN_M)
    if not np.any(bad):
        return ""
    k = int(np.argmax(bad))
    return f"{_piece_name(jp, s[k], 'passes')} out of the arm's reach at ({p[k, 0] * 1e3:.1f}, " \
        f"{p[k, 1] * 1e3:.1f}) mm (radius {r[k] * 1e3:.1f} mm): move the drawing"  # fmt: skip


def _blamed(jp: JobPath, a: float, b: float) -> float:
    """Where along [a, b] of P to name a problem: on the first contour the span meets (a span
    that begins on a run-up or transition is the contour's: it is the marking that needs the
    micro), else at a."""
    hit = np.flatnonzero(jp.on & (jp.starts < b) & (jp.ends > a))
    return max(a, float(jp.starts[hit[0]]) + 1e-6) if len(hit) else a  # 1 µm in: on the contour


def _piece_name(jp: JobPath, s: float, verb: str) -> str:
    k = int(jp.piece(np.array([s]))[0])
    if jp.on[k]:
        return f"contour {int(jp.ids[k])} {verb}"
    if k == 0:
        return f"the run-up to contour {int(jp.ids[1])} {verb}"
    if k + 1 == len(jp.ids):
        return f"the run-out after contour {int(jp.ids[k - 1])} {verb}"
    a, b = int(jp.ids[k - 1]), int(jp.ids[k + 1])
    return f"the transition from contour {a} to contour {b} {verb}"


# --- the chain -----------------------------------------------------------------------------------
# the paper's planner holds one level of eq 17 along the whole path (forward and backward passes,
# eqs 22-23): a job's laser-off transitions between contours would be held to that marking level
PAPER_PLANNER_NOTE = (
    "the job is planned time-optimally whatever the design's planner: the paper's planner holds "
    "one speed level along the whole path and cannot fly the laser-off moves between contours "
    "faster; the part-by-part baseline uses the design's planner"
)


def plan(
    design: Design,
    robot: RobotParams | None = None,
    *,
    baseline: PipelineResult | None = None,
    progress: Progress | None = None,
    cancel: Cancel | None = None,
) -> Result:
    """What is designed, planned: a design of several contours as one job
    (:func:`plan_design`), one of one contour by the pipeline with its unsplit baseline
    (:func:`mmlib.pipeline.run`, reusing ``baseline`` when it is still the same)."""
    if design.is_job:
        return plan_design(design, robot, progress=progress, cancel=cancel)
    return run(
        design, robot, with_baseline=True, baseline=baseline, progress=progress, cancel=cancel
    )


def plan_design(
    design: Design,
    robot: RobotParams | None = None,
    *,
    progress: Progress | None = None,
    cancel: Cancel | None = None,
) -> JobResult:
    """:func:`plan_job` on a design's contours with its order, entries, layers and the knots
    set by hand on each contour (the others automatic)."""
    return plan_job(
        list(design.contours),
        design.params,
        robot,
        order=design.order,
        knots=design.knots_by_contour(),
        entries=design.entries,
        layers=design.layers,
        progress=progress,
        cancel=cancel,
    )


def plan_job(
    contours: list[Contour],
    params: Params,
    robot: RobotParams | None = None,
    *,
    order: Order | str = Order.AUTO,
    knots: Mapping[int, Sequence[float]] | None = None,
    entries: Entries | str = Entries.AUTO,
    layers: Sequence[Layer] = (),
    progress: Progress | None = None,
    cancel: Cancel | None = None,
) -> JobResult:
    """Plan and simulate the job (see the module docstring). Bad contours raise JobError; a plan
    that fails is a result with a status and a message. ``knots``: for a contour index, its own
    knots (arc lengths along the drawn contour, as a one-contour design has them), used along
    that contour instead of the automatic ones (the transitions keep theirs). ``entries``:
    where each contour is entered (:class:`mmlib.stages.job_order.Entries`). ``layers``: the
    process of each layer the contours are on (:mod:`mmlib.stages.layers`; a layer not given
    has the default process): its speed and power, passes, priority, on/off, kerf and leads."""
    base = robot or RobotParams()
    rb = params.robot(base)
    ctl = Control(progress, cancel)
    t0 = time.perf_counter()
    tm: dict[str, float] = {}
    if not contours:
        raise JobError("the drawing holds no contours")
    table, procs, notes, kerfed, contours, keep = _prepared(contours, rb, layers)
    notes.extend(overlap_notes(overlaps([contours[k] for k in keep]), keep))
    if params.planner is not Planner.OPTIMAL:
        notes.append(PAPER_PLANNER_NOTE)
    ta = time.perf_counter()
    visits = _layered_visits(kerfed, keep, procs, params, rb, order, entries)
    tm["order"] = (time.perf_counter() - ta) * 1e3
    caps = [_cap(q, params) for q in procs]
    powers = [q.power_rel for q in procs]
    res = _Job(contours, visits, params, rb, ctl, tuple(notes), dict(knots or {}),
               caps, powers).run(tm)  # fmt: skip
    tm["total"] = (time.perf_counter() - t0) * 1e3
    res = dataclasses.replace(res, timings_ms=tm, entries=Entries(entries).value, layers=table)
    return dataclasses.replace(res, summary=job_summary(res, params, rb))


def _prepared(contours: list[Contour], rb: RobotParams, layers: Sequence[Layer], check=True):
    """The job's layers, each contour's process, the notes so far, the contours kerf-offset
    (what the order sees), the contours as marked (with their leads) and the indices of those
    marked (not a repeat, not on a layer that is off); ``check``: the kerfed contours checked
    (JobError naming one that cannot be marked)."""
    table = job_layers(contours, layers)
    procs = [process_of(table, c.layer) for c in contours]
    notes: list[str] = []
    kerfed = _kerfed(contours, procs, notes)
    if check:  # (before the leads: a loop with leads passes its start twice, on purpose)
        check_contours(kerfed, rb)
    marked = [with_leads(c, q.lead_in_m, q.lead_out_m, h)
                for c, q, h in zip(kerfed, procs, _holes(contours), strict=True)]  # fmt: skip
    dropped = {b for _, b in duplicates(marked)}
    for a, b in duplicates(marked):
        notes.append(f"contour {b} is a duplicate of contour {a} ({_where(marked[a])}): "
                     "marked once")  # fmt: skip
    off = [i for i, q in enumerate(procs) if not q.enabled]
    if len(off) == len(contours):
        raise JobError("every layer of the drawing is off: nothing to mark")
    for layer in table:
        ids = [i for i in off if marked[i].layer == layer.name]
        if ids:
            notes.append(f"layer {layer.shown} is off: {_plural(len(ids), 'contour')} "
                         f"({_ids(ids)}) not marked")  # fmt: skip
    keep = [i for i in range(len(contours)) if i not in dropped and i not in set(off)]
    return table, procs, notes, kerfed, marked, keep


def job_visits(
    contours: list[Contour],
    params: Params,
    robot: RobotParams | None = None,
    *,
    order: Order | str = Order.AUTO,
    entries: Entries | str = Entries.AUTO,
    layers: Sequence[Layer] = (),
    checked: bool = False,
) -> list[Visit]:
    """The visits :func:`plan_job` plans the job with (its order, entries and passes), without
    planning it: a fraction of a second, what a preview of the job shows before its plan
    (``checked``: the contours passed :func:`check_contours` already)."""
    if not contours:
        return []
    rb = params.robot(robot or RobotParams())
    _, procs, _, kerfed, _, keep = _prepared(contours, rb, layers, check=not checked)
    return _layered_visits(kerfed, keep, procs, params, rb, order, entries)


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _ids(ids: Sequence[int], limit: int = 8) -> str:
    shown = ", ".join(str(i) for i in ids[:limit])
    return shown + (f" and {len(ids) - limit} more" if len(ids) > limit else "")


def _cap(q: LayerProcess, params: Params) -> float | None:
    """The speed a layer's contours are marked at (None: no cap)."""
    return q.speed_m_s if q.speed_m_s is not None else params.speed_cap_m_s


def _holes(contours: list[Contour]) -> list[bool]:
    """Which contours are holes: inside an odd number of others."""
    return [is_hole(len(inside)) for inside in containers(contours)]


def _kerfed(contours: list[Contour], procs: list[LayerProcess], notes: list[str]):
    """Each contour offset by half its layer's kerf into the scrap (:mod:`mmlib.stages.cut`),
    the nesting from the drawn contours."""
    if not any(q.kerf_m > 0 for q in procs):
        return contours
    holes = _holes(contours)
    out = []
    for i, (c, q) in enumerate(zip(contours, procs, strict=True)):
        try:
            out.append(kerf_offset(c, q.kerf_m / 2, holes[i]))
        except ValueError as e:
            raise JobError(f"contour {i} ({_named(c)}): {e}: lower the layer's kerf") from None
    kerfed = [i for i, q in enumerate(procs) if q.kerf_m > 0 and contours[i].closed]
    n_holes = sum(holes[i] for i in kerfed)
    notes.append(f"kerf offset on {_plural(len(kerfed), 'contour')}: "
                 f"{_plural(len(kerfed) - n_holes, 'part')} outward, "
                 f"{_plural(n_holes, 'hole')} inward")  # fmt: skip
    return out


def _named(c: Contour) -> str:
    """Where a contour is, and the drawing's entity it came from when it has one."""
    return f"{c.source}, {_where(c)}" if c.source else _where(c)


def _layered_visits(contours, keep, procs, params, rb, order, entries) -> list[Visit]:
    """The marking order: the layers by priority (lower first), each in the job's order (of
    the contours without their leads, which keeps them closed: holes before their parts); a
    contour with leads from its drawn start the drawn way round; each repeated for its layer's
    passes."""
    out: list[Visit] = []
    for prio in sorted({procs[i].priority for i in keep}):
        group = [i for i in keep if procs[i].priority == prio]
        sub = [contours[k] for k in group]
        got = order_job(sub, order, _switch_speed(params), _drawing_accel(sub, rb), entries)
        for v in got:
            i = group[v.index]
            led = procs[i].lead_in_m > 0 or procs[i].lead_out_m > 0
            visit = Visit(i, 0.0, False) if led else Visit(i, v.entry_s, v.reverse)
            out.extend([visit] * procs[i].passes)
    return out


@dataclass(frozen=True)
class _Layout:
    """The job's geometry: P, its knots and split, the path dynamics and the marking bound."""

    jp: JobPath
    knots: np.ndarray
    spline: Spline
    path: SpotPath | None
    pd: PathDynamics
    top: np.ndarray  # the marking bound on ṡ² (NaN: free)
    levels2: np.ndarray  # each marked contour's level², in marking order


SLOW_SHARE = 1e-3  # a contour marked this share under the process speed is held back


class _Job:
    def __init__(self, contours, visits, params: Params, robot: RobotParams, ctl: Control, notes,
                 knots: dict[int, Sequence[float]], caps: Sequence[float | None] | None = None,
                 powers: Sequence[float] | None = None):  # fmt: skip
        self.contours, self.visits, self.p, self.robot, self.ctl = (
            contours, visits, params, robot, ctl)  # fmt: skip
        self.notes = notes
        self.knots = knots
        n = len(contours)
        self.caps = list(caps) if caps is not None else [params.speed_cap_m_s] * n
        self.powers = list(powers) if powers is not None else [1.0] * n

    def caps2(self, jp: JobPath) -> np.ndarray:
        """Each piece of P's bound on the spot's speed², its contour's layer's (inf: none)."""
        out = np.full(len(jp.on), math.inf)
        for k in np.flatnonzero(jp.on):
            cap = self.caps[int(jp.ids[k])]
            out[k] = math.inf if cap is None else cap**2
        return out

    def _power(self, jp: JobPath, levels2: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Each piece's reference speed and power: a layer's full power at the highest speed
        its contours are marked at, following the speed below it (the same energy per length
        over the layer); None when no layer sets a speed or power (the job-wide level)."""
        if all(c == self.p.speed_cap_m_s for c in self.caps) and all(w == 1.0 for w in self.powers):
            return None
        on = np.flatnonzero(jp.on)
        layer = {int(k): self.contours[int(jp.ids[k])].layer for k in on}
        top: dict[str, float] = {}
        for j, k in enumerate(on):
            top[layer[int(k)]] = max(top.get(layer[int(k)], 0.0), float(levels2[j]))
        ref = np.ones(len(jp.on))
        full = np.zeros(len(jp.on))
        for k in on:
            ref[k] = math.sqrt(top[layer[int(k)]]) or 1.0
            full[k] = self.powers[int(jp.ids[k])]
        return ref, full

    def result(self, status: Status | str, message: str, **parts: Any) -> JobResult:
        return JobResult(Status(status), message, tuple(self.contours), tuple(self.visits), self.notes,
                         **parts)  # fmt: skip

    def _split(self, P: Contour, knots: np.ndarray):
        """P_M through ``knots``, the spot timing's map, and the field check along it."""
        p = self.p
        knots = _distinct_knots(P, knots)
        spline = split_contour(P, knots, EndCondition.NATURAL) if p.split else unsplit(P)
        path = spot_path(P, spline) if p.split and p.timing is Timing.SPOT else None
        fc = None
        if p.split:
            to_S = path.S_of if path is not None else None
            fc = check_field(P, spline, self.robot, p.field_margin_m, s_to_S=to_S)
        return spline, path, fc

    def run(self, tm: dict[str, float]) -> JobResult:
        try:
            return self._run(tm)
        except Cancelled:
            return self.result("cancelled", "cancelled before the job was planned")

    def _path(self) -> JobPath | JobResult:
        """P: the contours in order with their transitions, checked for the arm's reach."""
        robot = self.robot
        jp = build_job_path(self.contours, self.visits, _switch_speed(self.p),
                            lambda q, u: tip_accel_limit(q, u, robot.macro),
                            lambda q, u: tip_jerk_limit(q, u, robot.macro))  # fmt: skip
        far = _path_reach_problem(jp, robot)
        return self.result("unreachable", far, path=jp) if far else jp

    def _layout(self, jp: JobPath, from_entry: frozenset[int] = frozenset()) -> _Layout | JobResult:
        """P's knots, the split and field check, the path dynamics and each contour's marking
        level (``from_entry``: contours given their own design's knots placed from where the
        job enters them; a wide contour has its own design's knots anyway, from its drawn start
        unless it is one of these)."""
        p, robot = self.p, self.robot
        P = jp.contour
        field = min(robot.micro.field_half_m)
        try:
            knots, spline, path, fc = self._fitted(jp, from_entry, off_flights=True)
            if fc is not None and not fc.ok:  # the arm flies the spot's flights, as a last try
                knots, spline, path, fc = self._fitted(jp, from_entry, off_flights=False)
        except (SplitError, ValueError) as e:
            return self.result("invalid", f"the job's path cannot be split: {e}", path=jp)
        if fc is not None and not fc.ok:
            a, b = fc.intervals()[0]
            a = _blamed(jp, a, b)
            x, y = P.at(np.array([a]))[0] * 1e3
            return self.result("field", f"{_piece_name(jp, a, 'takes')} the micro out of its "
                               f"field at ({x:.1f}, {y:.1f}) mm (max offset "
                               f"{fc.max_offset_m * 1e3:.2f} mm, field ±{field * 1e3:.2f} mm{_less(p)}) "
                               f"around s = {a * 1e3:.0f}–{b * 1e3:.0f} mm of the job: add knots "
                               "(a smaller knot spacing) or split the contour", path=jp)  # fmt: skip
        pd, st, msg = path_dynamics(path or spline, robot.macro, p.grid_step_m,
                                    ends=drive_limits(p).active)  # fmt: skip
        if pd is None:
            return self.result(st.value, msg, path=jp)
        s_grid = pd.S if path is not None else spline.S_to_s(pd.S)
        top, levels2 = marking_levels(jp, s_grid, pd.limit_curve(), self.caps2(jp))
        return _Layout(jp, knots, spline, path, pd, top, levels2)

    def _fitted(self, jp: JobPath, from_entry: frozenset[int], off_flights: bool):
        """P's knots (without those inside the flights, ``off_flights``), the split through
        them and its field check, knots added where the micro would leave its field. A cubic
        spline is global: a knot added in one place moves the arm elsewhere, and a drawing
        entered at its drawn corners needed six rounds (21–35 mm parts, seed 2)."""
        p, robot, P = self.p, self.robot, jp.contour
        field = min(robot.micro.field_half_m)
        knots = automatic_knots(P, p, robot)
        if off_flights:
            knots = _off_flights(knots, jp)
        for v in self.visits:  # knots set by hand, or those of a contour's own design
            ks: Sequence[float] | np.ndarray | None = self.knots.get(v.index)
            c = self.contours[v.index]
            if ks is None and (v.index in from_entry or _wider_than_field(c, field)):
                ks = self._own_knots(c, v, jp, v.index in from_entry)
            if ks is not None:
                knots = with_contour_knots(knots, jp, self.contours, self.visits, v.index, ks)
        spline, path, fc = self._split(P, knots)
        for _ in range(FIELD_REFINE_ROUNDS):  # knots added where the micro would leave
            if fc is None or fc.ok:
                break
            knots = _refined(knots, fc.intervals())
            spline, path, fc = self._split(P, knots)
        return knots, spline, path, fc

    def _own_knots(self, c: Contour, v: Visit, jp: JobPath, from_entry: bool) -> np.ndarray:
        """A wide contour's own design's knots (drawn arc lengths): placed from its drawn start,
        or from the job's entry point (the design of the contour as the job marks it)."""
        if not from_entry:
            return automatic_knots(c, self.p, self.robot)
        pts = v.path(c)
        marked = Contour(pts[:-1], closed=True) if c.closed else Contour(pts)
        local = automatic_knots(marked, self.p, self.robot)
        sp = _span(jp, self.visits, v.index)
        assert sp is not None
        a, b, _ = sp
        return merge_knots(_from_job(c, v, a, b, a + local * (b - a) / marked.length), c.length)

    def _planned(self, lay: _Layout) -> PlanResult | JobResult:
        """The time-optimal plan along the layout's path, the marking stretches at their levels."""
        levels2 = lay.levels2
        level2 = float(np.max(levels2)) if len(levels2) else 0.0
        if not np.all(np.isfinite(levels2) & (levels2 > 0)) or level2 <= 0:
            k = int(np.argmin(np.where(np.isfinite(levels2), levels2, -1.0)))
            return self.result("infeasible", "the torque limits allow no marking speed on "
                               f"contour {int(lay.jp.ids[lay.jp.on][k])}", path=lay.jp)  # fmt: skip
        plan = _optimal(lay.pd, self.robot, lay.top)
        if not plan.ok:
            return self.result("infeasible", plan.message, path=lay.jp, plan=plan)
        return plan

    def _better_knots(self, lay: _Layout, plan: PlanResult) -> tuple[_Layout, PlanResult, Any]:
        """The layout with each slow contour (marked below the process speed) given the knots
        its own one-contour design places from where the job enters it, kept when the job gets
        shorter once both plans are held to the drive limits on their sampled trajectories
        (the plans alone can rank them the other way: a plan that passes the limits between
        its nodes is replanned slower). A closed contour's automatic knots depend on where it
        starts, and eq 17's bound at its features depends on the knots: knots placed from its
        drawn start, or P's knots on a contour narrower than the field, can fall on its
        corners and slow it down. It costs one more layout and plan, only for jobs with a slow
        contour; the slow ones are tried together. The third item: the chosen plan held
        (:meth:`_held`) where both were, else None."""
        caps2 = self.caps2(lay.jp)[lay.jp.on]
        if not np.any(np.isfinite(caps2)):
            return lay, plan, None
        low = lay.levels2 < caps2 * (1.0 - SLOW_SHARE) ** 2
        slow = [v.index for j, v in enumerate(self.visits) if low[j] and v.index not in self.knots]
        if not slow:
            return lay, plan, None
        trial = self._layout(lay.jp, frozenset(slow))
        better = None if isinstance(trial, JobResult) else self._planned(trial)
        if isinstance(trial, JobResult) or not isinstance(better, PlanResult):
            return lay, plan, None
        if plan.drive is not None and better.drive is not None:
            ours, theirs = self._held(lay, plan), self._held(trial, better)
            if theirs[0].duration < ours[0].duration:
                return trial, better, theirs
            return lay, plan, ours
        return (trial, better, None) if better.duration < plan.duration else (lay, plan, None)

    def _held(self, lay: _Layout, plan: PlanResult) -> tuple[PlanResult, Any, Any]:
        """The plan's sampled trajectory, the laser on it, slowed where the scanner cannot
        hold the spot and held to the drive limits (joins included): (plan, traj, slow-down)."""
        p, robot = self.p, self.robot
        jp, P, spline, path, pd, top = lay.jp, lay.jp.contour, lay.spline, lay.path, lay.pd, lay.top
        v_level = math.sqrt(float(np.max(lay.levels2)))
        if path is not None:
            traj = spot_trajectory(P, path, plan, robot)
        else:
            traj = plan_trajectory(P, spline, plan, robot, split=p.split)
        power = self._power(jp, lay.levels2)
        traj = _with_laser(traj, jp, v_level, power)
        slow = None
        if path is not None and p.voltage_limit:  # dips where the scanner cannot hold the spot
            plan, traj, slow = slow_down(
                plan, traj, pd.S, lambda xt: _optimal(pd, robot, np.fmin(top, xt)),
                lambda pl: _with_laser(spot_trajectory(P, path, pl, robot), jp, v_level, power),
                robot, v_level, P.at, MAX_JOB_DURATION_S,
            )  # fmt: skip
        if plan.drive is not None:  # the limits on the sampled trajectory, joins included
            plan, traj = hold_on_trajectory(pd, plan, traj, lambda pl: _with_laser(
                spot_trajectory(P, path, pl, robot) if path is not None
                else plan_trajectory(P, spline, pl, robot, split=p.split), jp, v_level,
                power))  # fmt: skip
        return plan, traj, slow

    def _run(self, tm: dict[str, float]) -> JobResult:
        p, robot = self.p, self.robot
        t1 = time.perf_counter()
        jp = self._path()
        lay = jp if isinstance(jp, JobResult) else self._layout(jp)
        if isinstance(lay, JobResult):
            return lay
        tm["split"] = (time.perf_counter() - t1) * 1e3
        self.ctl.report(0.15)
        self.ctl.check()
        # --- plan: the marking bound on the spot (spot) or on Ṡ (paper), transitions free ------
        t2 = time.perf_counter()
        plan = self._planned(lay)
        if isinstance(plan, JobResult):
            return plan
        lay, plan, held = self._better_knots(lay, plan)
        jp, P, spline = lay.jp, lay.jp.contour, lay.spline
        knots, levels2 = lay.knots, lay.levels2
        level2 = float(np.max(levels2))
        if plan.duration > MAX_JOB_DURATION_S:
            return self.result("invalid", f"the job takes {plan.duration:.1f} s of motion, over "
                               f"the limit of {MAX_JOB_DURATION_S:g} s: split the drawing",
                               path=jp, plan=plan)  # fmt: skip
        v_level = math.sqrt(level2)
        plan, traj, slow = held if held is not None else self._held(lay, plan)
        tm["plan"] = (time.perf_counter() - t2) * 1e3
        self.ctl.report(0.4)
        self.ctl.check()
        t3 = time.perf_counter()
        sim = simulate(traj, robot, p.sim_options(), target_at=P.at if p.split else None)
        tm["simulate"] = (time.perf_counter() - t3) * 1e3
        self.ctl.report(0.8)
        t4 = time.perf_counter()
        base = part_by_part(self.contours, self.visits, p, robot, self.caps)
        pbp = base.duration_s
        tm["part_by_part"] = (time.perf_counter() - t4) * 1e3
        status, message = "ok", ""
        on = traj.laser_on > 0
        if np.any(sim.err[on] > p.error_tol_m):
            k = int(np.argmax(np.where(on, sim.err, -1.0)))
            x, y = sim.target[k] * 1e3
            status = "tolerance"
            message = (f"the simulated spot error reaches {sim.err[k] * 1e3:.3f} mm while marking "
                       f"{_piece_name(jp, float(traj.s[k]), 'at')[:-3]} at ({x:.1f}, {y:.1f}) mm, "
                       f"over the tolerance of {p.error_tol_m * 1e3:g} mm: lower the speed or "
                       "add knots")  # fmt: skip
        out = self.result(status, message, path=jp, plan=plan, traj=traj, sim=sim,
                          v_const=v_level, levels=tuple(float(v) for v in np.sqrt(levels2)),
                          n_knots=len(spline.S), knots_s=knots,
                          part_by_part_s=pbp,
                          slowdown=slow)  # fmt: skip
        slow_on = _slow_switches(jp, traj, np.sqrt(levels2), [v.index for v in self.visits])
        said = [n for n in (base.note, _slower_than_parts(plan.duration, pbp), slow_on) if n]
        return dataclasses.replace(out, notes=(*out.notes, *said)) if said else out


_SLOWER = 1.01  # a job this many times its part-by-part baseline is said to be slower
_SLOW_SWITCH = 0.5  # a laser switch below this share of its contour's level is said


def _slow_switches(
    jp: JobPath, traj: Trajectory, levels: np.ndarray, order: list[int]
) -> str | None:
    """The note when the arm meets or leaves contours far below their marking speed (the
    flights between them are shaped by the torques, and the drive limits slow the arm into
    them): the power follows the speed, which holds the energy per length only on a laser
    whose power is linear down there."""
    first, last = _switch_samples(jp, traj)
    n = min(len(first), len(levels), len(order))
    if n == 0:
        return None
    v = np.stack([traj.spot_speed[first[:n]], traj.spot_speed[last[:n]]], axis=1)
    share = v / np.maximum(levels[:n, None], 1e-12)
    low = share < _SLOW_SWITCH
    if not np.any(low):
        return None
    k, end = np.unravel_index(int(np.argmin(share)), share.shape)
    where = "start" if end == 0 else "end"
    return (f"the laser switches below half its contour's marking speed at {int(low.sum())} of "
            f"{2 * n} switches (slowest: contour {order[k]}'s {where} at {v[k, end]:.3f} m/s, "
            f"{share[k, end] * 100:.0f} % of {levels[k]:.3f} m/s): the power follows the speed "
            f"there (down to {share[k, end] * 100:.0f} %), which holds the energy per length on a "
            "laser whose power is linear that low")  # fmt: skip


def _slower_than_parts(job_s: float, parts_s: float) -> str | None:
    """The note for a job whose one motion takes longer than its contours marked one by one
    (tight drive limits: the flying moves between them are planned under them too)."""
    if not (math.isfinite(parts_s) and job_s > _SLOWER * parts_s):
        return None
    return (f"the job's one motion takes {job_s:.3f} s, {job_s / parts_s:.2f}× marking the "
            f"contours one by one ({parts_s:.3f} s, part_by_part_duration_s): raise the drive "
            "limits, or plan the contours as parts (mmlib batch)")  # fmt: skip


def marking_levels(
    jp: JobPath, s_grid: np.ndarray, x_lim: np.ndarray, cap2: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The bound on ṡ² at every grid point while the laser is on (NaN: free) and each marked
    contour's level² in marking order: the lower of the cap² (one for all, or one per piece of
    P: each contour's layer's) and eq 17's bound over that contour, as the contour alone would
    have it. A job-wide level (the lowest contour's) made
    every contour as slow as the slowest: a drawing took longer as a job than part by part
    (the examples by 0.6–1.5 %). The power follows the speed (power_rel), so the energy per
    length is the same on every contour."""
    pc = jp.piece(s_grid)
    own = np.where(jp.on[pc], pc, -1)
    # the grid points either side of a laser switch hold the contour's level too
    before = np.concatenate([[-1], own[:-1]])
    after = np.concatenate([own[1:], [-1]])
    own = np.where(own >= 0, own, np.maximum(before, after))
    ks = np.flatnonzero(jp.on)
    lowest = np.full(len(jp.on), np.inf)  # eq 17's bound over each piece, in one pass
    np.minimum.at(lowest, own[own >= 0], x_lim[own >= 0])
    levels2 = np.minimum(lowest[ks], cap2 if np.isscalar(cap2) else np.asarray(cap2)[ks])
    bounded = levels2[np.isfinite(levels2)]
    if len(bounded):  # a contour nothing bounds (no cap, a straight line) at the others' top
        levels2 = np.where(np.isfinite(levels2), levels2, float(np.max(bounded)))
    by_piece = np.full(len(jp.on), np.nan)
    by_piece[ks] = levels2
    top = np.where(own >= 0, by_piece[np.maximum(own, 0)], np.nan)
    return top, levels2


SLOWER_M_S = 5e-4  # a contour marked this much under the job's level is named as slower


def slower_contours(summary: Mapping[str, Any]) -> list[tuple[int, float]]:
    """(contour id, level in m/s) of the contours a job summary marks under its level: the
    job's, or their layer's speed when it sets one (a layer set slower is not held back);
    each once, however many passes."""
    v = summary.get("v_const_m_s")
    by = summary.get("v_const_by_contour_m_s") or []
    if v is None:
        return []
    own: dict[int, float] = {}
    for layer in summary.get("layers") or []:
        if layer.get("speed_mm_s") is not None:
            own.update({int(c): layer["speed_mm_s"] / 1e3 for c in layer["contours"]})
    order = summary.get("order") or []
    got = {int(c): float(x) for c, x in zip(order, by, strict=False)
           if x < min(v, own.get(int(c), v)) - SLOWER_M_S}  # fmt: skip
    return list(got.items())


def _less(p: Params) -> str:
    m = p.field_margin_m
    return f" less the {m * 1e3:.2f} mm margin" if m > 0 else ""


# --- a contour's own knots inside the job's P ------------------------------------------------------
def _span(jp: JobPath, visits, i: int) -> tuple[float, float, Visit] | None:
    """Where contour i is marked along P (start, end) and its visit (None: not marked)."""
    k = np.flatnonzero(jp.on & (jp.ids == i))
    v = next((v for v in visits if v.index == i), None)
    return None if len(k) == 0 or v is None else (float(jp.starts[k[0]]), float(jp.ends[k[0]]), v)


def _to_job(c: Contour, v: Visit, a: float, b: float, s: np.ndarray) -> np.ndarray:
    """Arc lengths along drawn contour c → along P (marked from v's entry, either way)."""
    L = c.length
    if c.closed:
        local = (v.entry_s - s) % L if v.reverse else (s - v.entry_s) % L
    else:
        local = L - s if v.reverse else s
    return a + local * (b - a) / L


def _from_job(c: Contour, v: Visit, a: float, b: float, sp: np.ndarray) -> np.ndarray:
    """Arc lengths along P inside contour c's span → along the drawn contour."""
    L = c.length
    local = (sp - a) * L / (b - a)
    if c.closed:
        return (v.entry_s - local) % L if v.reverse else (v.entry_s + local) % L
    return L - local if v.reverse else local


def _wider_than_field(c: Contour, field_half_m: float) -> bool:
    """A contour the scan field cannot hold whole (its bounding box's diagonal over the field's
    width): the arm must follow it, and P's knots, placed along the whole job, would fall on its
    corners by chance, so it gets the knots its own one-contour design has. A smaller contour
    keeps P's knots: the micro covers it whole, and knots of its own would make the arm follow
    it, at a lower speed."""
    return float(np.hypot(*np.ptp(c.points, axis=0))) > 2.0 * field_half_m


def with_contour_knots(knots_P, jp: JobPath, contours, visits, i: int, ks) -> np.ndarray:
    """P's knots with the inside of contour i's span holding the interior knots of ``ks`` (arc
    lengths along the drawn contour, its ends first and last: in a job a contour's ends are
    where the drawing starts it, not where it is entered); the rest of P keeps its knots."""
    sp = _span(jp, visits, i)
    k = np.asarray(knots_P, dtype=float)
    if sp is None:
        return k
    a, b, v = sp
    c = contours[i]
    mapped = _to_job(c, v, a, b, np.asarray(ks, dtype=float)[1:-1])
    mapped = mapped[(mapped > a + MIN_GAP_M) & (mapped < b - MIN_GAP_M)]
    keep = k[(k <= a + MIN_GAP_M) | (k >= b - MIN_GAP_M)]
    if c.closed:  # entered elsewhere, the drawn start (an end of ks) lies inside the span: a
        # knot P has there (a corner's, often) stays, so the Knots panel's round trip is exact
        s0 = float(_to_job(c, v, a, b, np.zeros(1))[0])
        if a + MIN_GAP_M < s0 < b - MIN_GAP_M:
            keep = np.concatenate([keep, k[np.abs(k - s0) <= MIN_GAP_M]])
    return merge_knots(np.concatenate([keep, mapped]), jp.contour.length)


def contour_knots(res: JobResult, i: int) -> np.ndarray | None:
    """The knots the job used along contour i, as arc lengths along the drawn contour (ends
    included, as a one-contour design has them); None when the job has none for it that a
    design can hold: a closed contour needs three distinct knots, and the job may give a small
    one fewer (the scanner covers it whole; trimesh's tray drawing has 17 such holes, and the
    designer failed on the first)."""
    if res.path is None or res.knots_s is None or not 0 <= i < len(res.contours):
        return None
    sp = _span(res.path, res.visits, i)
    if sp is None:
        return None
    a, b, v = sp
    c = res.contours[i]
    k = res.knots_s[(res.knots_s > a + MIN_GAP_M) & (res.knots_s < b - MIN_GAP_M)]
    ks = merge_knots(_from_job(c, v, a, b, k), c.length)
    return None if c.closed and len(ks) < 4 else ks


def _off_flights(knots: np.ndarray, jp: JobPath) -> np.ndarray:
    """The knots without those inside a transition: with the laser off the arm need not pass
    the flight's points, and the spline between the contours' knots flies smoother, the scanner
    taking up the rest (the field check puts knots back where the micro would leave its field),
    so a flight that turns back is mostly the scanner's and shorter than the arm's own 2v/a."""
    k = np.asarray(knots, dtype=float)
    i = np.clip(np.searchsorted(jp.ends, k, side="left"), 0, len(jp.ends) - 1)
    inside = ~jp.on[i] & (k > jp.starts[i] + MIN_GAP_M) & (k < jp.ends[i] - MIN_GAP_M)
    return k[~inside]


def _distinct_knots(P: Contour, knots: np.ndarray, tol_m: float = 1e-6) -> np.ndarray:
    """``knots`` without those at the point of the knot before (a job's path can come back to
    a point: two contours that meet, a line drawn there and back), where the chord-length
    spline would have a zero chord; the path's two ends are kept."""
    k = np.asarray(knots, dtype=float)
    if len(k) < 3:
        return k
    xy = P.at(k)
    keep = [0]
    for i in range(1, len(k)):
        if np.linalg.norm(xy[i] - xy[keep[-1]]) > tol_m:
            keep.append(i)
    if keep[-1] != len(k) - 1:
        keep[-1] = len(k) - 1  # the end stays a knot; the one at its point gives way
    return k[keep]


def _refined(knots: np.ndarray, spans: list[tuple[float, float]]) -> np.ndarray:
    """``knots`` with the midpoint of every knot interval that a span outside the field meets."""
    k = np.asarray(knots, dtype=float)
    add = []
    for a, b in spans:
        i0 = max(int(np.searchsorted(k, a, side="right")) - 1, 0)
        i1 = min(int(np.searchsorted(k, b, side="left")), len(k) - 1)
        add += [0.5 * (k[i] + k[i + 1]) for i in range(i0, max(i1, i0 + 1)) if i + 1 < len(k)]
    return np.unique(np.concatenate([k, add]))


def _with_laser(
    traj: Trajectory,
    jp: JobPath,
    v_level: float,
    power: tuple[np.ndarray, np.ndarray] | None = None,
) -> Trajectory:
    """The job's laser columns: on along the contours, off on the transitions; ``power``: each
    piece's power and the speed it is given at (the power follows the speed below it)."""
    k = jp.piece(traj.s)
    on = jp.on[k].astype(float)
    cid = np.where(jp.on[k], jp.ids[k], -1).astype(float)
    if power is None:
        pw = power_rel(traj.spot_speed, v_level, on > 0)
    else:
        level, full = power[0][k], power[1][k]
        pw = np.where(on > 0, full * np.clip(traj.spot_speed / level, 0.0, 1.0), 0.0)
    for a in (on, cid, pw):
        a.setflags(write=False)
    return dataclasses.replace(traj, laser_on=on, contour_id=cid, power_rel=pw)


# --- the part-by-part baseline -------------------------------------------------------------------
def _held(pd: PathDynamics | None, plan: PlanResult | None, traj_of) -> float:
    """A plan's duration once its sampled trajectory (``traj_of(plan)``) holds the drive limits,
    as a one-contour run and the job itself hold them (:func:`hold_on_trajectory`): the limits
    of the planning grid's nodes alone let a contour alone pass them between the nodes (the
    plate's slot: its jerk at 1.9 × the limit, 0.462 s where holding it takes 0.489 s), and a
    baseline under weaker limits than the job's is not one the job must beat."""
    if pd is None or plan is None or not plan.ok:
        return math.nan
    if plan.drive is not None:
        plan, _ = hold_on_trajectory(pd, plan, traj_of(plan), traj_of)
    return plan.duration


def _alone(contour: Contour, params: Params, robot: RobotParams) -> tuple[float, str]:
    """One contour planned alone from rest to rest as a one-contour run plans it (the pipeline's
    own plan stage: its split, timing, planner, local slow-down where the scanner cannot hold
    the spot, and drive limits held on the sampled trajectory), as the job holds its own; NaN
    and why when it cannot be planned."""
    got = plan_contour(Design(contour, params), robot)
    if got.traj is None or got.plan is None:
        return math.nan, got.message or got.status.value
    return got.plan.duration, ""


def point_to_point(a: np.ndarray, b: np.ndarray, robot: RobotParams, step_m: float) -> float:
    """A rest-to-rest straight move of the arm from a to b, time-optimal under the torques and
    the drive limits (held on its sampled trajectory); NaN when it cannot be planned."""
    return _move(a, b, robot, step_m)[0]


def _move(a: np.ndarray, b: np.ndarray, robot: RobotParams, step_m: float) -> tuple[float, str]:
    """:func:`point_to_point` and why when it is NaN. The grid is at most ``step_m`` and has
    at least :data:`mmlib.stages.planner.MIN_GRID_STEPS` steps along the move (a 0.79 mm move
    on a 1 mm grid had too few points for the drive limits; 5 mm took 0.094 s on it, 0.044 s
    converged)."""
    length = float(np.linalg.norm(b - a))
    if length < 1e-6:
        return 0.0, ""
    line = Contour(np.vstack([a, b]))
    spline = unsplit(line)
    pd, _st, msg = path_dynamics(spline, robot.macro, step_m)
    if pd is None:
        return math.nan, msg or "no path dynamics"
    plan = _optimal(pd, robot, None)
    if not plan.ok:
        return math.nan, plan.message or plan.status.value
    return _held(pd, plan,
                 lambda pl: plan_trajectory(line, spline, pl, robot, split=False)), ""  # fmt: skip


@dataclass(frozen=True)
class Baseline:
    """The part-by-part baseline: its duration (NaN when a piece of it cannot be planned) and,
    then, a note naming the piece and why."""

    duration_s: float
    note: str = ""


def part_by_part(
    contours: list[Contour],
    visits: list[Visit],
    params: Params,
    robot: RobotParams,
    caps: Sequence[float | None] | None = None,
) -> Baseline:
    """Each visit planned alone from rest to rest, and point-to-point moves between them;
    ``caps``: each contour's marking speed (its layer's, as the job marks it; None: the
    design's process speed for all)."""
    total, prev = 0.0, None
    step = max(params.grid_step_m, 1e-3)
    for v in visits:
        pts = v.path(contours[v.index])
        c = contours[v.index]
        alone = Contour(pts[:-1], closed=True) if c.closed else Contour(pts)
        cap = params.speed_cap_m_s if caps is None else caps[v.index]
        t, why = _alone(alone, params.replace(speed_cap_m_s=cap), robot)
        if not math.isfinite(t):
            return Baseline(math.nan, f"part by part n/a: contour {v.index} alone cannot be "
                                      f"planned ({why})")  # fmt: skip
        total += t
        if prev is not None:
            t, why = _move(prev[1], pts[0], robot, step)
            if not math.isfinite(t):
                d = float(np.linalg.norm(pts[0] - prev[1])) * 1e3
                return Baseline(math.nan, f"part by part n/a: the move from contour {prev[0]} to "
                                          f"contour {v.index} ({d:.2f} mm) cannot be planned "
                                          f"({why})")  # fmt: skip
            total += t
        prev = (v.index, pts[-1])
    return Baseline(total)


def part_by_part_duration(
    contours: list[Contour],
    visits: list[Visit],
    params: Params,
    robot: RobotParams,
    caps: Sequence[float | None] | None = None,
) -> float:
    """:func:`part_by_part`'s duration (NaN when a piece of it cannot be planned)."""
    return part_by_part(contours, visits, params, robot, caps).duration_s


# --- the summary ---------------------------------------------------------------------------------
def _r(x: float | None, nd: int = 6) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), nd)


def _switch_samples(jp: JobPath, traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """The first and the last sample of each marked contour (the CSV's rows where its laser
    switches on and off): the speeds there are the spot's as the controller gets them (an
    interpolation at the switch's arc length mixed in the next sample off the contour, 0.5302
    m/s against a level of 0.53)."""
    pc = jp.piece(traj.s)  # s rises along the job: the pieces' samples are runs
    ks = np.flatnonzero(jp.on)
    first = np.searchsorted(pc, ks, side="left")
    last = np.searchsorted(pc, ks, side="right") - 1
    n = len(traj.s) - 1
    return np.clip(first, 0, n), np.clip(np.maximum(last, first), 0, n)


def _optimal(pd: PathDynamics, robot: RobotParams, top: np.ndarray | None) -> PlanResult:
    """The time-optimal plan with the speed cap lifted and Ṡ² under ``top`` (nan: none), under
    the robot's drive limits."""
    return limited(pd, plan_optimal(pd, None, extra_limit=top), DriveLimits.of(robot.macro),
                   math.inf, top)  # fmt: skip


LAYER_SCALE = {k.key: k.scale for k in LAYER_KEYS}


def _typed_process(q: LayerProcess) -> dict[str, Any]:
    """Every setting of a layer by its file key, in SI (None: the design's)."""
    return {k.key: getattr(q, k.field) for k in LAYER_KEYS}


def _layer_summary(res: JobResult) -> list[dict[str, Any]]:
    """Each layer: its process as the process file writes it, its contours (marked ones in
    marking order, once each) and the speeds they were marked at."""
    level: dict[int, float] = {}
    for v, x in zip(res.visits, res.levels, strict=False):
        level.setdefault(v.index, x)
    out = []
    for layer in res.layers:
        ids = list(dict.fromkeys(v.index for v in res.visits
                                 if res.contours[v.index].layer == layer.name))  # fmt: skip
        typed = {k: v * LAYER_SCALE[k] if isinstance(v, float) else v
                 for k, v in _typed_process(layer.process).items()}  # fmt: skip
        out.append({"name": layer.name, **typed, "contours": ids,
                    "marked_at_m_s": [_r(level[i]) for i in ids if i in level]})  # fmt: skip
    return out


def job_summary(res: JobResult, params: Params, robot: RobotParams) -> dict[str, Any]:
    """The job summary of docs/interfaces.md: the run summary's keys over the whole job (errors
    while the laser is on) and the job's own."""
    traj, sim, plan = res.traj, res.sim, res.plan
    mp = robot.macro
    on = traj.laser_on > 0 if traj is not None else None
    dt = robot.micro.period_s
    marking = float(np.count_nonzero(on) * dt) if on is not None else None
    dur = plan.duration if plan is not None and plan.ok and traj is not None else None
    err_on = sim.err[on] if sim is not None and on is not None and np.any(on) else None
    s: dict[str, Any] = {
        "status": res.status.value,
        "message": res.message,
        "notes": list(res.notes),
        "duration_s": _r(dur),
        "path_length_m": _r(sum(res.contours[v.index].length for v in res.visits)),
        "speed_cap_m_s": params.speed_cap_m_s,
        "v_const_m_s": _r(res.v_const) if res.v_const else None,
        "v_const_by_contour_m_s": [_r(v) for v in res.levels] if res.levels else None,
        "max_err_mm": _r(float(np.max(err_on)) * 1e3) if err_on is not None else None,
        "rms_err_mm": _r(float(np.sqrt(np.mean(err_on**2))) * 1e3) if err_on is not None else None,
        "max_err_travel_mm": _r(float(np.max(sim.err[~on])) * 1e3)
        if sim is not None and on is not None and np.any(~on)
        else None,
        "max_micro_offset_mm": _r(traj.max_micro_offset_m * 1e3) if traj is not None else None,
        "field_limit_mm": _r(min(robot.micro.field_half_m) * 1e3),
        "max_abs_tau_Nm": [_r(v, 4) for v in np.max(np.abs(sim.tau), axis=0)]
        if sim is not None
        else None,
        "tau_limit_Nm": list(mp.tau_limit_Nm),
        "alpha": mp.alpha,
        "n_knots": res.n_knots or None,
        "planner": "optimal",
        "baseline_planner": params.planner.value,
        "timing": params.timing.value if params.split else None,
        "split": params.split,
        "error_tol_mm": _r(params.error_tol_m * 1e3),
        "n_contours": len(res.visits),
        "n_contours_drawn": len(res.contours),
        "order": [v.index for v in res.visits],
        "entries": res.entries,
        "marking_s": _r(marking),
        "travel_s": _r(dur - marking) if dur is not None and marking is not None else None,
        "laser_on_fraction": _r(marking / dur) if dur and marking is not None else None,
        "part_by_part_duration_s": _r(res.part_by_part_s),
        "travel_length_m": _r(travel_length(list(res.contours), list(res.visits))),
        "tau_saturated_fraction": _r(sim.tau_saturated_fraction) if sim is not None else None,
        "voltage_saturated_fraction": _r(sim.u_saturated_fraction) if sim is not None else None,
        "timings_ms": {k: round(v, 3) for k, v in res.timings_ms.items()},
    }
    s.update(drive_summary(mp, plan if plan is not None and plan.ok else None, traj))
    chord = max((res.contours[v.index].chord_dev_m for v in res.visits), default=0.0)
    s["chord_dev_mm"] = _r(chord * 1e3)
    s["max_drawing_dev_mm"] = (
        _r(chord * 1e3 + s["max_err_mm"]) if s["max_err_mm"] is not None else None
    )
    if res.layers:
        s["layers"] = _layer_summary(res)
    if res.slowdown is not None:
        s.update(res.slowdown.report(res.v_const, res.path.contour.at if res.path else None))
    if sim is not None and on is not None:
        s.update(elastic_summary(sim.elastic, sim.spot - sim.target, on if np.any(on) else None))
    if res.path is not None and plan is not None and plan.ok and traj is not None:
        first, last = _switch_samples(res.path, traj)
        # the spot's speed while marking, time-averaged (the rows are evenly spaced): under
        # the drive limits the arm slows below the level the layers are marked at in places
        # (the power follows the speed, so the energy per length holds; the time does not)
        marked = traj.spot_speed[traj.laser_on > 0]
        s["marking_mean_speed_m_s"] = _r(float(np.mean(marked)), 4) if len(marked) else None
        s["entry_speed_m_s"] = [_r(float(v), 4) for v in traj.spot_speed[first]]
        s["exit_speed_m_s"] = [_r(float(v), 4) for v in traj.spot_speed[last]]
    return s


__all__ = [
    "Baseline",
    "Entries",
    "JobError",
    "JobResult",
    "Order",
    "Planner",
    "check_contours",
    "contour_knots",
    "duplicates",
    "job_summary",
    "job_visits",
    "overlaps",
    "part_by_part",
    "part_by_part_duration",
    "plan",
    "plan_design",
    "plan_job",
    "point_to_point",
    "process_speed_level",
    "slower_contours",
    "with_contour_knots",
]
