"""The design — contour, placement, knots and parameters — and the one schema of its parameters.

Every parameter of a run is declared once here (:data:`PARAMS`): its name (the SI value's unit in
the name), type, unit, range, default, a label and a help text in plain words, and the units the
designer and the command line show it in. The command line's flags (:mod:`mmlib.cli.options`), the
designer's widgets, the design file (:mod:`mmlib.io.design_file`) and the sweep study's keys
(:mod:`mmlib.analysis.sweep`) are made from this table; none of them keeps a default or a range of
its own. :class:`Params` validates itself on construction, so a value that is out of range never
exists; the message names the parameter in plain words, its range and its unit.

Defaults that describe the robot — the planning reserve α, the torque limits, the PD gains and the
servo periods — come from the robot description (``assets/robots/macro_micro.toml``), the one place
that records them with their sources: :meth:`Params.defaults` reads them from a
:class:`~mmlib.model.params.RobotParams`. Every other default is a literal below.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from functools import cached_property
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from mmlib.model.params import RobotParams
from mmlib.schema import ParamError
from mmlib.schema import Spec as BaseSpec
from mmlib.stages.contour import Contour
from mmlib.stages.elastic import LinkCompensation
from mmlib.stages.job_order import Entries, JobSpec, Order
from mmlib.stages.joint_traj import Interpolation, period_steps
from mmlib.stages.knots import DEFAULT_SPACING_M, validate_knots
from mmlib.stages.layers import Layer, LayerProcess
from mmlib.stages.planner import DEFAULT_GRID_STEP_M, DEFAULT_SPEED_CAP_M_S
from mmlib.stages.scan_stream import HeadProtocol
from mmlib.stages.simulate import MicroMode, SimOptions
from mmlib.stages.split import EndCondition
from mmlib.stages.timing import Timing

if TYPE_CHECKING:  # a type only: a design without a correction never loads the correction code
    from mmlib.model.field_correction import FieldCorrection


class DesignError(ParamError):
    """A parameter, placement or knot value that cannot be used; the message names it."""


# --- the choices -----------------------------------------------------------------------------
class Planner(StrEnum):
    PAPER = "paper"  # constant level of eq 17, forward (eq 22) and backward (eq 23) passes
    OPTIMAL = "optimal"  # time-optimal under the same torque limits (TOPP-RA reachability)


class SplitMethod(StrEnum):
    SPLINE = "spline"  # the paper: chord-length cubic spline through the knots (eqs 1–7)
    OPTIMIZED = "optimized"  # knots placed for the fastest plan that keeps the field
    LOWPASS = "lowpass"  # P low-pass filtered along its arc length


class EndChoice(StrEnum):
    AUTO = "auto"  # periodic for a closed contour, natural for an open one
    NATURAL = EndCondition.NATURAL.value
    CLAMPED = EndCondition.CLAMPED.value
    PERIODIC = EndCondition.PERIODIC.value

    def condition(self) -> EndCondition | None:
        """The split's end condition (None: decided by the contour)."""
        return None if self is EndChoice.AUTO else EndCondition(self.value)


class FromRobot:
    """A default read from the robot description: ``FromRobot("macro.alpha")``."""

    def __init__(self, path: str, scale: float = 1.0) -> None:
        self.path, self.scale = path, scale

    def value(self, robot: RobotParams) -> Any:
        part, name = self.path.split(".")
        v = getattr(getattr(robot, part), name)
        if v is None:  # an optional value the robot file leaves out (the joints' stiffness)
            return None
        if isinstance(v, tuple):
            return tuple(float(x) * self.scale for x in v)
        return float(v) * self.scale

    def __repr__(self) -> str:
        return f"the robot description's {self.path}"


# --- the schema ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Spec(BaseSpec):
    """One design parameter (:class:`mmlib.schema.Spec`); a bad value raises DesignError."""

    error: ClassVar[type[ParamError]] = DesignError


def _lowpass(p: Params) -> bool:
    return p.split and p.split_method is SplitMethod.LOWPASS


def _spline(p: Params) -> bool:
    return p.split and p.split_method is SplitMethod.SPLINE


def _split(p: Params) -> bool:
    return p.split


def _feedforward(p: Params) -> bool:
    return p.split and p.micro_mode is MicroMode.FEEDFORWARD


def _elastic(p: Params) -> bool:
    return p.split and p.joint_stiffness_Nm_rad is not None


# the packaged arm's joints with a first mode near 25 Hz (docs/elastic.md), where a person
# making the joints elastic by hand starts
TYPICAL_STIFFNESS_NM_RAD = (4.1e4, 1.0e4)


MAX_SPEED_M_S = 100.0  # a process speed above this is a units slip (mm/s typed as m/s)

