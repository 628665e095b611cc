"""``mmlib job``: every contour of a drawing in one continuous, simulated motion
(:mod:`mmlib.analysis.job`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mmlib.analysis.job import JobResult, plan_design, slower_contours
from mmlib.cli.common import (
    UsageError,
    capped_note,
    check_outputs,
    plural,
    progress_printer,
    read_design,
    write,
)
from mmlib.cli.exports import add_export_arguments, export_line, export_outputs, write_exports
from mmlib.cli.options import (
    add_drawing_flags,
    add_param_flags,
    add_placement_flags,
    drawing_from_args,
    params_from_args,
    placement_from_args,
)
from mmlib.design import Design, Params
from mmlib.io.export import simulation_csv, summary_json, trajectory_csv
from mmlib.io.job_io import read_job_notes
from mmlib.io.process_file import read_process
from mmlib.io.robot_file import load_robot
from mmlib.model.params import RobotParams
from mmlib.resources import DEFAULT_ROBOT_FILE
from mmlib.result import WRITTEN, Status
from mmlib.stages.elastic import elastic_note
from mmlib.stages.job_order import Entries, Order
from mmlib.stages.planner_jerk import limits_message


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "drawing", nargs="?", help="SVG, DXF, or CSV with a contour column (x_mm,y_mm,contour)"
    )
    p.add_argument(
        "--design",
        metavar="FILE",
        help="a job saved by the designer (its contours, order, hand-set knots and parameters); "
        "parameter flags and --order given here change it",
    )
    p.add_argument(
        "--order",
        choices=[o.value for o in Order],
        default=None,
        help="auto: short travel, every contour inside another marked before it (default); "
        "drawn: the drawing's order",
    )
    p.add_argument(
        "--entries",
        choices=[e.value for e in Entries],
        default=None,
        help="auto: each contour entered where, and which way round, the flights in and out "
        "take least time (default); drawn: from its drawn start, the drawn way round",
    )
    p.add_argument(
        "--as-is",
        action="store_true",
        help="keep the drawing's coordinates as the base frame (default: placed in the reach)",
    )
    p.add_argument("--robot", default=str(DEFAULT_ROBOT_FILE), help="robot description (TOML)")
    p.add_argument("--out", help="job trajectory CSV (the planned CSV's columns)")
    p.add_argument("--sim-out", help="simulation CSV")
    p.add_argument("--summary", help="job summary JSON")
    add_export_arguments(p)
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    add_param_flags(p)
    add_placement_flags(p)
    add_drawing_flags(p)
    p.add_argument(
        "--process",
        metavar="FILE.toml",
        help="each layer's process (speed, power, passes, priority, on/off, kerf, lead-in and "
        "lead-out; docs/drawings.md); over a design file's layers for those it names",
    )


def load_job(args: argparse.Namespace, robot: RobotParams) -> tuple[Design, tuple[str, ...]]:
    """The job to plan (contours, order, entries, hand-set knots, layers, parameters): from a
    drawing with the default parameters, or from a design file's job (the flags given applied
    either way), and the loader's notes (the drawing's size and unit, what it skipped)."""
    design, notes = _loaded(args, robot)
    if args.process:
        pf = read_process(args.process)
        given = {x.name: x for x in design.layers}
        given.update({x.name: x for x in pf.for_contours(design.contours) if x.name in
                      {y.name for y in pf.layers} or x.name not in given})  # fmt: skip
        design = design.replace(layers=tuple(given.values()))
    return design, notes


def _loaded(args: argparse.Namespace, robot: RobotParams) -> tuple[Design, tuple[str, ...]]:
    placement = placement_from_args(args)
    if args.design and args.drawing:
        raise UsageError("give a drawing or --design, not both")
    if args.design:
        name = Path(args.design).name
        if placement is not None or args.as_is:
            raise UsageError("--design carries its placement: leave out the placement flags")
        design = read_design(args.design, robot)
        if not design.is_job:
            raise UsageError(f"{name}: holds one contour, not a job: use mmlib run --design")
        return design.replace(
            params=params_from_args(args, design.params),
            order=args.order or design.order,
            entries=args.entries or design.entries,
        ), ()
    if not args.drawing:
        raise UsageError("give a drawing (SVG, DXF, or CSV with a contour column) or --design")
    if args.as_is and placement is not None:
        raise UsageError("--as-is keeps the drawing's coordinates: leave out the placement flags")
    contours, notes = read_job_notes(args.drawing, placement=placement, robot=robot,
                                     as_drawn=args.as_is, drawing=drawing_from_args(args))  # fmt: skip
    params = params_from_args(args, Params.defaults(robot))
    design = Design(contours=contours, params=params, order=args.order or Order.AUTO.value,
                    entries=args.entries or Entries.AUTO.value)  # fmt: skip
    return design, notes


def run_command(args: argparse.Namespace) -> int:
    check_outputs(args.out, args.sim_out, args.summary, *export_outputs(args))
    robot = load_robot(args.robot)
    design, loaded = load_job(args, robot)
    params = design.params
    show = progress_printer(sys.stderr.isatty() and not args.quiet)
    res = plan_design(design, robot, progress=show)
    if res.status not in WRITTEN:  # nothing half-written
        raise UsageError(f"{res.status}: {res.message}")
    notes = _notes(loaded, res, params)
    summary = dict(res.summary, notes=notes)  # the record of what was skipped and why
    traj = res.export_traj()
    if traj is not None and res.sim is not None:
        lengths = {i: c.length for i, c in enumerate(res.contours)}
        summary |= write_exports(args, traj, res.sim, params, robot, lengths)
    if traj is not None and args.out:
        write(args.out, trajectory_csv(traj))
    if res.sim is not None and args.sim_out:
        write(args.sim_out, simulation_csv(res.sim, traj=res.traj))
    write(args.summary, summary_json(summary))
    if res.status is Status.TOLERANCE:
        print(f"warning: tolerance: {res.message}", file=sys.stderr)
    if res.status in WRITTEN and (over := limits_message(res.summary)):  # written too
        print(f"warning: drive limits: {over}", file=sys.stderr)
    if not args.quiet:
        s = res.summary
        for note in notes:
            print(f"note: {note}")
        print(
            f"job of {plural(s['n_contours'], 'contour')} in {s['duration_s']:.3f} s (marking "
            f"{s['marking_s']:.3f} s, travel {s['travel_s']:.3f} s, laser on "
            f"{s['laser_on_fraction'] * 100:.1f} %; part by part {_seconds(s['part_by_part_duration_s'])}"
            f"); max error while marking {s['max_err_mm']:.4f} mm; computed in "
            f"{s['timings_ms']['total']:.0f} ms"
        )
    if not args.quiet and (args.mcap or args.xy2) and "controller_points" in summary:
        print(export_line(summary))
    return 0


def _notes(loaded: tuple[str, ...], res: JobResult, params: Params) -> list[str]:
    """Every note of the job, as printed and as the summary's ``notes``: the loader's, the
    plan's, the scanner's slow-downs, the contours eq 17 holds lower and the speed caps."""
    notes = [*loaded, *res.notes]
    if res.slowdown is not None and res.path is not None:
        notes += res.slowdown.notes(res.v_const, res.path.contour.at)
    s = res.summary
    v = s.get("v_const_m_s") or 0.0
    for c, x in slower_contours(s):  # the torques hold these below the job's marking speed
        notes.append(f"contour {c} is marked at {x:.3f} m/s ({x / v * 100:.0f} % of "
                     f"{v:.3f} m/s: eq 17 on its path), its power scaled with the speed")  # fmt: skip
    return notes + [n for n in [elastic_note(s), capped_note(params.speed_cap_m_s, s)] if n]


def _seconds(x: float | None) -> str:
    """A duration of the summary, which is null where it could not be had (the part-by-part
    baseline of a job whose contour cannot be planned alone from rest to rest)."""
    return "n/a" if x is None else f"{x:.3f} s"
