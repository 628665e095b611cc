"""One model of what is designed: a design holds one contour or a drawing of many, each with its
own knots (None: automatic until a person edits that contour's), and the job's settings; the
design file, the command line and the planner take that one value."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mmlib.analysis import job as job_mod
from mmlib.analysis.job import JobResult, plan_job
from mmlib.cli.main import main
from mmlib.design import Design, DesignError, Params, Source
from mmlib.io import design_file
from mmlib.pipeline import PipelineResult, run
from mmlib.stages.contour import Contour
from mmlib.stages.layers import LayerProcess

OLD_JOB_FILE = Path(__file__).parent / "data" / "design_v2_job.json"  # written before the model


def square(x0: float, a: float, name: str, layer: str = "cut") -> Contour:
    p = np.array([[x0, -0.05], [x0 + a, -0.05], [x0 + a, -0.05 + a], [x0, -0.05 + a]])
    return Contour(p, closed=True, name=name, layer=layer)


CONTOURS = (square(0.40, 0.03, "c0"), square(0.45, 0.03, "c1"), square(0.50, 0.04, "c2", "mark"))
K2 = (0.0, 0.03, 0.07, 0.11, 0.16)  # along c2 (160 mm round)


def three(**kw) -> Design:
    return Design(contours=CONTOURS, source=Source("design", "three.json"), **kw)


def test_one_contour_is_a_design_of_one():
    d = Design(CONTOURS[0])
    assert d.contours == (CONTOURS[0],) and d.contour is CONTOURS[0]
    assert d.knots_s is None and d.contour_knots == (None,) and not d.is_job and d.job is None
    assert d == Design(contours=[CONTOURS[0]])


def test_each_contour_keeps_its_own_knots_and_automatic_until_edited():
    d = three()
    assert d.is_job and d.contour_knots == (None, None, None) and d.knots_by_contour() == {}
    edited = d.select(2).replace(knots_s=K2)
    assert edited.knots_by_contour() == {2: pytest.approx(K2)}
    there_and_back = edited.select(0).select(1).select(2)
    assert there_and_back.knots_s == pytest.approx(K2)
    assert edited.select(0).knots_s is None and edited.select(0).contour is CONTOURS[0]
    assert edited.job is not None and dict(edited.job.knots) == {2: pytest.approx(K2)}
    # the selected contour's knots are checked against it, naming it
    with pytest.raises(DesignError, match="contour 0's knots: knot 5 at s = 160 mm lies off"):
        edited.select(0).replace(knots_s=K2)


@pytest.mark.parametrize(
    ("kw", "says"),
    [
        ({"selected": 3}, "selected contour 3 is not one of 0 … 2"),
        ({"order": "fastest"}, "order must be one of auto, drawn, got 'fastest'"),
        ({"entries": "nearest"}, "entries must be one of auto, drawn, got 'nearest'"),
        ({"contour_knots": (None, None)}, "2 knot lists for 3 contours"),
        ({"contour_knots": (None, (0.0, 0.5), None)}, "contour 1's knots"),
    ],
)
def test_a_bad_design_of_many_is_refused_naming_the_problem(kw, says):
    with pytest.raises(DesignError, match=says):
        three(**kw)


def test_a_design_of_many_round_trips_through_the_design_file():
    d = three(order="drawn", entries="drawn").select(2).replace(knots_s=K2).select(1)
    d = d.with_layer("mark", LayerProcess(speed_m_s=0.1, passes=2))
    back = design_file.from_json(design_file.to_json(d))
    assert back == d
    assert back.selected == 1 and back.knots_s is None  # contour 1: automatic
    assert back.select(2).knots_s == pytest.approx(K2)
    assert [c.name for c in back.contours] == ["c0", "c1", "c2"]


def test_an_old_design_file_of_a_job_loads_as_one_design():
    """A file written before the one model: the job's contours, order, layers and the knots set
    on contour 2 come back, the selected contour 1 automatic; written again it is the same."""
    text = OLD_JOB_FILE.read_text()
    d = design_file.from_json(text)
    assert len(d.contours) == 3 and d.selected == 1 and d.order == "drawn"
    assert d.contour_knots[:2] == (None, None)
    assert d.contour_knots[2] == pytest.approx((0.0, 0.02, 0.05, 0.09, 0.12, 0.16))
    assert d.layers[0].name == "mark" and d.layers[0].process.speed_m_s == pytest.approx(0.1)
    again, old = design_file.to_dict(d), json.loads(text)
    assert again["job"].pop("knots_s_m")["2"] == pytest.approx(old["job"].pop("knots_s_m")["2"])
    assert again == old


def test_a_job_file_whose_selected_contour_is_not_the_designs_is_refused():
    data = design_file.to_dict(three().select(1))
    data["job"]["selected"] = 0
    with pytest.raises(design_file.DesignFileError, match=r"contour 0 \(selected\) is not"):
        design_file.from_dict(data)


def test_alone_and_a_new_drawing():
    d = three(order="drawn").select(2).replace(knots_s=K2)
    one = d.alone()
    assert not one.is_job and one.contour is CONTOURS[2] and one.knots_s == pytest.approx(K2)
    assert one.order == "drawn"  # (kept for the next drawing)
    new = d.with_contours(CONTOURS[:2])
    assert new.selected == 0 and new.contour_knots == (None, None) and new.layers == ()


def test_plan_runs_one_contour_and_plans_a_job(robot):
    """One contour: the pipeline's run (with its baseline), as before; several: one job, with
    the knots set by hand on contour 2 and the others automatic."""
    one = Design(CONTOURS[2], Params.defaults(robot), K2)
    res = job_mod.plan(one, robot)
    ref = run(one, robot, with_baseline=True)
    assert isinstance(res, PipelineResult) and res.baseline is not None
    assert {k: v for k, v in res.summary.items() if k != "timings_ms"} == {
        k: v for k, v in ref.summary.items() if k != "timings_ms"
    }
    job = three(params=Params.defaults(robot), order="drawn").select(2).replace(knots_s=K2)
    jr = job_mod.plan(job, robot)
    want = plan_job(list(CONTOURS), job.params, robot, order="drawn", knots={2: K2})
    assert isinstance(jr, JobResult) and jr.status is want.status
    assert jr.summary["duration_s"] == pytest.approx(want.summary["duration_s"], rel=1e-12)


def test_the_command_line_plans_the_design_it_is_given(tmp_path, robot):
    """``mmlib job --design`` plans the design's job with contour 2's knots; ``mmlib run
    --design`` on the same file runs its selected contour alone with its knots."""
    d = three(params=Params.defaults(robot), order="drawn").select(2).replace(knots_s=K2)
    f = tmp_path / "three.json"
    f.write_text(design_file.to_json(d))
    out = tmp_path / "job.json"
    assert main(["job", "--design", str(f), "--quiet", "--summary", str(out)]) == 0
    want = plan_job(list(CONTOURS), d.params, robot, order="drawn", knots={2: K2})
    got = json.loads(out.read_text())
    assert got["duration_s"] == pytest.approx(want.summary["duration_s"], rel=1e-12)
    out1 = tmp_path / "run.json"
    assert main(["run", "--design", str(f), "--quiet", "--summary", str(out1)]) == 0
    assert json.loads(out1.read_text())["n_knots"] == len(K2)


def test_the_choices_words_follow_their_values():
    """Each choice's plain words sit beside its own value (the enum's order, not the help
    text's): the scanner command's two once swapped theirs."""
    from mmlib.design import SPECS

    spec = SPECS["micro_mode"]
    assert "interpolated" in spec.choice_text("interp")
    assert "inverse model" in spec.choice_text("feedforward")
    assert "drive limits" in SPECS["planner"].choice_text("optimal")


def test_a_pair_out_of_range_names_its_joint():
    """The message the designer and the command line show for one bad cell of a per-joint
    pair names the joint, as the designer's field label does."""
    import pytest

    from mmlib.design import Params
    from mmlib.errors import UserInputError

    with pytest.raises(UserInputError, match=r"jerk limits · joint 2 must lie in .*got -5"):
        Params.defaults(jerk_limit_rad_s3=(2000.0, -5.0))