PARAMS: tuple[Spec, ...] = (
    # --- the process ---
    Spec("speed_cap_m_s", "Process speed (m/s)",
         "the laser process speed: the constant-speed level is the lower of this and eq 17's "
         "bound; none lifts the cap", float, DEFAULT_SPEED_CAP_M_S, "m/s", 0.0, MAX_SPEED_M_S, lo_open=True,
         none="none", shown_unit="m/s", step=0.01, flag="--speed"),
    Spec("error_tol_m", "Spot error tolerance (mm)",
         "the simulated spot error a plan may reach and still count as accurate (also what "
         "'find max speed' asks of each speed)", float, 1e-4, "m", 1e-7, 0.01,
         shown_unit="mm", shown_scale=1e3, step=0.01, flag="--tolerance", flag_unit="mm",
         flag_scale=1e3),
    # --- the split ---
    Spec("split", "Split the contour (arm on a smooth path)",
         "on: the arm follows the smooth path P_M and the scanner adds P − P_M (the paper's "
         "method); off: the unsplit baseline, the arm on P with the scanner held at zero",
         bool, True, flag="--no-split", group="split"),
    Spec("split_method", "Split method",
         "spline: a cubic spline through the knots (the paper); optimized: knots placed for the "
         "fastest plan that keeps the scanner in its field; lowpass: the contour low-pass "
         "filtered", SplitMethod, SplitMethod.SPLINE, flag="--split", group="split",
         applies=_split, words=("a spline through the knots (the paper)",
                                "knots placed for the fastest plan", "the contour smoothed")),
    Spec("end", "Spline ends",
         "the spline's end conditions: auto is periodic for a closed contour and natural for an "
         "open one; clamped uses the contour's end tangents", EndChoice, EndChoice.AUTO,
         flag="--end", group="split", applies=_split,
         words=("periodic if closed, else natural", "no bending at the ends",
                "along the contour's end tangents", "the start joins the end smoothly")),
    Spec("knot_spacing_m", "Knot spacing (mm)",
         "the largest distance between automatically placed knots", float, DEFAULT_SPACING_M,
         "m", 2e-3, 10.0, shown_unit="mm", shown_scale=1e3, step=1.0, flag="--knot-spacing",
         flag_unit="mm", flag_scale=1e3, group="split", applies=_spline),
    Spec("lowpass_cutoff_m", "Low-pass cut-off (mm)",
         "the cut-off wavelength of the low-pass split; auto: from the scan field",
         float, None, "m", 1e-4, 10.0, none="auto", typical=0.053, shown_unit="mm", shown_scale=1e3,
         step=1.0, flag="--cutoff", flag_unit="mm", flag_scale=1e3, group="split",
         applies=_lowpass),
    Spec("field_margin_m", "Field margin (mm)",
         "how far inside its field the scanner must stay on the planned path (it also corrects "
         "the arm's tracking error)", float, 0.0, "m", 0.0, 0.01, shown_unit="mm",
         shown_scale=1e3, step=0.1, flag="--field-margin", flag_unit="mm", flag_scale=1e3,
         group="split", applies=_split),
    # --- the planner ---
    Spec("planner", "Planner",
         "paper: the paper's constant-speed planner (eqs 17, 22, 23); optimal: time-optimal "
         "under the same torque limits", Planner, Planner.PAPER, flag="--planner",
         group="planner", words=("constant speed (the paper)", "fastest under the torque and drive limits")),
    Spec("timing", "Timing",
         "spot: the spot moves along the contour at the process speed (a smooth s ↔ S, the arm "
         "planned along it); paper: s ↔ S linear between knots as in the paper, the spot faster "
         "than the process speed where the scanner covers extra length", Timing, Timing.SPOT,
         flag="--timing", group="planner", applies=_split,
         words=("the spot at the process speed", "linear between knots (the paper)")),
    Spec("alpha", "Torque reserve α",
         "the share of the torque limits the planner may use (eq 11); the rest is kept for the "
         "controller", float, FromRobot("macro.alpha"), "", 0.0, 1.0, lo_open=True, step=0.01,
         flag="--alpha", group="planner"),
    Spec("grid_step_m", "Planning grid step (mm)",
         "the step ΔS of the planning grid along the arm's path", float, DEFAULT_GRID_STEP_M, "m", 1e-5, 0.1,
         shown_unit="mm", shown_scale=1e3, step=0.1, flag="--grid-step-mm", flag_unit="mm",
         flag_scale=1e3, group="planner", old_flag="--grid-step", old_flag_unit="m"),
    # --- the arm's controller ---
    Spec("tau_limit_Nm", "Torque limits (N·m)",
         "the joint motors' torque limits τM1, τM2", tuple, FromRobot("macro.tau_limit_Nm"),
         "N·m", 0.0, 1e5, lo_open=True, shown_unit="N·m", step=1.0, flag="--tau-limit",
         group="controller"),
    Spec("jerk_limit_rad_s3", "Jerk limits (rad/s³)",
         "the drives' jerk limits, per drive, on the angles they move (θM1, θM2: the paper's "
         "absolute angles): both planners keep |dα/dt| under them on the exported trajectory "
         "(the elbow angle θM2 − θM1 then sees up to twice: max_elbow_jerk_rad_s3); none lifts "
         "them (the paper's ideal drives)", tuple,
         FromRobot("macro.jerk_limit_rad_s3"), "rad/s³", 0.0, 1e9, lo_open=True, none="none",
         typical=(2000.0, 2000.0), shown_unit="rad/s³", step=100.0, flag="--jerk-limit",
         group="controller"),
    Spec("torque_rate_limit_Nm_s", "Torque-rate limits (N·m/s)",
         "the drives' joint torque-rate limits, per joint: both planners keep |dτ/dt| under "
         "them on the exported trajectory; none lifts them", tuple,
         FromRobot("macro.torque_rate_limit_Nm_s"), "N·m/s", 0.0, 1e9, lo_open=True,
         none="none", typical=(1e4, 3e3), shown_unit="N·m/s", step=100.0, flag="--torque-rate-limit",
         group="controller"),
    Spec("kp", "Position gains Kp (N·m/rad)",
         "the PD controller's position gains of eq 24, per joint", tuple, FromRobot("macro.kp"),
         "N·m/rad", 0.0, 1e8, shown_unit="N·m/rad", step=10.0, flag="--kp", group="controller"),
    Spec("kv", "Velocity gains Kv (N·m·s/rad)",
         "the PD controller's velocity gains of eq 24, per joint", tuple, FromRobot("macro.kv"),
         "N·m·s/rad", 0.0, 1e7, shown_unit="N·m·s/rad", step=1.0, flag="--kv",
         group="controller"),
    Spec("macro_period_s", "Arm servo period (ms)",
         "the arm controller's sample period (zero-order hold)", float,
         FromRobot("macro.period_s"), "s", 0.0, 1.0, lo_open=True, shown_unit="ms",
         shown_scale=1e3, step=0.1, flag="--macro-period", flag_unit="ms", flag_scale=1e3,
         group="controller"),
    Spec("encoder_quantization", "Encoder quantization",
         "the arm's encoders read whole counts (20 bits per turn); off: ideal angles", bool,
         True, flag="--no-quantization", group="controller"),
    # --- the scanner ---
    Spec("micro_mode", "Scanner command",
         "feedforward: the galvo's inverse model with the arm's error predicted over the period "
         "(default); interp: the paper's target interpolation within each arm period", MicroMode,
         MicroMode.FEEDFORWARD, flag="--micro-mode", group="scanner", applies=_split,
         words=("targets interpolated in each arm period (the paper)",
                "the galvo's inverse model, arm error predicted")),  # MicroMode's order
    Spec("micro_period_s", "Scanner servo period (ms)",
         "the galvo controller's sample period; the arm's period must be a whole multiple of it",
         float, FromRobot("micro.period_s"), "s", 0.0, 0.1, lo_open=True, shown_unit="ms",
         shown_scale=1e3, step=0.01, flag="--micro-period", flag_unit="ms", flag_scale=1e3,
         group="scanner"),
    Spec("voltage_limit", "Limit galvo commands to ±10 V",
         "the galvo amplifiers' command limit; off: unlimited commands", bool, True,
         flag="--no-voltage-limit", group="scanner", applies=_split),
    Spec("galvo_feedback", "Galvo angle loop",
         "an outer loop on the mirrors' angle sensors (feedforward mode)", bool, False,
         flag="--galvo-feedback", group="scanner", applies=_feedforward),
    # --- the plant's joints ---
    Spec("joint_stiffness_Nm_rad", "Joint stiffness (N·m/rad)",
         "the simulated arm's joint stiffness per drive (two-mass joints with the robot file's "
         "damping and motor inertia); none: rigid joints", tuple,
         FromRobot("joints.stiffness_Nm_rad"), "N·m/rad", 0.0, 1e9, lo_open=True, none="none",
         typical=TYPICAL_STIFFNESS_NM_RAD, shown_unit="N·m/rad", step=1000.0,
         flag="--joint-stiffness", group="controller"),
    Spec("link_compensation", "Scanner's deflection compensation",
         "where the scanner's online correction takes the elastic arm's link angles from: "
         "sensor: the robot file's link-side sensor and the plan's deflection; plan: the plan's "
         "deflection τ/K only; none: the motor encoders", LinkCompensation,
         LinkCompensation.SENSOR, flag="--link-compensation", group="scanner", applies=_elastic,
         words=("the motor encoders only", "the plan's deflection τ/K",
                "the link-side sensor and the plan")),
    # --- what the cell's controllers take (the exports) ---
    Spec("controller_period_s", "Controller period (ms)",
         "the period of the exported joint trajectory's points (--mcap), a whole multiple of "
         "the plan's scanner servo period; the controller interpolates between them",
         float, 1e-3, "s", 0.0, 1.0, lo_open=True, shown_unit="ms", shown_scale=1e3, step=0.1,
         flag="--controller-period-ms", flag_unit="ms", flag_scale=1e3, group="export"),
    Spec("interpolation", "Controller interpolation",
         "how the joint controller interpolates between the points (ROS 2's "
         "joint_trajectory_controller): linear from positions, cubic with velocities, quintic "
         "with accelerations; the summary's controller_added_error_mm is for this one",
         Interpolation, Interpolation.QUINTIC, flag="--interpolation", group="export",
         words=("from positions", "positions and velocities",
                "positions, velocities and accelerations")),
    Spec("xy2_protocol", "Scan head protocol",
         "the scan head's command stream (--xy2): xy2-100 carries 16-bit positions, sl2-100 "
         "20-bit, every 10 µs", HeadProtocol, HeadProtocol.XY2_100, flag="--xy2-protocol",
         group="export", words=("16-bit positions", "20-bit positions")),
    Spec("laser_on_delay_s", "Laser on delay (µs)",
         "the laser's delay from its gate rising to the beam: the exported gate rises this much "
         "before the spot reaches a contour", float, FromRobot("controller.laser_on_delay_s"),
         "s", 0.0, 0.01, shown_unit="µs", shown_scale=1e6, step=10.0,
         flag="--laser-on-delay-us", flag_unit="µs", flag_scale=1e6, group="export"),
    Spec("laser_off_delay_s", "Laser off delay (µs)",
         "the laser's delay from its gate falling to the beam going off: the exported gate "
         "falls this much before the spot leaves a contour", float,
         FromRobot("controller.laser_off_delay_s"), "s", 0.0, 0.01, shown_unit="µs",
         shown_scale=1e6, step=10.0, flag="--laser-off-delay-us", flag_unit="µs",
         flag_scale=1e6, group="export"),
)  # fmt: skip
SPECS: Mapping[str, Spec] = {s.name: s for s in PARAMS}
ROBOT_FIELDS = tuple(s.name for s in PARAMS if isinstance(s.default, FromRobot))


