"""The command line's drawing flags and small things: --units, --min-length, --process, the
loader's notes, one numbering, the simulation CSV's laser columns, the capped-speed note,
--version and plurals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mmlib import __version__
from mmlib.cli.main import main
from mmlib.io.export import SIMULATION_COLUMNS, read_csv_table

DATA = Path(__file__).parent / "data" / "drawings"


def run_cli(args, capsys):
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"mmlib {__version__}"


def test_run_says_the_size_and_unit_and_the_override_changes_them(tmp_path, capsys):
    s = tmp_path / "s.json"
    code, out, _ = run_cli(
        ["run", DATA / "px_viewbox.svg", "--scale", "0.3", "--summary", s], capsys
    )
    assert code == 0
    assert 'note: drawing 200.0 × 100.0 mm (× 0.3: 60.0 × 30.0 mm), from width="756px"' in out
    assert json.loads(s.read_text())["path_length_m"] == pytest.approx(0.3 * 0.600075, abs=1e-6)
    code, out, _ = run_cli(
        ["run", DATA / "px_viewbox.svg", "--units", "mm", "--summary", s], capsys
    )
    assert code == 0 and "drawing 100.0 × 50.0 mm, the unit given" in out
    assert json.loads(s.read_text())["path_length_m"] == pytest.approx(0.300, abs=1e-6)


def test_a_capped_speed_is_said(tmp_path, capsys):
    code, out, _ = run_cli(["run", DATA / "meet.svg", "--speed", "5", "--quiet"], capsys)
    assert code == 0 and out == ""
    code, out, _ = run_cli(["run", DATA / "meet.svg", "--speed", "5"], capsys)
    assert "note: the process speed 5 m/s is over what the torque limits allow (eq 17)" in out


def test_job_skips_strays_names_them_and_numbers_contours_in_file_order(tmp_path, capsys):
    s = tmp_path / "s.json"
    code, out, _ = run_cli(["job", DATA / "strays.dxf", "--summary", s], capsys)
    assert code == 0
    assert "note: skipped 2 contours shorter than 1 mm: LINE #" in out
    assert "job of 2 contours" in out
    summary = json.loads(s.read_text())
    assert sorted(summary["order"]) == [0, 1]
    code, out, err = run_cli(["job", DATA / "strays.dxf", "--min-length", "0"], capsys)
    assert code == 2 and "contour 2 (LINE #" in err and "(--min-length skips shorter" in err
    code, out, err = run_cli(["job", DATA / "strays.dxf", "--min-length", "abc"], capsys)
    assert code == 2 and "minimum contour length must be a number of mm" in err


def test_batch_names_parts_by_the_job_numbering(tmp_path, capsys):
    code, out, _ = run_cli(
        ["batch", DATA / "strays.dxf", "--out", tmp_path / "b", "--serial"], capsys
    )
    index = (tmp_path / "b" / "index.csv").read_text()
    assert "strays.dxf#0" in index and "strays.dxf#1" in index and "strays.dxf#2" not in index
    assert code == 0


def test_job_with_a_process_file_and_the_laser_columns(tmp_path, capsys):
    proc = tmp_path / "p.toml"
    proc.write_text('[layer."#ff0000"]\nspeed_mm_s = 200\npower = 0.5\n'
                    '[layer."#0000ff"]\npasses = 2\npriority = -1\n')  # fmt: skip
    s, sim = tmp_path / "s.json", tmp_path / "sim.csv"
    args = ["job", DATA / "entities.svg", "--process", proc, "--summary", s, "--sim-out", sim]
    code, out, _ = run_cli(args, capsys)
    assert code == 0
    summary = json.loads(s.read_text())
    assert summary["order"][:2] == [2, 2]  # the blue wave first, twice
    by = {x["name"]: x for x in summary["layers"]}
    assert by["#ff0000"]["marked_at_m_s"] == pytest.approx([0.2, 0.2])
    assert summary["max_drawing_dev_mm"] == pytest.approx(
        summary["max_err_mm"] + summary["chord_dev_mm"], abs=2e-6
    )
    assert 0 < summary["chord_dev_mm"] <= 0.004
    header = sim.read_text().splitlines()[0].split(",")
    assert tuple(header) == SIMULATION_COLUMNS and header[-2:] == ["laser_on", "contour_id"]
    t = read_csv_table(sim.read_text())
    assert set(np.unique(t["contour_id"])) == {-1.0, 0.0, 1.0, 2.0}
    assert np.all(t["laser_on"][t["contour_id"] < 0] == 0)
    assert np.all(t["laser_on"][t["contour_id"] >= 0] == 1)
    bad = tmp_path / "bad.toml"
    bad.write_text('[layer."#ff0000"]\nspeed = 2\n')
    code, _, err = run_cli(["job", DATA / "entities.svg", "--process", bad], capsys)
    assert code == 2 and "bad.toml: [layer.\"#ff0000\"]: unknown key 'speed'" in err


def test_one_contour_plural(tmp_path, capsys):
    code, out, _ = run_cli(["job", DATA / "meet.svg"], capsys)
    assert code == 0 and "job of 1 contour in" in out


def test_the_placement_note_gives_the_same_plan_when_repeated(tmp_path, capsys):
    s1, s2 = tmp_path / "a.json", tmp_path / "b.json"
    code, out, _ = run_cli(["run", DATA / "meet.svg", "--summary", s1], capsys)
    line = next(n for n in out.splitlines() if "placed with its centre at" in n)
    x, y = line.split("(")[1].split(")")[0].split(", ")
    code2, _, _ = run_cli(
        ["run", DATA / "meet.svg", "--offset-mm", f"{x},{y}", "--summary", s2], capsys
    )
    assert code == code2 == 0
    a, b = json.loads(s1.read_text()), json.loads(s2.read_text())
    assert a["duration_s"] == b["duration_s"] and a["max_err_mm"] == b["max_err_mm"]


def test_a_message_about_a_contour_names_its_entity(tmp_path, capsys):
    svg = tmp_path / "bow.svg"
    svg.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="100mm" viewBox="0 0 100 100">'
        '<rect id="frame" x="0" y="0" width="100" height="100"/>'
        '<path id="bow" d="M 20 20 L 80 80 L 80 20 L 20 80 Z"/></svg>'
    )
    code, _, err = run_cli(["job", svg], capsys)
    assert code == 2 and "contour 1 (path id=bow, centred at" in err and "crosses itself" in err


def test_a_process_file_layer_the_drawing_has_not_is_a_user_error(tmp_path, capsys):
    typo = tmp_path / "typo.toml"
    typo.write_text('[layer."#FF0001"]\nenabled = false\n')
    code, out, err = run_cli(["job", DATA / "entities.svg", "--process", typo], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and 'typo.toml: [layer."#FF0001"]' in lines[0]
    assert "names no layer of the drawing (its layers:" in lines[0] and "'#ff0000'" in lines[0]
    typo.write_text('[layer."#FF0000"]\nenabled = false\n')  # the colour, in capitals
    code, out, err = run_cli(["job", DATA / "entities.svg", "--process", typo], capsys)
    assert code == 0, err


@pytest.mark.parametrize("command", ["job", "run"])
def test_the_summary_notes_are_the_printed_notes(tmp_path, capsys, command):
    s = tmp_path / "s.json"
    drawing = DATA / ("entities.svg" if command == "job" else "px_viewbox.svg")
    code, out, _ = run_cli([command, drawing, "--scale", "0.3", "--summary", s], capsys)
    printed = [n[len("note: ") :] for n in out.splitlines() if n.startswith("note: ")]
    assert code == 0 and any("drawing" in n for n in printed)  # the loader's size and unit
    assert json.loads(s.read_text())["notes"] == printed
