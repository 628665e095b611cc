"""The exports a controller takes, checked by simulating what the controller does with them:
the joint trajectory's interpolation against scipy's splines, the MCAP file read back by the
MCAP project's own reader, the scan head's stream re-simulated from its bits, the laser gate
against the laser's delays."""

from __future__ import annotations

import argparse
import json
import re
import warnings
from functools import cache

import numpy as np
import pytest
from scipy.interpolate import BPoly, CubicHermiteSpline

from mmlib.analysis.exports import columns, exports, marked_by, sim_columns, stream_of
from mmlib.analysis.job import plan_job
from mmlib.cli.exports import write_exports
from mmlib.cli.main import main
from mmlib.design import Design, Params
from mmlib.io.atomic import write_atomic
from mmlib.io.contour_io import read_contour
from mmlib.io.job_io import read_job
from mmlib.io.robot_file import load_robot
from mmlib.io.xy2_file import as_stream, read_stream
from mmlib.model.kinematics import spot
from mmlib.pipeline import run
from mmlib.resources import DEFAULT_ROBOT_FILE
from mmlib.stages.joint_traj import Interpolation, JointTrajectory, interpolate, joint_trajectory
from mmlib.stages.scan_stream import decode, encode, stream_spot

from .conftest import REF_CONTOUR

ASSETS = REF_CONTOUR.parent


@cache
def _ref():
    robot = load_robot()
    c = read_contour(REF_CONTOUR, robot=robot).contour
    return run(Design(c, Params.defaults(robot)), robot), c, robot


@cache
def _job(name: str = "plate.dxf"):
    robot = load_robot()
    cs = read_job(ASSETS / name, robot=robot)
    res = plan_job(list(cs), Params.defaults(robot), robot)
    assert res.status == "ok", res.message
    return res, robot


def _lengths(res) -> dict[int, float]:
    return {i: c.length for i, c in enumerate(res.contours)}


# --- the interpolation the controller uses -----------------------------------------------------
def test_interpolations_are_scipys_splines():
    rng = np.random.default_rng(3)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.5e-3, 2e-3, 12)])
    q, qd, qdd = (rng.normal(size=(len(t), 2)) * k for k in (1.0, 50.0, 5e3))
    jt = JointTrajectory(t, q, qd, qdd)
    x = np.linspace(t[0], t[-1], 997)
    lin = interpolate(jt, x, "linear")
    cub = interpolate(jt, x, "cubic")
    qui = interpolate(jt, x, "quintic")
    for j in (0, 1):
        np.testing.assert_allclose(lin[:, j], np.interp(x, t, q[:, j]), atol=1e-12)
        np.testing.assert_allclose(
            cub[:, j], CubicHermiteSpline(t, q[:, j], qd[:, j])(x), atol=1e-9
        )
        ref = BPoly.from_derivatives(t, np.column_stack([q[:, j], qd[:, j], qdd[:, j]]))
        np.testing.assert_allclose(qui[:, j], ref(x), atol=1e-9)


def test_points_are_the_plans_states_in_joint_angles():
    res, _, _ = _ref()
    tr = res.traj
    jt = joint_trajectory(tr.t, tr.theta, tr.omega, tr.alpha, 4e-3)
    assert np.all(np.diff(jt.t[:-1]) == pytest.approx(4e-3))
    assert jt.t[-1] == tr.t[-1]  # the plan's last state closes it
    r = jt.rows
    np.testing.assert_array_equal(jt.q[:, 0], tr.theta[r, 0])
    np.testing.assert_allclose(jt.q[:, 1], tr.theta[r, 1] - tr.theta[r, 0], atol=1e-15)
    np.testing.assert_allclose(jt.qd[:, 1], tr.omega[r, 1] - tr.omega[r, 0], atol=1e-15)
    np.testing.assert_allclose(jt.qdd[:, 1], tr.alpha[r, 1] - tr.alpha[r, 0], atol=1e-12)
    # every interpolation passes through the points
    for how in Interpolation:
        np.testing.assert_allclose(interpolate(jt, jt.t, how), jt.q, atol=1e-12)


def test_added_error_at_1ms_quintic_is_under_a_micron():
    res, c, robot = _ref()
    ex = exports(columns(res.traj), sim_columns(res.sim), Params.defaults(robot), robot,
                 {0: c.length})  # fmt: skip
    s = ex.summary
    assert s["interpolation"] == "quintic" and s["controller_period_ms"] == 1.0
    assert s["controller_added_error_mm"] <= 1e-3
    by = s["controller_added_error_by_interpolation_mm"]
    assert by["linear"] > by["cubic"] > 0 and by["linear"] > 5 * by["quintic"]
    slow = exports(columns(res.traj), sim_columns(res.sim),
                   Params.defaults(robot, controller_period_s=4e-3), robot, {0: c.length})  # fmt: skip
    assert slow.summary["controller_added_error_by_interpolation_mm"]["linear"] > 10 * by["linear"]