def _default(name: str) -> Any:
    """A field's default as :data:`PARAMS` declares it; the robot's fields have none here
    (:meth:`Params.defaults` reads them from a robot description)."""
    default = SPECS[name].default
    assert not isinstance(default, FromRobot), name
    return default


@dataclass(frozen=True, kw_only=True)
class Params:
    """Every parameter of a run, in SI units, valid by construction (see :data:`PARAMS`).

    Build the defaults with :meth:`defaults` (the robot description's α, torque limits, gains and
    periods, the literals of :data:`PARAMS` for the rest) and change them with :meth:`replace`.
    """

    speed_cap_m_s: float | None = _default("speed_cap_m_s")
    error_tol_m: float = _default("error_tol_m")
    split: bool = _default("split")
    split_method: SplitMethod = _default("split_method")
    end: EndChoice = _default("end")
    knot_spacing_m: float = _default("knot_spacing_m")
    lowpass_cutoff_m: float | None = _default("lowpass_cutoff_m")
    field_margin_m: float = _default("field_margin_m")
    planner: Planner = _default("planner")
    timing: Timing = _default("timing")
    alpha: float
    grid_step_m: float = _default("grid_step_m")
    tau_limit_Nm: tuple[float, float]
    jerk_limit_rad_s3: tuple[float, float] | None
    torque_rate_limit_Nm_s: tuple[float, float] | None
    kp: tuple[float, float]
    kv: tuple[float, float]
    macro_period_s: float
    encoder_quantization: bool = _default("encoder_quantization")
    micro_mode: MicroMode = _default("micro_mode")
    micro_period_s: float
    voltage_limit: bool = _default("voltage_limit")
    galvo_feedback: bool = _default("galvo_feedback")
    joint_stiffness_Nm_rad: tuple[float, float] | None
    link_compensation: LinkCompensation = _default("link_compensation")
    controller_period_s: float = _default("controller_period_s")
    interpolation: Interpolation = _default("interpolation")
    xy2_protocol: HeadProtocol = _default("xy2_protocol")
    laser_on_delay_s: float
    laser_off_delay_s: float

    def __post_init__(self) -> None:
        for spec in PARAMS:
            object.__setattr__(self, spec.name, spec.check(getattr(self, spec.name)))
        try:
            period_steps(self.controller_period_s, self.micro_period_s)
        except ValueError as e:
            raise DesignError(str(e)) from None
        n = self.macro_period_s / self.micro_period_s
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise DesignError(
                f"the arm servo period ({SPECS['macro_period_s'].shown(self.macro_period_s)}) "
                "must be a whole multiple of the scanner servo period "
                f"({SPECS['micro_period_s'].shown(self.micro_period_s)})"
            )
        if round(n) > 1000:
            raise DesignError(
                "the scanner servo period must be at least 1/1000 of the arm servo period"
            )

    @staticmethod
    def defaults(robot: RobotParams | None = None, **changes: Any) -> Params:
        """The defaults of :data:`PARAMS` for ``robot`` (default: the packaged robot, whose file
        ``RobotParams()`` equals — a test keeps them equal)."""
        robot = robot if robot is not None else RobotParams()
        kw = {
            s.name: s.default.value(robot) if isinstance(s.default, FromRobot) else s.default
            for s in PARAMS
        }
        return Params(**{**kw, **changes})

    def replace(self, **changes: Any) -> Params:
        unknown = sorted(set(changes) - set(SPECS))
        if unknown:
            raise DesignError(f"unknown parameter {unknown[0]!r}: use {', '.join(SPECS)}")
        return dataclasses.replace(self, **changes)

    def applies(self, name: str) -> bool:
        """Does parameter ``name`` matter for this design (the cut-off only for lowpass, …)?"""
        f = SPECS[name].applies
        return f is None or f(self)

    @property
    def uses_knots(self) -> bool:
        """The design's knots define P_M (the other split methods place their own)."""
        return _spline(self)

    # --- what the stages take ----------------------------------------------------------------
    def robot(self, base: RobotParams) -> RobotParams:
        """``base`` with this design's α, torque limits, gains and periods."""
        try:
            macro = dataclasses.replace(
                base.macro,
                alpha=self.alpha,
                tau_limit_Nm=self.tau_limit_Nm,
                jerk_limit_rad_s3=self.jerk_limit_rad_s3,
                torque_rate_limit_Nm_s=self.torque_rate_limit_Nm_s,
                kp=self.kp,
                kv=self.kv,
                period_s=self.macro_period_s,
            )
            micro = dataclasses.replace(base.micro, period_s=self.micro_period_s)
            joints = dataclasses.replace(base.joints, stiffness_Nm_rad=self.joint_stiffness_Nm_rad)
            # replace, not rebuild: the head, controller and sensor tables of the file stay
            return dataclasses.replace(base, macro=macro, micro=micro, joints=joints)
        except ValueError as e:
            raise DesignError(str(e)) from None

    def sim_options(self) -> SimOptions:
        return SimOptions(
            split=self.split,
            micro_mode=self.micro_mode,
            voltage_limit=self.voltage_limit,
            encoder_quantization=self.encoder_quantization,
            galvo_feedback=self.galvo_feedback,
            link_compensation=self.link_compensation,
        )

    # --- as data -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values by parameter name (enums as their words, pairs as lists)."""
        out: dict[str, Any] = {}
        for s in PARAMS:
            v = getattr(self, s.name)
            out[s.name] = (
                list(v) if isinstance(v, tuple) else (v.value if isinstance(v, StrEnum) else v)
            )
        return out

    def changed(self, other: Params) -> tuple[str, ...]:
        """Names of the parameters whose values differ from ``other``'s."""
        return tuple(s.name for s in PARAMS if getattr(self, s.name) != getattr(other, s.name))


