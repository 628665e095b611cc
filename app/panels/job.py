"""The Job panel: a drawing with several contours is a laser job (``mmlib job``,
:mod:`mmlib.analysis.job`): its order (auto or drawn), the contour the Knots panel edits, and the
job's figures (time, laser-on share, the part-by-part baseline, the worst error while marking)."""

from __future__ import annotations

import html
import math
from typing import Any

from mmlib.analysis.job import duplicates, job_visits, process_speed_level, slower_contours
from mmlib.design import Params
from mmlib.stages.job_order import Entries, JobSpec, Order

from .base import Panel, Tab, table_rows
from .layers import LayerTable

NOT_A_JOB = "One contour: not a job. A drawing with several contours (SVG, DXF, or a CSV with a " \
    "`contour` column) is planned as one job."  # fmt: skip


SLOWER_SHOWN = 6  # contours marked slower named in the Job panel (the rest counted)


def contour_option(i: int) -> str:
    return f"contour {i}"


def plural(n: int, word: str) -> str:
    """ "1 contour", "2 contours"."""
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def order_text(order: list[int]) -> str:
    """The order said in a line: the first and the last contour marked (their ids)."""
    if not order:
        return "—"
    if len(order) == 1:
        return f"#{order[0]} alone"
    return f"first #{order[0]}, last #{order[-1]} (1: #{order[0]} … {len(order)}: #{order[-1]})"


def slower_text(s: dict) -> str:
    """The contours marked under the process speed: the slowest named, the others counted."""
    slow = sorted(slower_contours(s), key=lambda cx: cx[1])
    if not slow:
        return "none"
    named = ", ".join(f"#{c} at {x:.3f} m/s" for c, x in slow[:SLOWER_SHOWN])
    more = len(slow) - SLOWER_SHOWN
    # (not "5: #2", the order's form, where "5: #2" is contour 2 marked fifth)
    return f"{plural(len(slow), 'contour')}, {named}" + (f" and {more} more" if more > 0 else "")


def job_html(s: dict | None, n_contours: int = 0) -> str:
    """The job's figures; its data-* attributes are what the browser tests read."""
    if s is None:
        return f'<div id="mm-job" data-n-contours="{n_contours}"></div>'

    def f(key: str) -> str:
        v = s.get(key)
        return "" if v is None else str(v)

    share = s.get("laser_on_fraction")
    dur, pbp = s.get("duration_s"), s.get("part_by_part_duration_s")
    order = list(s.get("order") or [])
    n, drawn = s.get("n_contours"), s.get("n_contours_drawn")
    counts = plural(int(n or 0), "contour")
    if drawn is not None and n is not None and drawn != n:
        counts += f" of {drawn} drawn"
    preview = s.get("preview", False)
    rows = [
        ("contours", counts),
        (f"order ({s.get('job_order')})", order_text(order)),
        ("entries", f("entries")),
        ("marked slower", "after the plan" if preview else slower_text(s)),
        ("job time", "planning…" if preview else "—" if dur is None else f"{dur:.3f} s"),
        ("laser on", "—" if share is None else f"{share * 100:.1f} %"),
        ("part by part", "—" if pbp is None else f"{pbp:.3f} s"),
        ("worst error while marking",
         "—" if s.get("max_err_mm") is None else f"{s['max_err_mm']:.4f} mm"),
    ]  # fmt: skip
    body = "".join(
        f"<tr><td>{html.escape(k)}</td><td><b>{html.escape(v)}</b></td></tr>" for k, v in rows
    )
    slower = ",".join(str(c) for c, _ in slower_contours(s))
    return (
        f'<div id="mm-job" data-n-contours="{s.get("n_contours")}" data-order="{f("job_order")}" '
        f'data-entries="{f("entries")}" data-sequence="{",".join(str(i) for i in order)}" '
        f'data-duration-s="{f("duration_s")}" data-laser-on="{f("laser_on_fraction")}" '
        f'data-part-by-part-s="{f("part_by_part_duration_s")}" '
        f'data-max-err-mm="{f("max_err_mm")}" data-status="{html.escape(f("status"))}" '
        f'data-preview="{int(bool(preview))}" data-slower="{slower}" '
        f'data-token="{s.get("token", "")}" '
        f'style="font-size:0.85em;padding:2px 8px"><table>{body}</table></div>'
    )


def speed_capped(s: dict) -> str | None:
    """The note when the marking speed is under the process speed set (None: it is not)."""
    cap, v = s.get("speed_cap_m_s"), process_speed_level(s)
    if cap is None or v is None or v >= cap * (1.0 - 1e-3):
        return None
    return (f"the process speed {cap:g} m/s is more than the arm can hold along this path: "
            f"it is marked at {v:.3f} m/s (eq 17's bound under the torque limits)")  # fmt: skip


