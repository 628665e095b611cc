"""Can the robot work this contour? The arm's reach and the dead zone around its base, a contour
crossing itself, and — once split — the scanner's field along the planned macro pose (P − P_M in
the forearm frame against the scan field: the micro plan's offset before anything is planned).

Nothing here plans or simulates: these are the cheap checks that come before (and inside) the
pipeline and the knot search.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mmlib.model.params import RobotParams
from mmlib.stages.contour import Contour, self_intersections
from mmlib.stages.micro import rest_offsets
from mmlib.stages.split import Spline

# the folded arm is singular at radius |l1 − l2|: keep the contour this far outside it
DEAD_ZONE_MARGIN_M = 0.05
DEFAULT_MARGIN_M = 1e-3  # the micro also corrects the macro's tracking error: keep 1 mm spare


def geometry_problem(contour: Contour, robot: RobotParams) -> tuple[str, str] | None:
    """(status, message) when the contour itself cannot be worked: out of reach, in the dead zone
    around the base, or crossing itself; None when it is fine."""
    lo, hi = robot.macro.reach_m
    r = np.hypot(contour.points[:, 0], contour.points[:, 1])
    if np.any(r > hi):
        k = int(np.argmax(r > hi))
        x, y = contour.points[k] * 1e3
        return "unreachable", (
            f"contour point {k} at ({x:.1f}, {y:.1f}) mm is outside the arm's reach "
            f"(radius {r[k] * 1e3:.1f} mm > {hi * 1e3:.1f} mm): move or scale the contour"
        )
    dead = lo + DEAD_ZONE_MARGIN_M
    # a segment can pass the base even when its end points do not
    s = contour.resample(1e-3)
    rr = np.hypot(*contour.at(s).T)
    if np.any(rr < dead):
        k = int(np.argmin(rr))
        x, y = contour.at(s[k]) * 1e3
        return "unreachable", (
            f"the contour passes the dead zone around the base at ({x:.1f}, {y:.1f}) mm "
            f"(radius {rr[k] * 1e3:.1f} mm < {dead * 1e3:.1f} mm): move it away from the base"
        )
    cross = self_intersections(contour)
    if len(cross):
        x, y = cross[0] * 1e3
        more = f" and {len(cross) - 1} more place(s)" if len(cross) > 1 else ""
        return "invalid", (
            f"the contour crosses itself at ({x:.1f}, {y:.1f}) mm{more}: "
            "split it into separate contours"
        )
    return None


def geometry_suspects(contours: list[Contour], robot: RobotParams) -> np.ndarray:
    """For each contour, whether :func:`geometry_problem` may refuse it: a sound screen of a whole
    drawing at once (every contour it refuses is flagged; a flagged one may still be fine), so a
    job of hundreds of contours pays numpy's and GEOS's per-call costs once, not per contour.
    Flags: a vertex beyond the reach, a segment nearer the base than the dead zone (its exact
    distance: the check samples the segments), two segments of one contour that meet other than
    at a shared vertex of neighbours."""
    import shapely  # heavy (GEOS): loaded only when a drawing is checked

    lo, hi = robot.macro.reach_m
    owner = np.concatenate([np.full(len(c.path_points) - 1, i) for i, c in enumerate(contours)])
    a = np.vstack([c.path_points[:-1] for c in contours])
    b = np.vstack([c.path_points[1:] for c in contours])
    flag = np.zeros(len(contours), dtype=bool)
    far = (np.hypot(a[:, 0], a[:, 1]) > hi) | (np.hypot(b[:, 0], b[:, 1]) > hi)
    d = b - a
    L2 = d[:, 0] ** 2 + d[:, 1] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.where(L2 > 0, -(a[:, 0] * d[:, 0] + a[:, 1] * d[:, 1]) / L2, 0.0), 0, 1)
    near = np.hypot(a[:, 0] + t * d[:, 0], a[:, 1] + t * d[:, 1]) < lo + DEAD_ZONE_MARGIN_M
    flag[owner[far | near]] = True
    segs = shapely.linestrings(np.stack([a, b], axis=1))
    i, j = shapely.STRtree(segs).query(segs, predicate="intersects")
    same = (j > i) & (owner[i] == owner[j])
    i, j = i[same], j[same]
    first = np.concatenate([[0], np.cumsum([len(c.path_points) - 1 for c in contours])])
    n = first[owner[i] + 1] - first[owner[i]]
    closed = np.array([c.closed for c in contours])[owner[i]]
    ki, kj = i - first[owner[i]], j - first[owner[i]]
    adjacent = (kj == ki + 1) | (closed & (ki == 0) & (kj == n - 1))
    # neighbours share their vertex: they count only when they overlap (as self_intersections)
    overlap = shapely.length(shapely.intersection(segs[i], segs[j])) > 0
    flag[owner[i[~adjacent | overlap]]] = True
    return flag


def _scaled(contour: Contour, centre: np.ndarray, k: float) -> Contour:
    return Contour(centre + k * (contour.points - centre), closed=contour.closed, name=contour.name)


def fitting_scale(
    contour: Contour, centre_m: tuple[float, float], robot: RobotParams, *, rel_tol: float = 1e-3
) -> float | None:
    """The largest factor k ≤ 1 (to ``rel_tol``) for which the contour scaled by k about
    ``centre_m`` (a drawing's placement offset) is in the arm's reach and out of the dead zone;
    1.0 when it already is, None when no factor helps (the centre itself cannot be worked, or
    the contour crosses itself). Bisection: the contour shrinks towards the centre as k falls."""
    c = np.asarray(centre_m, dtype=float)

    def works(k: float) -> bool:
        return geometry_problem(_scaled(contour, c, k), robot) is None

    if works(1.0):
        return 1.0
    lo = 1e-6  # tiny copy of the contour around its centre: in reach iff the centre is
    if not works(lo):
        return None
    hi = 1.0
    while hi - lo > rel_tol * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if works(mid) else (lo, mid)
    return lo


def drawing_fitting_scale(
    contours: list[Contour], centre_m: tuple[float, float], robot: RobotParams
) -> float | None:
    """:func:`fitting_scale` for every contour of a drawing scaled about the same centre: the
    least of theirs (None: some contour no factor helps)."""
    ks = [fitting_scale(c, centre_m, robot) for c in contours]
    return min((k for k in ks if k is not None), default=None) if None not in ks else None


def proposed_scale(s: float) -> float:
    """A fitting scale to propose: rounded down to 3 significant digits (so it still fits)."""
    e = math.floor(math.log10(s)) - 2
    return math.floor(s / 10.0**e + 1e-9) * 10.0**e


@dataclass(frozen=True)
class FieldCheck:
    """P − P_M in the forearm frame along the contour, checked against the field (before planning)."""

    s: np.ndarray = field(compare=False)  # contour arc length (m)
    offset: np.ndarray = field(compare=False)  # (n, 2) offset in the forearm frame (m)
    field_half_m: tuple[float, float] = (0.0, 0.0)
    margin_m: float = 0.0

    @property
    def violation(self) -> np.ndarray:
        lim = np.asarray(self.field_half_m) - self.margin_m
        return np.any(np.abs(self.offset) > lim[None, :], axis=1)

    @property
    def ok(self) -> bool:
        return not bool(np.any(self.violation))

    @property
    def max_offset_m(self) -> float:
        return float(np.max(np.abs(self.offset))) if len(self.offset) else 0.0

    def intervals(self) -> list[tuple[float, float]]:
        """Contour arc-length intervals (m) where the micro would leave the field."""
        v = self.violation.astype(int)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], v, [0]])))
        return [
            (float(self.s[a]), float(self.s[b - 1]))
            for a, b in zip(edges[::2], edges[1::2], strict=True)
        ]

    def message(self) -> str:
        """The pipeline's ``field`` status message ("" when the field is kept)."""
        spans = self.intervals()
        if not spans:
            return ""
        a, b = spans[0]
        return (
            f"the micro leaves its field (max offset {self.max_offset_m * 1e3:.2f} mm, "
            f"field ±{min(self.field_half_m) * 1e3:.2f} mm) at s = "
            f"{a * 1e3:.1f}–{b * 1e3:.1f} mm: add knots near there or lower the speed"
        )


def check_field(
    contour: Contour,
    spline: Spline,
    robot: RobotParams,
    margin_m: float = 0.0,
    step_m: float = 5e-4,
    s_to_S: Callable[[np.ndarray], np.ndarray] | None = None,
) -> FieldCheck:
    """The micro offset P − P_M in the forearm frame at the planned macro pose; ``s_to_S``: the
    s ↔ S correspondence (default: the spline's, linear between knots)."""
    s = np.unique(np.concatenate([contour.resample(step_m), spline.knots_s]))
    off = rest_offsets(spline, robot, (s_to_S or spline.s_to_S)(s), contour.at(s))
    return FieldCheck(s, off, robot.micro.field_half_m, margin_m)


@dataclass(frozen=True)
class FieldReport:
    """Where P − P_M leaves the field less a margin (the designer draws ``intervals``)."""

    ok: bool
    max_offset_m: float  # largest |Xm| or |Ym| along the contour
    field_half_m: float  # smaller half-width of the galvo field
    limit_m: float  # field_half_m − margin
    used: float  # max_offset_m / field_half_m
    worst_s: float  # contour arc length of the largest offset (m)
    intervals: tuple[tuple[float, float], ...]  # contour arc-length spans outside the limit (m)
    message: str
    check: FieldCheck = field(compare=False)  # the samples (s, offset) for plotting


def field_report(
    contour: Contour,
    spline: Spline,
    robot: RobotParams,
    margin_m: float = DEFAULT_MARGIN_M,
    *,
    step_m: float = 5e-4,
) -> FieldReport:
    """Check P − P_M against the field less ``margin_m`` (see :func:`check_field`)."""
    fc = check_field(contour, spline, robot, margin_m, step_m)
    f = float(min(robot.micro.field_half_m))
    mag = np.max(np.abs(fc.offset), axis=1)
    worst = float(fc.s[int(np.argmax(mag))]) if len(mag) else 0.0
    spans = tuple(fc.intervals())
    msg = ""
    if spans:
        where = ", ".join(f"{a * 1e3:.1f}–{b * 1e3:.1f}" for a, b in spans[:4])
        more = f" and {len(spans) - 4} more" if len(spans) > 4 else ""
        msg = (
            f"the micro would leave its field less {margin_m * 1e3:.2f} mm (±{(f - margin_m) * 1e3:.2f}"
            f" mm; max offset {fc.max_offset_m * 1e3:.2f} mm at s = {worst * 1e3:.1f} mm) at "
            f"s = {where}{more} mm: add knots there or narrow the corner windows"
        )
    return FieldReport(
        ok=not spans,
        max_offset_m=fc.max_offset_m,
        field_half_m=f,
        limit_m=f - margin_m,
        used=fc.max_offset_m / f,
        worst_s=worst,
        intervals=spans,
        message=msg,
        check=fc,
    )
