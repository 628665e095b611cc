"""The designer shows a one-contour run and a job through one display path: both are a
:class:`mmlib.result.Result`, on screen as ``tab.shown()`` (a fake websocket client, no browser)."""

from __future__ import annotations

import numpy as np
import pytest
from mmdesigner.main import Designer
from mmdesigner.result_view import Outcome, ResultView, Shows

from mmlib.analysis.job import JobResult
from mmlib.pipeline import PipelineResult
from mmlib.result import Result, Status
from mmlib.stages.contour import Contour

from .fake_browser import FakeBrowser, wait_until


@pytest.fixture(scope="module")
def server():
    d = Designer("127.0.0.1", 0)
    yield d
    d.stop()


def square(cx: float, cy: float, half: float = 0.01) -> Contour:
    p = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half + [cx, cy]
    return Contour(p, closed=True)


def test_a_run_and_then_a_job_are_shown_as_one_result_type(server):
    before = set(server.tabs)
    b = FakeBrowser(server.port)
    try:
        wait_until(lambda: set(server.tabs) - before, 60, "the tab built")
        (cid,) = set(server.tabs) - before
        tab = server.tabs[cid]
        assert tab.wait_result(60) is not None
        wait_until(lambda: tab.shown() is not None, 60, "the first result shown")
        run = tab.shown()
        assert isinstance(run, PipelineResult) and run is tab.shown_result()
        traj, sim, lengths = tab.export_panel._shown()
        assert traj is run.traj and sim is run.sim and list(lengths) == [0]

        tab.load_job([square(0.85, 0.0), square(0.85, 0.05)], lambda st: st)
        wait_until(lambda: isinstance(tab.shown(), JobResult), 120, "the job's result shown")
        job = tab.shown()
        assert isinstance(job, Result) and job is tab.shown_job() and tab.shown_result() is None
        assert job.status is Status.OK and job.shown
        traj, sim, lengths = tab.export_panel._shown()
        assert sim is job.sim and list(lengths) == [0, 1]
        np.testing.assert_array_equal(traj.s, job.export_traj().s)  # along each contour worked
        assert 'data-status="ok"' in tab.status.content
        # the design's planner is the paper's: the job says it plans time-optimally, and why
        assert tab.state.params.planner == "paper" and job.summary["planner"] == "optimal"
        md = tab.summary.content
        assert "| planner | optimal (the design's paper plans the part-by-part baseline) |" in md
        assert "| note | the job is planned time-optimally whatever the design's planner" in md
    finally:
        b.close()


def test_an_outcome_holds_either_result_and_the_view_reads_what_every_result_has():
    failed = JobResult("infeasible", "the torque limits allow no marking speed", (), ())
    out = Outcome(failed, 3)
    assert out.job is failed and out.res is None and out.status is Status.INFEASIBLE
    shows = Shows({}, lambda: "", lambda: None, lambda: None, lambda: None)
    view = ResultView.of(failed, shows)
    assert view.status is Status.INFEASIBLE and not view.shown and "torque" in view.message


def test_a_result_over_the_drive_limits_says_so_in_the_status_line_and_the_summary():
    """The exported trajectory passing a drive limit (the summary's ``within_drive_limits``
    false) shows in the status line, with the core's message, and in the Summary panel beside
    the peaks and the limits."""
    from unittest.mock import MagicMock

    from mmdesigner.result_view import ResultDisplay, summary_markdown

    from mmlib.stages.planner_jerk import limits_message

    over = [{"limit": "jerk_M2", "limit_value": 2000.0, "max": 6000.0, "ratio": 3.0,
             "t_s": 0.2, "share_of_time": 0.01}]  # fmt: skip
    s = {"status": "ok", "max_err_mm": 0.01, "duration_s": 1.2, "within_drive_limits": False,
         "drive_limits_over": over, "max_jerk_rad_s3": [100.0, 6000.0],
         "jerk_limit_rad_s3": [2000.0, 2000.0], "binding_limit": "jerk_M2"}  # fmt: skip
    view = MagicMock()
    view.tab.client.client_id = 7
    note = "drive limits: " + limits_message(s)
    page = ResultDisplay.status_html(view, 3, "ok", False, note, s)
    assert 'data-within-drive-limits="False"' in page and "drive limits passed" in page
    assert "joint 2&#x27;s jerk limit 2000 rad/s³" in page
    md = summary_markdown(s, None)
    assert "| max jerk (rad/s³) | 100.0, 6000 |" in md
    assert "| drive limits held | ⚠ no: see the status line |" in md
    held = ResultDisplay.status_html(view, 3, "ok", False, "", s | {"within_drive_limits": True})
    assert "drive limits passed" not in held


def test_a_jobs_summary_shows_the_drive_limits_beside_the_peaks():
    """A job's Summary table carries the same drive rows as a design's: the peaks, the
    limits, whether the exported trajectory holds them, the binding limit and their cost."""
    from mmdesigner.panels.job import job_markdown

    s = {"status": "ok", "n_contours": 4, "n_contours_drawn": 4, "duration_s": 2.1,
         "max_jerk_rad_s3": [1996.0, 1992.0], "jerk_limit_rad_s3": [2000.0, 2000.0],
         "max_torque_rate_Nm_s": [4910.0, 741.0], "torque_rate_limit_Nm_s": [1e4, 3e3],
         "within_drive_limits": True, "binding_limit": "jerk_M2",
         "limits_cost_s": 0.012}  # fmt: skip
    md = job_markdown(s)
    assert "| max jerk (rad/s³) | 1996, 1992 |" in md
    assert "| jerk limit (rad/s³) | 2000, 2000 |" in md
    assert "| drive limits held | yes |" in md
    assert "| binding limit | jerk_M2 |" in md
    assert "| the limits cost (s) | 0.0120 |" in md
    # a design's and a job's values to the same digits
    from mmdesigner.panels.job import cell

    values = (0.0061, 1.41342, 159.87, 1996.0, 0.0, 12)
    assert [cell(v) for v in values] == ["0.0061", "1.413", "159.9", "1996", "0", "12"]
    lifted = job_markdown({"status": "ok"})
    assert "| jerk limit (rad/s³) | none |" in lifted


def test_a_restored_designs_notice_names_its_knots_or_says_they_are_automatic():
    from mmdesigner.persist import _knots

    assert _knots(None) == "automatic knots" and _knots(()) == "automatic knots"
    assert _knots((0.0, 0.1, 0.2)) == "3 knots" and _knots((0.0,)) == "1 knot"


def test_the_contours_marked_slower_are_counted_in_words_not_in_the_orders_form():
    """ "5: #2 at 0.347 m/s" read as the order's "5: #2" (contour 2, marked fifth)."""
    from mmdesigner.panels.job import slower_text

    s = {"order": [3, 2, 0], "v_const_m_s": 0.53, "v_const_by_contour_m_s": [0.53, 0.347, 0.4]}
    assert slower_text(s) == "2 contours, #2 at 0.347 m/s, #0 at 0.400 m/s"
