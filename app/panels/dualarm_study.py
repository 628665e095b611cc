"""The Dual arm tab's "Fig. 4 study" folder: coupled against master-slave control over a grid of
masses and stiffnesses, run on demand by its own worker on a process pool (tens of seconds, with
progress; Cancel or a new Run supersedes it), as a table here and as the paper's charts in the
Plots tab."""

from __future__ import annotations

import numpy as np
import viser

from mmlib.dualarm import DualArmParams, StudyResult

from ..dualarm_state import DEFAULT_GRID, GRIDS, StudyRequest, grid_values, run_study
from ..plots import X_LINEAR
from ..worker import JobResult, Worker
from .base import status_html
from .dualarm_base import K_COLORS, DualArm, DualArmPanel, series

# the default grid's masses and stiffnesses: what the charts are labelled with before a study
DEFAULT_MS, DEFAULT_KS = (np.asarray(v) for v in grid_values(DEFAULT_GRID, DualArmParams()))


class DualArmStudyPanel(DualArmPanel):
    """The folder, the charts' folder (:meth:`build_charts`, inside the Plots tab's) and the
    study's worker, whose thread alone shows a study."""

    def __init__(self, tab: DualArm) -> None:
        super().__init__(tab)
        gui = tab.client.gui
        self.grid = gui.add_dropdown("Grid", tuple(GRIDS), initial_value=DEFAULT_GRID)
        self.study_run = gui.add_button("Run Fig. 4 study", icon=viser.Icon.PLAYER_PLAY)
        self.study_cancel = gui.add_button("Cancel study", icon=viser.Icon.PLAYER_STOP)
        self.study_status = gui.add_html(study_html(0, "idle", "not run yet"))
        self.study_progress = gui.add_progress_bar(0.0, animated=True, visible=False)
        self.study_table = gui.add_markdown("")
        self.p_fig4: list[viser.GuiUplotHandle] = []
        self._study_shown: StudyResult | None = None
        self._study_req: StudyRequest | None = None
        self.study_worker: Worker[StudyRequest | None, StudyResult | None] = Worker(
            lambda req, progress: None if req is None else run_study(req, progress),
            self._apply_study,
            on_progress=self._on_progress,
            name=f"da-study-{tab.client.client_id}",
        )
        self.study_run.on_click(tab.guard(lambda _e: self._run_study()))
        self.study_cancel.on_click(tab.guard(lambda _e: self._cancel_study()))

    def build_charts(self) -> None:
        """The charts' folder, its charts waiting for a study (built in the Plots tab)."""
        self.fig4_folder = self.tab.client.gui.add_folder("Fig. 4 study (coupled vs master-slave)")
        self._make_study_plots(None)

    def _run_study(self) -> None:
        base = self.tab.inputs().to_params()
        masses, ks = grid_values(self.grid.value, base)
        req = StudyRequest(base, masses, ks)
        self._study_req = req
        gen = self.study_worker.submit(req)
        n = 2 * len(masses) * len(ks)
        self.study_progress.value = 0.0
        self.study_progress.visible = True
        self.study_status.content = study_html(gen, "running", f"0 of {n} runs")

    def _cancel_study(self) -> None:
        if self.study_worker.busy:
            self.study_worker.submit(None)

    def _on_progress(self, gen: int, frac: float) -> None:
        req = self._study_req
        n = 0 if req is None else 2 * len(req.masses_kg) * len(req.stiffnesses_N_m)
        v = float(np.clip(frac * 100.0, 0.0, 100.0))
        if abs(v - self.study_progress.value) >= 1.0 or v >= 100.0:
            self.study_progress.value = v
            note = f"{round(frac * n)} of {n} runs"
            self.study_status.content = study_html(gen, "running", note)

    def _apply_study(self, job: JobResult[StudyResult | None]) -> None:
        if self.tab.closed:
            return
        self.study_progress.visible = False
        gen, st = job.generation, job.value
        if not job.ok:
            self.study_status.content = study_html(gen, "error", job.error or "")
            self.tab.notify(
                "Fig. 4 study failed", f"{job.error} (the last study stays on screen)", error=True
            )
            return
        if st is None:
            keep = "" if self._study_shown is None else " (the last study stays on screen)"
            self.study_status.content = study_html(gen, "cancelled", "cancelled" + keep)
            return
        with self.tab.client.atomic():
            self._make_study_plots(st)
            self.study_table.content = study_markdown(st)
            note = f"{st.stable.size} runs in {job.elapsed_ms / 1e3:.1f} s"
            self.study_status.content = study_html(gen, "done", note, n=st.stable.size)
        self._study_shown = st

    def _make_study_plots(self, st: StudyResult | None) -> None:
        """(Re)create the Fig. 4 charts in the paper's layout: 4(a) coupled and 4(b) master-slave,
        the error over time for several masses and stiffnesses (absolute error first, then the
        relative), and the ratio chart master-slave ÷ coupled against the mass."""
        for h in self.p_fig4:
            h.remove()
        wait = "" if st is not None else " — press Run Fig. 4 study"
        handles = []
        with self.fig4_folder:
            for what, name in (("abs_err_t_mm", "absolute"), ("rel_err_t_mm", "relative")):
                for ci, (ctrl, fig) in enumerate((("coupled", "4(a)"), ("master-slave", "4(b)"))):
                    title = f"Fig. {fig} {ctrl}: {name} error (mm) over time{wait}"
                    handles.append(self._time_plot(st, what, ci, title))
            handles.append(self._ratio_plot(st, wait))
        self.p_fig4 = handles

    def _time_plot(self, st: StudyResult | None, what: str, ci: int, title: str):
        """One control's error ``what`` over time for the picked masses and stiffnesses."""
        picks = fig4_picks(st)
        ser = [series("t (s)", "black")]
        curves = []
        for n, (i, j) in enumerate(picks):
            m = (DEFAULT_MS if st is None else st.masses_kg)[i]
            k = (DEFAULT_KS if st is None else st.stiffnesses_N_m)[j]
            ser.append(series(f"{m:g} kg, K={k:.0e}", K_COLORS[n % len(K_COLORS)], dash=j > 0))
            if st is not None:
                y = getattr(st, what)[ci, i, j]
                curves.append(np.where(np.isfinite(y), y, 0.0))
        t = np.array([0.0, 2.0]) if st is None else st.t
        data = (t, *(curves or [np.zeros(2)] * len(picks)))
        return self.tab.client.gui.add_uplot(
            data=data, series=tuple(ser), scales=X_LINEAR, aspect=1.8, title=title
        )

    def _ratio_plot(self, st: StudyResult | None, wait: str):
        """master-slave ÷ coupled against the mass, one pair of curves per stiffness: the
        max absolute error (solid) and the RMS relative error after the start-up (dashed)."""
        ks = DEFAULT_KS if st is None else st.stiffnesses_N_m
        ser = [series("m (kg)", "black")]
        for key, dash in (("abs", False), ("tracking rel", True)):
            for j, k in enumerate(ks):
                color = K_COLORS[j % len(K_COLORS)]
                ser.append(series(f"{key} K={k:.0e}", color, dash=dash, points=True))
        if st is None:
            data = (np.array([0.0, 1.0]), *[np.zeros(2)] * (len(ser) - 1))
        else:
            ra, rt = st.ratio("max_abs_err_mm"), st.ratio("tracking_rms_rel_err_mm")
            data = (st.masses_kg, *(ra[:, j] for j in range(len(ks))),
                    *(rt[:, j] for j in range(len(ks))))  # fmt: skip
        return self.tab.client.gui.add_uplot(
            data=data, series=tuple(ser), scales=X_LINEAR, aspect=1.5,
            title="Fig. 4: master-slave ÷ coupled (> 1: coupled better) vs mass (kg)" + wait,
        )  # fmt: skip

    def close(self) -> None:
        self.study_worker.close(timeout=5.0)


