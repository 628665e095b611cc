"""Each contour of a job marked at its own level, the power scaled with it (issue 13)."""

from __future__ import annotations

import numpy as np
import pytest

from mmlib.analysis.job import plan_job
from mmlib.cli.main import main
from mmlib.design import Params
from mmlib.io.job_io import job_from_bytes
from tests.test_job_knots import SHAPES


@pytest.fixture(scope="module")
def shapes_auto(robot):
    cs, _, _ = job_from_bytes(SHAPES, "shapes.svg", robot=robot)
    return plan_job(cs, Params.defaults(robot), robot, order="auto")


def test_a_contour_the_torques_hold_back_slows_alone(shapes_auto):
    r = shapes_auto
    s = r.summary
    levels = r.levels  # (the summary rounds them to the µm/s)
    assert s["v_const_by_contour_m_s"] == pytest.approx(levels, abs=1e-6)
    assert len(levels) == s["n_contours"] == 4
    assert s["v_const_m_s"] == pytest.approx(max(levels)) == pytest.approx(0.53)
    assert min(levels) < 0.5  # (the triangle in this order: 0.350 m/s)
    jp, tr = r.path, r.traj
    for k, v in zip(np.flatnonzero(jp.on), levels, strict=True):
        inside = (tr.s > jp.starts[k] + 0.01) & (tr.s < jp.ends[k] - 0.01)
        cruise = inside & (tr.power_rel > 0)
        # the spot at the contour's own level (never above), the power the level's share
        assert np.max(tr.spot_speed[inside]) <= v * (1 + 1e-9)
        assert np.median(tr.spot_speed[cruise]) == pytest.approx(v, rel=1e-3)
        np.testing.assert_allclose(
            tr.power_rel[cruise], np.clip(tr.spot_speed[cruise] / 0.53, 0, 1), atol=1e-12
        )


def test_the_command_line_says_which_contours_are_slower(tmp_path, capsys):
    f = tmp_path / "shapes.svg"
    f.write_bytes(SHAPES)
    assert main(["job", str(f), "--order", "auto"]) == 0
    out = capsys.readouterr().out
    slow = [ln for ln in out.splitlines() if ln.startswith("note: contour") and "marked at" in ln]
    assert len(slow) == 2 and all("power scaled" in ln for ln in slow)
