"""The design file (mmlib.io.design_file): round trips, defaults for missing parameters, the first
version's files, and messages that name the key at fault."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mmlib.design import Design, EndChoice, Params, Placement, Planner, Source, SplitMethod
from mmlib.io import design_file
from mmlib.io.contour_io import load_contour
from mmlib.io.design_file import DesignFileError
from mmlib.io.robot_file import load_robot
from mmlib.model.params import RobotParams
from mmlib.pipeline import run
from mmlib.resources import REFERENCE_CONTOUR

ROBOT = load_robot()
KNOTS = (0.0, 0.2, 0.5, load_contour(REFERENCE_CONTOUR).length)


def reference() -> Design:
    return Design(load_contour(REFERENCE_CONTOUR), Params.defaults(ROBOT))


def test_json_round_trip_keeps_everything():
    d = reference().replace(
        knots_s=KNOTS,
        params=Params.defaults(ROBOT, alpha=0.7, split=False, speed_cap_m_s=None),
        placement=Placement((0.9, 0.01), 15.0, 2.0),
        source=Source("svg", "a.svg", b"<svg/>"),
    )
    back = design_file.from_json(design_file.to_json(d), ROBOT)
    assert back == d
    assert np.array_equal(back.contour.points, d.contour.points)


def test_a_file_without_params_is_the_default_design():
    d = design_file.to_dict(reference())
    del d["params"]
    assert design_file.from_dict(d, ROBOT).params == Params.defaults(ROBOT)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(format="other"), "not a design file"),
        (lambda d: d.update(version=99), "version"),
        (lambda d: d["contour"].update(points_m=[[0, 0]]), "contour"),
        (lambda d: d.update(knots_s_m=[0.0, 0.3, 0.2, 0.730868]), "knots_s_m: knots 2 and 3"),
        (lambda d: d.update(knots_s_m=[0.1, 0.730868]), "ends"),
        (lambda d: d["params"].update(alpha=1.5), "params: alpha: torque reserve"),
        (lambda d: d["params"].update(planner="fast"), "planner must be one of paper"),
        (lambda d: d["params"].update(split="yes"), "true or false"),
        (lambda d: d["params"].update(bogus=1), "unknown parameter 'bogus'"),
        (lambda d: d["params"].update(micro_period_s=3e-4), "whole multiple"),
        (
            lambda d: d["params"].update(kp=["a", 1]),
            "params: kp: position gains Kp · joint 1 must be a number",
        ),
        (
            lambda d: d["params"].update(alpha="x"),
            "params: alpha: torque reserve α must be a number",
        ),
        (lambda d: d.update(placement={"offset_m": ["a", 1]}), "placement: offset"),
        (lambda d: d.update(contour=[1, 2]), '"contour" must be an object'),
    ],
)
def test_bad_design_files_name_the_problem(edit, message):
    d = design_file.to_dict(reference())
    d["knots_s_m"] = [0.0, 0.730868]
    edit(d)
    with pytest.raises(DesignFileError, match=message):
        design_file.from_json(json.dumps(d), ROBOT)


@pytest.mark.parametrize(
    ("text", "says"),
    [
        (b"", "not valid JSON at line 1, column 1"),
        (b'{"format": ', "not valid JSON at line 1, column 12"),
        (b'{"a": "caf\xe9"}', "not UTF-8 text"),
        (b"\xff\x00", "JSON"),
    ],
)
def test_not_json_is_named_not_the_json_module(text, says):
    with pytest.raises(DesignFileError) as e:
        design_file.from_json(text)
    assert says in str(e.value) and "Expecting" not in str(e.value)


def test_version_1_files_are_converted():
    """The first designer's files: ms/mm keys, 0 for an automatic cut-off, offset in mm."""
    v1 = {
        "format": "mmdesigner-design",
        "version": 1,
        "contour": {"points_m": [[0.8, 0.0], [0.9, 0.0], [0.9, 0.1]], "closed": False},
        "placement": {"offset_mm": [900.0, 5.0], "rotation_deg": 10.0, "scale": 2.0},
        "params": {
            "macro_period_ms": 2.0,
            "micro_period_ms": 0.2,
            "grid_step_mm": 0.5,
            "lowpass_cutoff_mm": 0.0,
            "split_method": "lowpass",
            "end": "clamped",
            "planner": "optimal",
        },
    }
    d = design_file.from_dict(v1, ROBOT)
    p = d.params
    assert p.macro_period_s == pytest.approx(2e-3) and p.micro_period_s == pytest.approx(2e-4)
    assert p.grid_step_m == pytest.approx(5e-4) and p.lowpass_cutoff_m is None
    assert p.split_method is SplitMethod.LOWPASS and p.end is EndChoice.CLAMPED
    assert p.planner is Planner.OPTIMAL
    assert d.placement == Placement((0.9, 0.005), 10.0, 2.0)
    # what v1 left out is the core's default, not the first designer's (its τ was 120/40)
    assert p.tau_limit_Nm == ROBOT.macro.tau_limit_Nm and p.encoder_quantization
    v1["params"]["lowpass_cutoff_mm"] = 80.0
    assert design_file.from_dict(v1, ROBOT).params.lowpass_cutoff_m == pytest.approx(0.08)


def test_params_reach_the_core():
    d = reference().replace(
        params=Params.defaults(
            ROBOT, alpha=0.6, tau_limit_Nm=(150.0, 50.0), macro_period_s=2e-3, micro_period_s=2e-4
        )
    )
    res = run(d, ROBOT)
    assert res.robot.macro.alpha == 0.6 and res.robot.macro.tau_limit_Nm == (150.0, 50.0)
    assert res.robot.macro.period_s == pytest.approx(2e-3)
    assert res.robot.micro.period_s == pytest.approx(2e-4)
    assert res.summary["alpha"] == 0.6


def test_only_the_spline_method_uses_the_designs_knots():
    d = reference().replace(knots_s=KNOTS)
    spline = run(d, ROBOT)
    assert np.array_equal(spline.knots_s, KNOTS)
    low = run(d.replace(params=d.params.replace(split_method=SplitMethod.LOWPASS)), ROBOT)
    assert low.knots_s is not None and not np.array_equal(low.knots_s, KNOTS)


def test_the_interfaces_document_holds_the_schema_table():
    """docs/interfaces.md shows the parameters as mmlib.design declares them (the table is
    written by scripts/update_docs.py)."""
    from pathlib import Path

    from mmlib.design import params_table

    doc = (Path(__file__).resolve().parent.parent / "docs" / "interfaces.md").read_text()
    assert params_table() in doc


def test_the_code_defaults_are_the_packaged_robot_file():
    """``RobotParams()`` (what ``Params.defaults()`` uses without a robot) and the packaged
    robot file are one robot: a value changed in one and not the other fails here."""
    assert RobotParams() == load_robot()
    assert Params.defaults() == Params.defaults(load_robot())
