"""The Dual arm tab's "Stiffness limit of the sampled loop" folder: K_max(T), the stiffness limit
of the linearised sampled loop against the sample period, with and without friction, computed on
demand by its own worker (a few seconds, with progress), as a table here and as a chart with
this run's (T, K) as a dot in the Plots tab."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import viser

from mmlib.dualarm import DualArmParams, KmaxMap
from mmlib.dualarm.stability import K_SCAN_HI, K_SCAN_LO

from ..dualarm_state import run_stability_map
from ..plots import ERROR_SCALES
from ..worker import JobResult, Worker
from .base import status_html
from .dualarm_base import DualArm, DualArmPanel, series

MAP_COLORS = ("#1f77b4", "#ff7f0e", "#d62728")  # with friction, without, this run


class DualArmMapPanel(DualArmPanel):
    """The folder, the chart's folder (:meth:`build_chart`, inside the Plots tab's) and the
    map's worker; the map and the chart are written only on that worker's thread, the dot also
    with each new run (:meth:`show_result`)."""

    def __init__(self, tab: DualArm) -> None:
        super().__init__(tab)
        gui = tab.client.gui
        self.map_run = gui.add_button("Compute K_max(T)", icon=viser.Icon.PLAYER_PLAY)
        self.map_status = gui.add_html(map_html(0, "idle", "not computed yet"))
        self.map_progress = gui.add_progress_bar(0.0, animated=True, visible=False)
        self.map_table = gui.add_markdown("")
        self.p_map: Any | None = None
        self._map_shown: KmaxMap | None = None
        self.map_worker: Worker[DualArmParams, KmaxMap] = Worker(
            lambda p, progress: run_stability_map(p, progress),
            self._apply_map,
            on_progress=self._on_progress,
            name=f"da-map-{tab.client.client_id}",
        )
        self.map_run.on_click(tab.guard(lambda _e: self._run_map()))

    def build_chart(self) -> None:
        """The chart's folder, with a hint until the first map (built in the Plots tab)."""
        gui = self.tab.client.gui
        self.map_folder = gui.add_folder("Stiffness limit K_max(T)")  # one line in the panel
        with self.map_folder:
            self.map_hint = gui.add_markdown("press **Compute K_max(T)** in the Dual arm tab")

    def _run_map(self) -> None:
        gen = self.map_worker.submit(self.tab.inputs().to_params())
        self.map_progress.value = 0.0
        self.map_progress.visible = True
        self.map_status.content = map_html(gen, "running", "computing K_max(T) …")

    def _on_progress(self, gen: int, frac: float) -> None:
        v = float(np.clip(frac * 100.0, 0.0, 100.0))
        if abs(v - self.map_progress.value) >= 5.0 or v >= 100.0:
            self.map_progress.value = v

    def _apply_map(self, job: JobResult[KmaxMap]) -> None:
        if self.tab.closed:
            return
        self.map_progress.visible = False
        if not job.ok or job.value is None:
            self.map_status.content = map_html(job.generation, "error", job.error or "")
            self.tab.notify(
                "K_max(T) failed", f"{job.error} (the last map stays on screen)", error=True
            )
            return
        m = job.value
        self._map_shown = m
        with self.tab.client.atomic():
            self.map_table.content = map_markdown(m)
            self._chart(m)
            note = (f"{len(m.periods_s)} periods in {job.elapsed_ms / 1e3:.1f} s "
                    f"(joint rates: {m.velocity})")  # fmt: skip
            k5 = map_at(m, 0.005)
            self.map_status.content = map_html(job.generation, "done", note, kmax_5ms=k5)

    def _chart(self, m: KmaxMap) -> None:
        """The chart drawn (created with its first map: uPlot could not range a chart with no
        data), then drawn again should a run have ended meanwhile (its dot)."""
        shown = self.tab.shown
        data, title = map_chart(m, None if shown is None else shown.params)
        if self.p_map is not None:
            self.p_map.data, self.p_map.title = data, title
            return
        self.map_hint.remove()
        with self.map_folder:
            self.p_map = self.tab.client.gui.add_uplot(
                data=data,
                series=(
                    series("T (ms)", "black"),
                    series("K_max, friction (kN/m)", MAP_COLORS[0], width=2),
                    series("K_max, no friction (kN/m)", MAP_COLORS[1], dash=True),
                    series("this run's K (kN/m)", MAP_COLORS[2], points=True, width=0),
                ),
                title=title, scales=ERROR_SCALES, aspect=1.8,
            )  # fmt: skip
        if self.tab.shown is not shown:
            self._chart(m)

    def show_result(self, res: Any) -> None:
        """This run's (T, K) as the chart's dot (once there is a chart)."""
        m = self._map_shown
        if m is not None and self.p_map is not None:
            self.p_map.data, self.p_map.title = map_chart(m, res.result.params)

    def close(self) -> None:
        self.map_worker.close(timeout=5.0)


