"""Benchmark: the drives' jerk and torque-rate limits (docs/drives.md).

* **Reference contour** at 0.53 m/s, torque-rate limits 1e4 / 3e3 N·m/s and jerk limits
  2000 rad/s³ on both joints, both planners: the largest |Δτ/Δt| and |Δα/Δt| between the rows of
  the exported trajectory CSV (as ``mmlib run --out`` writes it) against the limits, the duration
  against the same plan without the limits, the simulated spot error.
* **Time-optimal planner**, speed cap lifted, the same limits, on contours nobody tuned for, at
  about 1000 grid points: the duration against the torque-only optimum and against one linear
  program on a 4× finer grid written out independently (``tests.test_drives.highs_fine``) and
  solved by scipy's HiGHS (the rows' tangents about the plan, then four times about its own
  answer, so that it is the fine problem's KKT point), and toppra's torque-only duration.
* **Planning time** at those grids (medians, wall clock and the process's CPU time): cold (the
  torque-only plan, then the sequence of programs) and warm, the replan from the last plan
  (``prior``) after joint 1's jerk limit rose 2 % and after the middle knot moved 0.5 mm, each
  against the cold plan of the changed problem; the torque-only planner alone and toppra's
  torque-only ``compute_parameterization`` on the same path and grid.
* **Drawings nobody here made** (``--part drawings --drawings DIR``, e.g. trimesh's
  ``models/2D`` fetched beside the repository): the same ratio and lower bound for each.
* **What any plan can reach** under those limits, on the same paths: the planner's sequence
  of programs run to convergence (up to 40 programs), and a lower bound
  on the duration: at every node the highest Ṡ at which *some* S̈ and S⃛ hold the torques and
  all four rate rows at once (the path's own g Ṡ³ and b' Ṡ³ terms), the torque-only optimum
  then planned under that speed bound. No plan under the limits is faster than that bound.
* **The optimum of the discretised problem** (``--part optimum``), on the closed square and
  the star at 120 grid points: SLSQP (scipy) with Ṡ exact (``tests.test_drives.slsqp_duration``),
  minimising the duration, from the plan and from other starts (the torque-only plan scaled,
  a flat profile), against the plan.

Not a test: figures printed, medians over ``--repeat`` runs measured in one session.
"""

from __future__ import annotations

import argparse
import csv
import logging
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import toppra.algorithm as talgo
import toppra.constraint as tcons

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mmlib.design import Design, Params  # noqa: E402
from mmlib.errors import UserInputError  # noqa: E402
from mmlib.io.contour_io import load_contour  # noqa: E402
from mmlib.io.export import trajectory_csv  # noqa: E402
from mmlib.model.dynamics import inverse_dynamics  # noqa: E402
from mmlib.model.params import RobotParams  # noqa: E402
from mmlib.pipeline import make_split, run  # noqa: E402
from mmlib.resources import REFERENCE_CONTOUR  # noqa: E402
from mmlib.stages import planner_jerk  # noqa: E402
from mmlib.stages.planner import path_dynamics  # noqa: E402
from mmlib.stages.planner_jerk import DriveLimits, rate_rows, with_limits  # noqa: E402
from mmlib.stages.planner_optimal import plan_optimal  # noqa: E402
from tests.test_drives import highs_fine, slsqp_duration  # noqa: E402
from tests.toppra_path import ExactPath  # noqa: E402

logging.getLogger("toppra").setLevel(logging.ERROR)
JERK = (2000.0, 2000.0)
RATE = (1e4, 3e3)
LIMITS = {"jerk_limit_rad_s3": JERK, "torque_rate_limit_Nm_s": RATE}
LIFTED = {"jerk_limit_rad_s3": None, "torque_rate_limit_Nm_s": None}
OTHERS = ("star.svg", "plate.dxf", "closed_square.csv", "bracket.svg")


