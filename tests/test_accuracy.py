"""The accuracy status: a plan whose simulated spot error exceeds the design's tolerance is not ok."""

import json

import numpy as np

from mmlib.cli.main import main
from mmlib.design import Design, Params
from mmlib.pipeline import run

REF = "assets/contours/paper_fig2.csv"


def test_unsplit_reference_is_over_tolerance(ref_contour, robot):
    r = run(Design(ref_contour, Params.defaults(robot, split=False)), robot)
    assert r.status == "tolerance" and not r.ok
    assert r.sim is not None and r.sim.max_err > 1e-3
    s = r.summary
    assert s["within_tolerance"] is False and s["error_tol_mm"] == 0.1
    assert "over the tolerance of 0.1 mm" in r.message and "mm" in r.message
    # the spans lie after the corners A (250 mm) and B (500 mm), where the unsplit arm lags
    spans = np.array(s["over_tolerance_s_m"])
    assert len(spans) >= 2 and np.all(spans[:, 1] >= spans[:, 0])
    for corner in ref_contour.corner_s():
        assert np.any((spans[:, 0] >= corner - 1e-3) & (spans[:, 0] <= corner + 0.05))


def test_split_reference_is_ok_and_a_tight_tolerance_is_not(ref_contour, robot):
    ok = run(Design(ref_contour, Params.defaults(robot)), robot)
    assert ok.status == "ok" and ok.summary["within_tolerance"] is True
    assert ok.summary["over_tolerance_s_m"] == []
    tight = run(Design(ref_contour, Params.defaults(robot, error_tol_m=1e-6)), robot)
    assert tight.status == "tolerance"
    assert tight.summary["max_err_mm"] > 1e-3


def test_cli_warns_and_keeps_exit_status_zero(tmp_path, capsys):
    out = tmp_path / "s.json"
    code = main(["run", REF, "--no-split", "--summary", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 0
    assert err[0].startswith("warning: tolerance: the simulated spot error")
    s = json.loads(out.read_text())
    assert s["status"] == "tolerance"
    # the unsplit arm follows the corners: it passes the drive limits too, and says so
    assert s["within_drive_limits"] is False
    assert err[1:] == [err[1]] and err[1].startswith("warning: drive limits: ")
