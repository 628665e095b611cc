"""A drawing's paths as it was drawn: SVG through svgelements, DXF through ezdxf (docs/drawings.md).

- **SVG** is sized as CSS and browsers size it: ``width``/``height`` in any CSS unit (px = 1/96 in;
  a unitless length is px), the ``viewBox`` mapped onto them with ``preserveAspectRatio``, and
  every element's transforms applied to its geometry (a circle under a non-uniform scale is an
  ellipse). Without a width the user units are px. A path's layer is its stroke colour
  (``#rrggbb``; none: ``""``).
- **DXF** units come from ``$INSUNITS``, else ``$MEASUREMENT``, else mm. LINE, ARC, CIRCLE,
  ELLIPSE (and elliptical arcs), SPLINE, LWPOLYLINE and POLYLINE (bulges as arcs) are read, and
  the same inside INSERTs (block references, transformed); a path's layer is its DXF layer.
- Curves become polylines whose every chord lies within ``tol`` (file units) of the true curve;
  :attr:`DrawnPath.dev` is the largest distance measured between a chord and the curve.
- Anything else (text, points, hatches, images, dimensions...) is counted by kind in
  :attr:`Drawing.skipped`.

A unit override (:data:`mmlib.design.DRAWING_UNIT_M`: mm, in, px96, px72, px90) sets the size of one file unit
(an SVG's user unit, its width and height ignored; a DXF's drawing unit).
"""

from __future__ import annotations

import io
import math
import re
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from mmlib.stages.contour import ContourError

PX_M = 0.0254 / 96  # a CSS px
_CSS_UNITS_PX = {
    "": 1.0,
    "px": 1.0,
    "mm": 96 / 25.4,
    "cm": 96 / 2.54,
    "q": 96 / 101.6,
    "in": 96.0,
    "pt": 96 / 72,
    "pc": 16.0,
}
# $INSUNITS codes (AutoCAD DXF reference) → metres; 0 (unitless) is read as millimetres
DXF_UNITS_M = {
    0: 1e-3,
    1: 0.0254,
    2: 0.3048,
    4: 1e-3,
    5: 1e-2,
    6: 1.0,
    8: 2.54e-8,
    9: 2.54e-5,
    10: 0.9144,
    13: 1e-6,
    14: 0.1,
}
_DXF_UNIT_WORDS = {1: "in", 2: "ft", 4: "mm", 5: "cm", 6: "m", 8: "µin", 9: "mil", 10: "yd",
                   13: "µm", 14: "dm"}  # fmt: skip


def unit_words(unit_m: float) -> str:
    """A file unit as the notes name it: "1 unit = 25.4 mm (in)", "1 unit = 1 mm"."""
    # (the names --units takes, then the DXF's)
    named = {1e-3: "mm", 0.0254: "in", 0.0254 / 96: "px96", 0.0254 / 72: "px72",
             0.0254 / 90: "px90"}  # fmt: skip
    named |= {DXF_UNITS_M[c]: w for c, w in _DXF_UNIT_WORDS.items() if DXF_UNITS_M[c] not in named}
    word = next((w for u, w in named.items() if math.isclose(u, unit_m, rel_tol=1e-12)), None)
    size = f"1 unit = {unit_m * 1e3:.6g} mm"
    return f"{size} ({word})" if word and word != "mm" else size


class CurveBudgetError(ContourError):
    """A curve needing more points than the limit at the chord tolerance."""


@dataclass(frozen=True)
class DrawnPath:
    """One polyline of a drawing, in file units (SVG: px, or the override's user units)."""

    points: np.ndarray
    closed: bool
    layer: str
    source: str  # the entity, as messages name it: "path id=outline", "LWPOLYLINE #2F"
    dev: float = 0.0  # largest chord-to-curve distance (file units)