# --- placement -------------------------------------------------------------------------------
MAX_OFFSET_M = 1e3  # farther from the base than this is a units slip
PLACEMENT_SPECS: tuple[Spec, ...] = (
    Spec("offset_m", "Offset (mm)",
         "where the drawing's bounding-box centre goes in the arm's base frame; auto: the middle "
         "of the reach", tuple, None, "m", -MAX_OFFSET_M, MAX_OFFSET_M, none="auto",
         shown_unit="mm", shown_scale=1e3, step=1.0, flag="--offset-mm", flag_unit="mm",
         flag_scale=1e3, group="placement", parts=("x", "y")),
    Spec("rotation_deg", "Rotation (deg)",
         "the drawing's rotation about its centre, counter-clockwise", float, 0.0, "deg",
         -3600.0, 3600.0, shown_unit="deg", step=1.0, flag="--rotate-deg", group="placement"),
    Spec("scale", "Scale", "the drawing's scale factor (1: its own size)", float, 1.0, "",
         0.0, 1e6, lo_open=True, step=0.01, flag="--scale", group="placement"),
)  # fmt: skip
PLACEMENT: Mapping[str, Spec] = {s.name: s for s in PLACEMENT_SPECS}


@dataclass(frozen=True)
class Placement:
    """Where a drawing goes in the base frame: its bounding-box centre is moved to ``offset_m``
    after scaling by ``scale`` and rotating by ``rotation_deg`` (counter-clockwise) about it;
    ``offset_m`` None places it in the middle of the reach (the loader decides where)."""

    offset_m: tuple[float, float] | None = None
    rotation_deg: float = 0.0
    scale: float = 1.0

    def __post_init__(self) -> None:
        for spec in PLACEMENT_SPECS:
            object.__setattr__(self, spec.name, spec.check(getattr(self, spec.name)))

    def apply(self, points: np.ndarray, centre: np.ndarray) -> np.ndarray:
        """Map drawing points (m) whose bounding-box centre is ``centre`` into the base frame."""
        a = math.radians(self.rotation_deg)
        R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        q = (np.asarray(points, dtype=float) - centre) * self.scale
        offset = np.zeros(2) if self.offset_m is None else np.asarray(self.offset_m)
        return q @ R.T + offset

    def replace(self, **changes: Any) -> Placement:
        return dataclasses.replace(self, **changes)