def fig4_picks(st: StudyResult | None) -> list[tuple[int, int]]:
    """(mass, stiffness) indices drawn over time: lightest/middle/heaviest × softest/stiffest."""
    grid = (DEFAULT_MS, DEFAULT_KS) if st is None else (st.masses_kg, st.stiffnesses_N_m)
    nm, nk = len(grid[0]), len(grid[1])
    ms = sorted({0, nm // 2, nm - 1})
    ks = sorted({0, nk - 1})
    return [(i, j) for i in ms for j in ks]


def study_markdown(st: StudyResult) -> str:
    """Master-slave / coupled ratios per (mass, K): max relative, tracking-phase RMS relative
    (after the start-up transient) and max absolute error."""
    rr, rt = st.ratio("max_rel_err_mm"), st.ratio("tracking_rms_rel_err_mm")
    ra = st.ratio("max_abs_err_mm")
    head = "| m (kg) \\ K (N/m) | " + " | ".join(f"{k:.0e}" for k in st.stiffnesses_N_m) + " |"
    sep = "|---" * (len(st.stiffnesses_N_m) + 1) + "|"
    body = [
        f"| {m:g} | "
        + " | ".join(
            f"{rr[i, j]:.2f} / {rt[i, j]:.2f} / {ra[i, j]:.1f}" for j in range(rr.shape[1])
        )
        + " |"
        for i, m in enumerate(st.masses_kg)
    ]
    n_unstable = int(np.sum(~st.stable))
    return (
        "**master-slave ÷ coupled** (> 1: coupled better): max relative / tracking RMS relative "
        "(after the start-up transient) / max absolute error; "
        f"{st.stable.size - n_unstable} of {st.stable.size} runs stable\n\n"
        + "\n".join([head, sep, *body])
    )


def study_html(gen: int, state: str, note: str, n: int | None = None) -> str:
    """The study's status line (#da-study-status)."""
    data = {"gen": gen, "state": state, "n": n}
    return status_html("da-study-status", data, f"Study: {note}")
