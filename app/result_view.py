"""What the Macro-micro tab shows of its newest result: the plots, the summary, the panels' result
views, the status line and the scene, for one contour or a job, through one display path
(:meth:`ResultDisplay.apply`, run on the worker's thread, never for a stale result). A failure of
the design is a notification with its status; a bug is an internal error; either way the last
good result stays on screen.
"""

from __future__ import annotations

import html
import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mmlib.analysis.job import JobResult as PlannedJob
from mmlib.analysis.job import contour_knots
from mmlib.design import Design
from mmlib.errors import is_user_error
from mmlib.pipeline import PipelineResult
from mmlib.result import Result, Status
from mmlib.stages.planner_jerk import limits_message

from .panels.base import table_rows
from .panels.job import cell, drive_rows, job_markdown
from .scene import error_scale_mm
from .worker import JobResult

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Outcome:
    """What the worker computed for one request: one contour's run (with the unsplit baseline's
    run, ``result.baseline``, when split) or a job's, both a :class:`mmlib.result.Result`."""

    result: Result
    state_gen: int
    design: Design | None = None  # what was planned (None: not known, e.g. a test's outcome)

    @property
    def res(self) -> PipelineResult | None:
        """The one-contour run (None: a job)."""
        return self.result if isinstance(self.result, PipelineResult) else None

    @property
    def job(self) -> PlannedJob | None:
        """The job's result (None: one contour)."""
        return self.result if isinstance(self.result, PlannedJob) else None

    @property
    def status(self) -> Status:
        return self.result.status


@dataclass(frozen=True)
class Shows:
    """What showing a result does beyond what every result has (its status, message and
    summary): how a contour's and a job's differ, as data."""

    summary: dict
    summary_md: Callable[[], str]
    plots: Callable[[], None]
    panels: Callable[[], None]
    scene: Callable[[], None]
    notice: tuple[str, str] | None = None  # a notification to add (title, body)


@dataclass(frozen=True)
class ResultView:
    """What showing one result does: its status line, its summary, and the plots, panels and
    scene to update (``shown``: a result to show, else a failure: the last good result stays)."""

    status: Status
    message: str
    shown: bool
    shows: Shows

    @classmethod
    def of(cls, res: Result, shows: Shows) -> ResultView:
        return cls(res.status, res.message, res.shown, shows)


