"""A job's part-by-part baseline plans each contour by the pipeline's own plan stage: the
duration of a contour alone is the duration ``mmlib run`` plans for it."""

import json

import numpy as np
import pytest
from mmdesigner.panels.job import speed_capped

from mmlib import pipeline
from mmlib.analysis import job
from mmlib.analysis.job import part_by_part_duration, plan_job, point_to_point
from mmlib.cli.common import capped_note
from mmlib.design import Design, Params
from mmlib.model.params import RobotParams
from mmlib.stages.contour import Contour
from mmlib.stages.job_order import Visit
from mmlib.stages.layers import Layer, LayerProcess


@pytest.mark.parametrize("planner", ["paper", "optimal"])
def test_a_contour_alone_is_planned_as_a_one_contour_run_plans_it(robot, monkeypatch, planner):
    c = Contour(np.array([[0.80, -0.05], [0.95, -0.05], [0.95, 0.08], [0.86, 0.02]]))
    p = Params.defaults(robot, planner=planner)
    alone = pipeline.run(Design(c, p), robot)
    assert alone.ok and alone.plan is not None
    seen = []
    real = pipeline.plan_path

    def spy(design, *a, **kw):
        seen.append(design)
        return real(design, *a, **kw)

    monkeypatch.setattr(pipeline, "plan_path", spy)
    got = part_by_part_duration([c], [Visit(0, 0.0, False)], p, p.robot(robot))
    assert len(seen) == 1 and seen[0].params == p and seen[0].knots_s is None
    np.testing.assert_array_equal(seen[0].contour.points, c.points)
    assert got == pytest.approx(alone.plan.duration, rel=1e-12)


@pytest.mark.parametrize("planner", ["paper", "optimal"])
def test_the_command_line_says_when_a_job_does_not_use_the_chosen_planner(
    tmp_path, capsys, planner
):
    """A job is planned time-optimally whatever the design's planner; the summary and the
    printed notes say so (and why) when the design's is the paper's."""
    from mmlib.cli.main import main

    from .test_job import sheet, write_csv

    src = write_csv(tmp_path / "job.csv", sheet(2, seed=2))
    summ = tmp_path / "j.json"
    assert main(["job", str(src), "--planner", planner, "--summary", str(summ)]) == 0
    said = [n for n in capsys.readouterr().out.splitlines() if "planned time-optimally" in n]
    s = json.loads(summ.read_text())
    assert s["planner"] == "optimal" and s["baseline_planner"] == planner
    if planner == "paper":
        assert len(said) == 1 and said[0].startswith("note: ") and "cannot fly" in said[0]
        assert said[0][len("note: ") :] in s["notes"]
    else:
        assert said == [] and not any("time-optimally" in n for n in s["notes"])


def test_a_contour_alone_is_marked_at_its_layers_speed(robot):
    c = Contour(np.array([[0.80, -0.05], [0.95, -0.05], [0.95, 0.08], [0.86, 0.02]]))
    p = Params.defaults(robot)
    slow = pipeline.run(Design(c, p.replace(speed_cap_m_s=0.1)), robot)
    got = part_by_part_duration([c], [Visit(0, 0.0, False)], p, p.robot(robot), caps=[0.1])
    assert got == pytest.approx(slow.plan.duration, rel=1e-12)


def _square(dx: float) -> np.ndarray:
    """A 12 mm square centred dx off the middle of the reach."""
    sq = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float) * 0.006
    return sq + np.array([0.98 + dx, 0.0])


def _squares(layer_speed_mm_s: float | None):
    cs = [Contour(_square(dx), closed=True, layer="CUT") for dx in (-0.02, 0.02)]
    speed = None if layer_speed_mm_s is None else layer_speed_mm_s / 1e3
    layers = [Layer("CUT", LayerProcess(speed_m_s=speed))]
    return plan_job(cs, Params.defaults(RobotParams()), layers=layers).summary


def test_a_layers_speed_is_the_baselines_and_no_cap_of_eq_17s():
    s = _squares(100.0)
    assert s["v_const_m_s"] == pytest.approx(0.1)
    # marked at 0.1 m/s part by part too: the job was 2.9× a baseline marked at 0.53 m/s
    assert s["duration_s"] < 1.05 * s["part_by_part_duration_s"]
    assert capped_note(0.53, s) is None and speed_capped(s) is None


def test_a_short_rest_to_rest_move_has_its_minimum_time(robot):
    """A move shorter than a few grid steps of the baseline's 1 mm grid was not planned (NaN)
    and a 5 mm one took twice its time; jerk-bound, a short move's time grows as L^(1/3)."""
    rb = Params.defaults(robot).robot(robot)
    a = np.array([0.98, 0.0])
    t = {L: point_to_point(a, a + np.array([L, 0.0]), rb, 1e-3) for L in (0.2e-3, 0.79e-3, 5e-3)}
    fine = point_to_point(a, a + np.array([5e-3, 0.0]), rb, 5e-5)
    assert all(np.isfinite(x) and x > 0 for x in t.values())
    assert t[0.2e-3] < t[0.79e-3] < t[5e-3] == pytest.approx(fine, rel=0.02)
    assert t[0.79e-3] / t[0.2e-3] == pytest.approx((0.79 / 0.2) ** (1 / 3), rel=0.1)


def test_a_baseline_move_that_cannot_be_planned_is_named(robot, monkeypatch):
    cs = [Contour(_square(dx), closed=True) for dx in (-0.02, 0.02)]
    monkeypatch.setattr(job, "_move", lambda *a: (float("nan"), "no grid"))
    res = job.plan_job(cs, Params.defaults(robot), robot)
    assert res.summary["part_by_part_duration_s"] is None
    said = [n for n in res.summary["notes"] if n.startswith("part by part n/a")]
    assert len(said) == 1 and "the move from contour" in said[0] and "(no grid)" in said[0]
