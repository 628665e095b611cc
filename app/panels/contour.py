"""The Contour panel: the example picker, upload, the 3D view buttons, the placement of a drawing
(SVG/DXF) and draw mode (click points on the work plane)."""

from __future__ import annotations

import contextlib
import html
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import viser

from mmlib.analysis.job import JobError, check_contours
from mmlib.design import PLACEMENT, Design, Placement, Source
from mmlib.io import contour_io
from mmlib.io.job_io import is_job_csv, job_from_bytes
from mmlib.model.params import RobotParams
from mmlib.resources import CONTOURS_DIR, REFERENCE_CONTOUR
from mmlib.stages.contour import Contour, ContourError
from mmlib.stages.workspace import (
    drawing_fitting_scale,
    geometry_problem,
    proposed_scale,
)

from ..numbers import NumberField, PairField
from .base import Panel, Tab
from .job import plural

MAX_UPLOAD_BYTES = 20_000_000
FRAME_CONTOUR = "Frame contour"  # a View button (also pressed by the Macro-micro tab itself)
DEFAULT_CONTOUR = REFERENCE_CONTOUR
PLACEMENT_FIELDS = ("pl_auto", "pl_offset", "pl_rot", "pl_scale")
UPLOAD_TYPES = ".csv,.svg,.dxf,text/csv,image/svg+xml"  # what the file dialog offers
NO_EXAMPLE = "(choose an example)"  # the dropdown's entry while the contour is not an example
AUTO_OFFSET_LABEL = "Offset: middle of the reach"
FIT_ROUNDS = 4  # Fit into reach's checks of the scale it proposes (the offset may move with it)


def example_files() -> list[Path]:
    return sorted(p for p in CONTOURS_DIR.glob("*") if p.suffix.lower() in (".csv", ".svg", ".dxf"))


def load_source(data: bytes, filename: str, placement: Placement | None, robot: RobotParams):
    """Contour and effective placement for file bytes (CSV as given, drawings placed)."""
    ext = Path(filename).suffix.lower().lstrip(".")
    if ext not in contour_io.SUPPORTED_TYPES:
        raise ContourError(f"{filename}: unsupported file type (use CSV, SVG or DXF)")
    cp = placement if ext != "csv" else None
    lc = contour_io.read_contour(
        data, name=Path(filename).stem, filetype=ext, placement=cp, robot=robot
    )
    return lc.contour, lc.placement, ext, lc.notes


SIZE_NOTE = "drawing "  # the loader's note of a drawing's size, its unit and why, begins so


def size_and_rest(notes: Any) -> tuple[str, list[str]]:
    """The loader's size note ("drawing 418.7 × 440.3 mm, $INSUNITS = 1 (in)"; "" for none) and
    its other notes."""
    notes = list(notes or ())
    size = next((n for n in notes if n.startswith(SIZE_NOTE)), "")
    return size, [n for n in notes if n != size]


def load_note(what: str, notes: Any) -> str:
    """An upload's note: the drawing's size, unit and why first, then what was loaded and the
    loader's other notes."""
    size, rest = size_and_rest(notes)
    head = f"{size[0].upper()}{size[1:]} — " if size else ""
    return head + "; ".join([what, *rest])


