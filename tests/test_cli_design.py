"""``mmlib run --design``: a saved design runs headless to the designer's result; a design file
without parameters is exactly ``mmlib run CONTOUR``; flags come from the schema; the packaged
examples can be listed and copied."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mmlib.cli.main import main
from mmlib.design import Design, Params, Source
from mmlib.io import design_file
from mmlib.io.contour_io import load_contour
from mmlib.io.export import read_csv_table, trajectory_csv
from mmlib.io.robot_file import load_robot
from mmlib.pipeline import run
from mmlib.resources import REFERENCE_CONTOUR

ROBOT = load_robot()


def _table(path):
    return read_csv_table(path.read_text())


def test_a_design_without_params_is_mmlib_run_contour(tmp_path):
    d = design_file.to_dict(Design(load_contour(REFERENCE_CONTOUR), Params.defaults(ROBOT)))
    del d["params"]
    f = tmp_path / "d.json"
    f.write_text(json.dumps(d))
    assert main(["run", "--design", str(f), "--out", str(tmp_path / "a.csv"), "--quiet"]) == 0
    assert main(["run", str(REFERENCE_CONTOUR), "--out", str(tmp_path / "b.csv"), "--quiet"]) == 0
    a, b = _table(tmp_path / "a.csv"), _table(tmp_path / "b.csv")
    assert list(a) == list(b)
    for col in a:
        np.testing.assert_array_equal(a[col], b[col], err_msg=col)


def test_a_saved_design_runs_to_its_own_trajectory(tmp_path):
    """What the designer exports for a design (the pipeline's trajectory CSV) equals what
    ``mmlib run --design`` writes for the saved file, column by column to 1e-9."""
    c = load_contour(REFERENCE_CONTOUR)
    params = Params.defaults(ROBOT, speed_cap_m_s=0.4, planner="optimal")
    knots = run(Design(c, params), ROBOT).knots_s.copy()
    knots[1] += 0.004  # a knot dragged by hand
    d = Design(c, params, tuple(knots))
    d = d.replace(source=Source("csv", "paper_fig2.csv"))
    f = tmp_path / "d.json"
    f.write_text(design_file.to_json(d))
    exported = read_csv_table(trajectory_csv(run(d, ROBOT).traj))
    assert main(["run", "--design", str(f), "--out", str(tmp_path / "t.csv"), "--quiet"]) == 0
    got = _table(tmp_path / "t.csv")
    assert list(got) == list(exported)
    for col in got:
        np.testing.assert_allclose(got[col], exported[col], rtol=0, atol=1e-9, err_msg=col)


def test_flags_change_a_loaded_design(tmp_path):
    d = Design(load_contour(REFERENCE_CONTOUR), Params.defaults(ROBOT))
    f = tmp_path / "d.json"
    f.write_text(design_file.to_json(d))
    s = tmp_path / "s.json"
    args = ["run", "--design", str(f), "--speed", "0.3", "--alpha", "0.7", "--summary", str(s)]
    assert main([*args, "--quiet"]) == 0
    summary = json.loads(s.read_text())
    assert summary["speed_cap_m_s"] == 0.3 and summary["alpha"] == 0.7


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--design", "d.json", "c.csv"], "not both"),
        (["--design", "d.json", "--scale", "2"], "placement"),
        ([], "give a contour file"),
        (["--design", "bad.json"], "bad.json: not a JSON design file"),
        (["c.csv", "--alpha", "2"], "--alpha: torque reserve α must lie in (0, 1], got 2"),
        (["c.csv", "--cutoff", "0.01"], "low-pass cut-off must lie in [0.1, 10000] mm"),
        (["c.csv", "--tau-limit", "200"], "torque limits must be two numbers"),
        (["c.csv", "--offset-mm", "900,0"], "CSV contour is in the arm's base frame"),
    ],
)
def test_bad_design_runs_are_one_line(tmp_path, capsys, monkeypatch, args, says):
    monkeypatch.chdir(tmp_path)
    c = load_contour(REFERENCE_CONTOUR)
    (tmp_path / "d.json").write_text(design_file.to_json(Design(c, Params.defaults(ROBOT))))
    (tmp_path / "c.csv").write_text(REFERENCE_CONTOUR.read_text())
    (tmp_path / "bad.json").write_text("{")
    assert main(["run", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err, err


def test_every_schema_flag_is_offered_and_documented(capsys):
    from mmlib.design import PARAMS

    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = capsys.readouterr().out
    for spec in PARAMS:
        if spec.flag:
            assert spec.flag in text, spec.flag


def test_examples_are_listed_and_copied(tmp_path, capsys):
    assert main(["examples"]) == 0
    assert "paper_fig2.csv" in capsys.readouterr().out
    assert main(["examples", "--copy", str(tmp_path)]) == 0
    assert (tmp_path / "contours" / "paper_fig2.csv").read_text() == REFERENCE_CONTOUR.read_text()
    assert (tmp_path / "studies" / "example_sweep.toml").is_file()
    assert main(["examples", "--copy", str(tmp_path)]) == 0  # a second copy keeps the files
    assert "already there" in capsys.readouterr().out


def test_examples_copy_says_what_was_copied_where(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["examples", "--copy", "."]) == 0
    n = sum(1 for f in tmp_path.rglob("*") if f.is_file())
    out = capsys.readouterr().out
    assert out == f"copied {n} files into ./contours, ./studies and ./robots\n", out
    (tmp_path / "robots" / "macro_micro.toml").unlink()
    assert main(["examples", "--copy", "."]) == 0
    expected = (
        f"copied 1 file into ./contours, ./studies and ./robots ({n - 1} already there, kept)"
    )
    assert capsys.readouterr().out == expected + "\n"


def test_each_flag_is_typed_in_the_unit_the_designer_shows():
    """One unit per quantity: a number flag takes the unit the designer's field shows."""
    from mmlib.design import PARAMS

    for s in PARAMS:
        if s.flag is None or s.kind is bool or s.choices:
            continue
        unit = s.flag_unit if s.flag_unit is not None else s.unit
        assert (unit, s.flag_scale) == (s.shown_unit or s.unit, s.shown_scale), s.name


def test_the_grid_step_flag_in_mm_and_its_old_metre_flag_with_a_note(capsys):
    from mmlib.cli.main import build_parser

    new = build_parser(["run"]).parse_args(["run", "c.csv", "--grid-step-mm", "2"])
    assert new.grid_step_m == pytest.approx(2e-3)
    assert capsys.readouterr().err == ""
    old = build_parser(["run"]).parse_args(["run", "c.csv", "--grid-step", "0.002"])
    assert old.grid_step_m == pytest.approx(2e-3)
    err = capsys.readouterr().err
    assert "--grid-step is deprecated" in err and "--grid-step-mm MM" in err
    assert err.count("\n") == 1


def test_a_value_with_a_leading_minus_follows_its_flag():
    """``--offset-mm -5,3`` is the value -5,3 (argparse alone reads it as an unknown option),
    the same as ``--offset-mm=-5,3``; a plain ``-30`` and a word after ``--`` are as before."""
    from mmlib.cli.main import build_parser

    def parse(*words):
        return build_parser(["run"]).parse_args(["run", "c.csv", *words])

    spaced = parse("--offset-mm", "-5,3", "--rotate-deg", "-1e-3", "--tau-limit", "200,60")
    joined = parse("--offset-mm=-5,3", "--rotate-deg=-1e-3", "--tau-limit=200,60")
    assert spaced == joined
    assert spaced.offset_m == pytest.approx((-0.005, 0.003)) and spaced.rotation_deg == -1e-3
    assert parse("--rotate-deg", "-30").rotation_deg == -30
    assert build_parser(["run"]).parse_args(["run", "--", "-5,3"]).contour == "-5,3"


def test_a_negative_offset_runs_from_the_command_line(tmp_path, capsys):
    svg = tmp_path / "square.svg"
    svg.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="40mm" height="40mm" viewBox="0 0 40 40">'
        '<path d="M 0 0 L 40 0 L 40 40 L 0 40 Z"/></svg>'
    )
    s = tmp_path / "s.json"
    args = ["run", str(svg), "--speed", "0.2", "--offset-mm", "-300,900", "--summary", str(s)]
    assert main([*args, "--quiet"]) == 0, capsys.readouterr().err
    assert json.loads(s.read_text())["path_length_m"] == pytest.approx(0.16, rel=1e-3)


def test_a_switchs_help_says_whether_the_switch_is_in_effect_by_default(capsys):
    """'--no-split … (default: true)' read as if the flag were on: a switch's default is said
    as the flag's own state."""
    import pytest

    from mmlib.cli.main import main

    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: true)" not in text and "(default: false)" not in text
    after = text.split("--no-split ", 1)[1]  # the option's own entry (usage has "[--no-split]")
    assert after.split("--split", 1)[0].rstrip().endswith("(default: this flag off)")