@dataclass(frozen=True)
class Drawing:
    """What a drawing holds: its paths, the size of a file unit and why, what was not read."""

    paths: tuple[DrawnPath, ...]
    unit_m: float  # metres per coordinate of ``paths`` (an SVG's: px)
    unit_why: str  # "from width=756px over a viewBox 100 wide (96 px/in)"
    skipped: tuple[tuple[str, int], ...] = ()  # (kind, count) of entities not marked
    y_down: bool = False  # SVG: y grows downward
    notes: tuple[str, ...] = ()
    user_unit_m: float = 0.0  # one unit as the file writes it (an SVG's user unit), metres


def skipped_note(skipped: Iterable[tuple[str, int]]) -> str | None:
    """'not marked: 27 TEXT, 31 POINT' (None when nothing was skipped)."""
    items = [f"{n} {kind}" for kind, n in skipped]
    return "not marked (no lines to follow): " + ", ".join(items) if items else None


# --- sampling a curve within a chord tolerance ---------------------------------------------------
def sample_curve(
    f: Callable[[np.ndarray], np.ndarray], tol: float, budget: int, start: int = 8
) -> tuple[np.ndarray, float]:
    """Points f(t) on t ∈ [0, 1] doubling the count until every chord's middle lies within
    ``tol`` of the curve's point halfway along the chord's parameter; the points and the largest
    such distance."""
    n = max(int(start), 2)
    while True:
        t = np.linspace(0.0, 1.0, 2 * n - 1)
        fine = np.asarray(f(t), dtype=float)
        if not np.all(np.isfinite(fine)):
            raise ContourError(
                "malformed curve in the drawing: it evaluates to NaN or inf (a damaged arc or "
                "spline: check its radius, knots and control points)"
            )
        a, b, mid = fine[:-1:2], fine[2::2], fine[1::2]
        dev = float(_seg_dist(mid, a, b).max(initial=0.0))
        if dev <= tol:
            return fine[::2], dev
        if 2 * n > budget:
            raise CurveBudgetError(
                f"a curve in the drawing needs over {budget:,} points at the chord tolerance, "
                "over the point limit: simplify the drawing or raise the chord tolerance"
            )
        n = 2 * n - 1


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    L2 = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


# --- SVG ---------------------------------------------------------------------------------------
_LENGTH = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*([a-zA-Z%]*)\s*")


def _css_px(text: str | None) -> tuple[float, str] | None:
    """A CSS length in px and its unit as written (None: absent, a percentage or not a length)."""
    if not text:
        return None
    m = _LENGTH.fullmatch(text)
    if not m or m.group(2).lower() not in _CSS_UNITS_PX:
        return None
    v = float(m.group(1)) * _CSS_UNITS_PX[m.group(2).lower()]
    return (v, m.group(2).lower()) if math.isfinite(v) and v > 0 else None


def _viewbox(text: str | None) -> tuple[float, float] | None:
    parts = (text or "").replace(",", " ").split()
    try:
        w, h = (float(parts[2]), float(parts[3])) if len(parts) == 4 else (0.0, 0.0)
    except ValueError:
        return None
    return (w, h) if w > 0 and h > 0 and math.isfinite(w * h) else None