def preview_summary(job: JobSpec, visits: list[Any]) -> dict:
    """What the Job panel shows of a job before its plan: its contours and their order."""
    dropped = {b for _, b in duplicates(list(job.contours))}
    return {
        "n_contours": len(job.contours) - len(dropped),
        "n_contours_drawn": len(job.contours),
        "order": [v.index for v in visits],
        "job_order": job.order,
        "entries": job.entries,
        "preview": True,
    }


def _levels(s: dict) -> str | None:
    """The marking speed, and the contours marked slower (their level, power scaled with it)."""
    v = s.get("v_const_m_s")
    if v is None:
        return None
    return f"{v:.3f}" + "".join(f", contour {c}: {x:.3f}" for c, x in slower_contours(s))


def _held_text(within: bool | None) -> str | None:
    return None if within is None else ("yes" if within else "⚠ no: see the status line")


def drive_rows(s: dict) -> list[tuple[str, Any]]:
    """A summary's drive rows (a design's or a job's): the peaks beside the limits, whether
    the exported trajectory holds them and what they cost, and the elastic plant's figures."""
    return [
        ("max jerk (rad/s³)", s.get("max_jerk_rad_s3")),
        ("jerk limit (rad/s³)", s.get("jerk_limit_rad_s3") or "none"),
        ("elbow joint's max jerk (rad/s³)", s.get("max_elbow_jerk_rad_s3")),
        ("max torque rate (N·m/s)", s.get("max_torque_rate_Nm_s")),
        ("torque-rate limit (N·m/s)", s.get("torque_rate_limit_Nm_s") or "none"),
        ("drive limits held", _held_text(s.get("within_drive_limits"))),
        ("binding limit", s.get("binding_limit")),
        ("the limits cost (s)", s.get("limits_cost_s")),
        ("first mode (Hz)", s.get("first_mode_hz")),
        ("max tip deflection (mm)", s.get("max_tip_deflection_mm")),
    ]


def cell(v: Any) -> str:
    """A Summary table's value (a design's and a job's alike): a float to four significant
    digits and at most four decimals (0.0061 mm, 1.413 s, 159.9 N·m, 1996 rad/s³), a list
    as its values, None as a dash."""
    if v is None:
        return "—"
    if isinstance(v, list):
        return ", ".join(cell(x) for x in v)
    if isinstance(v, float):
        if not math.isfinite(v) or v == 0.0:
            return f"{v:g}"
        return f"{v:.{min(4, max(0, 3 - math.floor(math.log10(abs(v)))))}f}"
    return str(v)


def job_markdown(s: dict) -> str:
    """The Summary folder's table for a job (the job summary of docs/interfaces.md)."""
    rows = [
        ("status", s.get("status")),
        ("contours", f"{s.get('n_contours')} of {s.get('n_contours_drawn')} drawn"),
        ("order", s.get("order")),
        ("duration (s)", s.get("duration_s")),
        ("marking (s)", s.get("marking_s")),
        ("travel (s)", s.get("travel_s")),
        ("laser on", None if s.get("laser_on_fraction") is None
         else f"{s['laser_on_fraction'] * 100:.1f} %"),
        ("part by part (s)", s.get("part_by_part_duration_s")),
        ("max error while marking (mm)", s.get("max_err_mm")),
        ("rms error while marking (mm)", s.get("rms_err_mm")),
        ("max error in travel (mm)", s.get("max_err_travel_mm")),
        ("error tolerance (mm)", s.get("error_tol_mm")),
        ("marking speed (m/s)", _levels(s)),
        ("mean speed while marking (m/s)", s.get("marking_mean_speed_m_s")),
        ("max micro offset (mm)", s.get("max_micro_offset_mm")),
        ("max abs τ (N·m)", s.get("max_abs_tau_Nm")),
        *drive_rows(s),
        ("knots", s.get("n_knots")),
        ("travel length (m)", s.get("travel_length_m")),
        ("compute (ms)", (s.get("timings_ms") or {}).get("total")),
    ]  # fmt: skip
    return "| | |\n|---|---|\n" + table_rows([(k, cell(v)) for k, v in rows])