# --- reading a drawing -----------------------------------------------------------------------
class DrawingUnits(StrEnum):
    """What one file unit of a drawing is, over what the file says (docs/drawings.md)."""

    MM = "mm"
    IN = "in"
    PX96 = "px96"  # a CSS px, 1/96 in
    PX72 = "px72"  # a PostScript point, 1/72 in (old Illustrator)
    PX90 = "px90"  # 1/90 in (old Inkscape)


DRAWING_UNIT_M = {"mm": 1e-3, "in": 0.0254, "px96": 0.0254 / 96, "px72": 0.0254 / 72,
                  "px90": 0.0254 / 90}  # fmt: skip
DEFAULT_CHORD_TOL_M = 4e-6  # the drawing's curves as chords within 0.004 mm of the true curve
DRAWING_SPECS: tuple[Spec, ...] = (
    Spec("units", "Drawing units",
         "what one unit of the drawing is: file reads the SVG's width, height and viewBox as "
         "CSS does (px = 1/96 in) and the DXF's $INSUNITS; mm, in, px96, px72, px90 override "
         "them (an SVG's user unit, a DXF's drawing unit)", DrawingUnits, None, none="file",
         flag="--units", group="drawing",
         words=("millimetres", "inches", "CSS px (1/96 in)", "points (1/72 in)", "1/90 in")),
    Spec("min_length_m", "Minimum contour length (mm)",
         "contours shorter than this are skipped and named (drafting leftovers, stray dots); "
         "0 keeps every one", float, 1e-3, "m", 0.0, 1.0, shown_unit="mm", shown_scale=1e3,
         step=0.1, flag="--min-length", flag_unit="mm", flag_scale=1e3, group="drawing"),
    Spec("chord_tol_m", "Chord tolerance (mm)",
         "the largest distance between a curve of the drawing (arc, ellipse, spline, Bézier) "
         "and the chords that stand for it", float, DEFAULT_CHORD_TOL_M, "m", 1e-7, 1e-3,
         shown_unit="mm", shown_scale=1e3, step=0.001, flag="--chord-tol", flag_unit="mm",
         flag_scale=1e3, group="drawing"),
)  # fmt: skip
DRAWING: Mapping[str, Spec] = {s.name: s for s in DRAWING_SPECS}


