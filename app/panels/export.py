"""The Export panel: the shown result's trajectory and simulation as CSV, and the design saved to
or loaded from a design file (``mmlib run --design`` runs it)."""

from __future__ import annotations

import importlib.util
import re
import tempfile
from pathlib import Path
from typing import Any

import viser

from mmlib.analysis.exports import columns, exports, sim_columns
from mmlib.design import DesignError
from mmlib.io import design_file
from mmlib.io.export import simulation_csv, trajectory_csv
from mmlib.io.mcap_export import McapInput, write_mcap
from mmlib.io.xy2_file import to_bytes
from mmlib.result import PLANNED

from .base import Panel, Tab
from .job import plural

EXPORT_WAIT_S = 60.0
RESULT_STATUSES = PLANNED  # results that carry a simulation to show


def download_stem(state: Any) -> str:
    """What a download is named after: the drawing's (or contour file's) name without its
    extension ("star.svg" → "star"), in characters every file system takes."""
    src = state.source
    name = Path(src.filename or state.contour.name or "design").stem
    if src.kind == "drawn":
        name = "drawn"
    name = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._")
    return name or "design"


class ExportPanel(Panel):
    """The "Export" folder. The tab gives the newest finished job (``tab.wait_result``), the
    result on screen (``tab.shown_result``) and takes a loaded design (``tab.design_loaded``)."""

    def __init__(self, tab: Tab) -> None:
        super().__init__(tab)
        gui = tab.client.gui
        self.export_traj = gui.add_button("Export trajectory CSV", icon=viser.Icon.DOWNLOAD)
        self.export_sim = gui.add_button("Export simulation CSV", icon=viser.Icon.DOWNLOAD)
        self.elbow = gui.add_checkbox(
            "Elbow joint angle columns",
            False,
            hint="append q_elbow_rad = θM2 − θM1 (and its rate): theta_M2_rad is the forearm's "
            "absolute angle, not the elbow joint angle a controller reads (mmlib run "
            "--elbow-columns)",
        )
        self.export_mcap = gui.add_button(
            "Export MCAP (ROS 2)",
            icon=viser.Icon.DOWNLOAD,
            hint="the controller-rate JointTrajectory (Controller exports' period and "
            "interpolation), the simulated joint states, spot, target, error and galvo commands: "
            "Foxglove opens it (mmlib run --mcap)",
        )
        self.export_xy2 = gui.add_button(
            "Export scan head stream",
            icon=viser.Icon.DOWNLOAD,
            hint="the mirrors' position codes every 10 µs (Controller exports' protocol), the "
            "laser gate advanced by the laser's delays and the power (mmlib run --xy2)",
        )
        self.save = gui.add_button("Save design", icon=viser.Icon.DEVICE_FLOPPY)
        self.load = gui.add_upload_button(
            "Load design", icon=viser.Icon.FOLDER_OPEN, mime_type="application/json"
        )
        self.new = gui.add_button(
            "New design",
            icon=viser.Icon.FILE,
            hint="start over from the reference contour and the default parameters (the design "
            "this browser keeps across reloads is replaced)",
        )
        self.new.on_click(tab.guard(lambda _e: tab.new_design()))
        self.export_traj.on_click(tab.guard(lambda _e: self.export("trajectory")))
        self.export_sim.on_click(tab.guard(lambda _e: self.export("simulation")))
        self.export_mcap.on_click(tab.guard(lambda _e: self.export_controller("mcap")))
        self.export_xy2.on_click(tab.guard(lambda _e: self.export_controller("xy2")))
        self.save.on_click(tab.guard(self._on_save))
        self.load.on_upload(tab.guard(self._on_load))

    def export(self, what: str) -> None:
        """The shown result's CSV: a one-contour design's, or a job's (the columns mmlib job
        writes: s_m along the contour or transition worked, the laser columns)."""
        tab = self.tab
        r = tab.wait_result(EXPORT_WAIT_S)
        res = tab.shown()
        traj = None if res is None else res.export_traj()
        if res is None or traj is None or res.sim is None:
            raise DesignError("no planned trajectory to export yet")
        if r is None or not r.ok or r.value is None or r.value.status not in RESULT_STATUSES:
            tab.notify(
                "Exporting the last good result",
                "the newest change has no result; the export is the design shown.",
            )
        elbow = bool(self.elbow.value)
        if what == "trajectory":
            text = trajectory_csv(traj, elbow=elbow)
        else:
            text = simulation_csv(res.sim, elbow=elbow)
        name = f"{download_stem(tab.state)}_{what}.csv"  # e.g. star_trajectory.csv
        tab.client.send_file_download(name, text.encode(), save_immediately=True)

    def _shown(self) -> tuple[Any, Any, dict[int, float]]:
        """The shown result's trajectory (a job's as its CSV has it), simulation and each
        contour's drawn length."""
        tab = self.tab
        tab.wait_result(EXPORT_WAIT_S)
        res = tab.shown()
        traj = None if res is None else res.export_traj()
        if res is None or traj is None or res.sim is None:
            raise DesignError("no planned trajectory to export yet")
        jr = tab.shown_job()
        if jr is not None:
            return traj, res.sim, {i: c.length for i, c in enumerate(jr.contours)}
        return traj, res.sim, {0: tab.state.contour.length}

    def export_controller(self, what: str) -> None:
        """The MCAP file or the scan head's stream of the shown result, with the design's
        controller exports parameters; the notification says what simulating them shows."""
        tab = self.tab
        if what == "mcap" and importlib.util.find_spec("rosbags") is None:
            raise DesignError(
                "Export MCAP needs the rosbags library: pip install 'mmdesigner[ros]'"
            )
        traj, sim, lengths = self._shown()
        params = tab.state.params
        ex = exports(columns(traj), sim_columns(sim), params, tab.robot, lengths)
        s = ex.summary
        stem = download_stem(tab.state)  # named after the drawing, as the CSVs are
        if what == "xy2":
            data, name = to_bytes(ex.stream), f"{stem}_stream_{params.xy2_protocol.value}.xy2"
            said = (f"{s['xy2_bits']}-bit codes every 10 µs; quantisation "
                    f"{s['xy2_quantization_mm'] * 1e3:.3f} µm; every contour marked within "
                    f"{s['marked_max_length_error_pct']:.3f} % of its length")  # fmt: skip
        else:
            with tempfile.TemporaryDirectory() as d:
                path = Path(d) / "job.mcap"
                write_mcap(path, McapInput(
                    ex.joints, tab.robot.controller.joint_names, traj.theta, traj.omega,
                    columns(traj)["power_rel"] * (traj.laser_on > 0.5), sim.t, sim.theta,
                    sim.spot, sim.target, sim.err, sim.theta_m_deg, sim.u_m))  # fmt: skip
                data, name = path.read_bytes(), f"{stem}_trajectory.mcap"
            said = (f"{s['controller_points']} points every {s['controller_period_ms']:g} ms; "
                    f"{s['interpolation']} interpolation adds "
                    f"{s['controller_added_error_mm'] * 1e3:.3f} µm to the spot")  # fmt: skip
        tab.client.send_file_download(name, data, save_immediately=True)
        tab.notify(f"Exported {name}", said)

    def _on_save(self, _e: Any) -> None:
        tab = self.tab
        tab.wait_result(EXPORT_WAIT_S)  # knots auto-placed by a running job land first
        tab.client.send_file_download(
            f"{download_stem(tab.state)}_design.json",
            design_file.to_json(tab.state).encode(),
            save_immediately=True,
        )

    def _on_load(self, _e: Any) -> None:
        tab = self.tab
        f = self.load.value
        tab.check_size(f.name, f.content)
        try:
            st = design_file.from_json(f.content, tab.robot)
        except design_file.DesignFileError as e:
            raise design_file.DesignFileError(f"{f.name}: {e}") from None
        tab.design_loaded(st)
        if st.is_job:
            said = (f"a job of {plural(len(st.contours), 'contour')}, order {st.order}, entries "
                    f"{st.entries}")  # fmt: skip
        else:
            said = f"{st.contour.name}: {len(st.knots_s or ())} knots"
        tab.notify(f"Loaded {f.name}", said)
