"""Jobs with the entries as drawn (``--entries drawn``): every contour marked from its drawn
start, the drawn way round, in either order; the choice kept by the CLI, the design file and
the summary, and a bad value refused."""

import json

import numpy as np
import pytest

from mmlib.analysis import job
from mmlib.analysis.job import plan_job
from mmlib.cli.main import main
from mmlib.design import Design, Params
from mmlib.io import design_file
from mmlib.io.design_file import DesignFileError
from mmlib.stages.contour import Contour
from mmlib.stages.job_order import Entries, order_job

from .test_job import V, rect, sheet, write_csv

STEP = 1.2 * V * 1e-4  # the first sample with the laser on is within a micro period of the switch


def tri(x, y, s):
    """A triangle drawn from its lower left corner, anticlockwise."""
    return Contour(np.array([[x, y], [x + s, y], [x + 0.5 * s, y + s]]), closed=True)


@pytest.fixture(scope="module")
def drawn_entries(robot):
    cs = sheet(6, seed=2)
    p = Params.defaults(robot)
    return cs, {o: plan_job(cs, p, robot, order=o, entries="drawn") for o in ("auto", "drawn")}


def test_the_order_is_the_same_the_entries_are_the_drawn_ones():
    cs = sheet(12, seed=3)
    free = order_job(cs, "auto")
    fixed = order_job(cs, "auto", entries=Entries.DRAWN)
    assert [v.index for v in fixed] == [v.index for v in free]
    assert all(v.entry_s == 0.0 and not v.reverse for v in fixed)
    assert any(v.entry_s != 0.0 or v.reverse for v in free)  # (else the test shows nothing)
    drawn = order_job(cs, "drawn", entries="drawn")
    assert [(v.index, v.entry_s, v.reverse) for v in drawn] == [(i, 0.0, False) for i in range(12)]


def test_each_contour_is_marked_from_its_drawn_start_the_drawn_way(drawn_entries):
    cs, r = drawn_entries
    for res in r.values():
        assert res.ok, res.message
        assert res.summary["entries"] == "drawn"
        tr = res.traj
        for v in res.visits:
            c = cs[v.index]
            on = np.flatnonzero(tr.contour_id == v.index)
            first, second = tr.spot[on[0]], tr.spot[on[min(50, len(on) - 1)]]
            np.testing.assert_allclose(first, c.points[0], atol=STEP)  # the drawn start
            s, _ = c.project(second[None, :])
            assert 0 < s[0] < 0.5 * c.length  # going the drawn way round, not back
        # still skywriting: the laser switches at speed wherever the drawing starts a contour
        assert np.min(res.summary["entry_speed_m_s"]) > 0.5 * V


def test_free_entries_are_no_slower_than_the_drawn_ones(drawn_entries, robot):
    cs, r = drawn_entries
    free = plan_job(cs, Params.defaults(robot), robot, order="auto")
    assert free.summary["entries"] == "auto"
    assert free.summary["duration_s"] <= r["auto"].summary["duration_s"]


def test_an_open_contour_with_drawn_entries_runs_from_its_first_point(robot):
    line = Contour(np.array([[0.95, 0.05], [0.90, 0.05]]))  # drawn right to left
    cs = [rect(0.85, -0.05, 0.03, 0.03), line]
    res = plan_job(cs, Params.defaults(robot), robot, order="drawn", entries="drawn")
    on = np.flatnonzero(res.traj.contour_id == 1)
    np.testing.assert_allclose(res.traj.spot[on[0]], [0.95, 0.05], atol=STEP)
    np.testing.assert_allclose(res.traj.spot[on[-1]], [0.90, 0.05], atol=STEP)


def test_the_cli_and_the_design_file_keep_the_entries(tmp_path):
    cs = [rect(0.85, -0.05, 0.03, 0.03), tri(0.92, 0.0, 0.03), rect(0.86, 0.04, 0.02, 0.02)]
    src = write_csv(tmp_path / "d.csv", cs)
    out = tmp_path / "s.json"
    assert main(["job", str(src), "--as-is", "--entries", "drawn", "--quiet", "--summary",
                 str(out)]) == 0  # fmt: skip
    by_cli = json.loads(out.read_text())
    assert by_cli["entries"] == "drawn"
    job = Design(contours=cs, entries="drawn")
    path = tmp_path / "job.json"
    path.write_text(design_file.to_json(job))
    back = design_file.from_json(path.read_bytes())
    assert back == job and back.entries == "drawn"
    out2 = tmp_path / "s2.json"
    assert main(["job", "--design", str(path), "--quiet", "--summary", str(out2)]) == 0
    by_file = json.loads(out2.read_text())
    assert by_file["duration_s"] == pytest.approx(by_cli["duration_s"], rel=1e-12)
    out3 = tmp_path / "s3.json"  # the flag given overrides the file's
    assert main(["job", "--design", str(path), "--entries", "auto", "--quiet", "--summary",
                 str(out3)]) == 0  # fmt: skip
    assert json.loads(out3.read_text())["entries"] == "auto"


