"""Loading contours from CSV, SVG and DXF files (docs/interfaces.md, "Contour files").

- **CSV** is in the robot's base frame and used as given: a header ``x_mm,y_mm`` or ``x_m,y_m``,
  one point a line; blank lines and ``#`` comments are skipped; a UTF-8 BOM, CRLF line ends,
  spaces, quotes and ``;`` or tab separators are tolerated. A contour whose last row equals its
  first is closed.
- **SVG** and **DXF** go through trimesh's path loading. Curves (arcs, circles, béziers, B-splines)
  are discretised so that the chord error is at most ``chord_tol_m`` (default 0.05 mm) at the placed
  scale. SVG user units are millimetres unless the root ``<svg>`` declares a physical width together
  with a ``viewBox`` (Inkscape's ``width="210mm" viewBox="0 0 210 297"``); SVG's y axis points down,
  so y is flipped to keep the drawing as it looks on screen. DXF units come from ``$INSUNITS``,
  else ``$MEASUREMENT`` (imperial: inches), else millimetres, with a note saying which.
- A drawing is a set of entities joined at shared end points (within 10 µm) into chains.
  :func:`load_contour` takes the **longest** chain and says so in :attr:`LoadedContour.notes`;
  :func:`load_contours` returns every chain. A closed chain starts at the middle of its longest
  segment, so that s = 0 is never a corner.
- Drawings are placed by a :class:`~mmlib.design.Placement` (its offset unset: the drawing's
  bounding-box centre at the radius of best manipulability of the arm, on the +x axis, after its
  rotation and scale; :func:`default_placement`), or kept in their own coordinates
  (``as_drawn=True``, metres from the file's units).

Every bad input raises :class:`~mmlib.stages.contour.ContourError` with one line naming the problem in
the user's terms: it starts with the file's name (when there is one), names the line or element
at fault and what was expected, and never passes on a library's text (lxml, trimesh, numpy). When
trimesh cannot read a drawing, :func:`_svg_problem` / :func:`_dxf_problem` find the reason; trimesh
and numpy are kept from printing warnings or log lines while a drawing is read.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import logging
import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mmlib.design import DEFAULT_CHORD_TOL_M, DrawingOptions, Placement
from mmlib.io.delimited import sniff_delimiter, split_cells
from mmlib.io.drawing_problems import MAX_DRAWING_NUMBER, drawing_problem, shown, xml_problem
from mmlib.io.drawing_read import DXF_UNITS_M as _DXF_UNITS_M
from mmlib.io.drawing_read import (
    Drawing,
    DrawnPath,
    read_dxf,
    read_svg,
    skipped_note,
    unit_words,
)
from mmlib.io.text import check_text, decode_utf8
from mmlib.model.params import RobotParams
from mmlib.stages.contour import Contour, ContourError

SUPPORTED_TYPES = ("csv", "svg", "dxf")
ACCEPTED_HEADERS = ("x_mm,y_mm", "x_m,y_m")
DEFAULT_MIN_LENGTH_M = DrawingOptions().min_length_m
JOIN_TOL_M = 1e-5  # entity end points closer than this are joined (10 µm)
MAX_ABS_COORD_M = 1e3  # anything farther from the base is a units mistake
_HEADER_UNITS = {("x_mm", "y_mm"): 1e-3, ("x_m", "y_m"): 1.0}
_SVG_UNITS_M = {
    "mm": 1e-3,
    "cm": 1e-2,
    "q": 2.5e-4,
    "in": 0.0254,
    "pt": 0.0254 / 72,
    "pc": 0.0254 / 6,
}


# --- placement -------------------------------------------------------------------------------
def default_placement(contour_bounds: tuple[np.ndarray, np.ndarray], robot=None) -> Placement:
    """Centre a drawing (bounds ``(lo, hi)`` in metres) on the +x axis inside the reach annulus.

    The centre goes to the radius sqrt(l1² + l2²), where the elbow is at 90° and the arm is best
    conditioned, moved inwards or outwards as far as needed for the whole bounding box to fit in the
    annulus with a 5 % margin; a drawing too large to fit is centred at the annulus's mid radius.
    Rotation 0, scale 1 (the drawing keeps its size).
    """
    macro = (robot if robot is not None else RobotParams()).macro
    r_in, r_out = macro.reach_m
    lo, hi = (np.asarray(b, dtype=float) for b in contour_bounds)
    half_w, half_h = (hi - lo) / 2.0
    margin = 0.05 * (r_out - r_in)
    best = math.hypot(macro.l1_m, macro.l2_m)
    # x range of centres for which every corner of the box lies in [r_in, r_out] (on +x axis)
    x_min = r_in + margin + half_w
    x_max_sq = (r_out - margin) ** 2 - half_h**2
    x_max = math.sqrt(x_max_sq) - half_w if x_max_sq > 0 else -math.inf
    x = min(max(best, x_min), x_max) if x_min <= x_max else 0.5 * (r_in + r_out)
    return Placement(offset_m=(x, 0.0))


def _placed_in_reach(points: np.ndarray, centre: np.ndarray, placement: Placement, robot):
    """``placement`` with the offset that puts the rotated and scaled drawing in the middle of
    the reach (:func:`default_placement` of its placed bounding box)."""
    q = placement.replace(offset_m=(0.0, 0.0)).apply(points, centre)
    lo, hi = q.min(axis=0), q.max(axis=0)
    at = np.asarray(default_placement((lo, hi), robot).offset_m) - 0.5 * (lo + hi)
    # whole micrometres: the note's figures typed back (--offset-mm, the designer) are the same
    um = [float(f"{v * 1e3:.3f}") / 1e3 for v in at]
    return placement.replace(offset_m=(um[0], um[1]))


# --- result ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LoadedContour:
    """A loaded contour with what the loader decided on the way (for the designer to show)."""

    contour: Contour
    filetype: str
    unit_m: float  # size of one file unit in metres
    placement: Placement | None  # None: CSV used as given
    notes: tuple[str, ...] = ()
    n_paths: int = 1  # contours the drawing gave (after the strays were skipped)
    size_m: tuple[float, float] = (0.0, 0.0)  # the drawing's width and height as drawn
    unit_why: str = ""  # why a file unit has the size unit_m: "from width=..."
    skipped: tuple[tuple[str, int], ...] = ()  # (kind, count) of entities not marked


# --- reading bytes -----------------------------------------------------------------------------
def _read_source(source, name, filetype, max_bytes) -> tuple[bytes, str, str]:
    if isinstance(source, str | Path):
        p = Path(source)
        if not p.exists():
            raise _NamedError(f"contour file not found: {p}")
        if not p.is_file():
            raise _NamedError(
                f"{p} is a folder, not a contour file: give a .csv, .svg or .dxf file"
            )
        size = p.stat().st_size
        if size > max_bytes:
            raise ContourError(
                f"contour file is {size:,} bytes, over the limit of {max_bytes:,} bytes: "
                "simplify or split it"
            )
        data = p.read_bytes()
        name = name or p.stem
        ext = p.suffix
    elif isinstance(source, bytes | bytearray | memoryview):
        data = bytes(source)
        ext = Path(name).suffix if name else ""
        name = Path(name).stem if name else "contour"
    else:
        raise ContourError(
            f"cannot read a contour from a {type(source).__name__}: give a path or bytes"
        )
    if len(data) > max_bytes:
        raise ContourError(
            f"contour data is {len(data):,} bytes, over the limit of {max_bytes:,} bytes: "
            "simplify or split it"
        )
    ftype = (filetype or ext).lower().lstrip(".")
    if not ftype:
        ftype = _sniff(data)
    if ftype not in SUPPORTED_TYPES:
        raise ContourError(
            f"unknown contour file type '{ftype}': supported are .csv, .svg and .dxf"
        )
    return data, name, ftype


def _sniff(data: bytes) -> str:
    head = data[:4096].lstrip(b"\xef\xbb\xbf \t\r\n").lower()
    if head.startswith(b"<") and b"<svg" in data[:65536].lower():
        return "svg"
    if head.startswith(b"autocad binary dxf") or re.search(
        rb"(^|\n)\s*0\s*\r?\n\s*section\s*\r?\n", head
    ):
        return "dxf"
    return "csv"


class _NamedError(ContourError):
    """A message that already names the file (not prefixed again)."""


def _label(source, name: str | None, filetype: str | None) -> str:
    """The file name the user knows, for the front of every message ('' if there is none)."""
    if isinstance(source, str | Path):
        return Path(source).name
    if not name:
        return ""
    if filetype and not Path(name).suffix:  # bytes named by their stem (the designer's uploads)
        name = f"{name}.{filetype.lower().lstrip('.')}"
    return _clean_name(name)


def _clean_name(name: str) -> str:
    out = "".join(c if c.isprintable() else "?" for c in str(name))
    return out if len(out) <= 80 else out[:79] + "…"


def _named(label: str, e: ContourError) -> ContourError:
    if not label or isinstance(e, _NamedError) or str(e).startswith(label):
        return e
    return ContourError(f"{label}: {e}")


def _check_text(data: bytes, what: str) -> None:
    if not data.strip(b"\xef\xbb\xbf \t\r\n\x0b\x0c"):
        raise ContourError(f"{what} file is empty: it holds no points; export the contour again")
    check_text(data, f"{what} file", ContourError, binary=f"not text: export it as text {what}")


def _decode_utf8(data: bytes, what: str) -> str:
    return decode_utf8(data, f"{what} file", ContourError)


def _minus_hint(cell: str) -> str:
    if "\u2212" in cell:
        return " (its minus sign is the typographic '−': use '-')"
    if "," in cell:
        return " (a decimal comma? use '.' for decimals)"
    return ""


# --- CSV ---------------------------------------------------------------------------------------
def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _parse_csv(text: str, max_points: int) -> tuple[np.ndarray, float]:
    """Points (m) and the unit of the file's header, from CSV text."""
    header = None
    unit = 1.0
    rows: list[tuple[float, float]] = []
    lines = [raw.split("#", 1)[0].strip() for raw in text.splitlines()]
    delim = sniff_delimiter(line for line in lines if line)
    for lineno, line in enumerate(lines, start=1):
        if not line:
            continue
        if header is None:
            cells = [c.lower() for c in split_cells(line, delim, keep=2)]
            if all(_is_number(c) for c in cells if c):
                raise ContourError(
                    f"CSV line {lineno} is data but a header must come first: add a header line "
                    f"{' or '.join(repr(h) for h in ACCEPTED_HEADERS)}"
                )
            key = tuple(cells)
            if key not in _HEADER_UNITS:
                raise ContourError(
                    f"CSV header {shown(line, 60)} is not accepted: use "
                    f"{' or '.join(repr(h) for h in ACCEPTED_HEADERS)} (units in the names)"
                )
            header, unit = key, _HEADER_UNITS[key]
            continue
        cells = split_cells(line, delim, keep=2)
        if len(cells) != 2:
            raise ContourError(f"CSV line {lineno}: expected 2 values (x, y), found {len(cells)}")
        xy = []
        for axis, c in zip("xy", cells, strict=True):
            try:
                v = float(c)
            except ValueError:
                raise ContourError(
                    f"CSV line {lineno}: {axis} value {shown(c)} is not a number{_minus_hint(c)}"
                ) from None
            if not math.isfinite(v):
                raise ContourError(
                    f"CSV line {lineno}: {axis} is {shown(c)[1:-1]}; every coordinate must be "
                    "a finite number"
                )
            if abs(v * unit) > MAX_ABS_COORD_M:
                raise ContourError(
                    f"CSV line {lineno}: {axis} = {shown(c)[1:-1]} {header[0][2:]} is over "
                    f"{MAX_ABS_COORD_M:g} m from the base; check the units in the header"
                )
            xy.append(v)
        rows.append((xy[0], xy[1]))
        if len(rows) > max_points:
            raise ContourError(
                f"CSV has more than {max_points:,} points (the limit): simplify the contour"
            )
    if header is None:
        raise ContourError(
            "CSV file holds only comments or blank lines: add a header "
            f"{' or '.join(repr(h) for h in ACCEPTED_HEADERS)} and points"
        )
    if not rows:
        raise ContourError("CSV file has a header but no points")
    return np.asarray(rows, dtype=float) * unit, unit