@dataclass(frozen=True)
class DrawingOptions:
    """How a drawing is read: its unit (None: as the file says), the shortest contour kept and
    the chord tolerance of its curves (SI; see :data:`DRAWING_SPECS`)."""

    units: DrawingUnits | None = None
    min_length_m: float = 1e-3
    chord_tol_m: float = DEFAULT_CHORD_TOL_M

    def __post_init__(self) -> None:
        for spec in DRAWING_SPECS:
            object.__setattr__(self, spec.name, spec.check(getattr(self, spec.name)))

    @property
    def unit_m(self) -> float | None:
        """One file unit in metres when overridden (None: the file's own)."""
        return None if self.units is None else DRAWING_UNIT_M[self.units.value]

    def replace(self, **changes: Any) -> DrawingOptions:
        return dataclasses.replace(self, **changes)


# --- the design ------------------------------------------------------------------------------
SOURCE_KINDS = ("asset", "csv", "svg", "dxf", "drawn", "design")
DRAWING_KINDS = ("svg", "dxf")  # sources whose placement stays editable


@dataclass(frozen=True)
class Source:
    """Where the contour came from; a drawing keeps its bytes so its placement stays editable."""

    kind: str = "asset"
    filename: str = ""
    data: bytes = field(default=b"", repr=False)

    def __post_init__(self) -> None:
        if self.kind not in SOURCE_KINDS:
            raise DesignError(
                f"unknown contour source {self.kind!r}: use {', '.join(SOURCE_KINDS)}"
            )

    @property
    def placeable(self) -> bool:
        return self.kind in DRAWING_KINDS and bool(self.data)


