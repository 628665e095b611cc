"""Timing ``spot``: the simulated spot moves along P at the process speed; ``paper`` keeps [P1]'s
linear s ↔ S (and its corner overspeed)."""

import numpy as np
import pytest

from mmlib.design import Design, Params, Timing
from mmlib.pipeline import run
from mmlib.stages.contour import Contour
from mmlib.stages.timing import spot_path

WINDOW = 100  # samples (10 ms): the spot's error changes by far less than 1 % of 5 mm in it


@pytest.fixture(scope="module")
def runs(ref_contour, robot):
    zig = Contour(np.array([[750, -150], [800, -50], [850, -150], [900, -50], [950, -150]]) / 1e3)
    out = {}
    for name, c in (("ref", ref_contour), ("zigzag", zig)):
        for tm in ("spot", "paper"):
            out[name, tm] = run(Design(c, Params.defaults(robot, timing=tm)), robot)
    return out


def measured_speed(res):
    """The simulated spot's speed along P: its projection's arc length over 10 ms windows, and
    where the plan holds its constant level over the whole window (the cruise)."""
    s_sim, _ = res.design.contour.project(res.sim.spot)
    t = res.sim.t
    v = (s_sim[WINDOW:] - s_sim[:-WINDOW]) / (t[WINDOW:] - t[:-WINDOW])
    level = res.plan.v_const
    at = np.abs(res.traj.spot_speed - level) < 1e-9 * level
    win = np.convolve(at, np.ones(WINDOW + 1), "valid") == WINDOW + 1
    return v, win, level


@pytest.mark.parametrize("name", ["ref", "zigzag"])
def test_spot_speed_measured_in_cruise_within_one_percent(runs, name):
    r = runs[name, "spot"]
    assert r.ok, r.message
    v, cruise, level = measured_speed(r)
    assert level == pytest.approx(0.53)
    assert cruise.sum() > 0.6 * len(cruise)  # the corners are inside the cruise
    assert np.max(np.abs(v[cruise] / level - 1)) < 0.01


@pytest.mark.parametrize("name", ["ref", "zigzag"])
def test_paper_timing_overspeeds_at_corners(runs, name):
    r = runs[name, "paper"]
    assert r.ok, r.message
    v, cruise, level = measured_speed(r)
    # the plan's level is Ṡ's, not the spot's: measured, the spot runs far faster at corners
    s_sim, _ = r.design.contour.project(r.sim.spot)
    assert np.max(v) > 1.3 * level
    assert r.summary["max_spot_speed_m_s"] > 1.3 * level


def test_spot_timing_keeps_accuracy_and_field(runs):
    for name in ("ref", "zigzag"):
        r = runs[name, "spot"]
        assert r.summary["timing"] == "spot"
        assert r.traj.max_micro_offset_m <= min(r.robot.micro.field_half_m)
        assert r.sim.u_saturated_fraction == 0.0
        assert r.sim.max_err < 0.05e-3


def test_power_follows_the_spot_speed(runs):
    r = runs["ref", "spot"]
    tr = r.traj
    np.testing.assert_allclose(tr.power_rel, np.clip(tr.spot_speed / r.plan.v_const, 0, 1))
    assert tr.power_rel[0] == 0.0 and tr.power_rel[-1] == 0.0  # from and to rest
    assert np.all(tr.laser_on == 1) and np.all(tr.contour_id == 0)
    mid = len(tr.t) // 2
    assert tr.power_rel[mid] == pytest.approx(1.0)
    # the spot speed is the contour's: s advances by it
    ds = np.diff(tr.s) / np.diff(tr.t)
    np.testing.assert_allclose(ds, 0.5 * (tr.spot_speed[1:] + tr.spot_speed[:-1]), atol=2e-3)


def test_the_map_is_smooth_monotone_and_meets_the_knots(runs):
    r = runs["ref", "spot"]
    path = spot_path(r.design.contour, r.spline)
    np.testing.assert_allclose(path.S_of(r.spline.knots_s), r.spline.S, atol=1e-12)
    s = np.linspace(0, path.length, 5000)
    assert np.all(path.dS(s, 1) > 0)
    assert path.kind == "cubic"  # C2: the arm's acceleration has no jumps at the knots
    # the composed path's derivative matches finite differences of P_M(σ(s))
    P, Ps, _ = path.derivatives(s)
    fd = np.gradient(P, s, axis=0)
    np.testing.assert_allclose(Ps[5:-5], fd[5:-5], atol=1e-4)