def test_a_design_file_without_entries_is_auto_and_a_bad_one_is_named(tmp_path):
    cs = [rect(0.85, -0.05, 0.03, 0.03), rect(0.86, 0.04, 0.02, 0.02)]
    d = design_file.to_dict(Design(contours=cs, entries="drawn"))
    del d["job"]["entries"]  # a file written before the key
    back = design_file.from_json(json.dumps(d))
    assert back.is_job and back.entries == "auto"
    d["job"]["entries"] = "nearest"
    with pytest.raises(DesignFileError, match=r"job: entries must be one of auto, drawn, got "
                       r"'nearest'"):  # fmt: skip
        design_file.from_json(json.dumps(d))


def test_a_bad_entries_flag_is_one_line_and_exit_2(tmp_path, capsys):
    src = write_csv(
        tmp_path / "d.csv", [rect(0.85, -0.05, 0.03, 0.03), rect(0.86, 0.04, 0.02, 0.02)]
    )
    assert main(["job", str(src), "--entries", "best"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--entries" in err[0] and "'best'" in err[0], err


def test_a_flight_the_refinement_cannot_fix_is_flown_by_the_arm(robot, monkeypatch):
    """A cubic spline is global: a knot added where the micro leaves its field moves the arm
    elsewhere, and a drawing entered at its drawn corners took six rounds (the benchmark's
    21–35 mm sheet, seed 2: refused after the four there were). When the rounds run out the
    arm flies the spot's flights (their knots kept) instead of the job being refused: with two
    rounds this drawing is refused without that."""
    monkeypatch.setattr(job, "FIELD_REFINE_ROUNDS", 2)
    res = plan_job(sheet(12, seed=2), Params.defaults(robot), robot, order="drawn",
                   entries="drawn")  # fmt: skip
    assert res.ok, res.message
    assert res.summary["max_micro_offset_mm"] <= res.summary["field_limit_mm"]


L_PART_MM = [[838.29, 5.2], [856.27, 5.2], [856.27, 12.4], [845.48, 12.4], [845.48, 27.62],
             [838.29, 27.62]]  # fmt: skip
HEPTAGON_MM = [[1069.19, -62.08], [1066.19, -55.86], [1059.46, -54.32], [1054.07, -58.62],
               [1054.07, -65.53], [1059.46, -69.83], [1066.19, -68.29]]  # fmt: skip
OCTAGON_MM = [[1006.6, 22.45], [1003.77, 29.26], [996.95, 32.09], [990.14, 29.26],
              [987.31, 22.45], [990.14, 15.63], [996.95, 12.8], [1003.77, 15.63]]  # fmt: skip


def test_a_small_contour_slowed_by_the_jobs_knots_is_tried_with_its_own(robot, monkeypatch):
    """A contour narrower than the field keeps the knots of the job's path, which fall on its
    corners by chance: this 15 mm heptagon (three parts of the benchmark's 15–25 mm sheet, as
    drawn) is marked at 0.441 m/s with them, at 0.53 m/s with its own design's knots placed
    from where the job enters it. The job keeps the knots that make it shorter once both plans
    are held to the drive limits on their sampled trajectories (here the job's: the heptagon's
    own knots plan faster, but their plan passes the limits between its nodes, and held it is
    the longer job)."""
    cs = [Contour(np.array(p) / 1e3, closed=True) for p in (L_PART_MM, HEPTAGON_MM, OCTAGON_MM)]
    p = Params.defaults(robot)
    got = plan_job(cs, p, robot, order="drawn", entries="drawn")

    def own(self, lay, plan):
        trial = self._layout(lay.jp, frozenset({1}))
        return trial, self._planned(trial), None

    monkeypatch.setattr(job._Job, "_better_knots", lambda self, lay, plan: (lay, plan, None))
    kept = plan_job(cs, p, robot, order="drawn", entries="drawn")
    monkeypatch.setattr(job._Job, "_better_knots", own)
    theirs = plan_job(cs, p, robot, order="drawn", entries="drawn")
    assert kept.levels[1] < 0.45  # (else this shows nothing)
    assert theirs.levels == pytest.approx([V] * 3)
    durations = sorted(r.summary["duration_s"] for r in (kept, theirs))
    assert durations[0] < durations[1] - 0.01  # the choice matters
    assert got.summary["duration_s"] == pytest.approx(durations[0], rel=1e-9)


def test_a_job_without_its_part_by_part_baseline_still_reports(tmp_path, monkeypatch, capsys):
    """A contour that cannot be planned alone leaves the baseline null; the job is a result."""
    monkeypatch.setattr(job, "_alone", lambda *a, **k: (float("nan"), "no plan"))
    src = write_csv(tmp_path / "sheet.csv", sheet(2))
    out = tmp_path / "job.json"
    assert main(["job", str(src), "--as-is", "--summary", str(out)]) == 0
    assert json.loads(out.read_text())["part_by_part_duration_s"] is None
    out_text = capsys.readouterr().out
    assert "part by part n/a" in out_text and "alone cannot be planned (no plan)" in out_text