Knots = tuple[float, ...]


@dataclass(frozen=True, init=False)
class Design:
    """What is designed: one contour, or a drawing of many marked as one job (one contour is a
    job of one; in the base frame, placement applied), each contour with its own knots (None:
    placed automatically on each run until a person edits that contour's knots), the contour
    the Knots panel edits (``selected``), the job's ``order``, ``entries`` and ``layers`` (the
    process of each layer the contours are on),
    how the drawing was placed, where it came from, the parameters, and the scanner's field
    correction (``mmlib calibrate``; None: the nominal scanner) — the plan then commands through
    it and the simulated head is the one it was measured on.

    ``Design(contour, params, knots_s, ...)`` is a design of one contour; ``Design(contours=...,
    contour_knots=..., selected=...)`` one of many. :attr:`contour` and :attr:`knots_s` are the
    selected contour and its knots, and :meth:`replace` takes them too (changing the selected
    contour's), so what works on one contour works on the selected one of a job."""

    contours: tuple[Contour, ...]
    params: Params
    contour_knots: tuple[Knots | None, ...]
    placement: Placement | None
    source: Source
    correction: FieldCorrection | None = field(compare=False)
    selected: int
    order: str
    entries: str
    layers: tuple[Layer, ...]

    def __init__(
        self,
        contour: Contour | None = None,
        params: Params | None = None,
        knots_s: Any = None,
        placement: Placement | None = None,
        source: Source | None = None,
        correction: FieldCorrection | None = None,
        *,
        contours: Sequence[Contour] | None = None,
        contour_knots: Sequence[Any] | None = None,
        selected: int = 0,
        order: str = Order.AUTO.value,
        entries: str = Entries.AUTO.value,
        layers: Sequence[Layer] = (),
    ) -> None:
        if (contour is None) == (contours is None):
            raise TypeError("a design takes a contour or its contours, one of the two")
        cs = (contour,) if contour is not None else tuple(contours or ())
        if contour is not None:
            contour_knots = (knots_s,)
        elif knots_s is not None:
            raise TypeError("a design of several contours takes contour_knots, not knots_s")
        ks = tuple(contour_knots) if contour_knots is not None else (None,) * len(cs)
        values = {
            "contours": cs,
            "params": params if params is not None else Params.defaults(),
            "contour_knots": ks,
            "placement": placement,
            "source": source if source is not None else Source(),
            "correction": correction,
            "selected": selected,
            "order": str(order),
            "entries": str(entries),
            "layers": tuple(layers),
        }
        for name, v in values.items():
            object.__setattr__(self, name, v)
        self._check()

    def _check(self) -> None:
        n = len(self.contours)
        if n == 0:
            raise DesignError("a design needs at least one contour")
        if len(self.contour_knots) != n:
            raise DesignError(f"{len(self.contour_knots)} knot lists for {n} contours")
        if (
            isinstance(self.selected, bool)
            or not isinstance(self.selected, int)
            or not (0 <= self.selected < n)
        ):
            raise DesignError(f"selected contour {self.selected!r} is not one of 0 … {n - 1}")
        if self.order not in tuple(Order):
            raise DesignError(f"order must be one of {', '.join(Order)}, got {self.order!r}")
        if self.entries not in tuple(Entries):
            raise DesignError(f"entries must be one of {', '.join(Entries)}, got {self.entries!r}")
        ks = tuple(
            None if k is None else check_knots(k, c, i if n > 1 else None)
            for i, (c, k) in enumerate(zip(self.contours, self.contour_knots, strict=True))
        )
        object.__setattr__(self, "contour_knots", ks)

    # --- the selected contour: what a run works on and the Knots panel edits -------------------
    @property
    def contour(self) -> Contour:
        return self.contours[self.selected]

    @property
    def knots_s(self) -> Knots | None:
        """The selected contour's knots (None: automatic)."""
        return self.contour_knots[self.selected]

    @property
    def knots(self) -> np.ndarray | None:
        """The selected contour's knots as an array (None: automatic placement)."""
        return None if self.knots_s is None else np.asarray(self.knots_s, dtype=float)

    # --- the drawing --------------------------------------------------------------------------
    @property
    def is_job(self) -> bool:
        """Several contours, planned as one job (one contour runs the pipeline)."""
        return len(self.contours) > 1

    def knots_by_contour(self) -> dict[int, Knots]:
        """The knots set by hand, by contour index (the others automatic)."""
        return {i: k for i, k in enumerate(self.contour_knots) if k is not None}

    @cached_property  # (one view per design: the same while the design in force stays)
    def job(self) -> JobSpec | None:
        """The job's view of this design (None: one contour), as the job planner takes it."""
        if not self.is_job:
            return None
        hand = tuple(sorted(self.knots_by_contour().items()))
        return JobSpec(self.contours, self.order, self.selected, hand, self.entries, self.layers)

    def with_contours(self, contours: Sequence[Contour]) -> Design:
        """The design of a new drawing: ``contours`` with automatic knots, the first selected,
        the order and entries kept, every layer's process back to the default."""
        return dataclasses.replace(
            self,
            contours=tuple(contours),
            contour_knots=(None,) * len(contours),
            selected=0,
            layers=(),
        )

    def alone(self) -> Design:
        """The selected contour alone, with its knots (the drawing's other contours and its
        layers' processes gone; the order and entries kept for the next drawing)."""
        return self.with_contours((self.contour,)).replace(knots_s=self.knots_s)

    def select(self, i: int) -> Design:
        """Contour i selected (every contour keeps its knots)."""
        return dataclasses.replace(self, selected=i)

    def with_layer(self, name: str, process: LayerProcess) -> Design:
        """With layer ``name``'s process set."""
        rest = tuple(layer for layer in self.layers if layer.name != name)
        return dataclasses.replace(self, layers=(*rest, Layer(name, process)))

    def replace(self, **changes: Any) -> Design:
        """With fields changed; ``contour`` and ``knots_s`` change the selected contour's."""
        if "contour" in changes:
            cs = list(self.contours)
            cs[changes.get("selected", self.selected)] = changes.pop("contour")
            changes["contours"] = tuple(cs)
        if "knots_s" in changes:
            ks = list(changes.get("contour_knots", self.contour_knots))
            ks[changes.get("selected", self.selected)] = changes.pop("knots_s")
            changes["contour_knots"] = tuple(ks)
        return dataclasses.replace(self, **changes)