def test_closed_contour_map_is_periodic(robot):
    c = Contour(np.array([[800, -100], [950, -100], [950, 50], [800, 50]]) / 1e3, closed=True)
    r = run(Design(c, Params.defaults(robot)), robot)
    assert r.ok, r.message
    path = spot_path(c, r.spline)
    L = path.length
    assert path.dS(np.array([0.0]), 1)[0] == pytest.approx(path.dS(np.array([L]), 1)[0])
    assert path.dS(np.array([0.0]), 2)[0] == pytest.approx(path.dS(np.array([L]), 2)[0], abs=1e-6)


def test_unsplit_is_the_same_under_both_timings(ref_contour, robot):
    a = run(Design(ref_contour, Params.defaults(robot, split=False)), robot)
    b = run(Design(ref_contour, Params.defaults(robot, split=False, timing=Timing.PAPER)), robot)
    assert a.plan.duration == b.plan.duration
    np.testing.assert_array_equal(a.sim.err, b.sim.err)


def test_the_map_matches_scipy_cubic_spline():
    """Our C2 map is scipy's CubicSpline (natural and periodic), value and two derivatives."""
    from scipy.interpolate import CubicSpline

    from mmlib.stages.timing import Hermite, _c2_slopes, _pchip_slopes

    x = np.array([0, 0.06, 0.12, 0.18, 0.24, 0.26, 0.33, 0.41, 0.45])
    y = np.cumsum(np.r_[0, np.diff(x) * np.array([1, 0.9, 1, 0.7, 0.5, 1, 0.95, 1])])
    s = np.linspace(0, 0.45, 1001)
    trend = y[-1] / x[-1]
    for bc in ("natural", "periodic"):
        ref = CubicSpline(x, y - trend * x, bc_type=bc)  # periodic: the trend taken out
        ours = Hermite(x, y, _c2_slopes(x, y, bc == "periodic"))
        for nu in (0, 1, 2):
            want = ref(s, nu) + (trend * s if nu == 0 else trend if nu == 1 else 0.0)
            np.testing.assert_allclose(ours(s, nu), want, atol=1e-12)
    mono = Hermite(x, y, _pchip_slopes(x, y))
    assert np.all(mono(s, 1) > 0)
    np.testing.assert_allclose(mono(x), y, atol=1e-15)


@pytest.mark.parametrize("periodic", [False, True])
def test_where_the_c2_map_runs_backwards_the_monotone_one_is_c2_and_monotone(periodic):
    """Knots whose mean slopes drop from 1 to 0.03 and back (the arm's spline under a narrow
    detour of the contour): scipy's C2 spline through them runs backwards, PCHIP stays
    monotone but is only C1, and the map with free knots inside each interval is both."""
    from scipy.interpolate import CubicSpline

    from mmlib.stages.timing import _monotone_c2

    x = np.array([0.0, 0.05, 0.1, 0.15, 0.163, 0.2, 0.25, 0.3])
    slopes = np.array([1.0, 1.0, 1.05, 0.03, 1.07, 1.0, 1.0])
    y = np.concatenate([[0.0], np.cumsum(np.diff(x) * slopes)])
    trend = y[-1] / x[-1]
    bc = "periodic" if periodic else "natural"
    c2 = CubicSpline(x, y - trend * x, bc_type=bc)
    s = np.linspace(0.0, x[-1], 20001)
    assert np.min(c2(s, 1) + trend) < 0.0  # runs backwards
    mono = _monotone_c2(x, y, periodic)
    assert mono is not None
    np.testing.assert_allclose(mono(x), y, atol=1e-15)  # through the knots
    assert np.min(mono(s, 1)) > 0.0
    inner = mono.x[1:-1]
    for nu in (1, 2):  # σ' and σ'' continuous at every piece's ends
        left, right = mono(inner - 1e-12, nu), mono(inner + 1e-12, nu)
        np.testing.assert_allclose(left, right, atol=1e-6 * np.max(np.abs(mono(s, nu))))
    if periodic:
        for nu in (1, 2):
            scale = np.max(np.abs(mono(s, nu)))
            ends = mono(np.array([0.0, x[-1]]), nu)
            assert ends[0] == pytest.approx(ends[1], abs=1e-9 * scale)