class ResultDisplay:
    """The result side of one :class:`mmdesigner.gui.DesignerTab` (``shown``: the outcome on
    screen, None before the first)."""

    def __init__(self, tab: Any) -> None:  # (the DesignerTab that builds it: no import back)
        self.tab = tab
        self.shown: Outcome | None = None

    def on_start(self, gen: int) -> None:
        if self.tab.closed:
            return
        self.tab.progress.value = 0.0
        self.tab.progress.visible = True

    def on_progress(self, gen: int, frac: float) -> None:
        v = float(np.clip(frac * 100.0, 0.0, 100.0))
        if self.tab.closed:
            return
        if abs(v - self.tab.progress.value) >= 10.0 or v >= 100.0:
            self.tab.progress.value = v

    def show_auto_knots(self, out: Outcome | None = None) -> bool:
        """The knots the shown result placed automatically along the contour in force go into
        the Knots panel, shown and editable; the design keeps "automatic" (its knots None)
        until a person edits one, so a new Knot spacing still takes effect. True when the
        panel's automatic knots changed."""
        out = out if out is not None else self.shown
        st = self.tab.state
        if st.knots_s is not None:  # the design's own knots are shown: nothing changes
            self.tab.knots_panel.show_auto(st.contour, None)
            return False
        ks: Any = None
        if out is not None and st.params.uses_knots:
            res, planned = out.res, out.design
            if res is not None and res.design.contour is st.contour:
                ks = res.knots_s if res.design.params.uses_knots else None
            elif out.job is not None and st.is_job and planned is not None:
                same = planned.contours is st.contours  # (the job's own contours, not a new one)
                ks = contour_knots(out.job, st.selected) if same else None
        return self.tab.knots_panel.show_auto(st.contour, ks)

    def _view(self, out: Outcome) -> ResultView:
        """How to show a result (the one display path is :meth:`_apply_result`): what every
        result has, and what a contour's or a job's shows of its own."""
        jr, res = out.job, out.res
        if jr is not None and out.design is not None:
            return ResultView.of(jr, self._job_shows(jr, out.design))
        assert res is not None
        return ResultView.of(res, self._contour_shows(res))

    def _job_shows(self, jr: PlannedJob, planned: Design) -> Shows:
        params = planned.params
        summary = dict(jr.summary, job_order=planned.order)
        robot, tol = params.robot(self.tab.robot), params.error_tol_m

        def panels() -> None:
            sim, traj = jr.sim, jr.traj
            assert sim is not None and traj is not None
            self.tab.job_panel.show_job(summary)
            self.tab.playback_panel.show_result(jr)
            self.tab.view_panel.show_scale(error_scale_mm(sim.err[traj.laser_on > 0]))

        return Shows(
            summary,
            lambda: job_markdown(summary) + "\n" + table_rows(job_rows(summary)),
            lambda: self.tab.plots.update_job(jr, robot),
            panels,
            lambda: self.tab.scene.show_job(jr, tol),
        )

    def _contour_shows(self, res: PipelineResult) -> Shows:
        notice = None
        if res.status is Status.FIELD:
            fc = res.field_check
            title = "Micro field exceeded" if fc is None or not fc.ok else "Outside the calibration"
            notice = (title, field_message(res))

        def panels() -> None:
            for p in self.tab.panels:
                p.show_result(res)

        return Shows(
            res.summary,
            lambda: summary_markdown(res.summary, res.baseline),
            lambda: self.tab.plots.update(res, res.baseline),
            panels,
            lambda: self.tab.scene.show_result(res),
            notice,
        )

    def apply(self, job: JobResult[Outcome]) -> None:
        """Show the newest result (runs on the worker thread, never for a stale result); a
        failure to show it is a notification, not a page left computing forever."""
        try:
            self._apply_result(job)
        except Exception as exc:  # the GUI must survive any failure of showing a result
            log.exception("showing a result failed")
            self._show_internal(job.generation, f"the result could not be shown ({exc})")

    def _apply_result(self, job: JobResult[Outcome]) -> None:
        if self.tab._closed:
            return
        if not job.ok or job.value is None:
            if job.exception is not None and not is_user_error(job.exception):
                self._show_internal(job.generation, f"computing it failed ({job.error})")
            else:
                self._show_failure(job.generation, "error", job.error or "unknown error")
            return
        out, gen = job.value, job.generation
        res, knots = out.res, self.tab.knots_panel
        own = res is not None and res.design.params.uses_knots
        if res is not None and not own and out.state_gen == self.tab.store.held.gen:
            knots.result_knots = res.knots_s  # the optimized / lowpass split's (read-only)
            self.tab.pacer.submit("result_knots", knots.rebuild)
        view = self._view(out)
        shows = view.shows
        if not view.shown:
            if self.show_auto_knots(out):
                knots.rebuild()
            self._show_failure(gen, view.status, view.message)
            return
        # plots and status first, in a batch of GUI messages only: the browser applies it on
        # arrival, without waiting for a 3D frame (the scene follows through the pacer)
        with self.tab.client.atomic():
            shows.plots()
            self.tab.summary.content = shows.summary_md()
            shows.panels()
            self.tab.progress.visible = False
            note = "" if view.status is Status.OK else view.message
            if over := limits_message(shows.summary or {}):
                note = f"{note} · drive limits: {over}" if note else f"drive limits: {over}"
            self.tab.status.content = self.status_html(gen, view.status, False, note, shows.summary)
        self.tab.client.flush()
        self.tab.notices.clear_before(gen)  # the errors said before it was asked for are past
        self.shown = out
        self.tab.pacer.submit("result", shows.scene, hold=False)
        if self.show_auto_knots():
            knots.rebuild()
        if shows.notice is not None:
            self.tab.notify(*shows.notice, error=True)

    def _show_internal(self, gen: int, message: str) -> None:
        """A bug of the designer or the library (not the design): said so; the last good result
        stays on screen."""
        self.tab.progress.visible = False
        self.tab.status.content = self.status_html(
            gen, "error", False, f"internal error: {message}"
        )
        self.tab.internal_error(f"{message}; the last good result stays on screen")

    def _show_failure(self, gen: int, status: str, message: str) -> None:
        self.tab.progress.visible = False
        self.tab.status.content = self.status_html(gen, status, False, message)
        self.tab.notify(
            f"Result: {status}", message + " (the last good result stays on screen)", error=True
        )

    def status_html(
        self, gen: int, status: str, busy: bool, note: str = "", summary: dict | None = None
    ) -> str:
        """The status line; its data-* attributes are what the browser tests read."""
        client_id = self.tab.client.client_id
        err = "" if summary is None else summary.get("max_err_mm")
        text = {"ok": "✓ result", "running": "…", "field": "⚠ field",
                "tolerance": "⚠ over tolerance"}.get(status, "✗ " + status)  # fmt: skip
        if summary is not None and err is not None:
            text += f" — max error {err:.3f} mm, {summary.get('duration_s', 0):.3f} s"
        held = None if summary is None else summary.get("within_drive_limits")
        if held is False:
            text += " — ⚠ drive limits passed"

        def attr(key: str) -> str:  # (a key a job's summary has not: empty, not "None")
            v = None if summary is None else summary.get(key)
            return "" if v is None else html.escape(str(v))

        return (
            f'<div id="mm-status" data-client="{client_id}" data-gen="{gen}" '
            f'data-status="{html.escape(status)}" '
            f'data-busy="{int(busy)}" data-max-err-mm="{"" if err is None else err}" '
            f'data-length-m="{attr("path_length_m")}" data-n-knots="{attr("n_knots")}" '
            f'data-field-used="{attr("field_used")}" '
            f'data-split-method="{attr("split_method")}" '
            f'data-within-drive-limits="{attr("within_drive_limits")}" '
            f'style="font-size:0.85em;padding:2px 8px">{html.escape(text)}'
            f"{'<br><small>' + html.escape(note) + '</small>' if note else ''}</div>"
        )

    def shown_gen(self) -> int:
        return 0 if self.tab.worker.last_result is None else self.tab.worker.last_result.generation