def check_knots(knots_s: Any, contour: Contour, index: int | None = None) -> tuple[float, ...]:
    """The knots of a design, checked by the split's rules (:func:`mmlib.stages.knots.
    validate_knots`), as a tuple; DesignError naming the problem (and contour ``index``)."""
    try:
        return tuple(float(v) for v in validate_knots(knots_s, contour))
    except ValueError as e:
        where = "" if index is None else f"contour {index}'s knots: "
        raise DesignError(f"{where}{e}") from None


__all__ = [
    "DRAWING",
    "DRAWING_SPECS",
    "DRAWING_UNIT_M",
    "PARAMS",
    "PLACEMENT",
    "PLACEMENT_SPECS",
    "SPECS",
    "Design",
    "DesignError",
    "DrawingOptions",
    "DrawingUnits",
    "EndChoice",
    "FromRobot",
    "HeadProtocol",
    "Interpolation",
    "MicroMode",
    "Params",
    "Placement",
    "Planner",
    "Source",
    "Spec",
    "SplitMethod",
    "Timing",
    "check_knots",
]


def params_table() -> str:
    """The parameters as a Markdown table (``docs/interfaces.md`` holds it; a test keeps it
    equal): name, meaning, unit, range, default, command-line flag."""
    rows = [
        "| parameter | what it is | stored in | range (as shown) | default | flag |",
        "|---|---|---|---|---|---|",
    ]
    for s in (*PARAMS, *PLACEMENT_SPECS):
        if isinstance(s.default, FromRobot):
            default = f"robot file ({s.default.path})"
        elif s.kind is bool:
            default = str(s.default).lower()
        else:
            default = s.shown(s.default) if s.default is not None else (s.none or "")
        if s.choices:
            rng = " \\| ".join(s.choices)
        elif s.kind is bool:
            rng = "true \\| false"
        else:
            rng = s.range_text() + (f" or {s.none}" if s.none else "")
        unit = s.unit or "—"
        flag = f"`{s.flag}`" if s.flag else ""
        rows.append(f"| `{s.name}` | {s.help} | {unit} | {rng} | {default} | {flag} |")
    return "\n".join(rows) + "\n"
