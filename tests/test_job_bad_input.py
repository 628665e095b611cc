"""Jobs, bad input: every refusal names the contour (its index and where it is) and why, exits 2
with one line and writes nothing; duplicates and overlaps are said, not marked twice."""

import re

import numpy as np
import pytest

from mmlib.analysis import job
from mmlib.cli.main import main
from mmlib.design import Design, Params
from mmlib.pipeline import run
from mmlib.stages.contour import Contour

from .test_job import rect, write_csv


def refused(tmp_path, capsys, contours, *extra):
    """Run ``mmlib job`` on the drawing as drawn: exit 2, one line on stderr, no file written."""
    src = write_csv(tmp_path / "bad.csv", contours)
    outs = [tmp_path / n for n in ("t.csv", "s.csv", "j.json")]
    code = main(["job", str(src), "--as-is", "--out", str(outs[0]), "--sim-out", str(outs[1]),
                 "--summary", str(outs[2]), "--quiet", *extra])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert not any(p.exists() for p in outs)  # nothing half-written
    return err[0]


GOOD = rect(0.85, -0.05, 0.04, 0.04)


@pytest.mark.parametrize(
    ("bad", "where", "why"),
    [
        (rect(2.5, 0.0, 0.04, 0.04), "centred at (2520.0, 20.0) mm", "outside the arm's reach"),
        (rect(0.9, 0.0, 2e-4, 2e-4), "centred at (900.1, 0.1) mm", "too small"),
        (Contour(np.array([[0.9, 0.0], [0.94, 0.04], [0.94, 0.0], [0.9, 0.04]]), closed=True),
         "centred at (920.0, 20.0) mm", "crosses itself at (920.0, 20.0) mm"),
        (rect(0.05, 0.0, 0.04, 0.04), "centred at (70.0, 20.0) mm", "dead zone around the base"),
    ],
    ids=["out of reach", "too small", "self-crossing", "dead zone"],
)  # fmt: skip
def test_a_bad_contour_is_refused_by_index_place_and_reason(tmp_path, capsys, bad, where, why):
    msg = refused(tmp_path, capsys, [GOOD, bad])
    assert "contour 1 " in msg and where in msg and why in msg, msg


def test_a_transition_out_of_reach_is_named(tmp_path, capsys):
    """Both contours reachable, the travel between them through the dead zone at the base."""
    a, b = rect(0.13, -0.02, 0.03, 0.04), rect(-0.16, -0.02, 0.03, 0.04)
    msg = refused(tmp_path, capsys, [a, b], "--order", "drawn")
    assert "the transition from contour 0 to contour 1 passes out of the arm's reach at (" in msg
    assert "radius" in msg


def test_a_contour_the_micro_cannot_follow_is_named(tmp_path, capsys, monkeypatch):
    """The field refusal, its message and nothing written (the knot refinement that would
    rescue this contour is turned off to reach it)."""
    monkeypatch.setattr(job, "FIELD_REFINE_ROUNDS", 0)
    msg = refused(tmp_path, capsys, [rect(0.85, 0.15, 0.04, 0.04), rect(0.8, -0.1, 0.2, 0.2)],
                  "--knot-spacing", "5000", "--field-margin", "9", "--order", "drawn")  # fmt: skip
    m = re.search(
        r"field: contour 0 takes the micro out of its field at \(([-\d.]+), ([-\d.]+)\) mm", msg
    )
    assert m, msg  # a place on contour 0's edge (the square x, y 850–890, 150–190 mm)
    x, y = float(m.group(1)), float(m.group(2))
    along_x = 850 <= x <= 890 and y in (150.0, 190.0)
    along_y = 150 <= y <= 190 and x in (850.0, 890.0)
    assert along_x or along_y, msg
    assert "less the 9.00 mm margin" in msg and "add knots" in msg


def test_duplicates_and_overlaps_are_said_on_the_command_line(tmp_path, capsys):
    again = Contour(GOOD.points[[2, 1, 0, 3]], closed=True)  # the same square, the other way
    cross = rect(0.87, -0.03, 0.04, 0.04)
    src = write_csv(tmp_path / "dup.csv", [GOOD, again, cross])
    summ = tmp_path / "j.json"
    assert main(["job", str(src), "--as-is", "--summary", str(summ)]) == 0
    out = capsys.readouterr().out
    assert "note: contour 1 is a duplicate of contour 0 (centred at (870.0, -30.0) mm)" in out
    assert "note: contours 0 and 2 cross or touch at (" in out
    assert "job of 2 contours" in out  # the duplicate marked once


def test_a_contour_across_the_minus_x_axis_is_planned(robot):
    """IK's angles jump by 2π across the base frame's −x axis; the plan's reference must not."""
    c = rect(-0.9, -0.02, 0.04, 0.04)
    r = run(Design(c, Params.defaults(robot)), robot)
    assert r.ok, r.message
    assert np.max(np.abs(np.diff(r.traj.theta, axis=0))) < 1e-3
    assert r.sim.max_err < 0.1e-3


@pytest.mark.parametrize(
    ("data", "why"),
    [
        ("x_mm,y_mm,contour\n1000,0,0\n".encode("utf-16"), "CSV file is UTF-16 text, not UTF-8"),
        (b"x_mm,y_mm,contour\n1000,0,0\n\xe9\n", "CSV file is not UTF-8 text (line 3, byte 0xe9)"),
        (b"x_mm,y_mm,contour\x00\n1000,0,0\n", "CSV file is binary data, not CSV text"),
    ],
    ids=["utf-16", "latin-1", "binary"],
)
def test_a_job_csv_that_is_not_utf8_text_is_refused_as_one_contours_is(tmp_path, capsys, data, why):
    """A job's CSV said "cannot read it (UnicodeDecodeError)" where one contour's CSV named the
    encoding and what to do."""
    src = tmp_path / "bad.csv"
    src.write_bytes(data)
    assert main(["job", str(src), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"bad.csv: {why}" in err[0], err


def test_a_job_csv_with_a_byte_order_mark_is_read():
    from mmlib.io.job_io import job_from_bytes

    contours, _, _ = job_from_bytes(
        "\ufeffx_mm,y_mm,contour\n900,0,0\n940,0,0\n940,40,0\n".encode(), "bom.csv"
    )
    assert len(contours) == 1 and len(contours[0].points) == 3