def summary_markdown(s: dict, baseline: Any | None) -> str:
    rows = [
        ("status", s.get("status")),
        ("max error (mm)", s.get("max_err_mm")),
        ("rms error (mm)", s.get("rms_err_mm")),
        (
            "unsplit max error (mm)",
            None
            if baseline is None or baseline.sim is None
            else baseline.summary.get("max_err_mm"),
        ),
        ("duration (s)", s.get("duration_s")),
        ("path length (m)", s.get("path_length_m")),
        ("speed cap (m/s)", s.get("speed_cap_m_s") if s.get("speed_cap_m_s") else "none"),
        # the paper's planner runs at one level; the time-optimal one at none
        ("constant speed (m/s)", s.get("v_const_m_s") if s.get("planner") != "optimal" else None),
        ("max micro offset (mm)", s.get("max_micro_offset_mm")),
        ("field limit (mm)", s.get("field_limit_mm")),
        ("max abs τ (N·m)", s.get("max_abs_tau_Nm")),
        ("τ limit (N·m)", s.get("tau_limit_Nm")),
        ("α", s.get("alpha")),
        *drive_rows(s),
        ("knots", s.get("n_knots")),
        ("split method", s.get("split_method")),
        (
            "field used",
            None if s.get("field_used") is None else f"{s['field_used'] * 100:.1f} %",
        ),
        ("galvo angle loop", "on" if s.get("galvo_feedback") else "off"),
        ("scanner correction", s.get("correction") or "none"),
        ("planner", s.get("planner")),
        ("split", s.get("split")),
        ("compute (ms)", (s.get("timings_ms") or {}).get("total")),
    ]
    body = "\n".join(f"| {k} | {cell(v)} |" for k, v in rows)
    return "| | |\n|---|---|\n" + body


def job_rows(s: dict) -> list[tuple[str, str]]:
    """The rows a job's Summary adds to the job panel's: the planner the job used beside the
    design's (a job is planned time-optimally whatever the design's; its note says why) and the
    job's notes, which the command line prints."""
    used, chosen = s.get("planner"), s.get("baseline_planner")
    shown = str(used)
    if chosen is not None and chosen != used:
        shown += f" (the design's {chosen} plans the part-by-part baseline)"
    notes = [str(n).replace("|", "\\|") for n in s.get("notes") or []]
    return [("planner", shown), *(("note", n) for n in notes)]


def field_message(res: Any) -> str:
    """The field status message, naming every interval where the micro leaves its field."""
    fc = res.field_check
    iv = [] if fc is None else fc.intervals()
    if len(iv) <= 1:
        return res.message
    spans = ", ".join(f"{a * 1e3:.1f}–{b * 1e3:.1f}" for a, b in iv[:8])
    more = f" and {len(iv) - 8} more" if len(iv) > 8 else ""
    return f"{res.message} (exceeded at s = {spans} mm{more}; red on the contour)"