def _make_contour(points: np.ndarray, closed: bool, name: str) -> Contour:
    try:
        return Contour(points, closed=closed, name=name)
    except ContourError as e:
        if "fewer than two" in str(e) or "three distinct" in str(e):
            raise ContourError(
                f"contour has fewer than {3 if closed else 2} distinct points: "
                "it needs at least two different points (three if closed)"
            ) from None
        raise


def _csv_contour(points: np.ndarray, name: str) -> Contour:
    closed = len(points) >= 4 and bool(np.all(np.abs(points[-1] - points[0]) <= 1e-12))
    return _make_contour(points, closed, name)


# --- SVG / DXF through trimesh -----------------------------------------------------------------
def _svg_unit_m(data: bytes) -> float:
    """One SVG user unit in metres (and a malformed-XML check before trimesh sees the file)."""
    from lxml import etree
    from trimesh.exchange.common import XML_PARSER_OPTIONS

    if re.search(rb"<!ENTITY", data[:65536], flags=re.IGNORECASE):
        raise ContourError("SVG declares XML entities, which are not accepted: remove the DTD")
    try:
        root = etree.fromstring(data, parser=etree.XMLParser(**XML_PARSER_OPTIONS))
    except etree.XMLSyntaxError as e:
        raise ContourError(f"malformed SVG: {xml_problem(e, data)}; export it again") from None
    if root is None:
        raise ContourError("malformed SVG: it holds no XML element: export it again")
    tag = etree.QName(root).localname if isinstance(root.tag, str) else str(root.tag)
    if tag != "svg":
        raise ContourError(f"malformed SVG: the root element is <{tag}>, not <svg>")
    width, vb = root.get("width"), root.get("viewBox")
    if width and vb:
        m = re.fullmatch(r"\s*([0-9.eE+-]+)\s*([a-zA-Z]*)\s*", width)
        parts = vb.replace(",", " ").split()
        if m and m.group(2).lower() in _SVG_UNITS_M and len(parts) == 4:
            try:
                w_phys = float(m.group(1)) * _SVG_UNITS_M[m.group(2).lower()]
                w_user = float(parts[2])
            except ValueError:
                return 1e-3
            if w_phys > 0 and w_user > 0 and math.isfinite(w_phys / w_user):
                return w_phys / w_user
    return 1e-3