def svg_unit_why(attrs: dict[str, str], sized: tuple[float, float] | None) -> tuple[float, str]:
    """The size of an SVG's user unit (m; x's when they differ) and why, in words; ``sized``:
    the root's width and height in px as CSS reads them (None: not given)."""
    w, h = attrs.get("width"), attrs.get("height")
    if sized is None:
        said = f'width="{w}"' if w else "no width"
        return PX_M, f"{said}: user units read as px (96 px/in), as a browser does"
    vb = _viewbox(attrs.get("viewBox"))
    if vb is None:
        given = _given("width", w) or _given("height", h)
        return PX_M, f"from {given} and no viewBox: user units are px"
    sx, sy = sized[0] / vb[0], sized[1] / vb[1]
    aspect = (attrs.get("preserveAspectRatio") or "xMidYMid meet").split()
    if aspect[0] == "none" and abs(sx - sy) > 1e-12 * sx:
        given = " and ".join(g for g in (_given("width", w), _given("height", h)) if g)
        why = (f"from {given} over a viewBox {vb[0]:g} × {vb[1]:g} stretched "
               f"(preserveAspectRatio none): 1 user unit = {sx * PX_M * 1e3:.6g} mm across, "
               f"{sy * PX_M * 1e3:.6g} mm down")  # fmt: skip
        return sx * PX_M, why
    k = max(sx, sy) if aspect[-1] == "slice" else min(sx, sy)
    # the side whose scale the viewBox takes (meet: the smaller, slice: the larger); a side
    # not given follows the other's
    across = (sx == k and _css_px(w) is not None) or _css_px(h) is None
    given = _given("width", w) if across else _given("height", h)
    side = f"{vb[0]:g} wide" if across else f"{vb[1]:g} tall"
    return k * PX_M, f"from {given} over a viewBox {side}: 1 user unit = {k * PX_M * 1e3:.6g} mm"


def _given(name: str, text: str | None) -> str | None:
    """'width="100mm" (mm)', as the size note names a root's width or height."""
    if not text:
        return None
    m = _LENGTH.fullmatch(text)
    unit = m.group(2).lower() if m else ""
    css = "unitless: px, 96 px/in" if unit == "" else ("96 px/in" if unit == "px" else unit)
    return f'{name}="{text}" ({css})'


def read_svg(data: bytes, tol_m: float, max_points: int, unit_m: float | None) -> Drawing:
    """The paths of an SVG (see the module docstring); ``tol_m`` the chord tolerance in metres
    at the drawing's size, ``unit_m`` an override of one user unit's size."""
    import svgelements as se

    tree = _svg_tree(data)  # parsed once: its size and symbols set, then handed on as bytes
    root = {k: v for k, v in tree.attrib.items() if isinstance(k, str)}
    sized = _sized_root(tree, drop_size=unit_m is not None)
    undisplayed = _symbols_as_definitions(tree)
    data = _tostring(tree)
    if unit_m is not None:  # the user units are what the override says: no viewport scale
        unit, why = (
            unit_m,
            f"the unit given, {unit_words(unit_m)} (the file's width and height ignored)",
        )
        user = unit_m
    else:
        unit = PX_M
        user, why = svg_unit_why(root, sized)
    svg = se.SVG.parse(io.BytesIO(data), reify=True, ppi=96.0)
    tol = tol_m / unit
    paths: list[DrawnPath] = []
    skipped: Counter[str] = Counter()
    if undisplayed:  # (svgelements leaves them out without a word)
        skipped["hidden shape"] += undisplayed
    total = 0
    for k, el in enumerate(svg.elements()):
        if isinstance(el, se.Shape):
            if _svg_hidden(el):
                skipped["hidden shape"] += 1
                continue
            got = _svg_shape_paths(el, k, tol, max_points - total)
            total += sum(len(p.points) for p in got)
            if total > max_points:
                raise CurveBudgetError(
                    f"drawing has more than {max_points:,} points after discretising curves "
                    "(the limit): simplify it"
                )
            paths.extend(got)
        elif isinstance(el, se.Text):
            skipped["text"] += 1
        elif isinstance(el, se.Image):
            skipped["image"] += 1
    return Drawing(tuple(paths), unit, why, tuple(skipped.items()), y_down=True, user_unit_m=user)


def _svg_tree(data: bytes):
    from lxml import etree

    return etree.fromstring(data, parser=etree.XMLParser(resolve_entities=False, huge_tree=False))


def _tostring(root) -> bytes:
    from lxml import etree

    return etree.tostring(root)