def contour_label(st: Any, example: bool = False, job: Any = None, size: str = "") -> str:
    """What the design is running on: the Example dropdown keeps its last choice after an upload,
    a drawing or a loaded design, so the name and size are shown here (``example``: an SVG or DXF
    picked from the examples, whose source kind is the file type; ``job``: the job's view of a
    design of several contours; ``size``: the loader's note of the drawing's size and unit)."""
    c, src = st.contour, st.source
    tail = f"\n\n{html.escape(size[0].upper() + size[1:])}" if size else ""
    if job is not None:
        total = sum(k.length for k in job.contours) * 1e3
        return (
            f"Job: **{html.escape(src.filename or 'drawing')}** "
            f"({'example' if example else 'uploaded'}; {plural(len(job.contours), 'contour')}, "
            f"{total:.1f} mm; contour {job.selected} in the Knots panel){tail}"
        )
    kinds = {"asset": "example", "csv": "uploaded", "svg": "uploaded", "dxf": "uploaded",
             "drawn": "drawn", "design": "from a design file"}  # fmt: skip
    where = "example" if example else kinds.get(src.kind, src.kind)
    name = "drawn contour" if src.kind == "drawn" else (src.filename or c.name or "contour")
    shape = "closed" if c.closed else "open"
    return (
        f"Contour: **{html.escape(name)}** ({where}; {shape}, {len(c.points)} points, "
        f"{c.length * 1e3:.1f} mm){tail}"
    )


def check_geometry(contour: Contour, robot: RobotParams) -> None:
    """Refuse a contour the arm cannot work (out of reach, dead zone, crossing itself) before
    it replaces the design: the previous design stays and the message names the problem."""
    bad = geometry_problem(contour, robot)
    if bad is not None:
        raise ContourError(f"{bad[0]}: {bad[1]}")


PANEL_CSS_PX = 340.0  # the control panel floats over the canvas's right side (320 CSS px and
# its margin; the plots panel docked right is not over the canvas: it narrows it)
FRAME_FILL = 0.86  # of the free canvas a drawing seen from above fills (room for its labels)
DEFAULT_CANVAS = (1280.0, 800.0)  # CSS px, until the browser has said


def canvas_css(cam: Any) -> tuple[float, float, float]:
    """The canvas (width, height, vertical field of view) in CSS px and rad as the browser
    reports it. viser reports device pixels at a pixel ratio it lowers to 3/4 under load; taken
    as 1 (2 from 1200 device px high: a high-density screen), a lowered ratio reads as a smaller
    canvas, so the free part is under- and never over-estimated."""
    try:  # (the browser's report of its canvas, once it has sent one)
        w, h, fov = float(cam.image_width), float(cam.image_height), float(cam.fov)
    except (AssertionError, AttributeError, TypeError):
        w, h, fov = 0.0, 0.0, math.radians(50.0)
    if w <= 0 or h <= 0:
        return (*DEFAULT_CANVAS, fov)
    k = 2.0 if h >= 1200 else 1.0
    return w / k, h / k, fov


def free_width(width_css: float) -> float:
    """The canvas's width (CSS px) the control panel leaves free on its left (at least a
    third)."""
    return max(width_css - PANEL_CSS_PX, width_css / 3.0)


def panel_shift(cam: Any, distance_m: float) -> float:
    """How far right of a drawing's centre to look (m at ``distance_m``) so that the drawing sits
    in the middle of the part of the canvas the control and plots panels leave free."""
    w, h, fov = canvas_css(cam)
    m_per_px = 2.0 * distance_m * math.tan(0.5 * fov) / h
    return 0.5 * (w - free_width(w)) * m_per_px


def top_distance(cam: Any, extent_m: tuple[float, float]) -> tuple[float, float]:
    """The distance (m) from which a drawing ``extent_m`` (width, height) seen from above fills
    FRAME_FILL of the free canvas, and the CSS px per m at the plane from there."""
    w, h, fov = canvas_css(cam)
    f = 0.5 * h / math.tan(0.5 * fov)  # px
    bw, bh = (max(float(v), 1e-4) for v in extent_m)
    d = max(f * bw / (FRAME_FILL * free_width(w)), f * bh / (FRAME_FILL * h), 0.02)
    return d, f / d


def fits_hint(pl: Placement, scale: float | None) -> str:
    """The refusal's tail proposing the scale that fits (what Fit into reach applies), or
    nothing when none helps or none is needed."""
    if scale is None or scale >= pl.scale:
        return ""
    return (f" — scale {scale:g} fits: press Fit into reach (or type it in Scale under "
            "Placement)")  # fmt: skip