def _trimesh_quiet():
    """No warnings and no log lines from trimesh or numpy while a drawing is read (a library's
    tracebacks on stderr would break the command's one-line errors)."""
    log = logging.getLogger("trimesh")
    if not any(isinstance(h, logging.NullHandler) for h in log.handlers):
        log.addHandler(logging.NullHandler())  # never Python's last-resort stderr handler
    stack = contextlib.ExitStack()
    stack.enter_context(warnings.catch_warnings())
    warnings.simplefilter("ignore")
    stack.enter_context(np.errstate(all="ignore"))
    return stack


def _dxf_header_int(lines: list[str], name: str) -> int | None:
    """The integer value of header variable ``name`` (group code 70), or None when absent."""
    for i, ln in enumerate(lines[:-2]):
        if ln.strip() == name and lines[i + 1].strip() == "70":
            try:
                return int(lines[i + 2].strip())
            except ValueError:
                return None
    return None


def _dxf_unit_m(text: str, notes: list[str]) -> float:
    """Metres per drawing unit: ``$INSUNITS`` when it names a length, else ``$MEASUREMENT``
    (0 imperial: inches, 1 metric: mm, as AutoCAD reads an unitless drawing), else mm — with a
    note saying which, unless the file named its unit."""
    lines = text.splitlines()
    code = _dxf_header_int(lines, "$INSUNITS")
    if code in _DXF_UNITS_M and code != 0:
        return _DXF_UNITS_M[code]
    why = (
        "has no $INSUNITS"
        if code is None
        else (
            "says $INSUNITS = 0 (unitless)"
            if code == 0
            else f"has $INSUNITS = {code}, not a length unit"
        )
    )
    measurement = _dxf_header_int(lines, "$MEASUREMENT")
    if measurement == 0:
        notes.append(f"the DXF {why} and $MEASUREMENT = 0 (imperial): read in inches")
        return 0.0254
    if measurement == 1:
        notes.append(f"the DXF {why} and $MEASUREMENT = 1 (metric): read in mm")
        return 1e-3
    notes.append(f"the DXF {why} and no $MEASUREMENT: read in mm (give a scale if it is not)")
    return 1e-3