def _sized_root(root, drop_size: bool) -> tuple[float, float] | None:
    """Sets the SVG root's width and height in px as CSS reads them (exact: 96 px/in), and
    returns those sizes (None: not given). A missing width or height (or a percentage, which a file has
    nothing to be a percentage of) follows the other through the viewBox's aspect ratio;
    neither given: the viewBox's size in px, as a browser shows such a file in an <img>.
    ``drop_size``: both removed (the user units are the override's)."""
    w, h = _css_px(root.get("width")), _css_px(root.get("height"))
    vb = _viewbox(root.get("viewBox"))
    for key in ("width", "height"):
        root.attrib.pop(key, None)
    if drop_size or (w is None and h is None):
        return None
    if vb is not None:
        wpx = w[0] if w is not None else h[0] * vb[0] / vb[1]  # type: ignore[index]
        hpx = h[0] if h is not None else wpx * vb[1] / vb[0]
    else:
        wpx = w[0] if w is not None else 100.0  # no viewBox: the size scales nothing
        hpx = h[0] if h is not None else 100.0
    root.set("width", repr(wpx))
    root.set("height", repr(hpx))
    return wpx, hpx


_SVG_SHAPES = ("path", "rect", "circle", "ellipse", "line", "polyline", "polygon")
# what draws nothing where it stands: definitions, drawn where a <use> or a reference puts them
_SVG_DEFINITIONS = ("defs", "symbol", "clipPath", "mask", "marker", "pattern")


def _symbols_as_definitions(root) -> int:
    """Moves each ``<symbol>`` of the SVG into a ``<defs>`` (a symbol is drawn only where a
    ``<use>`` places it, and svgelements drew it where it stands too: an unused one was
    marked, a used one twice); returns the count of shapes ``display: none`` hides
    (svgelements leaves them out without a word)."""
    from lxml import etree

    symbols = [el for el in root.iter() if _local(el) == "symbol"]
    if symbols:
        defs = etree.SubElement(root, f"{{{_SVG_NS}}}defs")
        for el in symbols:
            defs.append(el)  # (lxml moves an element appended elsewhere)
    undisplayed = sum(1 for el in root.iter() if _local(el) in _SVG_SHAPES and _undisplayed(el))
    return undisplayed


_SVG_NS = "http://www.w3.org/2000/svg"


def _local(el) -> str:
    tag = el.tag
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def _undisplayed(el) -> bool:
    """Whether ``display: none`` on the element or a group around it hides it (not a
    definition's shape, which draws only where it is used)."""
    node = el
    while node is not None:
        if _local(node) in _SVG_DEFINITIONS:
            return False
        style = (node.get("style") or "").replace(" ", "").lower()
        if node.get("display") == "none" or "display:none" in style:
            return True
        node = node.getparent()
    return False


def _svg_hidden(el) -> bool:
    """A shape the drawing hides: invisible, or fully transparent (opacity 0 on it or, as
    svgelements hands it on, a group around it)."""
    v = el.values
    if v.get("display") == "none" or v.get("visibility") == "hidden":
        return True
    try:
        return float(v.get("opacity", 1.0)) <= 0.0
    except (TypeError, ValueError):
        return False


def _svg_source(el, k: int) -> str:
    tag = type(el).__name__.lower()
    tag = {"simpleline": "line"}.get(tag, tag)
    eid = getattr(el, "id", None)
    return f"{tag} id={eid}" if eid else f"{tag} (element {k})"


def _svg_layer(el) -> str:
    stroke = getattr(el, "stroke", None)
    if stroke is None or getattr(stroke, "value", None) is None:
        return ""
    try:
        return f"#{int(stroke.red):02x}{int(stroke.green):02x}{int(stroke.blue):02x}"
    except (TypeError, ValueError):
        return ""


def _segment_at(seg) -> Callable[[np.ndarray], np.ndarray]:
    def at(t: np.ndarray) -> np.ndarray:
        return np.asarray(seg.npoint(t), dtype=float)

    return at


