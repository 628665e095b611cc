"""``mmlib run``: split, plan, simulate and export one contour or a saved design."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mmlib.analysis.speed import DEFAULT_KNOT_POLICY, KNOT_POLICIES, max_feasible_speed
from mmlib.cli.common import (
    UsageError,
    capped_note,
    check_outputs,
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
from mmlib.design import Design, Params, Source
from mmlib.io.calibration_io import read_correction
from mmlib.io.contour_io import read_contour
from mmlib.io.export import simulation_csv, summary_json, trajectory_csv
from mmlib.io.knots_file import load_knots
from mmlib.io.robot_file import load_robot
from mmlib.model.params import RobotParams
from mmlib.numerics.kernels import one_shot
from mmlib.pipeline import PipelineResult, run
from mmlib.resources import DEFAULT_ROBOT_FILE
from mmlib.result import WRITTEN, Status
from mmlib.stages.elastic import elastic_note
from mmlib.stages.planner_jerk import limits_message
from mmlib.stages.workspace import fitting_scale, geometry_problem, proposed_scale


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "contour", nargs="?", help="contour file: CSV (x_mm,y_mm or x_m,y_m), SVG or DXF"
    )
    p.add_argument(
        "--design",
        metavar="FILE",
        help="a design saved by the designer (JSON): its contour, knots and parameters; "
        "parameter flags given here change it",
    )
    p.add_argument("--knots", help="knots file: CSV with s_m, or x_mm,y_mm / x_m,y_m points")
    p.add_argument(
        "--max-speed",
        action="store_true",
        help="also find the highest process speed that works (field, galvo limits, error "
        "within the tolerance), as the designer's Find max speed does",
    )
    p.add_argument(
        "--max-speed-knots",
        choices=KNOT_POLICIES,
        default=DEFAULT_KNOT_POLICY,
        help="design: the design's own split at every speed (default); optimize: knots "
        "re-placed for the fastest plan at each speed",
    )
    p.add_argument("--robot", default=str(DEFAULT_ROBOT_FILE), help="robot description (TOML)")
    p.add_argument(
        "--correction",
        metavar="FILE",
        help="scanner field correction (mmlib calibrate --out): plan through it",
    )
    p.add_argument("--out", help="planned trajectory CSV")
    p.add_argument("--sim-out", help="simulation CSV")
    p.add_argument("--summary", help="summary JSON")
    p.add_argument(
        "--elbow-columns",
        action="store_true",
        help="append the elbow joint angle θM2 − θM1 (and its rate) to the CSVs: theta_M2_rad is "
        "the forearm's absolute angle ([P1]'s convention), not the joint angle a controller reads",
    )
    add_export_arguments(p)
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    add_param_flags(p)
    add_placement_flags(p)
    add_drawing_flags(p)


def load_design(args: argparse.Namespace, robot: RobotParams) -> tuple[Design, tuple[str, ...]]:
    """The design the command works on and the loader's notes: a design file, or a contour with
    the default parameters (either with the flags given applied)."""
    placement = placement_from_args(args)
    if args.design and args.contour:
        raise UsageError("give a contour file or --design, not both")
    if args.design:
        if placement is not None:
            raise UsageError("--design carries its placement: leave out the placement flags")
        name = Path(args.design).name
        d = read_design(args.design, robot)
        notes: tuple[str, ...] = ()
        if d.is_job:
            notes = (
                f"{name} holds a job of {len(d.contours)} contours: this runs contour "
                f"{d.selected} alone (mmlib job --design {name} runs the job)",
            )
            d = d.alone()
    elif args.contour:
        loaded = read_contour(
            args.contour, placement=placement, robot=robot, drawing=drawing_from_args(args)
        )
        if placement is not None and loaded.filetype == "csv":
            raise UsageError(
                f"{Path(args.contour).name}: a CSV contour is in the arm's base frame: the "
                "placement flags apply to SVG and DXF drawings"
            )
        kind = loaded.filetype if loaded.filetype != "csv" else "csv"
        d = Design(
            loaded.contour,
            Params.defaults(robot),
            placement=loaded.placement,
            source=Source(kind, Path(args.contour).name),
        )
        notes = loaded.notes
    else:
        raise UsageError("give a contour file (CSV, SVG or DXF) or --design FILE")
    d = d.replace(params=params_from_args(args, d.params))
    if args.knots:
        d = d.replace(knots_s=tuple(load_knots(args.knots, d.contour)))
    if args.correction:
        d = d.replace(correction=read_correction(args.correction))
    return d, notes


def scale_hint(design: Design, robot: RobotParams) -> str:
    """For a drawing out of reach: the --scale that fits it (about its placement's offset)."""
    pl = design.placement
    if pl is None or pl.offset_m is None or geometry_problem(design.contour, robot) is None:
        return ""
    k = fitting_scale(design.contour, pl.offset_m, robot)
    if k is None or k >= 1.0:
        return ""
    return f" (--scale {proposed_scale(pl.scale * k):g} fits)"


def motion_estimate_s(design: Design) -> float | None:
    """The motion's length in time, roughly (the contour at the process speed), to choose the
    kernels' path before planning; ``None`` when no process speed bounds it."""
    v = design.params.speed_cap_m_s
    return None if not v else design.contour.length / v


def _notes(loaded: tuple[str, ...], res: PipelineResult, design: Design) -> list[str]:
    """Every note of the run, as printed and as the summary's ``notes``: the loader's
    decisions (units, placement, paths left out), the scanner's slow-downs and the caps."""
    said = list(loaded)
    if res.slowdown is not None and res.plan is not None:
        said += res.slowdown.notes(res.plan.v_const, design.contour.at)
    said += [n for n in [elastic_note(res.summary)] if n]
    return said + [n for n in [capped_note(design.params.speed_cap_m_s, res.summary)] if n]


def run_command(args: argparse.Namespace) -> int:
    check_outputs(args.out, args.sim_out, args.summary, *export_outputs(args))
    robot = load_robot(args.robot)
    design, notes = load_design(args, robot)
    with one_shot(None if args.max_speed else motion_estimate_s(design)):
        res = run(design, robot, progress=progress_printer(sys.stderr.isatty() and not args.quiet))
    said = _notes(notes, res, design)
    summary = dict(res.summary, notes=said)  # what the run decided and skipped, as printed
    if args.max_speed:
        found = max_feasible_speed(design, robot, knots=args.max_speed_knots)
        summary["max_feasible_speed_m_s"] = found.speed_m_s
        summary["max_feasible_speed_status"] = found.status
        summary["max_feasible_speed_knots"] = found.knots
        if not args.quiet:
            print(found.message)
    if res.traj is not None and res.sim is not None and res.status in WRITTEN:
        lengths = {0: design.contour.length}
        summary |= write_exports(args, res.traj, res.sim, design.params, robot, lengths)
    # a table is formatted only when it is asked for (the two take 0.3–0.7 s at 10 kHz rows)
    if res.traj is not None and args.out:
        write(args.out, trajectory_csv(res.traj, elbow=args.elbow_columns))
    if res.sim is not None and args.sim_out:
        write(args.sim_out, simulation_csv(res.sim, elbow=args.elbow_columns, traj=res.traj))
    write(args.summary, summary_json(summary))
    if res.status is Status.TOLERANCE:  # planned and written: a warning, not bad input
        print(f"warning: tolerance: {res.message}", file=sys.stderr)
    elif not res.ok:
        name = Path(args.contour or args.design).name
        raise UsageError(f"{name}: {res.status}: {res.message}{scale_hint(design, robot)}")
    if over := limits_message(res.summary):  # written too: the drive would see it
        print(f"warning: drive limits: {over}", file=sys.stderr)
    if not args.quiet:
        for note in said:
            print(f"note: {note}")  # stdout: a failed run keeps its one stderr line
        s = res.summary
        name = design.contour.name or Path(args.contour or args.design).name
        print(
            f"{name}: {s['path_length_m'] * 1e3:.1f} mm in "
            f"{s['duration_s']:.3f} s (v_const {s['v_const_m_s']:.3f} m/s, {s['planner']} "
            f"planner, {'split' if s['split'] else 'unsplit'}); max error "
            f"{s['max_err_mm']:.4f} mm, rms {s['rms_err_mm']:.4f} mm; micro offset "
            f"{s['max_micro_offset_mm']:.2f} of ±{s['field_limit_mm']:.2f} mm; computed in "
            f"{s['timings_ms']['total']:.0f} ms"
        )
    if not args.quiet and (args.mcap or args.xy2) and "controller_points" in summary:
        print(export_line(summary))
    return 0
