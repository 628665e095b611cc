"""Jobs under the drives' jerk and torque-rate limits: the run-up's length from the jerk-limited
ramp, a part-by-part baseline held to the same limits, and a job that beats it."""

import math

import numpy as np
import pytest

from mmlib.analysis.job import plan_job
from mmlib.design import Params
from mmlib.io.job_io import read_job_notes
from mmlib.resources import ASSETS_DIR
from mmlib.stages.job_path import RUN_UP_MARGIN, ramp_length, run_up_length

DRAWINGS = ASSETS_DIR / "contours"


def integrated_ramp(v: float, a: float, j: float, dt: float = 1e-7) -> float:
    """The distance of the fastest rest-to-v move under |acc| ≤ a and |jerk| ≤ j, integrated:
    jerk +j up to the peak acceleration, held, then −j, the peak the highest that ends at v."""
    peak = min(a, math.sqrt(v * j))
    t_ramp = peak / j
    t_hold = max(v - peak * t_ramp, 0.0) / peak
    t = np.arange(0.0, 2 * t_ramp + t_hold, dt)
    acc = np.minimum(np.minimum(j * t, peak), j * (2 * t_ramp + t_hold - t))
    speed = np.cumsum(acc) * dt
    return float(np.sum(speed) * dt)


@pytest.mark.parametrize(
    "v, a, j", [(0.53, 70.0, 1856.0), (0.53, 10.0, 2000.0), (2.0, 30.0, 500.0)]
)
def test_the_ramp_is_the_integrated_jerk_limited_move(v, a, j):
    # both cases: the acceleration's triangle (v < a²/j) and its trapezoid (v ≥ a²/j)
    assert ramp_length(v, a, j) == pytest.approx(integrated_ramp(v, a, j), rel=1e-4)


def test_the_run_up_keeps_its_torque_margin_and_adds_the_ramp_once():
    v, a = 0.53, 70.0
    torque_only = v * v / (2 * a)
    assert run_up_length(v, a) == pytest.approx(RUN_UP_MARGIN * torque_only)  # unchanged
    # the packaged robot at the plate's start: 9 mm of ramp, not twice the ramp's formula (24 mm)
    got = run_up_length(v, a, 1856.0)
    assert got == pytest.approx(ramp_length(v, a, 1856.0) + (RUN_UP_MARGIN - 1) * torque_only)
    assert got < 0.6 * RUN_UP_MARGIN * (torque_only + v * a / (2 * 1856.0))


@pytest.mark.parametrize("name", ["plate.dxf", "bracket.svg"])
def test_a_job_under_the_drive_limits_beats_its_part_by_part_baseline(robot, name):
    contours, _ = read_job_notes(DRAWINGS / name, robot=robot)
    p = Params.defaults(robot)
    assert p.jerk_limit_rad_s3 is not None and p.torque_rate_limit_Nm_s is not None
    res = plan_job(contours, p, robot)
    s = res.summary
    assert res.ok, res.message
    assert len(res.visits) >= 2
    assert s["duration_s"] <= s["part_by_part_duration_s"]
    assert not any("one by one" in n for n in s["notes"])  # faster: no note
    assert not any("below half its contour's marking speed" in n for n in s["notes"])
    # the spot's mean speed while marking: the level, a little below it (the ramps)
    assert 0.95 * s["v_const_m_s"] <= s["marking_mean_speed_m_s"] <= s["v_const_m_s"]


def test_a_job_slower_than_its_parts_under_tight_limits_says_so(robot):
    """At 2 rad/s³ on both joints the plate's flying moves take longer than marking its
    contours one by one (11.93 s against 11.46 s): the job says so in a note, and its mean
    marking speed is the spot's own, far below the level its layers are marked at."""
    contours, _ = read_job_notes(DRAWINGS / "plate.dxf", robot=robot)
    p = Params.defaults(robot, jerk_limit_rad_s3=(2.0, 2.0))
    res = plan_job(contours, p, robot)
    s = res.summary
    assert res.ok, res.message
    assert s["duration_s"] > 1.01 * s["part_by_part_duration_s"]
    said = [n for n in s["notes"] if "one by one" in n]
    assert len(said) == 1 and f"{s['part_by_part_duration_s']:.3f} s" in said[0]
    on = res.traj.laser_on > 0
    assert s["marking_mean_speed_m_s"] == pytest.approx(np.mean(res.traj.spot_speed[on]), abs=1e-4)
    assert s["marking_mean_speed_m_s"] < 0.5 * s["v_const_m_s"]
    # the arm meets and leaves the contours crawling: the power follows, and the note says so
    slow = [n for n in s["notes"] if "switches below half its contour's marking speed" in n]
    share = np.array([*s["entry_speed_m_s"], *s["exit_speed_m_s"]]) / np.tile(
        s["v_const_by_contour_m_s"], 2
    )
    assert len(slow) == 1 and f"at {int(np.sum(share < 0.5))} of {len(share)} switches" in slow[0]