def _svg_shape_paths(el, k: int, tol: float, budget: int) -> list[DrawnPath]:
    import svgelements as se

    path = abs(se.Path(el))  # the transform the parse could not fold into the shape, applied
    layer, source = _svg_layer(el), _svg_source(el, k)
    out: list[DrawnPath] = []
    for sub in path.as_subpaths():
        pts: list[np.ndarray] = []
        dev = 0.0
        closed = False
        for seg in sub:
            if isinstance(seg, se.Move):
                continue
            if isinstance(seg, se.Close):
                closed = True
                if seg.start is not None and seg.end is not None and seg.start != seg.end:
                    pts.append(np.array([[seg.start.x, seg.start.y], [seg.end.x, seg.end.y]]))
                continue
            flat = isinstance(seg, se.Arc) and (abs(seg.rx) < 1e-12 or abs(seg.ry) < 1e-12)
            if isinstance(seg, se.Line) or flat:  # SVG: an arc of zero radius is a line
                pts.append(np.array([[seg.start.x, seg.start.y], [seg.end.x, seg.end.y]]))
                continue
            got, d = sample_curve(_segment_at(seg), tol, budget)
            pts.append(got)
            dev = max(dev, d)
        if not pts:
            continue
        poly = np.vstack([pts[0], *[p[1:] for p in pts[1:]]])
        out.append(DrawnPath(poly, closed, layer, source, dev))
    return out


# --- DXF ---------------------------------------------------------------------------------------
_CURVES = ("ARC", "CIRCLE", "ELLIPSE", "SPLINE")
_EXPLODED = ("LWPOLYLINE", "POLYLINE", "INSERT")


def dxf_unit(doc) -> tuple[float, str]:
    """Metres per drawing unit and why: ``$INSUNITS`` naming a length, else ``$MEASUREMENT``
    (0 imperial: inches, 1 metric: mm, as AutoCAD reads an unitless drawing), else mm."""
    code = doc.header.get("$INSUNITS")
    if code in DXF_UNITS_M and code != 0:
        return DXF_UNITS_M[code], f"$INSUNITS = {code} ({_DXF_UNIT_WORDS.get(code, '?')})"
    why = (
        "no $INSUNITS"
        if code is None
        else ("$INSUNITS = 0 (unitless)" if code == 0 else f"$INSUNITS = {code}, not a length")
    )
    measurement = doc.header.get("$MEASUREMENT")
    if measurement == 0:
        return 0.0254, f"{why} and $MEASUREMENT = 0 (imperial): read in inches"
    if measurement == 1:
        return 1e-3, f"{why} and $MEASUREMENT = 1 (metric): read in mm"
    return 1e-3, f"{why} and no $MEASUREMENT: read in mm (give --units if it is not)"


def load_parsers() -> None:
    """Import the drawing parsers (ezdxf alone takes a few tenths of a second, more on a busy
    machine): a server calls this at start so that its first upload does not wait for them."""
    import ezdxf.recover  # noqa: F401
    import svgelements  # noqa: F401


def read_dxf(data: bytes, tol_m: float, max_points: int, unit_m: float | None) -> Drawing:
    """The paths of a DXF's model space (see the module docstring)."""
    from ezdxf import recover

    doc, _auditor = recover.read(io.BytesIO(data))
    unit, why = dxf_unit(doc)
    if unit_m is not None:
        unit, why = unit_m, f"the unit given, {unit_words(unit_m)} (the file's $INSUNITS ignored)"
    tol = tol_m / unit
    walk = _DxfWalk(tol, max_points, _hidden_layers(doc))
    notes: list[str] = []
    walk.entities(doc.modelspace(), "", "", "0", 0)
    if not walk.paths:  # a drawing kept on a sheet (paper space) only
        for layout in doc.layouts:
            if layout.name == "Model":
                continue
            on_sheet = _DxfWalk(tol, max_points, walk.hidden_layers)
            on_sheet.entities(layout, "", "", "0", 0)
            if on_sheet.paths:
                notes.append(f"the model space has no lines: read the sheet {layout.name!r}")
                walk = on_sheet
                break
    notes += [n for n in [walk.hidden_note()] if n]
    return Drawing(tuple(walk.paths), unit, why, tuple(sorted(walk.skipped.items())),
                   notes=tuple(notes), user_unit_m=unit)  # fmt: skip


