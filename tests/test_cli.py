"""`mmlib run` end to end: files written, read back column by column; bad input gives exit 2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from mmlib.cli.main import main
from mmlib.io.export import SIMULATION_COLUMNS, TRAJECTORY_COLUMNS, read_csv_table
from mmlib.io.robot_file import load_robot
from mmlib.model.kinematics import fk, galvo_fk, rot

from .conftest import REF_CONTOUR


def run_cli(args, capsys):
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    args = [
        "run",
        REF_CONTOUR,
        "--out",
        d / "traj.csv",
        "--sim-out",
        d / "sim.csv",
        "--summary",
        d / "summary.json",
    ]
    assert main([str(a) for a in args]) == 0
    return d


def test_trajectory_csv_columns_and_values(outputs):
    text = (outputs / "traj.csv").read_text()
    header = text.splitlines()[0].split(",")
    assert tuple(header) == TRAJECTORY_COLUMNS
    c = read_csv_table(text)
    robot = load_robot()
    mp, up = robot.macro, robot.micro
    np.testing.assert_allclose(np.diff(c["t_s"]), up.period_s, rtol=1e-6)
    th = np.column_stack([c["theta_M1_rad"], c["theta_M2_rad"]])
    macro = np.column_stack([c["x_macro_m"], c["y_macro_m"]])
    spot = np.column_stack([c["x_spot_m"], c["y_spot_m"]])
    micro = np.column_stack([c["x_micro_m"], c["y_micro_m"]])
    np.testing.assert_allclose(fk(th, mp), macro, atol=1e-8)
    np.testing.assert_allclose(macro + rot(th[:, 1], micro), spot, atol=1e-8)
    tm = np.column_stack([c["theta_m1_deg"], c["theta_m2_deg"]])
    np.testing.assert_allclose(galvo_fk(tm, up), micro, atol=1e-8)
    summary = json.loads((outputs / "summary.json").read_text())
    assert abs(c["s_m"][-1] - summary["path_length_m"]) < 1e-6
    assert abs(c["t_s"][-1] - summary["duration_s"]) < 1e-3
    assert np.all(np.abs(micro) <= summary["field_limit_mm"] / 1e3 + 1e-9)
    w = np.column_stack([c["omega_M1_rad_s"], c["omega_M2_rad_s"]])
    np.testing.assert_allclose(np.diff(th, axis=0) / 1e-4, 0.5 * (w[1:] + w[:-1]), atol=2e-3)


SPEC_COLUMNS = [
    "t_s",
    "s_m",
    "S_m",
    "x_spot_m",
    "y_spot_m",
    "x_macro_m",
    "y_macro_m",
    "theta_M1_rad",
    "theta_M2_rad",
    "omega_M1_rad_s",
    "omega_M2_rad_s",
    "alpha_M1_rad_s2",
    "alpha_M2_rad_s2",
    "tau_M1_Nm",
    "tau_M2_Nm",
    "x_micro_m",
    "y_micro_m",
    "theta_m1_deg",
    "theta_m2_deg",
    "contour_id",
    "laser_on",
    "power_rel",
]


def test_trajectory_csv_laser_columns(outputs):
    """The 19 columns of docs/interfaces.md in order, then contour_id, laser_on, power_rel."""
    text = (outputs / "traj.csv").read_text()
    header = text.splitlines()[0].split(",")
    assert len(header) == 22
    for k, name in enumerate(SPEC_COLUMNS):
        assert header[k] == name, (k, header[k], name)
    c = read_csv_table(text)
    summary = json.loads((outputs / "summary.json").read_text())
    np.testing.assert_array_equal(c["contour_id"], 0)  # one contour: index 0
    np.testing.assert_array_equal(c["laser_on"], 1)
    p = c["power_rel"]
    assert p.min() >= 0 and p.max() <= 1
    assert p[0] == 0 and p[-1] == 0  # from rest and to rest: constant energy per length
    # the spot's speed from the s_m column over 10 ms, against power × v_const (timing spot)
    v = (c["s_m"][100:] - c["s_m"][:-100]) / (c["t_s"][100:] - c["t_s"][:-100])
    mid = 0.5 * (p[100:] + p[:-100]) * summary["v_const_m_s"]
    cruise = (p[100:] == 1) & (p[:-100] == 1)
    np.testing.assert_allclose(v[cruise], mid[cruise], rtol=1e-3)
    assert summary["timing"] == "spot" and summary["max_spot_speed_m_s"] <= 0.53 + 1e-9


def test_simulation_csv_columns_and_summary(outputs):
    text = (outputs / "sim.csv").read_text()
    assert tuple(text.splitlines()[0].split(",")) == SIMULATION_COLUMNS
    c = read_csv_table(text)
    err = np.hypot(c["x_spot_m"] - c["x_target_m"], c["y_spot_m"] - c["y_target_m"])
    np.testing.assert_allclose(err, c["err_m"], atol=1e-9)  # CSV keeps 10 digits
    s = json.loads((outputs / "summary.json").read_text())
    assert abs(c["err_m"].max() * 1e3 - s["max_err_mm"]) < 1e-5
    assert s["max_err_mm"] < 0.5 and s["status"] == "ok" and s["split"] is True
    robot = load_robot()
    assert np.all(np.abs(c["tau_M1_Nm"]) <= robot.macro.tau_limit_Nm[0] + 1e-9)
    assert np.all(np.abs(c["u_m1_V"]) <= robot.micro.voltage_limit_V + 1e-9)


def test_knots_round_trip(outputs, tmp_path, capsys):
    """Feed the knots of a run back as a knots file: the same plan comes out."""
    from mmlib.io.contour_io import load_contour
    from mmlib.io.knots_file import save_knots_csv
    from mmlib.stages.knots import auto_knots

    contour = load_contour(REF_CONTOUR)
    ks = auto_knots(contour, min(load_robot().micro.field_half_m))
    kf = tmp_path / "knots.csv"
    kf.write_text(save_knots_csv(ks))
    code, out, err = run_cli(
        [
            "run",
            REF_CONTOUR,
            "--knots",
            kf,
            "--summary",
            tmp_path / "s.json",
            "--out",
            tmp_path / "t.csv",
        ],
        capsys,
    )
    assert code == 0, err
    a = read_csv_table((outputs / "traj.csv").read_text())
    b = read_csv_table((tmp_path / "t.csv").read_text())
    np.testing.assert_allclose(a["theta_M1_rad"], b["theta_M1_rad"])
    assert json.loads((tmp_path / "s.json").read_text())["n_knots"] == len(ks)


def test_unsplit_and_options(tmp_path, capsys):
    code, out, err = run_cli(
        ["run", REF_CONTOUR, "--no-split", "--speed", "0.3", "--summary", tmp_path / "s.json"],
        capsys,
    )
    assert code == 0, err
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["split"] is False and s["speed_cap_m_s"] == 0.3 and s["max_micro_offset_mm"] == 0
    code, out, err = run_cli(
        ["run", REF_CONTOUR, "--speed", "none", "--summary", tmp_path / "n.json"], capsys
    )
    assert code == 0, err
    assert json.loads((tmp_path / "n.json").read_text())["speed_cap_m_s"] is None


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "no/such/file.csv"], "not found"),
        (["run", REF_CONTOUR, "--speed", "fast"], "speed"),
        (["run", REF_CONTOUR, "--speed", "-1"], "speed"),
        (["run", REF_CONTOUR, "--planner", "magic"], "planner"),
        (["bogus"], "invalid choice"),
        ([], "required"),
    ],
)
def test_bad_input_exit_2_one_line(args, needle, capsys):
    code, out, err = run_cli(args, capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and needle in err and "Traceback" not in err


def test_bad_contours(tmp_path, capsys):
    cases = {
        "empty.csv": b"",
        "far.csv": b"x_mm,y_mm\n1500,0\n1600,0\n",
        "nan.csv": b"x_mm,y_mm\n800,0\nnan,10\n900,0\n",
        "bin.csv": bytes(range(256)),
    }
    for name, data in cases.items():
        f = tmp_path / name
        f.write_bytes(data)
        code, out, err = run_cli(["run", f], capsys)
        assert code == 2, name
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, (name, err)


def test_console_script_runs():
    """The installed `mmlib` command (python -m mmlib.cli.main as a fallback)."""
    p = subprocess.run(
        [sys.executable, "-m", "mmlib.cli.main", "run", str(REF_CONTOUR), "--speed", "0.4"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    assert "max error" in p.stdout
    p = subprocess.run(
        [sys.executable, "-m", "mmlib.cli.main", "run", "missing.csv"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2 and p.stderr.count("\n") == 1


def test_split_methods_and_max_speed(tmp_path, capsys):
    for method in ("lowpass", "optimized"):
        code, out, err = run_cli(
            ["run", REF_CONTOUR, "--split", method, "--summary", tmp_path / f"{method}.json"],
            capsys,
        )
        assert code == 0, err
        s = json.loads((tmp_path / f"{method}.json").read_text())
        assert s["split_method"] == method and s["max_err_mm"] < 0.5 and s["field_used"] <= 1
    code, out, err = run_cli(
        ["run", REF_CONTOUR, "--speed", "3", "--max-speed", "--summary", tmp_path / "m.json"],
        capsys,
    )
    s = json.loads((tmp_path / "m.json").read_text())
    assert 0.5 < s["max_feasible_speed_m_s"] < 3 and s["max_feasible_speed_status"] == "reduced"


def test_montecarlo_command(tmp_path, capsys):
    code, out, err = run_cli(["run", REF_CONTOUR, "--summary", tmp_path / "nominal.json"], capsys)
    code, out, err = run_cli(
        [
            "montecarlo",
            REF_CONTOUR,
            "--runs",
            "4",
            "--macro",
            "0",
            "--galvo",
            "0",
            "--head",
            "ideal",  # the paper's head: the plant is then the planner's model exactly
            "--summary",
            tmp_path / "mc.json",
        ],
        capsys,
    )
    assert code == 0, err
    s = json.loads((tmp_path / "mc.json").read_text())
    nominal = json.loads((tmp_path / "nominal.json").read_text())["max_err_mm"]
    assert abs(s["p50_mm"] - nominal) < 1e-6 and abs(s["max_mm"] - nominal) < 1e-6
    code, out, err = run_cli(["montecarlo", REF_CONTOUR, "--runs", "0"], capsys)
    assert code == 2 and "runs" in err


def test_loader_notes_go_to_stdout_on_success(tmp_path, capsys):
    """A drawing with more paths than the one planned says so (plate.dxf's slot is not left
    out in silence); a failed run keeps its single stderr line."""
    from .conftest import ROOT

    plate = str(ROOT / "assets" / "contours" / "plate.dxf")
    assert main(["run", plate, "--summary", str(tmp_path / "s.json")]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    notes = [ln for ln in out.splitlines() if ln.startswith("note: ")]
    assert any("2 separate paths" in n and "mmlib batch" in n for n in notes)
    assert main(["run", plate, "--quiet", "--summary", str(tmp_path / "s.json")]) == 0
    assert capsys.readouterr().out == ""


def test_the_top_level_help_says_what_the_command_does_in_plain_words(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "the dual-arm simulation, headless (the interfaces are in docs/interfaces.md)." in text
    assert "``" not in text
