"""Laser jobs and the spot timing: the job figures (cycle time against part by part, laser-on
share, spot speed at the switches), printed.

    python benchmarks/bench_job.py [--quick] [--repeat 3]

1. Spot speed under timing ``spot`` measured from the simulated spot (projected onto P, 10 ms
   windows, where the plan holds its level): the largest deviation from v_const in cruise on every
   example contour and a zigzag; the spot error; the same contours under timing ``paper``.
2. A sheet of a dozen parts 20–60 mm apart, drawn in a shuffled order (parts of 15–25 and of
   30–50 mm): laser-on share, auto vs drawn (the drawing's order, entries chosen as auto's are)
   and vs as drawn (its order and each contour's drawn start and direction), the job vs its
   part-by-part baseline (and where the time goes), error while marking; the same over five
   part sizes and four shuffles.
3. Compute time against motion time, 12 → 200 contours (medians of ``--repeat``); ordering 200
   contours.

The machine is shared: the load average is printed at the start and at the end.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np

from mmlib.analysis.job import plan_job
from mmlib.design import Design, Params
from mmlib.io.contour_io import load_contour
from mmlib.io.robot_file import load_robot
from mmlib.pipeline import run
from mmlib.resources import ASSETS_DIR
from mmlib.stages.contour import Contour
from mmlib.stages.job_order import order_job
from mmlib.stages.simulate import simulate

WINDOW = 100  # micro periods (10 ms)
SEEDS = (1, 2, 3, 4)  # the sheet's shuffles (3 is the one tabled in full)


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def cruise_deviation(res) -> tuple[float, float]:
    """Largest |v/v_const − 1| in cruise measured from the simulated spot, and the share of
    the motion that is cruise."""
    c = res.design.contour
    s_sim = np.concatenate([c.project(q)[0] for q in np.array_split(res.sim.spot, 20)])
    t = res.sim.t
    v = (s_sim[WINDOW:] - s_sim[:-WINDOW]) / (t[WINDOW:] - t[:-WINDOW])
    lvl = res.plan.v_const
    at = np.abs(res.traj.spot_speed - lvl) < 1e-9 * lvl
    win = np.convolve(at, np.ones(WINDOW + 1), "valid") == WINDOW + 1
    if not np.any(win):  # slowed all along: no cruise to measure
        return math.nan, 0.0
    return float(np.max(np.abs(v[win] / lvl - 1))), float(win.mean())


def contours() -> dict[str, Contour]:
    out = {p.name: load_contour(p) for p in sorted((ASSETS_DIR / "contours").iterdir())}
    zig = np.array([[750, -150], [800, -50], [850, -150], [900, -50], [950, -150]]) / 1e3
    out["zigzag (4 × 112 mm, 127° turns)"] = Contour(zig)
    return out


def part(kind: int, x: float, y: float, size: float, rng) -> Contour:
    w, h = rng.uniform(0.6, 1.0, 2) * size
    if kind % 3 == 0:
        pts = [[0, 0], [w, 0], [w, h], [0, h]]
    elif kind % 3 == 1:
        n = int(rng.integers(5, 9))
        a = np.linspace(0, 2 * np.pi, n, endpoint=False)
        r = 0.5 * min(w, h)
        pts = np.column_stack([r + r * np.cos(a), r + r * np.sin(a)])
    else:
        t = 0.4 * min(w, h)
        pts = [[0, 0], [w, 0], [w, t], [t, t], [t, h], [0, h]]
    return Contour(np.asarray(pts, dtype=float) + np.array([x, y]), closed=True)


def sheet(n: int, size: float, gap: tuple[float, float], seed: int = 0) -> list[Contour]:
    """n parts on a grid, neighbours ``gap`` apart, in a shuffled drawing order, placed in the
    middle of the reach."""
    rng = np.random.default_rng(seed)
    cols = int(np.ceil(np.sqrt(n)))
    pitch = size + 0.5 * (gap[0] + gap[1])
    out = []
    for i in range(n):
        r, c = divmod(i, cols)
        jitter = rng.uniform(-0.5, 0.5, 2) * (gap[1] - gap[0])
        x = 0.98 - 0.5 * cols * pitch + c * pitch + jitter[0]
        y = -0.5 * cols * pitch + r * pitch + jitter[1]
        out.append(part(i, x, y, size, rng))
    return [out[k] for k in rng.permutation(n)]


def timing_table(robot) -> None:
    print("\n1. spot speed (measured from the simulation) and error at 0.53 m/s")
    print(f"{'contour':36s} {'timing':6s} {'cruise dev':>10s} {'cruise':>7s} {'top spot':>9s} "
          f"{'max err':>9s} {'status':>9s}")  # fmt: skip
    for name, c in contours().items():
        for tm in ("spot", "paper"):
            r = run(Design(c, Params.defaults(robot, timing=tm)), robot)
            dev, share = cruise_deviation(r)
            top = r.summary["max_spot_speed_m_s"]
            print(f"{name:36s} {tm:6s} {dev * 100:9.2f}% {share * 100:6.0f}% {top:7.3f} m/s "
                  f"{r.summary['max_err_mm']:6.4f} mm {r.status:>9s}")  # fmt: skip


def spike_line() -> Contour:
    """A 500 mm line with one 10 mm spike whose tip is a 5° cusp (tests/test_slowdown.py's)."""
    w = 0.01 * np.tan(np.radians(2.5))
    pts = [[0.65, -0.1], [0.9, -0.1], [0.9 + w, -0.09], [0.9 + 2 * w, -0.1], [1.15, -0.1]]
    return Contour(np.array(pts))


def cusp_table(robot, drives: str) -> None:
    """``drives``: "ideal" (no jerk or torque-rate limits, docs/method.md's table) or the
    robot file's limits ("default": from 4 m/s the arm cannot brake into the dip within the
    line under 2000 rad/s³, and the slow-down spans all of it)."""
    print(f"\n1b. a 5° cusp at 4 m/s (knots at the ends: the micro draws the spike), timing spot, "
          f"{drives} drives")  # fmt: skip
    c = spike_line()
    ideal = {"jerk_limit_rad_s3": None, "torque_rate_limit_Nm_s": None}
    for limit in (False, True):
        p = Params.defaults(robot, speed_cap_m_s=4.0, voltage_limit=limit,
                            **(ideal if drives == "ideal" else {}))  # fmt: skip
        r = run(Design(c, p, knots_s=(0.0, c.length)), robot)
        if limit:
            s = r.summary
            (span,) = s["slowdowns"]
            a, b = span["s_m"]
            print(f"  slowed:   max err {s['max_err_mm']:.4f} mm, saturated "
                  f"{s['voltage_saturated_fraction'] * 100:.2f} %, planned voltage "
                  f"{s['planned_voltage_unslowed_V']:.2f} → {s['planned_voltage_max_V']:.2f} V "
                  f"(allowed {s['planned_voltage_allowed_V']:g}), slowed over s = {a * 1e3:.0f}–"
                  f"{b * 1e3:.0f} mm to {span['min_share'] * 100:.1f} % of v_const at "
                  f"{tuple(span['at_mm'])} mm, {s['slowdown_rounds']} round(s), "
                  f"{s['duration_s']:.4f} s, status {r.status}")  # fmt: skip
            dev, share = cruise_deviation(r)
            if share > 0:
                print(f"  cruise outside the slowed span: {dev * 100:.2f} % from v_const "
                      "(measured)")  # fmt: skip
            else:
                print("  no cruise at v_const: the slowed span is the whole line")
        else:  # the plan at v_const on the real scanner: its commands clipped at ±10 V
            sim = simulate(r.traj, robot, p.replace(voltage_limit=True).sim_options(),
                           target_at=c.at)  # fmt: skip
            print(f"  unslowed: max err {sim.max_err * 1e3:.4f} mm, saturated "
                  f"{sim.u_saturated_fraction * 100:.2f} %, {r.plan.duration:.4f} s")  # fmt: skip


def job_line(label: str, r) -> None:
    s = r.summary
    print(f"  {label:6s} {s['duration_s']:7.3f} s = marking {s['marking_s']:.3f} + travel "
          f"{s['travel_s']:.3f} s, laser on {s['laser_on_fraction'] * 100:5.1f} %, travel "
          f"{s['travel_length_m'] * 1e3:6.0f} mm, part by part {s['part_by_part_duration_s']:.3f}"
          f" s, max err marking {s['max_err_mm']:.4f} mm, travel {s['max_err_travel_mm']:.3f} mm"
          f", status {r.status}")  # fmt: skip


def dozen(robot) -> None:
    p = Params.defaults(robot)
    for size in (0.025, 0.05):
        print(f"\n2. a sheet of 12 parts ({size * 0.6e3:.0f}–{size * 1e3:.0f} mm) 20–60 mm apart, "
              "drawn in a shuffled order (seed 3)")  # fmt: skip
        cs = sheet(12, size, (0.02, 0.06), seed=3)
        r = {o: plan_job(cs, p, robot, order=o) for o in ("drawn", "auto")}
        r["as drawn"] = plan_job(cs, p, robot, order="drawn", entries="drawn")
        for o in ("as drawn", "drawn", "auto"):
            job_line(o, r[o])
        whole = r["auto"].summary["duration_s"] / r["as drawn"].summary["duration_s"]
        print("  (as drawn: the drawing's order, each contour from its drawn start the drawn way;"
              f" auto ÷ as drawn {whole:.3f})")  # fmt: skip
        a, d = r["auto"].summary, r["drawn"].summary
        pbp = a["part_by_part_duration_s"]
        alone = pbp - a["duration_s"]
        print(f"  auto ÷ drawn duration {a['duration_s'] / d['duration_s']:.3f}; auto ÷ its part-"
              f"by-part baseline {a['duration_s'] / pbp:.3f} ({alone * 1e3:.0f} ms shorter); the "
              f"job's travel is {a['travel_s'] / a['duration_s'] * 100:.1f} % of its time, the "
              f"marking itself {a['marking_s']:.3f} s against {a['path_length_m'] / 0.53:.3f} s "
              "of contour at 0.53 m/s")  # fmt: skip
        print(f"  entry speeds (m/s): {sorted(set(a['entry_speed_m_s'][1:]))}")
    print("  the same sheet with other part sizes and other shuffles (12 parts, 20–60 mm apart;")
    print("  where the travel is a larger share of the job the order counts for more):")
    for size in (0.015, 0.025, 0.035, 0.05, 0.07):
        row = []
        for seed in SEEDS:
            cs = sheet(12, size, (0.02, 0.06), seed=seed)
            r = {o: plan_job(cs, p, robot, order=o).summary for o in ("drawn", "auto")}
            as_drawn = plan_job(cs, p, robot, order="drawn", entries="drawn").summary
            row.append((r["auto"]["duration_s"] / r["drawn"]["duration_s"],
                        r["auto"]["duration_s"] / as_drawn["duration_s"],
                        r["auto"]["laser_on_fraction"],
                        r["auto"]["duration_s"] / r["auto"]["part_by_part_duration_s"]))  # fmt: skip
        ratio, whole, on, pbp = (np.array(x) for x in zip(*row, strict=True))
        print(f"    parts {size * 0.6e3:2.0f}–{size * 1e3:2.0f} mm: auto ÷ drawn "
              f"{' '.join(f'{x:.3f}' for x in ratio)} (seeds {SEEDS}; median "
              f"{np.median(ratio):.3f}); auto ÷ as drawn {' '.join(f'{x:.3f}' for x in whole)} "
              f"(median {np.median(whole):.3f}); laser on {np.median(on) * 100:.0f} %, auto ÷ "
              f"part by part {np.median(pbp):.3f} (medians)")  # fmt: skip


def scaling(robot, sizes, repeat: int) -> None:
    print("\n3. compute against motion (parts of 10–16 mm, 20–30 mm apart; medians)")
    print("   wall: order + split + plan + simulate, the part-by-part baseline apart; CPU: the")
    print("   whole call, baseline included (the load leaves us part of a core: CPU is the")
    print("   machine-independent figure)")
    print(f"{'contours':>8s} {'motion':>9s} {'wall':>8s} {'÷':>6s} {'CPU all':>8s} {'÷':>6s} "
          f"{'wall/contour':>12s} {'order':>8s} {'split':>8s} {'plan':>8s} {'simulate':>9s}")  # fmt: skip
    p = Params.defaults(robot)
    plan_job(sheet(3, 0.016, (0.02, 0.03)), p, robot)  # the optimal planner's kernels loaded
    for n in sizes:
        cs = sheet(n, 0.016, (0.02, 0.03), seed=n)
        walls, cpus, tms, r = [], [], [], None
        for _ in range(repeat):
            c0 = time.process_time()
            r = plan_job(cs, p, robot)
            cpus.append(time.process_time() - c0)
            tm = r.timings_ms
            walls.append((tm["total"] - tm.get("part_by_part", 0.0)) / 1e3)
            tms.append(tm)
        assert r is not None and r.ok, r.message if r else ""
        w, c = statistics.median(walls), statistics.median(cpus)
        med = {k: statistics.median(t.get(k, 0.0) for t in tms) for k in tms[0]}
        dur = r.summary["duration_s"]
        print(
            f"{n:8d} {dur:7.2f} s {w:6.2f} s {dur / w:5.1f}× {c:6.2f} s {dur / c:5.1f}× "
            f"{w / n * 1e3:9.1f} ms {med['order']:6.0f} ms {med['split']:6.0f} ms "
            f"{med['plan']:6.0f} ms {med['simulate']:7.0f} ms"
        )
    cs = sheet(200, 0.016, (0.02, 0.03), seed=7)
    ts, cpu = [], []
    for _ in range(max(5, repeat)):
        t0, c0 = time.perf_counter(), time.process_time()
        order_job(cs, "auto")
        ts.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    print(
        f"ordering 200 contours (auto: nearest neighbour + 2-opt + entries): median "
        f"{statistics.median(ts) * 1e3:.0f} ms wall, {statistics.median(cpu) * 1e3:.0f} ms CPU "
        f"(of {len(ts)}; wall/CPU shows the share of a core the load left us)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="12 and 50 contours only")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    robot = load_robot()
    print(f"load average at start: {load()}")
    run(Design(load_contour(ASSETS_DIR / "contours" / "paper_fig2.csv")), robot)  # compile
    timing_table(robot)
    cusp_table(robot, "ideal")
    cusp_table(robot, "default")
    dozen(robot)
    scaling(robot, (12, 50) if args.quick else (12, 50, 100, 200), args.repeat)
    print(f"\nload average at end: {load()}")


if __name__ == "__main__":
    main()