def _hidden_layers(doc) -> dict[str, str]:
    """The layers CAD neither shows nor plots, by lower-case name (DXF layer names ignore
    case): "off" or "frozen"."""
    out: dict[str, str] = {}
    for layer in doc.layers:
        state = "frozen" if layer.is_frozen() else "off" if layer.is_off() else None
        if state:
            out[str(layer.dxf.name).lower()] = state
    return out


def _dxf_name(e, via: str) -> str:
    handle = getattr(e.dxf, "handle", None)
    own = f"{e.dxftype()} #{handle}" if handle else e.dxftype()
    return f"{own} in {via}" if via else own


_NOT_DRAWN = ("VIEWPORT",)  # the sheet's window onto the model, not part of the drawing


class _DxfWalk:
    """The paths of a DXF's entities, and what was not read: entities that draw no line by
    kind (:attr:`skipped`), and those the drawing hides (:attr:`hidden`: on a layer that is
    off or frozen, or invisible themselves), which CAD neither shows nor plots. An entity of
    a block on layer "0" is drawn on the layer of the INSERT that places it, as CAD draws it."""

    def __init__(self, tol: float, max_points: int, hidden_layers: dict[str, str]) -> None:
        self.tol = tol
        self.max_points = max_points
        self.hidden_layers = hidden_layers
        self.paths: list[DrawnPath] = []
        self.skipped: Counter[str] = Counter()
        self.hidden: Counter[tuple[str, str]] = Counter()  # (what, why) → count
        self.points = 0

    def entities(self, entities, via: str, whole: str, outer: str, depth: int) -> None:
        """``via``: the INSERT they are in; ``whole``: the polyline they are pieces of (its
        name names them); ``outer``: the layer a block's layer-"0" entity takes."""
        for e in entities:
            kind = e.dxftype()
            name = whole or _dxf_name(e, via)
            own = str(getattr(e.dxf, "layer", "0"))
            layer = outer if own == "0" else own
            if self._hides(e, kind, layer):
                continue
            if kind in _EXPLODED and depth < 16:
                try:
                    parts = list(e.virtual_entities())
                except Exception:  # a damaged block or polyline: counted, not read
                    self.skipped[f"unreadable {kind}"] += 1
                    continue
                if kind == "INSERT":
                    self.entities(parts, name, "", layer, depth + 1)
                else:  # a polyline's pieces are on its layer
                    self.entities(parts, via, name, layer, depth + 1)
                continue
            self._entity(e, kind, layer, name)

    def _hides(self, e, kind: str, layer: str) -> bool:
        """Whether the drawing hides ``e`` (counted in :attr:`hidden` when it does)."""
        if e.dxf.get("invisible", 0):
            self.hidden[(kind, "invisible")] += 1
            return True
        state = self.hidden_layers.get(layer.lower())
        # a block placed on a layer that is off still shows its entities on layers of their
        # own (those on "0" take the off layer and hide); a frozen one hides all of them
        if state is not None and not (kind == "INSERT" and state == "off"):
            self.hidden[(kind, f"on the {state} layer {layer!r}")] += 1
            return True
        return False

    def _entity(self, e, kind: str, layer: str, name: str) -> None:
        budget = self.max_points - self.points
        got: DrawnPath | None = None
        if kind == "LINE":
            pts = np.array([tuple(e.dxf.start)[:2], tuple(e.dxf.end)[:2]], dtype=float)
            if np.any(np.abs(pts[1] - pts[0]) > 1e-12):  # a zero-length line draws nothing
                got = DrawnPath(pts, False, layer, name)
        elif kind in _CURVES:
            poly, dev, closed = _dxf_curve(e, self.tol, budget)
            got = DrawnPath(poly, closed, layer, name, dev)
        elif kind not in _NOT_DRAWN:
            self.skipped[kind] += 1
        if got is None:
            return
        if len(got.points) > budget:
            raise CurveBudgetError(
                f"drawing has more than {self.max_points:,} points after discretising curves "
                "(the limit): simplify it"
            )
        self.paths.append(got)
        self.points += len(got.points)

    def hidden_note(self) -> str | None:
        """'not marked (hidden in the drawing): 1 LINE on the off layer 'CONSTR', 1 invisible
        CIRCLE' (None when nothing was hidden)."""
        items = [
            f"{n} invisible {kind}" if why == "invisible" else f"{n} {kind} {why}"
            for (kind, why), n in sorted(self.hidden.items(), key=lambda kv: kv[0][::-1])
        ]
        if not items:
            return None
        return "not marked (hidden in the drawing, as CAD neither shows nor plots it): " + (
            ", ".join(items)
        )