def map_chart(m: KmaxMap, params: DualArmParams | None) -> tuple[tuple, str]:
    """The K_max(T) chart's data and title: both curves and this run's (T, K) as a dot. Stable
    past the scan (inf) is drawn at the scan's top, so no curve is all NaN (uPlot could not
    range it)."""
    T = [] if params is None else [params.period_s]
    x = np.unique(np.concatenate([m.periods_s, T]))
    curves = []
    for v in (m.k_max_friction_N_m, m.k_max_frictionless_N_m):
        v = np.where(np.isinf(v), K_SCAN_HI, v)
        ok = np.isfinite(v) & (v > 0)  # 0: unstable at the scan's bottom, not drawable on log
        y = np.full(x.size, K_SCAN_LO)
        if ok.any():  # log-interpolated at this run's T, so the curve passes through it
            y = np.exp(np.interp(x, m.periods_s[ok], np.log(v[ok])))
        curves.append(y)
    dot = np.full(x.size, np.nan)
    if params is not None:
        dot[np.isclose(x, params.period_s)] = params.stiffness_N_m
    data = (1e3 * x, *(1e-3 * c for c in curves), 1e-3 * dot)  # ms, kN/m (short axis labels)
    title = (f"K_max(T) (kN/m), joint rates {m.velocity}: solid with friction, dashed without, "
             f"dot this run (stable past {K_SCAN_HI / 1e3:.0f} kN/m drawn at it)")  # fmt: skip
    return data, title


def map_at(m: KmaxMap, T: float) -> float | None:
    """K_max with friction at period ``T`` (s), None when ``T`` is not one of the map's."""
    i = np.flatnonzero(np.isclose(m.periods_s, T))
    return None if i.size == 0 else float(m.k_max_friction_N_m[i[0]])


def map_markdown(m: KmaxMap) -> str:
    """K_max(T) as a table (inf: stable up to the scanned 1e6 N/m)."""

    def k(v: float) -> str:
        return "> 1e6" if math.isinf(v) else ("—" if math.isnan(v) else f"{v:.3g}")

    rows = [
        f"| {1e3 * T:g} | {k(a)} | {k(b)} |"
        for T, a, b in zip(m.periods_s, m.k_max_friction_N_m, m.k_max_frictionless_N_m, strict=True)
    ]
    return (
        f"**K_max(T) (N/m) of the linearised sampled loop, joint rates: {m.velocity}**\n\n"
        "| T (ms) | with friction | without |\n|---|---|---|\n" + "\n".join(rows)
    )


def map_html(gen: int, state: str, note: str, kmax_5ms: float | None = None) -> str:
    """The map's status line (#da-map-status)."""
    k = "" if kmax_5ms is None else f"{kmax_5ms:.6g}"
    data = {"gen": gen, "state": state, "kmax-five-ms": k}
    return status_html("da-map-status", data, f"K_max(T): {note}")