def _load_trimesh_path(data: bytes, ftype: str):
    import trimesh

    try:
        return trimesh.load_path(io.BytesIO(data), file_type=ftype)
    except Exception:  # trimesh raises many kinds on bad drawings: say what is wrong instead
        problem = drawing_problem(data, ftype)
        if problem is None:
            problem = "a shape in it could not be read (damaged, or of a kind not supported)"
        raise ContourError(
            f"malformed {ftype.upper()}: {problem}; fix it or export the drawing again"
        ) from None


def _arc_polyline(ent, vertices: np.ndarray, tol: float, budget: int) -> np.ndarray:
    from trimesh.path.arc import arc_center

    pts = vertices[ent.points]
    try:
        info = arc_center(pts)
    except Exception:
        return pts
    R = float(info.radius)
    c = np.asarray(info.center, dtype=float)[:2]
    if not (math.isfinite(R) and R > 0 and np.all(np.isfinite(c))):
        return pts
    a0, am, a1 = (math.atan2(*(q - c)[::-1]) for q in (pts[0], pts[len(pts) // 2], pts[-1]))
    dm, d1 = (am - a0) % (2 * math.pi), (a1 - a0) % (2 * math.pi)
    if ent.closed:
        ccw, span = dm < math.pi, 2 * math.pi
    else:
        ccw = dm < d1  # the middle point lies on the counter-clockwise sweep from start to end
        span = d1 if ccw else 2 * math.pi - d1
    x = tol / R
    if x >= 2:
        step = math.pi / 2
    elif x > 1e-8:
        step = 2.0 * math.acos(1.0 - x)
    else:  # acos(1 − x) ≈ √(2x): 1 − x rounds to 1 for a huge radius
        step = 2.0 * math.sqrt(2.0 * x)
    step = min(step, math.pi / 8)
    count = math.ceil(span / step) + 1 if step > 0 else math.inf
    if count > budget:
        raise ContourError(
            f"an arc of radius {R:g} (file units) needs "
            + (f"{count:,} points" if math.isfinite(count) else "too many points")
            + " at the chord tolerance, over the point limit: simplify the drawing or check "
            "the arc (a huge radius is often a damaged bulge or arc)"
        )
    t = np.linspace(0.0, span, int(count))[:, None]
    v1 = (pts[0] - c) / R
    v2 = np.array([-v1[1], v1[0]]) * (1.0 if ccw else -1.0)
    out = c + R * (np.cos(t) * v1 + np.sin(t) * v2)
    out[0] = pts[0]
    out[-1] = pts[0] if ent.closed else pts[-1]
    return out


def _check_bspline(knots: np.ndarray, n_control: int) -> None:
    degree = len(knots) - n_control - 1
    if not 1 <= degree <= 5 or n_control < degree + 1:
        raise ContourError(
            f"malformed spline in the drawing: {len(knots)} knots for {n_control} control points "
            "(a spline of degree p has control points + p + 1 knots, p from 1 to 5)"
        )
    if not np.all(np.isfinite(knots)) or np.any(np.diff(knots) < 0) or knots[-1] <= knots[0]:
        raise ContourError(
            "malformed spline in the drawing: its knots must be finite, never decrease and not "
            "all be equal"
        )


def _curve_polyline(ent, vertices: np.ndarray, tol: float, budget: int) -> np.ndarray:
    """Bézier or B-spline sampled with doubling counts until the chord error is within tol."""
    knots = getattr(ent, "knots", None)
    if knots is not None:  # a B-spline: scipy's splev reads past bad knot vectors
        _check_bspline(np.asarray(knots, dtype=float), len(ent.points))
    n = max(16, 8 * len(ent.points))
    coarse = np.asarray(ent.discrete(vertices, count=n), dtype=float)
    while True:
        m = 2 * n - 1  # parameter grid of n points nests inside that of 2n − 1
        fine = np.asarray(ent.discrete(vertices, count=m), dtype=float)
        a, b, mid = fine[:-1:2], fine[2::2], fine[1::2]
        ab = b - a
        L2 = np.einsum("ij,ij->i", ab, ab)
        t = np.clip(np.einsum("ij,ij->i", mid - a, ab) / np.where(L2 > 0, L2, 1.0), 0, 1)
        dev = np.linalg.norm(mid - (a + t[:, None] * ab), axis=1)
        if not np.all(np.isfinite(fine)) or np.abs(fine).max() > MAX_DRAWING_NUMBER:
            raise ContourError(
                "malformed curve in the drawing: it evaluates to NaN, inf or points far outside "
                "the drawing (a damaged spline: check its knots and control points)"
            )
        if dev.max(initial=0.0) <= tol:
            return coarse
        if m > budget:
            raise ContourError(
                "a curve in the drawing needs more points than the point limit at the chord "
                "tolerance: simplify the drawing or raise max_points"
            )
        n, coarse = m, fine


def _entity_polylines(path, tol: float, max_points: int, notes: list[str]) -> list[np.ndarray]:
    from trimesh.path import entities as ents

    vertices = np.asarray(path.vertices, dtype=float)
    if vertices.ndim != 2 or len(vertices) == 0 or len(path.entities) == 0:
        return []
    vertices = vertices[:, :2]
    out: list[np.ndarray] = []
    skipped: set[str] = set()
    total = 0
    for ent in path.entities:
        budget = max_points - total
        if isinstance(ent, ents.Text):
            skipped.add("text")
            continue
        if isinstance(ent, ents.Arc):
            poly = _arc_polyline(ent, vertices, tol, budget)
        elif isinstance(ent, ents.Line):
            poly = vertices[ent.points]
        elif isinstance(ent, ents.Curve):
            poly = _curve_polyline(ent, vertices, tol, budget)
        else:
            skipped.add(type(ent).__name__)
            continue
        if not np.all(np.isfinite(poly)) or np.abs(poly).max(initial=0) > MAX_DRAWING_NUMBER:
            raise ContourError(
                "malformed drawing: an entity has a NaN, inf or far too large coordinate"
            )
        total += len(poly)
        if total > max_points:
            raise ContourError(
                f"drawing has more than {max_points:,} points after discretising curves "
                "(the limit): simplify it"
            )
        if len(poly) >= 2:
            out.append(poly)
    if skipped:
        notes.append(f"ignored {', '.join(sorted(skipped))} entities")
    return out


def _chains(
    polys: list[np.ndarray], join_tol: float, notes: list[str]
) -> list[tuple[np.ndarray, bool, list[int]]]:
    """Join entity polylines at shared end points into chains (points, closed, the polylines
    it joined)."""
    from scipy.spatial import cKDTree  # only drawings join chains: CSV never pays for it

    ends = np.array([[p[0], p[-1]] for p in polys]).reshape(-1, 2)
    parent = np.arange(len(ends))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in cKDTree(ends).query_pairs(join_tol):
        parent[find(i)] = find(j)
    node = np.array([find(i) for i in range(len(ends))])
    start, stop = node[0::2], node[1::2]
    adj: dict[int, list[int]] = {}
    for e, (a, b) in enumerate(zip(start, stop, strict=True)):
        adj.setdefault(int(a), []).append(e)
        adj.setdefault(int(b), []).append(e)
    deg = {k: len(v) for k, v in adj.items()}
    branch = [k for k, d in deg.items() if d > 2]
    if branch:
        x, y = ends[branch[0]]
        notes.append(
            f"the drawing branches at {len(branch)} point(s), first at ({x:.6g}, {y:.6g}) in "
            "file units: its branches were taken as separate paths"
        )
    used = np.zeros(len(polys), dtype=bool)

    def walk(n0: int, e0: int) -> tuple[np.ndarray, bool, list[int]]:
        parts: list[np.ndarray] = []
        members: list[int] = []
        n, e = n0, e0
        while True:
            used[e] = True
            members.append(e)
            p = polys[e] if start[e] == n else polys[e][::-1]
            parts.append(p if not parts else p[1:])
            n = int(stop[e] if start[e] == n else start[e])
            if deg[n] != 2:
                return np.vstack(parts), False, members
            nxt = [k for k in adj[n] if not used[k]]
            if not nxt:
                return np.vstack(parts), n == n0, members
            e = nxt[0]

    chains = []
    for n0 in (k for k, d in deg.items() if d != 2):  # open chains start at ends and branches
        for e0 in adj[n0]:
            if not used[e0]:
                chains.append(walk(n0, e0))
    for e0 in range(len(polys)):  # what is left are loops
        if not used[e0]:
            chains.append(walk(int(start[e0]), e0))
    return chains


def _restart_closed(points: np.ndarray) -> np.ndarray:
    """A closed loop (no repeated end point) restarted at the middle of its longest segment."""
    nxt = np.roll(points, -1, axis=0)
    k = int(np.argmax(np.linalg.norm(nxt - points, axis=1)))
    mid = 0.5 * (points[k] + nxt[k])
    return np.vstack([mid[None], np.roll(points, -(k + 1), axis=0), points[k][None]])


def _drawing(
    data: bytes, ftype: str, tol_m: float, max_points: int, unit_m: float | None,
    notes: list[str],
) -> Drawing:  # fmt: skip
    """The drawing's paths through svgelements / ezdxf (a DXF ezdxf cannot read through
    trimesh's reader, said in a note); bad input as ContourError."""
    if ftype == "dxf" and data.lstrip().lower().startswith(b"autocad binary dxf"):
        raise ContourError("binary DXF is not supported: save the drawing as ASCII DXF")
    _check_text(data, ftype.upper())
    if ftype == "svg":
        _svg_unit_m(data)  # the XML's checks, with messages naming line and column
    elif "ENTITIES" not in data.decode("utf-8", errors="replace").upper():
        raise ContourError("malformed DXF: it has no ENTITIES section")
    # svgelements and ezdxf read past damage (a path's bad numbers dropped, a missing radius
    # taken as 0): the damage is looked for first and named
    problem = drawing_problem(data, ftype)
    if problem:
        raise ContourError(f"malformed {ftype.upper()}: {problem}; fix it or export it again")
    reader = read_svg if ftype == "svg" else read_dxf
    with _trimesh_quiet():
        try:
            return reader(data, tol_m, max_points, unit_m)
        except ContourError:
            raise
        except Exception:  # the parser's own failure: say what is wrong instead
            if ftype == "dxf":
                got = _trimesh_dxf(data, tol_m, max_points, unit_m, notes)
                notes.append("ezdxf could not read this DXF (an old or loose dialect): read "
                             "through trimesh's DXF reader, without layers")  # fmt: skip
                return got
            problem = drawing_problem(data, ftype) or (
                "a shape in it could not be read (damaged, or of a kind not supported)"
            )
            raise ContourError(
                f"malformed {ftype.upper()}: {problem}; fix it or export the drawing again"
            ) from None


def _trimesh_dxf(
    data: bytes, tol_m: float, max_points: int, unit_m: float | None, notes: list[str]
) -> Drawing:
    text = data.decode("utf-8", errors="replace")
    file_unit = _dxf_unit_m(text, [])
    unit = unit_m if unit_m is not None else file_unit
    path = _load_trimesh_path(data, "dxf")
    try:
        polys = _entity_polylines(path, tol_m / unit, max_points, notes)
    except ContourError:
        raise
    except Exception:  # a degenerate entity trimesh read but cannot evaluate
        raise ContourError(
            "malformed DXF: a curve or arc in it cannot be turned into points (degenerate or "
            "damaged); fix it or export the drawing again"
        ) from None
    if not polys:
        problem = drawing_problem(data, "dxf", fit_points_ok=False)
        if problem:
            raise ContourError(f"malformed DXF: {problem}; fix it or export it again")
    paths = tuple(DrawnPath(p, False, "", f"entity {k}", tol_m / unit) for k, p in enumerate(polys))
    why = "the unit given" if unit_m is not None else "its $INSUNITS, else $MEASUREMENT, else mm"
    why = f"read through trimesh, {unit_words(unit)} ({why})"
    return Drawing(paths, unit, why, user_unit_m=unit)


@dataclass(frozen=True)
class _Item:
    """A chain of a drawing: points (m, as drawn), its layer and entity, its chord deviation."""

    points: np.ndarray
    closed: bool
    layer: str
    source: str
    dev_m: float
    first: int  # the file index of its first entity (the file order)

    retraced: bool = False  # a loop enclosing nothing: a line drawn there and back

    @property
    def length(self) -> float:
        """The length to mark; a loop drawn there and back counts as the line, half its
        perimeter."""
        p = np.vstack([self.points, self.points[:1]]) if self.closed else self.points
        total = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
        return 0.5 * total if self.retraced and self.closed else total


def _encloses_nothing(loop: np.ndarray) -> bool:
    x, y = loop.T
    area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    span = float(np.ptp(loop, axis=0).max())
    return area <= 1e-9 * max(span, 1e-12) ** 2


def _items(d: Drawing, join_tol: float, notes: list[str]) -> list[_Item]:
    """The drawing's paths joined at shared end points into chains, layer by layer, in file
    order (a chain's place: its first entity's)."""
    flip = np.array([1.0, -1.0]) if d.y_down else np.ones(2)
    out: list[_Item] = []
    by_layer: dict[str, list[int]] = {}
    for k, p in enumerate(d.paths):
        if len(p.points) >= 2:
            by_layer.setdefault(p.layer, []).append(k)
    for layer, all_ks in by_layer.items():
        ks, twins = _twins_apart(d, all_ks)
        for k in twins:  # (its own contour: the job's duplicate check names it, marks it once)
            p = d.paths[k]
            out.append(_Item(p.points * d.unit_m * flip, False, layer, p.source,
                             p.dev * d.unit_m, k))  # fmt: skip
        polys = [d.paths[k].points for k in ks]
        try:
            chains = _chains(polys, join_tol, notes) if ks else []
        except Exception:  # scipy on degenerate geometry; the checks above should leave none
            raise ContourError(
                "malformed drawing: its shapes cannot be joined into paths (degenerate "
                "coordinates); fix it or export the drawing again"
            ) from None
        for pts, closed, members in chains:
            ids = [ks[m] for m in members]
            src = d.paths[ids[0]].source
            others = {d.paths[i].source for i in ids} - {src}
            source = src if not others else f"{src} and {len(others)} more"
            dev = max(d.paths[i].dev for i in ids) * d.unit_m
            closed = closed or (any(d.paths[i].closed for i in ids) and len(ids) == 1)
            out.append(_Item(pts * d.unit_m * flip, closed, layer, source, dev, min(ids)))
    out.sort(key=lambda it: it.first)
    return [_closed_item(it, join_tol * d.unit_m) for it in out]


def _twins_apart(d: Drawing, ks: list[int]) -> tuple[list[int], list[int]]:
    """The open paths ``ks`` less those that repeat an earlier one exactly (either way round),
    and those repeats: two identical lines end to end would join into one line drawn there and
    back, and the repeat would go unsaid."""
    seen: set[bytes] = set()
    keep, twins = [], []
    for k in ks:
        p = d.paths[k]
        key = np.ascontiguousarray(p.points).tobytes()
        if not p.closed and key in seen:
            twins.append(k)
            continue
        keep.append(k)
        if not p.closed:
            seen.update((key, np.ascontiguousarray(p.points[::-1]).tobytes()))
    return keep, twins


def _closed_item(it: _Item, tol_m: float) -> _Item:
    """A chain ending where it starts as a closed loop started mid-segment."""
    pts = it.points
    ends_meet = len(pts) > 3 and np.linalg.norm(pts[-1] - pts[0]) <= tol_m
    if not (it.closed or ends_meet):
        return it
    loop = pts[:-1] if np.linalg.norm(pts[-1] - pts[0]) <= tol_m else pts
    keep = np.concatenate([[True], np.any(np.abs(np.diff(loop, axis=0)) > 1e-12, axis=1)])
    loop = loop[keep]
    if len(loop) < 3:  # there and back between two points
        if len(loop) < 2:
            return it
        return dataclasses.replace(it, points=loop, closed=False, retraced=True)
    return dataclasses.replace(it, points=_restart_closed(loop), closed=True,
                               retraced=_encloses_nothing(loop))  # fmt: skip


def _where_mm(p: np.ndarray) -> str:
    lo, hi = p.min(axis=0), p.max(axis=0)
    x, y = 0.5 * (lo + hi) * 1e3
    return f"at ({x:.1f}, {y:.1f}) mm"


def _size_note(items: list[_Item], d: Drawing, scale: float) -> str:
    allp = np.vstack([it.points for it in items])
    w, h = (allp.max(axis=0) - allp.min(axis=0)) * 1e3
    at = f" (× {scale:g}: {w * scale:.1f} × {h * scale:.1f} mm)" if scale != 1.0 else ""
    return f"drawing {w:.1f} × {h:.1f} mm{at}, {d.unit_why}"


def _strays(items: list[_Item], min_len_m: float, scale: float, notes: list[str]) -> list[_Item]:
    """The items at least ``min_len_m`` long at the placed scale; the others named in a note."""
    short = [it for it in items if it.length * scale < min_len_m]
    if not short:
        return items
    if len(short) == len(items):
        longest = max(it.length for it in items) * scale * 1e3
        raise ContourError(
            f"every contour of the drawing is shorter than the minimum length of "
            f"{min_len_m * 1e3:g} mm (the longest is {longest:.3f} mm): lower --min-length "
            "or check the units"
        )
    named = [
        f"{it.source} {_where_mm(it.points)}, {it.length * scale * 1e3:.3f} mm"
        + (" (a line drawn there and back)" if it.retraced else "")
        for it in short
    ]
    more = f" and {len(named) - 5} more" if len(named) > 5 else ""
    notes.append(
        f"skipped {_plural(len(short), 'contour')} shorter than {min_len_m * 1e3:g} mm: "
        + "; ".join(named[:5])
        + more
    )
    return [it for it in items if it.length * scale >= min_len_m]


def _exact_mm(x_m: float) -> str:
    """x in mm as --offset-mm and the designer read it back to the same offset: the automatic
    offset is in whole micrometres (:func:`_placed_in_reach`), written with those digits."""
    text = f"{x_m * 1e3:.3f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _drawing_contours(
    data: bytes,
    ftype: str,
    name: str,
    placement: Placement | None,
    unit_m: float | None,
    max_points: int,
    chord_tol_m: float,
    robot,
    every: bool,
    as_drawn: bool = False,
    min_length_m: float = DEFAULT_MIN_LENGTH_M,
) -> tuple[list[Contour], LoadedContour]:
    notes: list[str] = []
    scale = placement.scale if placement is not None else 1.0
    d = _drawing(data, ftype, chord_tol_m / scale, max_points, unit_m, notes)
    if not d.paths:
        problem = drawing_problem(data, ftype)  # nothing found: damage is the likelier reason
        if problem:
            raise ContourError(f"malformed {ftype.upper()}: {problem}; fix it or export it again")
        held = ", ".join(f"{n} {kind}" for kind, n in d.skipped)
        raise ContourError(
            f"{ftype.upper()} holds no lines, arcs or curves: nothing to use as a contour"
            + (f" (it holds {held}, which have no line to follow)" if held else "")
        )
    items = _items(d, JOIN_TOL_M / (d.unit_m * scale), notes)
    notes.insert(0, _size_note(items, d, scale))
    notes.extend(d.notes)
    what = skipped_note(d.skipped)
    if what:
        notes.append(what)
    items = _strays(items, min_length_m, scale, notes)
    n_paths = len(items)
    if not every:
        longest = max(range(len(items)), key=lambda k: items[k].length)
        if len(items) > 1:
            notes.append(
                f"the drawing has {len(items)} separate paths: took the longest, contour "
                f"{longest} ({items[longest].source}, {items[longest].length * 1e3 * scale:.1f} "
                "mm); `mmlib job` marks them all, `mmlib batch` plans each as a part"
            )
        items = [items[longest]]
    allp = np.vstack([it.points for it in items])
    centre = 0.5 * (allp.min(axis=0) + allp.max(axis=0))
    if not as_drawn and (placement is None or placement.offset_m is None):
        placement = _placed_in_reach(allp, centre, placement or Placement(), robot)
        x, y = placement.offset_m or (0.0, 0.0)
        notes.append(f"placed with its centre at ({_exact_mm(x)}, {_exact_mm(y)}) mm")
    out = []
    for k, it in enumerate(items):
        nm = name if len(items) == 1 else f"{name}#{k}"
        pts = it.points if as_drawn or placement is None else placement.apply(it.points, centre)
        c = _make_contour(pts, it.closed, nm)
        out.append(dataclasses.replace(c, layer=it.layer, source=it.source,
                                       chord_dev_m=it.dev_m * scale))  # fmt: skip
    w, h = (allp.max(axis=0) - allp.min(axis=0)).tolist()
    report = LoadedContour(out[0], ftype, d.user_unit_m, None if as_drawn else placement,
                           tuple(notes), n_paths, (w, h), d.unit_why, d.skipped)  # fmt: skip
    return out, report


# --- public API --------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Ask:
    """What the caller asked of the loader."""

    name: str | None
    filetype: str | None
    placement: Placement | None
    unit_m: float | None
    max_bytes: int
    max_points: int
    chord_tol_m: float
    min_length_m: float
    robot: object
    every: bool
    as_drawn: bool


def _ask(every: bool, name, filetype, placement, unit_m, max_bytes, max_points, chord_tol_m,
         robot, as_drawn, drawing: DrawingOptions | None) -> _Ask:  # fmt: skip
    opts = drawing or DrawingOptions(chord_tol_m=chord_tol_m)
    if unit_m is None:
        unit_m = opts.unit_m
    return _Ask(name, filetype, placement, unit_m, max_bytes, max_points, opts.chord_tol_m,
                opts.min_length_m, robot, every, as_drawn)  # fmt: skip


def _load(source, ask: _Ask) -> tuple[list[Contour], LoadedContour]:
    label = _label(source, ask.name, ask.filetype)
    try:
        return _load_named(source, ask)
    except ContourError as e:  # every message starts with the file's name
        raise _named(label, e) from None


def _load_named(source, ask: _Ask) -> tuple[list[Contour], LoadedContour]:
    if not (ask.chord_tol_m > 0 and math.isfinite(ask.chord_tol_m)):
        raise ContourError("chord_tol_m must be a positive finite number of metres")
    data, name, ftype = _read_source(source, ask.name, ask.filetype, ask.max_bytes)
    placement = ask.placement
    if ftype == "csv":
        _check_text(data, "CSV")
        pts, unit = _parse_csv(_decode_utf8(data, "CSV"), ask.max_points)
        if ask.unit_m is not None:
            raise ContourError("unit_m does not apply to CSV: its header names the units")
        if placement is not None:
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            pts = placement.apply(pts, 0.5 * (lo + hi))
        c = _csv_contour(pts, name)
        return [c], LoadedContour(c, "csv", unit, placement)
    return _drawing_contours(
        data, ftype, name, None if ask.as_drawn else placement, ask.unit_m, ask.max_points,
        ask.chord_tol_m, ask.robot, ask.every, ask.as_drawn, ask.min_length_m,
    )  # fmt: skip


def read_contour(
    source: str | Path | bytes,
    *,
    name: str | None = None,
    filetype: str | None = None,
    placement: Placement | None = None,
    unit_m: float | None = None,
    max_bytes: int = 20_000_000,
    max_points: int = 200_000,
    chord_tol_m: float = DEFAULT_CHORD_TOL_M,
    robot=None,
    as_drawn: bool = False,
    drawing: DrawingOptions | None = None,
) -> LoadedContour:
    """Load one contour and report the loader's decisions (units, placement, notes).

    ``source``: a path (str or Path) or the file's bytes (give ``name`` or ``filetype`` then, or
    the type is guessed from the content). ``unit_m`` overrides a drawing's unit (metres per file
    unit). ``robot`` (RobotParams) sets the reach used by the default placement; ``as_drawn``
    keeps a drawing's own coordinates (no placement). ``drawing``: how a drawing is read (its
    units, the minimum contour length, the chord tolerance; it replaces ``chord_tol_m``).
    """
    ask = _ask(False, name, filetype, placement, unit_m, max_bytes, max_points, chord_tol_m,
               robot, as_drawn, drawing)  # fmt: skip
    return _load(source, ask)[1]


def load_contour(
    source: str | Path | bytes,
    *,
    name: str | None = None,
    filetype: str | None = None,
    placement: Placement | None = None,
    unit_m: float | None = None,
    max_bytes: int = 20_000_000,
    max_points: int = 200_000,
    chord_tol_m: float = DEFAULT_CHORD_TOL_M,
    robot=None,
    as_drawn: bool = False,
    drawing: DrawingOptions | None = None,
) -> Contour:
    """Load a contour from CSV, SVG or DXF (see the module docstring and :func:`read_contour`)."""
    return read_contour(
        source, name=name, filetype=filetype, placement=placement, unit_m=unit_m,
        max_bytes=max_bytes, max_points=max_points, chord_tol_m=chord_tol_m, robot=robot,
        as_drawn=as_drawn, drawing=drawing,
    ).contour  # fmt: skip


def read_contours(
    source: str | Path | bytes,
    *,
    name: str | None = None,
    filetype: str | None = None,
    placement: Placement | None = None,
    robot=None,
    as_drawn: bool = False,
    drawing: DrawingOptions | None = None,
) -> tuple[list[Contour], LoadedContour]:
    """Every chain of a drawing as :func:`load_contours` gives them, and the loader's report
    (the placement used for all of them, the notes)."""
    ask = _ask(True, name, filetype, placement, None, 20_000_000, 200_000, DEFAULT_CHORD_TOL_M,
               robot, as_drawn, drawing)  # fmt: skip
    return _load(source, ask)


def load_contours(
    source: str | Path | bytes,
    *,
    name: str | None = None,
    filetype: str | None = None,
    placement: Placement | None = None,
    unit_m: float | None = None,
    max_bytes: int = 20_000_000,
    max_points: int = 200_000,
    chord_tol_m: float = DEFAULT_CHORD_TOL_M,
    robot=None,
    as_drawn: bool = False,
    drawing: DrawingOptions | None = None,
) -> list[Contour]:
    """Every chain of a drawing in file order (the order of their first entities: contour k of
    every message and output), placed together (their layout kept); those shorter than the
    minimum length skipped (:attr:`LoadedContour.notes` names them).

    A CSV file gives a list of one contour.
    """
    ask = _ask(True, name, filetype, placement, unit_m, max_bytes, max_points, chord_tol_m,
               robot, as_drawn, drawing)  # fmt: skip
    return _load(source, ask)[0]


def save_contour_csv(contour: Contour) -> str:
    """CSV text (``x_m,y_m``, full precision) that :func:`load_contour` reads back exactly.

    A closed contour repeats its first point as the last row (the closed convention).
    """
    pts = contour.path_points
    lines = ["x_m,y_m"] + [f"{x!r},{y!r}" for x, y in pts.tolist()]
    return "\n".join(lines) + "\n"


__all__ = [
    "ACCEPTED_HEADERS",
    "SUPPORTED_TYPES",
    "ContourError",
    "LoadedContour",
    "Placement",
    "default_placement",
    "load_contour",
    "load_contours",
    "read_contour",
    "read_contours",
    "save_contour_csv",
]