def _dxf_curve(e, tol: float, budget: int) -> tuple[np.ndarray, float, bool]:
    """A DXF curve's points within ``tol`` and whether it closes on itself."""
    kind = e.dxftype()
    f: Callable[[np.ndarray], np.ndarray]
    if kind == "SPLINE":
        tool = e.construction_tool()
        t0, t1 = float(tool.knots()[0]), float(tool.knots()[-1])
        if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
            raise ContourError("malformed spline in the drawing: its knots are all equal")

        def spline_at(t: np.ndarray) -> np.ndarray:
            return np.array([tuple(v)[:2] for v in tool.points(list(t0 + t * (t1 - t0)))])

        f = spline_at
        start = 8 * max(len(tool.control_points), 2)
        closed = bool(e.closed)
    else:
        f, closed = _conic(kind, e)
        start = 16
    pts, dev = sample_curve(f, tol, budget, start)
    return pts, dev, closed


def _conic(kind: str, e) -> tuple[Callable[[np.ndarray], np.ndarray], bool]:
    """An arc, circle or ellipse as points on t ∈ [0, 1] (WCS, its extrusion applied)."""
    from ezdxf.math import ConstructionEllipse

    if kind == "ELLIPSE":
        el = ConstructionEllipse(
            center=e.dxf.center, major_axis=e.dxf.major_axis, extrusion=e.dxf.extrusion,
            ratio=e.dxf.ratio, start_param=e.dxf.start_param, end_param=e.dxf.end_param,
        )  # fmt: skip
    elif kind == "CIRCLE":
        el = ConstructionEllipse.from_arc(
            center=e.dxf.center, radius=e.dxf.radius, extrusion=e.dxf.extrusion,
            start_angle=0.0, end_angle=360.0,
        )  # fmt: skip
    else:
        el = ConstructionEllipse.from_arc(
            center=e.dxf.center, radius=e.dxf.radius, extrusion=e.dxf.extrusion,
            start_angle=e.dxf.start_angle, end_angle=e.dxf.end_angle,
        )  # fmt: skip
    a0, a1 = float(el.start_param), float(el.end_param)
    span = (a1 - a0) % (2 * math.pi)
    if kind == "CIRCLE" or span < 1e-12:
        span = 2 * math.pi
    closed = abs(span - 2 * math.pi) < 1e-9
    c = np.array(tuple(el.center)[:2])
    u = np.array(tuple(el.major_axis)[:2])
    v = np.array(tuple(el.minor_axis)[:2])

    def f(t: np.ndarray) -> np.ndarray:
        a = a0 + t * span
        return c + np.cos(a)[:, None] * u + np.sin(a)[:, None] * v

    return f, closed


__all__ = [
    "PX_M",
    "CurveBudgetError",
    "Drawing",
    "DrawnPath",
    "read_dxf",
    "read_svg",
    "sample_curve",
    "skipped_note",
    "svg_unit_why",
]
