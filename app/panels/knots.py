"""The Knots panel: the knot picker, its arc length s, add / remove / auto-place, and the knot
gizmos in the 3D view (dragged along the contour). With the optimized or lowpass split the knots
are the result's own, shown read-only as grey dots."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from mmlib.stages import knots as mk

from ..numbers import NumberField
from ..scene import SPHERE
from ..settle import Action
from .base import Panel, Tab


def mm_text(s_m: float) -> str:
    """An arc length for the user: in mm, to the 0.1 mm the knot input shows."""
    return f"{s_m * 1e3:.1f} mm"


def handle_sizes(points: np.ndarray, knots_s: np.ndarray | None = None) -> tuple[float, float]:
    """(gizmo scale, knot dot radius) in m for a contour: sized to the part (a quarter and 2 % of
    its bounding box's diagonal) and to its knots (a gizmo at most 0.8 of the median distance
    between knots, so that neighbours do not overlap), at most the reference contour's 60 mm
    and 7 mm."""
    diag = float(np.hypot(*(points.max(axis=0) - points.min(axis=0))))
    gizmo, dot = 0.25 * diag, 0.02 * diag
    if knots_s is not None and len(knots_s) > 2:
        gap = float(np.median(np.diff(np.asarray(knots_s, dtype=float))))
        gizmo, dot = min(gizmo, 0.8 * gap), min(dot, 0.12 * gap)
    return float(np.clip(gizmo, 0.003, 0.06)), float(np.clip(dot, 0.0005, 0.007))


KNOT_POSITION = "Knot position (mm)"
KNOT_POSITION_HINT = (
    "where the selected knot sits: its distance along the contour from the contour's start "
    "(the paper's arc length s)"
)


PARKED = (0.0, 0.0, -1000.0)  # where unused knot gizmos and dots wait, far below the floor
GIZMO_STEPS_PER_OCTAVE = 4  # the gizmos' sizes: 2^(k/4) m, each step 19 % from the next


def gizmo_level(size_m: float) -> float:
    """The largest size 2^(k/4) m not above ``size_m``: a gizmo's scale (a dot's radius) changes
    only when its ideal size crosses a step (a new scale recompiles the gizmo's shaders in the
    browser, some 10 ms a gizmo in software WebGL; adding or removing one knot moves the ideal
    size by a few %)."""
    k = math.floor(math.log2(size_m) * GIZMO_STEPS_PER_OCTAVE + 1e-9)
    return float(2.0 ** (k / GIZMO_STEPS_PER_OCTAVE))


class KnotsPanel(Panel):
    """The "Knots" folder and the knot gizmos."""

    def __init__(self, tab: Tab) -> None:
        super().__init__(tab)
        self.knot_handles: list[Any] = []  # the gizmos of the knots in force (interior ones)
        self.knot_dots: list[Any] = []  # their dots, one a knot
        self._gizmo_pool: dict[int, Any] = {}  # every gizmo made, by knot index (some hidden)
        self._sized_for: Any = None  # the contour the gizmo and dot sizes were chosen for
        self._shown_sizes = (0.0, 0.0)  # and those sizes (m)
        self._dot_pool: dict[tuple[str, int], Any] = {}  # every dot made, ("end", 0|1) or
        # ("in", knot index); those not in use hidden
        self.knots_cloud: Any = None  # the result's read-only dots (optimized / lowpass)
        self.result_knots: Any = None  # knots placed by the optimized / lowpass split
        self._drag_last = 0.0
        gui = tab.client.gui
        self.knot_sel = gui.add_dropdown("Knot", ["1"], initial_value="1")
        self.knot_s = NumberField(gui, KNOT_POSITION, 0.0, hint=KNOT_POSITION_HINT)
        self.knot_add = gui.add_button("Add knot")
        self.knot_remove = gui.add_button("Remove knot")
        self.knot_auto = gui.add_button("Auto-place knots")
        self.show_handles = gui.add_checkbox(
            "Show knot handles",
            True,
            hint="the drag handles in the 3D view (the knots' dots stay)",
        )
        self.knot_note = gui.add_markdown("")
        self.knot_note.visible = False
        self.show_handles.on_update(tab.guard(lambda _e: self._handles_visible()))
        self.knot_sel.on_update(tab.guard(lambda _e: self.sync_input()))
        self.knot_s.on_update(tab.typed("knot_s", self._on_typed, self.sync_input))
        self.knot_add.on_click(tab.guard(self._on_add))
        self.knot_remove.on_click(tab.guard(self._on_remove))
        self.knot_auto.on_click(tab.guard(self._on_auto))

    def knots(self) -> list[float] | None:
        ks = self.tab.state.knots_s
        return None if ks is None else list(ks)

    def selected(self) -> int:
        try:
            return int(self.knot_sel.value) - 1
        except ValueError:
            return 0

    def design_changed(self) -> None:
        self.rebuild()

    # --- edits -------------------------------------------------------------------------------
    def move_knot(self, i: int, s_m: float, *, rebuild: bool = False) -> float:
        """Move interior knot i to arc length s (kept between its neighbours); submit."""
        tab = self.tab
        ks = self.knots()
        if ks is None:
            return s_m
        new = mk.move_knot(ks, i, s_m)
        s = float(new[i])
        tab.set_state(tab.state.replace(knots_s=new))
        if rebuild:
            self.place(rebuild=True)
        else:  # after the result's plots (see mmdesigner.pacer)
            tab.pacer.submit("knots", self.place)
        return s

    def _on_typed(self) -> Action | None:
        """The typed s of the selected knot, applied at once (kept between its neighbours). A
        kept value is written into the input and said so once the typing pauses (the returned
        action, see mmdesigner.settle); an end knot or no knots yet raise KnotError."""
        ks = self.knots()
        i = self.selected()
        typed_mm = float(self.knot_s.value)
        if ks is None:
            raise mk.KnotError("the knots are still being placed: type s again once they show")
        if not 0 < i < len(ks) - 1:
            raise mk.KnotError(
                f"knot {i + 1} is an end of the contour: the ends are always knots and stay put"
            )
        if not math.isfinite(typed_mm):
            raise mk.KnotError(f"knot {i + 1}: s must be a finite number of mm")
        s = float(mk.move_knot(ks, i, typed_mm * 1e-3)[i])
        if s != ks[i]:
            self.move_knot(i, s)
        if abs(s * 1e3 - typed_mm) < 5e-5:  # as typed (to the input's 4 decimals)
            return None
        lo, hi = ks[i - 1], ks[i + 1]

        def kept() -> None:
            now = self.knots()
            if now is None or len(now) != len(ks) or self.selected() != i:
                return  # the knots changed since (their input was rewritten then)
            with self.tab.sync():
                self.knot_s.value = round(now[i] * 1e3, 4)
            self.tab.notify(
                "Knot kept between its neighbours",
                f"knot {i + 1} stays between knot {i} (s = {mm_text(lo)}) and knot {i + 2} "
                f"(s = {mm_text(hi)}), at least {mk.MIN_GAP_M * 1e3:g} mm from each: "
                f"s = {typed_mm:.6g} mm was kept at {mm_text(now[i])}",
            )

        return kept

    def _on_add(self, _e: Any) -> None:
        ks = self.knots()
        if ks is None:
            return
        i = min(max(self.selected(), 0), len(ks) - 2)  # add after the selected knot
        a, b = ks[i], ks[i + 1]
        if b - a < 2 * mk.MIN_GAP_M:
            raise mk.KnotError(
                f"no room for a knot between knot {i + 1} (s = {mm_text(a)}) and knot {i + 2} "
                f"(s = {mm_text(b)}): a new knot keeps at least {mk.MIN_GAP_M * 1e3:g} mm from "
                "each"
            )
        self.tab.set_state(self.tab.state.replace(knots_s=mk.insert_knot(ks, 0.5 * (a + b))))
        self.rebuild(select=i + 1)

    def _on_remove(self, _e: Any) -> None:
        ks = self.knots()
        i = self.selected()
        if ks is None:
            return
        if not 0 <= i < len(ks):
            raise mk.KnotError(f"there is no knot {i + 1}: the knots are 1 to {len(ks)}")
        if i in (0, len(ks) - 1):
            raise mk.KnotError(
                f"knot {i + 1} is an end of the contour: the ends are always knots and cannot "
                "be removed"
            )
        new = mk.remove_knot(ks, i)
        self.tab.set_state(self.tab.state.replace(knots_s=new))
        self.rebuild(select=min(i, len(new) - 2))

    def _on_auto(self, _e: Any) -> None:
        self.tab.set_state(self.tab.state.replace(knots_s=None))
        self.rebuild()

    def sync_input(self) -> None:
        """Show the selected knot's s in force (a value typed there and not yet settled goes)."""
        ks = self.knots()
        i = self.selected()
        self.tab.settle.cancel("knot_s")
        with self.tab.sync():
            if ks is not None and 0 <= i < len(ks):
                self.knot_s.value = round(ks[i] * 1e3, 4)
                self.knot_s.disabled = not (
                    self.tab.state.params.uses_knots and 0 < i < len(ks) - 1
                )

    # --- the 3D handles ------------------------------------------------------------------------
    def _handles_visible(self) -> None:
        on = bool(self.show_handles.value)
        with self.tab.client.atomic():
            for h in self.knot_handles:
                h.visible = on

    def _show_mode(self) -> bool:
        """Knot editing on (spline split) or off with a note and the result's knots read-only
        (optimized / lowpass place their own knots). Returns True when the knots are editable."""
        tab = self.tab
        p = tab.state.params
        editable = p.uses_knots
        if self.knots_cloud is not None:
            self.knots_cloud.remove()
            self.knots_cloud = None
        with tab.sync():
            for h in (self.knot_sel, self.knot_add, self.knot_remove, self.knot_auto):
                h.disabled = not editable
            if not editable:
                self.knot_s.disabled = True
        self.knot_note.visible = not editable
        if editable:
            return True
        ks = self.result_knots
        n = "…" if ks is None else str(len(ks))
        self.knot_note.content = (
            f"**{p.split_method}** split: it places its own knots ({n}, grey dots, read-only); "
            "the knots above are kept for the spline method."
        )
        if ks is not None and len(ks):
            pts = tab.state.contour.at(np.asarray(ks))
            self.knots_cloud = tab.client.scene.add_point_cloud(
                "/knots/result",
                np.column_stack([pts, np.full(len(pts), 0.002)]),
                colors=(110, 110, 110),
                point_size=0.008,
            )
        return False

    def rebuild(self, select: int | None = None) -> None:
        """Show a gizmo and a dot at each knot (knot count changed) and refill the dropdown.

        The scene nodes are kept and reused, the surplus parked: a removed node's material takes
        its compiled shader program with it in the browser, and recompiling the gizmos' programs
        cost about 0.55 s of every knot added or removed in software WebGL (measured: 927 →
        358 ms from the click to the charts on screen with the gizmos hidden)."""
        tab = self.tab
        ks = self.knots() if self._show_mode() else None
        n = 0 if ks is None else len(ks)
        if ks is not None:
            with tab.sync():
                self.knot_sel.options = [str(k + 1) for k in range(n)]
                sel = 1 if select is None and n > 2 else (select or 0)
                self.knot_sel.value = str(min(sel, n - 1) + 1)
            self.sync_input()
        pts: list[tuple[float, float, float]] = []
        gizmo = dot_r = 0.0
        if ks is not None:
            xy = tab.state.contour.at(np.asarray(ks))
            pts = [(float(x), float(y), 0.0) for x, y in xy]
            gizmo, dot_r = handle_sizes(tab.state.contour.points, np.asarray(ks))
            gizmo, dot_r = self._sizes(gizmo_level(gizmo), gizmo_level(dot_r))
        with tab.client.atomic():
            self.knot_dots = [self._dot(i, n, pts[i], dot_r) for i in range(n)]
            self.knot_handles = [self._gizmo(i, pts[i], gizmo) for i in range(1, n - 1)]
            used = {id(h) for h in (*self.knot_dots, *self.knot_handles)}
            for h in (*self._dot_pool.values(), *self._gizmo_pool.values()):
                if id(h) in used:
                    continue
                if ks is None:
                    h.visible = False
                else:  # parked out of sight, not hidden: viser's page unmounts a hidden node,
                    h.position = PARKED  # and showing it again compiles its shaders again

    def _sizes(self, gizmo: float, dot_r: float) -> tuple[float, float]:
        """The sizes to show: the ideal ones for a new contour, then never larger than those
        shown while it stays (a knot added or removed moves the median gap between knots, and
        with it the ideal size, by up to 1.7× here; growing and shrinking the gizmos with each
        would recompile their shaders every time). Smaller is always safe: no overlap."""
        c = self.tab.state.contour
        if self._sized_for is not c:
            self._sized_for, self._shown_sizes = c, (gizmo, dot_r)
        else:
            g0, d0 = self._shown_sizes
            self._shown_sizes = (min(g0, gizmo), min(d0, dot_r))
        return self._shown_sizes

    def _dot(self, i: int, n: int, pos: tuple[float, float, float], r: float) -> Any:
        """Knot i's dot (of n): green inside, a larger grey one at each end. Each is made once
        and reused (the ends apart from the inside ones, so no dot ever changes its colour: a
        new colour is a new material, compiled again in the browser)."""
        end = i == 0 or i == n - 1
        key = ("end", int(i > 0)) if end else ("in", i)
        look: dict[str, Any] = {"radius": 1.3 * r if end else r,
                                "color": (120, 120, 120) if end else (20, 160, 60)}  # fmt: skip
        h = self._dot_pool.get(key)
        if h is None:
            name = f"/knots/end{key[1]}" if end else f"/knots/dot{i}"
            h = self.tab.client.scene.add_icosphere(name, position=pos, **look, **SPHERE)
            self._dot_pool[key] = h
        else:
            if h.radius != look["radius"]:
                h.radius = look["radius"]
            h.position, h.visible = pos, True
        return h

    def _gizmo(self, i: int, pos: tuple[float, float, float], gizmo: float) -> Any:
        """Interior knot i's gizmo, made once (with its drag callback for knot i) and reused."""
        on = bool(self.show_handles.value)
        h = self._gizmo_pool.get(i)
        if h is not None:
            if h.scale != gizmo:
                h.scale = gizmo
            h.position, h.visible = pos, on
            return h
        h = self.tab.client.scene.add_transform_controls(
            f"/knots/k{i}",
            scale=gizmo,
            visible=on,
            active_axes=(True, True, False),
            disable_rotations=True,
            disable_sliders=False,
            depth_test=False,
            position=pos,
        )
        h.on_update(self.make_drag_cb(i))
        self._gizmo_pool[i] = h
        return h

    def place(self, rebuild: bool = False) -> None:
        """Move the gizmos and dots to the knots in force (rebuilt when their count changed)."""
        ks = self.knots()
        if ks is None or rebuild or len(self.knot_handles) != max(len(ks) - 2, 0):
            self.rebuild(select=self.selected())
            return
        pts = self.tab.state.contour.at(np.asarray(ks))
        with self.tab.client.atomic():
            for i, (x, y) in enumerate(pts):
                p = (float(x), float(y), 0.0)
                if i < len(self.knot_dots):
                    self.knot_dots[i].position = p
                if 0 < i < len(ks) - 1:
                    self.knot_handles[i - 1].position = p

    def make_drag_cb(self, i: int):
        tab = self.tab

        def cb(event: Any) -> None:
            if tab.syncing or tab.closed:
                return
            h = event.target
            s, _ = tab.state.contour.project(np.asarray(h.position[:2]))
            now = time.monotonic()
            if event.phase == "end" or now - self._drag_last > 0.1:  # throttled while dragging
                self._drag_last = now
                ks = self.knots()
                if ks is None or i >= len(ks) - 1:
                    return
                new = mk.move_knot(ks, i, float(s[0]))
                s_new = float(new[i])
                tab.set_state(tab.state.replace(knots_s=new))
                x, y = tab.state.contour.at(np.asarray(s_new))
                p = (float(x), float(y), 0.0)

                def move_dot(i: int = i, p: tuple = p) -> None:
                    if i < len(self.knot_dots):
                        self.knot_dots[i].position = p

                tab.pacer.submit(f"dot{i}", move_dot)
                if event.phase == "end":  # snap the gizmo back onto the contour
                    tab.pacer.submit(f"gizmo{i}", lambda p=p: setattr(h, "position", p))
                tab.settle.cancel("knot_s")  # the drag sets s: nothing typed is left to say
                with tab.sync():
                    self.knot_sel.value = str(i + 1)
                    self.knot_s.value = round(s_new * 1e3, 4)

        return cb