# --- bad input -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "flags, words",
    [
        (["--controller-period-ms", "0"], "controller period"),
        (["--controller-period-ms", "-1"], "controller period"),
        (["--controller-period-ms", "0.05"], "whole multiple"),
        (["--controller-period-ms", "0.25"], "whole multiple"),
        (["--interpolation", "spline"], "interpolation"),
        (["--xy2-protocol", "xy3"], "xy2-protocol"),
        (["--laser-on-delay-us", "-5"], "laser on delay"),
    ],
)
def test_bad_export_flags_exit_2_one_line(flags, words, tmp_path, capsys):
    out = tmp_path / "x.mcap"
    assert main(["run", str(REF_CONTOUR), "--quiet", "--mcap", str(out), *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err
    assert not out.exists()


@pytest.mark.parametrize("flag", ["--mcap", "--xy2", "--summary"])
def test_unwritable_export_path_exit_2_nothing_written(flag, tmp_path, capsys):
    bad = tmp_path / "missing" / "f.out"
    assert main(["run", str(REF_CONTOUR), "--quiet", flag, str(bad)]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not bad.parent.exists()


def test_a_failed_write_leaves_nothing(tmp_path):
    target = tmp_path / "f.bin"

    def fill(tmp):
        tmp.write_bytes(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError):
        write_atomic(target, fill)
    assert list(tmp_path.iterdir()) == []
    write_atomic(target, lambda tmp: tmp.write_bytes(b"whole") and None)
    assert target.read_bytes() == b"whole" and len(list(tmp_path.iterdir())) == 1


# --- MCAP ----------------------------------------------------------------------------------------
def _read_mcap(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the reader gives no warning
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            kinds = {ch.topic: reader.get_summary().schemas[ch.schema_id].name
                     for ch in reader.get_summary().channels.values()}  # fmt: skip
            for _s, ch, msg, dec in reader.iter_decoded_messages():
                out.setdefault(ch.topic, []).append((msg.log_time, dec))
    return out, kinds


def test_job_mcap_read_back_equals_the_plan(tmp_path):
    pytest.importorskip("rosbags")
    res, robot = _job()
    path = tmp_path / "job.mcap"
    args = argparse.Namespace(mcap=str(path), xy2=None)
    tr = res.export_traj()
    write_exports(args, tr, res.sim, Params.defaults(robot), robot, _lengths(res))
    got, kinds = _read_mcap(path)
    assert kinds["/joint_trajectory"] == "trajectory_msgs/msg/JointTrajectory"
    assert kinds["/joint_states"] == "sensor_msgs/msg/JointState"
    (_, jt), = got["/joint_trajectory"]  # fmt: skip
    assert list(jt.joint_names) == list(robot.controller.joint_names)
    plan = columns(tr)
    t = plan["t_s"]
    assert len(jt.points) == len(np.arange(0, len(t), 10)) + (1 if (len(t) - 1) % 10 else 0)
    for p in jt.points:
        when = p.time_from_start.sec + p.time_from_start.nanosec * 1e-9
        k = int(np.argmin(np.abs(t - when)))
        assert abs(t[k] - when) < 1e-9
        th1, th2 = plan["theta_M1_rad"][k], plan["theta_M2_rad"][k]
        w1, w2 = plan["omega_M1_rad_s"][k], plan["omega_M2_rad_s"][k]
        a1, a2 = plan["alpha_M1_rad_s2"][k], plan["alpha_M2_rad_s2"][k]
        np.testing.assert_allclose(p.positions, [th1, th2 - th1], rtol=0, atol=1e-9)
        np.testing.assert_allclose(p.velocities, [w1, w2 - w1], rtol=0, atol=1e-9)
        np.testing.assert_allclose(p.accelerations, [a1, a2 - a1], rtol=0, atol=1e-9)
    # the simulated states: the spot and its error as the simulation has them
    sim = res.sim
    for log_ns, msg in got["/spot"][::97]:
        k = int(np.argmin(np.abs(sim.t - log_ns * 1e-9)))
        assert (msg.point.x, msg.point.y) == pytest.approx(tuple(sim.spot[k]), abs=1e-12)
    assert len(got["/spot_error"]) == len(got["/joint_states"]) == len(got["/galvo"]) > 100
    js = got["/joint_states"][50][1]
    assert list(js.name) == list(robot.controller.joint_names)


def test_mcap_joint_names_come_from_the_robot_file(tmp_path):
    pytest.importorskip("rosbags")
    text = DEFAULT_ROBOT_FILE.read_text().replace(
        '["shoulder", "elbow"]', '["j1_base", "j2_elbow"]'
    )
    robot_file = tmp_path / "robot.toml"
    robot_file.write_text(text)
    path = tmp_path / "r.mcap"
    argv = ["run", str(REF_CONTOUR), "--quiet", "--robot", str(robot_file), "--mcap", str(path)]
    assert main([*argv, "--controller-period-ms", "4"]) == 0
    got, _ = _read_mcap(path)
    (_, jt), = got["/joint_trajectory"]  # fmt: skip
    assert list(jt.joint_names) == ["j1_base", "j2_elbow"]
    dt = np.diff([p.time_from_start.nanosec * 1e-9 + p.time_from_start.sec for p in jt.points])
    assert np.allclose(dt[:-1], 4e-3)


# --- the scan head's stream ----------------------------------------------------------------------
def test_codes_round_and_clip():
    th = np.array([-10.0, -5.0, 0.0, 5.0, 10.0, 11.0])
    c = encode(th, 16, 10.0)
    assert list(c) == [0, 16384, 32768, 49152, 65535, 65535]
    lsb = 10.0 / 2**15
    x = np.linspace(-9.9, 9.9, 1001)
    assert np.max(np.abs(decode(encode(x, 16, 10.0), 16, 10.0) - x)) <= lsb / 2 + 1e-12


@pytest.mark.parametrize("protocol, bits", [("xy2-100", 16), ("sl2-100", 20)])
def test_stream_file_resimulated_from_its_bits(protocol, bits, tmp_path):
    res, robot = _job()
    path, summ = tmp_path / "s.xy2", tmp_path / "s.json"
    argv = ["job", str(ASSETS / "plate.dxf"), "--quiet", "--xy2", str(path), "--summary", str(summ)]
    assert main([*argv, "--xy2-protocol", protocol]) == 0
    s = json.loads(summ.read_text())
    f = read_stream(path.read_bytes())
    assert f.header["bits"] == bits == s["xy2_bits"] and f.header["tick_s"] == 1e-5
    st = as_stream(f)
    assert st.code.max() < 2**bits
    plan = columns(res.export_traj())
    theta = np.column_stack([plan["theta_M1_rad"], plan["theta_M2_rad"]])
    got, rows = stream_spot(st, plan["t_s"], theta, robot)
    assert len(rows) == len(plan["t_s"])  # every plan sample lies on the head's clock
    planned = np.column_stack([plan["x_spot_m"], plan["y_spot_m"]])
    dev = np.hypot(*(got - planned[rows]).T).max()
    exact = spot(theta, np.column_stack([plan["theta_m1_deg"], plan["theta_m2_deg"]]),
                 robot.macro, robot.micro)  # fmt: skip
    assert np.hypot(*(exact - planned).T).max() < 1e-9  # the plan's mirrors put it there
    assert dev * 1e3 <= s["xy2_quantization_mm"] * (1 + 1e-6)
    assert dev * 1e3 > 0.2 * s["xy2_quantization_mm"]  # the bound is tight, not vacuous
    if bits == 20:
        assert s["xy2_quantization_mm"] <= 1e-3


# --- laser timing --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["plate.dxf", "star.svg"])
def test_every_contour_marked_whole_with_the_delays(name):
    res, robot = _job(name)
    p = Params.defaults(robot, laser_on_delay_s=100e-6, laser_off_delay_s=200e-6)
    plan, sim = columns(res.export_traj()), sim_columns(res.sim)
    ex = exports(plan, sim, p, robot, _lengths(res))
    assert len(ex.marked) >= 1
    assert {c for m in ex.marked for c in m.contours} == set(res.summary["order"])
    for m in ex.marked:
        assert abs(m.length_error) < 1e-3, m
        assert m.start_gap_m < 2e-5 and m.end_gap_m < 2e-5, m
    # the same laser on the gate as planned: a missing start and a burnt tail
    late = marked_by(stream_of(plan, p, robot, delays=False), plan, sim, _lengths(res))
    v = res.summary["v_const_m_s"]
    assert min(m.start_gap_m for m in late) > 0.7 * v * 100e-6
    assert min(m.end_gap_m for m in late) > 0.7 * v * 200e-6


def test_gate_advanced_by_the_delays():
    res, robot = _job()
    p = Params.defaults(robot, laser_on_delay_s=100e-6, laser_off_delay_s=200e-6)
    plan = columns(res.export_traj())
    st = stream_of(plan, p, robot)
    plain = stream_of(plan, p.replace(laser_on_delay_s=0.0, laser_off_delay_s=0.0), robot)
    rise = st.t[np.flatnonzero(np.diff(st.gate.astype(int)) == 1) + 1]
    rise0 = plain.t[np.flatnonzero(np.diff(plain.gate.astype(int)) == 1) + 1]
    np.testing.assert_allclose(rise0 - rise, 100e-6, atol=1.5e-5)
    assert st.t[0] < 0 <= plain.t[0]  # the first gate rises before the motion starts


def test_delays_default_from_the_robot_file():
    robot = load_robot()
    p = Params.defaults(robot)
    assert p.laser_on_delay_s == robot.controller.laser_on_delay_s == 100e-6
    assert p.laser_off_delay_s == robot.controller.laser_off_delay_s == 200e-6


# --- the designer's Export panel -----------------------------------------------------------------
class _Client:
    def __init__(self):
        self.files: dict[str, bytes] = {}

    def send_file_download(self, name, data, save_immediately=True):
        self.files[name] = data


class _Tab:
    def __init__(self, res, design, robot):
        self.client, self.robot, self.state, self._res = _Client(), robot, design, res
        self.notes: list[tuple[str, str]] = []

    def wait_result(self, _timeout):
        return None

    def shown_job(self):
        return None

    def shown_result(self):
        return self._res

    def shown(self):
        return self._res

    def notify(self, title, body, *, error=False, about=None):
        self.notes.append((title, body))


def test_export_panel_buttons_write_what_the_cli_writes(tmp_path):
    pytest.importorskip("rosbags")
    from mmdesigner.panels.export import ExportPanel, download_stem

    res, c, robot = _ref()
    design = Design(c, Params.defaults(robot, xy2_protocol="sl2-100"))
    panel = ExportPanel.__new__(ExportPanel)  # its widgets are the browser tests' business
    panel.tab = _Tab(res, design, robot)
    panel.export_controller("xy2")
    panel.export_controller("mcap")
    files = panel.tab.client.files
    stem = download_stem(design)  # named after the drawing, as the CSVs are
    f = read_stream(files[f"{stem}_stream_sl2-100.xy2"])
    assert f.header["bits"] == 20 and f.header["protocol"] == "sl2-100"
    (tmp_path / "t.mcap").write_bytes(files[f"{stem}_trajectory.mcap"])
    got, _ = _read_mcap(tmp_path / "t.mcap")
    (_, jt), = got["/joint_trajectory"]  # fmt: skip
    assert len(jt.points) == len(joint_trajectory(res.traj.t, res.traj.theta, res.traj.omega,
                                                  res.traj.alpha, 1e-3).t)  # fmt: skip
    assert "interpolation adds" in panel.tab.notes[-1][1]


def test_job_exports_flags_and_bad_input(tmp_path, capsys):
    drawing = str(ASSETS / "bracket.svg")
    xy2, summ = tmp_path / "b.xy2", tmp_path / "b.json"
    argv = ["job", drawing, "--xy2", str(xy2), "--summary", str(summ)]
    assert main([*argv, "--controller-period-ms", "4", "--interpolation", "cubic"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"controller: \d+ points every 4 ms, cubic interpolation adds", out)
    s = json.loads(summ.read_text())
    assert s["interpolation"] == "cubic" and s["controller_period_ms"] == 4.0
    assert (
        s["controller_added_error_mm"] == s["controller_added_error_by_interpolation_mm"]["cubic"]
    )
    assert s["marked_max_length_error_pct"] < 0.1 and xy2.stat().st_size > 100_000
    before = xy2.read_bytes()
    for bad in (["--controller-period-ms", "0.15"], ["--interpolation", "akima"],
                ["--mcap", str(tmp_path / "no" / "x.mcap")]):  # fmt: skip
        assert main([*argv, *bad]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
        assert xy2.read_bytes() == before  # the earlier file is left whole


def test_jerk_limited_plans_make_4ms_quintic_usable():
    """With the robot file's jerk limits the planned accelerations are continuous, so the
    quintic follows them at 4 ms; without, it follows their jumps and is worse than at 1 ms by
    far more than the period's square."""
    res, c, robot = _ref()
    p4 = Params.defaults(robot, controller_period_s=4e-3)
    assert p4.jerk_limit_rad_s3 is not None
    s = exports(columns(res.traj), sim_columns(res.sim), p4, robot, {0: c.length}).summary
    assert s["controller_added_error_mm"] <= 1e-3
    free = Params.defaults(robot, jerk_limit_rad_s3=None, torque_rate_limit_Nm_s=None)
    r2 = run(Design(c, free), robot)
    s2 = exports(columns(r2.traj), sim_columns(r2.sim), free.replace(controller_period_s=4e-3),
                 robot, {0: c.length}).summary  # fmt: skip
    assert s2["controller_added_error_mm"] > 10 * s["controller_added_error_mm"]
