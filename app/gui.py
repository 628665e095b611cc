"""The designer's Macro-micro tab: the design in force, its worker, the status line, the plots and
the scene, with the panels of :mod:`mmdesigner.panels` in its sidebar.

Every handle here belongs to ``client.gui`` / ``client.scene``, so tabs never share anything but the
read-only robot description. GUI callbacks run in viser's thread pool, several at once; the design
in force changes only through :meth:`DesignerTab.update` (the function of the design in force it
is given runs under the tab's lock, and nothing else does: no viser, no worker, no Settle), which
then submits it to the tab's worker, which runs the pipeline and applies the newest result to the
plots and the scene. The panels own their widgets and reach the design through the methods of
:class:`mmdesigner.panels.base.Tab`, implemented here (the lock order: docs/ARCHITECTURE.md).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import viser

from mmlib.analysis.job import JobResult as PlannedJob
from mmlib.analysis.job import plan
from mmlib.design import Design, Params
from mmlib.model.params import RobotParams
from mmlib.pipeline import PipelineResult
from mmlib.result import Result
from mmlib.stages.job_order import JobSpec

from .notices import Notices
from .numbers import is_typed
from .pacer import Pacer
from .panels.analyses import AnalysesPanel
from .panels.base import StatusLine, TabBase
from .panels.contour import MAX_UPLOAD_BYTES, PLACEMENT_FIELDS, ContourPanel, default_design
from .panels.correction import CorrectionPanel
from .panels.export import ExportPanel
from .panels.job import JobPanel
from .panels.knots import KnotsPanel
from .panels.params import ParamsPanel
from .panels.playback import PlaybackPanel
from .panels.view import ViewPanel
from .persist import AFTER_RESULT, SAVED_KEY, BrowserDesign
from .plots import PlotPanel
from .result_view import Outcome, ResultDisplay
from .scene import SceneView
from .settle import Action
from .store import BY_PERSON, BY_RESTORE, BY_TAB, DesignStore, Held
from .worker import JobResult, Worker

JOIN_S = 5.0  # how long closing a tab waits for each of its threads to end
PANELS = (  # the attributes of the panels with hooks (start, design_changed, show_result, close)
    "contour_panel",
    "job_panel",
    "knots_panel",
    "view_panel",
    "analyses_panel",
    "playback_panel",
    "export_panel",
    "correction_panel",
)


@dataclass(frozen=True)
class Request:
    state: Design  # one contour (run by the pipeline) or several (planned as one job)
    robot: RobotParams
    state_gen: int
    baseline: PipelineResult | None = None  # the last baseline run: reused when still the same


class DesignerTab(TabBase):
    """The Macro-micro tab of one browser tab (built inside the tab group's tab it is given)."""

    contour_panel: ContourPanel
    knots_panel: KnotsPanel
    params_panel: ParamsPanel
    analyses_panel: AnalysesPanel
    playback_panel: PlaybackPanel
    export_panel: ExportPanel
    correction_panel: CorrectionPanel
    view_panel: ViewPanel
    job_panel: JobPanel

    def __init__(
        self,
        client: viser.ClientHandle,
        robot: RobotParams,
        *,
        max_upload_bytes: int = MAX_UPLOAD_BYTES,
    ) -> None:
        # typed values (self.settle): applied at once, refused or clamped ones spoken of once
        # typing pauses; on_focus: called on any use of this tab's controls (the session then
        # shows the macro-micro)
        super().__init__(client, settle_name=f"mm-settle-{client.client_id}")
        self.robot = robot
        self.notices = Notices(client)  # an error stays until a newer good result shows
        self.display = ResultDisplay(self)  # what is shown of the newest result
        self.store = DesignStore(default_design(robot, Params.defaults(robot)))
        self.scene = SceneView(client, robot)
        self.worker: Worker[Request, Outcome] = Worker(
            self._compute,
            self.display.apply,
            on_progress=self.display.on_progress,
            on_start=self.display.on_start,
            name=f"mm-worker-{client.client_id}",
        )
        # a reload or a reconnect of the same browser brings back its design
        self.saved = BrowserDesign(
            client,
            robot,
            held=lambda: self.store.held,
            load=lambda st: self.design_loaded(st, restore=True),
            notify=lambda title, body, error: self.notify(title, body, error=error),
            internal=self.internal_error,
            busy=lambda: self.worker.busy,
            sent=self._sent,
        )
        # scene updates travel after the plots, paced to the browser's frames (see mmdesigner.pacer)
        self.pacer = Pacer(
            hold=lambda: self.worker.busy,
            ready=self._sent,
            name=f"mm-pacer-{client.client_id}",
            on_error=self.internal_error,
            live=lambda: not self.closed,
        )
        try:
            self._build(max_upload_bytes)
        except BaseException:  # (e.g. the browser gone meanwhile): no thread is left behind
            self.close()
            raise

    def _build(self, max_upload_bytes: int) -> None:
        self._build_gui(max_upload_bytes)
        with self.sync():  # what does not apply to the defaults is greyed out from the start
            self.params_panel.set_disabled(self.state.params)
        self.contour_panel.frame_cell()
        self.contour_changed(lambda st: st)
        self.store.opened()  # (the design a tab opens with is nobody's action)
        for p in self.panels:
            p.start()
        self.saved.start()

    def _build_gui(self, max_upload_bytes: int) -> None:
        gui = self.client.gui
        first = self.display.status_html(0, "running", True, "computing…")
        self.status = StatusLine(gui.add_html(first), "mm-status")
        self.progress = gui.add_progress_bar(0.0, animated=True)
        with gui.add_folder("Contour"):
            self.contour_panel = ContourPanel(self, max_upload_bytes=max_upload_bytes)
        with gui.add_folder("Job"):
            self.job_panel = JobPanel(self)
        with gui.add_folder("Knots"):
            self.knots_panel = KnotsPanel(self)
        with gui.add_folder("3D view"):  # (open: its legend says what the view shows)
            self.view_panel = ViewPanel(self)
        with gui.add_folder("Parameters", expand_by_default=False):
            self.params_panel = ParamsPanel(gui, self.state.params)
        with gui.add_folder("Analyses", expand_by_default=False):
            self.analyses_panel = AnalysesPanel(self)
        with gui.add_folder("Playback"):
            self.playback_panel = PlaybackPanel(self)
        with gui.add_folder("Summary"):
            self.summary = gui.add_markdown("")
        with gui.add_folder("Export"):
            self.export_panel = ExportPanel(self)
        # after Export: the page's file inputs keep their order (contour, design, correction)
        with gui.add_folder("Scanner correction", expand_by_default=False):
            self.correction_panel = CorrectionPanel(self)
        plot_panel = gui.add_panel()
        # the Dual arm tab adds its own folder of plots to this tab (see mmdesigner.main)
        self.plot_tab = plot_panel.add_tab("Plots", viser.Icon.CHART_LINE)
        with self.plot_tab:
            self.plots_folder = gui.add_folder("Macro-micro")
            with self.plots_folder:
                self.status.add_copy(gui.add_html(""))
                self.plots = PlotPanel(gui)
        plot_panel.dock_right()
        for key in self.params_panel.input_keys:
            h = self.params_panel.handle(key)
            h.on_update(
                self.typed(key, lambda key=key: self.on_params(typing=key), at_pause=is_typed(h))
            )

    def set_shown(self, shown: bool) -> None:
        """Show (the camera back on the contour) or hide this tab's plots."""
        self.plots_folder.visible = shown
        if shown:
            self.contour_panel.frame_contour()

    @property
    def panels(self) -> tuple[Any, ...]:
        return tuple(getattr(self, name) for name in PANELS)

    # =========================================================================================
    # what panels use (mmdesigner.panels.base.Tab)
    # =========================================================================================
    def notify(
        self, title: str, body: str, *, error: bool = False, about: str | None = None
    ) -> None:
        self.notices.show(title, body, error=error, gen=self.worker.generation, about=about)

    # --- the design in force: one owner ----------------------------------------------------
    @property
    def state(self) -> Design:
        """The design in force (read-only: it changes through :meth:`update`)."""
        return self.store.held.state

    @property
    def job(self) -> JobSpec | None:
        """The job's view of the design in force (None: one contour)."""
        return self.state.job

    @property
    def _restoring(self) -> threading.Event:
        """Set once the browser's saved design was read (from then on changes are saved)."""
        return self.saved.settled

    def update(
        self, fn: Callable[[Design], Design | None], *, save: bool | str = True
    ) -> int | None:
        """The one way a design in force changes: ``fn(design in force)`` (None: no change) is
        made the design in force under the tab's lock, then computed. ``fn`` must not call out
        (no viser, no worker). ``save``: saved in the browser at once, not at all (False), or
        right after its result (AFTER_RESULT, see mmdesigner.persist). Returns the new design's
        generation (None: no change)."""
        held = self._change(fn, save=save)
        return None if held is None else held.gen

    def _change(
        self,
        fn: Callable[[Design], Design | None],
        *,
        compute: bool = True,
        save: bool | str = True,
        by: str = BY_PERSON,
    ) -> Held | None:
        """``fn(design)`` → the new design in force, under the store's lock (see update);
        ``by``: who changes it (:mod:`mmdesigner.store`)."""
        held = self.store.change(fn, by=by)
        if held is None:
            return None
        if compute:
            self._submit_plan(held)
        if save:
            self.saved.save(after_result=save == AFTER_RESULT)
        return held

    def _submit_plan(self, held: Held) -> None:
        if self._closed:
            return
        self.worker.submit(self._request(held.state, held.gen), order=held.gen)
        self.status.content = self.display.status_html(
            self.display.shown_gen(), "running", True, "computing…"
        )

    def _request(self, st: Design, gen: int) -> Request:
        shown = self.worker.last_result
        out = shown.value if shown is not None else None
        base = out.res.baseline if out is not None and out.res is not None else None
        return Request(st, self.robot, gen, base)

    def recompute(self) -> int | None:
        """Compute the design in force again (e.g. after a result was not shown)."""
        held = self._change(lambda st: st, save=False, by=BY_TAB)
        return None if held is None else held.gen

    def new_design(self) -> None:
        """Start over from the reference contour and the default parameters."""
        self.design_loaded(default_design(self.robot, Params.defaults(self.robot)), example=True)

    def contour_changed(
        self, fn: Callable[[Design], Design], *, show_placement: bool = True
    ) -> None:
        """A new contour, ``fn(design in force)``: in force, drawn, with automatic knots (the
        drawing's other contours, if any, gone). ``show_placement`` False: the placement came
        from its inputs (typed: never written back while typing)."""
        held = self._change(
            lambda st: fn(st.alone().replace(knots_s=None)), compute=False, save=False
        )
        if held is not None:
            self._show_new(held, show_placement=show_placement)

    # --- a job: a drawing of several contours -------------------------------------------------
    def load_job(self, contours: list[Any], fn: Callable[[Design], Design]) -> None:
        order0, entries0 = str(self.job_panel.order.value), str(self.job_panel.entries.value)

        def job_of(st: Design) -> Design:
            if not st.is_job:  # (a first drawing: as the Job folder shows them)
                st = st.replace(order=order0, entries=entries0)
            return fn(st.with_contours(contours))

        held = self._change(job_of, compute=False, save=False)
        if held is not None:
            self._show_new(held)

    def _show_new(self, held: Held, *, show_placement: bool = True) -> None:
        """A new design in force (a contour, a drawing, a design file) shown, then planned and
        saved: a job's once its preview is on its way, as the plan's thread would take the CPU
        from it and the saved design (megabytes for a dense drawing) the browser's first
        frames."""
        st = held.state
        job = st.job
        self.job_panel.job_changed(job)
        self.scene.show_contour(st.contour)  # (the last job's numbers and travel go)
        if job is not None:
            self.scene.show_job_contours(list(job.contours), job.selected)
            self.job_panel.preview(job, st.params)
        self.contour_panel.design_changed(show_placement=show_placement)
        self.knots_panel.design_changed()
        self._submit_plan(held)
        self.saved.save()

    def set_job(self, **changes: Any) -> None:
        """The job in force with its ``order``, ``entries`` or ``layers`` changed, planned
        again."""

        def changed(st: Design) -> Design | None:
            new = st.replace(**changes) if st.is_job else None
            return None if new is None or new == st else new

        held = self._change(changed, compute=False, save=False)
        if held is not None:
            self.job_panel.preview(held.state.job, held.state.params)
            self._submit_plan(held)  # (after the preview, as for a new drawing)
            self.saved.save()

    def select_contour(self, i: int) -> None:
        """Contour i goes into the Knots panel with the knots the job uses along it (its own if
        set by hand, else the shown plan's automatic ones); every contour keeps its knots and
        nothing is planned again."""

        def selected(st: Design) -> Design | None:
            if not st.is_job or i == st.selected or not 0 <= i < len(st.contours):
                return None
            return st.select(i)

        if self._change(selected, compute=False) is None:
            return
        job = self.job
        assert job is not None
        self.display.show_auto_knots()
        self.scene.show_job_contours(job.contours, i)
        self.knots_panel.design_changed()
        self.job_panel.job_changed(self.job)
        self.contour_panel.design_changed(show_placement=False)

    def design_loaded(
        self,
        st: Design,
        *,
        example: bool = False,
        restore: bool = False,
    ) -> bool:
        """A design file replaces the whole design (its contours, their knots, the job's
        settings and the parameters). ``restore``: the browser's saved design, dropped (False)
        if a person acted first."""

        def loaded(cur: Design) -> Design:
            return st.replace(correction=cur.correction)  # (the scanner's stays)

        by = BY_RESTORE if restore else BY_PERSON
        held = self._change(loaded, compute=False, save=False, by=by)
        if held is None:
            return False
        self.settle.clear()  # nothing typed is left to say
        self.contour_panel.from_example = example
        self._params_to_gui()
        self._show_new(held)
        return True

    def check_size(self, name: str, content: bytes) -> None:
        self.contour_panel.check_size(name, content)

    def top_view(self) -> None:
        """Look at the contour from above, the arm out of the way (after an upload)."""
        self.contour_panel.frame_contour(top=True)
        self.view_panel.arm_out_of_the_way()

    def apply_speed(self, v_m_s: float | None) -> None:
        """Put a process speed (None: no cap) into its inputs and apply it."""
        panel = self.params_panel
        self.settle.cancel("speed_cap_m_s", "speed_cap_m_s:none")
        with self.sync():
            panel.handle("speed_cap_m_s:none").value = v_m_s is None
            if v_m_s is not None:
                panel.handle("speed_cap_m_s").value = v_m_s
        self.on_params()

    def wait_result(self, timeout_s: float) -> JobResult[Outcome] | None:
        """The newest job's result once the worker is idle (None: still busy after the wait)."""
        return self.worker.wait(timeout=timeout_s)

    def shown_result(self) -> PipelineResult | None:
        """The one-contour run on screen (None: none, or a job is shown)."""
        return None if self._shown is None else self._shown.res

    def shown(self) -> Result | None:
        """The result on screen, a run's or a job's (None before the first)."""
        return None if self._shown is None else self._shown.result

    @property
    def _shown(self) -> Outcome | None:
        """The outcome on screen (None before the first)."""
        return self.display.shown

    def shown_job(self) -> PlannedJob | None:
        """The job result on screen (None: a one-contour design is shown)."""
        return None if self._shown is None else self._shown.job

    # =========================================================================================
    # typed inputs of the design (placement and parameters): the value in force
    # =========================================================================================
    def _in_force(self, key: str) -> Any:
        """What input ``key`` shows for the design in force."""
        if key in self.params_panel.inputs:
            return self.params_panel.in_force(key, self.state.params)
        if key in PLACEMENT_FIELDS:
            return self.contour_panel.placement_in_force(key)
        return self._handle(key).value

    def _handle(self, key: str) -> Any:
        """The input behind a settle key: a parameter's, a placement's or the knot's s."""
        if key in self.params_panel.inputs:
            return self.params_panel.handle(key)
        if key in PLACEMENT_FIELDS:
            return getattr(self.contour_panel, key)
        return getattr(self.knots_panel, key)

    def input_value(self, key: str, typing: str | None = None) -> Any:
        """The value of input ``key`` to use: what it shows, or the value in force while a refused
        value waits there for its pause (``typing``: the input being typed, taken as shown)."""
        if key != typing and self.settle.waiting([key]):
            return self._in_force(key)
        return self._handle(key).value

    def restore_input(self, key: str) -> None:
        with self.sync():
            self._handle(key).value = self._in_force(key)

    def on_params(self, _e: Any = None, *, typing: str | None = None) -> None:
        panel = self.params_panel
        params = panel.params(self.state.params, lambda k: self.input_value(k, typing))
        if params == self.state.params:
            return  # (e.g. typed back to the value in force)
        robot = params.robot(self.robot)  # raises DesignError naming a bad value
        method_changed = params.uses_knots != self.state.params.uses_knots
        self.update(lambda st: st.replace(params=params))
        with self.sync():
            panel.set_disabled(params)
        self.pacer.submit("field", lambda: self.scene.set_field(robot))
        if method_changed:
            self.knots_panel.result_knots = None
            self.knots_panel.rebuild()

    def _params_to_gui(self) -> None:
        """Show the parameters in force (the state's) in every parameter input."""
        self.settle.cancel(*self.params_panel.input_keys)
        for key in self.params_panel.input_keys:
            self.restore_input(key)
        with self.sync():
            self.params_panel.set_disabled(self.state.params)

    # =========================================================================================
    # worker side
    # =========================================================================================
    def _sent(self) -> bool:
        """True once every message queued for this tab has been taken for sending (viser
        internals, read defensively: without them the pacer falls back to its timeout)."""
        try:
            buf = self.client._websock_connection._state.message_buffer
            return buf.generator_cursors.get(self.client.client_id, -1) >= buf.message_counter - 1
        except (AttributeError, TypeError):
            return False

    def _compute(self, req: Request, progress) -> Outcome:
        # as mmlib run plans one contour, and mmlib job a drawing of several
        res = plan(req.state, req.robot, baseline=req.baseline, progress=progress)
        return Outcome(res, req.state_gen, req.state)

    def close(self) -> None:
        """Stop and join every thread this tab started (a running computation is abandoned at
        its next progress call)."""
        self.begin_close()
        self.settle.close(timeout=JOIN_S)
        for name in PANELS:
            p = getattr(self, name, None)
            if p is not None:
                p.close()
        self.worker.close(timeout=JOIN_S)
        self.saved.close(timeout=JOIN_S)
        self.pacer.close(timeout=JOIN_S)


__all__ = ["SAVED_KEY", "Action", "DesignerTab", "Outcome", "Request"]