def reach_problem(
    contour: Contour, pl: Placement, robot: RobotParams, fit: Callable[[], float | None]
) -> str | None:
    """Why a placed drawing cannot be worked, with the scale that would fit when one does
    (``fit``: Fit into reach's; None: it can be worked)."""
    bad = geometry_problem(contour, robot)
    if bad is None:
        return None
    msg = f"{bad[0]}: {bad[1]}"
    if bad[0] != "unreachable" or pl.offset_m is None:
        return msg
    return msg + fits_hint(pl, fit())


def default_design(robot: RobotParams, params: Any) -> Design:
    """The design a new tab opens with: the reference contour."""
    data = DEFAULT_CONTOUR.read_bytes()
    contour, _, _, _ = load_source(data, DEFAULT_CONTOUR.name, None, robot)
    return Design(contour, params, source=Source("asset", DEFAULT_CONTOUR.name))


class ContourPanel(Panel):
    """The "Contour" folder. A new contour goes through ``tab.contour_changed()``."""

    def __init__(self, tab: Tab, *, max_upload_bytes: int = MAX_UPLOAD_BYTES) -> None:
        super().__init__(tab)
        self.max_upload_bytes = max_upload_bytes
        self.from_example = True  # the contour shown is one of the examples
        self.draw_points: list[tuple[float, float]] = []
        gui = tab.client.gui
        names = [p.name for p in example_files()]
        self.example = gui.add_dropdown("Example", names, initial_value=DEFAULT_CONTOUR.name)
        self.contour_info = gui.add_markdown(contour_label(tab.state, True))
        self.view_btns = gui.add_button_group(
            "View", (FRAME_CONTOUR, "Top view", "Whole cell"), hint="point the 3D camera"
        )
        self.upload = gui.add_upload_button(
            "Upload contour",
            icon=viser.Icon.UPLOAD,
            mime_type=UPLOAD_TYPES,
            hint="CSV (base frame), SVG or DXF (placed)",
        )
        # shown before any upload: a drawing is placed as these say when it is loaded
        with gui.add_folder("Placement (SVG/DXF)", expand_by_default=False) as self.pl_folder:
            self.pl_auto = gui.add_checkbox(
                AUTO_OFFSET_LABEL,
                True,
                hint="the drawing's centre goes where the whole of it fits in the reach "
                "(untick to type the offset)",
            )
            self.pl_offset = PairField(
                gui, "Offset (mm)", (900.0, 0.0), names=("x", "y"), hint=PLACEMENT["offset_m"].help
            )
            self.pl_offset.disabled = True
            self.pl_rot = NumberField(
                gui, "Rotation (deg)", 0.0, hint=PLACEMENT["rotation_deg"].help
            )
            self.pl_scale = NumberField(gui, "Scale", 1.0, hint=PLACEMENT["scale"].help)
            self.pl_fit = gui.add_button(
                "Fit into reach",
                hint="the largest scale (up to the one set) at which the drawing — the one shown "
                "or the last one refused — fits in the arm's reach; applied at once",
            )
        self.auto_in_force = True  # the offset of the placement in force was automatic
        self.next_placement = Placement()  # the placement the next drawing is loaded with
        self.refused: tuple[str, bytes] | None = None  # the last drawing refused (Fit into reach)
        self.refused_placement: Placement | None = None  # the last placement typed and refused
        self.size_note = ("", "")  # (file name, the loader's note of its size, unit and why)
        # the drawing Fit into reach last scaled, its bytes, the scale before and the one applied
        self.fitted: tuple[str, bytes, float, float] | None = None
        with gui.add_folder("Draw", expand_by_default=False):
            self.draw_mode = gui.add_checkbox("Draw mode (click the plane)", False)
            self.draw_undo = gui.add_button("Undo point")
            self.draw_open = gui.add_button("Finish open")
            self.draw_close = gui.add_button("Close contour")
            self.draw_clear = gui.add_button("Clear")
        self._wire()

    def _wire(self) -> None:
        tab = self.tab
        self.example.on_update(tab.guard(self._on_example))
        self.upload.on_upload(tab.guard(self._on_upload))
        for key in PLACEMENT_FIELDS:
            getattr(self, key).on_update(
                tab.typed(
                    key, lambda key=key: self.on_placement(typing=key), at_pause=key != "pl_auto"
                )
            )
        self.pl_fit.on_click(tab.guard(lambda _e: self.fit_into_reach()))
        self.draw_mode.on_update(tab.guard(self._on_draw_mode))
        self.draw_undo.on_click(tab.guard(lambda _e: self._draw_edit("undo")))
        self.draw_open.on_click(tab.guard(lambda _e: self._draw_edit("open")))
        self.draw_close.on_click(tab.guard(lambda _e: self._draw_edit("close")))
        self.draw_clear.on_click(tab.guard(lambda _e: self._draw_edit("clear")))
        self.view_btns.on_click(tab.guard(lambda e: self._view(e.target.value)))

    # --- the placement inputs ------------------------------------------------------------------
    def _placement_shown(self) -> Placement:
        """The placement the inputs show: the drawing's in force, else the next upload's."""
        pl = self.tab.state.placement
        if self.tab.state.source.placeable and pl is not None:
            return pl
        return self.next_placement

    def placement_in_force(self, key: str) -> Any:
        """What placement input ``key`` shows for the design in force."""
        if key == "pl_auto":
            return self.auto_in_force
        pl = self._placement_shown()
        if key == "pl_offset":
            if pl.offset_m is None:  # automatic and nothing placed yet: what the box holds
                try:
                    return self.pl_offset.value
                except ValueError:
                    return (900.0, 0.0)
            return tuple(round(v * 1e3, 9) for v in pl.offset_m)
        return {"pl_rot": pl.rotation_deg, "pl_scale": pl.scale}[key]

    def placement_typed(self, typing: str | None = None) -> Placement:
        """The placement the inputs hold (DesignError or ValueError naming a bad one)."""
        tab = self.tab
        auto = bool(tab.input_value("pl_auto", typing))
        offset = None
        if not auto:
            x_mm, y_mm = tab.input_value("pl_offset", typing)
            offset = (float(x_mm) / 1e3, float(y_mm) / 1e3)  # (as --offset-mm reads it)
        return Placement(
            offset,
            float(tab.input_value("pl_rot", typing)),
            float(tab.input_value("pl_scale", typing)),
        )

    def design_changed(self, *, show_placement: bool = True) -> None:
        """Show the contour in force (its label, the placement inputs of a drawing)."""
        st = self.tab.state
        with self.tab.sync():
            size = self.size_note[1] if self.size_note[0] == st.source.filename else ""
            self.contour_info.content = contour_label(st, self.from_example, self.tab.job, size)
            if not self.from_example and self.example.value != NO_EXAMPLE:
                # so that any example, the one named before too, can be picked again
                self.example.options = [NO_EXAMPLE, *(p.name for p in example_files())]
                self.example.value = NO_EXAMPLE
            if show_placement and st.source.placeable and st.placement is not None:
                self.tab.settle.cancel(*PLACEMENT_FIELDS)
                for key in PLACEMENT_FIELDS:
                    getattr(self, key).value = self.placement_in_force(key)
            self.pl_offset.disabled = bool(self.pl_auto.value)

    def on_placement(self, typing: str | None = None) -> None:
        """The placement inputs' values (``typing``: the one typed into) → a placed contour, or
        ContourError naming why it cannot be used (the design in force stays)."""
        tab = self.tab
        st = tab.state
        typed = self.placement_typed(typing)
        with tab.sync():
            self.pl_offset.disabled = typed.offset_m is None
        self.refused_placement = typed  # (until it is in force: Fit into reach starts from it)
        if not st.source.placeable:  # kept for the next drawing
            self.refused_placement = None
            self.next_placement = typed
            self.auto_in_force = typed.offset_m is None
            return
        if tab.job is not None:  # every contour of the drawing placed again
            contours, pl, _ = job_from_bytes(
                st.source.data, st.source.filename, placement=typed, robot=tab.robot
            )
            self._check_job(st.source.filename, st.source.data, contours, pl, typed)
            self.next_placement, self.auto_in_force = typed, typed.offset_m is None
            self.refused_placement = None
            tab.load_job(contours, lambda cur: cur.replace(placement=pl))
            return
        contour, pl, _, _ = load_source(st.source.data, st.source.filename, typed, tab.robot)
        name, data = st.source.filename, st.source.data
        bad = reach_problem(contour, pl, tab.robot, lambda: self.fitting_scale(name, data, typed))
        if bad is not None:
            raise ContourError(bad)
        self.next_placement = typed
        self.auto_in_force = typed.offset_m is None
        self.refused_placement = None
        if pl == st.placement and np.array_equal(contour.points, st.contour.points):
            return  # (e.g. typed back to the value in force)
        tab.contour_changed(
            lambda cur: cur.replace(contour=contour, placement=pl),
            show_placement=typed.offset_m is None,
        )

    # --- example and upload --------------------------------------------------------------------
    def _on_example(self, _e: Any) -> None:
        tab = self.tab
        if self.example.value == NO_EXAMPLE:
            return
        path = CONTOURS_DIR / self.example.value
        data = path.read_bytes()
        if path.suffix.lower() in (".svg", ".dxf"):  # a drawing of several contours is a job,
            contours, pl, notes = job_from_bytes(data, path.name, placement=None, robot=tab.robot)
            if len(contours) > 1:  # picked here as when uploaded
                ext = path.suffix.lower().lstrip(".")
                self._load_job(path.name, data, ext, contours, pl, notes, example=True)
                return
        contour, pl, ext, notes = load_source(data, path.name, None, tab.robot)
        self.size_note = (path.name, size_and_rest(notes)[0])
        src = Source(ext if ext != "csv" else "asset", path.name, data if ext != "csv" else b"")
        self.from_example = True
        tab.contour_changed(lambda st: st.replace(contour=contour, source=src, placement=pl))

    def _on_upload(self, _e: Any) -> None:
        f = self.upload.value
        self.check_size(f.name, f.content)
        self.load_file(f.name, f.content)

    def load_file(self, name: str, content: bytes) -> None:
        """An uploaded file becomes the contour (a drawing placed as the inputs say), or the
        error naming why not (the design in force stays; a drawing out of reach is kept for
        Fit into reach and the message proposes the scale that fits)."""
        tab = self.tab
        ext = Path(name).suffix.lower().lstrip(".")
        drawing = ext in ("svg", "dxf")
        if drawing:
            self._unfit(name, content)
        typed = self.placement_typed() if drawing else None
        if drawing or (ext == "csv" and is_job_csv(content)):
            contours, pl, notes = job_from_bytes(content, name, placement=typed, robot=tab.robot)
            if len(contours) > 1 or not drawing:
                self._load_job(name, content, ext, contours, pl, notes)
                return
        contour, pl, ext, notes = load_source(content, name, typed, tab.robot)
        if drawing and pl is not None:
            assert typed is not None
            fit = typed
            bad = reach_problem(
                contour, pl, tab.robot, lambda: self.fitting_scale(name, content, fit)
            )
            if bad is not None:
                self.refused = (name, content)
                raise ContourError(f"{name}: {bad}")
            self.next_placement, self.auto_in_force = typed, typed.offset_m is None
        else:
            check_geometry(contour, tab.robot)
        self.refused = self.refused_placement = None
        src = Source(ext, name, content if ext != "csv" else b"")
        self.from_example = False
        self._label_scale(contour.points)
        self.size_note = (name, size_and_rest(notes)[0])
        tab.contour_changed(lambda st: st.replace(contour=contour, source=src, placement=pl))
        tab.top_view()  # an upload may be a few mm across, under the arm: show it from above
        what = f"{len(contour.points)} points, {contour.length * 1e3:.1f} mm"
        tab.notify(f"Loaded {name}", load_note(what, notes))

    def _check_job(
        self, name: str, data: bytes, contours: list[Contour], pl: Placement | None,
        typed: Placement | None,
    ) -> None:  # fmt: skip
        """Refuse a job with a contour that cannot be marked, naming it (index, where, why),
        with the scale that fits the whole drawing when one does (``typed``: the placement
        it was placed with; None: a CSV, not placed)."""
        try:
            check_contours(contours, self.tab.robot)
        except JobError as e:
            fits = ""  # (out of reach or in the dead zone: a smaller scale may fit)
            if pl is not None and pl.offset_m is not None and typed is not None:
                fits = fits_hint(pl, self.fitting_scale(name, data, typed))
            raise ContourError(f"{name}: {e}{fits}") from None

    def _load_job(
        self, name: str, content: bytes, ext: str, contours, pl, notes, *, example: bool = False
    ) -> None:
        """A drawing of several contours (or a CSV with a contour column) becomes a job
        (``example``: picked from the examples, placed in the middle of the reach)."""
        tab = self.tab
        placed = ext != "csv" and not example
        typed = self.placement_typed() if placed else None
        try:
            self._check_job(name, content, contours, pl if ext != "csv" else None, typed)
        except ContourError:
            self.refused = (name, content) if ext != "csv" else None
            raise
        if typed is not None:
            self.next_placement, self.auto_in_force = typed, typed.offset_m is None
        self.refused = self.refused_placement = None
        src = Source(ext, name, content if ext != "csv" else b"")
        self.from_example = example
        pts = np.vstack([c.points for c in contours])
        self._label_scale(pts)  # (the labels drawn once)
        self.size_note = (name, size_and_rest(notes)[0])
        # seen from above before the preview is drawn: framed as it lands, not after the plan's
        # start and the saved design (a dense drawing's megabytes) have gone out
        self.frame_contour(top=True, pts=pts)
        tab.load_job(contours, lambda st: st.replace(source=src, placement=pl))
        tab.top_view()  # (the same view again, the arm out of it)
        what = (f"a job of {plural(len(contours), 'contour')}, "
                f"{sum(c.length for c in contours) * 1e3:.1f} mm")  # fmt: skip
        tab.notify(f"Loaded {name}", load_note(what, notes))

    def _label_scale(self, pts: np.ndarray) -> None:
        """The scale of the view from above the upload will frame, for its labels (laid out
        before the camera moves there)."""
        ext = pts.max(axis=0) - pts.min(axis=0)
        _, px_per_m = top_distance(self.tab.client.camera, (float(ext[0]), float(ext[1])))
        self.tab.scene.set_px_per_m(px_per_m, float(np.max(ext)), relayout=False)

    def fitting_scale(self, name: str, data: bytes, typed: Placement) -> float | None:
        """The scale Fit into reach applies to the drawing ``data`` placed as ``typed``: the
        largest (up to ``typed``'s) at which all of it can be worked, checked again at that
        scale where the automatic offset moves with it; None when no scale fits."""
        robot = self.tab.robot
        contours, pl, _ = job_from_bytes(data, name, placement=typed, robot=robot)
        assert pl is not None and pl.offset_m is not None
        k = drawing_fitting_scale(contours, pl.offset_m, robot)  # a job's or one contour
        if k is None:
            return None
        scale = typed.scale if k >= 1.0 else proposed_scale(pl.scale * k)
        for _ in range(FIT_ROUNDS if k < 1.0 else 0):
            contours, pl, _ = job_from_bytes(data, name, placement=typed.replace(scale=scale),
                                             robot=robot)  # fmt: skip
            assert pl is not None and pl.offset_m is not None
            k = drawing_fitting_scale(contours, pl.offset_m, robot)
            if k is None or k >= 1.0:
                break
            scale = proposed_scale(scale * k)
        return scale

    def _unfit(self, name: str, content: bytes) -> None:
        """A drawing other than the one Fit into reach scaled comes in at the scale typed
        before the fit (a fit is the drawing's own: the next one came in at it, a 170 mm
        part placed 42 mm wide, and said so only in a notification that closes itself)."""
        fitted, self.fitted = self.fitted, None
        if fitted is None or (fitted[0] == name and fitted[1] == content):
            self.fitted = fitted
            return
        before, applied = fitted[2], fitted[3]
        if self.pl_scale.value == applied:
            with self.tab.sync():
                self.pl_scale.value = before
            self.tab.settle.cancel("pl_scale")

    def fit_into_reach(self) -> None:
        """Scale the drawing shown (or the last one refused, or at the scale last typed and
        refused) down until it fits in the reach: the scale is written into Scale and applied."""
        tab = self.tab
        st = tab.state
        if self.refused is not None:
            name, data = self.refused
        elif st.source.placeable:
            name, data = st.source.filename, st.source.data
        else:
            raise ContourError("Fit into reach places a drawing: upload an SVG or DXF first")
        typed = self.refused_placement or self.placement_typed()  # (a refused typed scale's)
        scale = self.fitting_scale(name, data, typed)
        if scale is None:
            _, pl, _ = job_from_bytes(data, name, placement=typed, robot=tab.robot)
            assert pl is not None and pl.offset_m is not None
            raise ContourError(
                f"{name}: no scale fits: its centre ({pl.offset_m[0] * 1e3:.1f}, "
                f"{pl.offset_m[1] * 1e3:.1f}) mm cannot be worked; move it (Offset) instead"
            )
        if scale >= typed.scale and self.refused is None and self.refused_placement is None:
            tab.notify("Fit into reach", f"{name} fits at scale {typed.scale:g} already")
            return
        with tab.sync():
            self.pl_scale.value = scale
        tab.settle.cancel("pl_scale")
        self.fitted = (name, data, typed.scale, scale)
        if self.refused is not None:
            self.load_file(name, data)
        else:
            self.on_placement()
        tab.notify("Fit into reach", f"{name}: scale {scale:g} (it fits in the arm's reach)")

    def check_size(self, name: str, content: bytes) -> None:
        if len(content) > self.max_upload_bytes:
            raise ContourError(
                f"{name}: file too large ({len(content) / 1e6:.1f} MB; the limit is "
                f"{self.max_upload_bytes / 1e6:g} MB)"
            )

    # --- the camera ----------------------------------------------------------------------------
    def _view(self, which: str) -> None:
        if which == FRAME_CONTOUR:
            self.frame_contour()
        elif which == "Top view":
            self.tab.top_view()
        else:
            self.frame_cell()

    def frame_cell(self) -> None:
        """The start view: base, arm and the reference contour's region, from the front."""
        cam = self.tab.client.camera
        cam.position, cam.look_at = (0.9, -0.9, 1.3), (0.9, -0.05, 0.0)
        cam.up_direction = (0.0, 0.0, 1.0)

    def frame_contour(self, *, top: bool = False, pts: np.ndarray | None = None) -> None:
        """Look at the contour's bounding box from the start view's direction, at a distance that
        fits it in a 60° field of view with some arm around it (``top``: from above, tilted 3° so
        that +y stays up on the screen, close enough for the part to fill most of the view;
        ``pts``: the points to frame, by default the job's or the contour's in force)."""
        job = self.tab.job
        if pts is None:
            pts = self.tab.state.contour.points
            if job is not None:
                pts = np.vstack([c.points for c in job.contours])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        c = 0.5 * (lo + hi)
        diag = float(np.hypot(*(hi - lo)))
        d = max(1.6 * diag, 0.25)  # m from the look-at point
        u = np.array([0.0, -0.85, 1.3]) / np.hypot(0.85, 1.3)  # the start view's direction
        cam = self.tab.client.camera
        if top:  # nothing of the arm to keep in view: the part fills the free canvas
            d, px_per_m = top_distance(cam, tuple(hi - lo))
            u = np.array([0.0, -math.sin(math.radians(3.0)), math.cos(math.radians(3.0))])
            self.tab.scene.set_px_per_m(px_per_m, float(np.max(hi - lo)))
        c = c + np.array([panel_shift(cam, d), 0.0])  # (screen right is +x in both views)
        # position first: viser's position setter shifts look_at
        cam.position = (float(c[0] + d * u[0]), float(c[1] + d * u[1]), float(d * u[2]))
        cam.look_at = (float(c[0]), float(c[1]), 0.0)
        cam.up_direction = (0.0, 0.0, 1.0)

    # --- draw mode -----------------------------------------------------------------------------
    def _on_draw_mode(self, _e: Any) -> None:
        sc = self.tab.client.scene
        if self.draw_mode.value:
            self.draw_points = []

            @sc.on_click()
            def _(event: Any) -> None:
                o, d = np.asarray(event.ray_origin), np.asarray(event.ray_direction)
                if abs(d[2]) < 1e-9:
                    return
                t = -o[2] / d[2]
                if t > 0:
                    self._draw_point(o + t * d)

            # a click on what the scene makes clickable (a job's contours) adds a point too, and
            # the knots' handles are hidden: a click there would pick the knot up instead
            self.tab.scene.on_plane_click = self._draw_point
            self.tab.scene.show_knots(False)
            self.tab.notify("Draw mode", "Click points on the work plane; then Finish or Close.")
        else:
            self._end_draw_mode()

    def _draw_point(self, p: Any) -> None:
        self.draw_points.append((float(p[0]), float(p[1])))
        self._show_draw()

    def _end_draw_mode(self) -> None:
        self.tab.client.scene.remove_click_callback("all")
        self.tab.scene.on_plane_click = None
        self.tab.scene.show_knots(True)

    def _show_draw(self) -> None:
        sc = self.tab.client.scene
        pts = np.asarray(self.draw_points)
        with contextlib.suppress(Exception):
            sc.remove_by_name("/draw")
        if len(pts) == 0:
            return
        sc.add_point_cloud(
            "/draw/points",
            np.column_stack([pts, np.zeros(len(pts))]),
            colors=(220, 0, 220),
            point_size=0.012,
        )
        if len(pts) > 1:
            seg = np.stack(
                [
                    np.column_stack([pts[:-1], np.zeros(len(pts) - 1)]),
                    np.column_stack([pts[1:], np.zeros(len(pts) - 1)]),
                ],
                axis=1,
            )
            sc.add_line_segments(
                "/draw/lines", seg, colors=(220, 0, 220), thickness_units="screen", thickness=2.0
            )

    def _draw_edit(self, what: str) -> None:
        if what == "undo":
            if self.draw_points:
                self.draw_points.pop()
            self._show_draw()
            return
        if what == "clear":
            self.draw_points = []
            self._show_draw()
            return
        tab = self.tab
        contour = Contour(
            np.asarray(self.draw_points, dtype=float).reshape(-1, 2),
            closed=what == "close",
            name="drawn",
        )
        check_geometry(contour, tab.robot)  # (the clicked points stay for an undo)
        self.from_example = False
        self.draw_points = []
        self._show_draw()
        with tab.sync():
            self.draw_mode.value = False
        self._end_draw_mode()
        tab.contour_changed(
            lambda st: st.replace(contour=contour, source=Source("drawn", "drawn"), placement=None)
        )