class JobPanel(Panel):
    """The "Job" folder. The tab holds the job in force (``tab.job``) and re-plans it."""

    def __init__(self, tab: Tab) -> None:
        super().__init__(tab)
        gui = tab.client.gui
        self.info = gui.add_markdown(NOT_A_JOB)
        self.order = gui.add_dropdown(
            "Order",
            tuple(o.value for o in Order),
            initial_value=Order.AUTO.value,
            hint="auto: short travel, every contour inside another marked before it; drawn: "
            "the drawing's order (mmlib job --order)",
        )
        self.entries = gui.add_dropdown(
            "Entries",
            tuple(e.value for e in Entries),
            initial_value=Entries.AUTO.value,
            hint="auto: each contour entered where, and which way round, the flights in and out "
            "take least time; drawn: from its drawn start, the drawn way round (mmlib job "
            "--entries)",
        )
        self.contour = gui.add_dropdown(
            "Contour for knots",
            (contour_option(0),),
            hint="the contour the Knots panel shows and edits (the job is planned again after "
            "an edit)",
        )
        self.figures = gui.add_html(job_html(None))
        self.layers = LayerTable(tab)  # the drawing's layers and their processes
        self._capped: tuple[Any, Any] | None = None  # the capped speed last spoken of
        self._previews = 0  # previews shown (their count tells a browser test a new one)
        tab.scene.on_pick = tab.guard(self._on_pick)  # a click on a contour in the 3D view
        self.order.on_update(tab.guard(lambda _e: self._on_order()))
        self.entries.on_update(tab.guard(lambda _e: self._on_entries()))
        self.contour.on_update(tab.guard(lambda _e: self._on_contour()))
        self.job_changed(None)

    def _on_order(self) -> None:
        self.tab.set_job(order=str(self.order.value))

    def _on_entries(self) -> None:
        self.tab.set_job(entries=str(self.entries.value))

    def _on_contour(self) -> None:
        value = str(self.contour.value)
        if value.startswith("contour "):
            self.tab.select_contour(int(value.split()[1]))

    def _on_pick(self, i: int) -> None:
        """Contour i was clicked: it goes into the Knots panel (a repeat: the one it repeats)."""
        job = self.tab.job
        if job is None:
            return
        same = {b: a for a, b in duplicates(list(job.contours))}
        self.tab.select_contour(same.get(i, i))

    def preview(self, job: JobSpec | None, params: Params) -> None:
        """Show the job's order before its plan (labels, straight flights, the Job panel)."""
        if job is None:
            return
        contours = list(job.contours)
        try:
            visits = job_visits(contours, params, self.tab.robot, order=job.order,
                                entries=job.entries, layers=job.layers, checked=True)  # fmt: skip
        except ValueError:  # (a layer's kerf too wide, every layer off: the plan says so)
            return
        self.tab.scene.show_job_preview(contours, visits, job.selected)
        self._previews += 1
        self.figures.content = job_html(dict(preview_summary(job, visits), token=self._previews))
        self.tab.client.flush()  # (on its way before the plan starts)

    def job_changed(self, job: JobSpec | None) -> None:
        """Show the job in force (None: one contour, the job's inputs hidden)."""
        with self.tab.sync():
            is_job = job is not None
            self.order.visible = self.entries.visible = self.contour.visible = is_job
            if job is None:
                self.info.content = NOT_A_JOB
                self.figures.content = job_html(None)
                self.layers.show(None)
                return
            # a duplicate is marked once, as the contour it repeats: nothing of its own to edit
            dropped = {b for _, b in duplicates(list(job.contours))}
            n = len(job.contours) - len(dropped)
            dup = f" ({len(dropped)} more repeat{'s' if len(dropped) == 1 else ''} others: " \
                "marked once)" if dropped else ""  # fmt: skip
            self.info.content = (
                f"A job of **{plural(n, 'contour')}**{dup}: labelled in the 3D view with their "
                "place in the order and their number (`2: #3`: contour 3, marked second) where "
                "the label fits, the laser-off travel dashed. Click a contour to select it (its "
                "label shows, the Knots panel edits it)."
            )
            keep = (i for i in range(len(job.contours)) if i not in dropped or i == job.selected)
            opts = tuple(contour_option(i) for i in keep)
            if tuple(self.contour.options) != opts:
                self.contour.options = opts
            self.contour.value = contour_option(job.selected)
            self.order.value = job.order
            self.entries.value = job.entries
        self.layers.show(job)

    def show_job(self, summary: dict) -> None:
        self.figures.content = job_html(summary)
        self._speed_note(summary)

    def show_result(self, res: Any) -> None:
        self._speed_note(res.summary)

    def _speed_note(self, s: dict) -> None:
        """Say once when the process speed set is more than the path allows (the plan marks at
        the lower level eq 17 gives)."""
        note = speed_capped(s)
        if note is None:
            self._capped = None
            return
        key = (s.get("speed_cap_m_s"), s.get("v_const_m_s"))
        if key != self._capped:
            self._capped = key
            self.tab.notify("Process speed capped", note)