def median_time(fn, repeat: int) -> tuple[float, object]:
    out, times = None, []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def csv_peaks(path: Path) -> tuple[np.ndarray, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    c = {n: np.array([float(r[i]) for r in rows[1:]]) for i, n in enumerate(rows[0])}
    dt = np.diff(c["t_s"])
    jerk = np.array([np.max(np.abs(np.diff(c[f"alpha_M{i}_rad_s2"])) / dt) for i in (1, 2)])
    rate = np.array([np.max(np.abs(np.diff(c[f"tau_M{i}_Nm"])) / dt) for i in (1, 2)])
    return jerk, rate


def reference(repeat: int) -> None:
    c = load_contour(REFERENCE_CONTOUR)
    print("reference contour, 0.53 m/s, jerk 2000/2000 rad/s³, torque rate 1e4/3e3 N·m/s")
    head = (f"{'planner':8} | {'jerk M1/lim':>11} {'jerk M2/lim':>11} {'rate M1/lim':>11} "
            f"{'rate M2/lim':>11} | {'T s':>7} {'T free s':>8} {'ratio':>6} | {'err mm':>7} | "
            f"{'plan ms':>7} {'free ms':>7} | binding")  # fmt: skip
    print(head)
    print("-" * len(head))
    for planner in ("paper", "optimal"):
        t_lim, res = median_time(
            lambda planner=planner: run(Design(c, Params.defaults(planner=planner, **LIMITS))),
            repeat,
        )
        t_free, free = median_time(
            lambda planner=planner: run(Design(c, Params.defaults(planner=planner, **LIFTED))),
            repeat,
        )
        with tempfile.TemporaryDirectory() as d:
            out = Path(d) / "t.csv"
            out.write_text(trajectory_csv(res.traj))
            jerk, rate = csv_peaks(out)
        s, sf = res.summary, free.summary
        print(
            f"{planner:8} | {jerk[0] / JERK[0]:>11.4f} {jerk[1] / JERK[1]:>11.4f} "
            f"{rate[0] / RATE[0]:>11.4f} {rate[1] / RATE[1]:>11.4f} | {s['duration_s']:>7.4f} "
            f"{sf['duration_s']:>8.4f} {s['duration_s'] / sf['duration_s']:>6.4f} | "
            f"{s['max_err_mm']:>7.4f} | {res.timings_ms['plan']:>7.1f} "
            f"{free.timings_ms['plan']:>7.1f} | {s['binding_limit']}"
        )
    print(f"(whole runs: median over {repeat}; plan ms of the last run)\n")


def toppra_time(spline, mp, S: np.ndarray, repeat: int) -> float:
    inv = lambda q, qd, qdd: inverse_dynamics(q, qd, qdd, mp)  # noqa: E731
    lim = np.column_stack([-mp.alpha * mp.tau_limit, mp.alpha * mp.tau_limit])
    inst = talgo.TOPPRA([tcons.JointTorqueConstraint(inv, lim, np.zeros(2))],
                        ExactPath(spline, mp), gridpoints=S, solver_wrapper="seidel")  # fmt: skip
    t, _ = median_time(lambda: inst.compute_parameterization(0, 0), repeat)
    return t


def _any_point(A: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """For each of M sets of strips lo ≤ A (u, d) ≤ hi (A (M, s, 2)): whether their common part
    is non-empty. The torque strips bound u and the rate strips d, so it is a bounded polygon,
    non-empty exactly when one of the corners two strips' edges make lies in every strip."""
    M, s, _ = A.shape
    ok = np.zeros(M, dtype=bool)
    tol = 1e-9 * np.maximum(hi - lo, 1e-12) + 1e-9
    for i in range(s):
        for j in range(i + 1, s):
            a1, a2 = A[:, i], A[:, j]
            det = a1[:, 0] * a2[:, 1] - a1[:, 1] * a2[:, 0]
            size = np.linalg.norm(a1, axis=1) * np.linalg.norm(a2, axis=1)
            good = np.abs(det) > 1e-12 * size
            for b1 in (lo[:, i], hi[:, i]):
                for b2 in (lo[:, j], hi[:, j]):
                    with np.errstate(all="ignore"):
                        u = (b1 * a2[:, 1] - b2 * a1[:, 1]) / det
                        d = (a1[:, 0] * b2 - a2[:, 0] * b1) / det
                        r = A[..., 0] * u[:, None] + A[..., 1] * d[:, None]
                        inside = np.all((r >= lo - tol) & (r <= hi + tol), axis=1)
                    ok |= good & inside
    return ok


def _holds_at(pd, limits: DriveLimits, v: float, end: int) -> np.ndarray:
    """Per interval: whether some (S̈, S⃛) holds every row at its end ``end`` at speed v."""
    names, P, Q, R, Z, L = rate_rows(pd, limits)
    n = len(pd.S) - 1
    m = np.arange(n) + end
    A, lo, hi = [], [], []
    for j in range(len(names)):  # |P d + Q u + R x + Z| ≤ L / Ṡ, d = S⃛ / Ṡ
        A.append(np.stack([Q[:, end, j], P[m, j]], axis=1))
        c = R[:, end, j] * v**2 + Z[:, end, j]
        lo.append(-L[j] / v - c)
        hi.append(L[j] / v - c)
    for i in range(2):  # eq 14 at the node
        A.append(np.stack([pd.a[m, i], np.zeros(n)], axis=1))
        c = pd.b[m, i] * v**2 + pd.c[m, i]
        lo.append(-pd.tau_max[i] - c)
        hi.append(pd.tau_max[i] - c)
    return _any_point(np.stack(A, axis=1), np.stack(lo, axis=1), np.stack(hi, axis=1))


def lower_bound(pd, limits: DriveLimits, v_top: float, steps: int = 120) -> float:
    """A duration no plan under ``limits`` beats: Ṡ scanned in ``steps`` up to v_top at every
    node's two interval ends, the bound one step above the highest speed that some S̈ and S⃛
    hold there (so it stays a bound where the scan misses a higher one), then the torque-only
    optimum under it."""
    n = len(pd.S) - 1
    top = np.zeros((n, 2))
    for i in range(1, steps + 1):
        v = v_top * i / steps
        for end in (0, 1):
            top[_holds_at(pd, limits, v, end), end] = v
    bound = np.minimum(top + v_top / steps, v_top)
    node = np.full(n + 1, v_top)
    node[:-1] = np.minimum(node[:-1], bound[:, 0])
    node[1:] = np.minimum(node[1:], bound[:, 1])
    return plan_optimal(pd, None, extra_limit=node**2).duration


_CONVERGED = 40  # programs


def converged(pd, base, limits: DriveLimits, cap: np.ndarray) -> float:
    """The planner's sequence of programs run on to convergence (up to 40 programs, until the
    duration changes by under 1e-7)."""
    saved = planner_jerk._PROGRAMS, planner_jerk._STOP
    planner_jerk._PROGRAMS, planner_jerk._STOP = _CONVERGED, 1e-7
    try:
        return with_limits(pd, base, limits, cap).duration
    finally:
        planner_jerk._PROGRAMS, planner_jerk._STOP = saved


def median_times(fn, repeat: int) -> tuple[float, float, object]:
    """Medians of the wall-clock and the process's CPU time (the machine is shared: the CPU
    time is what the planner itself spent) over ``repeat`` runs after one to warm up."""
    out = fn()
    walls, cpus = [], []
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        cpus.append(time.process_time() - c0)
        walls.append(time.perf_counter() - w0)
    return statistics.median(walls), statistics.median(cpus), out


def moved_knot(design: Design, robot: RobotParams, by_m: float):
    """The design's spline with its middle knot moved along the contour by ``by_m``."""
    _spline, knots = make_split(design, robot)
    k = np.array(knots, dtype=float)
    k[len(k) // 2] += by_m
    return make_split(design.replace(knots_s=tuple(k)), robot)[0]


def toppra_duration(spline, mp, S: np.ndarray) -> float:
    inv = lambda q, qd, qdd: inverse_dynamics(q, qd, qdd, mp)  # noqa: E731
    lim = np.column_stack([-mp.alpha * mp.tau_limit, mp.alpha * mp.tau_limit])
    inst = talgo.TOPPRA([tcons.JointTorqueConstraint(inv, lim, np.zeros(2))],
                        ExactPath(spline, mp), gridpoints=S, solver_wrapper="seidel")  # fmt: skip
    v = np.asarray(inst.compute_parameterization(0, 0)[1], dtype=float)  # Ṡ at the nodes
    return float(np.sum(2.0 * np.diff(S) / (v[:-1] + v[1:])))


def others(repeat: int) -> None:
    print("time-optimal planner, speed cap lifted, the same limits, ~1000 grid points")
    head = (f"{'contour':18} {'N':>5} | {'T torque s':>10} {'T toppra s':>10} "
            f"{'T limits s':>10} {'ratio':>6} | "
            f"{'T HiGHS 4x s':>12} {'diff':>7} | {'T conv s':>8} {'ratio':>6} | "
            f"{'T bound s':>9} {'ratio':>6} | binding")  # fmt: skip
    print(head)
    print("-" * len(head))
    limits = DriveLimits(JERK, RATE)
    timing: list[str] = []
    for name in OTHERS:
        c = load_contour(ROOT / "assets" / "contours" / name)
        p = Params.defaults(**LIMITS)
        robot = p.robot(RobotParams())
        design = Design(c, p)
        spline, _ = make_split(design, robot)
        step = spline.length / 1000
        pd, _st, msg = path_dynamics(spline, robot.macro, step)
        assert pd is not None, msg
        fine, _st, _m = path_dynamics(spline, robot.macro, step / 4)
        cap = np.full(pd.n + 1, np.inf)
        free_w, free_c, base = median_times(lambda pd=pd: plan_optimal(pd, None), repeat)
        cold_w, cold_c, plan = median_times(
            lambda pd=pd, cap=cap: with_limits(pd, plan_optimal(pd, None), limits, cap), repeat
        )
        assert plan.ok, plan.message
        # warm: the same path under a 2 % higher jerk limit on joint 1 (the binding one), and
        # the path with its middle knot moved by 0.5 mm, each from the last plan
        changed = DriveLimits((1.02 * JERK[0], JERK[1]), RATE)
        spline2 = moved_knot(design, robot, 0.5e-3)
        moved, _st, _m = path_dynamics(spline2, robot.macro, spline2.length / 1000)
        assert moved is not None
        cap2 = np.full(moved.n + 1, np.inf)
        warm = []
        for new_pd, new_lim, new_cap in ((pd, changed, cap), (moved, limits, cap2)):
            w, cpu, got = median_times(
                lambda a=new_pd, b=new_lim, c=new_cap, last=plan: with_limits(
                    a, plan_optimal(a, None), b, c, prior=last), repeat)  # fmt: skip
            ref = with_limits(new_pd, plan_optimal(new_pd, None), new_lim, new_cap)
            warm.append((w, cpu, (got.duration - ref.duration) / ref.duration))
        other = highs_fine(fine, limits, pd.S, plan.x, 1e6, rounds=5)
        best = converged(pd, base, limits, cap)
        bound = lower_bound(pd, limits, 1.05 * math.sqrt(float(np.max(base.x))))
        t_top = toppra_time(spline, robot.macro, pd.S, repeat)
        T_top = toppra_duration(spline, robot.macro, pd.S)
        T0 = base.duration
        print(
            f"{name:18} {pd.n:>5} | {T0:>10.4f} {T_top:>10.4f} {plan.duration:>10.4f} "
            f"{plan.duration / T0:>6.3f} | {other:>12.4f} "
            f"{(plan.duration - other) / other:>+7.2%} | {best:>8.4f} {best / T0:>6.3f} | "
            f"{bound:>9.4f} {bound / T0:>6.3f} | {plan.drive.binding}"
        )
        (lw, lc, ld), (kw, kc, kd) = warm
        timing.append(
            f"{name:18} | {cold_w * 1e3:>8.0f} {cold_c * 1e3:>8.0f} | {lw * 1e3:>8.1f} "
            f"{lc * 1e3:>8.1f} {ld:>+7.2%} | {kw * 1e3:>8.1f} {kc * 1e3:>8.1f} {kd:>+7.2%} | "
            f"{free_w * 1e3:>8.2f} | {t_top * 1e3:>8.1f}"
        )
    print("(T conv: the programs run to convergence; T bound: no plan under the limits is "
          "faster; T toppra: its torque-only plan on the same grid)\n")  # fmt: skip
    print(
        "planning time at ~1000 grid points (ms; medians over "
        f"{repeat} runs in one session, wall and CPU), the path dynamics ready:"
    )
    head = (f"{'contour':18} | {'cold':>8} {'cold cpu':>8} | {'jerk+2%':>8} {'cpu':>8} "
            f"{'vs cold':>7} | {'knot':>8} {'cpu':>8} {'vs cold':>7} | "
            f"{'torque':>8} | {'toppra':>8}")  # fmt: skip
    print(head)
    print("-" * len(head))
    for line in timing:
        print(line)
    print(
        "(cold: the torque-only plan, then the sequence of programs; jerk+2 % and knot: the "
        "replan from the last plan (prior) after joint 1's jerk limit rose 2 % / the middle "
        "knot moved 0.5 mm, vs cold: its duration against the cold plan of the changed "
        "problem; torque: the torque-only plan alone; toppra: its torque-only "
        f"compute_parameterization on a ready instance; load average {os.getloadavg()[0]:.1f})"
    )


_SHORTEST_M = 0.05  # a path under this is left out of the drawings' table (see drawings())


def drawings(folder: Path) -> None:
    """The time-optimal planner's cost of the limits on every SVG and DXF drawing in
    ``folder`` (drawings nobody here made, e.g. trimesh's ``models/2D``: they stay out of the
    repository), each placed by the loader's default placement at its drawn size, its longest
    chain: the duration against the torque-only optimum and the lower bound, as in the table
    of :func:`others`. A path shorter than _SHORTEST_M is left out: 1000 grid points on it would
    be micrometres apart, a grid nobody plans on."""
    print(f"time-optimal planner on the drawings in {folder}, speed cap lifted, ~1000 grid points")
    head = (f"{'drawing':28} {'path m':>7} | {'T torque s':>10} {'T limits s':>10} {'ratio':>6} | "
            f"{'bound':>6} | binding")  # fmt: skip
    print(head)
    print("-" * len(head))
    limits = DriveLimits(JERK, RATE)
    p = Params.defaults(**LIMITS)
    robot = p.robot(RobotParams())
    ratios, bounds = [], []
    for f in sorted(folder.iterdir()):
        if f.suffix.lower() not in (".svg", ".dxf") or f.stat().st_size == 0:
            continue
        try:
            spline, _ = make_split(Design(load_contour(f, robot=robot), p), robot)
        except UserInputError as exc:  # the loader's and the design's own messages
            print(f"{f.name:28} left out: {str(exc).splitlines()[0][:90]}")
            continue
        if spline.length < _SHORTEST_M:
            print(f"{f.name:28} left out: its path is {spline.length * 1e3:.1f} mm long")
            continue
        pd, _st, msg = path_dynamics(spline, robot.macro, spline.length / 1000)
        if pd is None:
            print(f"{f.name:28} left out: {msg[:90]}")
            continue
        base = plan_optimal(pd, None)
        plan = with_limits(pd, base, limits, np.full(pd.n + 1, np.inf))
        if not plan.ok:
            print(f"{f.name:28} {plan.message}")
            continue
        bound = lower_bound(pd, limits, 1.05 * math.sqrt(float(np.max(base.x)))) / base.duration
        ratios.append(plan.duration / base.duration)
        bounds.append(bound)
        print(f"{f.name:28} {spline.length:>7.3f} | {base.duration:>10.4f} {plan.duration:>10.4f} "
              f"{ratios[-1]:>6.3f} | {bound:>6.3f} | {plan.drive.binding}")  # fmt: skip
    if ratios:
        print(f"({len(ratios)} drawings: ratio {min(ratios):.3f}–{max(ratios):.3f}, median "
              f"{statistics.median(ratios):.3f}; {sum(r <= 1.10 for r in ratios)} at or under "
              f"1.10; the bound above 1.10 on {sum(b > 1.10 for b in bounds)}: no plan under "
              "these limits reaches 1.10 there)")  # fmt: skip


def optimum(points: int = 120) -> None:
    """The planner's plan against SLSQP's on the same discretised problem with Ṡ exact."""
    limits = DriveLimits(JERK, RATE)
    print(f"the discretised problem's optimum, {points} grid points, speed cap lifted "
          "(duration / torque-only optimum; SLSQP from each start)")  # fmt: skip
    for name in ("closed_square.csv", "star.svg"):
        c = load_contour(ROOT / "assets" / "contours" / name)
        p = Params.defaults(**LIMITS)
        robot = p.robot(RobotParams())
        spline, _ = make_split(Design(c, p), robot)
        pd, _s, _m = path_dynamics(spline, robot.macro, spline.length / points)
        base = plan_optimal(pd, None)
        plan = with_limits(pd, base, limits, np.full(pd.n + 1, np.inf))
        assert plan.drive is not None and plan.sdd_node is not None
        x_top = np.asarray(base.x, dtype=float)
        rows_share = planner_jerk._MARGIN * plan.drive.share  # the share of the limits it uses
        starts = {"the plan": (plan.x, plan.sdd_node)}
        for a in (0.2, 0.5, 0.8):
            starts[f"torque-only x {a}"] = (a * x_top, np.zeros(pd.n + 1))
        starts["flat"] = (np.full(pd.n + 1, 0.3 * float(np.median(x_top))), np.zeros(pd.n + 1))
        out = [f"plan {plan.duration / base.duration:.4f}"]
        for label, (x0, u0) in starts.items():
            x0 = np.array(x0, dtype=float)
            x0[[0, -1]] = 0.0
            try:
                t = slsqp_duration(pd, limits, rows_share, x0, u0, maxiter=1000)
                out.append(f"{label} {t / base.duration:.4f}")
            except AssertionError:
                out.append(f"{label}: ended outside the rows")
        print(f"{name:18}", " | ".join(out), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument(
        "--part", choices=("all", "reference", "optimal", "drawings", "optimum"), default="all"
    )
    ap.add_argument(
        "--drawings", type=Path, help="a folder of SVG and DXF drawings (--part drawings)"
    )
    args = ap.parse_args()
    if args.part in ("all", "reference"):
        reference(args.repeat)
    if args.part in ("all", "optimal"):
        others(args.repeat)
    if args.part == "optimum":
        optimum()
    if args.part == "drawings" or (args.part == "all" and args.drawings is not None):
        if args.drawings is None:
            ap.error("--part drawings needs --drawings DIR")
        drawings(args.drawings)


if __name__ == "__main__":
    main()
